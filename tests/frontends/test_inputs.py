import numpy as np
import pytest
from PIL import Image

import saypaint
from saypaint.compiler.frontends.svg.painting import hatch_spans
from saypaint.errors import SaypaintError


def _svg(tmp_path, body, size='width="100" height="50" viewBox="0 0 100 50"'):
    p = tmp_path / "t.svg"
    p.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {size}>{body}</svg>')
    return p


def test_svg_line_scaled_to_canvas_keeping_aspect(tmp_path):
    p = _svg(tmp_path, '<line x1="0" y1="0" x2="100" y2="50" stroke="#00ff00" stroke-width="5"/>')
    job = saypaint.load_input(p, width_m=2.0)
    assert job.canvas.width_m == 2.0 and job.canvas.height_m == pytest.approx(1.0)
    assert job.canvas.raster_height == 128
    (s,) = job.strokes
    # SVG (0,0) is the top-left: canvas (0, height); y flips.
    assert np.allclose(s.points[0], [0.0, 1.0]) and np.allclose(s.points[-1], [2.0, 0.0])
    assert np.allclose(s.widths, 0.1)  # 5 user units × 0.02 m per unit
    assert s.color == (0.0, 1.0, 0.0) and s.kind == "bezier"


def test_svg_curves_arcs_polylines_and_styles(tmp_path):
    body = ('<g stroke="red" stroke-width="2" fill="none" transform="translate(10 0)">'
            '<path d="M0 10 Q 20 30 40 10 C 50 0 60 0 70 10"/>'
            '<polyline points="0,40 10,45 20,40" stroke="rgb(0,0,255)" stroke-opacity="0.5"/>'
            '</g><path d="M 60 25 A 10 10 0 0 1 80 25" stroke="black" stroke-width="1" fill="none"/>')
    job = saypaint.load_input(_svg(tmp_path, body), width_m=1.0)
    quad, poly, arc = job.strokes
    assert len(quad.points) == 7  # quadratic + cubic → two cubic segments
    # The quadratic's apex (t=0.5) sits at SVG (30, 20) after the group's translation.
    mid = 0.125 * quad.points[0] + 0.375 * quad.points[1] + 0.375 * quad.points[2] + 0.125 * quad.points[3]
    assert np.allclose(mid, [0.30, 0.5 - 0.20])
    assert poly.color == (0.0, 0.0, 1.0) and poly.opacity == pytest.approx(128 / 255)
    assert len(poly.points) == 7  # two straight segments as exact cubics
    # The half-circle arc of radius 10 units: its top point is 10 units above the chord.
    top = arc.sample(64)[:, 1].max()
    assert top == pytest.approx(0.5 - 0.15, abs=2e-3)
    assert arc.color == (0.0, 0.0, 0.0)


def test_svg_fill_becomes_hatch_inside_the_shape(tmp_path):
    job = saypaint.load_input(_svg(tmp_path, '<rect x="20" y="10" width="60" height="30" fill="#123456"/>'),
                              width_m=1.0, hatch_width_m=0.02, hatch_overlap=0.5)
    assert len(job.strokes) == 30  # 0.3 m tall / 0.01 m spacing
    for s in job.strokes:
        assert s.kind == "polyline" and s.color == pytest.approx((0x12 / 255, 0x34 / 255, 0x56 / 255))
        assert s.points[0, 0] == pytest.approx(0.21) and s.points[1, 0] == pytest.approx(0.79)
        assert 0.1 < s.points[0, 1] < 0.4
    ignored = _svg(tmp_path, '<rect x="20" y="10" width="60" height="30" fill="#123456"/>')
    with pytest.raises(SaypaintError, match="no drawable paths"):
        saypaint.load_input(ignored, fill="ignore")


def test_hatch_spans_even_odd_with_a_hole():
    outer = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    hole = np.array([[4, 4], [6, 4], [6, 6], [4, 6]], dtype=float)
    spans = hatch_spans([outer, hole], spacing=1.0, inset=0.0)
    middle = [s for s in spans if s[0] == pytest.approx(4.5)]
    assert [(a, b) for _, a, b in middle] == [(0.0, 4.0), (6.0, 10.0)]


@pytest.mark.parametrize("body, words", [
    ('<rect x="0" y="0" width="10" height="10" fill="none"/>', "no drawable paths"),
    ('<path d="M0 0 L 10 10" stroke="none"/>', "no drawable paths"),
])
def test_svg_without_drawable_paths(tmp_path, body, words):
    with pytest.raises(SaypaintError, match=words):
        saypaint.load_input(_svg(tmp_path, body))


def test_image_becomes_target_at_raster_resolution(tmp_path):
    img = np.zeros((40, 80, 4), dtype=np.uint8)
    img[:, :40] = [255, 0, 0, 255]  # left half opaque red, right half transparent
    p = tmp_path / "pic.png"
    Image.fromarray(img, "RGBA").save(p)
    job = saypaint.load_input(p, raster=64, background="#0000ff")
    assert job.target.shape == (32, 64, 3) and job.canvas.height_m == pytest.approx(0.3)  # 0.6 m wide, 2:1
    assert tuple(job.target[16, 5]) == (255, 0, 0)
    assert tuple(job.target[16, 60]) == (0, 0, 255)  # transparency flattened onto the background
    assert job.canvas.background == (0.0, 0.0, 1.0)


def test_prompt_file(tmp_path, examples):
    job = saypaint.load_input(examples / "prompt.txt")
    assert job.prompt == "A small girl on the grass play"
    assert job.canvas.raster_width == 224 and job.canvas.height_m == job.canvas.width_m
    p = tmp_path / "p.txt"
    p.write_bytes(b"  two\n  lines \n")
    assert saypaint.load_input(p).prompt == "two lines"
