"""``vectorize`` pass: the job's target raster → strokes that reproduce it.

Method ``bezier`` (report Stage II-B): N cubic-Bézier strokes fitted by Adam through the
differentiable renderer, by default with colours tied to the palette's cans during the fit.
Method ``gaussian`` (report Stage II-A): SLIC regions, each painted by a trajectory of Gaussians
(``fit.gaussian``). Strokes come out in metres, in painting order.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import torch
from PIL import Image

from saypaint.compiler.fit import bounds, can_runs, tiles
from saypaint.compiler.fit.coarse import fit_schedule, schedule_text
from saypaint.compiler.fit.config import VectorizeConfig
from saypaint.compiler.fit.gaussian import GaussianSettings
from saypaint.compiler.fit.initial import default_length_px, image_strokes, random_strokes
from saypaint.compiler.fit.params import StrokeParams, to_ir_strokes
from saypaint.compiler.fit.raster import FitSettings, final_mse, picture_of
from saypaint.compiler.fit.regions import fit_gaussian_regions, gaussian_strokes
from saypaint.compiler.render import diffvg as diffvg_adapter
from saypaint.compiler.render.strokes import render
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Palette
from saypaint.palettes import load_palette
from saypaint.passes import PassContext
from saypaint.physics import spray
from saypaint.run.executors import step_executor


def paintable_widths(job: Job, min_width_m: float, max_width_m: float, ctx: PassContext) -> tuple[float, float]:
    """The width range a fit may use: the option's, narrowed to what the job's cap can paint (the
    standoff range, and the film limit at the axes' speed), said in the log where it narrows."""
    motion = job.motion
    lo = max(min_width_m, float(motion.spot_width(motion.min_standoff_m)), spray.narrowest_width(motion))
    hi = min(max_width_m, float(motion.spot_width(motion.max_standoff_m)))
    if lo > hi:
        raise SaypaintError(f"the cap cannot paint any width in {min_width_m * 1000:.1f}–{max_width_m * 1000:.1f} mm "
                            f"(it paints {lo * 1000:.1f}–{hi * 1000:.1f} mm within the film limit)",
                            "widen the width range, or choose a cap with less flow (--set motion.flow_ml_s)")
    if lo > min_width_m * (1 + 1e-9):
        ctx.log(f"this cap paints strokes no narrower than {lo * 1000:.1f} mm within the "
                f"{spray.thickest_film(motion) * 1e6:.0f} µm film it commands a pass (the "
                f"{motion.max_film_m * 1e6:.0f} µm sag limit, less a margin) at the axes' speed: "
                f"the fit's narrowest is "
                f"{lo * 1000:.1f} mm, not {min_width_m * 1000:.1f} mm (finer lines need a cap with less flow)",
                "warning")
    return lo, hi


def target_tensor(job: Job, device: str) -> torch.Tensor:
    return torch.as_tensor(np.asarray(job.target, dtype=np.float32) / 255.0, device=device)


def initial_strokes(cfg: VectorizeConfig, target: torch.Tensor, background: torch.Tensor,
                    width_px: float, gen: torch.Generator) -> StrokeParams:
    h, w = target.shape[:2]
    if cfg.init == "random":
        return random_strokes(cfg.strokes, h, w, cfg.segments, 0.025, width_px, gen, device=target.device)
    return image_strokes(target, background, cfg.strokes, cfg.segments, width_px, default_length_px(h, w), gen,
                         cfg.profile)


def vectorize(job: Job, cfg: VectorizeConfig, ctx: PassContext) -> Job:
    """Target raster → strokes: Bézier strokes fitted through the renderer, or the report's Gaussian regions."""
    if cfg.method == "gaussian":
        return vectorize_gaussian(job, cfg, ctx)
    return vectorize_bezier(job, cfg, ctx)


def fit_palette(cfg: VectorizeConfig) -> Palette | None:
    """The cans the fit is tied to, or None for free colours."""
    if cfg.palette == "free":
        return None
    return load_palette(cfg.palette, calibration=cfg.calibration)


def gaussian_settings(cfg: VectorizeConfig) -> GaussianSettings:
    return GaussianSettings(regions=cfg.regions, points=cfg.points, adaptive_points=cfg.adaptive_points,
                            min_points=cfg.min_points, max_points=cfg.max_points, radius_px=cfg.circle_radius_px,
                            sigma_c=cfg.sigma_c, alpha=cfg.alpha, beta=cfg.beta, lr_xy=cfg.lr_xy,
                            lr_sigma=cfg.lr_sigma, iterations=cfg.fit_iterations(),
                            compactness=cfg.compactness)


def vectorize_gaussian(job: Job, cfg: VectorizeConfig, ctx: PassContext) -> Job:
    canvas = job.canvas
    fit_w = cfg.fit_resolution
    fit_h = max(1, round(fit_w * canvas.raster_height / canvas.raster_width))
    image = np.asarray(Image.fromarray(job.target).resize((fit_w, fit_h), Image.Resampling.LANCZOS),
                       dtype=np.float64) / 255.0
    result = fit_gaussian_regions(image, gaussian_settings(cfg), canvas.background, ctx.device,
                                  progress=lambda it: ctx.progress(it, total=cfg.fit_iterations(), desc="gaussian"))
    palette = fit_palette(cfg)
    strokes = gaussian_strokes(result, canvas, fit_w, fit_h, cfg.skip_background, palette, job.motion.hiding)
    skipped = " (regions of the canvas colour left unpainted)" if cfg.skip_background else ""
    ctx.log(f"{result.regions.colors.shape[0]} SLIC regions, {int(result.valid.sum())} Gaussians: masked MSE "
            f"{result.mse:.5f}; {len(strokes)} strokes{skipped}")
    if not strokes:
        raise SaypaintError("the picture has nothing to paint: every region has the canvas colour",
                            "use another background colour (image.background) or skip_background=false")
    return job.replace(strokes=strokes, palette=palette, plan=None, trajectory=None, joint_trajectory=None)


def bezier_settings(job: Job, cfg: VectorizeConfig, ctx: PassContext,
                    palette: Palette | None) -> tuple[FitSettings, tuple[float, float]]:
    """The Bézier fit's settings for ``job``'s cap and canvas, and the widths (m) it may paint."""
    ppm = job.canvas.pixels_per_m
    min_width_m, max_width_m = paintable_widths(job, cfg.min_width_m, cfg.max_width_m, ctx)
    settings = FitSettings(iterations=cfg.fit_iterations(), lr_points=cfg.lr_points, lr_widths=cfg.lr_widths,
                           lr_colors=cfg.lr_colors, min_width_px=min_width_m * ppm,
                           max_width_px=max_width_m * ppm, learn_opacity=cfg.learn_opacity,
                           profile=cfg.profile, samples=cfg.samples, edge_weight=cfg.edge_weight,
                           palette=None if palette is None else tuple(map(tuple, palette.rgb_array())),
                           opacity_bounds=bounds.fit_bounds(job.motion, ppm) if cfg.profile == "spray" else None,
                           smooth_joins=cfg.smooth_joins, curl_weight=cfg.curl_weight,
                           can_runs=cfg.fit_can_runs(), layer_from=cfg.layer_from, coarse_share=cfg.coarse_share)
    return settings, (min_width_m, max_width_m)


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
    palette = fit_palette(cfg)
    settings, (min_width_m, max_width_m) = bezier_settings(job, cfg, ctx, palette)
    width_px = float(np.sqrt(settings.min_width_px * settings.max_width_px))
    h, w = target.shape[:2]
    if cfg.tile_px and max(h, w) > cfg.tile_px:
        return vectorize_tiled(job, cfg, ctx, settings, renderer, palette, width_px, (min_width_m, max_width_m))
    gen = torch.Generator().manual_seed(ctx.step_seed())
    params = initial_strokes(cfg, target, background, width_px, gen)
    if cfg.width_per_point:
        params.widths = params.point_widths().clone()
    if not cfg.learn_opacity and cfg.init == "random":
        params.opacity = torch.ones_like(params.opacity)
    start_mse = final_mse(params, target, background, settings, renderer)
    params, _ = fit_schedule(params, target, background, settings, renderer,
                             progress=lambda it: ctx.progress(it, total=len(it), desc="vectorize"))
    mse = final_mse(params, target, background, settings, renderer)
    tied = f", colours tied to the {len(palette.paints)} cans of '{palette.name}'" if palette else ""
    if params.paint is not None:
        paint = params.paint.cpu().numpy()
        tied += (f", {len(np.unique(paint))} cans painted in at most {can_runs.runs_per_can(paint)} run(s) each "
                 f"({int(np.count_nonzero(paint[1:] != paint[:-1]))} can changes in the fit's order)")
    ctx.log(f"fitted {params.count} strokes in {schedule_text(settings)}{tied}: MSE {start_mse:.5f} → {mse:.5f}")
    # The fit works in single precision: a width at its bound may come out a few nm past it.
    strokes = tuple(dataclasses.replace(st, widths=np.clip(st.widths, min_width_m, max_width_m))
                    for st in to_ir_strokes(params, canvas, palette))
    return job.replace(strokes=strokes, palette=palette, plan=None, trajectory=None, joint_trajectory=None)


SEAM_BAND_PX = 4
"""The band either side of a tile border whose error the log compares with the rest."""


def vectorize_tiled(job: Job, cfg: VectorizeConfig, ctx: PassContext, settings: FitSettings, renderer,
                    palette: Palette | None, width_px: float, widths_m: tuple[float, float]) -> Job:
    """The Bézier fit as tiles (``fit.tiles``), stitched; the log compares the error along the
    tiles' borders with the rest."""
    if cfg.width_per_point:
        raise SaypaintError("width_per_point is not fitted in tiles",
                            "set vectorize.tile_px=0 or vectorize.width_per_point=false")
    canvas = job.canvas
    target = np.asarray(job.target, dtype=np.float32) / 255.0
    h, w = target.shape[:2]
    length_px = default_length_px(h, w)
    halo = cfg.tile_halo_px or tiles.default_halo_px(length_px, settings.max_width_px)
    executor = step_executor(cfg, ctx.device)
    params, grid = tiles.fit_tiled(target, tuple(canvas.background), cfg.strokes, ctx.step_seed(), settings,
                                   init=cfg.init, segments=cfg.segments, width_px=width_px, length_px=length_px,
                                   profile=cfg.profile, renderer=renderer, tile_px=cfg.tile_px, halo_px=halo,
                                   opaque_start=not cfg.learn_opacity and cfg.init == "random", device=ctx.device,
                                   executor=executor)
    background = torch.tensor(canvas.background, dtype=torch.float32)
    img = picture_of(params, h, w, background, settings, renderer).numpy()
    band, rest = tiles.seam_figures(img, target, grid, SEAM_BAND_PX)
    ctx.log(f"fitted {params.count} strokes as {len(grid)} tiles (halo {halo} px) in {schedule_text(settings)}: "
            f"MSE {float(((img - target) ** 2).mean()):.5f}; within {SEAM_BAND_PX} px of a tile border "
            f"{band:.5f}, elsewhere {rest:.5f}")
    strokes = tuple(dataclasses.replace(st, widths=np.clip(st.widths, *widths_m))
                    for st in to_ir_strokes(params, canvas, palette))
    return job.replace(strokes=strokes, palette=palette, plan=None, trajectory=None, joint_trajectory=None)
