"""Precedences by the plain overlap rule, without the per-pixel budget: a yardstick for benchmarks."""
from __future__ import annotations

import numpy as np

from saypaint.compiler.order.occlusion import overlapping, paint_pairs, unique_edges


def overlap_edges(strokes, canvas, profile: str = "spray", device: str = "cpu",
                  overlap_tolerance: float = 0.0) -> np.ndarray:
    """The plain overlap rule alone, edges i → j (i < j, (E, 2), sorted): strokes of different
    paint whose footprints overlap, α_i·α_j > ``overlap_tolerance`` at some pixel (0: they share a pixel at
    all). Without the per-pixel budget no bound on what an order changes follows; benchmarks use it
    to show what the rule as written allows."""
    _, row_stroke, alpha, a, b = paint_pairs(strokes, canvas, profile, device)
    ordered = overlapping(alpha, a, b, overlap_tolerance)
    return unique_edges(row_stroke[a][ordered], row_stroke[b][ordered], len(strokes)).astype(np.int64)
