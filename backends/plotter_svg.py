"""``plotter`` back end (``--backend svg``): the planned strokes as an SVG with one Inkscape layer per can.

For pen plotters and the tools that drive them (vpype, Inkscape, saxi): each can's strokes are one
top-level layer, labelled "<k> <can name>" so that vpype numbers the layers 1, 2, … in the order
the cans are first used, and stroked in the can's colour at the stroke's width (its mean, where
the width varies: an SVG path has one). Within a layer the strokes keep their painting order and
direction, so a plotter that draws a layer at a time paints each can as the plan does; the plan's
alternations between cans are the one thing a layer file cannot say. Units are millimetres
(``width``/``height`` in mm, a viewBox in mm), y down from the canvas's top edge as SVG has it.
With ``travel``, the pen-up moves between consecutive strokes are a last, hidden layer.
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from saypaint.backends.programs import can_label
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Stroke
from saypaint.options import option
from saypaint.passes import PassContext

INKSCAPE = "http://www.inkscape.org/namespaces/inkscape"


@dataclass(frozen=True)
class PlotterConfig:
    travel: bool = option(False, "add the pen-up moves between strokes as a hidden last layer")


def _mm(value: float) -> str:
    text = f"{value * 1000:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _point(p, height_m: float) -> str:
    return f"{_mm(p[0])},{_mm(height_m - p[1])}"


def path_data(stroke: Stroke, reverse: bool, height_m: float) -> str:
    """The stroke's centreline as SVG path data in painting direction: its Bézier chain as cubic
    segments, a polyline as lines, a dot as a zero-length line (round caps draw it)."""
    pts = np.asarray(stroke.points)
    if reverse:
        pts = pts[::-1]
    if len(pts) == 1:
        return f"M {_point(pts[0], height_m)} L {_point(pts[0], height_m)}"
    if stroke.kind == "bezier":
        segments = [" ".join(_point(q, height_m) for q in pts[i:i + 3]) for i in range(1, len(pts), 3)]
        return f"M {_point(pts[0], height_m)} " + " ".join(f"C {s}" for s in segments)
    return f"M {_point(pts[0], height_m)} " + " ".join(f"L {_point(q, height_m)}" for q in pts[1:])


def _hex(rgb) -> str:
    r, g, b = (int(round(min(max(float(c), 0.0), 1.0) * 255)) for c in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def layered_svg(job: Job, travel: bool = False) -> str:
    order, reverse = job.plan.order.tolist(), job.plan.reverse.tolist()
    canvas, palette = job.canvas, job.palette
    cans: list[int] = []
    for i in order:
        if job.strokes[i].paint not in cans:
            cans.append(job.strokes[i].paint)
    layers = []
    for k, can in enumerate(cans, start=1):
        colour = _hex(palette.paints[can].rgb)
        paths = [f'    <path d="{path_data(job.strokes[i], rev, canvas.height_m)}" '
                 f'stroke-width="{_mm(float(np.mean(job.strokes[i].widths)))}" '
                 f'stroke-opacity="{job.strokes[i].opacity:.4g}"/>'
                 for i, rev in zip(order, reverse) if job.strokes[i].paint == can]
        label = quoteattr(f"{k} {can_label(palette, can)}")
        layers.append(f'  <g inkscape:groupmode="layer" inkscape:label={label} id="layer{k}" fill="none" '
                      f'stroke="{colour}" stroke-linecap="round" stroke-linejoin="round">\n'
                      + "\n".join(paths) + "\n  </g>")
    if travel and len(order) > 1:
        moves = []
        for a, b, ra, rb in zip(order[:-1], order[1:], reverse[:-1], reverse[1:]):
            end = job.strokes[a].points[0 if ra else -1]
            start = job.strokes[b].points[-1 if rb else 0]
            moves.append(f'    <path d="M {_point(end, canvas.height_m)} L {_point(start, canvas.height_m)}"/>')
        k = len(cans) + 1
        layers.append(f'  <g inkscape:groupmode="layer" inkscape:label="{k} travel" id="layer{k}" '
                      'style="display:none" fill="none" stroke="#999999" stroke-width="0.5">\n'
                      + "\n".join(moves) + "\n  </g>")
    w, h = _mm(canvas.width_m), _mm(canvas.height_m)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="{INKSCAPE}" '
            f'width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">\n' + "\n".join(layers) + "\n</svg>\n")


def plotter_backend(job: Job, cfg: PlotterConfig, ctx: PassContext):
    """The planned strokes as SVG, one Inkscape layer per can, in painting order (for plotters and vpype)."""
    if any(s.paint is None for s in job.strokes):
        raise SaypaintError("the SVG layers are the job's cans, and its strokes have none", "run 'palette' first")
    text = layered_svg(job, cfg.travel)
    cans = len({s.paint for s in job.strokes})
    ctx.log(f"{len(job.strokes)} strokes in {cans} can layers" + (" and a hidden travel layer" if cfg.travel else ""))
    return job, {"strokes.svg": text.encode("utf-8")}
