"""A can change's travel when every axis must stand still at once: the nozzle waits for the swap.

``analysis.rest_times.axis_rest_gap_time`` lets each axis come to rest at its own moment; the arm stands
still at the safe standoff while the can is swapped (the time pass's model), so x, y and z rest
together, z at the top: the move is a leg to rest of T₁, at least every axis's own time to its
rest point, then a leg of T₂ from there, at least every axis's own time onwards. For axis k, the
rest points reachable in T₁ form an interval (coming to rest as far ahead or behind as possible:
flat out one way, then braking), so its second leg needs at least φ_k(T₁), the least of g₂ (the
fastest from rest at p to the goal) over that interval — at its ends or where g₂ has its kinks,
since g₂ is concave between them and grows beyond. φ_k only falls as T₁ grows, so over
[T_i, T_{i+1}] the move takes at least T_i + max(z₂, φ_x(T_{i+1}), φ_y(T_{i+1})): a grid of T₁
gives a lower bound, refined around its best cells.
"""
from __future__ import annotations

import numpy as np

from saypaint.compiler.analysis.rest_times import fewest_stop_time
from saypaint.compiler.time.axis_moves import stopping_point

COARSE_CELLS = 300     # first-leg durations searched: this many cells over SPAN_S ...
SPAN_S = 1.5           # ... (past it, the rest of the range at once) ...
REFINED = 3            # ... then this many best cells each split into FINE_CELLS
FINE_CELLS = 32


def farthest_rest(duration, lo, hi, vmax: float, amax: float) -> np.ndarray:
    """Farthest ahead one axis can stand still within ``duration``, moving at a speed in [lo, hi]
    towards the goal at the start (the fastest in it that can stop in time): flat out ahead to a
    peak (cruising at vmax if the peak would pass it), then braking. NaN where none can stop."""
    u = np.minimum(hi, amax * duration)
    u = np.where((u >= lo) & (u >= -amax * duration), u, np.nan)
    peak = np.minimum((amax * duration + u) / 2, vmax)
    cruise = np.maximum(duration - (2 * peak - u) / amax, 0.0)
    return (peak ** 2 - u ** 2) / (2 * amax) + peak ** 2 / (2 * amax) + peak * cruise


class SecondLeg:
    """φ(T₁) for one axis of G moves: the least time from rest anywhere its first leg can stop
    within T₁ on to the goal at ``distance`` ≥ 0, leaving at a speed towards the goal in ``leave``
    and arriving at one in ``arrive`` ((lo, hi) each, (G,) arrays)."""

    def __init__(self, distance, leave: tuple, arrive: tuple, vmax: float, amax: float):
        self.vmax, self.amax = vmax, amax
        self.d = np.asarray(distance, dtype=float)[:, None]
        self.u_lo, self.u_hi = (np.clip(np.asarray(x, dtype=float), -vmax, vmax)[:, None] for x in leave)
        self.w_lo, self.w_hi = (np.clip(-np.asarray(x, dtype=float), -vmax, vmax)[:, None] for x in arrive[::-1])
        self.kinks = np.concatenate([stopping_point(self.d, self.w_lo, amax), stopping_point(self.d, self.w_hi, amax),
                                     np.where((self.w_lo <= 0) & (self.w_hi >= 0), self.d, np.nan)], axis=1)
        self.kink_times = np.where(np.isnan(self.kinks), np.inf, self.g2(np.nan_to_num(self.kinks)))
        holds_rest = (self.u_lo[:, 0] <= 0) & (self.u_hi[:, 0] >= 0)
        self.first_rest = np.where(holds_rest, 0.0,
                                   np.minimum(np.abs(self.u_lo[:, 0]), np.abs(self.u_hi[:, 0])) / amax)

    def g2(self, p: np.ndarray) -> np.ndarray:
        """(G, K): from rest at p to the goal (time reversed: from the goal to rest at p)."""
        return fewest_stop_time(p - self.d, self.w_lo, self.w_hi, self.vmax, self.amax)

    def least(self) -> np.ndarray:
        """φ as T₁ grows without end: the least of g₂ anywhere (at a kink)."""
        return self.kink_times.min(axis=1)

    def __call__(self, first: np.ndarray) -> np.ndarray:
        """(G, K) φ at first-leg durations ``first``; inf where the first leg cannot stop yet."""
        ahead = farthest_rest(first, self.u_lo, self.u_hi, self.vmax, self.amax)
        behind = -farthest_rest(first, -self.u_hi, -self.u_lo, self.vmax, self.amax)
        ok = np.isfinite(ahead) & np.isfinite(behind)
        ahead, behind = np.where(ok, ahead, 0.0), np.where(ok, behind, 0.0)
        best = np.minimum(self.g2(ahead), self.g2(behind))
        for k in range(self.kinks.shape[1]):
            p = self.kinks[:, k:k + 1]
            inside = (p >= behind) & (p <= ahead)
            best = np.where(inside, np.minimum(best, self.kink_times[:, k:k + 1]), best)
        return np.where(ok, best, np.inf)


def common_rest_time(legs: list[SecondLeg], z_up, z_down) -> np.ndarray:
    """Fewest seconds for moves whose axes (``legs``, one SecondLeg each, and z: ``z_up`` to rest at
    the top, ``z_down`` from it) must all stand still at one moment: min over the first leg's
    duration T₁ ≥ every axis's own least time to rest of T₁ + max(z_down, φ_k(T₁))."""
    z_up, z_down = np.asarray(z_up, dtype=float), np.asarray(z_down, dtype=float)
    start = np.maximum.reduce([z_up] + [leg.first_rest for leg in legs])
    floor = np.maximum.reduce([z_down] + [leg.least() for leg in legs])

    def lower(lo, width, cells):
        """Per move, the bound on each of ``cells`` cells of ``width`` from ``lo``: T_i + max φ(T_{i+1})."""
        t = lo[:, None] + width[:, None] * np.arange(cells + 1)[None, :]
        second = np.maximum.reduce([np.broadcast_to(z_down[:, None], t.shape)] + [leg(t) for leg in legs])
        return t[:, :-1] + second[:, 1:]

    width = np.full(len(start), SPAN_S / COARSE_CELLS)
    coarse = lower(start, width, COARSE_CELLS)
    tail = start + SPAN_S + floor                          # T₁ beyond the span: at least this
    best_cells = np.argsort(coarse, axis=1, kind="stable")[:, :REFINED]
    rows = np.arange(len(start))[:, None]
    others = coarse.copy()
    others[rows, best_cells] = np.inf
    refined = [lower(start + best_cells[:, r] * width, width / FINE_CELLS, FINE_CELLS).min(axis=1)
               for r in range(best_cells.shape[1])]
    return np.minimum.reduce([tail, others.min(axis=1)] + refined)
