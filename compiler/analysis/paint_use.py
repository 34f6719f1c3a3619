"""How much paint a job sprays from each can, and how many cans of each colour to buy.

The valve passes the cap's flow Q while it is open: a stretch of spraying from sample a to
sample b lays Q·(t_b − t_a + T), T the control period, since the valve switches halfway through
the period before its first sample and after its last (as the sim lays it). A can holds
``machine.can_capacity_ml`` of sprayable paint.
"""
from __future__ import annotations

import math

import numpy as np

from saypaint.job.ir import Job
from saypaint.robot.machine import job_machine


def sprayed_volumes(job: Job) -> np.ndarray:
    """The volume (m³) sprayed from each can of the palette."""
    traj, motion = job.trajectory, job.motion
    out = np.zeros(len(job.palette.paints))
    on = np.flatnonzero(traj.spray & (traj.paint >= 0))
    if not len(on):
        return out
    runs = np.split(on, np.flatnonzero(np.diff(on) != 1) + 1)
    for run in runs:
        out[int(traj.paint[run[0]])] += motion.flow_m3_s * (float(traj.t[run[-1]] - traj.t[run[0]]) + 1 / traj.rate_hz)
    return out


def paint_use_figures(job: Job) -> dict:
    if job.trajectory is None or job.motion is None or job.palette is None:
        return {}
    volume = sprayed_volumes(job)
    capacity = job_machine(job).can_capacity_m3
    used = {p.name: float(v * 1e6) for p, v in zip(job.palette.paints, volume) if v > 0}
    return {"paint_use_ml": used, "paint_use_total_ml": float(volume.sum() * 1e6),
            "cans_to_buy": {name: math.ceil(ml * 1e-6 / capacity - 1e-12) for name, ml in used.items()}}
