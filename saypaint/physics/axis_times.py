"""The fewest seconds one axis needs between two strokes.

Between strokes each axis is a double integrator with velocity and acceleration bounds; the fewest
seconds it needs for the distance, leaving and arriving no faster than given, are the order pass's
travel model (``order.travel_times``) and the travel term of the duration's lower bound
(``analysis.duration`` takes the slowest axis of each gap).
"""
from __future__ import annotations

import numpy as np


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
