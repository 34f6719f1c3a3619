"""Clearance from the wall and between links, opened through the IK's null space.

The nozzle's pose fixes five of the arm's degrees of freedom; what is left (the turn about the
nozzle axis, and on a redundant arm the elbow's swing) does not change the paint. Where a solved
path brings two links, or a link and the wall, within the clearance margin, each of those samples
is moved through that null space towards more clearance (``NozzleIK.steer``), warm-started from
the sample before so the posture changes continuously; the shift then fades in before the stretch
and out after it over ``RAMP_S`` (a raised cosine), each faded sample re-solved onto the nozzle
path. What the null space cannot clear is left for the collision check to report.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from saypaint.robot.collisions import CollisionModel
from saypaint.robot.ik import NozzleIK

RAMP_S = 0.5
"""How long a clearance shift takes to fade in before a stretch and out after it: a 0.5 rad shift
then needs about 10 rad/s² at most."""


@dataclass
class Steered:
    q: np.ndarray
    near: int
    """Samples that came within the margin."""
    cleared: int
    """Of those, the samples now at the margin or beyond."""
    worst_m: float
    """The smallest clearance left at a steered sample (m)."""


def stretches(flags: np.ndarray, pad: int) -> list[tuple[int, int]]:
    """Runs of flagged samples as [start, end) ranges, merged where their pads overlap."""
    edges = np.flatnonzero(np.diff(np.r_[False, flags, False].astype(np.int8)))
    out: list[tuple[int, int]] = []
    for a, b in zip(edges[::2], edges[1::2]):
        if out and a - out[-1][1] <= 2 * pad:
            out[-1] = (out[-1][0], int(b))
        else:
            out.append((int(a), int(b)))
    return out


def open_clearance(ik: NozzleIK, collisions: CollisionModel, q: np.ndarray, targets: np.ndarray, axis: np.ndarray,
                   tol: float, axis_tol: np.ndarray, margin: float, rate_hz: float) -> Steered:
    """``q`` with every sample whose hulls come within ``margin`` (m) steered towards more
    clearance, the shifts faded in and out around each stretch; unchanged where nothing is near."""
    q = np.array(q, dtype=float)
    if margin <= 0 or not len(q):
        return Steered(q, 0, 0, math.inf)
    flags = collisions.near(q, margin)
    if not flags.any():
        return Steered(q, 0, 0, math.inf)

    def push(pose):
        return collisions.clearance_push(pose, margin)

    pad = max(1, int(round(RAMP_S * rate_hz)))
    cleared, worst = 0, math.inf
    for a, b in stretches(flags, pad):
        shift = np.zeros(q.shape[1])
        steered = q[a:b].copy()
        for k in range(a, b):
            if k > a and np.array_equal(targets[k], targets[k - 1]) and np.array_equal(q[k], q[k - 1]):
                steered[k - a] = steered[k - a - 1]          # a dwell keeps its pose
                continue
            start, ep, er, _ = ik.solve(q[k] + shift, targets[k], axis)
            if ep > tol or er > axis_tol[k]:
                start = q[k]
            pose, clear = ik.steer(start, targets[k], axis, push, tol, axis_tol[k])
            steered[k - a] = pose
            shift = pose - q[k]
            cleared += clear >= margin
            worst = min(worst, clear)
        first_shift, last_shift = steered[0] - q[a], steered[-1] - q[b - 1]
        q[a:b] = steered
        for k, weight in fades(a, b, pad, len(q)):
            shift = first_shift if k < a else last_shift
            pose, ep, er, _ = ik.solve(q[k] + weight * shift, targets[k], axis)
            if ep <= tol and er <= axis_tol[k]:
                q[k] = pose
    return Steered(q, int(flags.sum()), int(cleared), worst)


def fades(a: int, b: int, pad: int, n: int):
    """(sample, weight) for the fade-in before [a, b) and the fade-out after it."""
    for i in range(1, pad + 1):
        weight = 0.5 * (1 + math.cos(math.pi * i / (pad + 1)))
        if a - i >= 0:
            yield a - i, weight
        if b - 1 + i < n:
            yield b - 1 + i, weight
