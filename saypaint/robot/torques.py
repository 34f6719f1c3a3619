"""Joint rates and torques along a joint trajectory, and the safety check that the arm back end
and ``verify`` both run.

Rates are finite differences of the positions over time; torques are inverse dynamics
(``pin.rnea``) at each sample's position, velocity and acceleration against the URDF's effort
limits. Neither the nozzle nor the spray can is in the URDF: add them to it as a link to have their
mass and shape checked.
"""
from __future__ import annotations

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


def describe_torques(robot: Robot, ratio: np.ndarray, tau: np.ndarray, t: np.ndarray,
                     what: str = "joint trajectory") -> list[str]:
    out = []
    limit = robot.effort_limit
    for j, name in enumerate(robot.joint_names):
        over = ratio[:, j] > 1 + TORQUE_TOLERANCE
        if over.any():
            i = int(np.flatnonzero(over)[0])
            out.append(f"{what}: {name} needs {np.abs(tau[:, j]).max():.1f} N·m, more than its {limit[j]:.1f} N·m "
                       f"limit, in {int(over.sum())} sample(s), first at t = {t[i]:.3f} s")
    return out


def safety_problems(robot, canvas_pose: np.ndarray, t, q, qd, qdd,
                    collisions: CollisionModel | None = None) -> list[str]:
    """Collisions (the arm with the wall and itself) and joint torques over the effort limits."""
    contacts = (collisions or CollisionModel(robot, canvas_pose)).contacts(q)
    tau, ratio = torque_excess(robot, q, qd, qdd)
    return describe_contacts(contacts, t) + describe_torques(robot, ratio, tau, t)
