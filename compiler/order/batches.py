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
candidate's predecessor counts. The search runs both ways — from the first stroke forwards and
from the last backwards over the reversed precedences — since its greedy choices differ and
either may end with fewer batches (on the 1024-stroke benchmark job made as `compile` makes it,
backwards saves 3 of 126 changes). ``fewest_batches_exact`` runs the same steps exhaustively,
pruned by that bound and by dominance, to prove the true minimum on small jobs (a benchmark's
yardstick).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from saypaint.compiler.order.precedence import chain_counts, neighbour_lists, paint_ids
from saypaint.compiler.order.sequences import Replayer, shorten
from saypaint.run.workers import available_cores, side_by_side

_HASH = np.random.default_rng(12345).integers(1, 2 ** 62, size=64, dtype=np.int64) | 1


def _packed(done: np.ndarray) -> np.ndarray:
    """Boolean rows as uint64 words (zero-padded), for subset tests without floating point."""
    packed = np.packbits(done, axis=1)
    pad = (-packed.shape[1]) % 8
    return np.pad(packed, ((0, 0), (0, pad))).view(np.uint64)


def _row_hashes(states: np.ndarray) -> np.ndarray:
    """One int64 per boolean row, for finding equal states (wrapping arithmetic)."""
    words = _packed(states).view(np.int64)
    mult = np.resize(_HASH, words.shape[1])
    with np.errstate(over="ignore"):
        return (words * mult).sum(axis=1) + words.shape[1]


DOMINANCE_POOL = 4   # the best DOMINANCE_POOL × width distinct candidates are checked for dominance
PRE_DOMINANCE_FACTOR = 4   # exhaustive search: states before dropping the dominated, as a multiple of its cap


BITS_MAX_ROWS = 1024   # up to this many rows the subset test runs on packed bits, above it as a BLAS product


def _not_inside_another(done: np.ndarray, block: int | None = None) -> np.ndarray:
    """Mask of the distinct rows whose done strokes no other row's include. Rows are compared in
    blocks, each only with the rows that have more strokes done (a distinct row with as many or
    fewer cannot include it). Row i lies inside row j when i & ~j is empty: for the beam's few
    hundred rows tested on packed bits, which keeps BLAS — whose idle threads spin and slow the
    search's other direction in the neighbouring process — out of it; for the exhaustive search's
    thousands as the float32 product d_i · (1 − d_j) = 0, far faster there (exact: the products
    count strokes, integers far below float32's 2²⁴)."""
    size = done.sum(axis=1)
    order = np.argsort(-size, kind="stable")
    bits = len(done) <= BITS_MAX_ROWS
    block = block or (64 if bits else 512)
    rows = _packed(done[order]) if bits else done[order].astype(np.float32)
    larger = np.searchsorted(-size[order], -size[order], side="left")   # rows before i with more done
    keep = np.ones(len(done), dtype=bool)
    for lo in range(0, len(done), block):
        hi = min(lo + block, len(done))
        end = int(larger[hi - 1])
        if end == 0:
            continue
        if bits:                                               # inside[i, j]: row lo+i ⊆ row j
            inside = ~(rows[lo:hi, None, :] & ~rows[None, :end, :]).any(axis=2)
        else:
            inside = (rows[lo:hi] @ (1.0 - rows[:end]).T) == 0
        inside &= np.arange(end)[None, :] < larger[lo:hi, None]
        keep[order[lo:hi]] = ~inside.any(axis=1)
    return keep


def undominated(done: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``rows`` (distinct done sets, best first) without those whose done strokes another one's
    include."""
    return rows[_not_inside_another(done[rows])]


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


@dataclass
class _Graph:
    """What the beam and the exhaustive search share: paint ids, chain counts, edges as a sparse
    matrix and in-degrees."""

    pid: np.ndarray
    n_paints: int
    counts: np.ndarray
    adj: sp.csr_matrix
    indeg: np.ndarray
    waited_for: np.ndarray

    @classmethod
    def of(cls, succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray) -> _Graph:
        n = len(paints)
        pid, n_paints = paint_ids(paints)
        adj = sp.csr_matrix((np.ones(len(edges), dtype=np.int32), (edges[:, 0], edges[:, 1])), shape=(n, n))
        indeg = np.bincount(edges[:, 1], minlength=n).astype(np.int32) if len(edges) else np.zeros(n, np.int32)
        return cls(pid, n_paints, chain_counts(succ, pid, n_paints), adj, indeg,
                   np.array([len(x) > 0 for x in succ], dtype=np.int32))

    def start(self) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.pid)
        return np.zeros((1, n), dtype=bool), np.zeros((1, n), dtype=np.int32)

    def grow(self, done, met):
        return _grow(done, met, self.pid, self.n_paints, self.adj, self.indeg)

    def batches_left(self, done, met) -> np.ndarray:
        return _batches_left(done, met, self.indeg, self.counts)

    def replay(self, colours: list[int]) -> list[np.ndarray]:
        """The batches a paint sequence paints, each every stroke of its paint whose predecessors are done."""
        finished = np.zeros(len(self.pid), dtype=bool)
        met = np.zeros(len(self.pid), dtype=np.int32)
        batches = []
        for c in colours:
            b = np.flatnonzero((met == self.indeg) & ~finished & (self.pid == c))
            finished[b] = True
            met += np.asarray(self.adj[b].sum(axis=0)).ravel().astype(np.int32)
            if len(b):
                batches.append(b)
        return batches


def _walk_back(history: list[tuple[np.ndarray, np.ndarray]], row: int) -> list[int]:
    """The paint sequence that led to ``row`` of the last level, from per-level (parent, paint)."""
    colours = []
    for parent, paint in reversed(history):
        colours.append(int(paint[row]))
        row = int(parent[row])
    return colours[::-1]


def _beam(g: _Graph, width: int) -> list[int]:
    """The paint sequence of the first state the beam finishes."""
    done, met = g.start()
    history: list[tuple[np.ndarray, np.ndarray]] = []   # per step: (parent beam row, paint) of each kept row
    while not done[0].all():
        new_done, new_met, parent, paint = g.grow(done, met)
        rank = np.lexsort((-(new_done @ g.waited_for), g.batches_left(new_done, new_met)))
        _, first = np.unique(_row_hashes(new_done[rank]), return_index=True)
        keep = undominated(new_done, rank[np.sort(first)][:DOMINANCE_POOL * width])[:width]
        history.append((parent[keep], paint[keep]))
        done, met = new_done[keep], new_met[keep]
    return _walk_back(history, 0)                        # the first finished row


def _searched_sequence(task: tuple) -> list[int]:
    """One direction's paint sequence: the beam, then the local search, its rounds in proportion to
    the beam's sequence (a longer one has more batches to move). Pure, for a worker process."""
    g, preds, width, rounds_per_batch = task
    colours = _beam(g, width)
    rounds = math.ceil(rounds_per_batch * len(colours))
    if rounds > 0:
        colours = shorten(Replayer(preds, g.pid, g.n_paints), np.array(colours, dtype=np.int64), rounds).tolist()
    return colours


def direction_tasks(succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray, width: int,
                    rounds_per_batch: float) -> tuple[tuple, tuple]:
    """The forwards and the backwards search: (graph, predecessor lists, width, rounds per batch) each."""
    n = len(paints)
    b_succ, b_edges, b_paints = backwards(edges, paints)
    return ((_Graph.of(succ, edges, paints), neighbour_lists(edges, n, 1), width, rounds_per_batch),
            (_Graph.of(b_succ, b_edges, b_paints), neighbour_lists(b_edges, n, 1), width, rounds_per_batch))


def backwards(edges: np.ndarray, paints: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """The same problem painted last stroke first: (successor lists, edges, paints) with every edge
    reversed and stroke i renumbered n − 1 − i, so edges still go from lower to higher index. Its
    orders, read backwards, are the orders of the original."""
    n = len(paints)
    flipped = (n - 1 - edges[:, ::-1]).astype(np.int64)
    return neighbour_lists(flipped, n, 0), flipped, paints[::-1].copy()


PARALLEL_MIN_STROKES = 256   # smaller jobs search both directions in this process (a fork costs more)
EXACT_MAX_CELLS = 1 << 27    # the exhaustive search's level tables (states × paints × strokes, ~13 bytes a
                             # cell) above this are not tried: they would pass ~1.6 GiB, and never settle there


def paint_sequence(succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray, width: int,
                   rounds_per_batch: float = 0.0, exact_states: int = 0, workers: int = 1) -> list[np.ndarray]:
    """Batches (arrays of stroke indices, one paint each) in painting order. The beam, then
    ``rounds_per_batch`` rounds of local search for each batch of its sequence
    (``order.sequences.shorten``), run twice — from the first stroke
    forwards and from the last backwards (the search's choices differ, and either may end
    shorter) — side by side in two processes when ``workers`` (0: the CPU cores) allows two and
    the job has PARALLEL_MIN_STROKES strokes, keeping the fewer batches (forwards on a tie);
    then, with ``exact_states`` > 0, an exhaustive search for fewer batches
    (``fewest_batches_exact``) that keeps the result when it settles within that many states a
    level (skipped where its tables would pass EXACT_MAX_CELLS). The batches do not depend on
    ``workers``."""
    if len(paints) == 0:
        return []
    ahead_task, behind_task = direction_tasks(succ, edges, paints, width, rounds_per_batch)
    g = ahead_task[0]
    parallel = len(paints) >= PARALLEL_MIN_STROKES and (workers or available_cores()) > 1
    ahead, behind = side_by_side(_searched_sequence, ahead_task, behind_task, parallel)
    batches = min(g.replay(ahead), g.replay(behind[::-1]), key=len)
    if exact_states > 0 and exact_states * g.n_paints * len(paints) <= EXACT_MAX_CELLS:
        _, _, fewer = _exhaustive(g, len(batches), exact_states)
        if fewer is not None:
            batches = g.replay(fewer)
    return batches


def _exhaustive(g: _Graph, upper: int, max_states: int) -> tuple[int | None, int, list[int] | None]:
    """(fewest batches or None when a level outgrew ``max_states``, most states a level held, the
    paint sequence of an order with fewer than ``upper`` batches when there is one)."""
    done, met = g.start()
    peak = 1
    history: list[tuple[np.ndarray, np.ndarray]] = []
    for level in range(1, upper):
        done, met, parent, paint = g.grow(done, met)
        finished = np.flatnonzero(done.all(axis=1))
        if len(finished):
            row = int(finished[0])
            return level, peak, _walk_back(history, int(parent[row])) + [int(paint[row])]
        kept = np.flatnonzero(level + g.batches_left(done, met) <= upper - 1)
        _, first = np.unique(np.packbits(done[kept], axis=1), axis=0, return_index=True)   # exact, not hashed
        kept = kept[np.sort(first)]
        if len(kept) > PRE_DOMINANCE_FACTOR * max_states:     # give up before the quadratic comparison
            return None, max(peak, len(kept)), None
        kept = kept[_not_inside_another(done[kept])]
        peak = max(peak, len(kept))
        if len(kept) == 0:
            return upper, peak, None
        if len(kept) > max_states:
            return None, peak, None
        history.append((parent[kept], paint[kept]))
        done, met = done[kept], met[kept]
    return upper, peak, None


def fewest_batches_exact(succ: list[np.ndarray], edges: np.ndarray, paints: np.ndarray, upper: int,
                         max_states: int = 50_000) -> tuple[int | None, int]:
    """The fewest batches of any order respecting the precedences, proven by exhaustive search,
    given ``upper``: the batches of an order already found (the beam's). Level by level over
    maximal batches (enough, by the superset argument above) from nothing done, a state is dropped
    when its done strokes lie inside another's at the same level (never better) or when its batches
    so far plus the bound on those still needed exceed upper − 1 (it cannot beat the order found).
    The first level with a finished state is then the minimum; when every state is dropped, upper
    was. Returns (the minimum, or None when a level held more than ``max_states`` states, the
    most states a level held). The levels grow exponentially with the job: 256 strokes often
    settle within a thousand states, 1024 rarely."""
    if len(paints) == 0:
        return 0, 0
    minimum, peak, _ = _exhaustive(_Graph.of(succ, edges, paints), upper, max_states)
    return minimum, peak
