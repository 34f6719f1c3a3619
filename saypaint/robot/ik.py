"""Inverse kinematics for a spray nozzle: damped least squares, warm-started along the trajectory.

The task has five dimensions: the nozzle tip's position, and its axis (the tool frame's z, offset
by the nozzle along it) pointing into the canvas. Rotation about the nozzle axis does not matter to
the paint, so that sixth degree of freedom is left free and spent in the task's null space on
keeping the joints away from their limits. Joint limits are also enforced by clamping each step.
The same null space (larger on a redundant arm) is what ``steer`` moves in to open a clearance
without moving the nozzle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from saypaint.robot.robots import Robot


@dataclass(frozen=True)
class IKSettings:
    nozzle_offset_m: float
    """The machine's (``robots.nozzle_offset``)."""
    damping: float = 1e-3
    tolerance: float = 1e-5       # m for position, rad-ish for the axis
    max_iterations: int = 30
    limit_gain: float = 0.05      # null-space step towards mid-range joints
    max_step_rad: float = 0.3     # largest joint change per iteration (keeps far starts stable)


STEER_STEP_RAD = 0.1
"""The largest joint change of one null-space step towards more clearance."""
STEER_STEPS = 12
AXIS_TOLERANCE_RAD = 1e-3
"""How far the nozzle's axis may miss the canvas normal while it sprays."""


def _cross(a, b):
    """a × b of two 3-vectors, as numpy's cross computes it (without its per-call overhead)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _norm(v) -> float:
    """‖v‖ as numpy's norm computes it for a real vector (without its per-call overhead)."""
    return math.sqrt(float(v.dot(v)))


_EYE = {n: np.eye(n) for n in (3, 5, 6)}


class NozzleIK:
    def __init__(self, robot: Robot, s: IKSettings):
        import pinocchio as pin
        self.pin = pin
        self.r = robot
        self.s = s
        self.mid = np.where(np.isfinite(robot.lower + robot.upper), (robot.lower + robot.upper) / 2, 0.0)
        span = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, 2 * np.pi)
        self.inv_span2 = 1.0 / np.maximum(span, 1e-6) ** 2
        self.lower = np.where(np.isfinite(robot.lower), robot.lower, -1e9)
        self.upper = np.where(np.isfinite(robot.upper), robot.upper, 1e9)

    def nozzle(self, q):
        """Nozzle tip position and axis in the base frame."""
        pin, r = self.pin, self.r
        pin.framesForwardKinematics(r.model, r.data, q)
        m = r.data.oMf[r.tool_frame]
        axis = m.rotation[:, 2]
        return m.translation + self.s.nozzle_offset_m * axis, axis

    def _task(self, q, target, axis_target, orient: bool = True):
        """The task's Jacobian and error at ``q`` (joint Jacobians computed), and the tip's axis."""
        pin, r, s = self.pin, self.r, self.s
        pin.computeJointJacobians(r.model, r.data, q)
        pin.updateFramePlacements(r.model, r.data)
        m = r.data.oMf[r.tool_frame]
        axis = m.rotation[:, 2]
        tip = m.translation + s.nozzle_offset_m * axis
        e_p = target - tip
        j6 = pin.getFrameJacobian(r.model, r.data, r.tool_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        jv = j6[:3] - _skew(tip - m.translation) @ j6[3:]
        if not orient:
            return jv, e_p, axis
        a = np.asarray(axis_target, dtype=float)
        proj = _EYE[3] - a[:, None] * a[None, :]
        return np.concatenate([jv, proj @ j6[3:]]), np.concatenate([e_p, _cross(axis, axis_target)]), axis

    def solve(self, q0, target, axis_target, orient: bool = True):
        """Iterate from q0; returns (q, position error m, axis error rad, iterations). With
        ``orient`` False the axis is left free: how close the tip itself can get (reach)."""
        s = self.s
        q = np.array(q0, dtype=float)
        lam2 = s.damping ** 2
        for it in range(s.max_iterations + 1):
            jac, err, axis = self._task(q, target, axis_target, orient)
            err_p = _norm(err[:3])
            err_r = _norm(err[3:]) if orient else 0.0
            if (err_p < s.tolerance and err_r < s.tolerance) or it == s.max_iterations:
                return q, err_p, float(np.arccos(min(1.0, max(-1.0, float(axis @ axis_target))))), it
            inv = jac.T @ np.linalg.inv(jac @ jac.T + lam2 * _EYE[len(err)])
            dq = inv @ err
            grad = 2 * (q - self.mid) * self.inv_span2
            dq -= s.limit_gain * (grad - inv @ (jac @ grad))
            big = np.abs(dq).max()
            if big > s.max_step_rad:
                dq *= s.max_step_rad / big
            q = np.minimum(np.maximum(q + dq, self.lower), self.upper)
        return q, err_p, 0.0, s.max_iterations

    def steer(self, q, target, axis_target, push, tol: float, axis_tol: float = AXIS_TOLERANCE_RAD,
              steps: int = STEER_STEPS):
        """Move ``q`` through the task's null space along ``push(q)`` (a joint direction, or
        None when nothing needs it), re-solving the nozzle after each step; a step that loses the
        nozzle or does not raise the clearance is halved, and the best pose found is returned
        with its clearance."""
        clear, direction = push(q)
        size = STEER_STEP_RAD
        for _ in range(steps):
            if direction is None or size < STEER_STEP_RAD / 16:
                break
            jac, _, _ = self._task(q, target, axis_target)
            free = direction - np.linalg.pinv(jac) @ (jac @ direction)       # the null-space part
            big = np.abs(free).max()
            if big < 1e-9:
                break
            trial, ep, er, _ = self.solve(np.clip(q + free * (size / big), self.lower, self.upper), target,
                                          axis_target)
            trial_clear, trial_direction = push(trial)
            if ep <= tol and er <= axis_tol and trial_clear > clear:
                q, clear, direction = trial, trial_clear, trial_direction
            else:
                size /= 2
        return q, clear


def machine_arm(machine) -> tuple[Robot, NozzleIK]:
    """The machine's arm (its tool frame, the joints it moves) and the IK for its nozzle."""
    from saypaint.robot.robots import load_robot, nozzle_offset
    robot = load_robot(machine.robot, machine.tool_frame, machine.keep_joints)
    return robot, NozzleIK(robot, IKSettings(nozzle_offset_m=nozzle_offset(machine.nozzle_offset_m, robot)))
