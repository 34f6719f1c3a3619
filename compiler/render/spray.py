"""The one spray model: the cap's deposit, the film a pass lays, and how much a film hides.

Everything that depends on how paint lands reads it from here — the renderer's ``spray``
cross-section, the fit's bounds on a stroke's opacity, the ``time`` pass's paint speed and the
simulated canvas — so the fit sees what the robot paints. The equations are in ``docs/spray.md``.

* The cap sprays a cone; at standoff d its spot has diameter w = 2·d·tan(θ/2). Per unit of
  sprayed volume the spot's deposit is a radial Gaussian of σ = w/4 cut off smoothly at 3σ:
  p(r) = (exp(−r²/2σ²) − e^−4.5)₊ / N, N = 2πσ²·(1 − 5.5·e^−4.5), so ∫p = 1.
* A straight pass at speed v with flow Q lays the film h(u) = Q·g(u)/v at distance u from its
  centreline, g the marginal of p across the pass (∫g = 1): volume is conserved.
* A film h hides the layer below by α = 1 − exp(−k·h); the paint's k is such that the target
  film hides ``hiding`` of it.
* So a pass's cross-section is α(u) = 1 − (1 − a)^ĝ(u), with a = 1 − exp(−k·h₀) its peak alpha,
  h₀ = Q·g(0)/v its peak film and ĝ = g/g(0): one number per stroke — its opacity — is its film,
  and its film is its speed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CUT_SIGMAS = 3.0
"""The deposit ends where r = 3σ = 0.75·w."""
_CUT = math.exp(-CUT_SIGMAS ** 2 / 2)
_NORM = 2 * math.pi * (1 - _CUT * (1 + CUT_SIGMAS ** 2 / 2))    # ∫ of the cut Gaussian, per σ²


def sigma(width):
    """The deposit's σ for a spot of diameter ``width``."""
    return np.asarray(width) / 4.0


def spot_density(dx, dy, width):
    """p at offset (dx, dy) from the spot's centre, per unit volume (1/m²); ∫∫p = 1."""
    s = sigma(width)
    g = np.exp(-0.5 * (np.asarray(dx) ** 2 + np.asarray(dy) ** 2) / (s * s))
    return np.maximum(g - _CUT, 0.0) / (_NORM * s * s)


def _marginal_sigma_units(x):
    """g(u)·σ with x = u/σ: the cut Gaussian integrated along the pass, in closed form."""
    from scipy.special import erf
    x = np.abs(np.asarray(x, dtype=np.float64))
    half = np.sqrt(np.maximum(CUT_SIGMAS ** 2 - x * x, 0.0))       # half the chord through the spot
    along = math.sqrt(2 * math.pi) * np.exp(-0.5 * x * x) * erf(half / math.sqrt(2)) - 2 * half * _CUT
    return np.where(x < CUT_SIGMAS, np.maximum(along, 0.0), 0.0) / _NORM


PEAK = float(_marginal_sigma_units(0.0))
"""g(0)·σ: the marginal's peak in units of 1/σ."""

_TABLE_X = np.linspace(0.0, CUT_SIGMAS, 3073)
_TABLE = _marginal_sigma_units(_TABLE_X) / PEAK


def half_alpha_offset(opacity: float) -> float:
    """Where (in σ) a pass of peak alpha ``opacity`` hides half the layer below: ĝ(x) = ln ½ / ln(1 − a)."""
    level = math.log(0.5) / math.log(1.0 - opacity)
    if level >= 1.0:
        return 0.0
    return float(np.interp(-level, -_TABLE, _TABLE_X))


def marginal(u, width):
    """g(u): the film a pass of unit flow per unit speed lays at distance u from its centreline (1/m)."""
    s = sigma(width)
    return _marginal_sigma_units(np.asarray(u) / s) / s


def cross_section(x):
    """ĝ(x) = g/g(0) at x = u/σ, numpy (the table the renderer interpolates)."""
    return np.interp(np.abs(x), _TABLE_X, _TABLE, right=0.0)


def cross_section_torch(dist, width):
    """ĝ at distance ``dist`` from a centreline of ``width`` (any unit, the same for both), torch,
    differentiable in both: linear interpolation of the closed form tabulated at 1024 points per σ."""
    import torch
    table = torch.as_tensor(_TABLE, dtype=dist.dtype, device=dist.device)
    x = (dist / (width * 0.25)).abs().clamp(max=CUT_SIGMAS) * ((len(_TABLE) - 1) / CUT_SIGMAS)
    i = x.detach().floor().clamp(max=len(_TABLE) - 2).long()
    frac = x - i.to(x.dtype)
    return table[i] * (1 - frac) + table[i + 1] * frac


def along_share_torch(u_sigmas, z_sigmas):
    """Of the film a pass lays at distance u from its centreline, the share deposited by the spot
    while its centre was before arc z (both in σ), torch: the cut Gaussian's along-pass CDF,
    ∫_{−c}^{z} (e^{−(u²+s²)/2} − e^{−4.5}) ds over its whole chord (c = √(9 − u²)), in closed form."""
    import torch
    u2 = (u_sigmas * u_sigmas).clamp(max=CUT_SIGMAS ** 2)
    half = (CUT_SIGMAS ** 2 - u2).clamp(min=0.0).sqrt()
    z = torch.minimum(torch.maximum(z_sigmas, -half), half)
    lead = math.sqrt(2 * math.pi) * torch.exp(-0.5 * u2)
    low = torch.special.ndtr(-half)
    num = lead * (torch.special.ndtr(z) - low) - _CUT * (z + half)
    den = lead * (torch.special.ndtr(half) - low) - _CUT * 2 * half
    return torch.where(den > 1e-9, num / den.clamp(min=1e-9), torch.full_like(num, 0.5)).clamp(0.0, 1.0)


def peak_film(flow_m3_s: float, speed, width):
    """h₀ = Q·g(0)/v: the centreline film of a straight pass (m)."""
    return flow_m3_s * PEAK / (sigma(width) * np.asarray(speed))


def speed_for_film(flow_m3_s: float, film, width):
    """v = Q·g(0)/h₀: the speed that lays peak film ``film`` with a spot of ``width`` (m/s)."""
    return flow_m3_s * PEAK / (sigma(width) * np.asarray(film))


def hiding_k(film_m: float, hiding: float) -> float:
    """k (1/m) such that a film of ``film_m`` hides ``hiding`` of the layer below."""
    return -math.log(1.0 - hiding) / film_m


def alpha_of_film(film, k: float):
    return -np.expm1(-k * np.asarray(film))


def film_of_alpha(alpha, k: float):
    return -np.log1p(-np.asarray(alpha)) / k


def dwell_s(flow_m3_s: float, film: float, width: float) -> float:
    """Seconds standing still that lay peak film ``film`` at the centre of a dot: Q·t·p(0) = h₀."""
    p0 = float(spot_density(0.0, 0.0, width))
    return film / (flow_m3_s * p0)


CURVE_SHARE = 0.9
"""Of the axes' acceleration, the share that holding a stroke's speed round its tightest curve may
take (v²/R); the rest is the timing's margin."""


def axis_speed(motion) -> float:
    """The fastest the nozzle may travel in any direction on the canvas: the slower of x and y."""
    return float(min(motion.max_velocity[0], motion.max_velocity[1]))


def curve_acceleration(motion) -> float:
    """The v²/R a stroke may take round its curves: CURVE_SHARE of the slower of x's and y's bounds."""
    return CURVE_SHARE * float(min(motion.max_acceleration[0], motion.max_acceleration[1]))


def fastest_speed(motion, radius_m=math.inf):
    """The fastest a stroke whose tightest radius of curvature is ``radius_m`` can be painted at
    one speed: the axes' speed, or less where the curve's v²/R would exceed their acceleration."""
    return np.minimum(axis_speed(motion), np.sqrt(curve_acceleration(motion) * np.asarray(radius_m, dtype=float)))


SAG_MARGIN = 1.15
"""A pass is commanded at most the sag limit over this: the inside of a curve and a small slow-down
lay a little more than a straight pass's centreline, and they must stay under the limit too."""


def thickest_film(motion) -> float:
    """The thickest peak film a pass is commanded: the sag limit per pass, less SAG_MARGIN."""
    return motion.max_film_m / SAG_MARGIN


def film_range(motion, width, radius_m=math.inf):
    """(thinnest, thickest) peak film a pass of ``width`` can lay: its fastest speed (the axes',
    and the curve's), and ``thickest_film``. The sag limit wins over the curve: a stroke whose
    curve is too tight for the speed its film limit needs is painted at that speed, its bend
    rounded or turned (``time.nozzle_paths``). Only where even the axes' speed lays more than the
    limit (a stroke narrower than ``narrowest_width``) is the film above it, for both."""
    axis = peak_film(motion.flow_m3_s, axis_speed(motion), width)
    cap = np.maximum(thickest_film(motion), axis)
    thinnest = np.minimum(peak_film(motion.flow_m3_s, fastest_speed(motion, radius_m), width), cap)
    return thinnest, cap


def opacity_range(motion, width, radius_m=math.inf):
    """(least, most) opacity — peak alpha — a pass of ``width`` can have: ``film_range`` hidden."""
    k = hiding_k(motion.film_m, motion.hiding)
    thin, thick = film_range(motion, width, radius_m)
    return alpha_of_film(thin, k), alpha_of_film(thick, k)


def wanted_film(motion, opacity):
    """The peak film a stroke of ``opacity`` asks for (its opacity is that film's alpha)."""
    alpha = np.minimum(np.asarray(opacity, dtype=float), 1.0 - 1e-12)
    return film_of_alpha(alpha, hiding_k(motion.film_m, motion.hiding))


def stroke_film(motion, opacity, width, radius_m=math.inf):
    """The peak film a stroke of ``opacity`` is painted with, within what the robot can lay."""
    thin, thick = film_range(motion, width, radius_m)
    return np.clip(wanted_film(motion, opacity), thin, thick)


def paint_speed(motion, opacity, width, radius_m=math.inf):
    """The commanded paint speed along a stroke of ``opacity`` at each of its ``width`` values."""
    return speed_for_film(motion.flow_m3_s, stroke_film(motion, opacity, width, radius_m), width)


def tightest_radius(stroke) -> float:
    """The stroke's smallest radius of curvature (m), no smaller than half its narrowest width (the
    spot blurs tighter curls); polylines' straight pieces have none (their corners are the time
    pass's cusps)."""
    if stroke.kind != "bezier":
        return math.inf
    radius = float(bezier_radius(np.asarray(stroke.points)[None], np.array([(len(stroke.points) - 1) // 3]))[0])
    return max(radius, 0.5 * float(np.min(stroke.widths)))


_T = np.linspace(0.0, 1.0, 9)
_D1 = np.stack([-3 * (1 - _T) ** 2, 3 * (1 - _T) ** 2 - 6 * _T * (1 - _T), 6 * _T * (1 - _T) - 3 * _T ** 2,
                3 * _T ** 2], axis=1)
_D2 = np.stack([6 * (1 - _T), -12 + 18 * _T, 6 - 18 * _T, 6 * _T], axis=1)


def chain_derivatives(points, xp=np):
    """First and second derivatives (N, K, 9, 2) of a padded Bézier chain (N, 3K+1, 2) at 9
    parameters a segment, and the segment index (K,); ``xp``: numpy, or torch (on the points' device)."""
    k = (points.shape[1] - 1) // 3
    idx = np.arange(k)[:, None] * 3 + np.arange(4)[None]                          # (K, 4) control indices
    if xp is np:
        ctrl, d1, d2, seg = points[:, idx], _D1, _D2, np.arange(k)
    else:
        dev = points.device
        ctrl = points[:, xp.as_tensor(idx, device=dev)]
        d1, d2 = (xp.as_tensor(m, dtype=points.dtype, device=dev) for m in (_D1, _D2))
        seg = xp.arange(k, device=dev)
    return xp.einsum("tj,nkjd->nktd", d1, ctrl), xp.einsum("tj,nkjd->nktd", d2, ctrl), seg


def bezier_radius(points, n_segments, xp=np):
    """Per stroke, the smallest radius of curvature of its Bézier chain (the points' unit), from 9
    parameters a segment; ``points`` (N, 3K+1, 2) padded past each stroke's ``n_segments``;
    ``xp``: numpy, or torch for tensors (on their device)."""
    v, a, seg = chain_derivatives(points, xp)
    cross = abs(v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0])
    speed = ((v ** 2).sum(-1)) ** 0.5
    curvature = cross / xp.maximum(speed, speed * 0 + 1e-9) ** 3
    # Where the curve's own parameter speed nearly stops (a cusp: the nozzle stops at such a corner
    # anyway) the curvature is no speed limit; elsewhere it is, and the spot blurs curls far
    # smaller than itself, which the time pass does not follow either.
    moving = speed > 0.1 * speed.mean(-1, keepdims=True) if xp is np else speed > 0.1 * speed.mean(-1, keepdim=True)
    used = seg[None, :, None] < n_segments[:, None, None]
    most = (curvature * (moving & used)).reshape(curvature.shape[0], -1).max(-1)
    most = most if xp is np else most.values
    return 1.0 / xp.maximum(most, most * 0 + 1e-12)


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


def narrowest_width(motion) -> float:
    """The narrowest stroke (m) the cap can paint within the commanded film limit at the axes' speed."""
    return float(4 * motion.flow_m3_s * PEAK / (axis_speed(motion) * thickest_film(motion)))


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
