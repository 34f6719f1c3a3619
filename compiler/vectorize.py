"""``vectorize`` pass: the job's target raster → strokes that reproduce it.

Method ``bezier`` (report Stage II-B): N cubic-Bézier strokes fitted by Adam through the
differentiable renderer, by default with colours tied to the palette's cans during the fit. Method ``gaussian`` (report Stage II-A): SLIC regions, each painted by a
trajectory of Gaussians (see gaussian_fit). Strokes come out in metres, in painting order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
import torch

from saypaint.errors import SaypaintError
from saypaint.ir import Job, Palette
from saypaint.palettes import check_palette_option, load_palette
from saypaint.options import check_range, option
from saypaint.passes import PassContext, register_pass

from PIL import Image

from . import diffvg_adapter
from .gaussian_regions import fit_gaussian_regions, gaussian_strokes
from .gaussian_fit import GaussianSettings
from .raster_fit import FitSettings, final_mse, fit_strokes
from .renderer import render
from .stroke_init import default_length_px, image_strokes, random_strokes
from .stroke_params import StrokeParams, to_ir_strokes


@dataclass(frozen=True)
class VectorizeConfig:
    method: Literal["bezier", "gaussian"] = option(
        "bezier", "bezier: Bézier strokes fitted through the renderer; gaussian: the report's SLIC regions + "
        "Gaussian trajectories")
    strokes: int = option(256, "bezier: number of strokes to fit")
    iterations: Optional[int] = option(None, "optimisation steps (default: 150 for bezier, 80 for gaussian)")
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
    palette: str = option("default-24", "cans the fit is constrained to (shipped name or .gpl/.json file), "
                          "or 'free' for unconstrained colours")
    regions: int = option(50, "gaussian: SLIC regions K (the report suggests 20–70)")
    points: int = option(8, "gaussian: Gaussians per region trajectory N")
    adaptive_points: bool = option(False, "gaussian: N per region from its area and boundary raggedness")
    min_points: int = option(4, "gaussian: fewest points per region with adaptive_points")
    max_points: int = option(32, "gaussian: most points per region with adaptive_points")
    circle_radius_px: float = option(10.0, "gaussian: radius r of the initial circle (fit pixels)")
    sigma_c: float = option(2.0, "gaussian: c in the initial σ_i = c + i/N (fit pixels)")
    alpha: float = option(10.0, "gaussian: weight α of the region-mask term")
    beta: float = option(0.05, "gaussian: weight β of the trajectory-length term")
    lr_xy: float = option(100.0, "gaussian: SGD learning rate for the Gaussians' means")
    lr_sigma: float = option(0.004, "gaussian: SGD learning rate for σ")
    fit_resolution: int = option(128, "gaussian: width in pixels the regions are fitted at")
    compactness: float = option(10.0, "gaussian: SLIC compactness (higher: squarer regions)")
    skip_background: bool = option(True, "gaussian: paint no stroke for regions of the canvas colour")

    def __post_init__(self):
        check_range("strokes", self.strokes, 1, 100_000)
        if self.iterations is not None:
            check_range("iterations", self.iterations, 0, 1_000_000)
        check_range("segments", self.segments, 1, 16)
        check_range("samples", self.samples, 2, 128)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        check_range("edge_weight", self.edge_weight, 0, None)
        check_range("regions", self.regions, 1, 10_000)
        check_range("points", self.points, 2, 1024)
        check_range("fit_resolution", self.fit_resolution, 8, 4096)
        check_palette_option(self.palette)
        if self.min_points > self.max_points or self.min_points < 2:
            raise SaypaintError(f"min_points ({self.min_points}) must be ≥ 2 and ≤ max_points ({self.max_points})",
                                "set 2 ≤ min_points ≤ max_points")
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
    """Target raster → strokes: Bézier strokes fitted through the renderer, or the report's Gaussian regions."""
    if cfg.method == "gaussian":
        return vectorize_gaussian(job, cfg, ctx)
    return vectorize_bezier(job, cfg, ctx)


def fit_palette(cfg: VectorizeConfig) -> Palette | None:
    """The cans the fit is tied to, or None for free colours."""
    if cfg.palette == "free":
        return None
    return load_palette(cfg.palette)


def gaussian_settings(cfg: VectorizeConfig) -> GaussianSettings:
    return GaussianSettings(regions=cfg.regions, points=cfg.points, adaptive_points=cfg.adaptive_points,
                            min_points=cfg.min_points, max_points=cfg.max_points, radius_px=cfg.circle_radius_px,
                            sigma_c=cfg.sigma_c, alpha=cfg.alpha, beta=cfg.beta, lr_xy=cfg.lr_xy,
                            lr_sigma=cfg.lr_sigma, iterations=80 if cfg.iterations is None else cfg.iterations,
                            compactness=cfg.compactness)


def vectorize_gaussian(job: Job, cfg: VectorizeConfig, ctx: PassContext) -> Job:
    canvas = job.canvas
    fit_w = cfg.fit_resolution
    fit_h = max(1, round(fit_w * canvas.raster_height / canvas.raster_width))
    image = np.asarray(Image.fromarray(job.target).resize((fit_w, fit_h), Image.Resampling.LANCZOS),
                       dtype=np.float64) / 255.0
    result = fit_gaussian_regions(image, gaussian_settings(cfg), canvas.background, ctx.device,
                                  progress=lambda it: ctx.progress(it, total=cfg.iterations or 80, desc="gaussian"))
    palette = fit_palette(cfg)
    strokes = gaussian_strokes(result, canvas, fit_w, fit_h, cfg.skip_background, palette)
    skipped = " (regions of the canvas colour left unpainted)" if cfg.skip_background else ""
    ctx.log(f"{result.regions.colors.shape[0]} SLIC regions, {int(result.valid.sum())} Gaussians: masked MSE "
            f"{result.mse:.5f}; {len(strokes)} strokes{skipped}")
    if not strokes:
        raise SaypaintError("the picture has nothing to paint: every region has the canvas colour",
                            "use another background colour (image.background) or skip_background=false")
    return job.replace(strokes=strokes, palette=palette, plan=None, trajectory=None, joint_trajectory=None)


def vectorize_bezier(job: Job, cfg: VectorizeConfig, ctx: PassContext) -> Job:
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
    iterations = 150 if cfg.iterations is None else cfg.iterations
    palette = fit_palette(cfg)
    settings = FitSettings(iterations=iterations, lr_points=cfg.lr_points, lr_widths=cfg.lr_widths,
                           lr_colors=cfg.lr_colors, min_width_px=cfg.min_width_m * ppm,
                           max_width_px=cfg.max_width_m * ppm, learn_opacity=cfg.learn_opacity,
                           profile=cfg.profile, samples=cfg.samples, edge_weight=cfg.edge_weight,
                           palette=None if palette is None else tuple(map(tuple, palette.rgb_array())))
    gen = torch.Generator().manual_seed(ctx.step_seed())
    width_px = float(np.sqrt(settings.min_width_px * settings.max_width_px))
    params = initial_strokes(cfg, target, background, width_px, gen)
    if cfg.width_per_point:
        params.widths = params.point_widths().clone()
    if not cfg.learn_opacity and cfg.init == "random":
        params.opacity = torch.ones_like(params.opacity)
    start_mse = final_mse(params, target, background, settings, renderer)
    params, _ = fit_strokes(params, target, background, settings, renderer,
                            progress=lambda it: ctx.progress(it, total=iterations, desc="vectorize"))
    mse = final_mse(params, target, background, settings, renderer)
    tied = f", colours tied to the {len(palette.paints)} cans of '{palette.name}'" if palette else ""
    ctx.log(f"fitted {params.count} strokes in {iterations} iterations{tied}: MSE {start_mse:.5f} → {mse:.5f}")
    return job.replace(strokes=to_ir_strokes(params, canvas, palette), palette=palette, plan=None, trajectory=None,
                       joint_trajectory=None)
