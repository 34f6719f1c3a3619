"""A provable lower bound on the can changes any precedence-respecting order needs.

Precedences only join strokes of different paints, so a maximal run of one paint (a "batch") holds
no two strokes joined by a path of precedences. Along any path, two strokes of paint c therefore
sit in different c-batches: paint c needs at least m_c batches, m_c = the most c-strokes on one
path. Batches partition the strokes by paint, so batches ≥ Σ_c m_c. Small sets of paints sharpen
it: the batches of the paints in S form a valid order of their strokes alone (precedences through
other paints kept as reachability), whose fewest batches b_S the exhaustive search proves. So the
batches r_c of each paint obey r_c ≥ m_c and Σ_{c∈S} r_c ≥ b_S together, and batches ≥ the least
Σ r_c over integers that do (a small integer program, never below the best matching of pairs).
Pairs and triples of paints are searched (four adds nothing on the benchmark jobs). Changes ≥
batches − 1.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

from saypaint.compiler.order.batches import PARALLEL_MIN_STROKES, fewest_batches_exact
from saypaint.compiler.order.precedence import (
    REACHABILITY_MAX_STROKES,
    chain_counts,
    neighbour_lists,
    paint_ids,
    reachability,
)
from saypaint.run.workers import available_cores, ordered_map

SUBSET_SIZES = (2, 3)          # paints per projection searched exactly: every pair, then every triple
PROJECTION_MAX_STATES = 2000   # states a level of one projection's search before it proves no more


def projected_batches(reach: np.ndarray, pid: np.ndarray, subset: tuple[int, ...], at_least: int,
                      max_states: int = PROJECTION_MAX_STATES) -> int:
    """A proven lower bound, at least ``at_least`` (already known), on the fewest batches of the
    strokes whose paints are in ``subset``, ordered alone. The exhaustive search is asked whether
    an order with no more than the bound so far exists — pruned hard by that tight target, so a
    set of paints that gains nothing is refuted fast — and the bound rises by one each time it
    proves none does, until it finds one (the bound is then the minimum) or gives up."""
    idx = np.flatnonzero(np.isin(pid, subset))
    closure = reach[np.ix_(idx, idx)]
    i, j = np.nonzero(closure)
    direct = ~(closure[i] & closure[:, j].T).any(axis=1)        # no stroke of the set in between
    edges = np.stack([i[direct], j[direct]], 1).astype(np.int64)
    succ = neighbour_lists(edges, len(idx), 0)
    proven = at_least
    while True:
        minimum, _ = fewest_batches_exact(succ, edges, pid[idx], upper=proven + 1, max_states=max_states)
        if minimum is None or minimum <= proven:
            return proven
        proven = minimum                                        # none with ≤ proven batches


def implied_batches(subset: tuple[int, ...], m: np.ndarray, known: dict[tuple[int, ...], int]) -> int:
    """What the chain counts and the bounds already proven for smaller sets of paints imply for
    ``subset``: b_T + Σ m_c over the rest, at best."""
    best = int(m[list(subset)].sum())
    for size in range(2, len(subset)):
        for part in itertools.combinations(subset, size):
            if part in known:
                rest = [c for c in subset if c not in part]
                best = max(best, known[part] + int(m[rest].sum()))
    return best


def _proven_chunk(task: tuple) -> list[int]:
    """``projected_batches`` for a chunk of (subset, known bound) pairs. Pure, for a worker process."""
    reach, pid, chunk = task
    return [projected_batches(reach, pid, subset, at_least) for subset, at_least in chunk]


CHUNKS_PER_CORE = 4          # projections are sent to workers in this many chunks per core


def batch_bounds(succ: list[np.ndarray], paints: np.ndarray) -> Iterator[int]:
    """Ever tighter lower bounds on the number of single-paint batches of any order respecting
    ``succ``, each dearer than the last: with every pair of paints searched, then every triple
    (``SUBSET_SIZES``; above REACHABILITY_MAX_STROKES strokes Σ m_c alone). A stage's projections only
    lean on smaller ones, so they are searched side by side in worker processes."""
    if len(paints) == 0:
        yield 0
        return
    pid, n_paints = paint_ids(paints)
    m = chain_counts(succ, pid, n_paints).max(axis=0)
    if len(paints) > REACHABILITY_MAX_STROKES:
        yield int(m.sum())
        return
    reach = reachability(succ)
    cores = available_cores() if len(paints) >= PARALLEL_MIN_STROKES else 1
    known: dict[tuple[int, ...], int] = {}
    for size in SUBSET_SIZES:
        work = [(subset, implied_batches(subset, m, known))
                for subset in itertools.combinations(range(n_paints), size)]
        step = max(1, -(-len(work) // (CHUNKS_PER_CORE * cores)))
        chunks = [(reach, pid, work[k:k + step]) for k in range(0, len(work), step)]
        proven = itertools.chain.from_iterable(ordered_map(_proven_chunk, chunks, cores))
        for (subset, implied), b in zip(work, proven):
            if b > implied:
                known[subset] = b
        yield fewest_total(m, known)


def fewest_batches(succ: list[np.ndarray], paints: np.ndarray) -> int:
    """Lower bound on the number of single-paint batches of any order respecting ``succ``: the
    tightest of ``batch_bounds``."""
    *_, last = batch_bounds(succ, paints)
    return last


def fewest_total(m: np.ndarray, known: dict[tuple[int, ...], int]) -> int:
    """The least Σ r_c over integers with r_c ≥ m_c and Σ_{c∈S} r_c ≥ b for every (S, b) known."""
    if not known:
        return int(m.sum())
    rows = np.zeros((len(known), len(m)))
    for k, subset in enumerate(known):
        rows[k, list(subset)] = 1.0
    need = np.array(list(known.values()), dtype=float)
    res = milp(np.ones(len(m)), constraints=LinearConstraint(rows, need, np.inf), bounds=Bounds(m.astype(float)),
               integrality=np.ones(len(m)))
    if not res.success:        # cannot happen (r = m + the largest gain is feasible); stay a bound anyway
        return int(m.sum())
    return int(round(res.fun))


def fewest_changes(succ: list[np.ndarray], paints: np.ndarray) -> int:
    """Lower bound on can changes: fewest batches − 1."""
    return max(fewest_batches(succ, paints) - 1, 0)
