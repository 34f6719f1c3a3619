"""Holding each stroke's paint speed, and so its film: bends rounded within a tolerance, bends too
tight even so turned at with the valve shut, and the arm's slow-downs kept to whole periods."""
import math

import numpy as np
import pytest
from conftest import default_motion

import saypaint
from saypaint.backends.arm import retime
from saypaint.compiler.time.nozzle_paths import bend_curvature, round_bends
from saypaint.compiler.time.trajectory import SPEED_TOLERANCE, speed_fidelity
from saypaint.job.ir import Canvas, Job, Stroke
from saypaint.physics import spray

MOTION = default_motion()
CANVAS = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)


def _timed(strokes, **time_options):
    job = Job(canvas=CANVAS, strokes=tuple(strokes), motion=MOTION)
    return saypaint.run_pass("time", saypaint.run_pass("order", job), **time_options)


def _kinked(turn_deg: float, width: float = 0.03) -> Stroke:
    """Two 15 cm legs meeting at ``turn_deg``."""
    a = math.radians(turn_deg)
    pts = np.array([[0.3, 0.5], [0.45, 0.5], [0.45 + 0.15 * math.cos(a), 0.5 + 0.15 * math.sin(a)]])
    return Stroke(points=pts, widths=np.full(3, width), kind="polyline", color=(0, 0, 0))


def _commanded(stroke) -> float:
    return float(spray.paint_speed(MOTION, stroke.opacity, float(stroke.widths[0])))


def _slowest_near(traj, point, radius=0.01) -> float:
    """The slowest the nozzle sprays within ``radius`` of ``point``."""
    both = traj.spray[:-1] & traj.spray[1:] & (traj.stroke[:-1] >= 0)
    v = np.linalg.norm(np.diff(traj.position[:, :2], axis=0), axis=1) * traj.rate_hz
    near = np.linalg.norm(traj.position[:-1, :2] - np.asarray(point), axis=1) < radius
    return float(v[both & near].min())


def test_rounding_a_kink_meets_the_curvature_within_the_tolerance():
    xy = np.c_[np.linspace(0, 0.1, 51), np.zeros(51)]
    xy[25:, 1] = np.linspace(0, 0.05, 26)                    # a 26.6° kink at x = 5 cm
    xy[25:, 0] = 0.05 + np.linspace(0, 0.1, 26)
    most = np.full(len(xy), 1 / 0.02)                         # radius at least 2 cm
    tol = np.full(len(xy), 0.002)
    out = round_bends(xy, most, tol)
    assert np.all(bend_curvature(out) <= most[1:-1] * 1.001)
    assert np.linalg.norm(out - xy, axis=1).max() <= 0.002 + 1e-12
    assert np.array_equal(out[[0, -1]], xy[[0, -1]])          # the ends stay
    # A bend no tolerance can round stays as tight as the tolerance leaves it, and within it.
    tight = round_bends(xy, np.full(len(xy), 1 / 2.0), tol)
    assert np.linalg.norm(tight - xy, axis=1).max() <= 0.002 + 1e-12
    assert bend_curvature(tight).max() > 1 / 2.0


def test_a_gentle_kink_is_flown_at_paint_speed_round_a_rounded_bend():
    """A 40° kink: stopping or slowing there would lay more paint; rounded within a tenth of the
    width, it is flown at the commanded speed throughout, in one pass."""
    stroke = _kinked(40)
    exact = _timed([stroke], bend_tolerance=0.0, cusps="stop").trajectory
    rounded = _timed([stroke]).trajectory
    assert _slowest_near(exact, (0.45, 0.5)) < 0.8 * _commanded(stroke)
    assert speed_fidelity([stroke], MOTION, rounded) > 0.995
    on = rounded.spray & (rounded.stroke == 0)
    assert np.count_nonzero(np.diff(on.astype(int)) == 1) == 1
    corner = np.array([0.45, 0.5])
    gap = np.linalg.norm(rounded.position[on, :2] - corner, axis=1).min()
    assert 0 < gap <= 0.1 * 0.03 + 1e-6


def test_a_bend_too_tight_to_round_is_turned_at_with_the_valve_shut():
    """A 75° kink (under the 85° cusp angle) cannot be rounded within the tolerance at paint
    speed: the stroke is painted as two passes at speed, turning between them spray off; with
    cusps=stop it is one pass that slows down there instead."""
    stroke = _kinked(75)
    turned = _timed([stroke]).trajectory
    on = turned.spray & (turned.stroke == 0)
    assert np.count_nonzero(np.diff(on.astype(int)) == 1) == 2
    assert speed_fidelity([stroke], MOTION, turned) > 0.995
    stopped = _timed([stroke], cusps="stop").trajectory
    on = stopped.spray & (stopped.stroke == 0)
    assert np.count_nonzero(np.diff(on.astype(int)) == 1) == 1
    assert _slowest_near(stopped, (0.45, 0.5)) < (1 - SPEED_TOLERANCE) * _commanded(stroke)


def test_no_pass_lays_more_than_the_sag_limit_round_a_bend():
    """A curled stroke painted opaque: commanded at the sag limit less its margin, the sim finds no
    pixel where one pass lays more than the limit."""
    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.job.ir import Paint, Palette
    t = np.linspace(0, 1.5 * math.pi, 40)
    pts = np.c_[0.5 + 0.12 * np.cos(t), 0.5 + 0.12 * np.sin(t)]
    stroke = Stroke(points=pts, widths=np.full(len(pts), 0.03), kind="polyline", color=(0, 0, 0), paint=0)
    palette = Palette(paints=(Paint("black", (0.0, 0.0, 0.0)),))
    job = Job(canvas=CANVAS, strokes=(stroke,), motion=MOTION, palette=palette)
    timed = saypaint.run_pass("time", saypaint.run_pass("order", job))
    res = simulate(timed, SimConfig(scale=4))
    assert res.over_limit_px == 0
    assert spray.thickest_film(MOTION) < res.single_pass_max_m <= MOTION.max_film_m


def test_the_sag_limit_wins_over_the_curve():
    """Round a tight curve the one-speed pass would lay more than the commanded limit: the film
    range stops at that limit (the bend is the time pass's to round or turn at)."""
    width = 0.03
    thin, thick = spray.film_range(MOTION, width, radius_m=0.005)
    assert thick == pytest.approx(spray.thickest_film(MOTION))
    assert thin == pytest.approx(thick)
    loose, _ = spray.film_range(MOTION, width, radius_m=1.0)
    assert loose < thick
    narrow = 0.5 * spray.narrowest_width(MOTION)                # too narrow even at the axes' speed
    thin, thick = spray.film_range(MOTION, narrow)
    assert thin == pytest.approx(thick) and thick > spray.thickest_film(MOTION)


def test_a_local_slow_down_keeps_the_samples_outside_it():
    """The arm's retiming adds whole control periods to a slowed stretch: after it every sample
    falls on an old one, and the valve opens and shuts where it did."""
    timed = _timed([_kinked(20), _kinked(-20)]).trajectory
    factor = np.ones(len(timed.t))
    factor[10:20] = 1.37
    new, q = retime(timed, timed.position.copy(), factor)
    extra = new.duration_s - timed.duration_s
    assert extra / (1 / timed.rate_hz) == pytest.approx(round(extra * timed.rate_hz), abs=1e-6) and extra > 0
    shift = round(extra * timed.rate_hz)
    assert np.array_equal(new.position[30:], timed.position[30 - shift:])
    assert np.array_equal(new.spray[30:], timed.spray[30 - shift:])
    assert np.count_nonzero(new.spray) == np.count_nonzero(timed.spray)
