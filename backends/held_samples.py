"""Standing still held, not sampled: the inner samples of each run where nothing changes dropped.

A can change is 15 s standing still, 1 875 samples at 125 Hz, and on a wall it is most of the
job's samples. Every consumer reads the samples' own times (programs sleep the gap between two
poses, the sim sprays only sampled stretches), so a run whose samples are all alike is as well
said by its first and last: the job file, the sim, ``verify``, ``inspect`` and ``export`` then
cost what the motion costs. Only runs with the valve shut are held; a spraying dwell lays paint
per sample and keeps its samples.

A base move between stations is the same kind of wait for the arm: its joints stand still while
the base carries the nozzle along a smooth step. Its samples are thinned to those a straight line
between kept samples follows within ``BASE_MOVE_TOLERANCE_M`` (nozzle and base alike), the arm's
own reach tolerance; the samples at either end of the move, where the base starts and stops, are
kept, so every visit keeps its own stretch.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from saypaint.job.ir import JointTrajectory, Trajectory

RATE_NOISE = 1e-9
"""Joint rates (rad/s, rad/s²) this close are alike: finite differences of a pose held still over
times a rounding apart from evenly spaced are zero to within ~1e-13, not exactly."""


BASE_MOVE_TOLERANCE_M = 1e-4
"""How far a straight line between two kept samples of a base move may pass from a dropped one
(nozzle and base, m): the arm's reach tolerance (``placement.reach_tolerance_m``)."""


def arm_still_steps(traj: Trajectory, jt: JointTrajectory | None) -> np.ndarray:
    """Per step k → k+1, whether the valve stays shut and the can, slot, stroke and joints stay
    (the joints' rates to ``RATE_NOISE``): nothing changes but where the base carries the nozzle."""
    n = len(traj.t)
    same = ~traj.spray[1:] & ~traj.spray[:-1]
    for a in [traj.paint, traj.stroke, traj.slot, traj.can] + ([jt.q] if jt is not None else []):
        if a is not None:
            a = a.reshape(n, -1)
            same &= np.all(a[1:] == a[:-1], axis=1)
    for a in ([jt.qd, jt.qdd] if jt is not None else []):
        same &= np.all(np.abs(a[1:] - a[:-1]) <= RATE_NOISE, axis=1)
    return same


def base_move_inner(traj: Trajectory, jt: JointTrajectory | None = None,
                    tolerance_m: float = BASE_MOVE_TOLERANCE_M) -> np.ndarray:
    """Per sample, whether it lies inside a base move (the base moving on both sides of it, the
    arm still) and a straight line between the kept samples around it follows it within
    ``tolerance_m``."""
    n = len(traj.t)
    inner = np.zeros(n, dtype=bool)
    if traj.base_offset is None or n <= 2:
        return inner
    moving = np.any(traj.base_offset[1:] != traj.base_offset[:-1], axis=1) & arm_still_steps(traj, jt)
    candidate = np.zeros(n, dtype=bool)
    candidate[1:-1] = moving[:-1] & moving[1:]
    edges = np.flatnonzero(np.diff(np.r_[False, candidate, False].astype(np.int8)))
    where = np.column_stack([traj.position, traj.base_offset])
    for a, b in zip(edges[::2], edges[1::2]):          # candidates a … b−1, anchored by a−1 and b
        kept = straight_line_keeps(traj.t[a - 1:b + 1], where[a - 1:b + 1], tolerance_m)
        inner[a - 1:b + 1] = ~kept
    return inner


def straight_line_keeps(t: np.ndarray, x: np.ndarray, tolerance: float) -> np.ndarray:
    """Samples to keep of a path (both ends kept) so that a straight line in time between two kept
    samples passes within ``tolerance`` of every sample between them: from each kept sample, the
    farthest next one that holds (doubling, then halving)."""
    n = len(t)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True

    def holds(i: int, j: int) -> bool:
        if j - i < 2:
            return True
        s = (t[i + 1:j] - t[i]) / (t[j] - t[i])
        line = x[i] + s[:, None] * (x[j] - x[i])
        return bool(np.max(np.abs(line - x[i + 1:j])) <= tolerance)

    i = 0
    while i < n - 1:
        step = 1
        while i + 2 * step < n and holds(i, i + 2 * step):
            step *= 2
        lo, hi = i + step, min(n - 1, i + 2 * step)     # lo holds; the farthest holding lies in [lo, hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if holds(i, mid) else (lo, mid)
        if hi == n - 1 and holds(i, hi):
            lo = hi
        keep[lo] = True
        i = lo
    return keep


def still_inner(traj: Trajectory, jt: JointTrajectory | None = None) -> np.ndarray:
    """Per sample, whether it lies inside a run of samples alike in everything (nozzle, valve
    shut, can, slot, stroke, base and joints exactly; the joints' rates to ``RATE_NOISE``) —
    neither end of the run."""
    n = len(traj.t)
    inner = np.zeros(n, dtype=bool)
    if n <= 2:
        return inner
    same = arm_still_steps(traj, jt) & np.all(traj.position[1:] == traj.position[:-1], axis=1)
    if traj.base_offset is not None:
        same &= np.all(traj.base_offset[1:] == traj.base_offset[:-1], axis=1)
    inner[1:-1] = same[:-1] & same[1:]
    return inner


def hold_still(traj: Trajectory, jt: JointTrajectory | None = None
               ) -> tuple[Trajectory, JointTrajectory | None]:
    """The trajectory (and joint trajectory, sample for sample) with each still run held by its
    first and last sample, and each base move thinned (``base_move_inner``)."""
    inner = still_inner(traj, jt) | base_move_inner(traj, jt)
    if not inner.any():
        return traj, jt
    keep = np.flatnonzero(~inner)
    opt = lambda a: None if a is None else a[keep]  # noqa: E731
    held = replace(traj, t=traj.t[keep], position=traj.position[keep], spray=traj.spray[keep],
                   paint=traj.paint[keep], stroke=traj.stroke[keep], base_offset=opt(traj.base_offset),
                   slot=opt(traj.slot), can=opt(traj.can))
    if jt is None:
        return held, None
    return held, replace(jt, t=held.t, q=jt.q[keep], qd=jt.qd[keep], qdd=jt.qdd[keep])
