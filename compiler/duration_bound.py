"""Timing figures of `saypaint inspect`, and a lower bound on how long the plan can take.

The bound holds for any motion that obeys the time pass's model (the same centreline points,
standoffs and bounds, at full rather than margined acceleration), so duration / bound says how much
the timing and the can changes leave on the table. Its three terms:
* paint: each stroke's pieces (cut at its cusps, where the time pass stops) as fast as the paint
  speed Q / (h·w), the axis velocity bounds and the acceleration box allow — the box shared between
  speeding up along the path and bending round it (``path_speed_bounds``); a dot is its dwell;
* travel: between consecutive strokes the slowest axis — x and y cover their distance leaving and
  arriving no faster than the strokes' speed envelopes allow at their ends (``speed_envelopes``);
  z rises to the safe standoff (``retract_m``
  above the higher standoff), stands still at the top, and comes back down;
* can changes: the fewest any order that keeps the picture needs (``change_bound``) × can_change_s.
``duration_lower_bound_plain_s`` is the textbook bound — paint length / paint speed, per-axis
distance / velocity bound — which ignores acceleration and so cannot be reached on curved strokes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.ir import Job
from saypaint.passes import config_from_provenance
from saypaint.summary import register_figures

from .change_bound import fewest_changes
from .plan_metrics import sequence_ends, stroke_paints
from .nozzle_paths import Dwell, stroke_pieces, stroke_waypoints
from .path_speed_bounds import pieces_time_bounds
from .speed_envelopes import apex_time, axis_travel_time, speed_envelope
from .time_pass import TimeConfig, stroke_points


def fewest_paint_changes(job: Job) -> int:
    """Fewest can changes for the job's strokes under the order pass's precedences."""
    from .order_pass import OrderConfig, precedence
    cfg = config_from_provenance(job, "order", OrderConfig)
    prec = precedence(job, cfg.profile, "cpu", cfg.overlap_tolerance).reduced()   # same orders, cheaper
    return fewest_changes(prec.lists(0), stroke_paints(job.strokes))


@dataclass
class StrokeEnds:
    """Per stroke, in its own direction: the fewest seconds spraying it takes, and at its first and
    last point the envelope's fastest speed, unit tangent, standoff and standoff slope dz/ds."""

    time: np.ndarray
    speed: np.ndarray     # (N, 2)
    tangent: np.ndarray   # (N, 2, 2)
    standoff: np.ndarray  # (N, 2)
    slope: np.ndarray     # (N, 2)


def stroke_ends(job: Job, cfg: TimeConfig) -> StrokeEnds:
    n = len(job.strokes)
    out = StrokeEnds(np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2, 2)), np.zeros((n, 2)), np.zeros((n, 2)))
    ways, caps, owner = [], [], []
    for i, s in enumerate(job.strokes):
        # Spraying: the pieces the time pass flies, each at its fastest (path_speed_bounds), at rest
        # at a cusp; a dot is its dwell.
        for item in stroke_pieces(i, *stroke_points(s, False, cfg.grid_m), cfg.standoff, cfg.paint_speed,
                                  cfg.film_um * 1e-6, cfg.flow_ml_s * 1e-6, cfg.grid_m):
            if isinstance(item, Dwell):
                out.time[i] += item.duration
            else:
                ways.append(item.way)
                caps.append((np.inf if item.free_start else 0.0, np.inf if item.free_end else 0.0))
                owner.append(i)
        way, speed = stroke_envelope(s, cfg)
        out.standoff[i] = way[0, 2], way[-1, 2]
        seg = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
        moving = np.flatnonzero(seg > 1e-12)
        if len(moving) == 0:
            continue
        out.speed[i] = speed[0], speed[-1]
        a, b = moving[0], moving[-1]
        out.tangent[i, 0] = (way[a + 1, :2] - way[a, :2]) / seg[a]
        out.tangent[i, 1] = (way[b + 1, :2] - way[b, :2]) / seg[b]
        out.slope[i] = (way[a + 1, 2] - way[a, 2]) / seg[a], (way[b + 1, 2] - way[b, 2]) / seg[b]
    if ways:
        caps = np.array(caps)
        times = pieces_time_bounds(ways, cfg.max_velocity, cfg.max_acceleration, caps[:, 0], caps[:, 1])
        out.time += np.bincount(np.array(owner), weights=times, minlength=n)
    return out


def stroke_envelope(stroke, cfg: TimeConfig) -> tuple[np.ndarray, np.ndarray]:
    """The time pass's waypoints of a stroke (x, y, standoff, τ) in its own direction, and the speed
    envelope at each."""
    pts, w = stroke_points(stroke, False, cfg.grid_m)
    way = stroke_waypoints(pts, w, cfg.standoff, cfg.paint_speed, cfg.grid_m)
    if len(way) < 2:
        return way, np.zeros(len(way))
    seg = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
    v_int = seg / np.maximum(np.diff(way[:, 3]), 1e-300)          # the paint speed on each interval
    v_pt = np.r_[v_int[0], np.minimum(v_int[:-1], v_int[1:]), v_int[-1]]
    return way, speed_envelope(way, v_pt, np.array(cfg.max_velocity[:2]), np.array(cfg.max_acceleration[:2]))


def travel_bound_s(job: Job, cfg: TimeConfig, ends: StrokeEnds) -> float:
    """Σ over the plan's gaps of the slowest axis's fewest seconds (see the module docstring)."""
    order, rev = job.plan.order, job.plan.reverse
    if len(order) < 2:
        return 0.0
    vmax, amax = np.array(cfg.max_velocity), np.array(cfg.max_acceleration)
    start, end = sequence_ends(job.strokes, order, rev)
    out_end = np.where(rev, 0, 1)                  # which end of the stroke painting leaves from
    in_end = 1 - out_end
    sign = np.where(rev, -1.0, 1.0)
    a, b = order[:-1], order[1:]
    v_out, v_in = ends.speed[a, out_end[:-1]], ends.speed[b, in_end[1:]]
    t_out = ends.tangent[a, out_end[:-1]] * sign[:-1, None]
    t_in = ends.tangent[b, in_end[1:]] * sign[1:, None]
    gap = start[1:] - end[:-1]
    times = []
    for k in range(2):
        toward = np.sign(gap[:, k])
        leave = np.maximum(t_out[:, k] * toward, 0.0) * v_out
        arrive = np.maximum(t_in[:, k] * toward, 0.0) * v_in
        times.append(axis_travel_time(np.abs(gap[:, k]), leave, arrive, vmax[k], amax[k]))
    z_out, z_in = ends.standoff[a, out_end[:-1]], ends.standoff[b, in_end[1:]]
    safe = np.maximum(z_out, z_in) + cfg.retract_m
    rising = np.maximum(ends.slope[a, out_end[:-1]] * sign[:-1], 0.0) * v_out     # dz/dt leaving, upwards
    falling = np.maximum(-ends.slope[b, in_end[1:]] * sign[1:], 0.0) * v_in       # dz/dt arriving, downwards
    times.append(apex_time(safe - z_out, rising, vmax[2], amax[2]) + apex_time(safe - z_in, falling, vmax[2], amax[2]))
    return float(np.max(times, axis=0).sum())


def plain_bound_s(job: Job, cfg: TimeConfig, changes: int) -> float:
    """Paint length / paint speed (capped by the axis bounds) + per-axis distance / velocity bound
    (z: the lift and back) + fewest changes: no accelerations."""
    vmax = np.array(cfg.max_velocity)
    total = 0.0
    for s in job.strokes:
        pts = s.sample()
        d = np.diff(pts, axis=0)
        seg = np.linalg.norm(d, axis=1)
        if not np.any(seg > 1e-9):
            total += cfg.film_um * np.pi * (float(np.max(s.widths)) / 2) ** 2 / cfg.flow_ml_s
            continue
        w = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(s.widths)), s.widths)
        with np.errstate(divide="ignore", invalid="ignore"):
            axis_speed = np.min(np.where(np.abs(d) > 0, vmax[:2] / np.abs(d / seg[:, None]), np.inf), axis=1)
        v = np.minimum(cfg.paint_speed((w[1:] + w[:-1]) / 2), axis_speed)
        total += float(np.sum(seg[seg > 0] / v[seg > 0]))
    start, end = sequence_ends(job.strokes, job.plan.order, job.plan.reverse)
    gap = np.abs(start[1:] - end[:-1])
    if len(gap):
        per_axis = np.column_stack([gap / vmax[:2], np.full(len(gap), 2 * cfg.retract_m / vmax[2])])
        total += float(per_axis.max(axis=1).sum())
    return total + changes * cfg.can_change_s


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
        ends = stroke_ends(job, cfg)
        paint, travel = float(ends.time.sum()), travel_bound_s(job, cfg, ends)
        bound = paint + travel + fewest * cfg.can_change_s
        out["can_change_time_s"] = changes * cfg.can_change_s
        out["fewest_paint_changes"] = fewest
        out["paint_time_lower_bound_s"] = paint
        out["travel_time_lower_bound_s"] = travel
        out["duration_lower_bound_s"] = bound
        out["duration_over_bound"] = t.duration_s / bound if bound > 0 else None
        out["duration_lower_bound_plain_s"] = plain_bound_s(job, cfg, fewest)
    return out
