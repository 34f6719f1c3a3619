"""Shorter paint sequences: a local search after the beam (``order.batches``).

A paint sequence C (one paint per batch) fixes the order: replaying it, each batch paints every
stroke of its paint whose predecessors are done, so stroke s lands in the first batch of its paint
after the latest batch of its predecessors — one pass in topological levels, vectorised over many
candidate sequences at once. A sequence is feasible when every stroke lands somewhere. The search
* prunes: drops any batch whose removal keeps the sequence feasible (its strokes move to later
  batches of the same paint), until none can go;
* walks the plateau: moves one batch up to half the sequence away (a feasible sequence of the same
  length), preferring the move that makes batch sizes most uneven, so small batches drain until
  they empty and drop out. Far moves let the walk leave plateaus that near ones stall on (a
  2048-stroke job, forwards: 4000 rounds of 48 moves by up to 8 places stall at 227 changes, by up
  to 64 at 223).
Seeded, so the same job gives the same sequence.
"""
from __future__ import annotations

import numpy as np

MOVE_REACH_MIN = 8    # a batch moves up to half the sequence's length of places, or at least this many
MOVE_SAMPLES = 96     # moves tried per round
PRUNE_EVERY = 5       # rounds between tries at dropping any batch (an emptied batch drops at once)


class Replayer:
    """Batch index of every stroke for many paint sequences of one length at once.

    Sequences that agree with a reference sequence before position ``start`` land every stroke the
    reference lands before ``start`` in the same batch (its predecessors land earlier still, and
    the same batches come first), and every other stroke at ``start`` or later. So candidates
    that change the reference from ``start`` on replay only those later strokes, reading the
    next-batch table from ``start`` on: the same batches, for less work (pruning's candidates,
    which differ from ``start`` on by construction)."""

    def __init__(self, preds: list[np.ndarray], pid: np.ndarray, n_paints: int):
        n = len(pid)
        self.n, self.pid, self.n_paints = n, pid, n_paints
        level = np.zeros(n, dtype=np.int64)
        for s in range(n):                      # edges go from lower to higher index
            if len(preds[s]):
                level[s] = 1 + level[preds[s]].max()
        self.levels = []
        for lv in range(int(level.max(initial=-1)) + 1):
            nodes = np.flatnonzero(level == lv)
            counts = np.array([len(preds[s]) for s in nodes], dtype=np.int64)
            inner = nodes[counts > 0]
            flat = np.concatenate([preds[s] for s in inner]) if len(inner) else np.zeros(0, dtype=np.int64)
            starts = np.r_[0, np.cumsum(counts[counts > 0])[:-1]].astype(np.int64)
            self.levels.append((nodes[counts == 0], inner, flat, starts, counts[counts > 0]))

    def batches(self, seqs: np.ndarray, start: int = 0, reference: np.ndarray | None = None) -> np.ndarray:
        """(K, n) batch of each stroke under each sequence (K, L); L where it lands in none. With
        ``start``, every sequence agrees before it with the one whose batches are ``reference``
        (n,). Worked out stroke-major, (n, K), so that gathering a level's predecessors takes whole
        rows, and the next-batch table is read through flat indices (both far quicker than column
        gathers)."""
        k, length = seqs.shape
        dtype = np.int16 if length < 2 ** 15 - 2 else np.int32
        span = length - start
        nxt = np.empty((span + 2, self.n_paints, k), dtype=dtype)   # nxt[q - start, c, k]: first c-batch ≥ q
        nxt[span:] = length
        rows = np.arange(k)
        for q in range(length - 1, start - 1, -1):
            nxt[q - start] = nxt[q - start + 1]
            nxt[q - start, seqs[:, q], rows] = q
        table = nxt.reshape(-1)
        out = np.empty((self.n, k), dtype=dtype)
        free = None
        if start:
            free = reference >= start
            out[~free] = reference[~free, None]
        for roots, inner, flat, starts, counts in self.levels:
            if free is not None:
                roots = roots[free[roots]]
                keep = free[inner]
                if not keep.all():
                    inner, flat, counts = inner[keep], flat[np.repeat(keep, counts)], counts[keep]
                    starts = np.r_[0, np.cumsum(counts)[:-1]].astype(np.int64)
            if len(roots):
                out[roots] = nxt[0][self.pid[roots]]
            if len(inner):
                after = np.minimum(np.maximum.reduceat(out[flat], starts, axis=0) + 1, length + 1).astype(np.int64)
                if start:
                    after = np.maximum(after, start) - start   # no batch of its paint lies before start
                out[inner] = table[(after * self.n_paints + self.pid[inner][:, None]) * k + rows]
        return out.T

    def feasible(self, seqs: np.ndarray) -> np.ndarray:
        return self.batches(seqs).max(axis=1, initial=-1) < seqs.shape[1]


PRUNE_GROUPS = 8
"""Pruning tries the positions in this many groups, stopping at the first group with a batch that can go."""


def without(seq: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Rows of ``seq`` with one position dropped each."""
    keep = np.ones((len(positions), len(seq)), dtype=bool)
    keep[np.arange(len(positions)), positions] = False
    return np.broadcast_to(seq, keep.shape)[keep].reshape(len(positions), len(seq) - 1)


def moved(seq: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Rows of ``seq`` with the batch at src moved to index dst (of the result)."""
    rest = without(seq, src)
    out = np.empty((len(src), len(seq)), dtype=seq.dtype)
    for i, (s, d) in enumerate(zip(src.tolist(), dst.tolist())):
        out[i, :d], out[i, d], out[i, d + 1:] = rest[i, :d], seq[s], rest[i, d:]
    return out


def prune(rep: Replayer, seq: np.ndarray) -> np.ndarray:
    """Drop batches while the sequence stays feasible: each time the first batch that can go.

    A sequence's subsequences land no stroke earlier, so a batch that could not go stays needed
    once a later one has gone: after dropping the batch at i, the search goes on from i, trying
    the positions in groups and stopping at the first group with a batch that can go."""
    at = 0
    while len(seq) > 1 and at < len(seq):
        found = None
        reference = rep.batches(seq[None])[0]
        for group in np.array_split(np.arange(at, len(seq)), min(PRUNE_GROUPS, len(seq) - at)):
            if not len(group):
                continue
            cands = without(seq, group)                    # each agrees with seq before its position
            ok = np.flatnonzero(rep.batches(cands, int(group[0]), reference).max(axis=1, initial=-1) < len(seq) - 1)
            if len(ok):
                found = int(group[ok[0]])
                break
        if found is None:
            break
        seq, at = np.delete(seq, found), found
    return seq


def batch_sizes(batches: np.ndarray, length: int) -> np.ndarray:
    """(K, L) strokes per batch from ``Replayer.batches`` rows of feasible sequences."""
    k = len(batches)
    flat = (batches.astype(np.int64) + length * np.arange(k)[:, None]).ravel()
    return np.bincount(flat, minlength=k * length).reshape(k, length)


def shorten(rep: Replayer, seq: np.ndarray, rounds: int, seed: int = 0) -> np.ndarray:
    """Prune, then ``rounds`` of plateau moves: of MOVE_SAMPLES random moves of one batch by up to
    half the sequence (MOVE_REACH_MIN places at least), take the feasible one with the most uneven
    batch sizes (Σ size², never lower than now), so small batches drain until they empty and drop
    out."""
    rng = np.random.default_rng(seed)
    seq = prune(rep, np.asarray(seq))
    current = int((batch_sizes(rep.batches(seq[None]), len(seq)) ** 2).sum())
    for step in range(rounds):
        length = len(seq)
        if length < 3:
            break
        reach = max(MOVE_REACH_MIN, length // 2)
        src = rng.integers(0, length, MOVE_SAMPLES)
        dst = np.clip(src + rng.integers(1, reach + 1, MOVE_SAMPLES) * rng.choice([-1, 1], MOVE_SAMPLES),
                      0, length - 1)
        useful = (dst != src) & (seq[src] != seq[dst])
        if not useful.any():
            continue
        cands = moved(seq, src[useful], dst[useful])
        batches = rep.batches(cands)
        ok = batches.max(axis=1) < length
        if not ok.any():
            continue
        sizes = batch_sizes(batches[ok], length)
        score = (sizes ** 2).sum(axis=1)
        best = int(np.argmax(score))
        if score[best] < current:
            continue
        seq = cands[np.flatnonzero(ok)[best]]
        current = int(score[best])
        empty = sizes[best] == 0
        if empty.any() or step % PRUNE_EVERY == 0:
            seq = prune(rep, seq[~empty])
            current = int((batch_sizes(rep.batches(seq[None]), len(seq)) ** 2).sum())
    return prune(rep, seq)
