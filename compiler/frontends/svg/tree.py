"""An SVG's tree made plain before its shapes are read.

svgelements reads shapes, styles (CSS included), transforms and units well, but places a
``<symbol>`` without its viewport, multiplies no group opacity and runs a ``<text>``'s tspans
together. This pass over the XML fixes those first, so what svgelements reads is what a viewer
sees:

* ``<use>`` becomes a group with the use's transform and position and a copy of what it names;
  a ``<symbol>`` or nested ``<svg>`` gets its viewport (``viewBox`` mapped onto width × height as
  ``preserveAspectRatio`` says, clipped to it unless ``overflow`` is visible);
* a group's ``opacity`` moves onto the shapes inside it, multiplied down the tree
  (``data-saypaint-group-opacity``), since a spray film lies on the wall per shape;
* each line of a ``<text>`` (a tspan with its own x or y) becomes its own ``<text>``;
* what cannot be painted (pictures, foreign objects, references to other files) is taken out
  and counted by cause.

Entity declarations are refused before parsing: the file is data, and an entity can expand
without bound or reach outside it.
"""
from __future__ import annotations

import copy
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from saypaint.compiler.frontends.svg.left_out import LeftOut
from saypaint.errors import SaypaintError

SVG_NS = "http://www.w3.org/2000/svg"
XLINK_HREF = "{http://www.w3.org/1999/xlink}href"
GROUP_OPACITY = "data-saypaint-group-opacity"
CLIP_CHAIN = "data-saypaint-clips"
"""The clip keys an element is seen through, outermost first (``PlainTree.clip_keys``)."""
VIEWPORT_CLIP = "saypaint-viewport-"
MAX_DEPTH = 200
"""Deepest nesting (groups and ``<use>`` references together) read; deeper is a loop or an attack."""

NOT_DRAWN = {"defs", "symbol", "clipPath", "mask", "linearGradient", "radialGradient", "pattern", "marker",
             "title", "desc", "metadata", "script", "filter", "font", "font-face", "cursor", "view", "style"}
"""Elements that are never painted where they stand (``style`` is kept for its CSS)."""
SHAPES = {"path", "rect", "circle", "ellipse", "line", "polyline", "polygon"}
CONTAINERS = {"g", "a", "switch"}
_ENTITY = re.compile(rb"<!ENTITY", re.IGNORECASE)
_URL = re.compile(r"url\(\s*['\"]?#([^)'\"]+)['\"]?\s*\)")
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


@dataclass
class PlainTree:
    """The normalised document and the elements found by id in the original (gradients, clip paths)."""

    root: ET.Element
    ids: dict[str, ET.Element]
    left_out: LeftOut = field(default_factory=LeftOut)
    clip_keys: dict[str, tuple[str, str]] = field(default_factory=dict)
    """Clip key → (``clip-path`` or ``mask``, the id it names); the key's owner is the first
    element read that carries it, and the clip lies in that owner's user space."""

    def to_bytes(self) -> bytes:
        return ET.tostring(self.root)


def local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def style_of(el: ET.Element) -> dict[str, str]:
    """The element's ``style`` attribute as a property map."""
    out = {}
    for part in (el.get("style") or "").split(";"):
        key, colon, value = part.partition(":")
        if colon and key.strip():
            out[key.strip().lower()] = value.strip()
    return out


def prop(el: ET.Element, name: str) -> str | None:
    """A presentation property of the element itself: its style wins over its attribute."""
    return style_of(el).get(name, el.get(name))


def _set_style(el: ET.Element, props: dict[str, str]) -> None:
    if props:
        el.set("style", "; ".join(f"{k}: {v}" for k, v in props.items()))
    elif "style" in el.attrib:
        del el.attrib["style"]


def number(text: str | None, default: float = 0.0) -> float:
    """The first number of an attribute (lengths lose their unit: user units are assumed)."""
    if text is None:
        return default
    m = _NUMBER.search(text)
    return float(m.group()) if m else default


def href_of(el: ET.Element) -> str | None:
    return el.get(XLINK_HREF) or el.get("href")


def parse(data: bytes, name: str) -> ET.Element:
    """The document's root, parsed without entities."""
    if _ENTITY.search(data):
        raise SaypaintError(f"{name} declares XML entities, which saypaint does not expand",
                            "remove the <!ENTITY …> declarations from the file's DOCTYPE")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise SaypaintError(f"{name} is not a readable SVG file: {exc}",
                            "check that it is a well-formed SVG document") from None
    if local(root.tag) != "svg":
        raise SaypaintError(f"{name} is not a readable SVG file: its root element is not <svg>",
                            "check that it is a well-formed SVG document")
    return root


def viewport_transform(view_box: str | None, width: float, height: float, aspect: str | None) -> str:
    """The transform that maps ``viewBox`` onto a width × height viewport, as ``preserveAspectRatio`` says."""
    if not view_box:
        return ""
    nums = [float(v) for v in _NUMBER.findall(view_box)]
    if len(nums) != 4 or nums[2] <= 0 or nums[3] <= 0 or width <= 0 or height <= 0:
        return ""
    x0, y0, vw, vh = nums
    words = (aspect or "xMidYMid meet").split()
    align = words[0] if words else "xMidYMid"
    sx, sy = width / vw, height / vh
    if align != "none":
        s = max(sx, sy) if "slice" in words else min(sx, sy)
        sx = sy = s
    tx, ty = -x0 * sx, -y0 * sy
    if align != "none":
        spare_x, spare_y = width - vw * sx, height - vh * sy
        tx += {"xMin": 0.0, "xMid": 0.5, "xMax": 1.0}.get(align[:4], 0.5) * spare_x
        ty += {"YMin": 0.0, "YMid": 0.5, "YMax": 1.0}.get(align[4:8], 0.5) * spare_y
    return f"translate({tx:.10g},{ty:.10g}) scale({sx:.10g},{sy:.10g})"


class TooManyShapes(Exception):
    """The uses of the document place more shapes than its size check allowed."""


class _Normaliser:
    def __init__(self, ids: dict[str, ET.Element], max_shapes: int | None = None):
        self.ids = ids
        self.shapes, self.max_shapes = 0, max_shapes
        self.left_out = LeftOut()
        self.clip_keys: dict[str, tuple[str, str]] = {}
        self.chain: tuple[str, ...] = ()

    def children(self, el: ET.Element, opacity: float, depth: int, stack: tuple[str, ...]) -> list[ET.Element]:
        out = []
        for child in el:
            out.extend(self.element(child, opacity, depth + 1, stack))
        return out

    def new_clip(self, kind: str, ident: str) -> str:
        key = f"k{len(self.clip_keys) + 1}"
        self.clip_keys[key] = (kind, ident)
        return key

    def element(self, el: ET.Element, opacity: float, depth: int, stack: tuple[str, ...]) -> list[ET.Element]:
        """``el`` made plain, seen through the clips of ``self.chain`` and its own."""
        outer = self.chain
        own = []
        for kind in ("clip-path", "mask"):
            url = _URL.search(prop(el, kind) or "")
            if url:
                own.append(self.new_clip(kind, url.group(1)))
        self.chain = outer + tuple(own)
        try:
            out = self._element(el, opacity, depth, stack)
        finally:
            self.chain = outer
        if own:
            for made in out:
                self.mark(made, outer + tuple(own))
        return out

    def mark(self, made: ET.Element, chain: tuple[str, ...]) -> None:
        """The element as made, its clip references replaced by the chain of keys it is seen through."""
        for kind in ("clip-path", "mask"):
            made.attrib.pop(kind, None)
        props = style_of(made)
        if "clip-path" in props or "mask" in props:
            props.pop("clip-path", None)
            props.pop("mask", None)
            _set_style(made, props)
        made.set(CLIP_CHAIN, " ".join(chain))

    def _element(self, el: ET.Element, opacity: float, depth: int, stack: tuple[str, ...]) -> list[ET.Element]:
        tag = local(el.tag)
        if not tag:
            return []                                      # comments, processing instructions
        if depth > MAX_DEPTH:
            self.left_out.add("nesting", f"<{tag}>")
            return []
        if tag == "style":
            return [copy.deepcopy(el)]
        if tag == "defs":                                  # their CSS still styles the drawing
            return [copy.deepcopy(s) for s in el.iter() if local(s.tag) == "style"]
        if tag in NOT_DRAWN or not el.tag.startswith("{" + SVG_NS) and "}" in el.tag:
            return []                                      # definitions, and other tools' namespaces
        if prop(el, "display") == "none":
            return []
        if prop(el, "filter") not in (None, "none"):
            self.left_out.add("filter", label(el))
        if tag == "use":
            return self.use(el, opacity, depth, stack)
        if tag == "svg":
            return self.viewport(el, el, opacity, depth, stack, number(el.get("width"), -1),
                                 number(el.get("height"), -1))
        if tag == "image":
            self.left_out.add("image", label(el))
            return []
        if tag == "foreignObject":
            self.left_out.add("foreign object", label(el))
            return []
        if tag in SHAPES:
            return [self.leaf(el, opacity)] if tag != "path" or (el.get("d") or "").strip() else []
        if tag == "text":
            return self.text(el, opacity)
        if tag in CONTAINERS:
            group, own = self.shell(el)
            kids = self.children(el, opacity * own, depth, stack)
            if tag == "switch":
                kids = kids[:1]
            group.extend(kids)
            return [group]
        self.left_out.add("unsupported element", f"<{tag}>")
        return []

    def shell(self, el: ET.Element) -> tuple[ET.Element, float]:
        """A childless copy of a container without its own opacity, and that opacity."""
        group = ET.Element(f"{{{SVG_NS}}}g", {k: v for k, v in el.attrib.items() if k not in ("opacity", "id")})
        props = style_of(el)
        own = number(props.pop("opacity", el.get("opacity")), 1.0)
        _set_style(group, props)
        return group, max(0.0, min(1.0, own))

    def count(self) -> None:
        self.shapes += 1
        if self.max_shapes is not None and self.shapes > self.max_shapes:
            raise TooManyShapes

    def leaf(self, el: ET.Element, opacity: float) -> ET.Element:
        self.count()
        out = copy.deepcopy(el)
        if opacity < 1.0:
            out.set(GROUP_OPACITY, f"{opacity:.6g}")
        return out

    def use(self, el: ET.Element, opacity: float, depth: int, stack: tuple[str, ...]) -> list[ET.Element]:
        ref = href_of(el) or ""
        if not ref.startswith("#"):
            self.left_out.add("external reference", ref[:60] or label(el))
            return []
        target = self.ids.get(ref[1:])
        if target is None or ref[1:] in stack:
            self.left_out.add("missing reference" if target is None else "reference loop", ref[:60])
            return []
        group, own = self.shell(el)
        for key in ("x", "y", "width", "height", "href", XLINK_HREF):
            group.attrib.pop(key, None)
        x, y = number(el.get("x")), number(el.get("y"))
        group.set("transform", f"{el.get('transform', '')} translate({x:.10g},{y:.10g})".strip())
        stack = stack + (ref[1:],)
        kind = local(target.tag)
        if kind in ("symbol", "svg"):
            w = number(el.get("width"), -1) if el.get("width") else number(target.get("width"), -1)
            h = number(el.get("height"), -1) if el.get("height") else number(target.get("height"), -1)
            inner = ET.Element(target.tag, {k: v for k, v in target.attrib.items() if k not in ("x", "y", "id")})
            group.extend(self.viewport(inner, target, opacity * own, depth, stack, w, h))
        else:
            placed = copy.deepcopy(target)
            placed.attrib.pop("id", None)
            group.extend(self.element(placed, opacity * own, depth + 1, stack))
        return [group]

    def viewport(self, el: ET.Element, source: ET.Element, opacity: float, depth: int, stack: tuple[str, ...],
                 width: float, height: float) -> list[ET.Element]:
        """A symbol's or nested svg's content in its viewport (width, height < 0: its viewBox's own size)."""
        box = [float(v) for v in _NUMBER.findall(source.get("viewBox") or "")]
        if width < 0:
            width = box[2] if len(box) == 4 else 0.0
        if height < 0:
            height = box[3] if len(box) == 4 else 0.0
        outer, own = self.shell(el)
        for key in ("x", "y", "width", "height", "viewBox", "preserveAspectRatio", "overflow",
                    "version", "baseProfile"):
            outer.attrib.pop(key, None)
        outer.tag = f"{{{SVG_NS}}}g"
        if el is source and local(el.tag) == "svg":      # a nested svg sits at its own x, y
            outer.set("transform", f"translate({number(el.get('x')):.10g},{number(el.get('y')):.10g})")
        chain = self.chain
        if prop(source, "overflow") not in ("visible", "auto") and width > 0 and height > 0:
            ident = f"{VIEWPORT_CLIP}{len(self.clip_keys) + 1}"
            clip = ET.Element(f"{{{SVG_NS}}}clipPath", {"id": ident})
            clip.append(ET.Element(f"{{{SVG_NS}}}rect", {"x": "0", "y": "0", "width": f"{width:.10g}",
                                                          "height": f"{height:.10g}"}))
            self.ids[ident] = clip
            self.chain = chain + (self.new_clip("clip-path", ident),)
            self.mark(outer, self.chain)
        inner = ET.SubElement(outer, f"{{{SVG_NS}}}g")
        mapping = viewport_transform(source.get("viewBox"), width, height, source.get("preserveAspectRatio"))
        if mapping:
            inner.set("transform", mapping)
        try:
            inner.extend(self.children(source, opacity * own, depth, stack))
        finally:
            self.chain = chain
        return [outer]

    def text(self, el: ET.Element, opacity: float) -> list[ET.Element]:
        """A ``<text>`` as a group of one ``<text>`` per line, each at its own x, y."""
        group, own = self.shell(el)
        for key in ("x", "y", "dx", "dy", "textLength", "lengthAdjust"):
            group.attrib.pop(key, None)
        x, y = number(el.get("x")) + number(el.get("dx")), number(el.get("y")) + number(el.get("dy"))
        lines: list[tuple[float, float, dict, str]] = []
        current = [x, y, {}, el.text or ""]

        def flush():
            if current[3].strip():
                lines.append(tuple(current))

        for span in el:
            if local(span.tag) in ("tspan", "a"):
                if any(span.get(k) is not None for k in ("x", "y", "dy")):
                    flush()
                    sx = number(span.get("x"), current[0]) + number(span.get("dx"))
                    sy = number(span.get("y"), current[1]) + number(span.get("dy"))
                    attrs = {k: v for k, v in span.attrib.items() if k not in ("x", "y", "dx", "dy", "id")}
                    current[:] = [sx, sy, attrs, "".join(span.itertext())]
                else:
                    current[3] += "".join(span.itertext())
            if span.tail:
                current[3] += span.tail
        flush()
        for lx, ly, attrs, words in lines:
            self.count()
            line = ET.SubElement(group, f"{{{SVG_NS}}}text", {**attrs, "x": f"{lx:.10g}", "y": f"{ly:.10g}"})
            line.text = " ".join(words.split())
            if opacity * own < 1.0:
                line.set(GROUP_OPACITY, f"{opacity * own:.6g}")
        return [group]


def label(el: ET.Element) -> str:
    ident = el.get("id")
    return f"<{local(el.tag)} id=\"{ident}\">" if ident else f"<{local(el.tag)}>"


def plain_children(el: ET.Element, ids: dict[str, ET.Element]) -> list[ET.Element]:
    """The children of a definition (a clip path's, a mask's) made plain as the document's are."""
    norm = _Normaliser(ids)
    return [made for child in el for made in norm.element(child, 1.0, 1, ())]


def plain_tree(data: bytes, name: str, max_shapes: int | None = None) -> PlainTree:
    """The document with uses placed, viewports mapped, group opacity moved to shapes and text split
    into lines; what cannot be painted counted in ``left_out``. More than ``max_shapes`` shapes placed
    (uses of uses multiply) is refused."""
    root = parse(data, name)
    norm = _Normaliser({el.get("id"): el for el in root.iter() if el.get("id")}, max_shapes)
    out, own = norm.shell(root)                    # the root's own opacity moves onto every shape
    out.tag = f"{{{SVG_NS}}}svg"
    for child in root:
        if local(child.tag) == "style":
            out.append(copy.deepcopy(child))
    try:
        for child in root:
            if local(child.tag) != "style":
                out.extend(norm.element(child, own, 1, ()))
    except TooManyShapes:
        raise SaypaintError(f"{name} places more than {max_shapes} shapes through <use> and <symbol>",
                            "simplify the drawing, or raise the limit with --set svg.max_segments=N") from None
    return PlainTree(root=out, ids=norm.ids, left_out=norm.left_out, clip_keys=norm.clip_keys)
