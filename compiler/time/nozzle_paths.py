"""Nozzle paths of single strokes: the waypoints the ``time`` pass parameterises.

A stroke is sprayed along its centreline at the standoff its width needs; between strokes the
nozzle travels spray off (``time.axis_moves``), so a stroke's path holds only paint. Where the
centreline bends more tightly than the axes can follow at the stroke's paint speed (v²·κ above
their acceleration), the path is rounded there, within a tolerance of the stroke's width: the
robot holds the speed, and so the film, a hair off the line, rather than slowing down and laying
more paint (``round_bends``). It is cut into pieces only where the nozzle cannot follow it at
speed at all: at a turn sharper than CORNER_DEG and, turning at cusps, at a bend still too tight
after rounding (``tight_splits``). There it either stops, spraying on through the stop (which lays
extra paint round the cusp), or turns with the valve shut: each piece is then painted like a stroke
of its own, entered and left at speed.
The stroke's first piece may start and its last may end at speed (the travel before and after it
brings and takes that speed). A dot is a dwell on its spot.

Waypoints are (x, y, z = standoff, τ = paint time along the canvas, ∫ ds / v_paint), spaced about
one TOPPRA grid step apart.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CORNER_DEG = 85.0   # a sharper turn between neighbouring waypoints (right-angle kinks too) is a cusp


@dataclass
class Piece:
    """One stretch of a stroke sprayed without stopping: waypoints (M, 4); whether it may start
    and end at speed (a stroke's own ends) or must be at rest there (a cusp)."""

    way: np.ndarray
    free_start: bool
    free_end: bool


@dataclass
class Dwell:
    """The nozzle stands still over a dot, spraying."""

    position: np.ndarray
    duration: float
    stroke: int


def stroke_waypoints(points: np.ndarray, widths: np.ndarray, standoff, paint_speed, grid_m: float) -> np.ndarray:
    """(M, 4) waypoints of a stroke, duplicates removed and straight runs densified to the grid."""
    return waypoints_and_widths(points, widths, standoff, paint_speed, grid_m)[:, :4]


def waypoints_and_widths(points: np.ndarray, widths: np.ndarray, standoff, paint_speed, grid_m: float) -> np.ndarray:
    """``stroke_waypoints`` with the width at each waypoint as a fifth column."""
    pts = np.column_stack([points, standoff(widths)])
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-7]
    pts, w = pts[keep], np.asarray(widths)[keep]
    if len(pts) >= 2:
        seg = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
        k = np.maximum(1, np.ceil(seg / grid_m).astype(int))
        f = np.concatenate([np.arange(1, m + 1) / m for m in k])
        a = np.repeat(np.arange(len(seg)), k)
        pts = np.vstack([pts[:1], pts[a] + f[:, None] * (pts[a + 1] - pts[a])])
        w = np.r_[w[0], w[a] + f * (w[a + 1] - w[a])]
    return np.column_stack([pts, paint_times(pts[:, :2], w, paint_speed), w])


BEND_ITERATIONS = 400     # smoothing sweeps at most; a bend spreads over about one more waypoint a sweep


def _lengths(d: np.ndarray) -> np.ndarray:
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


def bend_curvature(xy: np.ndarray) -> np.ndarray:
    """Curvature at each interior point of a polyline: that of the circle through it and its two
    neighbours (4·area / product of the three sides)."""
    ab, bc = xy[1:-1] - xy[:-2], xy[2:] - xy[1:-1]
    ac = ab + bc
    cross = np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    sides = _lengths(ab) * _lengths(bc) * _lengths(ac)
    return 2 * cross / np.maximum(sides, 1e-300)


def round_bends(xy: np.ndarray, most_curvature: np.ndarray, tolerance: np.ndarray) -> np.ndarray:
    """The polyline ``xy`` (ends fixed) with its bends tighter than ``most_curvature`` (per point)
    rounded: points there, and their neighbours, move halfway toward their neighbours' midpoint,
    sweep after sweep, so a kink spreads into an arc; no point moves further than its
    ``tolerance`` from where it was. Where that is not enough the bend stays tighter (the timing
    slows down there)."""
    if len(xy) < 3:
        return xy
    p = xy.astype(np.float64).copy()
    fixed, limit, tol = xy[1:-1], most_curvature[1:-1], tolerance[1:-1]
    move = np.zeros(len(xy) - 2, dtype=bool)
    for _ in range(BEND_ITERATIONS):
        over = bend_curvature(p) > limit
        if not over.any():
            break
        move[:] = over
        move[:-1] |= over[1:]
        move[1:] |= over[:-1]
        inner = p[1:-1] + 0.5 * ((p[:-2] + p[2:]) / 2 - p[1:-1]) * move[:, None]
        shift = inner - fixed
        inner = fixed + shift * np.minimum(1.0, tol / np.maximum(_lengths(shift), 1e-300))[:, None]
        if np.abs(inner - p[1:-1]).max() <= 1e-9:
            break
        p[1:-1] = inner
    return p


def paint_times(way_xy: np.ndarray, widths: np.ndarray, paint_speed) -> np.ndarray:
    """τ at each waypoint: ∫ ds / v_paint from the first."""
    ds = np.linalg.norm(np.diff(way_xy, axis=0), axis=1)
    return np.r_[0.0, np.cumsum(ds / paint_speed((widths[1:] + widths[:-1]) / 2))] if len(ds) else np.zeros(1)


def is_dot(way: np.ndarray) -> bool:
    return len(way) < 2 or (way[-1, 3] < 1e-9 and np.linalg.norm(way[-1, :3] - way[0, :3]) < 1e-6)


def corner_splits(way: np.ndarray) -> list[int]:
    """Waypoints where the path turns by more than CORNER_DEG: the nozzle stops there, spraying."""
    d = np.diff(way[:, :2], axis=0)
    d = d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    cos = np.einsum("ij,ij->i", d[:-1], d[1:])
    return [int(i) + 1 for i in np.flatnonzero(cos < math.cos(math.radians(CORNER_DEG)))]


def stroke_pieces(index: int, points: np.ndarray, widths: np.ndarray, standoff, paint_speed, dwell_s,
                  grid_m: float, turn_at_cusps: bool = False, curve_accel: float = math.inf,
                  bend_tolerance: float = 0.0) -> list:
    """A stroke (centreline points and widths in painting direction) as a dwell (a dot: standing
    ``dwell_s(width)`` seconds, long enough to lay its film) or as pieces cut at its cusps: each
    stopping there, spraying, or (``turn_at_cusps``) each entered and left at speed, the valve
    shut while the nozzle turns between them. Inside a piece, bends that need more than
    ``curve_accel`` (m/s²) at the paint speed are rounded, by at most ``bend_tolerance`` × the
    width there."""
    way = waypoints_and_widths(points, widths, standoff, paint_speed, grid_m)
    if is_dot(way):
        return [Dwell(way[0, :3].copy(), float(dwell_s(float(np.max(widths)))), index)]
    cuts = [0] + corner_splits(way) + [len(way) - 1]
    spans = [(a, b, None) for a, b in zip(cuts[:-1], cuts[1:])]
    if turn_at_cusps:
        spans = [part for a, b, _ in spans
                 for part in tight_splits(way, a, b, paint_speed, curve_accel, bend_tolerance)]
    last = len(spans) - 1
    return [Piece(done if done is not None else rounded(way[a:b + 1], paint_speed, curve_accel, bend_tolerance),
                  turn_at_cusps or k == 0, turn_at_cusps or k == last)
            for k, (a, b, done) in enumerate(spans)]


SPLIT_CURVATURE = 1.2   # with turns at cusps, a bend still this much tighter than its paint speed allows
                        # after rounding is a cusp too: the nozzle turns there instead of slowing down
SPLIT_MIN_STEPS = 3     # ... but no piece shorter than this many waypoint steps is cut off
SPLIT_MOST = 12         # ... and no stroke is cut into more pieces than this


def tight_splits(way: np.ndarray, a: int, b: int, paint_speed, curve_accel: float, bend_tolerance: float,
                 budget: int = SPLIT_MOST) -> list[tuple[int, int, np.ndarray | None]]:
    """The piece way[a..b] cut, in order, at its bends that rounding cannot bring within
    SPLIT_CURVATURE × the curvature its paint speed holds: each cut at the tightest such bend,
    then each side in turn. Each part comes with its rounded waypoints where they were worked out."""
    if budget <= 1 or b - a < 2 * SPLIT_MIN_STEPS or not math.isfinite(curve_accel):
        return [(a, b, None)]
    piece = rounded(way[a:b + 1], paint_speed, curve_accel, bend_tolerance)
    excess = bend_curvature(piece[:, :2]) * paint_speed(way[a + 1:b, 4]) ** 2 / curve_accel
    excess[:SPLIT_MIN_STEPS - 1] = 0.0
    excess[len(excess) - SPLIT_MIN_STEPS + 1:] = 0.0
    j = int(np.argmax(excess))
    if excess[j] <= SPLIT_CURVATURE:
        return [(a, b, piece)]
    cut = a + 1 + j
    left = tight_splits(way, a, cut, paint_speed, curve_accel, bend_tolerance, budget // 2)
    return left + tight_splits(way, cut, b, paint_speed, curve_accel, bend_tolerance, budget - len(left))


def rounded(way: np.ndarray, paint_speed, curve_accel: float, bend_tolerance: float) -> np.ndarray:
    """A piece's (M, 5) waypoints as (M, 4) x, y, z, τ, with its too-tight bends rounded and τ
    measured along the rounded path."""
    if bend_tolerance <= 0 or not math.isfinite(curve_accel) or len(way) < 3:
        return way[:, :4]
    width = way[:, 4]
    xy = round_bends(way[:, :2], curve_accel / paint_speed(width) ** 2, bend_tolerance * width)
    return np.column_stack([xy, way[:, 2], paint_times(xy, width, paint_speed)])
