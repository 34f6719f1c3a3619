"""Fit strokes to a target raster by gradient descent through a differentiable renderer.

One loop serves the ``vectorize`` pass and the benchmarks: Adam with separate learning rates for
points, widths and colours (opacity shares the colours' rate), MSE plus an optional edge-aware
term, and projection after every step (points on the canvas, widths in range, colours in gamut).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

import torch
import torch.nn.functional as F

from .renderer import render
from .stroke_params import StrokeParams

RenderFn = Callable[..., torch.Tensor]


@dataclass(frozen=True)
class FitSettings:
    iterations: int = 150
    lr_points: float = 1.0
    lr_widths: float = 0.1
    lr_colors: float = 0.01
    min_width_px: float = 2.0
    max_width_px: float = 4.0
    learn_opacity: bool = True
    min_opacity: float = 0.05
    profile: str = "brush"
    samples: int = 16
    edge_weight: float = 0.0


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
    params.points[..., 0].clamp_(0, width)
    params.points[..., 1].clamp_(0, height)
    params.widths.clamp_(s.min_width_px, s.max_width_px)
    params.colors.clamp_(0, 1)
    params.opacity.clamp_(s.min_opacity, 1)


def make_optimizer(params: StrokeParams, s: FitSettings) -> torch.optim.Adam:
    groups = [{"params": [params.points], "lr": s.lr_points},
              {"params": [params.widths], "lr": s.lr_widths},
              {"params": [params.colors], "lr": s.lr_colors}]
    if s.learn_opacity:
        groups.append({"params": [params.opacity], "lr": s.lr_colors})
    return torch.optim.Adam(groups)


def render_params(params: StrokeParams, height: int, width: int, background: torch.Tensor,
                  s: FitSettings, renderer: RenderFn = render) -> torch.Tensor:
    return renderer(params.points, params.point_widths(), params.colors, params.opacity, params.n_segments,
                    height, width, background, profile=s.profile, samples=s.samples)


def fit_strokes(params: StrokeParams, target: torch.Tensor, background: torch.Tensor, s: FitSettings,
                renderer: RenderFn = render, progress: Callable[[Iterable], Iterable] = lambda it: it,
                on_step: Callable[[int, float], None] | None = None) -> tuple[StrokeParams, list[float]]:
    """Optimise ``params`` (in place, and returned) towards ``target`` (H, W, 3 in [0, 1])."""
    height, width = target.shape[:2]
    for t in params.tensors():
        t.requires_grad_(True)
    params.opacity.requires_grad_(s.learn_opacity)
    opt = make_optimizer(params, s)
    target_edges = edge_maps(target) if s.edge_weight > 0 else None
    losses: list[float] = []
    for it in progress(range(s.iterations)):
        opt.zero_grad(set_to_none=True)
        img = render_params(params, height, width, background, s, renderer)
        loss = image_loss(img, target, s.edge_weight, target_edges)
        loss.backward()
        opt.step()
        project(params, s, height, width)
        value = float(loss.detach())
        losses.append(value)
        if on_step:
            on_step(it, value)
    for t in params.tensors():
        t.requires_grad_(False)
    return params, losses


@torch.no_grad()
def final_mse(params: StrokeParams, target: torch.Tensor, background: torch.Tensor, s: FitSettings,
              renderer: RenderFn = render) -> float:
    img = render_params(params, target.shape[0], target.shape[1], background, s, renderer)
    return float(F.mse_loss(img, target))
