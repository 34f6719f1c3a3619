"""The per-can SVG, read back by vpype as a plotter user would, and by an XML parser."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import vpype
from conftest import random_painted_job

import saypaint
from saypaint.backends.plotter_svg import layered_svg
from saypaint.errors import SaypaintError
from saypaint.job.ir import Paint, Palette

SVG = "{http://www.w3.org/2000/svg}"
LABEL = "{http://www.inkscape.org/namespaces/inkscape}label"
PX_PER_MM = 96 / 25.4


def _planned(seed=3, n=14):
    return saypaint.run_pass("order", random_painted_job(seed, n))


def test_vpype_reads_one_named_layer_per_can_with_its_strokes_in_painting_order(tmp_path):
    job = _planned()
    path = tmp_path / "strokes.svg"
    path.write_text(layered_svg(job))
    doc = vpype.read_multilayer_svg(str(path), 0.05)
    order = job.plan.order.tolist()
    cans = list(dict.fromkeys(job.strokes[i].paint for i in order))           # first use
    assert sorted(doc.layers) == list(range(1, len(cans) + 1))
    for k, can in enumerate(cans, start=1):
        layer = doc.layers[k]
        assert layer.property("vp_name") == f"{k} {job.palette.paints[can].name}"
        mine = [i for i in order if job.strokes[i].paint == can]
        assert len(layer) == len(mine)
        first = job.strokes[mine[0]]
        start = first.points[-1 if job.plan.reverse[order.index(mine[0])] else 0]
        want = complex(start[0] * 1000, (job.canvas.height_m - start[1]) * 1000) * PX_PER_MM
        assert abs(layer.lines[0][0] - want) < 0.01 * PX_PER_MM                  # 10 µm, in painting direction
    page = (job.canvas.width_m * 1000 * PX_PER_MM, job.canvas.height_m * 1000 * PX_PER_MM)
    assert doc.page_size == pytest.approx(page)


def test_colours_and_widths_are_the_jobs_and_travel_is_a_hidden_layer():
    job = _planned()
    root = ET.fromstring(layered_svg(job, travel=True))
    layers = root.findall(f"{SVG}g")
    *cans, travel = layers
    assert travel.get(LABEL).endswith("travel") and "display:none" in travel.get("style")
    assert len(travel.findall(f"{SVG}path")) == len(job.strokes) - 1
    for layer in cans:
        name = layer.get(LABEL).split(" ", 1)[1]
        paint = next(p for p in job.palette.paints if p.name == name)
        assert layer.get("stroke") == "#%02x%02x%02x" % tuple(round(c * 255) for c in paint.rgb)
    widths = sorted(float(p.get("stroke-width")) for layer in cans for p in layer.findall(f"{SVG}path"))
    assert widths == pytest.approx(sorted(float(np.mean(s.widths)) * 1000 for s in job.strokes), abs=1e-3)


def test_a_hostile_can_name_stays_a_label():
    job = _planned()
    evil = '"/><script>alert(1)</script><g x="'
    paints = (Paint(evil, job.palette.paints[0].rgb),) + job.palette.paints[1:]
    text = layered_svg(job.replace(palette=Palette(paints=paints, name=job.palette.name)))
    root = ET.fromstring(text)
    assert "script" not in {el.tag.split("}")[-1] for el in root.iter()}
    assert any(g.get(LABEL).endswith(evil) for g in root.findall(f"{SVG}g"))


def test_export_backend_svg_writes_the_layers(cli, tmp_path):
    job = _planned()
    src = tmp_path / "job.mcap"
    from saypaint.job.mcapio import write_job
    write_job(job, src)
    out = cli("export", str(src), "--backend", "svg", "-o", str(tmp_path / "out"))
    assert out.exit_code == 0, out.output
    doc = vpype.read_multilayer_svg(str(tmp_path / "out" / "strokes.svg"), 0.05)
    assert len(doc.layers) == len({s.paint for s in job.strokes})


def test_strokes_without_cans_are_refused():
    job = _planned()
    bare = job.replace(strokes=tuple(s.__class__(points=s.points, widths=s.widths, color=s.color, kind=s.kind)
                                     for s in job.strokes), palette=None)
    from saypaint.backends.plotter_svg import PlotterConfig, plotter_backend
    with pytest.raises(SaypaintError, match="run 'palette' first"):
        plotter_backend(bare, PlotterConfig(), None)
