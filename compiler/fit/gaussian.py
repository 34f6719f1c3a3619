"""The source report's own vectoriser (Stage II-A): SLIC regions, each painted by a trajectory of
isotropic 2-D Gaussians, all regions optimised at once as one batched tensor program.

Equations as numbered in the report:

* eq. 3 — target of region k: its SLIC mask M_k (1 inside, 0 outside).
* eq. 5 — initial points v_i = (x_i, y_i, σ_i) on a circle of radius r around the region's centroid,
  σ_i = c + i/N.
* eq. 6 — rendered region I_out = 2·(1 − sigmoid(Σ_i 𝒩_i)) *as printed*; with Σ𝒩 ≥ 0 that is 1
  where there is no paint and falls to 0 under the Gaussians, i.e. inverted. We use
  I_out = 2·sigmoid(Σ_i 𝒩_i) − 1, which is 0 away from the Gaussians and rises towards 1 under them,
  so paint shows where the Gaussians are. 𝒩_i is the Gaussian density in normalised image
  coordinates (the image is 1 wide): 𝒩_i(p) = W²/(2πσ_i²)·exp(−‖p − μ_i‖²/2σ_i²) with p, μ, σ in
  pixels and W the image width. Its peak (≈650 for σ = 2 px at W = 128) saturates I_out over a disc
  of radius ≈3σ, so the report's r = 10, c = 2 start covers a region; a unit-peak Gaussian would
  never reach more than I_out ≈ 0.46.
* eq. 7 — means clamped inside the image after every step.
* eq. 9 — loss α‖2·ReLU(I_out − M) + ReLU(M − I_out)‖₂ / P + β Σ_i ‖v_{i+1} − v_i‖₂ / W:
  over-painting outside the region costs twice as much as leaving it unpainted. The division by
  the image's pixel count P and width W is ours: a constant rescaling of α and β without which SGD
  at the report's rate of 100 diverges (steps of hundreds of pixels); with it, steps are a fraction
  of a pixel and the loss falls.
* eq. 11 — final picture Σ_k M_k ⊙ (c_k·I_out,k + background·(1 − I_out,k)), c_k the region's mean
  colour.

Every region's loss depends only on its own points, so one batched loss over all regions gives
exactly the per-region gradients (the report's "parallel computing" suggestion). Each region is
rendered in a window around its mask only, so cost grows with the regions' size, not K × image.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from skimage.segmentation import slic

from saypaint.compiler.fit.config import GAUSSIAN_ITERATIONS, VectorizeConfig


@dataclass(frozen=True)
class GaussianSettings:
    """The report's Stage II-A recipe; its defaults are ``vectorize``'s options."""

    regions: int = VectorizeConfig.regions
    points: int = VectorizeConfig.points
    adaptive_points: bool = VectorizeConfig.adaptive_points
    min_points: int = VectorizeConfig.min_points
    max_points: int = VectorizeConfig.max_points
    radius_px: float = VectorizeConfig.circle_radius_px
    sigma_c: float = VectorizeConfig.sigma_c
    alpha: float = VectorizeConfig.alpha
    beta: float = VectorizeConfig.beta
    lr_xy: float = VectorizeConfig.lr_xy
    lr_sigma: float = VectorizeConfig.lr_sigma
    iterations: int = GAUSSIAN_ITERATIONS
    compactness: float = VectorizeConfig.compactness


@dataclass
class Regions:
    labels: np.ndarray      # (H, W) region index per pixel
    masks: torch.Tensor     # (K, h, w) window masks
    origin: torch.Tensor    # (K, 2) window top-left (x, y) in pixels
    colors: torch.Tensor    # (K, 3) mean colour
    centroid: torch.Tensor  # (K, 2) (x, y) pixels
    area: torch.Tensor      # (K,) pixels
    perimeter: torch.Tensor  # (K,) boundary pixels


def segment(image: np.ndarray, regions: int, compactness: float) -> np.ndarray:
    """SLIC labels 0..K-1 with K close to ``regions`` (deterministic for a given image).

    SLIC's ``n_segments`` is only a hint (its seed grid and connectivity merging often give a third
    fewer), so the request is rescaled a few times until the count is within 10 % of the wish."""
    ask, best = regions, None
    for _ in range(4):
        labels = slic(image, n_segments=max(1, ask), compactness=compactness, start_label=0, channel_axis=-1)
        _, labels = np.unique(labels, return_inverse=True)
        count = int(labels.max()) + 1
        if best is None or abs(count - regions) < abs(int(best.max()) + 1 - regions):
            best = labels
        if abs(count - regions) <= 0.1 * regions:
            break
        ask = max(1, round(ask * regions / count))
    return best.reshape(image.shape[:2]).astype(np.int64)


def region_stats(labels: np.ndarray, image: np.ndarray, pad: int, device: str) -> Regions:
    """Masks in per-region windows (the bounding box grown by ``pad``, one common window size)."""
    h, w = labels.shape
    k = int(labels.max()) + 1
    ys, xs = np.mgrid[0:h, 0:w]
    flat = labels.reshape(-1)
    area = np.bincount(flat, minlength=k).astype(np.float64)
    colors = np.stack([np.bincount(flat, weights=image[..., c].reshape(-1), minlength=k) for c in range(3)], 1)
    colors /= area[:, None]
    cx = np.bincount(flat, weights=xs.reshape(-1) + 0.5, minlength=k) / area
    cy = np.bincount(flat, weights=ys.reshape(-1) + 0.5, minlength=k) / area
    edge = np.zeros_like(labels, dtype=bool)
    edge[:-1] |= labels[:-1] != labels[1:]
    edge[1:] |= labels[1:] != labels[:-1]
    edge[:, :-1] |= labels[:, :-1] != labels[:, 1:]
    edge[:, 1:] |= labels[:, 1:] != labels[:, :-1]
    edge[0, :] = edge[-1, :] = True
    edge[:, 0] = edge[:, -1] = True
    perimeter = np.bincount(flat, weights=edge.reshape(-1).astype(np.float64), minlength=k)
    x0 = np.full(k, w)
    y0 = np.full(k, h)
    x1 = np.zeros(k, dtype=np.int64)
    y1 = np.zeros(k, dtype=np.int64)
    np.minimum.at(x0, flat, xs.reshape(-1))
    np.minimum.at(y0, flat, ys.reshape(-1))
    np.maximum.at(x1, flat, xs.reshape(-1))
    np.maximum.at(y1, flat, ys.reshape(-1))
    win_w = int(min(w, (x1 - x0).max() + 1 + 2 * pad))
    win_h = int(min(h, (y1 - y0).max() + 1 + 2 * pad))
    ox = np.clip((x0 + x1 + 1) // 2 - win_w // 2, 0, w - win_w)
    oy = np.clip((y0 + y1 + 1) // 2 - win_h // 2, 0, h - win_h)
    wy = oy[:, None, None] + np.arange(win_h)[None, :, None]
    wx = ox[:, None, None] + np.arange(win_w)[None, None, :]
    masks = labels[wy, wx] == np.arange(k)[:, None, None]
    t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float32), device=device)  # noqa: E731
    return Regions(labels, t(masks), t(np.stack([ox, oy], 1)), t(colors), t(np.stack([cx, cy], 1)), t(area),
                   t(perimeter))


def points_per_region(reg: Regions, s: GaussianSettings) -> torch.Tensor:
    """N per region. Fixed, or adaptive: N·sqrt(area / mean area)·(perimeter / a circle's perimeter of
    that area), so large regions and ragged boundaries get more points; clamped to [min, max]."""
    k = reg.area.shape[0]
    if not s.adaptive_points:
        return torch.full((k,), s.points, dtype=torch.long, device=reg.area.device)
    size = torch.sqrt(reg.area / reg.area.mean())
    ragged = (reg.perimeter / (2 * torch.sqrt(math.pi * reg.area))).clamp(min=1.0)
    n = torch.round(s.points * size * ragged)
    return n.clamp(s.min_points, s.max_points).long()


def initial_points(reg: Regions, n_points: torch.Tensor, s: GaussianSettings, height: int, width: int):
    """eq. 5: means on a circle of radius r around each centroid, σ_i = c + i/N; padded to max N."""
    n_max = int(n_points.max())
    i = torch.arange(n_max, device=n_points.device, dtype=torch.float32)[None, :]
    n = n_points[:, None].float()
    valid = i < n
    angle = 2 * math.pi * i / n
    means = reg.centroid[:, None, :] + s.radius_px * torch.stack([torch.cos(angle), torch.sin(angle)], -1)
    means = clamp_means(means, height, width)
    sigma = (s.sigma_c + i / n).expand(len(n_points), n_max).clone()
    return means, sigma, valid


def clamp_means(means: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """eq. 7: keep every Gaussian's mean inside the image."""
    return torch.stack([means[..., 0].clamp(0, width), means[..., 1].clamp(0, height)], -1)


def render_regions(means: torch.Tensor, sigma: torch.Tensor, valid: torch.Tensor, reg: Regions,
                   image_width: int) -> torch.Tensor:
    """eq. 6 (sign fixed): I_out per region on its window, (K, h, w) in [0, 1)."""
    k, win_h, win_w = reg.masks.shape
    ys = torch.arange(win_h, device=means.device, dtype=means.dtype) + 0.5
    xs = torch.arange(win_w, device=means.device, dtype=means.dtype) + 0.5
    local = means - reg.origin[:, None, :]                                # (K, N, 2)
    dx2 = (xs[None, None, :] - local[..., 0:1]) ** 2                      # (K, N, w)
    dy2 = (ys[None, None, :] - local[..., 1:2]) ** 2                      # (K, N, h)
    inv = (0.5 / sigma ** 2) * valid                                      # padded points contribute 0
    amp = image_width ** 2 * inv / math.pi * valid                        # W²/(2πσ²)
    gx = torch.exp(-dx2 * inv[..., None]) * amp[..., None]
    gy = torch.exp(-dy2 * inv[..., None])
    total = torch.einsum("knh,knw->khw", gy, gx)                          # separable isotropic Gaussians
    return 2 * torch.sigmoid(total) - 1


def region_loss(out: torch.Tensor, reg: Regions, means: torch.Tensor, valid: torch.Tensor,
                s: GaussianSettings, height: int, width: int) -> torch.Tensor:
    """eq. 9 (normalised as the module says), summed over regions."""
    over = F.relu(out - reg.masks)
    under = F.relu(reg.masks - out)
    data = torch.linalg.vector_norm((2 * over + under).flatten(1), dim=1)
    steps = torch.linalg.vector_norm(means[:, 1:] - means[:, :-1], dim=-1) * (valid[:, 1:] & valid[:, :-1])
    return s.alpha * data.sum() / (height * width) + s.beta * steps.sum() / width


def fit_regions(reg: Regions, s: GaussianSettings, height: int, width: int, progress=lambda it: it):
    """SGD (rates lr_xy for means, lr_sigma for σ) over all regions at once; returns means, σ, valid."""
    n_points = points_per_region(reg, s)
    means, sigma, valid = initial_points(reg, n_points, s, height, width)
    means.requires_grad_(True)
    sigma.requires_grad_(True)
    opt = torch.optim.SGD([{"params": [means], "lr": s.lr_xy}, {"params": [sigma], "lr": s.lr_sigma}])
    for _ in progress(range(s.iterations)):
        opt.zero_grad(set_to_none=True)
        loss = region_loss(render_regions(means, sigma, valid, reg, width), reg, means, valid, s, height, width)
        loss.backward()
        opt.step()
        with torch.no_grad():
            means.copy_(clamp_means(means, height, width))
            sigma.clamp_(min=0.25)
    return means.detach(), sigma.detach(), valid


@torch.no_grad()
def masked_composite(means, sigma, valid, reg: Regions, background: torch.Tensor, height: int,
                     width: int) -> torch.Tensor:
    """eq. 11: each region's painting shown inside its own mask; (H, W, 3)."""
    out = render_regions(means, sigma, valid, reg, width)                            # (K, h, w)
    k, win_h, win_w = out.shape
    img = torch.zeros(height, width, 3, device=out.device, dtype=out.dtype)
    paint = out[..., None] * reg.colors[:, None, None, :] + (1 - out[..., None]) * background
    contrib = paint * reg.masks[..., None]
    ys = reg.origin[:, 1].long()[:, None] + torch.arange(win_h, device=out.device)[None, :]
    xs = reg.origin[:, 0].long()[:, None] + torch.arange(win_w, device=out.device)[None, :]
    flat = (ys[:, :, None] * width + xs[:, None, :]).reshape(-1)
    img.view(-1, 3).index_add_(0, flat, contrib.reshape(-1, 3))
    return img
