"""What is seen of an SVG, as spray strokes on the canvas (metres, y up).

A spray robot cannot "fill", so an area is painted as parallel hatch lines inside its outline,
before its stroke, as SVG paints fill then stroke; an area thinner than a hatch line is painted
along its centre lines. A linear gradient's hatch lines run along its bands (each line the
gradient's colour where it lies), a radial one's are rings round its centre, so the bands are as
fine as the hatch. Clip paths and masks clip the geometry (shapely) before it is painted, and
lines narrower than the narrowest spray line are widened to it, counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import box

from saypaint.compiler.frontends.svg import lettering
from saypaint.compiler.frontends.svg.centrelines import centre_lines
from saypaint.compiler.frontends.svg.left_out import LeftOut
from saypaint.compiler.frontends.svg.shapes import Paint, Painted, area_of, flatten, subpaths
from saypaint.job.ir import Stroke

THIN_SHARE = 0.5
"""An area whose hatch lines would cover less than this share of it, or thinner than a hatch line
(twice its area over its perimeter), is painted along its centre lines."""
SMALL_TEXT = 3.0
"""A text line is lettered where its capitals stand at least this many spray lines high."""
INVISIBLE_M = 1e-5
"""An area thinner than this (twice its area over its perimeter) shows nothing: a line drawn as a fill."""
CENTRE_PIXEL = 0.25
"""The raster a thin area is thinned on, in narrowest spray lines per pixel."""


@dataclass(frozen=True)
class Placement:
    """How the drawing's user units land on the canvas: scale, offset, y flipped, within the canvas."""

    scale: float
    offset: np.ndarray
    width_m: float
    height_m: float

    def matrix(self) -> np.ndarray:
        s, (ox, oy) = self.scale, self.offset
        return np.array([[s, 0.0, ox], [0.0, -s, self.height_m - oy], [0.0, 0.0, 1.0]])

    def points(self, p: np.ndarray) -> np.ndarray:
        m = p * self.scale + self.offset
        m[..., 1] = self.height_m - m[..., 1]
        return m

    def geometry(self, g):
        m = self.matrix()
        return shapely.affinity.affine_transform(g, [m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[0, 2], m[1, 2]])

    def canvas(self):
        return box(0.0, 0.0, self.width_m, self.height_m)


def hatch_spans(polygons: list[np.ndarray], spacing: float, inset: float,
                clip_y: tuple[float, float] | None = None, limit: int | None = None
                ) -> list[tuple[float, float, float]] | None:
    """Horizontal (y, x_start, x_end) spans inside the polygons (even-odd rule), inset at both ends;
    only lines within ``clip_y``; None when there would be more than ``limit`` lines, before any is made."""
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


def thickness(area) -> float:
    """Twice an area over its perimeter: a strip's width, a disc's radius."""
    return 2 * area.area / max(area.length, 1e-300)


def rings_of(part) -> list[np.ndarray]:
    return [np.asarray(part.exterior.coords)] + [np.asarray(r.coords) for r in part.interiors]


def polygons(geom) -> list:
    """The polygons of any shapely geometry (lines and points dropped)."""
    if geom is None or geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    return [p for g in getattr(geom, "geoms", []) for p in polygons(g)]


def lines(geom) -> list[np.ndarray]:
    """The lines of any shapely geometry, as point arrays of two or more points."""
    if geom is None or geom.is_empty:
        return []
    if geom.geom_type in ("LineString", "LinearRing"):
        pts = np.asarray(geom.coords)
        return [pts] if len(pts) >= 2 else []
    return [p for g in getattr(geom, "geoms", []) for p in lines(g)]


class TooMany(Exception):
    """More strokes than the options allow."""


class Painter:
    def __init__(self, place: Placement, cfg, left_out: LeftOut):
        self.place, self.cfg, self.left_out = place, cfg, left_out
        self.strokes: list[Stroke] = []
        self.off_canvas = 0

    def add(self, stroke: Stroke) -> None:
        if len(self.strokes) >= self.cfg.max_strokes:
            raise TooMany
        self.strokes.append(stroke)

    def room(self) -> int:
        return self.cfg.max_strokes - len(self.strokes)

    # -- areas ---------------------------------------------------------------------------------
    def area(self, item: Painted) -> None:
        area = self.place.geometry(item.area)
        if item.clip is not None:
            area = area.intersection(self.place.geometry(item.clip))
        x0, y0, x1, y1 = area.bounds if not area.is_empty else (0, 0, 0, 0)
        if x0 < 0 or y0 < 0 or x1 > self.place.width_m or y1 > self.place.height_m:
            area = area.intersection(self.place.canvas())
        gradient = item.paint.gradient.mapped(self.place.matrix()) if item.paint.gradient is not None else None
        for part in polygons(area):
            if thickness(part) < INVISIBLE_M:
                continue
            if gradient is not None and gradient.kind == "radial":
                self.rings(part, item.paint, gradient)
            else:
                self.hatch(part, item, gradient)

    def hatch(self, part, item: Painted, gradient) -> None:
        w = self.cfg.hatch_width_m
        spacing = w * (1 - self.cfg.hatch_overlap)
        angle = 0.0
        if gradient is not None:               # lines along the bands: perpendicular to the gradient's direction
            d = gradient.to_canvas[:2, :2] @ (gradient.end - gradient.start)
            angle = math.atan2(d[1], d[0]) + math.pi / 2
        if thickness(part) < w:
            self.thin(part, item.paint, gradient)
            return
        turned = shapely.affinity.rotate(part, -angle, origin=(0, 0), use_radians=True) if angle else part
        spans = hatch_spans(rings_of(turned), spacing, inset=w / 2, limit=self.room())
        if spans is None:
            raise TooMany
        if sum(x1 - x0 + w for _, x0, x1 in spans) * spacing < THIN_SHARE * part.area:
            self.thin(part, item.paint, gradient)
            return
        c, s = math.cos(angle), math.sin(angle)
        spans.sort(key=lambda span: -span[0])          # top down, as the drawing reads (its y points down)
        for y, x0, x1 in spans:
            pts = np.array([[x0, y], [x1, y]])
            if angle:
                pts = pts @ np.array([[c, s], [-s, c]])
            rgb, alpha = self.colour_at(item.paint, gradient, pts.mean(axis=0))
            if alpha > 0:
                self.add(Stroke(points=pts, widths=np.full(2, w), color=rgb, kind="polyline", opacity=alpha))

    def rings(self, part, paint: Paint, gradient) -> None:
        w = self.cfg.hatch_width_m
        spacing = w * (1 - self.cfg.hatch_overlap)
        step = spacing / max(gradient.scale(), 1e-300)
        inverse = np.linalg.inv(gradient.to_canvas)
        corners = np.c_[np.asarray(part.exterior.coords), np.ones(len(part.exterior.coords))] @ inverse.T
        reach = float(np.linalg.norm(corners[:, :2] - gradient.start, axis=1).max())
        painted = 0
        for k in range(int(reach / step) + 1):
            r = (k + 0.5) * step
            n = max(24, int(2 * math.pi * r / (step / 2)))
            a = np.linspace(0, 2 * math.pi, n + 1)
            circle = np.c_[gradient.start[0] + r * np.cos(a), gradient.start[1] + r * np.sin(a), np.ones(n + 1)]
            ring = (circle @ gradient.to_canvas.T)[:, :2]
            rgb, alpha = self.colour_of(paint, gradient, r / max(float(gradient.end[0]), 1e-300))
            for piece in lines(shapely.LineString(ring).intersection(part)):
                if alpha > 0:
                    self.add(Stroke(points=piece, widths=np.full(len(piece), w), color=rgb, kind="polyline",
                                    opacity=alpha))
                    painted += 1
        if painted == 0:
            self.thin(part, paint, gradient)

    def thin(self, part, paint: Paint, gradient) -> None:
        """An area too thin to hatch, along its centre lines at the width it has (at least the narrowest)."""
        narrow = self.cfg.min_width_m
        x0, y0, x1, y1 = part.bounds
        if max(x1 - x0, y1 - y0) < narrow / 2:
            self.left_out.add("small shape")
            return
        self.left_out.add("thin fill")
        width = min(max(narrow, thickness(part)), self.cfg.hatch_width_m)
        for line in centre_lines(part, CENTRE_PIXEL * narrow, spur=width):
            rgb, alpha = self.colour_at(paint, gradient, line.mean(axis=0))
            if alpha > 0:
                self.add(Stroke(points=line, widths=np.full(len(line), width), color=rgb, kind="polyline",
                                opacity=alpha))

    @staticmethod
    def colour_of(paint: Paint, gradient, t: float) -> tuple[tuple[float, float, float], float]:
        rgb, alpha = gradient.colour(np.array([t]))
        return tuple(float(v) for v in rgb[0]), float(alpha[0]) * paint.alpha

    def colour_at(self, paint: Paint, gradient, point: np.ndarray) -> tuple[tuple[float, float, float], float]:
        if gradient is None:
            return paint.rgb, paint.alpha
        return self.colour_of(paint, gradient, float(gradient.t(point)[0]))

    # -- lines ---------------------------------------------------------------------------------
    def line_width(self, width_m: float, name: str) -> float:
        if width_m < self.cfg.min_width_m * (1 - 1e-9):
            self.left_out.add("thin line", name)
            return self.cfg.min_width_m
        return width_m

    def stroke(self, item: Painted) -> None:
        w = self.line_width(item.width * self.place.scale, item.label)
        rgb, alpha = item.paint.rgb, item.paint.alpha
        gradient = item.paint.gradient.mapped(self.place.matrix()) if item.paint.gradient is not None else None
        if item.clip is None:
            for chain in item.chains:
                pts = self.place.points(chain)
                if np.any((pts < 0) | (pts > [self.place.width_m, self.place.height_m])):
                    self.off_canvas += 1
                pts = np.clip(pts, [0, 0], [self.place.width_m, self.place.height_m])
                if gradient is not None:
                    rgb, alpha = self.colour_at(item.paint, gradient, pts.mean(axis=0))
                self.add(Stroke(points=pts, widths=np.full(len(pts), w), color=rgb, kind="bezier", opacity=alpha))
            return
        # a line along the clip's edge shows half its width: it is kept whole, not lost
        clip = self.place.geometry(item.clip).buffer(w / 2).intersection(self.place.canvas())
        for chain in item.chains:
            pts = self.place.points(flatten(chain))
            for piece in lines(shapely.LineString(pts).intersection(clip)):
                if gradient is not None:
                    rgb, alpha = self.colour_at(item.paint, gradient, piece.mean(axis=0))
                self.add(Stroke(points=piece, widths=np.full(len(piece), w), color=rgb, kind="polyline",
                                opacity=alpha))

    def polylines(self, paths: list[np.ndarray], width: float, paint: Paint, clip) -> None:
        area = self.place.canvas() if clip is None else self.place.geometry(clip).intersection(self.place.canvas())
        for path in paths:
            pts = self.place.points(path)
            for piece in lines(shapely.LineString(pts).intersection(area)) if len(pts) > 1 else [pts]:
                self.add(Stroke(points=piece, widths=np.full(len(piece), width), color=paint.rgb, kind="polyline",
                                opacity=paint.alpha))

    # -- text ----------------------------------------------------------------------------------
    def text(self, item: Painted) -> None:
        narrow = self.cfg.min_width_m
        cap = lettering.cap_height(item.size, item.transform) * self.place.scale
        mode = self.cfg.text
        if mode != "single" and self.cfg.font_file:
            glyphs, missing = lettering.outline(item.words, item.origin, item.size, item.anchor, item.transform,
                                                self.cfg.font_file)
            if missing:
                self.left_out.add("missing glyph", item.label, missing)
            areas = [area_of([c for p in paths for c in subpaths(p)], "nonzero") for paths in glyphs]
            thick = [thickness(a) * self.place.scale for a in areas if not a.is_empty]
            if mode == "outline" or (thick and min(thick) >= self.cfg.hatch_width_m):
                for a in areas:
                    self.area(Painted("fill", item.paint, item.label, area=a, clip=item.clip))
                return
        if cap < SMALL_TEXT * narrow:
            self.left_out.add("small text", repr(item.words[:20]))
            return
        self.left_out.add("text outline", repr(item.words[:20]))
        width = min(max(narrow, cap / 7), self.cfg.hatch_width_m)
        paths = lettering.single_stroke(item.words, item.origin, item.size, item.anchor, item.transform)
        self.polylines(paths, width, item.paint, item.clip)
