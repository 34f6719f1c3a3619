"""The precedence DAG's basic tables, shared by the order pass's searches and the change bound:
successor and predecessor lists, paint ids, chain counts per paint, reachability."""
from __future__ import annotations

import numpy as np

REACHABILITY_MAX_STROKES = 8000   # the (n, n) reachability table is n² bytes; larger jobs do without it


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
