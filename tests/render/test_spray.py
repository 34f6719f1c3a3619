"""The one spray model, checked against its closed forms, and the renderer and the sim against it."""
import math

import numpy as np
import pytest
import torch
from conftest import PLAIN_TIMING, default_motion

from saypaint.backends.sim import SimConfig, simulate
from saypaint.compiler.render import spray_profile
from saypaint.compiler.render.strokes import render_strokes
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke, Trajectory
from saypaint.physics import curvature, spray

MOTION = default_motion()
K = spray.hiding_k(MOTION.film_m, MOTION.hiding)


def test_the_deposit_conserves_volume_and_its_marginal_is_the_closed_form():
    w = 0.02
    x = np.linspace(-0.02, 0.02, 1601)
    X, Y = np.meshgrid(x, x)
    assert spray.spot_density(X, Y, w).sum() * (x[1] - x[0]) ** 2 == pytest.approx(1.0, abs=1e-5)
    u = np.linspace(-0.02, 0.02, 40001)
    assert np.trapezoid(spray.marginal(u, w), u) == pytest.approx(1.0, abs=1e-9)
    numeric = np.trapezoid(spray.spot_density(0.004, x, w), x)          # integrate the spot along the pass
    assert spray.marginal(0.004, w) == pytest.approx(numeric, rel=1e-4)
    assert spray.PEAK == pytest.approx(spray.marginal(0.0, w) * w / 4, rel=1e-12)
    # Film h₀ = Q·g(0)/v, speed and film inverse to each other; hiding: the film that hides `hiding`.
    assert spray.speed_for_film(2e-7, spray.peak_film(2e-7, 0.3, w), w) == pytest.approx(0.3)
    assert spray.alpha_of_film(MOTION.film_m, K) == pytest.approx(MOTION.hiding)
    assert spray.film_of_alpha(spray.alpha_of_film(3e-5, K), K) == pytest.approx(3e-5)


def _pass_job(speed: float, width: float, scale_px: int = 400) -> Job:
    """One straight pass along y = 0.05 m at a constant ``speed``, its standoff painting ``width``,
    with the valve shut one control period before and after: on average it opens and shuts
    halfway through those periods, so the stroke reaches half a period's travel past the first
    and last spraying samples."""
    d = MOTION.standoff(width)
    dt = 1 / 125
    t = np.arange(-1, int(0.16 / speed / dt) + 2) * dt
    x = 0.02 + speed * t
    pos = np.column_stack([x, np.full_like(x, 0.05), np.full_like(x, d)])
    spraying = np.ones(len(t), bool)
    spraying[[0, -1]] = False
    traj = Trajectory(t=t - t[0], position=pos, spray=spraying, paint=np.zeros(len(t), int), rate_hz=125.0,
                      stroke=np.where(spraying, 0, -1),
                      **PLAIN_TIMING)
    ends = np.array([[x[1] - speed * dt / 2, 0.05], [x[-2] + speed * dt / 2, 0.05]])
    stroke = Stroke(points=ends, widths=np.full(2, width), kind="polyline", color=(0.0, 0.0, 0.0), paint=0,
                    opacity=float(spray.alpha_of_film(spray.peak_film(MOTION.flow_m3_s, speed, width), K)))
    canvas = Canvas(width_m=0.2, height_m=0.1, raster_width=scale_px, raster_height=scale_px // 2)
    return Job(canvas=canvas, strokes=(stroke,), palette=Palette(paints=(Paint("black", (0.0, 0.0, 0.0)),)),
               motion=MOTION, trajectory=traj)


def test_a_straight_pass_lays_the_closed_form_film_in_the_sim_and_the_renderer_draws_it():
    speed, width = 0.3, 0.02
    job = _pass_job(speed, width)
    res = simulate(job, SimConfig())
    ppm = job.canvas.pixels_per_m
    col = int(0.1 * ppm)                                        # mid-pass, far from both ends
    rows = np.arange(job.canvas.raster_height)
    u = np.abs((rows + 0.5) / ppm - (job.canvas.height_m - 0.05))
    film = spray.peak_film(MOTION.flow_m3_s, speed, width) * spray.cross_section(u / (width / 4))
    assert np.allclose(res.film[:, col], film, atol=0.01 * film.max())
    alpha = 1 - np.exp(-K * film)
    assert np.allclose(1 - res.painting[:, col, 0], alpha, atol=1 / 255)
    drawn = render_strokes(job.strokes, job.canvas, profile="spray")
    assert np.abs(drawn - res.painting).max() <= 1 / 255          # ends included: both fade the same way
    row = int((job.canvas.height_m - 0.05) * ppm)
    start = int(job.strokes[0].points[0, 0] * ppm)                 # the valve opens at speed: half the film there
    assert 1 - res.painting[row, start, 0] == pytest.approx(1 - (1 - alpha.max()) ** 0.5, abs=0.02)


def test_two_overlapping_strokes_render_as_the_sim_paints_them():
    first, second = _pass_job(0.25, 0.016), _pass_job(0.4, 0.024)
    shift = np.array([0.0, 0.008, 0.0])
    a, b = first.trajectory, second.trajectory
    t = np.r_[a.t, b.t + a.t[-1] + 0.5]                   # the valve shut in between: two runs
    position = np.r_[a.position, b.position + shift]
    which = np.r_[np.zeros(len(a.t), int), np.ones(len(b.t), int)]
    spraying = np.r_[a.spray, b.spray]
    traj = Trajectory(t=t, position=position, spray=spraying, paint=which, rate_hz=125.0,
                      stroke=np.where(spraying, which, -1),
                      **PLAIN_TIMING)
    red = second.strokes[0]
    red = Stroke(points=red.points + shift[:2], widths=red.widths, kind="polyline", color=(0.9, 0.1, 0.1), paint=1,
                 opacity=red.opacity)
    palette = Palette(paints=(Paint("black", (0.0, 0.0, 0.0)), Paint("red", (0.9, 0.1, 0.1))))
    job = first.replace(strokes=(first.strokes[0], red), palette=palette, trajectory=traj)
    res = simulate(job, SimConfig())
    drawn = render_strokes(job.strokes, job.canvas, profile="spray")
    assert np.abs(drawn - res.painting).max() <= 1 / 255              # the ends as well
    assert np.abs(drawn - 1).max() > 0.5                              # both were painted


def test_the_fit_only_makes_strokes_the_robot_can_paint(tmp_path):
    """Every fitted stroke's opacity asks for a film the robot lays: no film above the commanded
    limit (the sag limit less its margin), no speed above the axes' — nor above the curve's, unless
    holding the film limit needs it (then ``time`` rounds or turns the bend)."""
    from PIL import Image

    import saypaint
    rng = np.random.default_rng(0)
    img = (rng.uniform(0, 1, (48, 64, 3)) * 255).astype(np.uint8)
    Image.fromarray(img).resize((128, 96)).save(tmp_path / "noise.png")
    job = saypaint.run_pass("motion", saypaint.load_input(tmp_path / "noise.png", raster=64))
    out = saypaint.run_pass("vectorize", job, strokes=48, iterations=20, init="random")
    for s in out.strokes:
        w = float(s.widths.min())
        radius = curvature.tightest_radius(s)
        least, most = spray.opacity_range(MOTION, w, radius)
        assert least - 1e-6 <= s.opacity <= most + 1e-6                 # the fit works in float32
        film = spray.stroke_film(MOTION, s.opacity, w, radius)
        speed = spray.speed_for_film(MOTION.flow_m3_s, film, w)
        at_limit = spray.speed_for_film(MOTION.flow_m3_s, spray.thickest_film(MOTION), w)
        assert film <= spray.thickest_film(MOTION) * (1 + 1e-9)
        assert speed <= max(spray.fastest_speed(MOTION, radius), at_limit) * (1 + 1e-9)
        assert speed <= spray.axis_speed(MOTION) * (1 + 1e-9)
        assert w >= spray.narrowest_width(MOTION) * (1 - 1e-6)


def test_the_renderer_cross_section_is_the_closed_form():
    x = torch.linspace(0, 3, 301, dtype=torch.float64)
    got = spray_profile.cross_section_torch(x * 2.0, torch.full_like(x, 8.0))          # σ = 2 units
    assert torch.allclose(got, torch.as_tensor(spray.cross_section(x.numpy())), atol=1e-6)
    assert got[0].item() == 1.0 and got[-1].item() == 0.0
    assert math.isclose(spray.half_alpha_offset(MOTION.hiding), 1.665, abs_tol=2e-3)
