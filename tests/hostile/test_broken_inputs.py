"""Broken and hostile inputs: decoded correctly or refused with one line, exit 2, no output left,
and every allocation that size drives bounded up front."""
import io
import json
import os
import signal
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest
from conftest import EXAMPLES
from PIL import Image

import saypaint
from saypaint.job.mcapio import read_job_file

SVG = '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100" width="100" height="100">{}</svg>'
LINE = '<line x1="10" y1="50" x2="90" y2="50" stroke="#ff0000" stroke-width="4"/>'


def one_line_error(r, *words):
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("[")]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def compile_svg(cli, tmp_path, body, *options, raw=None):
    src = tmp_path / "in.svg"
    src.write_text(raw if raw is not None else SVG.format(body))
    out = tmp_path / "out" / "job.mcap"
    out.parent.mkdir(exist_ok=True)
    r = cli("compile", src, "-o", out, "--stop-after", "svg", *options)
    return r, out


@pytest.mark.parametrize("raw, words", [
    ('<html><body><p>hi</p></body></html>', ["is not a readable SVG file", "root element is not <svg>"]),
    (SVG.replace('viewBox="0 0 100 100" width="100" height="100"', 'viewBox="0 0 0 0"').format(LINE),
     ["zero or unusable size", "viewBox"]),
])
def test_svgs_that_are_not_drawings_are_one_line(cli, tmp_path, raw, words):
    r, out = compile_svg(cli, tmp_path, "", raw=raw)
    one_line_error(r, *words)
    assert list(out.parent.iterdir()) == []


@pytest.mark.parametrize("body, dropped", [
    ('<line id="bad" x1="NaN" y1="10" x2="50" y2="50" stroke="blue" stroke-width="2"/>', 'id="bad"'),
    ('<path id="far" d="M 1e308 0 L 1e308 10" stroke="blue" stroke-width="2"/>', 'id="far"'),
    ('<rect id="huge" width="1e12" height="1e12" fill="green"/>', 'id="huge"'),
    ('<g transform="scale(1e200)"><g transform="scale(1e200)"><path id="deep" d="M 0 0 L 1 1" stroke="blue"/></g></g>',
     'id="deep"'),
])
def test_geometry_that_is_not_finite_or_far_out_is_dropped_with_a_warning(cli, tmp_path, body, dropped, monkeypatch):
    from saypaint.compiler.frontends.svg import painting
    spans = []
    hatch = painting.hatch_spans
    monkeypatch.setattr(painting, "hatch_spans", lambda *a, **k: spans.append(len(out := hatch(*a, **k))) or out)
    r, out = compile_svg(cli, tmp_path, body + LINE)
    assert r.exit_code == 0, r.stderr
    assert sum(spans) == 0                       # nothing of the dropped element was hatched on the way
    job = read_job_file(out, messages=False).job
    assert len(job.strokes) == 1 and np.allclose(job.strokes[0].color, (1, 0, 0))   # only the good line
    warnings = [m for rec in job.provenance.passes for level, m in rec.messages if level == "warning"]
    assert any(w.startswith("not finite: 1 element") and dropped in w for w in warnings), warnings
    assert job.provenance.inputs[0].left_out == {"not finite": 1}


def test_a_big_fill_is_hatched_only_where_the_canvas_is(cli, tmp_path):
    r, out = compile_svg(cli, tmp_path, '<rect x="-100000" y="-100000" width="200000" height="200000" fill="green"/>')
    assert r.exit_code == 0, r.stderr
    job = read_job_file(out, messages=False).job
    assert 10 < len(job.strokes) < 200            # the 0.6 m canvas's lines, not 10⁵ viewports' worth


def test_too_many_paths_are_refused_before_they_are_parsed(cli, tmp_path, monkeypatch):
    from saypaint.compiler.frontends.svg import frontend
    parsed = []
    monkeypatch.setattr(frontend, "plain_tree", lambda *a: parsed.append(a) or pytest.fail("parsed"))
    paths = "".join(f'<path d="M {i % 100} {i // 1000} l 1 0" stroke="red"/>' for i in range(100_000))
    r, _ = compile_svg(cli, tmp_path, paths)
    one_line_error(r, "more than 200000 path commands", "--set svg.max_segments")
    assert parsed == []
    monkeypatch.undo()
    few = "".join(f'<path d="M {i % 100} {i // 100} l 1 0" stroke="red"/>' for i in range(1000))
    r, _ = compile_svg(cli, tmp_path, few, "--set", "svg.max_strokes=500")
    one_line_error(r, "more than 500 strokes", "--set svg.max_strokes")


def test_a_huge_svg_file_is_refused_before_it_is_parsed(cli, tmp_path):
    r, _ = compile_svg(cli, tmp_path, "", raw=SVG.format(LINE + "<!--" + "x" * 11_000_000 + "-->"))
    one_line_error(r, "more than the 10 MB", "--set svg.max_file_mb")


def test_a_canvas_wider_than_any_wall_is_refused(cli, tmp_path):
    r, _ = compile_svg(cli, tmp_path, LINE, "--set", "svg.width_m=1e300")
    one_line_error(r, "width_m", "outside")


def _png_header(width: int, height: int) -> bytes:
    """A PNG that claims a size in its header and holds no pixels: a decompression bomb's front."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b"")


def test_a_picture_too_large_to_decode_is_refused_in_compile_and_retrieve(cli, tmp_path):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_png_header(20_000, 20_000))
    out = tmp_path / "out"
    out.mkdir()
    one_line_error(cli("compile", bomb, "-o", out / "job.mcap"), "20000×20000", "--set image.max_megapixels")
    from saypaint.compiler.frontends.image import decode_image
    with pytest.raises(saypaint.SaypaintError, match="more than the 100 million"):
        decode_image(bomb.read_bytes(), "bomb.png", (1.0, 1.0, 1.0))      # what retrieve decodes with
    assert list(out.iterdir()) == []


def test_a_16_bit_grey_png_is_the_same_picture_as_its_8_bit_copy(tmp_path):
    rng = np.random.default_rng(0)
    grey16 = (rng.uniform(0, 1, (48, 64)) ** 2 * 65535).astype(np.uint16)
    paths = {}
    grey8 = (grey16 // 257).astype(np.uint8)
    for name, img in (("g16.png", Image.fromarray(grey16)), ("g8.png", Image.fromarray(grey8))):
        paths[name] = tmp_path / name
        img.save(paths[name])
    a, b = (saypaint.load_input(paths[n], raster=64).target.astype(float) for n in ("g16.png", "g8.png"))
    assert abs(a.mean() - b.mean()) < 1.0 and np.abs(a - b).max() <= 2


def test_render_at_a_scale_that_would_not_fit_in_memory_is_refused(cli, tmp_path):
    src = tmp_path / "in.svg"
    src.write_text(SVG.format(LINE))
    job = tmp_path / "job.mcap"
    assert cli("compile", src, "-o", job, "--stop-after", "svg", "--set", "svg.raster=4096").exit_code == 0
    one_line_error(cli("render", job, "-o", tmp_path / "big.png", "--scale", "16"), "million pixels", "--scale")
    assert not (tmp_path / "big.png").exists()


def test_a_job_nested_too_deeply_is_one_line(cli, tmp_path, monkeypatch):
    """A job file whose job document nests 100 000 deep (CRCs intact): inspect says so in one line."""
    from saypaint.job import jobjson, mcapio
    src = tmp_path / "in.svg"
    src.write_text(SVG.format(LINE))
    job_path = tmp_path / "job.mcap"
    assert cli("compile", src, "-o", job_path, "--stop-after", "svg").exit_code == 0
    job = saypaint.read_job(job_path)
    doc = json.dumps(jobjson.job_to_dict(job), separators=(",", ":"))
    deep = doc.replace('"prompt":null', '"prompt":' + "[" * 100_000 + "]" * 100_000).encode()
    assert len(deep) > 200_000
    monkeypatch.setattr(mcapio.jobjson, "dumps_split", lambda job: (deep, []))
    mcapio.write_job(job, tmp_path / "deep.mcap")
    monkeypatch.undo()
    one_line_error(cli("inspect", tmp_path / "deep.mcap"), "nested too deeply")


@pytest.mark.parametrize("doc, words", [
    ({"paints": [{"name": "", "color": "#ff0000"}]}, "paint 0 has an empty name"),
    ({"paints": [{"name": "red", "color": [1.5, 0, 0]}]}, "channel value 1.5"),
])
def test_bad_palette_files_say_what_is_wrong(cli, tmp_path, doc, words):
    pal = tmp_path / "cans.json"
    pal.write_text(json.dumps(doc))
    src = tmp_path / "in.svg"
    src.write_text(SVG.format(LINE))
    one_line_error(cli("compile", src, "-o", tmp_path / "job.mcap", "--palette", pal), words)


def test_a_missing_robot_file_is_found_before_the_first_step(cli, tmp_path):
    r = cli("compile", EXAMPLES / "girl_on_grass.svg", "-o", tmp_path / "job.mcap", "--set",
            "machine.robot=nosuch.urdf")
    one_line_error(r, "robot file not found: nosuch.urdf")
    assert "[1/" not in r.stderr


def test_a_corrupt_checkpoint_names_what_is_wrong(tmp_path):
    from saypaint.compiler.clip.model import _state_dict
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(os.urandom(4096))
    with pytest.raises(saypaint.SaypaintError) as err:
        _state_dict(bad)
    assert "corrupt.pt" in str(err.value) and not str(err.value).split("(")[1].split(")")[0].strip().isdigit()


def test_a_pass_that_replaces_the_trajectory_drops_the_programs_written_for_it(cli, tmp_path):
    job = tmp_path / "job.mcap"
    assert cli("compile", EXAMPLES / "girl_on_grass.svg", "-o", job, "-q").exit_code == 0
    assert {"program.script", "painting.png"} <= set(read_job_file(job).files)
    again = tmp_path / "again.mcap"
    r = cli("run", "time", job, "-o", again, "--set", "rate_hz=100")
    assert r.exit_code == 0 and "dropped" in r.stderr
    assert read_job_file(again).files == {} and saypaint.read_job(again).joint_trajectory is None
    kept = tmp_path / "kept.mcap"
    assert cli("run", "gcode", job, "-o", kept).exit_code == 0              # a back end keeps what still holds
    assert {"program.script", "program.gcode"} <= set(read_job_file(kept).files)


def test_a_killed_write_leaves_no_file_behind(tmp_path):
    """SIGKILL while the job file is being written: neither a partial job file nor a temporary."""
    probe = ("import os, sys, time\n"
             "from pathlib import Path\n"
             "from saypaint.job import mcapio\n"
             "real = os.fsync\n"
             "def slow(fd):\n"
             "    print('writing', flush=True); time.sleep(30); real(fd)\n"
             "os.fsync = slow\n"
             "mcapio.atomic_write(Path(sys.argv[1]), b'x' * 5_000_000)\n")
    target = tmp_path / "job.mcap"
    proc = subprocess.Popen([sys.executable, "-c", probe, str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list(tmp_path.iterdir()) == []


def test_leftovers_of_a_killed_named_writer_are_removed_by_the_next(tmp_path, monkeypatch):
    from saypaint.job import mcapio
    stale = tmp_path / ".job.mcap.999999999.abcd.tmp"          # a pid no process has
    stale.write_bytes(b"partial")
    monkeypatch.setattr(mcapio, "_write_unnamed", lambda *a: (_ for _ in ()).throw(mcapio._NoUnnamedFiles()))
    mcapio.atomic_write(tmp_path / "job.mcap", b"whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["job.mcap"]
    assert (tmp_path / "job.mcap").read_bytes() == b"whole"


def test_every_decoded_mode_is_8_bit_rgb():
    from saypaint.compiler.frontends.image import decode_image
    for mode, value in (("I", 40000), ("F", 0.5), ("CMYK", (0, 0, 0, 0)), ("1", 1), ("P", 3)):
        buf = io.BytesIO()
        img = Image.new(mode, (8, 8), value)
        img.save(buf, format="TIFF")
        out = decode_image(buf.getvalue(), "x.tif", (1.0, 1.0, 1.0))
        assert out.mode == "RGB" and out.size == (8, 8)


def test_a_job_too_large_to_order_is_refused_at_once():
    from conftest import random_painted_job

    from saypaint.compiler.order import plan
    job = random_painted_job(0, 40)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(plan, "precedence", lambda *a, **k: pytest.fail("the precedences were computed"))
        with pytest.raises(saypaint.SaypaintError, match="more than the 30 'order' takes.*order.max_strokes"):
            saypaint.run_pass("order", job, max_strokes=30)


def test_uses_of_uses_that_multiply_shapes_are_refused(cli, tmp_path):
    levels = ['<path id="l0" d="M 0 0 L 1 1" stroke="red"/>']
    for k in range(1, 8):                                 # 10⁷ shapes from a file of a few hundred bytes
        levels.append(f'<g id="l{k}">' + f'<use xlink:href="#l{k - 1}"/>' * 10 + "</g>")
    raw = ('<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" viewBox="0 0 100 100">'
           f'<defs>{"".join(levels)}</defs><use xlink:href="#l7"/></svg>')
    r, out = compile_svg(cli, tmp_path, "", raw=raw)
    one_line_error(r, "places more than 200000 shapes through <use>", "--set svg.max_segments")
    assert not out.exists()
