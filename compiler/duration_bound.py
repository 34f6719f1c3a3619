"""Timing figures of `saypaint inspect`, and a lower bound on how long the plan can take.

The bound holds for any motion that obeys the time pass's model, so duration / bound says how much
the timing and the can changes leave on the table:
* paint: every stroke at the fastest speed allowed anywhere along it — the paint speed Q / (h·w)
  or, if lower, the per-axis velocity bounds' limit in the stroke's direction;
* travel: between consecutive strokes, the longest per-axis distance over that axis's velocity
  bound, the vertical one being at least the lift to the safe standoff and back (2 · retract_m);
* can changes: the fewest any order that keeps the picture needs (``change_bound``) × can_change_s.
"""
from __future__ import annotations

import numpy as np

from saypaint.ir import Job
from saypaint.passes import config_from_provenance
from saypaint.summary import register_figures

from .change_bound import fewest_changes
from .plan_metrics import sequence_ends, stroke_paints
from .time_pass import TimeConfig


def fewest_paint_changes(job: Job) -> int:
    """Fewest can changes for the job's strokes under the order pass's precedences."""
    from .order_pass import OrderConfig, precedence
    cfg = config_from_provenance(job, "order", OrderConfig)
    prec = precedence(job, cfg.profile, "cpu", cfg.overlap_tolerance)
    return fewest_changes(prec.lists(0), stroke_paints(job.strokes))


def paint_bound_s(job: Job, cfg: TimeConfig) -> float:
    vmax = np.array(cfg.max_velocity)
    total = 0.0
    for s in job.strokes:
        pts = s.sample()
        d = np.diff(pts, axis=0)
        seg = np.linalg.norm(d, axis=1)
        if not np.any(seg > 1e-9):                       # a dot: the dwell that lays the film on its spot
            total += cfg.film_um * np.pi * (float(np.max(s.widths)) / 2) ** 2 / cfg.flow_ml_s
            continue
        w = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(s.widths)), s.widths)
        with np.errstate(divide="ignore", invalid="ignore"):
            axis_speed = np.min(np.where(np.abs(d) > 0, vmax[:2] / np.abs(d / seg[:, None]), np.inf), axis=1)
        v = np.minimum(cfg.paint_speed((w[1:] + w[:-1]) / 2), axis_speed)
        total += float(np.sum(seg[seg > 0] / v[seg > 0]))
    return total


def travel_bound_s(job: Job, cfg: TimeConfig) -> float:
    start, end = sequence_ends(job.strokes, job.plan.order, job.plan.reverse)
    vmax = np.array(cfg.max_velocity)
    gap = np.abs(start[1:] - end[:-1])
    per_axis = np.column_stack([gap / vmax[:2], np.full(len(gap), 2 * cfg.retract_m / vmax[2])])
    return float(per_axis.max(axis=1).sum()) if len(gap) else 0.0


def lower_bound_s(job: Job, cfg: TimeConfig, changes: int) -> float:
    return paint_bound_s(job, cfg) + travel_bound_s(job, cfg) + changes * cfg.can_change_s


@register_figures
def time_figures(job: Job) -> dict:
    t = job.trajectory
    if t is None or len(t.t) < 2:
        return {}
    dt = np.diff(t.t)
    spraying = float(dt[t.spray[:-1]].sum())
    changes = int(np.count_nonzero((t.paint[1:] != t.paint[:-1]) & (t.paint[:-1] >= 0)))
    out = {"paint_time_s": spraying, "travel_time_s": t.duration_s - spraying, "trajectory_paint_changes": changes}
    if job.plan is not None and any(r.name == "time" for r in job.provenance.passes):
        cfg = config_from_provenance(job, "time", TimeConfig)
        fewest = fewest_paint_changes(job)
        bound = lower_bound_s(job, cfg, fewest)
        out["can_change_time_s"] = changes * cfg.can_change_s
        out["fewest_paint_changes"] = fewest
        out["duration_lower_bound_s"] = bound
        out["duration_over_bound"] = t.duration_s / bound if bound > 0 else None
    return out
