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

import numpy as np

CUT_SIGMAS = 3.0
"""The deposit ends where r = 3σ = 0.75·w."""
_CUT = math.exp(-CUT_SIGMAS ** 2 / 2)
_NORM = 2 * math.pi * (1 - _CUT * (1 + CUT_SIGMAS ** 2 / 2))    # ∫ of the cut Gaussian, per σ²


def spot_width(standoff, spray_angle_rad: float):
    """w = 2·d·tan(θ/2): the diameter of the spot a cone of full angle θ paints at standoff d."""
    return 2 * np.asarray(standoff) * math.tan(spray_angle_rad / 2)


def standoff_for_width(width, spray_angle_rad: float):
    """d = w / (2·tan(θ/2)): the standoff at which the cone paints a spot ``width`` across."""
    return np.asarray(width) / (2 * math.tan(spray_angle_rad / 2))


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


def narrowest_width(motion) -> float:
    """The narrowest stroke (m) the cap can paint within the commanded film limit at the axes' speed."""
    return float(4 * motion.flow_m3_s * PEAK / (axis_speed(motion) * thickest_film(motion)))


