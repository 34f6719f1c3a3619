"""Nozzle paths for one can's batch of strokes: waypoints the ``time`` pass parameterises.

Within a batch the nozzle does not stop between strokes: each stroke's end is joined to the next
stroke's start by a connector — a cubic Bézier leaving along the end tangent and arriving along the
start tangent (so the path stays tangent-continuous and the nozzle can enter a stroke already at
paint speed, spraying an even film from its first millimetre), lifted by ``retract_m`` above the
higher standoff in the middle and lowered back smoothly (zero vertical slope and curvature at both
ends). The
path is cut into rest-to-rest pieces only where the nozzle must stop: at a turn sharper than
CORNER_DEG inside a stroke (spraying on through the stop) and at dots (a dwell on the spot).

Waypoints are (x, y, z = standoff, τ = paint time along the canvas, ∫ ds / v_paint), spaced about
one TOPPRA grid step apart; each interval between two waypoints belongs to a stroke or to travel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CORNER_DEG = 85.0   # a sharper turn between neighbouring waypoints (right-angle kinks too) is a cusp: stop
HANDLE_MIN_M, HANDLE_MAX_M = 0.005, 0.05  # connector turns' tangent handles: room to turn, bounded overshoot
LEAD_MAX_M = 0.08                          # longest straight lead out of or into a stroke


@dataclass
class Piece:
    """One rest-to-rest motion: waypoints (M, 4), the stroke of each interval (−1: travel) and the
    connectors' lifts as rows (first waypoint, last waypoint, z at both, safe z)."""

    way: np.ndarray
    stroke: np.ndarray
    lifts: np.ndarray


def lift_profile(u: np.ndarray, z0, z1, safe, order: int = 0) -> np.ndarray:
    """Standoff along a connector at u ∈ [0, 1] (or its u-derivative of ``order``): smootherstep from
    z0 to z1 plus a bump 64·(u(1−u))³ up to ``safe``; slope and curvature vanish at both ends."""
    base = [z0 + (z1 - z0) * u ** 3 * (10 - 15 * u + 6 * u * u),
            (z1 - z0) * 30 * u * u * (1 - u) ** 2,
            (z1 - z0) * 60 * u * (1 - u) * (1 - 2 * u)]
    v = u * (1 - u)
    bump = [64 * v ** 3, 192 * v * v * (1 - 2 * u), 192 * (2 * v * (1 - 2 * u) ** 2 - 2 * v * v)]
    if order == 0:
        return base[0] + (safe - base[0]) * bump[0]
    if order == 1:
        return base[1] * (1 - bump[0]) + (safe - base[0]) * bump[1]
    return base[2] * (1 - bump[0]) - 2 * base[1] * bump[1] + (safe - base[0]) * bump[2]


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


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else fallback


def turn_share(tangent: np.ndarray, chord: np.ndarray) -> float:
    """How much of a lead a connector needs: 0 when the stroke's tangent points along the chord
    between the strokes (the nozzle flies on), 1 from a right-angle turn on."""
    n = float(np.linalg.norm(chord))
    if n < 1e-9:
        return 1.0
    return float(min(1.0, 1.0 - np.dot(tangent, chord) / n))


def _straight(p: np.ndarray, q: np.ndarray, length: float, grid_m: float) -> np.ndarray:
    """Points about a grid step apart from just after p to q, ``length`` apart (none for 0)."""
    if length <= 0:
        return np.zeros((0, 2))
    m = max(1, math.ceil(length / grid_m))
    return p + np.outer(np.arange(1, m + 1) / m, q - p)


def connector(a: np.ndarray, ta: np.ndarray, b: np.ndarray, tb: np.ndarray, retract_m: float, grid_m: float,
              lead_out: float, lead_in: float, lead_share: float) -> np.ndarray:
    """Waypoints strictly between stroke end ``a`` (leaving along unit ``ta``) and start ``b``
    (arriving along ``tb``), τ held (no paint laid): straight on along ``ta`` for ``lead_out``, a
    cubic Bézier turn, and straight along ``tb`` for ``lead_in`` — room to slow after a stroke and to
    be back at paint speed before the next where the connector turns (each lead at most
    ``lead_share`` × the gap, shortened by ``turn_share``) — lifted to ``retract_m`` above the higher
    standoff."""
    d = float(np.linalg.norm(b[:2] - a[:2]))
    out_len, in_len = (min(lead, lead_share * d) * turn_share(t, b[:2] - a[:2]) for lead, t in ((lead_out, ta), (lead_in, tb)))
    p_out, p_in = a[:2] + ta * out_len, b[:2] - tb * in_len
    h = min(max(0.4 * float(np.linalg.norm(p_in - p_out)), HANDLE_MIN_M), HANDLE_MAX_M)
    ctrl = np.array([p_out, p_out + ta * h, p_in - tb * h, p_in])
    k = max(8, int(math.ceil(float(np.linalg.norm(np.diff(ctrl, axis=0), axis=1).sum()) / grid_m)))
    u = np.arange(0, k + 1) / k
    turn = np.stack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u ** 2 * (1 - u), u ** 3], axis=1) @ ctrl
    parts = [_straight(a[:2], p_out, out_len, grid_m), turn[1:], _straight(p_in, b[:2], in_len, grid_m)]
    xy = np.vstack(parts)[:-1]                       # b itself is the next stroke's first waypoint
    arc = np.cumsum(np.linalg.norm(np.diff(np.vstack([a[:2], xy, b[:2]]), axis=0), axis=1))
    frac = arc[:-1] / max(arc[-1], 1e-12)
    z = lift_profile(frac, a[2], b[2], max(a[2], b[2]) + retract_m)
    return np.column_stack([xy, z, np.full(len(xy), a[3])])


class _Builder:
    """Accumulates waypoints of the current piece and cuts pieces where the nozzle stops."""

    def __init__(self):
        self.out: list = []
        self.way: list[np.ndarray] = []
        self.stroke: list[np.ndarray] = []
        self.lifts: list[tuple] = []

    @property
    def count(self) -> int:
        return sum(len(w) for w in self.way)

    @property
    def tau(self) -> float:
        return float(self.way[-1][-1, 3]) if self.way else 0.0

    def add(self, way: np.ndarray, stroke: int) -> None:
        """Append waypoints; the intervals leading to them belong to ``stroke``."""
        if self.way:
            self.stroke.append(np.full(len(way), stroke))
        else:
            self.stroke.append(np.full(len(way) - 1, stroke))
        self.way.append(way)

    def cut(self) -> None:
        if self.count >= 2:
            self.out.append(Piece(np.vstack(self.way), np.concatenate(self.stroke).astype(np.int64),
                                  np.array(self.lifts, dtype=float).reshape(-1, 5)))
        last = self.way[-1][-1:] if self.way else None
        self.reset()
        if last is not None:
            self.way, self.stroke = [last], [np.zeros(0, dtype=np.int64)]

    def reset(self) -> None:
        self.way, self.stroke, self.lifts = [], [], []


def lead_length(way: np.ndarray, at_end: bool, speed_cap: float, accel: float) -> float:
    """Straight run that brakes from (or reaches) the stroke's paint speed at its end (start)."""
    i = -1 if at_end else 0
    j = -2 if at_end else 1
    ds, dtau = float(np.linalg.norm(way[i, :2] - way[j, :2])), abs(float(way[i, 3] - way[j, 3]))
    v = min(ds / dtau if dtau > 0 else speed_cap, speed_cap)
    return min(v * v / (2 * accel), LEAD_MAX_M)


def batch_pieces(strokes: list[tuple[int, np.ndarray, np.ndarray]], standoff, paint_speed, film_m: float,
                 flow_m3_s: float, retract_m: float, grid_m: float, speed_cap: float, accel: float,
                 lead_share: float) -> list:
    """Pieces and dwells for strokes (index, centreline points, widths) painted one after another
    with one can, in their painting directions. The first piece starts at rest a run-in behind the
    first stroke's start (long enough to reach its paint speed, spray off); the last ends at rest a
    run-out past the last stroke's end — so even a can's first and last strokes are sprayed at paint
    speed from end to end. Connectors' straight leads are sized for ``accel`` (m/s²) and paint
    speeds up to ``speed_cap`` (m/s), each at most ``lead_share`` × the gap it bridges."""
    b = _Builder()
    end, tangent = None, None                     # where the nozzle is and which way it heads
    lead_out = 0.0

    def join(target: np.ndarray, arrive: np.ndarray, lead_in: float = 0.0) -> None:
        """Travel from ``end`` to ``target`` (whose τ is set here), arriving along ``arrive``."""
        if not b.way:                              # after a stop: this piece starts at rest at ``end``
            here = end.copy()
            here[3] = 0.0
            b.add(here[None], -1)
        target[3] = b.tau
        a, first = b.way[-1][-1], b.count - 1
        b.add(connector(a, tangent if tangent is not None else arrive, target, arrive, retract_m, grid_m,
                        lead_out if tangent is not None else 0.0, lead_in, lead_share), -1)
        b.add(target[None], -1)
        b.lifts.append((first, b.count - 1, a[2], target[2], max(a[2], target[2]) + retract_m))

    for index, points, widths in strokes:
        way = stroke_waypoints(points, widths, standoff, paint_speed, grid_m)
        if is_dot(way):
            spot = way[0].copy()
            if end is not None:
                fallback = tangent if tangent is not None else np.array([1.0, 0.0])
                join(spot, _unit(spot[:2] - end[:2], fallback))
                b.cut()
            b.reset()
            w = float(np.max(widths))
            b.out.append(Dwell(spot[:3], film_m * math.pi * (w / 2) ** 2 / flow_m3_s, index))
            end, tangent = spot, None
            continue
        way = way.copy()
        start_t = _unit(way[1, :2] - way[0, :2], np.array([1.0, 0.0]))
        if end is not None:
            first = way[0].copy()
            join(first, start_t, lead_length(way, False, speed_cap, accel))
            way[:, 3] += first[3]
        else:                                      # run in from rest, spray off, reaching paint speed
            run_in = lead_length(way, False, speed_cap, accel)
            start = way[0].copy()
            start[:2] -= start_t * run_in
            b.add(np.vstack([start[None], _lead(start, way[0], run_in, grid_m)[:-1]]), -1)
            b.add(way[:1], -1)
        prev = 0
        for c in corner_splits(way) + [len(way) - 1]:
            b.add(way[prev + 1:c + 1], index)
            if c != len(way) - 1:
                b.cut()
            prev = c
        end = way[-1]
        tangent = _unit(way[-1, :2] - way[-2, :2], start_t)
        lead_out = lead_length(way, True, speed_cap, accel)
    if tangent is not None and b.way:              # run out to rest, spray off
        stop = end.copy()
        stop[:2] += tangent * lead_out
        b.add(_lead(end, stop, lead_out, grid_m), -1)
    b.cut()
    return b.out


def _lead(p: np.ndarray, q: np.ndarray, length: float, grid_m: float) -> np.ndarray:
    """Waypoints (x, y, z, τ) about a grid step apart from just after p to q along a straight
    run-in or run-out at p's standoff, τ held (none for length 0)."""
    xy = _straight(p[:2], q[:2], length, grid_m)
    return np.column_stack([xy, np.full(len(xy), p[2]), np.full(len(xy), p[3])])
