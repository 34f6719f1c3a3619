import itertools
import json

import numpy as np
import pytest
import torch

import saypaint
from saypaint.compiler.fit.initial import random_strokes
from saypaint.compiler.fit.raster import FitSettings, final_mse, fit_strokes
from saypaint.compiler.palette import colours as pm
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job, Stroke
from saypaint.palettes import load_palette


def test_shipped_palettes():
    p = load_palette("default-24")
    assert len(p.paints) == 24
    rgb = p.rgb_array()
    assert any(np.allclose(c, 1) for c in rgb) and any(np.all(c < 0.1) for c in rgb)  # white and black
    assert len({x.name for x in p.paints}) == 24
    assert len(load_palette("catalogue-200").paints) == 200


def test_gpl_and_json_files(tmp_path):
    gpl = tmp_path / "cans.gpl"
    gpl.write_text("GIMP Palette\nName: mine\n# a comment\n255 0 0\tred\n0 0 255 blue\n")
    p = load_palette(str(gpl))
    assert p.name == "mine" and [x.name for x in p.paints] == ["red", "blue"]
    assert p.paints[1].rgb == (0.0, 0.0, 1.0)
    js = tmp_path / "cans.json"
    js.write_text(json.dumps({"name": "j", "paints": [{"name": "w", "color": "#ffffff"},
                                                      {"name": "g", "color": [0, 128, 0]}]}))
    p = load_palette(str(js))
    assert p.paints[0].rgb == (1.0, 1.0, 1.0) and p.paints[1].rgb == (0.0, 128 / 255, 0.0)


@pytest.mark.parametrize("name, text, words", [
    ("a.gpl", "not a palette\n", "GIMP Palette"),
    ("b.gpl", "GIMP Palette\n300 0 0 hot\n", "0–255"),
    ("c.gpl", "GIMP Palette\n1 2\n", "R G B name"),
    ("d.gpl", "GIMP Palette\n1 2 3 x\n4 5 6 x\n", "repeats the name(s) x"),
    ("e.json", '{"paints": [{"name": "x", "color": "#12345"}]}', "#rrggbb"),
    ("f.json", '{"paints": [', "not valid JSON"),
    ("g.gpl", "GIMP Palette\n" + "".join(f"{i} {i} {i} c{i}\n" for i in range(25)), "more than the 24 allowed"),
    ("h.gpl", "GIMP Palette\n", "no colours"),
])
def test_palette_file_errors(tmp_path, name, text, words):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(SaypaintError, match=words.replace("(", r"\(").replace(")", r"\)")):
        load_palette(str(f))


def test_unknown_and_missing_palettes(tmp_path):
    with pytest.raises(SaypaintError, match="unknown palette"):
        load_palette("sunset-12")
    with pytest.raises(SaypaintError, match="not found"):
        load_palette(str(tmp_path / "nope.gpl"))


def _job(n=30, seed=0):
    rng = np.random.default_rng(seed)
    strokes = tuple(Stroke(points=np.cumsum(rng.uniform(0.05, 0.1, (4, 2)), 0) * 0.5 + rng.uniform(0, 0.5, 2),
                           widths=np.full(4, 0.03), color=tuple(rng.uniform(0, 1, 3))) for _ in range(n))
    return Job(canvas=Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64), strokes=strokes)


def test_fixed_mode_assigns_every_stroke_its_nearest_can():
    job = _job()
    out = saypaint.run_pass("palette", job)
    cans = load_palette("default-24")
    assert out.palette == cans
    rgb = cans.rgb_array()
    for before, s in zip(job.strokes, out.strokes):
        assert 0 <= s.paint < 24 and s.color == tuple(rgb[s.paint])
        d = pm.delta_e(pm.lab(np.array([before.color])), pm.lab(rgb))[0]
        assert d[s.paint] == pytest.approx(d.min())
    assert "ΔE2000" in out.provenance.passes[-1].messages[0][1]
    # A second run keeps the assignment (strokes already carry this palette's cans).
    again = saypaint.run_pass("palette", out)
    assert [s.paint for s in again.strokes] == [s.paint for s in out.strokes]


@pytest.mark.parametrize("solver", ["milp", "lp"])
def test_select_equals_brute_force_on_small_instances(solver):
    rng = np.random.default_rng(7)
    for _ in range(6):
        n, m, k = rng.integers(5, 15), rng.integers(4, 9), rng.integers(1, 4)
        cost = rng.uniform(0, 20, (n, m)) * rng.uniform(0.1, 5, (n, 1))
        best = min(cost[:, list(c)].min(1).sum() for c in itertools.combinations(range(m), k))
        sel = pm.select(cost, k, solver=solver)
        assert sel.objective == pytest.approx(best)
        assert sel.bound <= sel.objective + 1e-9 and len(sel.chosen) <= k
        assert np.allclose(cost[np.arange(n), sel.chosen[sel.assignment]], cost[:, sel.chosen].min(1))


def test_select_on_clusters_stays_near_its_bound():
    rng = np.random.default_rng(1)
    colors = rng.uniform(0, 1, (400, 3))
    cat = load_palette("catalogue-200").rgb_array()
    cost = pm.delta_e(pm.lab(colors), pm.lab(cat)) * rng.uniform(1, 10, (400, 1))
    sel = pm.select(cost, 12, points=pm.lab(colors), rng=np.random.default_rng(0), max_exact=64)
    assert "clusters" in sel.method
    assert (sel.objective - sel.bound) / sel.objective < 0.05


def test_select_mode_weighs_strokes_by_visible_area():
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    line = np.array([[0.1, 0.5], [0.4, 0.5], [0.6, 0.5], [0.9, 0.5]])
    hidden = Stroke(points=line, widths=np.full(4, 0.1), color=(0.9, 0.1, 0.1))        # big, red, painted first
    top = Stroke(points=line, widths=np.full(4, 0.2), color=(0.1, 0.1, 0.9))           # covers it entirely
    tiny = Stroke(points=line * [1, 0.2] + [0, 0.05], widths=np.full(4, 0.01), color=(0.1, 0.8, 0.1))
    job = Job(canvas=c, strokes=(hidden, top, tiny))
    out = saypaint.run_pass("palette", job, mode="select", cans=1)
    assert len(out.palette.paints) == 1
    chosen = out.palette.paints[0].rgb
    assert chosen[2] > chosen[0] and chosen[2] > chosen[1]  # blue: the only colour anyone sees much of
    assert "lower bound" in out.provenance.passes[-1].messages[0][1]


def test_design_mode_stays_in_gamut_and_improves():
    job = _job(60, seed=3)
    out = saypaint.run_pass("palette", job, mode="design", cans=5)
    assert 1 <= len(out.palette.paints) <= 5
    rgb = out.palette.rgb_array()
    assert np.all(rgb >= 0) and np.all(rgb <= 1)
    msg = out.provenance.passes[-1].messages[0][1]
    start, end = [float(x) for x in msg.split("ΔE2000 ")[1].split(" in ")[0].split(" → ")]
    assert end <= start + 1e-9
    for s in out.strokes:
        assert s.color == tuple(rgb[s.paint])


def test_qp_centre_update_respects_the_gamut_box():
    target = pm.lab(np.array([[1.0, 0.0, 0.0], [1.0, 0.05, 0.0]]))
    target[:, 0] += 30  # lighter than any in-gamut red: the unconstrained optimum leaves the box
    c = pm.qp_centres(np.array([[0.8, 0.1, 0.1]]), target, np.ones(2), np.zeros(2, dtype=int))
    assert np.all(c >= -1e-9) and np.all(c <= 1 + 1e-9)
    assert c[0, 0] == pytest.approx(1.0, abs=1e-3)


def test_constrained_fit_beats_snapping_on_a_small_case():
    torch.manual_seed(0)
    tgt = torch.zeros(32, 32, 3)
    tgt[..., 0] = torch.linspace(0, 1, 32)[None, :]
    tgt[..., 2] = torch.linspace(0, 1, 32)[:, None]
    cans = load_palette("default-24").rgb_array()
    bg = torch.ones(3)

    def run(palette):
        p = random_strokes(40, 32, 32, 1, 0.1, 4.0, torch.Generator().manual_seed(0))
        s = FitSettings(iterations=60, min_width_px=2, max_width_px=8, profile="spray", palette=palette)
        fit_strokes(p, tgt, bg, s)
        return p, s

    free, s = run(None)
    idx = pm.assign(pm.delta_e(pm.lab(free.colors.double().numpy()), pm.lab(cans)))
    free.colors = torch.tensor(cans[idx], dtype=torch.float32)
    snapped = final_mse(free, tgt, bg, s)
    tied, s2 = run(tuple(map(tuple, cans)))
    assert all(tuple(c) in {tuple(x) for x in torch.tensor(cans, dtype=torch.float32).tolist()}
               for c in tied.colors.tolist())
    assert final_mse(tied, tgt, bg, s2) < snapped


def test_vectorize_is_palette_constrained_by_default(tmp_path):
    from PIL import Image
    img = np.zeros((32, 32, 3), dtype=np.uint8)
    img[:, :16] = [200, 40, 40]
    img[:, 16:] = [40, 90, 200]
    Image.fromarray(img).save(tmp_path / "two.png")
    job = saypaint.run_pass("motion", saypaint.load_input(tmp_path / "two.png", raster=32))
    out = saypaint.run_pass("vectorize", job, strokes=12, iterations=10)
    assert out.palette == load_palette("default-24") and "paints" in out.facets()
    rgb = out.palette.rgb_array()
    assert all(s.color == tuple(rgb[s.paint]) for s in out.strokes)
    free = saypaint.run_pass("vectorize", job, strokes=12, iterations=10, palette="free")
    assert free.palette is None and all(s.paint is None for s in free.strokes)
    g = saypaint.run_pass("vectorize", job, method="gaussian", regions=4, iterations=3, fit_resolution=32)
    assert all(s.color == tuple(rgb[s.paint]) for s in g.strokes)


def test_compile_palette_option(cli, tmp_path, examples):
    cans = tmp_path / "three.gpl"
    cans.write_text("GIMP Palette\n0 0 0 black\n255 0 0 red\n0 160 0 green\n")
    out = tmp_path / "j.mcap"
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--palette", cans, "-q", "--backend", "none")
    assert r.exit_code == 0, r.stderr
    job = saypaint.read_job(out)
    assert [p.name for p in job.palette.paints] == ["black", "red", "green"]
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--palette", tmp_path / "none.gpl")
    assert r.exit_code == 2 and "palette file not found" in r.stderr
