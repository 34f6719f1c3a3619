"""How much paint a job sprays from each can, and how many cans of each colour to buy.

The valve passes the cap's flow Q while it is open: a stretch of spraying from sample a to
sample b lays Q·(t_b − t_a + T), T the control period, since the valve switches halfway through
the period before its first sample and after its last (as the sim lays it). A can holds
``machine.can_capacity_ml`` of sprayable paint; where the time pass put in full cans
(``trajectory.can``), each can's own use is counted.
"""
from __future__ import annotations

import json

import numpy as np

from saypaint.job.ir import Job, Trajectory
from saypaint.robot.machine import job_machine


def volumes_per_can(traj: Trajectory, flow_m3_s: float) -> dict[tuple[int, int], float]:
    """The volume (m³) sprayed from each physical can: (palette index, which can of that colour)."""
    out: dict[tuple[int, int], float] = {}
    on = np.flatnonzero(traj.spray & (traj.paint >= 0))
    if not len(on):
        return out
    can = np.zeros(len(traj.t), dtype=np.int64) if traj.can is None else traj.can
    key = np.stack([traj.paint[on], can[on]], axis=1)
    breaks = np.flatnonzero((np.diff(on) != 1) | np.any(key[1:] != key[:-1], axis=1)) + 1
    for run in np.split(np.arange(len(on)), breaks):
        a, b = on[run[0]], on[run[-1]]
        which = (int(traj.paint[a]), int(can[a]))
        out[which] = out.get(which, 0.0) + flow_m3_s * (float(traj.t[b] - traj.t[a]) + 1 / traj.rate_hz)
    return out


def sprayed_volumes(job: Job) -> np.ndarray:
    """The volume (m³) sprayed from each can of the palette."""
    out = np.zeros(len(job.palette.paints))
    for (paint, _), v in volumes_per_can(job.trajectory, job.motion.flow_m3_s).items():
        out[paint] += v
    return out


def cans_to_buy(job: Job, volume: np.ndarray) -> np.ndarray:
    """Per palette colour, the cans the job opens: those its trajectory numbers where cans run out,
    else as many as its paint fills."""
    capacity = job_machine(job).can_capacity_m3
    need = np.ceil(volume / capacity - 1e-12).astype(np.int64)
    traj = job.trajectory
    if traj.can is not None:
        for (paint, can) in volumes_per_can(traj, job.motion.flow_m3_s):
            need[paint] = max(need[paint], can + 1)
    return need


def paint_use_figures(job: Job) -> dict:
    if job.trajectory is None or job.motion is None or job.palette is None:
        return {}
    volume = sprayed_volumes(job)
    buy = cans_to_buy(job, volume)
    used = {p.name: float(v * 1e6) for p, v in zip(job.palette.paints, volume) if v > 0}
    full = 0 if job.trajectory.can is None else len({k for k in volumes_per_can(job.trajectory, job.motion.flow_m3_s)
                                                      if k[1] > 0})
    return {"paint_use_ml": used, "paint_use_total_ml": float(volume.sum() * 1e6),
            "cans_to_buy": {p.name: int(n) for p, n, v in zip(job.palette.paints, buy, volume) if v > 0},
            "full_cans_put_in": full}


def paint_use_record(job: Job) -> dict[str, str]:
    """The job file's ``paint_use`` metadata: per colour the mL sprayed and the cans to buy (JSON),
    the total and a can's capacity (mL); empty for a job without a trajectory."""
    figures = paint_use_figures(job)
    if not figures:
        return {}
    return {"paint_use_ml": json.dumps(figures["paint_use_ml"], sort_keys=True),
            "cans_to_buy": json.dumps(figures["cans_to_buy"], sort_keys=True),
            "paint_use_total_ml": repr(figures["paint_use_total_ml"]),
            "can_capacity_ml": repr(job_machine(job).can_capacity_m3 * 1e6),
            "full_cans_put_in": str(figures["full_cans_put_in"])}
