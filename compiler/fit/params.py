"""Strokes as optimisable tensors (raster pixels) and their conversion to and from the IR."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from saypaint.job.ir import Canvas, Palette, Stroke


@dataclass
class StrokeParams:
    """N strokes of up to K cubic segments: points (N, 3K+1, 2) px, widths (N,) or (N, 3K+1) px,
    colours (N, 3), opacity (N,), and how many segment slots each stroke uses."""

    points: torch.Tensor
    widths: torch.Tensor
    colors: torch.Tensor
    opacity: torch.Tensor
    n_segments: torch.Tensor
    paint: torch.Tensor | None = None
    """Palette index per stroke after a palette-constrained fit (colours are then those cans)."""

    @property
    def count(self) -> int:
        return self.points.shape[0]

    def point_widths(self) -> torch.Tensor:
        """Widths per control point, broadcasting a per-stroke width."""
        if self.widths.dim() == 1:
            return self.widths[:, None].expand(-1, self.points.shape[1])
        return self.widths

    def tensors(self) -> list[torch.Tensor]:
        return [self.points, self.widths, self.colors, self.opacity]

    def detach(self) -> StrokeParams:
        return StrokeParams(*(t.detach().clone() for t in self.tensors()), self.n_segments.clone(),
                            None if self.paint is None else self.paint.clone())


def to_ir_strokes(params: StrokeParams, canvas: Canvas, palette: Palette | None = None) -> tuple[Stroke, ...]:
    """Pixel-space parameters → IR strokes in metres (each trimmed to the segments it uses); strokes
    with a paint index take that can's colour exactly (not its float32 image)."""
    pts = params.points.detach().double().cpu().numpy()
    wid = params.point_widths().detach().double().cpu().numpy()
    col = params.colors.detach().double().clamp(0, 1).cpu().numpy()
    op = params.opacity.detach().double().clamp(1e-3, 1).cpu().numpy()
    nseg = params.n_segments.cpu().numpy()
    paint = None if params.paint is None else params.paint.cpu().numpy()
    m_per_px = 1.0 / canvas.pixels_per_m
    out = []
    for i in range(params.count):
        n = 3 * int(nseg[i]) + 1
        xy = np.clip(canvas.from_pixels(pts[i, :n]), [0, 0], [canvas.width_m, canvas.height_m])
        color = tuple(col[i]) if paint is None or palette is None else palette.paints[int(paint[i])].rgb
        out.append(Stroke(points=xy, widths=wid[i, :n] * m_per_px, color=color, kind="bezier",
                          opacity=float(op[i]), paint=None if paint is None else int(paint[i])))
    return tuple(out)
