"""SVG front end: stroked paths become Bézier strokes, filled shapes become hatch strokes.

svgelements parses the file (CSS, inherited styles, transforms, units, arcs); every subpath of a
stroked shape becomes one cubic-Bézier chain with the element's stroke colour, opacity and width.
A spray robot cannot "fill", so a filled shape is painted as parallel hatch lines of the fill colour
(``fill=hatch``) inside its outline, before its stroke, as SVG paints fill then stroke.
The drawing's viewport is scaled onto the canvas keeping its aspect ratio, centred, y flipped to the
canvas frame (y up).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal
from xml.etree.ElementTree import ParseError

import numpy as np
import svgelements as se

from saypaint.compiler.frontends.canvas import CanvasOptions, make_canvas, provenance_for, read_input
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Stroke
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
    max_segments: int = option(200_000, "most path commands and shapes read")
    max_strokes: int = option(20_000, "most strokes a drawing may become (hatch lines included)")

    def __post_init__(self):
        super().__post_init__()
        check_range("max_file_mb", self.max_file_mb, 0, 10_000, lo_open=True)
        check_range("max_segments", self.max_segments, 1, 100_000_000)
        check_range("max_strokes", self.max_strokes, 1, 10_000_000)
        check_range("margin", self.margin, 0, 0.45)
        check_range("hatch_width_m", self.hatch_width_m, 0, None, lo_open=True)
        check_range("min_width_m", self.min_width_m, 0, None, lo_open=True)
        check_range("hatch_overlap", self.hatch_overlap, 0, 0.9)


def _cubic(seg) -> np.ndarray | None:
    """One path segment as cubic control points (4×2), or None for a move."""
    if isinstance(seg, se.Move):
        return None
    a = np.array([seg.start.x, seg.start.y])
    b = np.array([seg.end.x, seg.end.y])
    if isinstance(seg, (se.Line, se.Close)):
        return np.array([a, a + (b - a) / 3, a + 2 * (b - a) / 3, b])
    if isinstance(seg, se.QuadraticBezier):
        c = np.array([seg.control.x, seg.control.y])
        return np.array([a, a + 2 / 3 * (c - a), b + 2 / 3 * (c - b), b])
    if isinstance(seg, se.CubicBezier):
        return np.array([a, [seg.control1.x, seg.control1.y], [seg.control2.x, seg.control2.y], b])
    raise TypeError(type(seg).__name__)


def _subpaths(shape: se.Shape) -> list[np.ndarray]:
    """Each subpath as a Bézier chain of control points (3k+1 × 2), in SVG user units."""
    chains, current = [], []
    for seg in se.Path(shape).segments():
        if isinstance(seg, se.Move):
            if current:
                chains.append(current)
            current = []
            continue
        if isinstance(seg, se.Arc):
            parts = [_cubic(c) for c in seg.as_cubic_curves()]
        else:
            parts = [_cubic(seg)]
        for p in parts:
            if p is not None and not (isinstance(seg, se.Close) and np.allclose(p[0], p[3])):
                current.append(p)
    if current:
        chains.append(current)
    out = []
    for chain in chains:
        pts = [chain[0][0]] + [q for c in chain for q in c[1:]]
        out.append(np.array(pts, dtype=np.float64))
    return out


def _flatten(chain: np.ndarray, per_segment: int = 12) -> np.ndarray:
    t = np.linspace(0, 1, per_segment + 1)[:-1]
    basis = np.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3], axis=1)
    k = (len(chain) - 1) // 3
    segs = np.stack([chain[3 * i:3 * i + 4] for i in range(k)])
    return np.einsum("sj,kjd->ksd", basis, segs).reshape(-1, 2)


def hatch_spans(polygons: list[np.ndarray], spacing: float, inset: float,
                clip_y: tuple[float, float] | None = None, limit: int | None = None
                ) -> list[tuple[float, float, float]] | None:
    """Horizontal (y, x_start, x_end) spans inside the polygons (even-odd rule), inset at both ends;
    only lines within ``clip_y`` (the part of the drawing the canvas shows); None when there would
    be more than ``limit`` lines, before any is made."""
    pts = np.concatenate(polygons)
    y0, y1 = pts[:, 1].min(), pts[:, 1].max()
    n = int(np.floor((y1 - y0) / spacing))
    first, stop = 0, n
    if clip_y is not None:       # the lines' grid stays the shape's own; only visible ones are made
        lo, hi = min(clip_y), max(clip_y)
        shift = y0 + 0.5 * spacing + ((y1 - y0) - n * spacing) / 2
        first = max(0, int(np.floor((lo - shift) / spacing)))
        stop = min(n, int(np.ceil((hi - shift) / spacing)) + 1)
    if limit is not None and stop - first > limit:
        return None
    ys = y0 + (np.arange(first, max(first, stop)) + 0.5) * spacing + ((y1 - y0) - n * spacing) / 2
    edges = [(p, np.roll(p, -1, axis=0)) for p in polygons]
    a = np.concatenate([e[0] for e in edges])
    b = np.concatenate([e[1] for e in edges])
    spans = []
    for y in ys:
        crosses = (a[:, 1] <= y) != (b[:, 1] <= y)
        if not crosses.any():
            continue
        aa, bb = a[crosses], b[crosses]
        xs = np.sort(aa[:, 0] + (y - aa[:, 1]) * (bb[:, 0] - aa[:, 0]) / (bb[:, 1] - aa[:, 1]))
        for x_in, x_out in zip(xs[0::2], xs[1::2]):
            if x_out - x_in > 2 * inset:
                spans.append((float(y), float(x_in + inset), float(x_out - inset)))
    return spans


def _rgb(color: se.Color) -> tuple[tuple[float, float, float], float]:
    return (color.red / 255.0, color.green / 255.0, color.blue / 255.0), max(color.alpha / 255.0, 1e-3)


def _painted(color) -> bool:
    return color is not None and color.value is not None and color.alpha > 0


# Geometry attributes whose text may hold a number (a NaN parsed as 0 would paint at the origin).
_GEOMETRY = ("x", "y", "x1", "y1", "x2", "y2", "cx", "cy", "r", "rx", "ry", "width", "height", "points", "d",
             "transform", "stroke-width")
_NOT_FINITE = re.compile(r"(?i)(?<![a-z])(nan|inf(inity)?)(?![a-z])")
_COMMANDS = re.compile(rb"[MLHVCSQTAZmlhvcsqtaz]|<(path|line|polyline|polygon|rect|circle|ellipse)\b")
EXTENT = 1e6
"""Geometry further out than this many viewport sizes is dropped, as browsers drop it."""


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


def _label(e, index: int) -> str:
    ident = e.values.get("id") if hasattr(e, "values") else None
    tag = e.values.get("tag", type(e).__name__.lower()) if hasattr(e, "values") else type(e).__name__.lower()
    return f"<{tag} id=\"{ident}\">" if ident else f"<{tag}> #{index}"


def parse_svg(data: bytes, name: str) -> tuple[float, float, list[tuple], list[str]]:
    """(viewport width, height, [(kind, chains or spans, rgb, opacity, width)] in SVG user units,
    [elements dropped for geometry that is not finite or far outside the viewport])."""
    import io
    try:
        svg = se.SVG.parse(io.BytesIO(data), reify=True)
        if not isinstance(svg, se.SVG):
            raise ValueError("its root element is not <svg>")
        elements = list(svg.elements())
    except (ParseError, ValueError, AttributeError, TypeError, OverflowError, ZeroDivisionError) as exc:
        raise SaypaintError(f"{name} is not a readable SVG file: {exc}",
                            "check that it is a well-formed SVG document") from None
    vw = float(svg.width) if svg.width else 0.0
    vh = float(svg.height) if svg.height else 0.0
    reach = EXTENT * max(vw, vh, 1e-9)
    items, dropped = [], []
    shapes = [e for e in elements if isinstance(e, se.Shape)]
    for index, e in enumerate(shapes):
        raw = " ".join(str(e.values.get(a, "")) for a in _GEOMETRY) if hasattr(e, "values") else ""
        try:
            chains = [] if _NOT_FINITE.search(raw) else _subpaths(e)
        except (ValueError, OverflowError, ZeroDivisionError, TypeError):
            chains = None
        if chains is None or _NOT_FINITE.search(raw) or any(
                not np.all(np.isfinite(c)) or np.abs(c).max() > reach for c in chains):
            dropped.append(_label(e, index))
            continue
        if not chains:
            continue
        if _painted(e.fill) and any(len(c) >= 4 for c in chains):
            rgb, alpha = _rgb(e.fill)
            items.append(("fill", [_flatten(c) for c in chains if len(c) >= 4], rgb, alpha, 0.0))
        width = float(e.implicit_stroke_width or 0.0)
        if _painted(e.stroke) and width > 0:
            rgb, alpha = _rgb(e.stroke)
            items.append(("stroke", chains, rgb, alpha, width))
    return vw, vh, items, dropped


def svg_frontend(path: Path, cfg: SvgOptions, ctx: PassContext) -> Job:
    """SVG drawing → strokes: stroked paths as Bézier chains, fills as hatch lines, scaled to the canvas."""
    data = read_input(path)
    check_size(data, path.name, cfg)
    vw, vh, items, dropped = parse_svg(data, path.name)
    if dropped:
        more = f" and {len(dropped) - 5} more" if len(dropped) > 5 else ""
        ctx.log(f"dropped {len(dropped)} element(s) whose geometry is not finite or lies beyond {EXTENT:g}× the "
                f"viewport: {', '.join(dropped[:5])}{more}", "warning")
    if vw <= 0 or vh <= 0 or not math.isfinite(vw) or not math.isfinite(vh):
        raise SaypaintError(f"{path.name} has a zero or unusable size ({vw:g} × {vh:g}: width/height or viewBox)",
                            "give the <svg> element a viewBox with a positive width and height")
    if cfg.fill == "ignore":
        items = [it for it in items if it[0] != "fill"]
    if not items:
        raise SaypaintError(f"{path.name} has no drawable paths (no visible stroke or fill)",
                            "give an SVG whose paths have a stroke colour and width, or a fill")
    canvas = make_canvas(cfg, vh / vw)
    usable_w = canvas.width_m * (1 - 2 * cfg.margin)
    usable_h = canvas.height_m - 2 * cfg.margin * canvas.width_m
    scale = min(usable_w / vw, usable_h / vh)
    off = np.array([(canvas.width_m - vw * scale) / 2, (canvas.height_m - vh * scale) / 2])

    def to_m(p: np.ndarray) -> np.ndarray:
        m = p * scale + off
        m[..., 1] = canvas.height_m - m[..., 1]
        return np.clip(m, [0, 0], [canvas.width_m, canvas.height_m])

    strokes, clipped = [], 0
    visible_y = ((0 - off[1]) / scale, (canvas.height_m - off[1]) / scale)   # user units the canvas shows

    def too_many() -> SaypaintError:
        return SaypaintError(f"{path.name} would become more than {cfg.max_strokes} strokes",
                             "simplify the drawing, widen --set svg.hatch_width_m, or raise --set svg.max_strokes=N")

    for kind, geom, rgb, alpha, width in items:
        if kind == "fill":
            w = cfg.hatch_width_m
            spacing = w * (1 - cfg.hatch_overlap) / scale
            spans = hatch_spans(geom, spacing, inset=w / 2 / scale, clip_y=visible_y,
                                limit=cfg.max_strokes - len(strokes))
            if spans is None:
                raise too_many()
            for y, x0, x1 in spans:
                pts = to_m(np.array([[x0, y], [x1, y]]))
                strokes.append(Stroke(points=pts, widths=np.full(2, w), color=rgb, kind="polyline", opacity=alpha))
            continue
        w = max(width * scale, cfg.min_width_m)
        if len(strokes) + len(geom) > cfg.max_strokes:
            raise too_many()
        for chain in geom:
            raw = chain * scale + off
            clipped += int(np.any((raw < 0) | (raw > [canvas.width_m, canvas.height_m])))
            strokes.append(Stroke(points=to_m(chain), widths=np.full(len(chain), w), color=rgb,
                                  kind="bezier", opacity=alpha))
    if not strokes:
        raise SaypaintError(f"{path.name} has no drawable paths at this canvas size",
                            "lower --set hatch_width_m or use a larger canvas")
    if clipped:
        ctx.log(f"{clipped} stroke(s) reached outside the drawing's viewport and were clipped to the canvas",
                "warning")
    ctx.log(f"read {len(strokes)} strokes from {path.name} onto a {canvas.width_m:.3f}×{canvas.height_m:.3f} m canvas")
    return Job(canvas=canvas, strokes=tuple(strokes), provenance=provenance_for(path, data, "svg"))
