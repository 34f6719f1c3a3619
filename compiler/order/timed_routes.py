"""Quicker routes through one run of strokes of one paint, by travel time (``order.travel_times``).

Strokes of one paint never constrain each other, so inside a run any order and directions keep
the picture. A route is a sequence of nodes, node 2·i + r = stroke i painted reversed (r = 1) or
not; ``table[u, v]`` is the hop from leaving u to entering v, ``entry[v]`` the way in, and
``exit[u]`` the way out after the run's last stroke. Best-improvement moves, all candidates of a
kind scored at once: reversing a stretch (2-opt; a stretch of one is a flip) and moving one stroke
elsewhere, either way round.
"""
from __future__ import annotations

import numpy as np


def route_cost(nodes: np.ndarray, table: np.ndarray, entry: np.ndarray, exit_: np.ndarray) -> float:
    return float(entry[nodes[0]] + table[nodes[:-1], nodes[1:]].sum() + exit_[nodes[-1]])


def _best_reversal(nodes, table, entry, exit_):
    """(gain, i, j) of the best reversal of nodes[i..j] (j ≥ i)."""
    k = len(nodes)
    flipped = nodes ^ 1
    links = table[nodes[:-1], nodes[1:]]
    back = table[flipped[1:], flipped[:-1]]               # the same hop, the stretch reversed
    fwd_sum, back_sum = np.r_[0.0, np.cumsum(links)], np.r_[0.0, np.cumsum(back)]
    into = np.vstack([entry[None, :], table[nodes[:-1]]])  # into[i, v]: the way into position i
    out_of = np.hstack([table[:, nodes[1:]], exit_[:, None]])  # out_of[u, j]: the way on after position j
    old_in = into[np.arange(k), nodes]
    old_out = out_of[nodes, np.arange(k)]
    new_in = into[:, flipped]                              # (i, j): into position i, stroke j flipped
    new_out = out_of[flipped]                              # (i, j): stroke i flipped, on after j
    gain = (old_in[:, None] + old_out[None, :] + (fwd_sum[None, :k] - fwd_sum[:k, None])
            - new_in - new_out - (back_sum[None, :k] - back_sum[:k, None]))
    gain[np.tril_indices(k, -1)] = -np.inf
    i, j = np.unravel_index(int(np.argmax(gain)), gain.shape)
    return float(gain[i, j]), int(i), int(j)


def _best_move(nodes, table, entry, exit_):
    """(gain, i, g, node) of the best move of the stroke at position i into gap g (between
    positions g and g + 1, −1 before the first, k − 1 after the last), as ``node``."""
    k = len(nodes)
    if k < 2:
        return -np.inf, 0, 0, 0
    pos = np.arange(k)
    into = np.r_[entry[nodes[0]], table[nodes[:-1], nodes[1:]]]        # link into position i
    out = np.r_[table[nodes[:-1], nodes[1:]], exit_[nodes[-1]]]        # link out of position i
    bridge = np.empty(k)
    bridge[0] = entry[nodes[1]]
    bridge[-1] = exit_[nodes[-2]]
    bridge[1:-1] = table[nodes[:-2], nodes[2:]]
    saved = into + out - bridge                                       # removing position i
    gaps = np.arange(-1, k)
    gap_old = np.r_[entry[nodes[0]], table[nodes[:-1], nodes[1:]], exit_[nodes[-1]]]
    best = (-np.inf, 0, 0, 0)
    for flip in (0, 1):
        x = nodes ^ flip                                              # (k,) the moved stroke as placed
        left = np.where(gaps[None, :] >= 0, table[nodes[np.maximum(gaps, 0)]][:, x].T, entry[x][:, None])
        right = np.where(gaps[None, :] < k - 1, table[x][:, nodes[np.minimum(gaps + 1, k - 1)]],
                         exit_[x][:, None])
        gain = saved[:, None] - (left + right - gap_old[None, :])
        gain[(gaps[None, :] == pos[:, None]) | (gaps[None, :] == pos[:, None] - 1)] = -np.inf
        i, g = np.unravel_index(int(np.argmax(gain)), gain.shape)
        if gain[i, g] > best[0]:
            best = (float(gain[i, g]), int(i), int(gaps[g]), int(x[i]))
    return best


def polish(nodes: np.ndarray, table: np.ndarray, entry: np.ndarray, exit_: np.ndarray,
           max_moves: int | None = None) -> np.ndarray:
    """Apply the best reversal or move while one saves time (at most ``max_moves``, default 4k)."""
    nodes = np.asarray(nodes, dtype=np.int64).copy()
    k = len(nodes)
    for _ in range(max_moves if max_moves is not None else 4 * k):
        rev_gain, i, j = _best_reversal(nodes, table, entry, exit_)
        move_gain, mi, g, node = _best_move(nodes, table, entry, exit_)
        if max(rev_gain, move_gain) <= 1e-9:
            break
        if rev_gain >= move_gain:
            nodes[i:j + 1] = nodes[i:j + 1][::-1] ^ 1
        else:
            rest = np.delete(nodes, mi)
            at = g + 1 if g < mi else g
            nodes = np.insert(rest, at, node)
    return nodes
