"""Initial strokes for fitting: random (diffvg's painterly style) or placed from the image.

``image`` initialisation is the source report's suggestion of starting from an existing image:
strokes go in rounds where the current error is largest (sampled in proportion to each pixel's
error times its neighbourhood's), each laid along the local image structure (the isophote
direction of the structure tensor, so strokes follow edges instead of crossing them), coloured by
the target under it.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from saypaint.compiler.fit.params import StrokeParams
from saypaint.compiler.render.strokes import render


def random_strokes(n: int, height: int, width: int, max_segments: int, jitter: float, width_px: float,
                   gen: torch.Generator, dtype=torch.float32, device="cpu") -> StrokeParams:
    """Start uniform on the canvas, each next control point jittered by ±``jitter``·canvas size,
    1..max_segments segments, random RGBA (the diffvg painterly protocol)."""
    p = 3 * max_segments + 1
    size = torch.tensor([width, height], dtype=torch.float64)
    start = torch.rand(n, 1, 2, generator=gen, dtype=torch.float64) * size
    steps = (torch.rand(n, p - 1, 2, generator=gen, dtype=torch.float64) * 2 - 1) * jitter * size
    points = torch.cat([start, start + torch.cumsum(steps, 1)], 1)
    points = torch.minimum(points.clamp(min=0), size)
    nseg = torch.randint(1, max_segments + 1, (n,), generator=gen)
    colors = torch.rand(n, 3, generator=gen, dtype=torch.float64)
    opacity = torch.rand(n, generator=gen, dtype=torch.float64)
    widths = torch.full((n,), float(width_px), dtype=torch.float64)
    t = lambda x: x.to(dtype=dtype, device=device)  # noqa: E731
    return StrokeParams(t(points), t(widths), t(colors), t(opacity), nseg.to(device))


def _blur(x: torch.Tensor, k: int) -> torch.Tensor:
    return F.avg_pool2d(F.pad(x, (k // 2,) * 4, mode="replicate"), k, stride=1)


def structure_direction(target: torch.Tensor, k: int = 7) -> torch.Tensor:
    """Unit isophote direction per pixel (H, W, 2): along edges, across the image gradient."""
    lum = (target * torch.tensor([0.299, 0.587, 0.114], dtype=target.dtype, device=target.device)).sum(-1)
    lum = lum[None, None]
    kx = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]], dtype=target.dtype,
                      device=target.device)
    g = F.conv2d(F.pad(lum, (1, 1, 1, 1), mode="replicate"), torch.stack([kx, kx.T])[:, None])
    gx, gy = g[:, :1], g[:, 1:]
    jxx, jxy, jyy = _blur(gx * gx, k), _blur(gx * gy, k), _blur(gy * gy, k)
    theta = 0.5 * torch.atan2(2 * jxy, jxx - jyy)[0, 0]  # dominant gradient angle
    return torch.stack([-torch.sin(theta), torch.cos(theta)], -1)


@torch.no_grad()
def image_strokes(target: torch.Tensor, background: torch.Tensor, n: int, segments: int, width_px: float,
                  length_px: float, gen: torch.Generator, profile: str, rounds: int = 4) -> StrokeParams:
    """Place ``n`` strokes of ``segments`` segments in ``rounds`` rounds where the error is largest."""
    h, w = target.shape[:2]
    dtype, device = target.dtype, target.device
    direction = structure_direction(target)
    along = torch.linspace(-0.5, 0.5, 3 * segments + 1, dtype=dtype, device=device)
    pts_all, col_all = [], []
    current = background.expand(h, w, 3)
    placed = 0
    for r in range(rounds):
        m = (n - placed) // (rounds - r)
        if m <= 0:
            continue
        err = ((target - current) ** 2).sum(-1)[None, None]
        # Wrong pixels inside wrong regions: the pixel's own error times its neighbourhood's.
        weight = (err * _blur(err, 5))[0, 0].reshape(-1).double() + 1e-12
        idx = torch.multinomial(weight.cpu(), m, replacement=m > weight.numel(), generator=gen).to(device)
        ys, xs = idx // w, idx % w
        centre = torch.stack([xs, ys], -1).to(dtype) + 0.5
        scale = 0.5 + torch.rand(m, generator=gen, dtype=torch.float64).to(dtype=dtype, device=device)
        d = direction[ys, xs]
        pts = centre[:, None, :] + (length_px * scale)[:, None, None] * along[None, :, None] * d[:, None, :]
        pts[..., 0].clamp_(0, w)
        pts[..., 1].clamp_(0, h)
        pts_all.append(pts)
        col_all.append(target[ys, xs])
        placed += m
        pts_cat, col_cat = torch.cat(pts_all), torch.cat(col_all)
        k = len(pts_cat)
        current = render(pts_cat, torch.full(pts_cat.shape[:2], width_px, dtype=dtype, device=device), col_cat,
                         torch.ones(k, dtype=dtype, device=device),
                         torch.full((k,), segments, device=device), h, w, background, profile=profile)
    points = torch.cat(pts_all)
    k = len(points)
    return StrokeParams(points, torch.full((k,), float(width_px), dtype=dtype, device=device), torch.cat(col_all),
                        torch.ones(k, dtype=dtype, device=device), torch.full((k,), segments, device=device))


def default_length_px(height: int, width: int) -> float:
    return 0.06 * math.hypot(height, width) / math.sqrt(2)
