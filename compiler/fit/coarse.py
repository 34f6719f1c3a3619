"""A fit's first steps at a coarser resolution: the same strokes on a target of 1/``factor`` the
side, then the rest at full resolution.

The renderer's cost grows with painted area, so a step at half the side (a quarter of the pixels)
costs about a third of one at full, its fixed costs being the same. Strokes find their places and
cans (the moves that need many steps) as well on the coarse target; the fine steps then sharpen
edges and widths. Everything in pixels is scaled with the raster: points, widths and their
learning rates by 1/factor, the spray model's bounds as ``bounds.fit_bounds`` at 1/factor the
pixels per metre (the hiding a pass lays per pixel of width, and the axes' acceleration in
pixels), so the coarse strokes obey the same robot as the fine ones.
"""
from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as F

from saypaint.compiler.fit.params import StrokeParams

COARSE_FACTOR = 2
"""The coarse phase's raster: half the side (a quarter of the pixels). At a quarter the side the
narrowest strokes would be under a pixel wide."""


def scaled_settings(s, scale: float, iterations: int, layer_from: float):
    """``s`` (a ``FitSettings``) for a raster ``scale`` times the side, taking ``iterations`` steps."""
    b = s.opacity_bounds
    if b is not None:
        b = dataclasses.replace(b, hide_flow_px=b.hide_flow_px * scale, curve_accel_px=b.curve_accel_px / scale)
    return dataclasses.replace(s, iterations=iterations, min_width_px=s.min_width_px * scale,
                               max_width_px=s.max_width_px * scale, lr_points=s.lr_points * scale,
                               lr_widths=s.lr_widths * scale, opacity_bounds=b, layer_from=layer_from)


def scaled_params(p: StrokeParams, scale: float) -> StrokeParams:
    """The strokes drawn on a raster ``scale`` times the side."""
    return StrokeParams(p.points.detach() * scale, p.widths.detach() * scale, p.colors.detach().clone(),
                        p.opacity.detach().clone(), p.n_segments.clone(),
                        None if p.paint is None else p.paint.clone())


def coarse_target(target: torch.Tensor, factor: int) -> torch.Tensor:
    """``target`` (H, W, 3) averaged over factor × factor blocks (a partial block at the far edges
    averages what it has)."""
    h, w = target.shape[:2]
    x = target.permute(2, 0, 1)[None]
    x = F.pad(x, (0, (-w) % factor, 0, (-h) % factor), mode="replicate")
    return F.avg_pool2d(x, factor)[0].permute(1, 2, 0).contiguous()


def split_steps(iterations: int, coarse_share: float) -> tuple[int, int]:
    """(coarse, fine) steps: ``coarse_share`` of them coarse, at least one fine where any are."""
    coarse = min(int(round(coarse_share * iterations)), max(0, iterations - 1))
    return coarse, iterations - coarse


def schedule_text(s) -> str:
    """The steps a fit takes, for the log: "150 iterations (100 at half resolution)"."""
    coarse, _ = split_steps(s.iterations, s.coarse_share)
    side = {2: "half"}.get(COARSE_FACTOR, f"1/{COARSE_FACTOR}")
    return f"{s.iterations} iterations" + (f" ({coarse} at {side} resolution)" if coarse else "")


def fit_schedule(params: StrokeParams, target: torch.Tensor, background: torch.Tensor, s, renderer,
                 factor: int = COARSE_FACTOR, progress=None) -> tuple[StrokeParams, list[float]]:
    """``fit_strokes`` with ``s.coarse_share`` of its steps on the target (and a picture
    background) at 1/``factor`` the side. The fine steps start from the coarse fit's cans and
    layering, layered from their first step. ``progress`` wraps each phase's steps."""
    from saypaint.compiler.fit.raster import fit_strokes
    wrap = {} if progress is None else {"progress": progress}
    coarse, fine = split_steps(s.iterations, s.coarse_share)
    if coarse == 0 or factor == 1:
        return fit_strokes(params, target, background, s, renderer, **wrap)
    small_bg = coarse_target(background, factor) if background.dim() == 3 else background
    first, losses = fit_strokes(scaled_params(params, 1.0 / factor), coarse_target(target, factor), small_bg,
                                scaled_settings(s, 1.0 / factor, coarse, s.layer_from), renderer, **wrap)
    params, rest = fit_strokes(scaled_params(first, float(factor)), target, background,
                               dataclasses.replace(scaled_settings(s, 1.0, fine, 0.0), hard_fraction=1.0), renderer,
                               **wrap)
    return params, losses + rest
