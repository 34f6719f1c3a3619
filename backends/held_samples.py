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


def still_inner(traj: Trajectory, jt: JointTrajectory | None = None) -> np.ndarray:
    """Per sample, whether it lies inside a run of samples alike in everything (nozzle, valve
    shut, can, slot, stroke, base; joints, their rates) — neither end of the run."""
    n = len(traj.t)
    inner = np.zeros(n, dtype=bool)
    if n <= 2:
        return inner
    same = ~traj.spray[1:] & ~traj.spray[:-1]
    arrays = [traj.position, traj.paint, traj.stroke, traj.slot, traj.can, traj.base_offset]
    if jt is not None:
        arrays += [jt.q, jt.qd, jt.qdd]
    for a in arrays:
        if a is not None:
            a = a.reshape(n, -1)
            same &= np.all(a[1:] == a[:-1], axis=1)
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
