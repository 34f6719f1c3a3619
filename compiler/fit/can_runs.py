"""Strokes kept in can layers, so the painting changes cans as seldom as the budget asks.

A job's painting order is the fit's stroke order up to precedences, and every change from one
can to another costs the robot ``can_change_s``. Left free, the fit layers strokes of different
cans as it likes and the order inherits the changes. Under a budget of R runs per can the strokes
are split by depth into R bands (quantiles of their place in the order); within a band they are
grouped by can, the cans in the order of their strokes' mean place there, each group keeping its
own order. Every can is then painted in at most R runs, and strokes move only within their band.
The fit re-sorts after every can reassignment and fits the geometry to the order it will be
painted in.
"""
from __future__ import annotations

import numpy as np
import torch


def layered_order(paint: np.ndarray, runs: int) -> np.ndarray:
    """The permutation (new position → old) that paints ``paint`` (per stroke, in today's order)
    in at most ``runs`` runs per can, moving each stroke only within its depth band."""
    n = len(paint)
    band = (np.arange(n) * runs) // max(n, 1)
    place = np.arange(n, dtype=float)
    keys = np.empty(n)
    for b in range(runs):
        mine = np.flatnonzero(band == b)
        if not len(mine):
            continue
        cans, inverse = np.unique(paint[mine], return_inverse=True)
        mean = np.bincount(inverse, weights=place[mine]) / np.bincount(inverse)
        rank = np.empty(len(cans))
        rank[np.lexsort((cans, mean))] = np.arange(len(cans))
        keys[mine] = rank[inverse]
    return np.lexsort((place, keys, band))


def runs_per_can(paint: np.ndarray) -> int:
    """The most runs any can is painted in, in this order."""
    if not len(paint):
        return 0
    starts = paint[np.r_[True, paint[1:] != paint[:-1]]]
    return int(np.bincount(starts).max())


def permute_(tensors: list[torch.Tensor], optimizer: torch.optim.Optimizer | None, perm: np.ndarray) -> None:
    """Reorder the strokes of each (N, …) tensor in place, and the optimiser's moments with them."""
    index = torch.as_tensor(perm, device=tensors[0].device)
    with torch.no_grad():
        for t in tensors:
            t.copy_(t[index])
            state = optimizer.state.get(t) if optimizer is not None else None
            for value in (state or {}).values():
                if torch.is_tensor(value) and value.dim() and value.shape[0] == len(perm):
                    value.copy_(value[index])
