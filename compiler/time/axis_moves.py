"""Time-optimal travel between two moving states, every axis a double integrator.

Spray off, the nozzle leaves a stroke with the velocity the stroke ends at and must reach the next
stroke's start with the velocity that stroke starts at. Each axis obeys |v| ≤ v_max, |a| ≤ a_max
on its own, so its motions of a given duration T reach an interval of distances (linear dynamics,
convex bounds), whose ends are "accelerate flat out to a cruise speed v_c, cruise, accelerate flat
out to the arrival speed" with v_c as high / as low as T allows; every distance in between is that
same three-phase profile with v_c in between (the distance grows with v_c). So a move takes the
first duration every axis can make, from the slowest axis's own minimum on — the set of durations
one axis can make can have a gap (after a short hop, arriving fast needs either no time at all or
a loop), which the search steps over. z rises to the safe standoff, stops there (the top of the
lift), waits while x and y finish, and comes down; a move never takes less than that.
"""
from __future__ import annotations

import numpy as np

BISECTIONS = 60      # root finding on the reach curves: to 2⁻⁶⁰ of the bracket


def _distance(vc, T, v0, v1, amax):
    """Distance of accelerate → cruise at ``vc`` → accelerate in total time T (phases at ±amax)."""
    return vc * T - (vc - v0) * np.abs(vc - v0) / (2 * amax) + (v1 - vc) * np.abs(v1 - vc) / (2 * amax)


def _cruise_range(T, v0, v1, vmax, amax):
    """Lowest and highest cruise speed whose two acceleration phases fit in T."""
    return np.maximum(-vmax, (v0 + v1 - amax * T) / 2), np.minimum(vmax, (v0 + v1 + amax * T) / 2)


def feasible(T, d, v0, v1, vmax, amax):
    """Whether one axis can cover ``d`` in exactly T, leaving at v0 and arriving at v1 (vectorised)."""
    lo, hi = _cruise_range(T, v0, v1, vmax, amax)
    tol = 1e-12 + 1e-9 * np.abs(d)
    return ((amax * T >= np.abs(v1 - v0) - 1e-12) & (_distance(lo, T, v0, v1, amax) <= d + tol)
            & (_distance(hi, T, v0, v1, amax) >= d - tol))


def surely_feasible(d, v0, v1, vmax, amax):
    """A duration that always works: stop, cross from rest to rest, start (any longer one works too,
    standing still longer in the middle)."""
    stop0, go1 = v0 * np.abs(v0) / (2 * amax), v1 * np.abs(v1) / (2 * amax)
    rest = np.abs(d - stop0 - go1)
    cross = np.where(rest <= vmax * vmax / amax, 2 * np.sqrt(rest / amax), rest / vmax + vmax / amax)
    return np.abs(v0) / amax + cross + np.abs(v1) / amax


def _signed_reach(T, v0, v1, vmax, amax, sign: float):
    """The most distance reachable in T (sign +1), or minus the least (sign −1): both then read
    "too short" below the target and are convex in T."""
    lo, hi = _cruise_range(T, v0, v1, vmax, amax)
    return sign * _distance(hi if sign > 0 else lo, T, v0, v1, amax)


def _root(f, lo, hi, target, rising: bool):
    """Where the monotone f crosses ``target`` inside [lo, hi] (vectorised bisection)."""
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        above = f(mid) >= target
        past = above if rising else ~above
        lo, hi = np.where(past, lo, mid), np.where(past, mid, hi)
    return hi


def infeasible_spans(d, v0, v1, vmax, amax):
    """Durations one axis cannot make, beyond T₀ = |v1 − v0| / a: at most two open spans (lo, hi).
    The most distance reachable in T is convex in T (its slope is the highest cruise speed, which
    grows with T) and the least is concave, so "too short" and "too long" are one span each: where
    the convex curve dips below the target, between its falling and its rising crossing."""
    d, v0, v1 = (np.asarray(x, float) for x in (d, v0, v1))
    t0 = np.abs(v1 - v0) / amax
    t_hi = np.maximum(surely_feasible(d, v0, v1, vmax, amax), t0)
    tol = 1e-12 + 1e-9 * np.abs(d)
    spans = []
    for sign in (1.0, -1.0):
        def reach(T, sign=sign):
            return _signed_reach(T, v0, v1, vmax, amax, sign)
        target = sign * d
        bottom = np.clip(-sign * (v0 + v1) / amax, t0, t_hi)     # where the curve's slope crosses 0
        short = reach(bottom) < target - tol
        starts_short = reach(t0) < target - tol
        lo = np.where(starts_short, t0 - 1.0, _root(reach, t0.copy(), bottom.copy(), target, rising=False))
        hi = _root(reach, bottom.copy(), t_hi.copy(), target, rising=True)
        spans.append((np.where(short, lo, -np.inf), np.where(short, hi, -np.inf)))
    return t0, spans


def sync_time(d, v0, v1, vmax, amax, t_from):
    """First duration ≥ ``t_from`` that every axis can make: d, v0, v1 (G, K) for G moves of K axes,
    vmax, amax (K,), t_from (G,)."""
    d, v0, v1 = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (d, v0, v1))
    T = np.asarray(t_from, dtype=float).copy()
    spans = []
    for k in range(d.shape[1]):
        t0, sk = infeasible_spans(d[:, k], v0[:, k], v1[:, k], vmax[k], amax[k])
        T = np.maximum(T, t0)
        spans += sk
    for _ in range(len(spans)):        # step past every span T falls in (each at most once)
        for lo, hi in spans:
            T = np.where((T > lo) & (T < hi), hi, T)
    return T


def cruise_speed(d, T, v0, v1, vmax, amax):
    """The cruise speed that covers ``d`` in T (bisection; the distance grows with it). Vectorised."""
    lo, hi = _cruise_range(T, v0, v1, vmax, amax)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        short = _distance(mid, T, v0, v1, amax) < d
        lo, hi = np.where(short, mid, lo), np.where(short, hi, mid)
    return 0.5 * (lo + hi)


class AxisProfiles:
    """Three-phase profiles of K axes over one duration T: position, velocity, acceleration.
    ``vc`` is the cruise speed per axis (``cruise_speed``)."""

    def __init__(self, x0, v0, v1, vc, T, amax):
        self.x0, self.v0, self.vc, self.T = (np.asarray(x, float) for x in (x0, v0, vc, T))
        v1, amax = np.asarray(v1, float), np.asarray(amax, float)
        self.t1, self.t3 = np.abs(self.vc - self.v0) / amax, np.abs(v1 - self.vc) / amax
        self.a1, self.a3 = np.sign(self.vc - self.v0) * amax, np.sign(v1 - self.vc) * amax

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, K) positions, velocities and accelerations at times t ∈ [0, T]."""
        t = np.clip(np.asarray(t, float), 0.0, self.T)[:, None]
        t1, t3 = self.t1[None], self.t3[None]
        p1 = np.minimum(t, t1)                                  # time spent in each phase so far
        p3 = np.maximum(t - (self.T - t3), 0.0)
        p2 = np.maximum(np.minimum(t, self.T - t3) - t1, 0.0)
        x = self.x0 + self.v0 * p1 + 0.5 * self.a1 * p1 ** 2 + self.vc * (p2 + p3) + 0.5 * self.a3 * p3 ** 2
        v = np.where(t < t1, self.v0 + self.a1 * t, np.where(t > self.T - t3, self.vc + self.a3 * p3, self.vc))
        a = np.where(t < t1, self.a1, np.where(t > self.T - t3, self.a3, 0.0))
        return x, v, a


class Move:
    """Spray-off travel: x and y synchronised three-phase profiles over ``duration``; z up to the
    safe height (stopping there) in ``up``, held, and down in ``down``."""

    def __init__(self, duration: float, xy: AxisProfiles, up: AxisProfiles, down: AxisProfiles):
        self.duration, self.xy, self.up, self.down = float(duration), xy, up, down
        self.t_down_from = self.duration - float(down.T)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        xy = self.xy(t)[0]
        z = np.where(t < self.t_down_from, self.up(t)[0][:, 0], self.down(t - self.t_down_from)[0][:, 0])
        return np.column_stack([xy, z])


def plan_moves(p0, v0, p1, v1, safe, vmax, amax, least=None) -> list[Move]:
    """Moves from states (p0, v0) to (p1, v1) (arrays (G, 3)), each over its safe height ``safe``
    (G,) and lasting at least ``least`` (G,; a slot switch on the way); vectorised over the G moves."""
    p0, v0, p1, v1 = (np.asarray(x, float).reshape(-1, 3) for x in (p0, v0, p1, v1))
    safe = np.maximum(np.asarray(safe, float), np.maximum(p0[:, 2], p1[:, 2]))
    vmax, amax = np.asarray(vmax, float), np.asarray(amax, float)
    zero = np.zeros((len(p0), 1))
    rise, fall = (safe - p0[:, 2])[:, None], (p1[:, 2] - safe)[:, None]
    t_up = sync_time(rise, v0[:, 2:], zero, vmax[2:], amax[2:], zero[:, 0])
    t_down = sync_time(fall, zero, v1[:, 2:], vmax[2:], amax[2:], zero[:, 0])
    d = p1[:, :2] - p0[:, :2]
    floor = t_up + t_down if least is None else np.maximum(t_up + t_down, np.asarray(least, float))
    T = sync_time(d, v0[:, :2], v1[:, :2], vmax[:2], amax[:2], floor)
    vc_xy = cruise_speed(d, T[:, None], v0[:, :2], v1[:, :2], vmax[:2], amax[:2])
    vc_up = cruise_speed(rise, t_up[:, None], v0[:, 2:], zero, vmax[2:], amax[2:])
    vc_down = cruise_speed(fall, t_down[:, None], zero, v1[:, 2:], vmax[2:], amax[2:])
    return [Move(T[g], AxisProfiles(p0[g, :2], v0[g, :2], v1[g, :2], vc_xy[g], T[g], amax[:2]),
                 AxisProfiles(p0[g, 2:], v0[g, 2:], [0.0], vc_up[g], t_up[g], amax[2:]),
                 AxisProfiles([safe[g]], [0.0], v1[g, 2:], vc_down[g], t_down[g], amax[2:]))
            for g in range(len(p0))]


def stopping_point(p: np.ndarray, v: np.ndarray, amax) -> np.ndarray:
    """Where each axis comes to rest braking flat out from velocity v at p."""
    return np.asarray(p, float) + np.asarray(v, float) * np.abs(v) / (2 * np.asarray(amax, float))
