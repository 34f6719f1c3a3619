"""Joint rates and torques along a joint trajectory, and the safety check that the arm back end
and ``verify`` both run.

Rates are finite differences of the positions over time; torques are inverse dynamics
(``pin.rnea``) at each sample's position, velocity and acceleration against the URDF's effort
limits. Neither the nozzle nor the spray can is in the URDF: add them to it as a link to have their
mass and shape checked.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from saypaint.robot.collisions import CollisionModel, describe_contacts
from saypaint.robot.robots import Robot

TORQUE_TOLERANCE = 0.05    # as verify's velocity tolerance: finite differences at the control rate


def derivatives(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if len(t) < 3:
        z = np.zeros_like(q)
        return z, z
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    return qd, qdd


def torque_excess(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample and joint, the inverse-dynamics torque, and its ratio to the URDF effort limit."""
    import pinocchio as pin
    model, data = robot.model, robot.model.createData()
    if not len(q):
        return np.zeros((0, model.nv)), np.zeros((0, model.nv))
    state = np.hstack([q, qd, qdd])
    new = np.r_[True, np.any(state[1:] != state[:-1], axis=1)]      # a run of one state: its torque once
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in np.flatnonzero(new).tolist()])
    tau = tau[np.cumsum(new) - 1]
    limit = robot.effort_limit
    ratio = np.abs(tau) / np.where(limit > 0, limit, np.inf)
    return tau, ratio


SAFETY_CHUNK = 1 << 17
"""Samples checked at a time: the check's own arrays stay tens of MB however long the job."""


def describe_torques(robot: Robot, over: np.ndarray, first: np.ndarray, peak: np.ndarray, t: np.ndarray,
                     what: str = "joint trajectory") -> list[str]:
    """Per joint: samples over its effort limit, the first of them, the largest torque."""
    out = []
    limit = robot.effort_limit
    for j, name in enumerate(robot.joint_names):
        if over[j]:
            out.append(f"{what}: {name} needs {peak[j]:.1f} N·m, more than its {limit[j]:.1f} N·m "
                       f"limit, in {int(over[j])} sample(s), first at t = {t[first[j]]:.3f} s")
    return out


def safety_problems(robot, canvas_pose: np.ndarray, t, q, qd, qdd,
                    collisions: CollisionModel | None = None) -> list[str]:
    """Collisions (the arm with the wall and itself) and joint torques over the effort limits,
    a piece of the path at a time."""
    model = collisions or CollisionModel(robot, canvas_pose)
    contacts = []
    n = len(q[0]) if len(q) else 0
    over, first, peak = np.zeros(n, dtype=np.int64), np.full(n, -1), np.zeros(n)
    for a in range(0, len(q), SAFETY_CHUNK):
        b = min(a + SAFETY_CHUNK, len(q))
        contacts += [replace(c, sample=c.sample + a) for c in model.contacts(q[a:b])]
        tau, ratio = torque_excess(robot, q[a:b], qd[a:b], qdd[a:b])
        high = ratio > 1 + TORQUE_TOLERANCE
        for j in np.flatnonzero(high.any(axis=0)).tolist():
            if first[j] < 0:
                first[j] = a + int(np.flatnonzero(high[:, j])[0])
            over[j] += int(high[:, j].sum())
        peak = np.maximum(peak, np.abs(tau).max(axis=0))
    return describe_contacts(contacts, t) + describe_torques(robot, over, first, peak, t)
