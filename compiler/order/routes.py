"""Short routes through strokes that may go in any order and either direction (one paint's batch).

Nearest free stroke end first, then 2-opt: reversing a run of strokes also flips each of them, which
is free of precedence here because strokes of one batch never constrain each other.
"""
from __future__ import annotations

import numpy as np


def nearest_neighbour(entry: np.ndarray, first: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Visit order and reversals, always moving to the nearest end of a stroke not yet painted."""
    k = len(first)
    left = np.ones(k, dtype=bool)
    pos = np.asarray(entry, dtype=float)
    order, reverse = np.empty(k, dtype=np.int64), np.empty(k, dtype=bool)
    for step in range(k):
        d0 = np.where(left, np.hypot(*(first - pos).T), np.inf)
        d1 = np.where(left, np.hypot(*(last - pos).T), np.inf)
        i0, i1 = int(np.argmin(d0)), int(np.argmin(d1))
        i, rev = (i0, False) if d0[i0] <= d1[i1] else (i1, True)
        order[step], reverse[step] = i, rev
        left[i] = False
        pos = first[i] if rev else last[i]
    return order, reverse


def two_opt(entry: np.ndarray, first: np.ndarray, last: np.ndarray, order: np.ndarray, reverse: np.ndarray,
            max_moves: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Best-improvement 2-opt on an open route from a fixed entry point to a free exit."""
    order, reverse = order.copy(), reverse.copy()
    k = len(order)
    if k < 2:
        return order, reverse
    for _ in range(max_moves if max_moves is not None else 4 * k):
        start = np.where(reverse[:, None], last[order], first[order])
        end = np.where(reverse[:, None], first[order], last[order])
        before = np.vstack([np.asarray(entry, dtype=float)[None], end[:-1]])     # point before stroke i
        after = start[1:]                                                     # start after stroke j (j < k−1)
        # Reversing run i..j: before[i] → end[j] and start[i] → after[j] replace before[i] → start[i]
        # and end[j] → after[j].
        old_in = np.hypot(*(before - start).T)
        new_in = np.hypot(before[:, None, 0] - end[None, :, 0], before[:, None, 1] - end[None, :, 1])
        old_out = np.r_[np.hypot(*(end[:-1] - after).T), 0.0]
        new_out = np.hypot(start[:, None, 0] - np.r_[after[:, 0], 0.0][None, :],
                           start[:, None, 1] - np.r_[after[:, 1], 0.0][None, :])
        new_out[:, -1] = 0.0
        gain = old_in[:, None] + old_out[None, :] - new_in - new_out
        gain[np.tril_indices(k, -1)] = 0.0
        i, j = np.unravel_index(int(np.argmax(gain)), gain.shape)
        if gain[i, j] <= 1e-12:
            break
        order[i:j + 1] = order[i:j + 1][::-1]
        reverse[i:j + 1] = ~reverse[i:j + 1][::-1]
    return order, reverse
