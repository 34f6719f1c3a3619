"""The spray model's bounds on a fitted stroke, in raster pixels and on torch tensors.

The fit may draw only what the robot can lay: each stroke's opacity lies between the film its
fastest pass lays and the thickest film allowed (``saypaint.physics.spray.film_range``), and its
curves no tighter than its paint speed can follow (``saypaint.physics.curvature``).
"""
from __future__ import annotations

from dataclasses import dataclass

from saypaint.physics.curvature import _T, chain_derivatives
from saypaint.physics.spray import PEAK, axis_speed, curve_acceleration, hiding_k, thickest_film


@dataclass(frozen=True)
class FitBounds:
    """The spray model's bounds on a fitted stroke's opacity, in raster pixels."""

    hide_flow_px: float
    """k·Q·g(0)·σ·4·ppm: the hiding of a pass w_px pixels wide at speed v is this / (w_px·v)."""
    thickest_hide: float
    """k·thickest_film: the hiding of the thickest film a pass is commanded."""
    axis_speed: float
    curve_accel_px: float
    """CURVE_SHARE of the axes' acceleration over the pixels per metre: √(this·R_px) is v²/R's speed (m/s)."""


def fit_bounds(motion, pixels_per_m: float) -> FitBounds:
    k = hiding_k(motion.film_m, motion.hiding)
    return FitBounds(k * 4 * motion.flow_m3_s * PEAK * pixels_per_m, k * thickest_film(motion), axis_speed(motion),
                     curve_acceleration(motion) / pixels_per_m)


def opacity_bounds_torch(widths_px, radius_px, b: FitBounds):
    """(least, most) opacity per stroke for the fit, as ``film_range``: the thinnest film its
    fastest pass lays (the axes' speed, or the curve's), but no more than the thickest commanded."""
    import torch
    fastest = torch.clamp((b.curve_accel_px * radius_px).sqrt(), max=b.axis_speed)
    cap = torch.clamp(b.hide_flow_px / (widths_px * b.axis_speed), min=b.thickest_hide)
    thinnest = torch.minimum(b.hide_flow_px / (widths_px * fastest), cap)
    return -torch.expm1(-thinnest), -torch.expm1(-cap)


def curl_excess_torch(points, n_segments, opacity, widths_px, b: FitBounds):
    """How far each stroke's curves are tighter than its paint speed can hold, for the fit's
    penalty: the mean over its Bézier samples of (κ·R_min − 1)₊, with R_min = v²/a the tightest
    radius the axes follow at the stroke's commanded speed v (from its opacity and width). A cusp,
    where the parameter speed nearly stops, counts at its clamped (large) curvature: the nozzle
    would stop there, spraying."""
    import torch
    v, a, seg = chain_derivatives(points, torch)
    cross = (v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]).abs()
    speed = v.pow(2).sum(-1).clamp(min=1e-12).sqrt()
    floor = 0.1 * speed.mean(dim=(1, 2), keepdim=True).detach() + 1e-6
    curvature = cross / torch.maximum(speed, floor) ** 3
    with torch.no_grad():
        hide = (-torch.log1p(-opacity.clamp(max=1 - 1e-6))).clamp(max=b.thickest_hide, min=1e-9)
        paint = (b.hide_flow_px / (widths_px * hide)).clamp(max=b.axis_speed)
        r_min = paint ** 2 / b.curve_accel_px
    used = (seg[None, :] < n_segments[:, None])[..., None].to(points.dtype)
    excess = torch.relu(curvature * r_min[:, None, None] - 1.0) * used
    return excess.sum(dim=(1, 2)) / (used.sum(dim=(1, 2)) * len(_T)).clamp(min=1)
