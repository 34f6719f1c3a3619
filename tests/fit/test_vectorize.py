import numpy as np
import pytest
import torch
from PIL import Image

import saypaint
from saypaint.compiler.fit.initial import image_strokes, structure_direction
from saypaint.compiler.render import diffvg as diffvg_adapter
from saypaint.compiler.render.strokes import render_strokes
from saypaint.errors import SaypaintError
from saypaint.job import jobjson


@pytest.fixture
def blobs(tmp_path):
    img = np.full((64, 64, 3), 255, dtype=np.uint8)
    img[8:28, 8:40] = [220, 30, 30]
    img[38:58, 24:56] = [30, 60, 200]
    p = tmp_path / "blobs.png"
    Image.fromarray(img).save(p)
    return p


def _mse(job):
    img = render_strokes(job.strokes, job.canvas, profile="spray")
    return float(np.mean((img - job.target / 255.0) ** 2))


def test_vectorize_fits_the_target(blobs):
    job = saypaint.run_pass("motion", saypaint.load_input(blobs, raster=64))
    white = float(np.mean((1.0 - job.target / 255.0) ** 2))
    out = saypaint.run_pass("vectorize", job, strokes=48, iterations=60, seed=1)
    assert len(out.strokes) == 48
    assert _mse(out) < 0.2 * white
    rec = out.provenance.passes[-1]
    assert rec.name == "vectorize" and any("MSE" in text for _, text in rec.messages)
    for s in out.strokes:
        assert s.kind == "bezier" and (len(s.points) - 1) % 3 == 0
        assert np.all(s.points >= 0) and np.all(s.points[:, 0] <= 1.0) and np.all(s.points[:, 1] <= 1.0)
        assert 0.008 - 1e-9 <= s.widths.min() and s.widths.max() <= 0.04 + 1e-9
    # Same seed, same strokes, bit for bit; another seed differs.
    again = saypaint.run_pass("vectorize", job, strokes=48, iterations=60, seed=1)
    assert jobjson.dumps(again, timings=False) == jobjson.dumps(out, timings=False)
    other = saypaint.run_pass("vectorize", job, strokes=48, iterations=60, seed=2)
    assert jobjson.dumps(other, timings=False) != jobjson.dumps(out, timings=False)


def test_random_init_and_brush_profile_also_fit(blobs):
    job = saypaint.run_pass("motion", saypaint.load_input(blobs, raster=64))
    white = float(np.mean((1.0 - job.target / 255.0) ** 2))
    out = saypaint.run_pass("vectorize", job, strokes=64, iterations=80, init="random", profile="brush",
                            width_per_point=True, edge_weight=0.5)
    assert _mse(out) < 0.5 * white
    assert any(len(set(s.widths.round(6))) > 1 for s in out.strokes)  # per-point widths were fitted


def test_image_init_places_strokes_where_the_error_is():
    target = torch.ones(64, 64, 3)
    target[20:40, 30:50] = torch.tensor([0.0, 0.0, 0.0])
    gen = torch.Generator().manual_seed(0)
    p = image_strokes(target, torch.ones(3), 40, 1, 3.0, 8.0, gen, "brush")
    centres = p.points.mean(1)
    inside = ((centres[:, 0] > 26) & (centres[:, 0] < 54) & (centres[:, 1] > 16) & (centres[:, 1] < 44)).float()
    assert inside.mean() > 0.9
    # The first round (a quarter) lands on the square and takes its colour; later rounds may paint
    # background colour over the first round's overshoot, which is where the error then is.
    assert torch.all(p.colors[:10] < 0.5) and torch.all(inside[:10] == 1)


def test_structure_direction_follows_edges():
    target = torch.ones(32, 32, 3)
    target[:, 16:] = 0.0  # a vertical edge: strokes should run vertically along it
    d = structure_direction(target)
    assert abs(d[16, 16, 1].item()) > 0.99


def test_vectorize_needs_a_target(simple_svg):
    job = saypaint.run_pass("motion", saypaint.load_input(simple_svg))
    with pytest.raises(SaypaintError, match="needs target.*'image'"):
        saypaint.run_pass("vectorize", job)


def test_bad_options(blobs):
    job = saypaint.run_pass("motion", saypaint.load_input(blobs, raster=32))
    with pytest.raises(SaypaintError, match="max_width_m"):
        saypaint.run_pass("vectorize", job, min_width_m=0.1, max_width_m=0.05)
    with pytest.raises(SaypaintError, match="strokes"):
        saypaint.run_pass("vectorize", job, strokes=0)


@pytest.mark.skipif(diffvg_adapter.available(), reason="pydiffvg is installed")
def test_diffvg_renderer_without_pydiffvg_is_a_clear_error(blobs):
    job = saypaint.run_pass("motion", saypaint.load_input(blobs, raster=32))
    with pytest.raises(SaypaintError, match="pydiffvg"):
        saypaint.run_pass("vectorize", job, renderer="diffvg", profile="brush")


@pytest.mark.skipif(not diffvg_adapter.available(), reason="pydiffvg is not installed")
def test_diffvg_adapter_matches_our_brush_renderer():
    from saypaint.compiler.render.strokes import render
    pts = torch.tensor([[[4.0, 16.0], [12.0, 16.0], [20.0, 16.0], [28.0, 16.0]]])
    args = (pts, torch.full((1, 4), 6.0), torch.tensor([[0.0, 0.0, 0.0]]), torch.tensor([1.0]), torch.tensor([1]),
            32, 32, (1.0, 1.0, 1.0))
    ours = render(*args)
    theirs = diffvg_adapter.render_diffvg(*args)
    assert torch.mean(torch.abs(ours - theirs)) < 0.02


def test_compile_a_picture(cli, tmp_path, blobs):
    out = tmp_path / "pic.mcap"
    r = cli("compile", blobs, "-o", out, "--set", "image.raster=48", "--set", "vectorize.strokes=24",
            "--set", "vectorize.iterations=10", "-q")
    assert r.exit_code == 0, r.stderr
    jf = saypaint.read_job_file(out)
    assert len(jf.job.strokes) == 24 and "/saypaint/target" in jf.topics and "/saypaint/preview" in jf.topics


def test_a_spray_fit_without_the_robot_s_bounds_still_learns_opacity():
    """The picture start gives every stroke opacity 1, where the spray alpha 1 − (1 − a)^ĝ has no
    gradient in a: the fit keeps opacities under SPRAY_MOST_OPACITY, so they move."""
    from saypaint.compiler.fit.initial import default_length_px
    from saypaint.compiler.fit.raster import SPRAY_MOST_OPACITY, FitSettings, fit_strokes
    gen = torch.Generator().manual_seed(0)
    target = torch.rand(32, 32, 3, generator=gen)
    background = torch.ones(3)
    params = image_strokes(target, background, 12, 2, 3.0, default_length_px(32, 32), gen, "spray")
    assert bool((params.opacity == 1).all())
    fit_strokes(params, target, background, FitSettings(iterations=6, profile="spray"))
    assert float(params.opacity.max()) <= SPRAY_MOST_OPACITY + 1e-6
    assert int((params.opacity < SPRAY_MOST_OPACITY - 1e-3).sum()) >= 2           # learnt, not only clamped
