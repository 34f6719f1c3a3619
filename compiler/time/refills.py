"""Where a can runs out: full cans put in so that none runs dry, never inside a stroke.

A can holds ``machine.can_capacity_ml`` of sprayable paint, and each stroke sprays the cap's flow
for as long as its valve is open. Every load of a can (a can change, or a swap into a slot) may
put in a full one at no extra cost: a can that would not last until the next load of its colour is
replaced there. A can that runs out within a run of its strokes is swapped for a full one between
two strokes, at the last boundary before it would run dry: every such swap costs the same can
change, so the latest one leaves the least paint unused. Doing both that way needs the fewest
extra swaps: a run that starts with more paint never needs more swaps inside it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError

SLACK = 1e-12
"""Volume (m³) below which a can counts as not yet run out (rounding of the sums)."""


@dataclass(frozen=True)
class Refills:
    """Per piece gap (the piece index it comes before): ``at_loads`` where a can change already
    stops and a full can goes in instead of the partly used one, ``between`` where the robot stops
    between two strokes of one can to swap in a full one."""

    at_loads: frozenset[int]
    between: frozenset[int]

    @property
    def count(self) -> int:
        return len(self.at_loads) + len(self.between)


def piece_volumes(durations: list[float], flow_m3_s: float, period_s: float) -> np.ndarray:
    """The most paint each piece can spray: flow × (its valve-open time + one control period),
    what its samples lay wherever the clock cuts them."""
    return flow_m3_s * (np.asarray(durations, dtype=float) + period_s)


def plan_refills(paint: np.ndarray, stroke: np.ndarray, volume: np.ndarray, loads: set[int],
                 capacity_m3: float) -> Refills:
    """Full cans for the pieces in painting order (``paint``, ``stroke`` and sprayed ``volume``
    per piece; ``loads`` the pieces whose can is loaded just before them)."""
    n = len(paint)
    units = [k for k in range(n) if k == 0 or stroke[k] != stroke[k - 1] or paint[k] != paint[k - 1]]
    ends = units[1:] + [n]
    use = np.array([volume[a:b].sum() for a, b in zip(units, ends)])
    too_big = [int(stroke[a]) for a, u in zip(units, use) if u > capacity_m3 + SLACK]
    if too_big:
        raise SaypaintError(f"{len(too_big)} stroke(s) spray more than a can holds ({capacity_m3 * 1e6:g} mL; "
                            f"first: stroke {too_big[0]})",
                            "raise machine.can_capacity_ml, or lower motion.film_um so strokes need less paint")
    unit_paint = paint[np.array(units, dtype=np.int64)] if units else np.zeros(0, dtype=np.int64)
    loaded = [k in loads for k in units]
    until_next_load = np.zeros(len(units))
    pending: dict[int, float] = {}
    for u in range(len(units) - 1, -1, -1):              # the paint each load's can must last for
        p = int(unit_paint[u])
        pending[p] = pending.get(p, 0.0) + use[u]
        if loaded[u]:
            until_next_load[u] = pending[p]
            pending[p] = 0.0
    left: dict[int, float] = {}
    at_loads, between = set(), set()
    for u, k in enumerate(units):
        p = int(unit_paint[u])
        if p not in left:
            left[p] = capacity_m3
        elif loaded[u] and left[p] < until_next_load[u] - SLACK:
            left[p] = capacity_m3
            at_loads.add(k)
        if use[u] > left[p] + SLACK:
            left[p] = capacity_m3
            between.add(k)
        left[p] -= use[u]
    return Refills(frozenset(at_loads), frozenset(between))


def can_numbers(t: np.ndarray, paint: np.ndarray, events: list[tuple[float, int]]) -> np.ndarray:
    """Per sample, which can of its colour is in use (0: the first), given (time, paint) where a
    full can of that paint goes in."""
    out = np.zeros(len(t), dtype=np.int64)
    for p in sorted({p for _, p in events}):
        times = np.sort([when for when, q in events if q == p])
        mine = paint == p
        out[mine] = np.searchsorted(times, t[mine], side="right")
    return out
