"""The painted things of a plain SVG tree, in the drawing's user units, in painting order.

svgelements reads each shape with its styles, transform and units resolved; here each becomes
what is seen of it: its fill as an area (shapely, by its fill rule) and its stroke as Bézier
chains, each with its paint (a colour or a gradient), the opacity it shows with (colour alpha
× fill or stroke opacity × its own and its groups' opacity) and the clip path (or mask) it is
seen through. Text lines are kept as lines for ``lettering``.
"""
from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from xml.etree.ElementTree import ParseError

import numpy as np
import shapely
import shapely.affinity
import svgelements as se
from shapely.geometry import Polygon
from shapely.ops import unary_union

from saypaint.compiler.frontends.svg.gradients import Gradient, read_gradient
from saypaint.compiler.frontends.svg.left_out import LeftOut
from saypaint.compiler.frontends.svg.tree import (
    CLIP_CHAIN,
    GROUP_OPACITY,
    SVG_NS,
    PlainTree,
    local,
    number,
    plain_children,
)
from saypaint.errors import SaypaintError

# Geometry attributes whose text may hold a number (a NaN parsed as 0 would paint at the origin).
_GEOMETRY = ("x", "y", "x1", "y1", "x2", "y2", "cx", "cy", "r", "rx", "ry", "width", "height", "points", "d",
             "transform", "stroke-width")
_NOT_FINITE = re.compile(r"(?i)(?<![a-z])(nan|inf(inity)?)(?![a-z])")
_URL = re.compile(r"url\(\s*['\"]?#([^)'\"]+)['\"]?\s*\)")
EXTENT = 1e6
"""Geometry further out than this many viewport sizes is dropped, as browsers drop it."""
CURVE_SAMPLES = 12
"""Points per Bézier segment where a curve is flattened (fills, clips)."""


@dataclass(frozen=True)
class Paint:
    """A solid colour, or a gradient; ``alpha`` multiplies the gradient's own."""

    rgb: tuple[float, float, float]
    alpha: float
    gradient: Gradient | None = None


@dataclass(frozen=True)
class Painted:
    kind: str                         # "fill", "stroke" or "text"
    paint: Paint
    label: str
    area: object = None               # fill: a shapely (Multi)Polygon
    chains: tuple = ()                # stroke: Bézier chains (3k+1 × 2)
    width: float = 0.0                # stroke: its width
    clip: object = None               # shapely geometry it is seen through, or None
    words: str = ""                   # text: the line, its anchor point, size, anchor and 3×3 transform
    anchor: str = "start"
    origin: tuple[float, float] = (0.0, 0.0)
    size: float = 0.0
    transform: np.ndarray | None = None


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


def subpaths(shape: se.Shape) -> list[np.ndarray]:
    """Each subpath as a Bézier chain of control points (3k+1 × 2), transformed into user units."""
    chains, current = [], []
    for seg in se.Path(shape).segments(transformed=True):
        if isinstance(seg, se.Move):
            if current:
                chains.append(current)
            current = []
            continue
        parts = [_cubic(c) for c in seg.as_cubic_curves()] if isinstance(seg, se.Arc) else [_cubic(seg)]
        for p in parts:
            if p is not None and not (isinstance(seg, se.Close) and np.allclose(p[0], p[3])):
                current.append(p)
    if current:
        chains.append(current)
    return [np.array([chain[0][0]] + [q for c in chain for q in c[1:]], dtype=np.float64) for chain in chains]


def flatten(chain: np.ndarray, per_segment: int = CURVE_SAMPLES) -> np.ndarray:
    """Points along a Bézier chain, ``per_segment`` per segment, its last point included."""
    t = np.linspace(0, 1, per_segment + 1)[:-1]
    basis = np.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3], axis=1)
    k = (len(chain) - 1) // 3
    segs = np.stack([chain[3 * i:3 * i + 4] for i in range(k)])
    return np.r_[np.einsum("sj,kjd->ksd", basis, segs).reshape(-1, 2), chain[-1:]]


def area_of(chains: list[np.ndarray], rule: str) -> object:
    """The area the subpaths enclose, by the fill rule (nonzero: a ring turning against the
    outermost one it lies in is a hole)."""
    rings = []
    for c in chains:
        pts = flatten(c)
        if len(pts) >= 3:
            poly = Polygon(pts)
            poly = poly if poly.is_valid else shapely.make_valid(poly)
            if poly.area > 0:
                rings.append((poly, shapely.Polygon(pts).exterior.is_ccw))
    if not rings:
        return Polygon()
    if rule == "evenodd":
        out = rings[0][0]
        for poly, _ in rings[1:]:
            out = out.symmetric_difference(poly)
        return out
    rings.sort(key=lambda r: -r[0].area)
    out = Polygon()
    for poly, ccw in rings:
        outer = next((o for o, occw in rings if o is not poly and o.area > poly.area and o.contains(poly)), None)
        turning_against = outer is not None and ccw != next(occw for o, occw in rings if o is outer)
        out = out.difference(poly) if turning_against else out.union(poly)
    return out


def _rgb(color: se.Color) -> tuple[tuple[float, float, float], float]:
    return (color.red / 255.0, color.green / 255.0, color.blue / 255.0), color.alpha / 255.0


def _matrix(m: se.Matrix) -> np.ndarray:
    return np.array([[m.a, m.c, m.e], [m.b, m.d, m.f], [0.0, 0.0, 1.0]])


def label(e, index: int) -> str:
    ident = e.values.get("id")
    tag = e.values.get("tag", type(e).__name__.lower())
    return f"<{tag} id=\"{ident}\">" if ident else f"<{tag}> #{index}"


class _Reader:
    def __init__(self, tree: PlainTree, viewport: float):
        self.tree = tree
        self.left_out = LeftOut()
        self.clips: dict[str, object] = {}
        self.owners: dict[str, np.ndarray] = {}
        self.reach = EXTENT * viewport

    def opacity(self, e) -> float:
        own = number(e.values.get("opacity"), 1.0)
        return max(0.0, min(1.0, own)) * number(e.values.get(GROUP_OPACITY), 1.0)

    def paint(self, e, which: str, name: str) -> Paint | None:
        """The paint of a shape's fill or stroke, or None where nothing is painted."""
        value = str(e.values.get(which) or "").strip()
        url = _URL.search(value)
        if url:
            ref = self.tree.ids.get(url.group(1))
            kind = local(ref.tag) if ref is not None else ""
            if kind in ("linearGradient", "radialGradient"):
                bbox = se.Path(e).bbox(transformed=False)
                if bbox is None:
                    return None
                gradient = read_gradient(ref, self.tree.ids, bbox, _matrix(e.transform))
                if gradient is None:
                    return None
                return Paint(tuple(gradient.colours[0]), number(e.values.get(f"{which}-opacity"), 1.0), gradient)
            self.left_out.add("pattern" if kind == "pattern" else "missing reference", name)
            return None
        color = getattr(e, which)
        if color is None or color.value is None or color.alpha == 0:
            return None
        rgb, alpha = _rgb(color)
        return Paint(rgb, alpha)

    def owners_of(self, e) -> list[str]:
        """The clip keys ``e`` is seen through; the first element met with a key is its owner, whose
        user space the clip lies in."""
        chain = str(e.values.get(CLIP_CHAIN) or "").split()
        for key in chain:
            self.owners.setdefault(key, _matrix(e.transform))
        return chain

    def clip(self, e, name: str) -> object:
        """The geometry the shape is seen through (its clip paths' and masks', intersected), or None."""
        refs = [(self.tree.clip_keys[k], self.owners[k]) for k in self.owners_of(e) if k in self.tree.clip_keys]
        for key in ("clip-path", "mask"):           # set by CSS, which the tree pass does not read
            url = _URL.search(str(e.values.get(key) or ""))
            if url:
                refs.append(((key, url.group(1)), _matrix(e.transform)))
        out = None
        for (kind, ident), m in refs:
            if kind == "mask":
                self.left_out.add("mask", name)
            shape = self.clip_shapes(ident)
            if shape is None:
                continue
            shape = shapely.affinity.affine_transform(shape, [m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[0, 2], m[1, 2]])
            out = shape if out is None else out.intersection(shape)
        return out

    def clip_shapes(self, ident: str) -> object:
        """A clip path's (or mask's) area in its own user space, read once."""
        if ident in self.clips:
            return self.clips[ident]
        el = self.tree.ids.get(ident)
        self.clips[ident] = None
        if el is None or local(el.tag) not in ("clipPath", "mask"):
            self.left_out.add("missing reference", f"url(#{ident})")
            return None
        units = el.get("clipPathUnits" if local(el.tag) == "clipPath" else "maskContentUnits") or "userSpaceOnUse"
        if units != "userSpaceOnUse":
            self.left_out.add("unsupported clip", f"url(#{ident})")
            return None
        doc = ET.Element(f"{{{SVG_NS}}}svg")
        holder = ET.SubElement(doc, f"{{{SVG_NS}}}g", {"transform": el.get("transform", "")})
        holder.extend(plain_children(el, self.tree.ids))
        for style in self.tree.root.iter():
            if local(style.tag) == "style":
                doc.insert(0, style)
        svg = se.SVG.parse(io.BytesIO(ET.tostring(doc)), reify=False)
        areas = []
        for shape in svg.elements():
            if isinstance(shape, se.Shape):
                rule = str(shape.values.get("clip-rule") or shape.values.get("fill-rule") or "nonzero")
                areas.append(area_of(subpaths(shape), rule))
        self.clips[ident] = unary_union(areas) if areas else Polygon()
        return self.clips[ident]

    def shape(self, e, index: int) -> list[Painted]:
        name = label(e, index)
        raw = " ".join(str(e.values.get(a, "")) for a in _GEOMETRY)
        try:
            chains = None if _NOT_FINITE.search(raw) else subpaths(e)
        except (ValueError, OverflowError, ZeroDivisionError, TypeError):
            chains = None
        if chains is None or any(not np.all(np.isfinite(c)) or np.abs(c).max() > self.reach for c in chains):
            self.left_out.add("not finite", name)
            return []
        if not chains:
            return []
        opacity = self.opacity(e)
        if opacity <= 0:
            return []
        out = []
        clip = self.clip(e, name)
        fill = self.paint(e, "fill", name)
        closed = [c for c in chains if len(c) >= 4]
        if fill is not None and closed:
            rule = str(e.values.get("fill-rule") or "nonzero")
            out.append(Painted("fill", Paint(fill.rgb, fill.alpha * opacity, fill.gradient), name,
                               area=area_of(closed, rule), clip=clip))
        stroke = self.paint(e, "stroke", name)
        width = float(e.implicit_stroke_width or 0.0)
        if stroke is not None and width > 0:
            out.append(Painted("stroke", Paint(stroke.rgb, stroke.alpha * opacity, stroke.gradient), name,
                               chains=tuple(chains), width=width, clip=clip))
        return out

    def text(self, e, index: int) -> list[Painted]:
        words = (e.text or "").strip()
        if not words:
            return []
        name = label(e, index)
        fill = self.paint(e, "fill", name)
        opacity = self.opacity(e)
        if fill is None or opacity <= 0:
            return []
        anchor = str(e.values.get("text-anchor") or "start")
        size = float(e.font_size) if e.font_size else 16.0
        return [Painted("text", Paint(fill.rgb, fill.alpha * opacity, fill.gradient), name, words=words,
                        anchor=anchor, origin=(float(e.x or 0.0), float(e.y or 0.0)), size=size,
                        transform=_matrix(e.transform), clip=self.clip(e, name))]


def read_painted(tree: PlainTree, name: str) -> tuple[float, float, list[Painted], LeftOut]:
    """(viewport width, height, the painted things in document order, what was left out)."""
    try:
        svg = se.SVG.parse(io.BytesIO(tree.to_bytes()), reify=False)
        if not isinstance(svg, se.SVG):
            raise ValueError("its root element is not <svg>")
        elements = list(svg.elements())
    except (ParseError, ValueError, AttributeError, TypeError, OverflowError, ZeroDivisionError) as exc:
        raise SaypaintError(f"{name} is not a readable SVG file: {exc}",
                            "check that it is a well-formed SVG document") from None
    vw = float(svg.width) if svg.width else 0.0
    vh = float(svg.height) if svg.height else 0.0
    reader = _Reader(tree, max(vw, vh, 1e-9))
    items = []
    for index, e in enumerate(elements):
        if isinstance(e, se.Group):
            reader.owners_of(e)
        elif isinstance(e, se.Shape):
            items.extend(reader.shape(e, index))
        elif isinstance(e, se.Text):
            items.extend(reader.text(e, index))
    reader.left_out.merge(tree.left_out)
    return vw, vh, items, reader.left_out
