"""A lower bound on an arm's job whose valve-shut moves were timed at the joint limits.

The nozzle-model bound (``analysis.duration``) times turns and travel at the controller's
Cartesian bounds, which the arm's own re-timing (``saypaint.backends.arm_travel``) may beat, so
for such a job it is no bound. Here the sprayed pieces count as flown (the painting fixes their
path, speed and ends), standing still as it stands (``analysis.duration`` then puts the fewest
can changes any order needs in place of the plan's own), and every
valve-shut move in between is bounded by its slowest joint: a double integrator under the joint's
velocity and acceleration limits from the state the move leaves in to the state it arrives in,
whatever the path (``physics.axis_times.axis_gap_time``). No re-timing of the moves within the
joint limits makes the job shorter.
"""
from __future__ import annotations

import numpy as np

from saypaint.job.ir import Job
from saypaint.physics.axis_times import axis_gap_time


def move_bounds(q0: np.ndarray, qd0: np.ndarray, q1: np.ndarray, qd1: np.ndarray, vlim: np.ndarray,
                alim: float) -> np.ndarray:
    """(M,) the fewest seconds each move from (q0, q̇0) to (q1, q̇1) takes, its slowest joint's."""
    d = q1 - q0
    toward = np.where(d < 0, -1.0, 1.0)
    times = [axis_gap_time(np.abs(d[:, j]), qd0[:, j] * toward[:, j], qd1[:, j] * toward[:, j], float(vlim[j]), alim)
             for j in range(d.shape[1])]
    return np.max(times, axis=0) if times else np.zeros(len(d))


def joint_travel_bound(job: Job, vlim: np.ndarray, alim: float, switch_s: float = 0.0) -> dict:
    """The bound's terms for the job's joint trajectory: sprayed, standing still, and moving with
    the valve shut (each maximal moving stretch bounded between its end states, and one that
    switches slots on the way by ``switch_s`` too)."""
    tr, jt = job.trajectory, job.joint_trajectory
    dt = np.diff(tr.t)
    sprayed = tr.spray[:-1] & tr.spray[1:]
    still = np.all(jt.q[1:] == jt.q[:-1], axis=1) & ~sprayed
    moving = ~sprayed & ~still
    edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(np.int8), 0]))
    a, b = edges[::2], edges[1::2]                  # intervals a..b-1: from sample a to sample b
    qd = jt.qd
    bounds = move_bounds(jt.q[a], qd[a], jt.q[b], qd[b], vlim, alim)
    bounds = np.where(tr.paint[a] != tr.paint[b], np.maximum(bounds, switch_s), bounds)
    spray_s, still_s = float(dt[sprayed].sum()), float(dt[still].sum())
    shut_s = float(bounds.sum())
    return {"spray_s": spray_s, "still_s": still_s, "valve_shut_bound_s": shut_s,
            "valve_shut_s": float(dt[moving].sum()), "bound_s": spray_s + still_s + shut_s}
