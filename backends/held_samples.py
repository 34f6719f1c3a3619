"""Standing still held, not sampled: the inner samples of each run where nothing changes dropped.

A can change is 15 s standing still, 1 875 samples at 125 Hz, and on a wall it is most of the
job's samples. Every consumer reads the samples' own times (programs sleep the gap between two
poses, the sim sprays only sampled stretches), so a run whose samples are all alike is as well
said by its first and last: the job file, the sim, ``verify``, ``inspect`` and ``export`` then
cost what the motion costs. Only runs with the valve shut are held; a spraying dwell lays paint
per sample and keeps its samples.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from saypaint.job.ir import JointTrajectory, Trajectory

RATE_NOISE = 1e-9
"""Joint rates (rad/s, rad/s²) this close are alike: finite differences of a pose held still over
times a rounding apart from evenly spaced are zero to within ~1e-13, not exactly."""


def still_inner(traj: Trajectory, jt: JointTrajectory | None = None) -> np.ndarray:
    """Per sample, whether it lies inside a run of samples alike in everything (nozzle, valve
    shut, can, slot, stroke, base and joints exactly; the joints' rates to ``RATE_NOISE``) —
    neither end of the run."""
    n = len(traj.t)
    inner = np.zeros(n, dtype=bool)
    if n <= 2:
        return inner
    same = ~traj.spray[1:] & ~traj.spray[:-1]
    exact = [traj.position, traj.paint, traj.stroke, traj.slot, traj.can, traj.base_offset]
    for a in exact + ([jt.q] if jt is not None else []):
        if a is not None:
            a = a.reshape(n, -1)
            same &= np.all(a[1:] == a[:-1], axis=1)
    for a in ([jt.qd, jt.qdd] if jt is not None else []):
        same &= np.all(np.abs(a[1:] - a[:-1]) <= RATE_NOISE, axis=1)
    inner[1:-1] = same[:-1] & same[1:]
    return inner


def hold_still(traj: Trajectory, jt: JointTrajectory | None = None
               ) -> tuple[Trajectory, JointTrajectory | None]:
    """The trajectory (and joint trajectory, sample for sample) with each still run held by its
    first and last sample."""
    inner = still_inner(traj, jt)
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
