"""Figures of a painting plan: where each stroke starts and ends, travel, paint changes.

These are derived from the strokes and the plan rather than stored, so they can never disagree.
"""
from __future__ import annotations

import numpy as np

from saypaint.job.ir import Plan, Stroke


def stroke_paints(strokes: tuple[Stroke, ...]) -> np.ndarray:
    """Paint index per stroke; without a palette, strokes of equal colour share an id."""
    if all(s.paint is not None for s in strokes):
        return np.array([s.paint for s in strokes], dtype=np.int64)
    colors = {}
    return np.array([colors.setdefault((s.color, s.opacity), len(colors)) for s in strokes], dtype=np.int64)


def endpoints(strokes: tuple[Stroke, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) first and last centreline points of each stroke, in its own direction."""
    first = np.array([s.points[0] for s in strokes]).reshape(-1, 2)
    last = np.array([s.points[-1] for s in strokes]).reshape(-1, 2)
    return first, last


def sequence_ends(strokes, order: np.ndarray, reverse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end point of each stroke in painting order, honouring its direction."""
    first, last = endpoints(strokes)
    start = np.where(reverse[:, None], last[order], first[order])
    end = np.where(reverse[:, None], first[order], last[order])
    return start, end


def travel_lengths(strokes, plan: Plan) -> np.ndarray:
    start, end = sequence_ends(strokes, plan.order, plan.reverse)
    return np.linalg.norm(start[1:] - end[:-1], axis=1)


def paint_changes(strokes, order: np.ndarray) -> int:
    paints = stroke_paints(strokes)[order]
    return int(np.count_nonzero(paints[1:] != paints[:-1]))
