"""The fit's coarse-to-fine schedule: the coarse phase draws the same robot's strokes at half the
side, and the fit ends at full resolution with palette cans, within the robot's bounds."""
import numpy as np
import pytest
import torch
from PIL import Image

import saypaint
from saypaint.compiler.fit import bounds
from saypaint.compiler.fit.can_runs import runs_per_can
from saypaint.compiler.fit.coarse import coarse_target, fit_schedule, scaled_params, scaled_settings, split_steps
from saypaint.compiler.fit.initial import image_strokes
from saypaint.compiler.fit.raster import FitSettings, final_mse
from saypaint.compiler.render.strokes import render
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job
from saypaint.palettes import load_palette


def test_coarse_target_averages_blocks_and_keeps_a_partial_edge():
    t = torch.arange(5 * 3 * 3, dtype=torch.float32).reshape(5, 3, 3)
    small = coarse_target(t, 2)
    assert small.shape == (3, 2, 3)
    assert torch.allclose(small[0, 0], t[:2, :2].mean((0, 1)))
    assert torch.allclose(small[2, 1], t[4, 2])                 # a corner block of one pixel (edge replicated)


def test_split_steps_keeps_a_fine_step():
    assert split_steps(150, 0.0) == (0, 150)
    assert split_steps(225, 2 / 3) == (150, 75)
    assert split_steps(10, 1.0) == (9, 1)
    assert split_steps(1, 0.9) == (0, 1)


def test_scaled_settings_keep_the_robot_bounds_of_the_same_stroke():
    motion = saypaint.run_pass("motion", Job(canvas=Canvas(width_m=1.0, height_m=1.0, raster_width=400,
                                                           raster_height=400))).motion
    s = FitSettings(iterations=10, profile="spray", min_width_px=3.0, max_width_px=16.0,
                    opacity_bounds=bounds.fit_bounds(motion, 400.0))
    half = scaled_settings(s, 0.5, 4, 0.0)
    direct = bounds.fit_bounds(motion, 200.0)                 # the same robot on a raster of half the side
    assert half.opacity_bounds.hide_flow_px == pytest.approx(direct.hide_flow_px, rel=1e-12)
    assert half.opacity_bounds.curve_accel_px == pytest.approx(direct.curve_accel_px, rel=1e-12)
    assert (half.min_width_px, half.max_width_px, half.iterations) == (1.5, 8.0, 4)
    widths, radius = torch.tensor([4.0, 10.0]), torch.tensor([30.0, 200.0])
    for a, b in zip(bounds.opacity_bounds_torch(widths, radius, s.opacity_bounds),
                    bounds.opacity_bounds_torch(widths / 2, radius / 2, half.opacity_bounds)):
        assert torch.allclose(a, b, rtol=1e-6)
    strokes = _strokes(torch.rand(32, 32, 3))
    small = scaled_params(strokes, 0.5)
    assert torch.allclose(small.points, strokes.points / 2) and torch.allclose(small.widths, strokes.widths / 2)
    assert torch.equal(small.opacity, strokes.opacity) and small.points is not strokes.points


def _strokes(target, n=24):
    gen = torch.Generator().manual_seed(3)
    return image_strokes(target, torch.ones(3), n, 2, 3.0, 10.0, gen, "spray")


def _target():
    img = np.full((48, 48, 3), 1.0, dtype=np.float32)
    img[6:22, 6:30] = [0.85, 0.1, 0.1]
    img[28:44, 18:42] = [0.1, 0.25, 0.8]
    return torch.as_tensor(img)


def test_coarse_to_fine_fit_ends_on_cans_in_bounds_and_repeats():
    target, bg = _target(), torch.ones(3)
    cans = load_palette("default-24").rgb_array()
    s = FitSettings(iterations=30, profile="spray", min_width_px=2.5, max_width_px=8.0,
                    palette=tuple(map(tuple, cans)), can_runs=2, coarse_share=2 / 3, layer_from=0.0)
    start = final_mse(_strokes(target), target, bg, s)
    runs = [fit_schedule(_strokes(target), target, bg, s, render) for _ in range(2)]
    (p, losses), (q, _) = runs
    assert len(losses) == 30
    assert torch.equal(p.points, q.points) and torch.equal(p.paint, q.paint)       # same bytes again
    assert final_mse(p, target, bg, s) < 0.5 * start
    assert torch.all((p.widths >= 2.5 - 1e-5) & (p.widths <= 8.0 + 1e-5))
    assert torch.all((p.points >= 0) & (p.points <= 48))
    assert np.allclose(p.colors.numpy(), cans[p.paint.numpy()])
    assert runs_per_can(p.paint.numpy()) <= 2


def test_coarse_share_on_a_white_tile_paints_over_a_picture():
    """A white tile fits over a picture of the black tiles' strokes: the coarse phase sees it too."""
    target = _target()
    below = torch.ones(48, 48, 3)
    below[:, :24] = torch.tensor([0.85, 0.1, 0.1])             # the left half already painted red
    s = FitSettings(iterations=12, profile="spray", min_width_px=2.5, max_width_px=8.0, coarse_share=0.5)
    p, _ = fit_schedule(_strokes(target), target, below, s, render)
    assert final_mse(p, target, below, s) < final_mse(_strokes(target), target, below, s)


def test_vectorize_coarse_share_option_logs_and_is_checked(tmp_path):
    img = (_target().numpy() * 255).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / "t.png")
    job = saypaint.run_pass("motion", saypaint.load_input(tmp_path / "t.png", raster=48))
    out = saypaint.run_pass("vectorize", job, strokes=16, iterations=8, coarse_share=0.5, seed=1)
    text = " ".join(t for _, t in out.provenance.passes[-1].messages)
    assert "in 8 iterations (4 at half resolution)" in text
    with pytest.raises(SaypaintError, match="coarse_share"):
        saypaint.run_pass("vectorize", job, coarse_share=1.5)
