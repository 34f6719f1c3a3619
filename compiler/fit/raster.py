"""Fit strokes to a target raster by gradient descent through a differentiable renderer.

One loop serves the ``vectorize`` pass and the benchmarks: Adam with separate learning rates for
points, widths and colours (opacity shares the colours' rate), MSE plus an optional edge-aware
term, and projection after every step (points on the canvas, widths in range, colours in gamut).

Palette-constrained mode (``palette`` set): for the first 1 − ``hard_fraction`` of the steps a
stroke's colour is softmax(logits / τ) · cans, its logits learned with the geometry while τ anneals
geometrically from ``tau_start`` to ``tau_end``; for the last ``hard_fraction`` (by default all of
them) the colour is one can exactly (one-hot), so the geometry adapts to the cans it will really be
painted with. During that phase, every
``reassign_every`` steps each stroke moves to the can that lowers the loss most given the current
geometry: the image is linear in a stroke's colour (weights w_p, its alpha times the transmittance
above it), so the MSE change of switching stroke i from colour c to can p is exactly
g·(p − c) + h‖p − c‖², with g the loss gradient in c and h = Σ_p w_p² / (3·H·W) — unlike
nearest-colour snapping, this picks the can that is best *where the stroke is seen*. The result's
colours are exactly palette entries.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from saypaint.compiler.fit import bounds, can_runs
from saypaint.compiler.fit.config import REPORT_LR_COLORS, REPORT_LR_POINTS, REPORT_LR_WIDTHS, VectorizeConfig
from saypaint.compiler.fit.params import StrokeParams
from saypaint.compiler.render.strokes import RENDER_CHUNK, render
from saypaint.physics import curvature

RenderFn = Callable[..., torch.Tensor]


@dataclass(frozen=True)
class FitSettings:
    """One fit through the renderer. The learning rates default to the report's Stage II-B (and
    CLIPDraw's) Adam rates, as ``draw``'s options do; ``vectorize`` sets its own."""

    iterations: int
    profile: str
    lr_points: float = REPORT_LR_POINTS
    lr_widths: float = REPORT_LR_WIDTHS
    lr_colors: float = REPORT_LR_COLORS
    min_width_px: float = 2.0
    max_width_px: float = 4.0
    learn_opacity: bool = True
    min_opacity: float = 0.05
    samples: int = VectorizeConfig.samples
    edge_weight: float = VectorizeConfig.edge_weight
    palette: tuple[tuple[float, float, float], ...] | None = None
    tau_start: float = 1.0
    tau_end: float = 0.01
    hard_fraction: float = 1.0
    lr_logits: float = 0.1
    reassign_every: int = 2
    lr_opacity: float | None = None
    """None: lr_colors with free colours, 0.5 with tied colours (opacity is then the only continuous
    colour freedom left: it layers cans into in-between tones)."""
    opacity_bounds: bounds.FitBounds | None = None
    """The spray model's bounds on each stroke's opacity given its width and curvature
    (``bounds.fit_bounds``): only what the robot can lay, between its fastest pass and the thickest
    film allowed."""
    curl_weight: float = VectorizeConfig.curl_weight
    """Weight of the penalty on curves tighter than a stroke's paint speed can follow
    (``bounds.curl_excess_torch``; needs ``opacity_bounds``)."""
    smooth_joins: bool = VectorizeConfig.smooth_joins
    """Project each join of a stroke's segments to G1 (its two handles collinear through it)."""
    can_runs: int | None = None
    """With a palette: each can's strokes kept in at most this many runs of the order (``fit.can_runs``);
    None: layered as the fit likes."""
    layer_from: float = VectorizeConfig.layer_from
    """Share of the steps fitted free before the strokes are first layered by can."""
    coarse_share: float = VectorizeConfig.coarse_share
    """Share of the steps fitted first at half the resolution (``fit.coarse``; taken by
    ``fit_schedule``, not by ``fit_strokes``)."""


SPRAY_MOST_OPACITY = 0.999
"""The most a spray stroke's opacity is fitted to without the robot's bounds: 1 − (1 − a)^ĝ has
(in float32) no gradient in a at 1, so a stroke fitted there would stay opaque for good."""

_SOBEL = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]]) / 8.0


def edge_maps(img: torch.Tensor, scales: int = 2) -> list[torch.Tensor]:
    """Sobel gradients of the luminance at ``scales`` resolutions (the edge-aware term's features)."""
    lum = (img * torch.tensor([0.299, 0.587, 0.114], dtype=img.dtype, device=img.device)).sum(-1)[None, None]
    k = torch.stack([_SOBEL, _SOBEL.T])[:, None].to(img.dtype).to(img.device)
    out = []
    for _ in range(scales):
        out.append(F.conv2d(F.pad(lum, (1, 1, 1, 1), mode="replicate"), k))
        lum = F.avg_pool2d(lum, 2)
    return out


def image_loss(img: torch.Tensor, target: torch.Tensor, edge_weight: float = 0.0,
               target_edges: list[torch.Tensor] | None = None) -> torch.Tensor:
    loss = F.mse_loss(img, target)
    if edge_weight > 0:
        edges = edge_maps(img)
        ref = target_edges if target_edges is not None else edge_maps(target)
        loss = loss + edge_weight * sum(F.mse_loss(a, b) for a, b in zip(edges, ref))
    return loss


@torch.no_grad()
def project(params: StrokeParams, s: FitSettings, height: int, width: int) -> None:
    """Keep parameters physical after a step: on the canvas, widths and colours in range."""
    if s.smooth_joins:
        smooth_joins_(params.points, params.n_segments)
    params.points[..., 0].clamp_(0, width)
    params.points[..., 1].clamp_(0, height)
    params.widths.clamp_(s.min_width_px, s.max_width_px)
    if params.colors.is_leaf:
        params.colors.clamp_(0, 1)
    if s.opacity_bounds is None:
        params.opacity.clamp_(s.min_opacity, SPRAY_MOST_OPACITY if s.profile == "spray" else 1)
        return
    narrowest = params.widths if params.widths.dim() == 1 else params.widths.min(dim=1).values
    radius = torch.maximum(curvature.bezier_radius(params.points, params.n_segments, xp=torch), 0.5 * narrowest)
    lo, hi = bounds.opacity_bounds_torch(narrowest, radius, s.opacity_bounds)
    params.opacity.copy_(torch.minimum(torch.maximum(params.opacity, lo), hi))


def smooth_joins_(points: torch.Tensor, n_segments: torch.Tensor) -> None:
    """Turn each used join of a Bézier chain (N, 3K+1, 2) into a smooth one, in place: both handles
    take the mean of their two directions, keeping their lengths, so the tangent is continuous
    and the nozzle need not stop there. Handles that reverse exactly keep the outgoing direction."""
    k = (points.shape[1] - 1) // 3
    if k < 2:
        return
    j = torch.arange(1, k, device=points.device)
    anchor, before, after = points[:, 3 * j], points[:, 3 * j - 1], points[:, 3 * j + 1]
    a, b = anchor - before, after - anchor
    la, lb = a.norm(dim=-1, keepdim=True), b.norm(dim=-1, keepdim=True)
    ua, ub = a / la.clamp(min=1e-9), b / lb.clamp(min=1e-9)
    d = ua + ub
    dn = d.norm(dim=-1, keepdim=True)
    d = torch.where(dn > 1e-6, d / dn.clamp(min=1e-9), ub)
    used = (j[None, :] < n_segments[:, None])[..., None]
    points[:, 3 * j - 1] = torch.where(used, anchor - la * d, before)
    points[:, 3 * j + 1] = torch.where(used, anchor + lb * d, after)


def make_optimizer(params: StrokeParams, s: FitSettings, logits: torch.Tensor | None = None) -> torch.optim.Adam:
    groups = [{"params": [params.points], "lr": s.lr_points},
              {"params": [params.widths], "lr": s.lr_widths}]
    if logits is None:
        groups.append({"params": [params.colors], "lr": s.lr_colors})
    else:
        groups.append({"params": [logits], "lr": s.lr_logits})
    if s.learn_opacity:
        lr_op = s.lr_opacity if s.lr_opacity is not None else (s.lr_colors if logits is None else 0.5)
        groups.append({"params": [params.opacity], "lr": lr_op})
    return torch.optim.Adam(groups)


def render_params(params: StrokeParams, height: int, width: int, background: torch.Tensor,
                  s: FitSettings, renderer: RenderFn = render) -> torch.Tensor:
    return renderer(params.points, params.point_widths(), params.colors, params.opacity, params.n_segments,
                    height, width, background, profile=s.profile, samples=s.samples)


@torch.no_grad()
def picture_of(params: StrokeParams, height: int, width: int, background: torch.Tensor, s: FitSettings,
               renderer: RenderFn = render, chunk: int = RENDER_CHUNK) -> torch.Tensor:
    """The strokes rendered without gradients ``chunk`` at a time, each over the picture of those
    before (as ``render_strokes``): a wall's strokes never need every footprint at once."""
    img = background
    for lo in range(0, max(params.count, 1), chunk):
        part = slice(lo, lo + chunk)
        img = render_params(StrokeParams(params.points[part], params.widths[part], params.colors[part],
                                         params.opacity[part], params.n_segments[part]),
                            height, width, img, s, renderer)
    return img


def fit_strokes(params: StrokeParams, target: torch.Tensor, background: torch.Tensor, s: FitSettings,
                renderer: RenderFn = render, progress: Callable[[Iterable], Iterable] = lambda it: it,
                on_step: Callable[[int, float], None] | None = None) -> tuple[StrokeParams, list[float]]:
    """Optimise ``params`` (in place, and returned) towards ``target`` (H, W, 3 in [0, 1])."""
    height, width = target.shape[:2]
    cans = logits = None
    if s.palette is not None:
        cans = torch.tensor(s.palette, dtype=params.colors.dtype, device=params.colors.device)
        logits = initial_logits(params.colors.detach(), cans)
    for t in params.tensors():
        t.requires_grad_(True)
    params.opacity.requires_grad_(s.learn_opacity)
    params.colors.requires_grad_(logits is None)
    opt = make_optimizer(params, s, logits)
    target_edges = edge_maps(target) if s.edge_weight > 0 else None
    losses: list[float] = []
    hard_from = s.iterations - int(round(s.hard_fraction * s.iterations))
    choice: torch.Tensor | None = None
    layering = LayerSchedule(s) if logits is not None and s.can_runs is not None else None
    for it in progress(range(s.iterations)):
        opt.zero_grad(set_to_none=True)
        reassign = False
        curvature = None
        if logits is not None:
            if it >= hard_from:
                if choice is None:
                    choice = torch.argmax(logits.detach(), dim=1)
                reassign = renderer is render and (it - hard_from) % max(1, s.reassign_every) == 0
                params.colors = cans[choice].clone().requires_grad_(reassign)
            else:
                params.colors = palette_colors(logits, cans, s, it, hard=False)
        if reassign:
            img, _, curvature = render(params.points, params.point_widths(), params.colors, params.opacity,
                                       params.n_segments, height, width, background, profile=s.profile,
                                       samples=s.samples, visibility=True)
        else:
            img = render_params(params, height, width, background, s, renderer)
        loss = image_loss(img, target, s.edge_weight, target_edges)
        value = float(loss.detach())
        if s.curl_weight > 0 and s.opacity_bounds is not None:
            narrowest = params.widths if params.widths.dim() == 1 else params.widths.min(dim=1).values
            curl = bounds.curl_excess_torch(params.points, params.n_segments, params.opacity.detach(),
                                           narrowest.detach(), s.opacity_bounds)
            loss = loss + s.curl_weight * curl.mean()
        loss.backward()
        if reassign:
            choice = best_cans(params.colors.detach(), params.colors.grad, curvature / img.numel(), cans, choice)
        opt.step()
        project(params, s, height, width)
        if layering is not None and layering.due(it):
            choice = layering.layer(params, opt, logits, choice)
        losses.append(value)
        if on_step:
            on_step(it, value)
    if logits is not None:
        params.paint = choice if choice is not None else torch.argmax(logits.detach(), dim=1)
        params.colors = cans[params.paint].clone()
    for t in params.tensors():
        t.requires_grad_(False)
    return params, losses


class LayerSchedule:
    """When and how the palette-constrained fit keeps its strokes in can layers (``fit.can_runs``):
    first after ``layer_from`` of the steps, then after every can reassignment."""

    def __init__(self, s: FitSettings):
        self.s = s
        self.start = int(round(s.layer_from * s.iterations))

    def due(self, it: int) -> bool:
        """Layer after this step: from ``start`` on at each reassignment, and after the last step."""
        return it >= self.start and ((it - self.start) % max(1, self.s.reassign_every) == 0
                                     or it == self.s.iterations - 1)

    def layer(self, params: StrokeParams, opt, logits: torch.Tensor,
              choice: torch.Tensor | None) -> torch.Tensor | None:
        """Re-sort the strokes into the layered order (params, logits, the optimiser's moments and
        the current cans together); returns the cans in the new order."""
        paint = (choice if choice is not None else torch.argmax(logits.detach(), dim=1)).cpu().numpy()
        perm = can_runs.layered_order(paint, self.s.can_runs)
        if np.array_equal(perm, np.arange(len(perm))):
            return choice
        can_runs.permute_([params.points, params.widths, params.opacity, logits], opt, perm)
        params.n_segments = params.n_segments[torch.as_tensor(perm, device=params.n_segments.device)]
        return None if choice is None else choice[torch.as_tensor(perm, device=choice.device)]


@torch.no_grad()
def best_cans(colors: torch.Tensor, grad: torch.Tensor, curvature: torch.Tensor, cans: torch.Tensor,
              current: torch.Tensor) -> torch.Tensor:
    """Per stroke, the can minimising the exact quadratic loss change g·δ + h‖δ‖², δ = can − colour."""
    delta = cans[None, :, :] - colors[:, None, :]                           # (N, K, 3)
    change = (delta * grad[:, None, :]).sum(-1) + curvature[:, None] * (delta * delta).sum(-1)
    best = torch.argmin(change, dim=1)
    keep = change.gather(1, best[:, None])[:, 0] >= -1e-12                  # no strict improvement
    return torch.where(keep, current, best)


def initial_logits(colors: torch.Tensor, cans: torch.Tensor) -> torch.Tensor:
    """Logits favouring each stroke's nearest cans (squared RGB distance, 0.05 scale)."""
    d2 = ((colors[:, None, :] - cans[None, :, :]) ** 2).sum(-1)
    return (-d2 / 0.05).detach().clone().requires_grad_(True)


def temperature(s: FitSettings, it: int) -> float:
    frac = it / max(1, s.iterations - 1)
    return s.tau_start * (s.tau_end / s.tau_start) ** frac


def palette_colors(logits: torch.Tensor, cans: torch.Tensor, s: FitSettings, it: int, hard: bool) -> torch.Tensor:
    """Stroke colours as a blend of cans, annealed; exactly one can each when ``hard``."""
    if hard:
        return cans[torch.argmax(logits.detach(), dim=1)]
    return torch.softmax(logits / temperature(s, it), dim=1) @ cans


@torch.no_grad()
def final_mse(params: StrokeParams, target: torch.Tensor, background: torch.Tensor, s: FitSettings,
              renderer: RenderFn = render) -> float:
    img = picture_of(params, target.shape[0], target.shape[1], background, s, renderer)
    return float(F.mse_loss(img, target))
