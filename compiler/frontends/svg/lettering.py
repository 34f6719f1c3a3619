"""Text lines as paths a spray can paints: single-stroke lettering (Hershey) or the font's outlines.

Outline glyphs at a usual text size are thinner than a spray line, so by default a line of text
is lettered with a Hershey single-stroke font (``hershey-fonts``) at the line's size, anchor and
transform. With a font file (TrueType/OpenType, read by fontTools) the glyphs' own outlines can
be painted as filled shapes instead (``svg.text=outline``), or where they are wide enough
(``auto``). Glyphs are placed by their advance widths (no kerning or shaping).
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import svgelements as se

from saypaint.errors import SaypaintError

HERSHEY_FONT = "futural"
"""Hershey's simplex Roman: one stroke per line of a letter, as a sign writer paints."""
HERSHEY_CAP = 21.0
"""Hershey units from the cap line (−12) to the base line (9)."""
HERSHEY_BASE = 9.0
CAP_HEIGHT_EM = 0.7
"""A Latin font's capitals stand about this much of its size (the em) high."""


@functools.cache
def _hershey():
    from HersheyFonts import HersheyFonts
    font = HersheyFonts()
    font.load_default_font(HERSHEY_FONT)
    return font


def _place(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    return points @ transform[:2, :2].T + transform[:2, 2]


def _anchor_shift(anchor: str, advance: float) -> float:
    return {"middle": 0.5, "end": 1.0}.get(anchor, 0.0) * advance


def single_stroke(text: str, origin: tuple[float, float], size: float, anchor: str,
                  transform: np.ndarray) -> list[np.ndarray]:
    """Hershey polylines (each n × 2, in the drawing's user units) lettering ``text`` with its base
    line at ``origin``, capitals CAP_HEIGHT_EM × ``size`` high."""
    font = _hershey()
    scale = size * CAP_HEIGHT_EM / HERSHEY_CAP
    advance = sum(g.char_width for g in font.glyphs_for_text(text))
    shift = _anchor_shift(anchor, advance)
    out = []
    for stroke in font.strokes_for_text(text):
        pts = np.asarray(stroke, dtype=float)
        local = np.c_[origin[0] + (pts[:, 0] - shift) * scale, origin[1] + (pts[:, 1] - HERSHEY_BASE) * scale]
        out.append(_place(local, transform))
    return out


def cap_height(size: float, transform: np.ndarray) -> float:
    """How tall the line's capitals stand in the drawing's user units (its transform's scale included)."""
    return size * CAP_HEIGHT_EM * float(np.sqrt(abs(np.linalg.det(transform[:2, :2]))))


@functools.cache
def _font(path: str):
    from fontTools.ttLib import TTFont
    from fontTools.ttLib.ttFont import TTLibError
    try:
        return TTFont(path, lazy=True)
    except (OSError, TTLibError) as exc:
        raise SaypaintError(f"cannot read the font file {Path(path).name}: {exc}",
                            "give a TrueType or OpenType font with --set svg.font_file=FONT.ttf") from None


def outline(text: str, origin: tuple[float, float], size: float, anchor: str, transform: np.ndarray,
            font_file: str) -> tuple[list[list[se.Path]], int]:
    """The glyph outlines of ``text`` in ``font_file``, one list of svgelements paths per glyph (user
    units), and how many characters the font has no glyph for."""
    from fontTools.pens.svgPathPen import SVGPathPen
    font = _font(font_file)
    cmap = font.getBestCmap() or {}
    glyphs = font.getGlyphSet()
    per_em = float(font["head"].unitsPerEm)
    scale = size / per_em
    names, missing = [], 0
    for ch in text:
        name = cmap.get(ord(ch))
        if name is None:
            missing += ch.strip() != ""
            name = ".notdef" if ch.strip() == "" and ".notdef" in glyphs else None
        names.append(name)
    advance = sum(glyphs[n].width for n in names if n is not None)
    x = -_anchor_shift(anchor, advance)
    out = []
    m = se.Matrix(transform[0, 0], transform[1, 0], transform[0, 1], transform[1, 1], transform[0, 2],
                  transform[1, 2])
    for name in names:
        if name is None:
            continue
        pen = SVGPathPen(glyphs)
        glyphs[name].draw(pen)
        d = pen.getCommands()
        if d:
            place = se.Matrix(scale, 0, 0, -scale, origin[0] + x * scale, origin[1]) * m
            out.append([se.Path(d, transform=place)])
        x += glyphs[name].width
    return out, missing
