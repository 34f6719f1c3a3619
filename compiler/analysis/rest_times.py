"""The fewest seconds one axis needs to come to rest, and to cover a gap with a rest on the way.

At a can change the arm stands still while the can is swapped, so there each axis must come to
rest between the two strokes: the travel term of the duration's lower bound at a change.
"""
from __future__ import annotations

import numpy as np

from saypaint.compiler.time.axis_moves import stopping_point


def axis_stop_time(target: np.ndarray, speed: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """Fewest seconds for one axis moving at ``speed`` (signed) to come to rest at ``target``
    (signed, from where it is now): flat out one way to a peak, flat out back to rest (cruising at
    vmax if the peak would pass it). Going on past where braking at once stops (σ = +1) or turning
    back short of it (σ = −1), the peak is √(u²/2 + aσp)."""
    p, u = np.asarray(target, dtype=float), np.asarray(speed, dtype=float)
    sigma = np.where(p >= stopping_point(0.0, u, amax), 1.0, -1.0)
    peak2 = np.maximum(u ** 2 / 2 + amax * sigma * p, 0.0)
    peak = np.sqrt(peak2)
    capped = (2 * vmax - sigma * u) / amax + (peak2 - vmax ** 2) / (amax * vmax)
    return np.where(peak <= vmax, (2 * peak - sigma * u) / amax, capped)


def fewest_stop_time(target: np.ndarray, lo: np.ndarray, hi: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """``axis_stop_time`` at the best speed in [lo, hi]: it falls with the speed until braking at
    once stops exactly at the target (u* = ±√(2a|p|)) and rises after, so that speed, clipped."""
    best = np.clip(np.sign(target) * np.sqrt(2 * amax * np.abs(target)), lo, hi)
    return axis_stop_time(target, best, vmax, amax)


def axis_rest_gap_time(distance: np.ndarray, leave: tuple, arrive: tuple, vmax: float, amax: float) -> np.ndarray:
    """Fewest seconds for one axis to cover ``distance`` ≥ 0 when it must come to rest somewhere on
    the way (a can change), its velocity towards the goal at the start anywhere in ``leave`` =
    (lo, hi) and on arrival anywhere in ``arrive`` = (lo, hi). With the stop at p, the time is
    g₁(p) + g₂(p): coming to rest at p, and (time reversed) from the goal to rest at p, each at its
    best end speed. Each is concave in p between the points where braking at once from an end of
    its speed range stops, and 0 where the range holds 0 (there it is √(2|p|/a)); so the sum is
    concave between all of those points and grows beyond them, and its least value is at one of
    them."""
    d = np.asarray(distance, dtype=float)
    u_lo, u_hi = (np.clip(np.asarray(x, dtype=float), -vmax, vmax) for x in leave)
    w_lo, w_hi = (np.clip(-np.asarray(x, dtype=float), -vmax, vmax) for x in arrive[::-1])  # reversed time
    candidates = [stopping_point(0.0, u_lo, amax), stopping_point(0.0, u_hi, amax),
                  np.where((u_lo <= 0) & (u_hi >= 0), 0.0, np.nan),
                  stopping_point(d, w_lo, amax), stopping_point(d, w_hi, amax),
                  np.where((w_lo <= 0) & (w_hi >= 0), d, np.nan)]
    best = np.full(d.shape, np.inf)
    for p in candidates:
        p = np.broadcast_to(p, d.shape)
        t = fewest_stop_time(p, u_lo, u_hi, vmax, amax) + fewest_stop_time(p - d, w_lo, w_hi, vmax, amax)
        best = np.where(np.isnan(p), best, np.minimum(best, t))
    return best
