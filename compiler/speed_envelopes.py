"""Speeds no motion can beat at a stroke's ends, and the fewest seconds a gap between strokes takes.

Along a stroke, every motion that sprays it obeys, at each point,
* ds/dt ≤ the paint speed Q / (h·w) and ≤ the per-axis velocity bounds' limit along the tangent t;
* the normal acceleration v²·κ fits in the acceleration box: v²·κ ≤ a_x·|n_x| + a_y·|n_y| (the most
  any acceleration in the box has along the normal n);
* the tangential acceleration is at most a_x·|t_x| + a_y·|t_y|, so v² changes along the arc by at
  most twice that per metre.
The largest speed profile meeting those (a forward and a backward sweep over the arc, free at both
ends) is an upper bound on any real one — in particular on the speed a stroke can be entered and
left at. (It treats the two accelerations apart; ``path_speed_bounds`` couples them for the time
spent spraying.) Between strokes each axis is a double integrator with velocity and acceleration
bounds; the fewest seconds it needs for the distance, leaving and arriving no faster than given,
bound the travel from below.
"""
from __future__ import annotations

import numpy as np


def box_reach(direction: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Most a vector in the box |v_k| ≤ limits_k has along unit ``direction`` rows: Σ_k limits_k·|d_k|."""
    return np.abs(direction) @ limits


def speed_envelope(way: np.ndarray, paint_speed: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Upper bound on the canvas speed at each waypoint (M, ≥3: x, y, standoff) of a stroke given
    the paint speed there; free (any speed) at both ends. The curve is the time pass's: a C² cubic
    spline through the waypoints over their 3-D arc length (``toppra_timing.NozzlePath``)."""
    from scipy.interpolate import CubicSpline

    step = np.linalg.norm(np.diff(way[:, :3], axis=0), axis=1)
    keep = np.r_[True, step > 1e-9]
    way, paint_speed = way[keep], paint_speed[keep]
    out = np.zeros(len(keep))
    if len(way) < 2:
        return out
    ss = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(way[:, :3], axis=0), axis=1))]
    spline = CubicSpline(ss, way[:, :2]) if len(way) > 2 else None
    d1 = spline(ss, 1) if spline is not None else np.repeat((way[1:2, :2] - way[:1, :2]) / ss[-1], 2, 0)
    d2 = spline(ss, 2) if spline is not None else np.zeros_like(d1)
    speed_per_s = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)        # canvas metres per path metre
    tangent = d1 / speed_per_s[:, None]
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed_per_s ** 3
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    with np.errstate(divide="ignore"):
        v_axis = np.min(np.where(np.abs(tangent) > 0, vmax / np.abs(tangent), np.inf), axis=1)
        v_curve = np.sqrt(box_reach(normal, amax) / kappa)
    limit = np.minimum(np.minimum(paint_speed, v_axis), v_curve)
    # v² may grow by at most 2·a_t per canvas metre, a_t the most tangential acceleration there.
    ds = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
    chord = np.diff(way[:, :2], axis=0) / np.maximum(ds, 1e-12)[:, None]
    a_t = np.maximum(box_reach(chord, amax), np.maximum(box_reach(tangent[:-1], amax), box_reach(tangent[1:], amax)))
    budget = np.r_[0.0, np.cumsum(2 * a_t * ds)]
    v2 = limit ** 2
    forward = budget + np.minimum.accumulate(v2 - budget)
    backward = (budget[-1] - budget) + np.minimum.accumulate((v2 - (budget[-1] - budget))[::-1])[::-1]
    out[np.flatnonzero(keep)] = np.sqrt(np.maximum(np.minimum(forward, backward), 0.0))
    # Repeated points take their first copy's speed.
    return out[np.maximum.accumulate(np.where(keep, np.arange(len(keep)), 0))]


def axis_travel_time(distance: np.ndarray, leave: np.ndarray, arrive: np.ndarray, vmax: float,
                     amax: float) -> np.ndarray:
    """Fewest seconds for one axis to cover ``distance`` ≥ 0, leaving at most ``leave`` and arriving
    at most ``arrive`` fast towards the goal (a speed against it only costs more), under |v| ≤ vmax,
    |a| ≤ amax: accelerate, cruise, brake. Faster ends only help (∂T/∂u = (u/v_peak − 1)/a ≤ 0)
    until one cannot be reached from the other over the distance, so both are first clamped to what
    the other allows. Vectorised."""
    d = np.asarray(distance, dtype=float)
    u0 = np.minimum(np.asarray(leave, dtype=float), vmax)
    u1 = np.minimum(np.asarray(arrive, dtype=float), vmax)
    u0 = np.minimum(u0, np.sqrt(u1 ** 2 + 2 * amax * d))
    u1 = np.minimum(u1, np.sqrt(u0 ** 2 + 2 * amax * d))
    peak = np.minimum(np.sqrt((2 * amax * d + u0 ** 2 + u1 ** 2) / 2), vmax)
    cruise = np.maximum(d - (2 * peak ** 2 - u0 ** 2 - u1 ** 2) / (2 * amax), 0.0)
    t = (2 * peak - u0 - u1) / amax + cruise / np.maximum(peak, 1e-12)
    return np.maximum(t, d / vmax)


def axis_gap_time(distance: np.ndarray, leave: np.ndarray, arrive: np.ndarray, vmax: float,
                  amax: float) -> np.ndarray:
    """Fewest seconds for one axis to cover ``distance`` ≥ 0 when its velocity towards the goal is at
    most ``leave`` at the start and at most ``arrive`` on arrival, either negative (heading away:
    the start of a U-turn, or arriving from beyond the goal). Heading away at w, it first stops —
    w / a at least, at least w² / 2a further back — and likewise before arriving, so the rest is the
    longer distance from rest (``axis_travel_time``)."""
    leave, arrive = np.asarray(leave, dtype=float), np.asarray(arrive, dtype=float)
    back_out, back_in = np.maximum(-leave, 0.0), np.maximum(-arrive, 0.0)
    longer = np.asarray(distance, dtype=float) + (back_out ** 2 + back_in ** 2) / (2 * amax)
    return (back_out + back_in) / amax + axis_travel_time(longer, np.maximum(leave, 0.0), np.maximum(arrive, 0.0),
                                                          vmax, amax)
