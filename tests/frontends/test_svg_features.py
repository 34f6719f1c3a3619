"""The SVG front end paints what a viewer sees: opacity, gradients, clip paths, viewports, text,
thin shapes, and counts what it cannot paint."""
from pathlib import Path

import numpy as np
import pytest

import saypaint
from saypaint.compiler.frontends.svg.left_out import CAUSES
from saypaint.compiler.palette.films import composite_thin_films
from saypaint.compiler.time.motion import MotionConfig
from saypaint.job.summary import format_summary, job_summary
from saypaint.passes import PassContext

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
HEAD = ('<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
        'width="100" height="100" viewBox="0 0 100 100">')


def load(tmp_path, body, **options):
    p = tmp_path / "t.svg"
    p.write_text(HEAD + body + "</svg>")
    return saypaint.load_input(p, width_m=1.0, **options)       # 1 user unit = 10 mm


def warnings_of(job):
    return [m for rec in job.provenance.passes for level, m in rec.messages if level == "warning"]


def all_points(job):
    return np.concatenate([s.points for s in job.strokes])


def test_group_element_and_fill_opacity_multiply(tmp_path):
    job = load(tmp_path, '<g opacity="0.5"><g style="opacity: 0.5">'
                         '<rect x="10" y="10" width="40" height="40" fill="#ff0000" fill-opacity="0.8"/></g></g>'
                         '<rect x="60" y="10" width="30" height="30" fill="#0000ff"/>')
    red = [s for s in job.strokes if s.color == (1.0, 0.0, 0.0)]
    blue = [s for s in job.strokes if s.color == (0.0, 0.0, 1.0)]
    assert red and blue
    assert all(s.opacity == pytest.approx(0.2, abs=2e-3) for s in red)      # 0.5 × 0.5 × 0.8 (alpha in 1/255)
    assert all(s.opacity == 1.0 for s in blue)                                # the group's opacity stays inside it


def _with_motion(job):
    return job.replace(motion=MotionConfig().motion(None))


def test_a_film_the_cap_cannot_lay_is_painted_in_the_colour_it_shows(tmp_path):
    job = _with_motion(load(tmp_path, '<rect x="0" y="0" width="100" height="100" fill="#0000ff"/>'
                                      '<rect x="20" y="20" width="60" height="60" fill="#ff0000" opacity="0.5"/>'))
    ctx = PassContext("palette")
    out = composite_thin_films(job, ctx)
    blue = [s for s in out.strokes if s.color == (0.0, 0.0, 1.0)]
    mixed = [s for s in out.strokes if s.color != (0.0, 0.0, 1.0)]
    assert blue and mixed
    for s in mixed:
        shown = s.opacity * np.array(s.color) + (1 - s.opacity) * np.array([0.0, 0.0, 1.0])
        assert s.opacity > 0.5
        assert shown == pytest.approx([0.5, 0.0, 0.5], abs=0.06)              # half red over blue, as drawn
    assert any("thinner film than the cap lays" in m and "svg.hatch_width_m" in m for _, m in ctx.messages)
    assert composite_thin_films(out, PassContext("palette")).strokes == out.strokes   # once is enough


def test_a_vertical_linear_gradient_is_painted_in_bands_top_to_bottom(tmp_path):
    job = load(tmp_path, '<defs><linearGradient id="g" x1="0" y1="0" x2="0" y2="1"><stop offset="0" '
                         'stop-color="#000000"/><stop offset="1" stop-color="#ffffff"/></linearGradient></defs>'
                         '<rect x="0" y="0" width="100" height="100" fill="url(#g)"/>')
    ys = np.array([s.points[:, 1].mean() for s in job.strokes])
    grey = np.array([s.color[0] for s in job.strokes])
    assert all(np.allclose(s.points[:, 1], s.points[0, 1]) for s in job.strokes)    # lines along the bands
    assert np.all(np.diff(grey[np.argsort(-ys)]) > 0)                                # darker at the top
    assert grey == pytest.approx(1 - ys, abs=0.01)                                   # t = 1 − y on a 1 m canvas


def test_a_horizontal_user_space_gradient_through_an_href_chain_runs_its_lines_across(tmp_path):
    job = load(tmp_path, '<defs><linearGradient id="stops"><stop offset="0" stop-color="#ff0000"/>'
                         '<stop offset="1" stop-color="#0000ff"/></linearGradient>'
                         '<linearGradient id="g" xlink:href="#stops" gradientUnits="userSpaceOnUse" x1="20" y1="0" '
                         'x2="80" y2="0"/></defs><rect x="0" y="0" width="100" height="100" fill="url(#g)"/>')
    xs = np.array([s.points[:, 0].mean() for s in job.strokes])
    red = np.array([s.color[0] for s in job.strokes])
    assert all(np.allclose(s.points[:, 0], s.points[0, 0], atol=1e-9) for s in job.strokes)
    assert red == pytest.approx(np.clip((0.8 - xs) / 0.6, 0, 1), abs=0.01)          # padded beyond its ends


def test_a_radial_gradient_is_painted_as_rings_round_its_centre(tmp_path):
    job = load(tmp_path, '<defs><radialGradient id="r"><stop offset="0" stop-color="#ffffff"/>'
                         '<stop offset="1" stop-color="#000000"/></radialGradient></defs>'
                         '<circle cx="50" cy="50" r="40" fill="url(#r)"/>')
    for s in job.strokes:
        radius = np.linalg.norm(s.points - [0.5, 0.5], axis=1)
        assert radius.std() < 2e-3
        assert s.color[0] == pytest.approx(1 - radius.mean() / 0.4, abs=0.02)
    assert len(job.strokes) > 20


def test_clip_paths_clip_in_the_user_space_of_the_element_that_names_them(tmp_path):
    job = load(tmp_path, '<defs><clipPath id="c"><rect x="0" y="0" width="30" height="30"/></clipPath></defs>'
                         '<circle cx="80" cy="80" r="10" fill="#00ff00" clip-path="url(#c)"/>'
                         '<g transform="translate(50,0)" clip-path="url(#c)">'
                         '<rect x="0" y="0" width="50" height="50" fill="#ff0000"/></g>')
    assert not [s for s in job.strokes if s.color == (0.0, 1.0, 0.0)]              # wholly outside its clip
    red = np.concatenate([s.points for s in job.strokes if s.color == (1.0, 0.0, 0.0)])
    assert red[:, 0].min() >= 0.5 - 1e-9 and red[:, 0].max() <= 0.8 + 1e-9        # the clip moved with the group
    assert red[:, 1].min() >= 0.7 - 1e-9


def test_a_symbol_placed_by_use_fills_the_use_box(tmp_path):
    job = load(tmp_path, '<defs><symbol id="s" viewBox="0 0 10 10"><rect x="0" y="0" width="10" height="10" '
                         'fill="#000000"/></symbol></defs><use xlink:href="#s" x="20" y="30" width="50" height="50"/>')
    pts = all_points(job)
    # x 20 … 70 and y 30 … 80 user units, hatch lines inset by half their 10 mm width
    assert pts[:, 0].min() == pytest.approx(0.205, abs=1e-6) and pts[:, 0].max() == pytest.approx(0.695, abs=1e-6)
    assert pts[:, 1].max() == pytest.approx(0.7, abs=0.006) and pts[:, 1].min() == pytest.approx(0.2, abs=0.006)


def test_a_nested_svg_maps_its_view_box_and_clips_to_its_viewport(tmp_path):
    job = load(tmp_path, '<svg x="10" y="10" width="40" height="40" viewBox="0 0 10 10">'
                         '<line x1="-20" y1="5" x2="30" y2="5" stroke="#000000" stroke-width="1"/></svg>')
    pts = all_points(job)
    assert pts[:, 0].min() >= 0.1 - 0.021 and pts[:, 0].max() <= 0.5 + 0.021        # the viewport, ± half a line
    assert pts[:, 1] == pytest.approx(0.7)
    assert job.strokes[0].widths[0] == pytest.approx(0.04)                          # 1 unit × 4 × 10 mm


def test_text_is_lettered_at_its_size_anchor_and_lines(tmp_path):
    job = load(tmp_path, '<text x="50" y="40" font-size="20" text-anchor="middle" fill="#000000">HI'
                         '<tspan x="50" y="70">LO</tspan></text>')
    pts = all_points(job)
    top = pts[pts[:, 1] > 0.45]
    bottom = pts[pts[:, 1] < 0.45]
    assert len(job.strokes) >= 6 and len(top) and len(bottom)
    assert top[:, 1].max() - top[:, 1].min() == pytest.approx(0.14, rel=0.1)       # capitals 0.7 em high
    assert top[:, 1].min() == pytest.approx(0.6, abs=0.005)                          # on the base line
    assert (top[:, 0].min() + top[:, 0].max()) / 2 == pytest.approx(0.5, abs=0.02)  # centred on x
    assert bottom[:, 1].min() == pytest.approx(0.3, abs=0.005)
    assert job.provenance.inputs[0].left_out == {"text outline": 2}


def test_text_follows_its_transform(tmp_path):
    job = load(tmp_path, '<text x="50" y="50" font-size="20" transform="rotate(-90 50 50)">LONG</text>')
    pts = all_points(job)
    extent = pts.max(axis=0) - pts.min(axis=0)
    assert extent[1] > 3 * extent[0]                                  # the line reads upwards
    assert pts[:, 0].max() == pytest.approx(0.5, abs=0.005)           # its base line on x = 50
    assert 0.5 < pts[:, 1].min() < 0.53                              # from the anchor, past the L's side bearing


def test_text_too_small_for_the_cap_is_counted_and_named(tmp_path):
    job = load(tmp_path, '<text x="10" y="50" font-size="1">tiny</text>'
                         '<line x1="0" y1="90" x2="100" y2="90" stroke="#000000" stroke-width="1"/>')
    assert job.provenance.inputs[0].left_out == {"small text": 1}
    (warning,) = warnings_of(job)
    assert "small text: 1" in warning and "'tiny'" in warning and "--set svg.width_m" in warning


def _block_font(path: Path) -> Path:
    from fontTools.fontBuilder import FontBuilder
    from fontTools.pens.ttGlyphPen import TTGlyphPen

    def rect(x0, y0, x1, y1):
        pen = TTGlyphPen(None)
        pen.moveTo((x0, y0))
        pen.lineTo((x0, y1))
        pen.lineTo((x1, y1))
        pen.lineTo((x1, y0))
        pen.closePath()
        return pen.glyph()

    fb = FontBuilder(1000, isTTF=True)
    fb.setupGlyphOrder([".notdef", "I"])
    fb.setupCharacterMap({ord("I"): "I"})
    fb.setupGlyf({".notdef": TTGlyphPen(None).glyph(), "I": rect(100, 0, 700, 700)})
    fb.setupHorizontalMetrics({".notdef": (500, 0), "I": (800, 100)})
    fb.setupHorizontalHeader(ascent=800, descent=-200)
    fb.setupNameTable({"familyName": "Block", "styleName": "Regular"})
    fb.setupOS2()
    fb.setupPost()
    fb.save(str(path))
    return path


def test_text_as_the_fonts_outlines(tmp_path):
    font = _block_font(tmp_path / "block.ttf")
    job = load(tmp_path, '<text x="10" y="60" font-size="50" fill="#000000">IQ</text>', text="outline",
               font_file=str(font))
    pts = all_points(job)
    # the glyph's box: x 10 + 0.1·50 … 10 + 0.7·50 user units, y 60 − 0.7·50 … 60, inset by half a hatch line
    assert pts[:, 0].min() == pytest.approx(0.15 + 0.005, abs=1e-3) and pts[:, 0].max() < 0.45
    assert 0.4 < pts[:, 1].min() and pts[:, 1].max() < 0.75
    assert all(s.kind == "polyline" and np.allclose(s.points[:, 1], s.points[0, 1]) for s in job.strokes)
    assert job.provenance.inputs[0].left_out == {"missing glyph": 1}
    auto = load(tmp_path, '<text x="10" y="60" font-size="50" fill="#000000">I</text>', font_file=str(font))
    assert len(auto.strokes) == len(job.strokes)               # wide enough to hatch: auto takes the outline
    with pytest.raises(saypaint.SaypaintError, match="needs a font"):
        load(tmp_path, '<text x="10" y="60">I</text>', text="outline")


def test_a_fill_thinner_than_a_hatch_line_is_painted_along_its_centre(tmp_path):
    job = load(tmp_path, '<rect x="10" y="50" width="80" height="0.8" fill="#000000"/>')
    (s,) = job.strokes
    assert s.points[:, 1] == pytest.approx(0.496, abs=0.003)                # within half the narrowest line
    assert s.points[:, 0].min() < 0.13 and s.points[:, 0].max() > 0.87
    assert s.widths[0] == pytest.approx(0.008, rel=0.05)                  # its own width, above the narrowest
    assert job.provenance.inputs[0].left_out == {"thin fill": 1}


@pytest.mark.parametrize("body, cause, named", [
    ('<image id="photo" x="0" y="0" width="10" height="10" href="data:image/png;base64,AAAA"/>', "image",
     'id="photo"'),
    ('<use xlink:href="other.svg#part"/>', "external reference", "other.svg#part"),
    ('<foreignObject id="html" width="10" height="10"/>', "foreign object", 'id="html"'),
    ('<defs><pattern id="p" width="4" height="4"/></defs><rect id="r" width="9" height="9" fill="url(#p)"/>',
     "pattern", 'id="r"'),
    ('<rect id="blur" x="10" y="10" width="30" height="30" fill="#000000" filter="url(#f)"/>', "filter",
     'id="blur"'),
    ('<defs><mask id="m"><rect x="0" y="0" width="20" height="20" fill="#ffffff"/></mask></defs>'
     '<rect id="masked" x="0" y="0" width="50" height="50" fill="#000000" mask="url(#m)"/>', "mask", 'id="masked"'),
    ('<use id="u" xlink:href="#u"/>', "reference loop", "#u"),
])
def test_what_cannot_be_painted_as_drawn_is_counted_by_cause_and_named(tmp_path, body, cause, named):
    job = load(tmp_path, body + '<line x1="0" y1="90" x2="100" y2="90" stroke="#000000" stroke-width="1"/>')
    assert job.provenance.inputs[0].left_out.get(cause) == 1
    lines = [w for w in warnings_of(job) if w.startswith(f"{cause}: 1 ")]
    assert len(lines) == 1 and named in lines[0] and lines[0].endswith("; " + CAUSES[cause][1])
    summary = job_summary(job)
    assert summary["inputs"][0]["left_out"][cause] == 1
    assert f"{cause} 1" in next(ln for ln in format_summary(summary).splitlines() if ln.startswith("left out"))


def test_a_masked_shape_is_clipped_by_the_mask_shapes(tmp_path):
    job = load(tmp_path, '<defs><mask id="m"><rect x="0" y="0" width="20" height="20" fill="#ffffff"/></mask></defs>'
                         '<rect x="0" y="0" width="50" height="50" fill="#000000" mask="url(#m)"/>')
    pts = all_points(job)
    assert pts[:, 0].max() <= 0.2 + 1e-9 and pts[:, 1].min() >= 0.8 - 1e-9


def test_entity_declarations_are_refused_and_an_external_dtd_is_not_fetched(cli, tmp_path):
    bomb = tmp_path / "bomb.svg"
    bomb.write_text('<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>'
                    + HEAD + '<text x="1" y="10">&b;</text></svg>')
    r = cli("compile", bomb, "-o", tmp_path / "job.mcap", "--stop-after", "svg")
    assert r.exit_code == 2 and "declares XML entities" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "job.mcap").exists()
    dtd = tmp_path / "dtd.svg"
    dtd.write_text('<?xml version="1.0"?><!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" '
                   '"http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd">' + HEAD +
                   '<line x1="0" y1="5" x2="90" y2="5" stroke="#000000"/></svg>')
    assert len(saypaint.load_input(dtd).strokes) == 1


def test_a_matplotlib_title_is_painted_as_single_strokes(tmp_path):
    job = saypaint.load_input(EXAMPLES / "svg" / "matplotlib_paths.svg")      # 40 pt title, text as glyph paths
    h = job.canvas.height_m
    title = [s for s in job.strokes if s.points[:, 1].min() > h - 0.05 and s.color == (0.0, 0.0, 0.0)]
    assert len(title) >= 4                                                    # S, i (and its dot), n, e
    assert all(s.kind == "polyline" for s in title)                           # centre lines, not hatches
    pts = np.concatenate([s.points for s in title])
    assert 0.07 < pts[:, 0].max() - pts[:, 0].min() < 0.15                    # "Sine" at 40 pt is ~10 cm wide
    blue = [s for s in job.strokes if s.opacity < 0.5]
    assert blue and all(s.opacity == pytest.approx(0.4, abs=0.01) for s in blue)   # fill_between alpha=0.4


@pytest.mark.parametrize("name, causes", [
    ("everyday", {"text outline"}),
    ("inkscape", {"text outline", "off canvas", "mask", "image"}),
    ("illustrator", {"text outline"}),
    ("matplotlib_text", {"text outline", "small text", "thin line"}),
])
def test_the_corpus_reads_with_its_causes_named(name, causes):
    job = saypaint.load_input(EXAMPLES / "svg" / f"{name}.svg")
    assert set(job.provenance.inputs[0].left_out) >= causes
    assert len(warnings_of(job)) == len(job.provenance.inputs[0].left_out)


def test_the_girl_is_read_as_before(update_golden):
    """examples/girl_on_grass.svg's strokes against the golden file (``pytest --update-golden`` rewrites it)."""
    import json
    golden = Path(__file__).parent / "golden" / "girl_on_grass_strokes.json"
    job = saypaint.load_input(EXAMPLES / "girl_on_grass.svg")
    rows = [{"kind": s.kind, "color": list(s.color), "opacity": s.opacity, "points": s.points.tolist(),
             "widths": s.widths.tolist()} for s in job.strokes]
    if update_golden:
        golden.write_text(json.dumps(rows, indent=0) + "\n")
    expected = json.loads(golden.read_text())
    assert len(rows) == len(expected)
    for got, want in zip(rows, expected):
        assert (got["kind"], got["color"], got["opacity"]) == (want["kind"], want["color"], want["opacity"])
        assert np.allclose(got["points"], want["points"], rtol=0, atol=1e-12)    # metres: a picometre
        assert np.allclose(got["widths"], want["widths"], rtol=0, atol=1e-12)
    assert job.provenance.inputs[0].left_out == {"thin line": 1}          # the ball's 4.5 mm outline, widened


def test_the_root_opacity_counts_once(tmp_path):
    p = tmp_path / "root.svg"
    p.write_text(HEAD.replace('viewBox="0 0 100 100"', 'viewBox="0 0 100 100" opacity="0.5"')
                 + '<g opacity="0.5"><rect x="10" y="10" width="40" height="40" fill="#ff0000"/></g></svg>')
    job = saypaint.load_input(p, width_m=1.0)
    assert job.strokes and all(s.opacity == pytest.approx(0.25) for s in job.strokes)
