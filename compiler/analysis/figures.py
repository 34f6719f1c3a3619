"""The plan's figures for ``saypaint inspect``: travel length and can changes."""
from __future__ import annotations

from saypaint.compiler.order.metrics import paint_changes, travel_lengths
from saypaint.job.ir import Job


def plan_figures(job: Job) -> dict:
    if job.plan is None or not job.strokes:
        return {}
    out = {"travel_length_m": float(travel_lengths(job.strokes, job.plan).sum()),
           "paint_changes": paint_changes(job.strokes, job.plan.order)}
    if job.stations is not None and job.plan.visits is not None:
        out["stations"] = len(job.stations.offsets)
        out["station_visits"] = len(job.plan.visits)
    return out
