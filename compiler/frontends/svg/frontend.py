"""``svg`` front end: what a viewer sees of an SVG drawing, as strokes on the canvas.

The file is made plain first (``tree``: uses placed in their viewports, group opacity moved
onto shapes, text split into lines; entities refused), its shapes read with their paint, opacity
and clip paths (``shapes``), and then painted (``painting``): strokes as Bézier chains, fills as
hatch lines (along a gradient's bands), thin fills along their centre lines, text as lettering.
The drawing's viewport is scaled onto the canvas keeping its aspect ratio, centred, y flipped to
the canvas frame (y up). What cannot be painted as drawn is counted by cause, warned of and kept
in the job (``InputRecord.left_out``).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from saypaint.compiler.frontends.canvas import CanvasOptions, make_canvas, provenance_for, read_input
from saypaint.compiler.frontends.svg.painting import Painter, Placement, TooMany
from saypaint.compiler.frontends.svg.shapes import read_painted
from saypaint.compiler.frontends.svg.tree import plain_tree
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class SvgOptions(CanvasOptions):
    margin: float = option(0.0, "blank border on each side, as a fraction of the canvas width")
    fill: Literal["hatch", "ignore"] = option("hatch", "paint filled shapes as hatch lines, or skip fills")
    hatch_width_m: float = option(0.01, "width of hatch lines for fills (m)")
    hatch_overlap: float = option(0.4, "fraction of a hatch line's width the next line overlaps")
    min_width_m: float = option(0.006, "thinnest stroke kept (m); thinner SVG strokes are widened to it "
                                "(the default cap paints ≥ 5.4 mm)")
    max_file_mb: float = option(10.0, "largest SVG file read (MB)")
    max_segments: int = option(200_000, "most path commands and shapes read (and placed by <use>)")
    max_strokes: int = option(20_000, "most strokes a drawing may become (hatch lines included)")
    text: Literal["auto", "single", "outline"] = option(
        "auto", "text as single-stroke lettering (Hershey), as the font's outlines (needs font_file), or auto: "
        "outlines where font_file's glyphs are wide enough to hatch, else single strokes")
    font_file: str = option("", "TrueType/OpenType font whose outlines paint text (text=outline or auto)")

    def __post_init__(self):
        super().__post_init__()
        check_range("max_file_mb", self.max_file_mb, 0, 10_000, lo_open=True)
        check_range("max_segments", self.max_segments, 1, 100_000_000)
        check_range("max_strokes", self.max_strokes, 1, 10_000_000)
        check_range("margin", self.margin, 0, 0.45)
        check_range("hatch_width_m", self.hatch_width_m, 0, None, lo_open=True)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        check_range("hatch_overlap", self.hatch_overlap, 0, 0.9)
        if self.text == "outline" and not self.font_file:
            raise SaypaintError("svg.text=outline needs a font to take the outlines from",
                                "give one with --set svg.font_file=FONT.ttf, or use --set svg.text=single")
        if self.font_file and not Path(self.font_file).is_file():
            raise SaypaintError(f"font file not found: {self.font_file}", "check the path given to svg.font_file")


_COMMANDS = re.compile(rb"[MLHVCSQTAZmlhvcsqtaz]|<(path|line|polyline|polygon|rect|circle|ellipse)\b")


def check_size(data: bytes, name: str, cfg: SvgOptions) -> None:
    """Refuse, before parsing, a file or a path count larger than the options allow: parsing is
    the slow part, so it is bounded up front."""
    if len(data) > cfg.max_file_mb * 1e6:
        raise SaypaintError(f"{name} is {len(data) / 1e6:.1f} MB, more than the {cfg.max_file_mb:g} MB saypaint "
                            "reads", "simplify the drawing, or raise the limit with --set svg.max_file_mb=N")
    count = sum(1 for _ in zip(range(cfg.max_segments + 1), _COMMANDS.finditer(data)))
    if count > cfg.max_segments:
        raise SaypaintError(f"{name} has more than {cfg.max_segments} path commands and shapes",
                            "simplify the drawing, or raise the limit with --set svg.max_segments=N")


def svg_frontend(path: Path, cfg: SvgOptions, ctx: PassContext) -> Job:
    """SVG drawing → strokes: what a viewer sees of it, painted as lines, hatches and lettering."""
    data = read_input(path)
    check_size(data, path.name, cfg)
    vw, vh, items, left_out = read_painted(plain_tree(data, path.name, cfg.max_segments), path.name)
    if vw <= 0 or vh <= 0 or not math.isfinite(vw) or not math.isfinite(vh):
        raise SaypaintError(f"{path.name} has a zero or unusable size ({vw:g} × {vh:g}: width/height or viewBox)",
                            "give the <svg> element a viewBox with a positive width and height")
    if cfg.fill == "ignore":
        items = [it for it in items if it.kind != "fill"]
    if not items:
        raise SaypaintError(f"{path.name} has no drawable paths (no visible stroke or fill)",
                            "give an SVG whose paths have a stroke colour and width, or a fill")
    canvas = make_canvas(cfg, vh / vw)
    usable_w = canvas.width_m * (1 - 2 * cfg.margin)
    usable_h = canvas.height_m - 2 * cfg.margin * canvas.width_m
    scale = min(usable_w / vw, usable_h / vh)
    offset = np.array([(canvas.width_m - vw * scale) / 2, (canvas.height_m - vh * scale) / 2])
    painter = Painter(Placement(scale, offset, canvas.width_m, canvas.height_m), cfg, left_out)
    paint = {"fill": painter.area, "stroke": painter.stroke, "text": painter.text}
    try:
        for item in items:
            paint[item.kind](item)
    except TooMany:
        raise SaypaintError(f"{path.name} would become more than {cfg.max_strokes} strokes",
                            "simplify the drawing, widen --set svg.hatch_width_m, or raise --set svg.max_strokes=N"
                            ) from None
    if painter.off_canvas:
        left_out.add("off canvas", n=painter.off_canvas)
    if not painter.strokes:
        raise SaypaintError(f"{path.name} has no drawable paths at this canvas size",
                            "lower --set svg.hatch_width_m or use a larger canvas")
    for line in left_out.warnings():
        ctx.log(line, "warning")
    ctx.log(f"read {len(painter.strokes)} strokes from {path.name} onto a "
            f"{canvas.width_m:.3f}×{canvas.height_m:.3f} m canvas")
    provenance = provenance_for(path, data, "svg", left_out.as_dict())
    return Job(canvas=canvas, strokes=tuple(painter.strokes), provenance=provenance)
