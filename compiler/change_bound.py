"""A provable lower bound on the can changes any precedence-respecting order needs.

Precedences only join strokes of different paints, so a maximal run of one paint (a "batch") holds
no two strokes joined by a path of precedences. Along any path, two strokes of paint c therefore
sit in different c-batches: paint c needs at least m_c batches, m_c = the most c-strokes on one
path. Batches partition the strokes by paint, so batches ≥ Σ_c m_c. Pairs of paints sharpen it:
the batches of paints {c, d} form a valid order of the c- and d-strokes alone (precedences through
other paints kept as reachability), whose fewest batches b_cd is found exactly by a search over
maximal batches with dominance pruning. So the batches r_c of each paint obey r_c ≥ m_c and
r_c + r_d ≥ b_cd together, and batches ≥ the least Σ r_c over integers that do (a small integer
program, never below the best matching of pairs). Can changes ≥ batches − 1.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

PAIR_FRONTIER_CAP = 4096  # states kept per level of a pair search before falling back to m_c + m_d
PAIR_MAX_STROKES = 8000   # above this the n×n reachability table is too big: Σ m_c alone


def neighbour_lists(edges: np.ndarray, n: int, column: int) -> list[np.ndarray]:
    """Per stroke, the other end of the edges (E, 2) whose ``column`` end it is: successors for
    column 0, predecessors for column 1."""
    src, dst = edges[:, column], edges[:, 1 - column]
    order = np.argsort(src, kind="stable")
    bounds = np.searchsorted(src[order], np.arange(n + 1))
    return [dst[order[bounds[i]:bounds[i + 1]]] for i in range(n)]


def paint_ids(paints: np.ndarray) -> tuple[np.ndarray, int]:
    """Paint indices renumbered 0..P−1 over the paints in use."""
    _, pid = np.unique(paints, return_inverse=True)
    return pid.astype(np.int64), int(pid.max(initial=-1)) + 1


def chain_counts(succ: list[np.ndarray], pid: np.ndarray, n_paints: int) -> np.ndarray:
    """(n, P): the most strokes of each paint on one path of precedences starting at each stroke
    (edges go from lower to higher index, so a reverse sweep sees successors first)."""
    n = len(pid)
    counts = np.zeros((n, n_paints), dtype=np.int32)
    for j in range(n - 1, -1, -1):
        if len(succ[j]):
            counts[j] = counts[succ[j]].max(axis=0)
        counts[j, pid[j]] += 1
    return counts


def reachability(succ: list[np.ndarray]) -> np.ndarray:
    """(n, n) boolean: i reaches j by a path of precedences (strict)."""
    n = len(succ)
    reach = np.zeros((n, n), dtype=bool)
    for i in range(n - 1, -1, -1):
        for j in succ[i]:
            reach[i, j] = True
            reach[i] |= reach[j]
    return reach


def pair_batches(reach: np.ndarray, pid: np.ndarray, c: int, d: int) -> int | None:
    """Fewest batches of paints c and d alone, or None when the search grows past the cap."""
    idx = np.flatnonzero((pid == c) | (pid == d))
    col = pid[idx]
    ancestors = reach[np.ix_(idx, idx)].T          # ancestors[j, i]: i must come before j
    frontier = [np.zeros(len(idx), dtype=bool)]
    steps = 0
    while True:
        if any(s.all() for s in frontier):
            return steps
        grown = {}
        for s in frontier:
            avail = ~s & ~(ancestors & ~s[None, :]).any(axis=1)
            for paint in (c, d):
                batch = avail & (col == paint)
                if batch.any():
                    new = s | batch
                    grown.setdefault(new.tobytes(), new)
        states = sorted(grown.values(), key=lambda s: -int(s.sum()))
        kept: list[np.ndarray] = []
        for s in states:                             # keep states no other state contains
            if not any((s <= k).all() for k in kept):
                kept.append(s)
        if len(kept) > PAIR_FRONTIER_CAP:
            return None
        frontier, steps = kept, steps + 1


def fewest_batches(succ: list[np.ndarray], paints: np.ndarray) -> int:
    """Lower bound on the number of single-paint batches of any order respecting ``succ``."""
    if len(paints) == 0:
        return 0
    pid, n_paints = paint_ids(paints)
    m = chain_counts(succ, pid, n_paints).max(axis=0)
    if len(paints) > PAIR_MAX_STROKES:
        return int(m.sum())
    reach = reachability(succ)
    pairs = []
    for c in range(n_paints):
        for d in range(c + 1, n_paints):
            b = pair_batches(reach, pid, c, d)
            if b is not None and b > m[c] + m[d]:
                pairs.append((c, d, b))
    return fewest_total(m, pairs)


def fewest_total(m: np.ndarray, pairs: list[tuple[int, int, int]]) -> int:
    """The least Σ r_c over integers with r_c ≥ m_c and r_c + r_d ≥ b for every (c, d, b)."""
    if not pairs:
        return int(m.sum())
    rows = np.zeros((len(pairs), len(m)))
    for k, (c, d, _) in enumerate(pairs):
        rows[k, [c, d]] = 1.0
    need = np.array([b for _, _, b in pairs], dtype=float)
    res = milp(np.ones(len(m)), constraints=LinearConstraint(rows, need, np.inf), bounds=Bounds(m.astype(float)),
               integrality=np.ones(len(m)))
    if not res.success:        # cannot happen (r = m + the largest gain is feasible); stay a bound anyway
        return int(m.sum())
    return int(round(res.fun))


def fewest_changes(succ: list[np.ndarray], paints: np.ndarray) -> int:
    """Lower bound on can changes: fewest batches − 1."""
    return max(fewest_batches(succ, paints) - 1, 0)
