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
candidate's predecessor counts. ``fewest_batches_exact`` runs the same steps exhaustively, pruned
by that bound and by dominance, to prove the true minimum on small jobs (a benchmark's yardstick).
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


def _grow(done: np.ndarray, met: np.ndarray, pid: np.ndarray, n_paints: int, adj: sp.csr_matrix,
          indeg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every state (rows of done strokes, predecessors met) followed by one maximal batch of each
    paint it has available: the new rows, and each one's parent row and paint."""
    w, j = np.nonzero((met == indeg) & ~done)
    cand, which = np.unique(w * n_paints + pid[j], return_inverse=True)
    batch = sp.csr_matrix((np.ones(len(j), dtype=np.int32), (which, j)), shape=(len(cand), done.shape[1]))
    parent = cand // n_paints
    new_done = done[parent].copy()
    new_done[which, j] = True
    return new_done, met[parent] + (batch @ adj).toarray(), parent, cand % n_paints


def _batches_left(done: np.ndarray, met: np.ndarray, indeg: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per state, a lower bound on the batches still needed: Σ over paints of the most strokes of
    that paint on one path of precedences from a stroke now available."""
    k, a = np.nonzero((met == indeg) & ~done)
    bound = np.zeros(len(done), dtype=np.int64)
    if len(k):
        starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
        bound[k[starts]] = np.maximum.reduceat(counts[a], starts, axis=0).sum(axis=1)
    return bound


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
        new_done, new_met, parent, paint = _grow(done, met, pid, n_paints, adj, indeg)
        bound = _batches_left(new_done, new_met, indeg, counts)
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


def _not_inside_another(done: np.ndarray, block: int = 512) -> np.ndarray:
    """Mask of the distinct rows whose done strokes no other row's include. Rows are compared in
    blocks, each only with the rows that have more strokes done (a distinct row with as many or
    fewer cannot include it), so the table stays block × rows."""
    size = done.sum(axis=1)
    order = np.argsort(-size, kind="stable")
    d = done[order].astype(np.float32)
    larger = np.searchsorted(-size[order], -size[order], side="left")   # rows before i with more done
    keep = np.ones(len(done), dtype=bool)
    for lo in range(0, len(done), block):
        hi = min(lo + block, len(done))
        end = int(larger[hi - 1])
        if end == 0:
            continue
        inside = (d[lo:hi] @ (1.0 - d[:end]).T) == 0        # inside[i, j]: row lo+i ⊆ row j
        inside &= np.arange(end)[None, :] < larger[lo:hi, None]
        keep[order[lo:hi]] = ~inside.any(axis=1)
    return keep


def fewest_batches_exact(succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray, upper: int,
                         max_states: int = 50_000) -> tuple[int | None, int]:
    """The fewest batches of any order respecting the precedences, proven by exhaustive search,
    given ``upper``: the batches of an order already found (the beam's). Level by level over
    maximal batches (enough, by the superset argument above) from nothing done, a state is dropped
    when its done strokes lie inside another's at the same level (never better) or when its batches
    so far plus the bound on those still needed exceed upper − 1 (it cannot beat the order found).
    The first level with a finished state is then the minimum; when every state is dropped, upper
    was. Returns (the minimum, or None when a level held more than ``max_states`` states, the
    most states a level held) — for measuring the search and the bound on small jobs, not for
    the pass: the levels grow exponentially with the job."""
    n = len(paints)
    if n == 0:
        return 0, 0
    pid, n_paints = paint_ids(paints)
    counts = chain_counts(succ, pid, n_paints)
    adj = sp.csr_matrix((np.ones(len(edges), dtype=np.int32), (edges[:, 0], edges[:, 1])), shape=(n, n))
    indeg = np.bincount(edges[:, 1], minlength=n).astype(np.int32) if len(edges) else np.zeros(n, np.int32)
    done, met, peak = np.zeros((1, n), dtype=bool), np.zeros((1, n), dtype=np.int32), 1
    for level in range(1, upper):
        done, met, _, _ = _grow(done, met, pid, n_paints, adj, indeg)
        if done.all(axis=1).any():
            return level, peak
        hopeful = level + _batches_left(done, met, indeg, counts) <= upper - 1
        done, met = done[hopeful], met[hopeful]
        _, first = np.unique(np.packbits(done, axis=1), axis=0, return_index=True)   # exact, not hashed
        done, met = done[first], met[first]
        keep = _not_inside_another(done)
        done, met = done[keep], met[keep]
        peak = max(peak, len(done))
        if len(done) == 0:
            return upper, peak
        if len(done) > max_states:
            return None, peak
    return upper, peak
