"""Time-optimal rest-to-rest straight moves under a speed and an acceleration bound (trapezoids),
used where the nozzle must stop anyway: around can changes and at the first stroke."""
from __future__ import annotations

import math

import numpy as np


def move_time(distance: float, vmax: float, amax: float) -> float:
    """Minimum time of a rest-to-rest move along a line (trapezoid or triangle profile)."""
    if distance <= 0:
        return 0.0
    if distance <= vmax * vmax / amax:
        return 2 * math.sqrt(distance / amax)
    return distance / vmax + vmax / amax


def move_profile(t: np.ndarray, distance: float, duration: float,
                 amax: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration along a rest-to-rest move of ``distance`` in ``duration``,
    using the trapezoid with acceleration ``amax`` that takes exactly that long."""
    if distance <= 0 or duration <= 0:
        z = np.zeros_like(t)
        return z, z, z
    # Cruise speed v solving duration = distance / v + v / amax (the slower root fits the time).
    disc = max(duration * duration - 4 * distance / amax, 0.0)
    v = (duration - math.sqrt(disc)) * amax / 2
    ta = v / amax
    t = np.clip(t, 0, duration)
    acc_phase, dec_phase = t < ta, t > duration - ta
    s = np.where(acc_phase, 0.5 * amax * t ** 2,
                 np.where(dec_phase, distance - 0.5 * amax * (duration - t) ** 2, 0.5 * amax * ta ** 2 + v * (t - ta)))
    sd = np.where(acc_phase, amax * t, np.where(dec_phase, amax * (duration - t), v))
    sdd = np.where(acc_phase, amax, np.where(dec_phase, -amax, 0.0))
    return s, sd, sdd


def line_limits(direction: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[float, float]:
    """Scalar speed and acceleration along a unit direction that respect every axis bound."""
    d = np.abs(direction)
    with np.errstate(divide="ignore"):
        v = np.min(np.where(d > 1e-12, vmax / d, np.inf))
        a = np.min(np.where(d > 1e-12, amax / d, np.inf))
    return float(v), float(a)
