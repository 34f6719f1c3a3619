"""Nozzle paths of single strokes: the waypoints the ``time`` pass parameterises.

A stroke is sprayed along its centreline at the standoff its width needs; between strokes the
nozzle travels spray off (``time.axis_moves``), so a stroke's path holds only paint. It is cut into
pieces only where the nozzle cannot follow it at speed: at a turn sharper than CORNER_DEG. There it
either stops, spraying on through the stop (which lays extra paint round the cusp), or turns with
the valve shut: each piece is then painted like a stroke of its own, entered and left at speed.
The stroke's first piece may start and its last may end at speed (the travel before and after it
brings and takes that speed). A dot is a dwell on its spot.

Waypoints are (x, y, z = standoff, τ = paint time along the canvas, ∫ ds / v_paint), spaced about
one TOPPRA grid step apart.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CORNER_DEG = 85.0   # a sharper turn between neighbouring waypoints (right-angle kinks too) is a cusp: stop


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
    ds = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    tau = np.r_[0.0, np.cumsum(ds / paint_speed((w[1:] + w[:-1]) / 2))] if len(ds) else np.zeros(1)
    return np.column_stack([pts, tau])


def is_dot(way: np.ndarray) -> bool:
    return len(way) < 2 or (way[-1, 3] < 1e-9 and np.linalg.norm(way[-1, :3] - way[0, :3]) < 1e-6)


def corner_splits(way: np.ndarray) -> list[int]:
    """Waypoints where the path turns by more than CORNER_DEG: the nozzle stops there, spraying."""
    d = np.diff(way[:, :2], axis=0)
    d = d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    cos = np.einsum("ij,ij->i", d[:-1], d[1:])
    return [int(i) + 1 for i in np.flatnonzero(cos < math.cos(math.radians(CORNER_DEG)))]


def stroke_pieces(index: int, points: np.ndarray, widths: np.ndarray, standoff, paint_speed, dwell_s,
                  grid_m: float, turn_at_cusps: bool = False) -> list:
    """A stroke (centreline points and widths in painting direction) as a dwell (a dot: standing
    ``dwell_s(width)`` seconds, long enough to lay its film) or as pieces cut at its cusps: each
    stopping there, spraying, or (``turn_at_cusps``) each entered and left at speed, the valve
    shut while the nozzle turns between them."""
    way = stroke_waypoints(points, widths, standoff, paint_speed, grid_m)
    if is_dot(way):
        return [Dwell(way[0, :3].copy(), float(dwell_s(float(np.max(widths)))), index)]
    cuts = [0] + corner_splits(way) + [len(way) - 1]
    last = len(cuts) - 2
    return [Piece(way[a:b + 1], turn_at_cusps or k == 0, turn_at_cusps or k == last)
            for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:]))]
