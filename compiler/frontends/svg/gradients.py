"""SVG gradients: where each colour lies, so a fill can be painted as bands of it.

A gradient is read with its ``href`` chain (Inkscape keeps the stops in one gradient and the
geometry in another), its units (``objectBoundingBox`` maps onto the shape's own box), its
``gradientTransform`` and the shape's transform, into one affine map from gradient space to
the canvas. Linear gradients vary along one direction, so their bands are straight; radial
ones (focus taken at the centre) vary with the distance from the centre, so their bands are rings.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import svgelements as se

from saypaint.compiler.frontends.svg.tree import href_of, local, number, prop

MAX_HREF_CHAIN = 16


@dataclass(frozen=True)
class Gradient:
    kind: str                       # "linear" or "radial"
    to_canvas: np.ndarray           # 3×3: gradient space → the coordinates the shape is in
    start: np.ndarray               # linear: (x1, y1); radial: the centre
    end: np.ndarray                 # linear: (x2, y2); radial: (r, 0)
    offsets: np.ndarray
    colours: np.ndarray             # (n, 3) sRGB in [0, 1]
    alphas: np.ndarray
    spread: str = "pad"

    def mapped(self, matrix: np.ndarray) -> Gradient:
        """The same gradient after the shape's coordinates are mapped by ``matrix`` (3×3)."""
        return Gradient(self.kind, matrix @ self.to_canvas, self.start, self.end, self.offsets, self.colours,
                        self.alphas, self.spread)

    def _to_gradient(self, points: np.ndarray) -> np.ndarray:
        inv = np.linalg.inv(self.to_canvas)
        pts = np.c_[points, np.ones(len(points))] @ inv.T
        return pts[:, :2]

    def t(self, points: np.ndarray) -> np.ndarray:
        """Where along the gradient (0 at its start, 1 at its end) each canvas point lies, before spreading."""
        g = self._to_gradient(np.atleast_2d(points))
        if self.kind == "linear":
            d = self.end - self.start
            return (g - self.start) @ d / max(float(d @ d), 1e-300)
        return np.linalg.norm(g - self.start, axis=1) / max(float(self.end[0]), 1e-300)

    def colour(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (n, 3), alpha (n,)) at positions ``t``, spread as the gradient says."""
        t = np.asarray(t, dtype=float)
        if self.spread == "repeat":
            t = t - np.floor(t)
        elif self.spread == "reflect":
            t = 1 - np.abs((t % 2) - 1)
        t = np.clip(t, 0, 1)
        rgb = np.stack([np.interp(t, self.offsets, self.colours[:, c]) for c in range(3)], axis=1)
        return rgb, np.interp(t, self.offsets, self.alphas)

    def scale(self) -> float:
        """How many canvas units one gradient-space unit spans (the map's mean scale)."""
        return float(np.sqrt(abs(np.linalg.det(self.to_canvas[:2, :2]))))


def _matrix(text: str | None) -> np.ndarray:
    m = se.Matrix(text) if text else se.Matrix()
    return np.array([[m.a, m.c, m.e], [m.b, m.d, m.f], [0.0, 0.0, 1.0]])


def _chain(el: ET.Element, ids: dict[str, ET.Element]) -> list[ET.Element]:
    out = [el]
    while len(out) < MAX_HREF_CHAIN:
        ref = href_of(out[-1]) or ""
        nxt = ids.get(ref[1:]) if ref.startswith("#") else None
        if nxt is None or nxt in out or local(nxt.tag) not in ("linearGradient", "radialGradient"):
            break
        out.append(nxt)
    return out


def _attr(chain: list[ET.Element], name: str) -> str | None:
    for el in chain:
        if el.get(name) is not None:
            return el.get(name)
    return None


def _length(text: str | None, default: float, box: float) -> float:
    """A gradient coordinate: a percentage is of the box (1 in bounding-box units)."""
    if text is None:
        return default
    text = text.strip()
    if text.endswith("%"):
        return number(text) / 100.0 * box
    return number(text, default)


def _stops(chain: list[ET.Element]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    for el in chain:
        stops = [s for s in el if local(s.tag) == "stop"]
        if not stops:
            continue
        offsets, colours, alphas, last = [], [], [], 0.0
        for s in stops:
            off = s.get("offset", "0").strip()
            o = number(off) / 100.0 if off.endswith("%") else number(off)
            last = max(last, min(1.0, max(0.0, o)))          # offsets never go back
            c = se.Color(prop(s, "stop-color") or "black")
            a = number(prop(s, "stop-opacity"), 1.0)
            offsets.append(last)
            colours.append((c.red / 255, c.green / 255, c.blue / 255) if c.value is not None else (0, 0, 0))
            alphas.append(max(0.0, min(1.0, a)) * (c.alpha / 255 if c.value is not None else 1.0))
        return np.array(offsets), np.array(colours, dtype=float), np.array(alphas)
    return None


def read_gradient(el: ET.Element, ids: dict[str, ET.Element], bbox: tuple[float, float, float, float],
                  transform: np.ndarray) -> Gradient | None:
    """The gradient ``el`` names for a shape with (untransformed) ``bbox`` and ``transform`` (3×3);
    None when it has no stops (nothing is painted, as in a browser)."""
    chain = _chain(el, ids)
    stops = _stops(chain)
    if stops is None:
        return None
    units = _attr(chain, "gradientUnits") or "objectBoundingBox"
    bounding = units != "userSpaceOnUse"
    x0, y0, x1, y1 = bbox
    box = np.eye(3)
    if bounding:
        box = np.array([[max(x1 - x0, 1e-12), 0, x0], [0, max(y1 - y0, 1e-12), y0], [0, 0, 1.0]])
    w = 1.0 if bounding else max(x1 - x0, 1e-12)
    h = 1.0 if bounding else max(y1 - y0, 1e-12)
    kind = "linear" if local(el.tag) == "linearGradient" else "radial"
    if kind == "linear":
        start = np.array([_length(_attr(chain, "x1"), 0.0, w), _length(_attr(chain, "y1"), 0.0, h)])
        end = np.array([_length(_attr(chain, "x2"), w, w), _length(_attr(chain, "y2"), 0.0, h)])
    else:
        start = np.array([_length(_attr(chain, "cx"), 0.5 * w, w), _length(_attr(chain, "cy"), 0.5 * h, h)])
        end = np.array([_length(_attr(chain, "r"), 0.5 * min(w, h), min(w, h)), 0.0])
    offsets, colours, alphas = stops
    spread = _attr(chain, "spreadMethod") or "pad"
    to_user = transform @ box @ _matrix(_attr(chain, "gradientTransform"))
    return Gradient(kind, to_user, start, end, offsets, colours, alphas, spread)
