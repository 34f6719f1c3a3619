"""Run the Gaussian-region method on a picture and turn its trajectories into IR strokes.

Stroke rule: region k's trajectory becomes a polyline through its Gaussians' means in order (the
nozzle path, open like eq. 9's trajectory), coloured with the region's mean colour. Its width at
point i is the diameter of the disc that Gaussian alone paints to I_out ≥ ½ in eq. 6:
w_i = 2σ_i·sqrt(2·ln(W² / (2π σ_i² ln 3))) (fit pixels, W the fit width), ≈ 7σ at the report's
σ ≈ 2–3 px on 128 px — the footprint the fit optimised, not the much narrower σ itself. A spray
pass fades at its ends, so the polyline carries on past its first and last means until the pass
half-hides as far beyond them as across it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from saypaint.compiler.fit.gaussian import (
    GaussianSettings,
    Regions,
    fit_regions,
    masked_composite,
    region_stats,
    segment,
)
from saypaint.compiler.palette.colours import assign, delta_e, lab
from saypaint.job.ir import Canvas, Palette, Stroke
from saypaint.physics import spray

BACKGROUND_TOLERANCE = 0.02  # max |Δ| per sRGB channel for a region to count as the canvas colour


@dataclass
class GaussianResult:
    regions: Regions
    means: torch.Tensor
    sigma: torch.Tensor
    valid: torch.Tensor
    composite: torch.Tensor
    mse: float


def past_the_ends(xy: np.ndarray, widths: np.ndarray, opacity: float) -> np.ndarray:
    """The trajectory carried on along its end tangents, so that a pass along it hides half the
    layer below as far past its first and last Gaussians as across it (x½·σ): a pass fades at its
    ends (``docs/spray.md``), half-hiding only z·σ inside its end, F(z) = ln ½ / ln(1 − opacity)."""
    if len(xy) < 2:
        return xy
    from scipy.special import ndtri
    level = math.log(0.5) / math.log(1.0 - opacity)
    reach = spray.half_alpha_offset(opacity) + float(ndtri(min(level, 1 - 1e-9)))
    out = xy.copy()
    for end, inner, w in ((0, 1, widths[0]), (-1, -2, widths[-1])):
        d = xy[end] - xy[inner]
        norm = float(np.hypot(*d))
        if norm > 1e-9 and reach > 0:
            out[end] = xy[end] + d / norm * reach * w / 4
    return out


def fit_gaussian_regions(image: np.ndarray, s: GaussianSettings, background, device: str = "cpu",
                         progress=lambda it: it) -> GaussianResult:
    """Segment ``image`` (H, W, 3 in [0, 1]), fit every region's trajectory, composite (eq. 11)."""
    h, w = image.shape[:2]
    labels = segment(image, s.regions, s.compactness)
    pad = int(np.ceil(s.radius_px + 3 * (s.sigma_c + 1)))
    reg = region_stats(labels, image, pad, device)
    means, sigma, valid = fit_regions(reg, s, h, w, progress)
    bg = torch.tensor(background, dtype=torch.float32, device=device)
    comp = masked_composite(means, sigma, valid, reg, bg, h, w)
    target = torch.as_tensor(image, dtype=torch.float32, device=device)
    return GaussianResult(reg, means, sigma, valid, comp, float(torch.mean((comp - target) ** 2)))


def painted_diameter(sigma: np.ndarray, fit_width: int) -> np.ndarray:
    """Diameter (fit pixels) where one Gaussian of eq. 6 reaches I_out = ½, i.e. Σ𝒩 = ln 3."""
    amp = fit_width ** 2 / (2 * np.pi * sigma ** 2)
    return 2 * sigma * np.sqrt(2 * np.log(np.maximum(amp / np.log(3.0), 1.0 + 1e-9)))


HALF_BAND = 0.584
"""The share of a region trajectory's painted diameter that its stroke's half-hiding band spans:
the soft fringe of the spray covers the rest."""


def gaussian_strokes(result: GaussianResult, canvas: Canvas, fit_w: int, fit_h: int,
                     skip_background: bool, palette: Palette | None = None,
                     opacity: float = 0.95) -> tuple[Stroke, ...]:
    """One polyline stroke per region; with a palette, each region takes its nearest can (ΔE2000) —
    the fit's geometry depends on the region masks only, so this is the constrained result. Each
    stroke is sprayed at ``opacity`` (the film that hides that much), as wide as makes its
    half-hiding band HALF_BAND of the Gaussians' painted diameter."""
    width_scale = HALF_BAND * 2.0 / max(spray.half_alpha_offset(opacity), 1e-3)   # 2·x½·σ = 2·x½·w/4
    means = result.means.double().cpu().numpy()
    sigma = result.sigma.double().cpu().numpy()
    valid = result.valid.cpu().numpy()
    colors = result.regions.colors.double().cpu().numpy().clip(0, 1)
    bg = np.array(canvas.background)
    paint = None
    if palette is not None:
        cans = palette.rgb_array()
        paint = assign(delta_e(lab(colors), lab(cans)))
    sx, sy = canvas.width_m / fit_w, canvas.height_m / fit_h
    strokes = []
    for k in range(len(means)):
        if skip_background and np.max(np.abs(colors[k] - bg)) <= BACKGROUND_TOLERANCE:
            continue
        n = int(valid[k].sum())
        xy = np.column_stack([means[k, :n, 0] * sx, canvas.height_m - means[k, :n, 1] * sy])
        xy = np.clip(xy, [0, 0], [canvas.width_m, canvas.height_m])
        color = tuple(colors[k]) if paint is None else tuple(cans[paint[k]])
        widths = painted_diameter(sigma[k, :n], fit_w) * sx * width_scale
        xy = np.clip(past_the_ends(xy, widths, opacity), [0, 0], [canvas.width_m, canvas.height_m])
        strokes.append(Stroke(points=xy, widths=widths,
                              color=color, kind="polyline", opacity=opacity,
                              paint=None if paint is None else int(paint[k])))
    return tuple(strokes)
