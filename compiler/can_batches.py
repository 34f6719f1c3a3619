"""Fewest can changes: a beam search over the sequence of paints, painting maximal batches.

Precedences only join strokes of different paints, so once a paint is loaded every stroke of it
whose predecessors are done can be painted in one run, and painting more never hurts later
choices (a superset of done strokes leaves every later sequence feasible). The only decision is
which paint comes next. The beam keeps the ``width`` most promising sets of done strokes, ranked by
a lower bound on the batches still needed — Σ over paints of the most strokes of that paint on one
path of precedences from a stroke now available (see change_bound) — then by the strokes done that
others wait for (one nothing waits for can join any later batch of its paint). By the same
superset argument a candidate whose done strokes another's include is never better, so it gives
its place to the next. Vectorised over the beam: one sparse product per step advances every
candidate's predecessor counts.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .change_bound import chain_counts, neighbour_lists, paint_ids
from .paint_sequences import Replayer, shorten

_HASH = np.random.default_rng(12345).integers(1, 2 ** 62, size=64, dtype=np.int64) | 1


def _row_hashes(states: np.ndarray) -> np.ndarray:
    """One int64 per boolean row, for finding equal states (wrapping arithmetic)."""
    packed = np.packbits(states, axis=1)
    pad = (-packed.shape[1]) % 8
    words = np.pad(packed, ((0, 0), (0, pad))).view(np.int64)
    mult = np.resize(_HASH, words.shape[1])
    with np.errstate(over="ignore"):
        return (words * mult).sum(axis=1) + words.shape[1]


DOMINANCE_POOL = 4   # the best DOMINANCE_POOL × width distinct candidates are checked for dominance


def undominated(done: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``rows`` (distinct done sets, best first) without those whose done strokes another one's
    include. Exact: the products count strokes, integers far below float32's 2²⁴."""
    d = done[rows].astype(np.float32)
    inside = (d @ (1.0 - d).T) == 0            # inside[i, j]: row i's strokes are all done in row j
    np.fill_diagonal(inside, False)
    return rows[~inside.any(axis=1)]


def paint_sequence(succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray, width: int,
                   rounds: int = 0) -> list[np.ndarray]:
    """Batches (arrays of stroke indices, one paint each) in painting order: the beam's best, then
    ``rounds`` of local search (``paint_sequences.shorten``)."""
    n = len(paints)
    if n == 0:
        return []
    pid, n_paints = paint_ids(paints)
    counts = chain_counts(succ, pid, n_paints)
    adj = sp.csr_matrix((np.ones(len(edges), dtype=np.int32), (edges[:, 0], edges[:, 1])), shape=(n, n))
    indeg = np.bincount(edges[:, 1], minlength=n).astype(np.int32) if len(edges) else np.zeros(n, np.int32)
    waited_for = np.array([len(s) > 0 for s in succ], dtype=np.int32)
    done = np.zeros((1, n), dtype=bool)
    met = np.zeros((1, n), dtype=np.int32)
    history: list[tuple[np.ndarray, np.ndarray]] = []   # per step: (parent beam row, paint) of each kept row
    while not done[0].all():
        avail = (met == indeg) & ~done
        w, j = np.nonzero(avail)
        key = w * n_paints + pid[j]
        cand, which = np.unique(key, return_inverse=True)
        parent, paint = cand // n_paints, cand % n_paints
        batch = sp.csr_matrix((np.ones(len(j), dtype=np.int32), (which, j)), shape=(len(cand), n))
        new_done = done[parent].copy()
        new_done[which, j] = True
        new_met = met[parent] + (batch @ adj).toarray()
        # Lower bound on batches still needed, from the strokes now available in each candidate.
        k, a = np.nonzero((new_met == indeg) & ~new_done)
        bound = np.zeros(len(cand), dtype=np.int64)
        if len(k):
            starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
            bound[k[starts]] = np.maximum.reduceat(counts[a], starts, axis=0).sum(axis=1)
        rank = np.lexsort((-(new_done @ waited_for), bound))
        _, first = np.unique(_row_hashes(new_done[rank]), return_index=True)
        keep = undominated(new_done, rank[np.sort(first)][:DOMINANCE_POOL * width])[:width]
        history.append((parent[keep], paint[keep]))
        done, met = new_done[keep], new_met[keep]
    # Walk back from the first finished row to the paint sequence, then replay it into batches.
    row, colours = 0, []
    for parent, paint in reversed(history):
        colours.append(int(paint[row]))
        row = int(parent[row])
    colours.reverse()
    if rounds > 0:
        preds = neighbour_lists(edges, n, 1)
        colours = shorten(Replayer(preds, pid, n_paints), np.array(colours, dtype=np.int64), rounds).tolist()
    finished = np.zeros(n, dtype=bool)
    met1 = np.zeros(n, dtype=np.int32)
    batches = []
    for c in colours:
        b = np.flatnonzero((met1 == indeg) & ~finished & (pid == c))
        finished[b] = True
        met1 += np.asarray(adj[b].sum(axis=0)).ravel().astype(np.int32)
        if len(b):
            batches.append(b)
    return batches

