"""Seconds of travel between strokes as the time pass flies them: the order pass's travel model.

Distance alone misjudges travel: a stroke is left and the next entered at full paint speed, so a
hop that turns round costs the braking and speeding up, and a short hop is limited by z rising to
the safe standoff and coming down. Each stroke end is a state — position, the velocity there
(its tangent at the fastest speed the paint speed and the axis bounds allow), its standoff and
how fast z changes — and a hop takes the slowest axis's time-optimal double-integrator time
between the two states (``time.axis_times.axis_gap_time``; the time pass synchronises x and y on
the slower, and z rises, stops and comes down). Curvature near an end is ignored: an estimate,
not a bound.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.job.ir import Motion
from saypaint.physics import curvature, spray
from saypaint.physics.axis_times import axis_gap_time


@dataclass(frozen=True)
class EndStates:
    """Per stroke and end (0: first point, 1: last), painted in its own direction."""

    position: np.ndarray  # (N, 2, 2)
    velocity: np.ndarray  # (N, 2, 2) at full speed, in the stroke's own direction
    standoff: np.ndarray  # (N, 2)
    z_rate: np.ndarray    # (N, 2) dz/dt at full speed, in the stroke's own direction


def _end_direction(points: np.ndarray, widths: np.ndarray, model: Motion) -> tuple[np.ndarray, float]:
    """Unit direction from the first point to the first distinct one, and dz per metre along it."""
    step = points[1:] - points[0]
    length = np.hypot(step[:, 0], step[:, 1])
    far = np.flatnonzero(length > 1e-9)
    if not len(far):
        return np.zeros(2), 0.0
    k = int(far[0])
    rise = float(model.standoff(widths[k + 1]) - model.standoff(widths[0]))
    return step[k] / length[k], rise / float(length[k])


def end_states(strokes, model: Motion) -> EndStates:
    n = len(strokes)
    vmax = np.array(model.max_velocity)
    pos, vel = np.zeros((n, 2, 2)), np.zeros((n, 2, 2))
    standoff, z_rate = np.zeros((n, 2)), np.zeros((n, 2))
    for i, s in enumerate(strokes):
        radius = curvature.tightest_radius(s)
        for end, (pts, w) in enumerate(((s.points, s.widths), (s.points[::-1], s.widths[::-1]))):
            tangent, slope = _end_direction(pts, w, model)
            if end == 1:                       # traced backwards from the last point: flip to painting direction
                tangent, slope = -tangent, -slope
            caps = [float(spray.paint_speed(model, s.opacity, w[0], radius))]
            caps += [vmax[k] / abs(tangent[k]) for k in range(2) if abs(tangent[k]) > 1e-12]
            if abs(slope) > 1e-12:
                caps.append(vmax[2] / abs(slope))
            speed = min(caps) if np.any(tangent) else 0.0
            pos[i, end] = pts[0]
            vel[i, end] = speed * tangent
            standoff[i, end] = model.standoff(w[0])       # as the time pass flies it (widths checked there)
            z_rate[i, end] = speed * slope
    return EndStates(pos, vel, standoff, z_rate)


def _leaving(ends: EndStates, s, rev):
    """Position, velocity, standoff and upward z rate where stroke s (reversed?) is left."""
    end = np.where(rev, 0, 1)
    sign = np.where(rev, -1.0, 1.0)
    return ends.position[s, end], ends.velocity[s, end] * sign[..., None], ends.standoff[s, end], \
        ends.z_rate[s, end] * sign


def _entering(ends: EndStates, s, rev):
    """Position, velocity, standoff and downward z rate where stroke s (reversed?) is entered."""
    end = np.where(rev, 1, 0)
    sign = np.where(rev, -1.0, 1.0)
    return ends.position[s, end], ends.velocity[s, end] * sign[..., None], ends.standoff[s, end], \
        -ends.z_rate[s, end] * sign


def _xy_times(d, v0, v1, model: Motion) -> list[np.ndarray]:
    vmax, amax = model.max_velocity, model.travel_acceleration
    times = []
    for k in range(2):
        toward = np.where(d[..., k] < 0, -1.0, 1.0)
        ahead = axis_gap_time(np.abs(d[..., k]), v0[..., k] * toward, v1[..., k] * toward, vmax[k], amax[k])
        behind = axis_gap_time(np.abs(d[..., k]), -v0[..., k] * toward, -v1[..., k] * toward, vmax[k], amax[k])
        times.append(np.where(d[..., k] == 0, np.minimum(ahead, behind), ahead))
    return times


def _z_time(rise, rate, model: Motion) -> np.ndarray:
    """z from a standoff to ``rise`` higher, at rest there, starting at ``rate`` upwards."""
    return axis_gap_time(rise, rate, np.zeros(np.shape(rise)), model.max_velocity[2], model.travel_acceleration[2])


def hop_times(ends: EndStates, a, rev_a, b, rev_b, model: Motion) -> np.ndarray:
    """Seconds from leaving stroke a to entering stroke b, flying (no can change between). Vectorised;
    time-reversal symmetric: a → b takes as long as b reversed → a reversed."""
    p0, v0, z0, up = _leaving(ends, a, rev_a)
    p1, v1, z1, down = _entering(ends, b, rev_b)
    safe = np.maximum(z0, z1) + model.retract_m
    z = _z_time(safe - z0, up, model) + _z_time(safe - z1, down, model)
    return np.maximum(np.maximum(*_xy_times(p1 - p0, v0, v1, model)), z)


def from_rest_times(ends: EndStates, where: np.ndarray, b, rev_b, model: Motion) -> np.ndarray:
    """Seconds from rest at ``where``, ``retract_m`` above stroke b's standoff, to entering b."""
    p1, v1, z1, down = _entering(ends, b, rev_b)
    z = _z_time(np.full(np.shape(z1), model.retract_m), down, model)
    return np.maximum(np.maximum(*_xy_times(p1 - where, np.zeros(np.shape(v1)), v1, model)), z)


def braking_times(ends: EndStates, s, rev, model: Motion) -> np.ndarray:
    """Seconds for stroke s's exit velocity to come to rest, flat out on the slowest axis."""
    _, v, _, _ = _leaving(ends, s, rev)
    return np.max(np.abs(v) / np.array(model.travel_acceleration)[:2], axis=-1)
