"""Which strokes must keep their order: overlapping footprints, and a per-pixel budget on what any
allowed order can change.

Over a pixel's background, painting layer i then j instead of j then i changes the pixel by
α_i·α_j·(c_j − c_i), and the layers above only dim that. Any reordering of a pixel's layers is a
chain of such adjacent swaps, one per pair of layers it inverts, so it changes each channel by at
most Σ α_i·α_j·|c_i − c_j|∞ over the inverted pairs. Strokes of one paint swap exactly.

So two strokes of different paint are ordered where their footprints overlap: α_i·α_j above
``overlap_tolerance`` at some pixel (the colours are not weighed there). The fainter overlaps left
may swap, but many can meet at one pixel. Wherever the pairs that no path of edges orders could add
up past ``overlap_tolerance``, the largest of them get edges too, until no pixel can. Pairs ordered
through a chain of other strokes can never be inverted, so they do not count. Every order that
keeps the edges then changes no channel by more than ``overlap_tolerance``.
"""
from __future__ import annotations

import numpy as np

from saypaint.compiler.order.metrics import stroke_paints
from saypaint.compiler.order.precedence import REACHABILITY_MAX_STROKES, neighbour_lists, reachability
from saypaint.compiler.render.strokes import footprints

CHUNK_PAIRS = 1 << 16        # tile-sharing pairs weighed at a time (× tile² floats)


def _tile_pairs(tiles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (a, b), a < b, of footprint rows on the same tile."""
    starts = np.flatnonzero(np.r_[True, tiles[1:] != tiles[:-1]])
    sizes = np.diff(np.r_[starts, len(tiles)])
    rank = np.arange(len(tiles)) - np.repeat(starts, sizes)
    partners = np.repeat(sizes, sizes) - 1 - rank           # rows after this one on the same tile
    a = np.repeat(np.arange(len(tiles)), partners)
    b = a + np.arange(len(a)) - np.repeat(np.cumsum(partners) - partners, partners) + 1
    return a, b


def unique_edges(i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """The distinct pairs (i, j) as sorted (E, 2) rows (through 1-D keys: far quicker than rows)."""
    keys = np.unique(i.astype(np.int64) * n + j)
    return np.stack([keys // n, keys % n], 1)


def paint_pairs(strokes, canvas, profile: str, device: str):
    """Footprint rows and every pair (a, b) of rows of different paint sharing a tile."""
    tiles, row_stroke, alpha = footprints(strokes, canvas, profile=profile, device=device)
    a, b = _tile_pairs(tiles)
    paints = stroke_paints(strokes)
    differ = paints[row_stroke[a]] != paints[row_stroke[b]]
    return tiles, row_stroke, alpha, a[differ], b[differ]


def overlapping(alpha: np.ndarray, a: np.ndarray, b: np.ndarray, overlap_tolerance: float) -> np.ndarray:
    """Which row pairs overlap by more than ``overlap_tolerance`` (α_a·α_b) at some pixel of their tile."""
    ordered = np.zeros(len(a), dtype=bool)
    for lo in range(0, len(a), CHUNK_PAIRS):                 # bounded memory
        sl = slice(lo, lo + CHUNK_PAIRS)
        ordered[sl] = (alpha[a[sl]] * alpha[b[sl]]).max(axis=1) > overlap_tolerance
    return ordered


def occlusion_edges(strokes, canvas, profile: str = "spray", device: str = "cpu",
                    overlap_tolerance: float = 0.5 / 255) -> np.ndarray:
    """Edges i → j (i < j, (E, 2), sorted): strokes of different paint whose footprints overlap
    by more than ``overlap_tolerance``, and fainter overlaps where they add up, so that no order keeping the
    edges changes any pixel channel of the fit's picture by more than ``overlap_tolerance`` (0: strokes of
    different paint that share a pixel stay ordered)."""
    n = len(strokes)
    tiles, row_stroke, alpha, a, b = paint_pairs(strokes, canvas, profile, device)
    colours = np.array([s.color for s in strokes], dtype=np.float32).reshape(-1, 3)
    gap = np.abs(colours[row_stroke[a]] - colours[row_stroke[b]]).max(axis=1)
    ordered = overlapping(alpha, a, b, overlap_tolerance)
    i, j = row_stroke[a], row_stroke[b]                       # i < j: rows are sorted by stroke index
    edges = unique_edges(i[ordered], j[ordered], n)

    # The rest may swap; weigh them pixel by pixel and order the largest where they add up.
    rest = np.flatnonzero(~ordered & (gap > 0))
    if len(rest) == 0:
        return edges.astype(np.int64)
    pair, px, w = [], [], []
    for lo in range(0, len(rest), CHUNK_PAIRS):               # kept sparse: (pair, pixel, term) where the term is > 0
        r = rest[lo:lo + CHUNK_PAIRS]
        terms = alpha[a[r]] * alpha[b[r]] * gap[r, None]
        k, col = np.nonzero(terms)
        pair.append(lo + k)
        px.append(tiles[a[r[k]]] * alpha.shape[1] + col)
        w.append(terms[k, col])
    pair, px, w = np.concatenate(pair), np.concatenate(px), np.concatenate(w).astype(np.float64)
    crowded = np.bincount(px, w)[px] > overlap_tolerance      # pixels that could go over, every pair free
    pair, px, w = pair[crowded], px[crowded], w[crowded]
    if len(w) == 0:
        return edges.astype(np.int64)
    by = np.lexsort((-w, px))                                 # each pixel's terms, largest first
    pair, px, w = pair[by], px[by], w[by]
    first = np.r_[0, np.flatnonzero(px[1:] != px[:-1]) + 1]
    i, j = i[rest], j[rest]
    while True:
        if n <= REACHABILITY_MAX_STROKES:        # else only direct edges count as ordered
            free = ~reachability(neighbour_lists(edges, n, 0))[i, j]
        else:
            free = ~np.isin(i.astype(np.int64) * n + j, edges[:, 0] * n + edges[:, 1])
        live = free[pair]
        term = np.where(live, w, 0.0)
        worst = np.add.reduceat(term, first)                  # per pixel, over the pairs still free
        if not (worst > overlap_tolerance).any():
            return edges.astype(np.int64)
        # At each such pixel, order its free pairs from the largest term down until the rest fit.
        sums = np.cumsum(term)
        before = sums - term - np.repeat((sums - term)[first], np.diff(np.r_[first, len(px)]))
        take = live & (np.repeat(worst, np.diff(np.r_[first, len(px)])) - before > overlap_tolerance)
        edges = unique_edges(np.r_[edges[:, 0], i[pair[take]]], np.r_[edges[:, 1], j[pair[take]]], n)
