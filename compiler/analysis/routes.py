"""The fewest metres any order the precedences allow can travel between strokes.

A painting order is a path through the strokes. Each hop joins an end of one stroke to an end of
the next, and every stroke end but the path's first and last is in exactly one hop: the hops are a
perfect matching of the ends, two free "path end" nodes taking the first and the last. A hop can
only join strokes i and j that some allowed order paints one right after the other: j not forced
before i and no stroke forced between them, or the same with i and j swapped. Relaxing that matching
to an assignment (every end sends one unit and takes one, the cost halved, which a matching meets
exactly) gives a bound the Hungarian method computes exactly. It says how far any order that keeps
the picture is from a shorter one, and shows where the precedences, not the search, set the travel.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from saypaint.compiler.analysis.precedence import job_precedence
from saypaint.compiler.order.metrics import endpoints
from saypaint.compiler.order.precedence import reachability
from saypaint.job.ir import Job

BOUND_MAX_STROKES = 2000   # the assignment is (2n + 2)² doubles and the reachability product n³


def next_allowed(succ: list[np.ndarray]) -> np.ndarray:
    """(n, n) boolean: some order the precedences allow paints j right after i — j is not forced
    before i, and no stroke is forced between them."""
    reach = reachability(succ)
    through = reach.astype(np.float32)
    between = (through @ through) > 0           # i reaches some k that reaches j
    allowed = ~reach.T & ~between
    np.fill_diagonal(allowed, False)
    return allowed


def least_travel_m(first: np.ndarray, last: np.ndarray, succ: list[np.ndarray]) -> float:
    """A lower bound on the travel (metres between consecutive strokes, each painted in either
    direction) of every order the precedences ``succ`` allow; ``first``/``last`` are the strokes'
    (n, 2) end points."""
    n = len(first)
    if n < 2:
        return 0.0
    adjacent = next_allowed(succ)
    adjacent |= adjacent.T                      # a hop joins the two strokes whichever comes first
    ends = np.concatenate([first, last])        # end k belongs to stroke k mod n
    stroke = np.r_[np.arange(n), np.arange(n)]
    cost = np.full((2 * n + 2, 2 * n + 2), np.inf)
    hops = np.linalg.norm(ends[:, None] - ends[None], axis=-1)
    cost[:2 * n, :2 * n] = np.where(adjacent[stroke][:, stroke], hops, np.inf)
    cost[2 * n:, :2 * n] = cost[:2 * n, 2 * n:] = 0.0     # the path's two free ends
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum() / 2)


def route_figures(job: Job) -> dict:
    if job.plan is None or not job.strokes or len(job.strokes) > BOUND_MAX_STROKES:
        return {}
    return {"travel_length_lower_bound_m": least_travel_m(*endpoints(job.strokes), job_precedence(job).lists(0))}
