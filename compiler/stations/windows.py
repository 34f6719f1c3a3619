"""Which base poses cover which strokes: every stroke lies wholly inside the reach window of at
least one station, so none is cut.

A stroke's extent is its box (points, half its widest width) grown by a margin for the run-ups and
travel around it. Along one axis the fewest windows of length W that each interval lies wholly
inside are found greedily: take the uncovered interval that starts first and put a window's start
there (any cover has a window holding that interval, and it can slide right to its start without
losing another, since nothing uncovered starts before it). On a grid the rows are covered first
along y, each stroke joins the first row that holds it, and each row's strokes are covered along x.
"""
from __future__ import annotations

import numpy as np


def stroke_extents(strokes, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (n, 2): the canvas box each stroke's paint and run-ups need."""
    lo = np.empty((len(strokes), 2))
    hi = np.empty((len(strokes), 2))
    for i, s in enumerate(strokes):
        pts = s.sample()
        pad = float(np.max(s.widths)) / 2 + margin_m
        lo[i], hi[i] = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    return lo, hi


def cover_1d(lo: np.ndarray, hi: np.ndarray, size: float) -> list[float]:
    """Starts of the fewest windows [a, a + size] such that every interval [lo, hi] (each at most
    ``size`` long) lies inside one. The last window slides back as far as the intervals allow, so
    windows overrun the far end as little as they can; a lone window is centred."""
    end = float(hi.max(initial=-np.inf))
    starts: list[float] = []
    covered = np.zeros(len(lo), dtype=bool)
    for i in np.argsort(lo, kind="stable"):
        if covered[i]:
            continue
        a = max(float(hi[i]) - size, min(float(lo[i]), end - size))
        starts.append(a)
        covered |= (lo >= a - 1e-12) & (hi <= a + size + 1e-12)
    if len(starts) == 1:                      # one window: centred on what it holds
        starts = [(float(lo.min()) + end - size) / 2]
    return starts


def inside(lo: np.ndarray, hi: np.ndarray, offsets: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    """(n, S): stroke i's extent lies inside station k's window."""
    w = np.asarray(window)
    return np.all((lo[:, None, :] >= offsets[None, :, :] - 1e-9)
                  & (hi[:, None, :] <= offsets[None, :, :] + w + 1e-9), axis=2)


def rail_offsets(lo: np.ndarray, hi: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    """One row of stations along x, its window centred on the strokes' height."""
    y = (float(lo[:, 1].min()) + float(hi[:, 1].max())) / 2 - window[1] / 2
    return np.array([(x, y) for x in cover_1d(lo[:, 0], hi[:, 0], window[0])]).reshape(-1, 2)


def grid_offsets(lo: np.ndarray, hi: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    """Rows along y, then each row's strokes along x; stations in a snake (row by row, every other
    row right to left), so that one after the other they are neighbours."""
    rows = cover_1d(lo[:, 1], hi[:, 1], window[1])
    left = np.ones(len(lo), dtype=bool)
    out, row = [], 0
    for y in rows:
        mine = left & (lo[:, 1] >= y - 1e-12) & (hi[:, 1] <= y + window[1] + 1e-12)
        left &= ~mine
        if not mine.any():
            continue
        xs = cover_1d(lo[mine, 0], hi[mine, 0], window[0])
        out += [(x, y) for x in (xs if row % 2 == 0 else xs[::-1])]
        row += 1
    return np.array(out).reshape(-1, 2)
