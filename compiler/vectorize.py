"""``vectorize`` pass: the job's target raster → strokes that reproduce it.

Method ``bezier`` (report Stage II-B): N cubic-Bézier strokes fitted by Adam through the
differentiable renderer. Strokes come out in metres, in painting order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch

from saypaint.errors import SaypaintError
from saypaint.ir import Job
from saypaint.options import check_range, option
from saypaint.passes import PassContext, register_pass

from . import diffvg_adapter
from .raster_fit import FitSettings, final_mse, fit_strokes
from .renderer import render
from .stroke_init import default_length_px, image_strokes, random_strokes
from .stroke_params import StrokeParams, to_ir_strokes


@dataclass(frozen=True)
class VectorizeConfig:
    method: Literal["bezier"] = option("bezier", "bezier: Bézier strokes fitted through the renderer")
    strokes: int = option(256, "number of strokes to fit")
    iterations: int = option(150, "optimisation steps")
    segments: int = option(2, "cubic segments per stroke (random init: up to this many)")
    init: Literal["image", "random"] = option("image", "image: placed where the error is largest, along "
                                              "image structure; random: diffvg painterly style")
    lr_points: float = option(1.0, "Adam learning rate for control points (pixels)")
    lr_widths: float = option(0.1, "Adam learning rate for widths (pixels)")
    lr_colors: float = option(0.01, "Adam learning rate for colours and opacity")
    min_width_m: float = option(0.008, "narrowest stroke (m)")
    max_width_m: float = option(0.04, "widest stroke (m)")
    width_per_point: bool = option(False, "fit a width at every control point instead of one per stroke")
    learn_opacity: bool = option(True, "fit each stroke's opacity (else opaque)")
    profile: Literal["spray", "brush"] = option("spray", "stroke cross-section the fit renders with")
    edge_weight: float = option(0.0, "weight of the edge-aware term (Sobel gradients at 2 scales) added to MSE")
    samples: int = option(16, "line pieces per Bézier segment in the renderer")
    renderer: Literal["saypaint", "diffvg"] = option("saypaint", "differentiable renderer (diffvg needs pydiffvg)")

    def __post_init__(self):
        check_range("strokes", self.strokes, 1, 100_000)
        check_range("iterations", self.iterations, 0, 1_000_000)
        check_range("segments", self.segments, 1, 16)
        check_range("samples", self.samples, 2, 128)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        check_range("edge_weight", self.edge_weight, 0, None)
        if self.max_width_m < self.min_width_m:
            raise SaypaintError(f"max_width_m ({self.max_width_m}) is below min_width_m ({self.min_width_m})",
                                "set max_width_m ≥ min_width_m")


def target_tensor(job: Job, device: str) -> torch.Tensor:
    return torch.as_tensor(np.asarray(job.target, dtype=np.float32) / 255.0, device=device)


def initial_strokes(cfg: VectorizeConfig, target: torch.Tensor, background: torch.Tensor,
                    width_px: float, gen: torch.Generator) -> StrokeParams:
    h, w = target.shape[:2]
    if cfg.init == "random":
        return random_strokes(cfg.strokes, h, w, cfg.segments, 0.025, width_px, gen, device=target.device)
    return image_strokes(target, background, cfg.strokes, cfg.segments, width_px, default_length_px(h, w), gen,
                         cfg.profile)


@register_pass("vectorize", VectorizeConfig, requires=("target",), provides=("strokes",))
def vectorize(job: Job, cfg: VectorizeConfig, ctx: PassContext) -> Job:
    """Target raster → strokes fitted by gradient descent through the differentiable renderer."""
    renderer = render
    if cfg.renderer == "diffvg":
        renderer = diffvg_adapter.render_diffvg
        if not diffvg_adapter.available():
            raise SaypaintError("renderer=diffvg needs pydiffvg, which is not installed",
                                "install pydiffvg, or use --set vectorize.renderer=saypaint")
    canvas = job.canvas
    target = target_tensor(job, ctx.device)
    background = torch.tensor(canvas.background, dtype=torch.float32, device=ctx.device)
    ppm = canvas.pixels_per_m
    settings = FitSettings(iterations=cfg.iterations, lr_points=cfg.lr_points, lr_widths=cfg.lr_widths,
                           lr_colors=cfg.lr_colors, min_width_px=cfg.min_width_m * ppm,
                           max_width_px=cfg.max_width_m * ppm, learn_opacity=cfg.learn_opacity,
                           profile=cfg.profile, samples=cfg.samples, edge_weight=cfg.edge_weight)
    gen = torch.Generator().manual_seed(ctx.step_seed())
    width_px = float(np.sqrt(settings.min_width_px * settings.max_width_px))
    params = initial_strokes(cfg, target, background, width_px, gen)
    if cfg.width_per_point:
        params.widths = params.point_widths().clone()
    if not cfg.learn_opacity and cfg.init == "random":
        params.opacity = torch.ones_like(params.opacity)
    start_mse = final_mse(params, target, background, settings, renderer)
    params, _ = fit_strokes(params, target, background, settings, renderer,
                            progress=lambda it: ctx.progress(it, total=cfg.iterations, desc="vectorize"))
    mse = final_mse(params, target, background, settings, renderer)
    ctx.log(f"fitted {params.count} strokes in {cfg.iterations} iterations: MSE {start_mse:.5f} → {mse:.5f}")
    return job.replace(strokes=to_ir_strokes(params, canvas), plan=None, trajectory=None, joint_trajectory=None)
