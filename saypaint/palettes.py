"""Palette files: GIMP ``.gpl`` and JSON, plus the palettes saypaint ships.

GIMP palette::

    GIMP Palette
    Name: my cans
    # comment
    255 255 255	white
    20 20 20	black

JSON palette (colours as ``#rrggbb`` or 0–255 ``[r, g, b]``)::

    {"name": "my cans", "paints": [{"name": "white", "color": "#ffffff"},
                                    {"name": "black", "color": [20, 20, 20]}]}

A palette name without a suffix refers to a shipped palette (``default-24``, ``catalogue-200``).
"""
from __future__ import annotations

import json
import re
from importlib import resources
from pathlib import Path

from saypaint.errors import SaypaintError
from saypaint.job.ir import Paint, Palette

SHIPPED = ("default-24", "catalogue-200")
MAX_CANS = 24
MAX_CATALOGUE = 4096
_HEX = re.compile(r"^#?([0-9a-fA-F]{6})$")


def _bad(source: str, problem: str) -> SaypaintError:
    return SaypaintError(f"palette {source}: {problem}",
                         "fix the file (see the README's palette format) or use --palette default-24")


def _channel(source: str, where: str, value) -> float:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
        raise _bad(source, f"{where} has channel value {value!r}; channels are integers 0–255")
    return float(value) / 255.0


def _color(source: str, where: str, value) -> tuple[float, float, float]:
    if isinstance(value, str):
        m = _HEX.match(value.strip())
        if not m:
            raise _bad(source, f"{where} has colour {value!r}; write it as #rrggbb")
        h = m.group(1)
        return tuple(int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return tuple(_channel(source, where, v) for v in value)
    raise _bad(source, f"{where} has colour {value!r}; write it as #rrggbb or [r, g, b]")


def parse_gpl(text: str, source: str) -> tuple[str, list[tuple[str, tuple[float, float, float]]]]:
    lines = text.splitlines()
    if not lines or lines[0].strip() != "GIMP Palette":
        raise _bad(source, "does not start with the line 'GIMP Palette'")
    name, entries = Path(source).stem, []
    for number, line in enumerate(lines[1:], start=2):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith("Name:"):
            name = s[5:].strip() or name
            continue
        if s.startswith("Columns:"):
            continue
        parts = s.split(None, 3)
        if len(parts) < 3:
            raise _bad(source, f"line {number} is not 'R G B name': {s!r}")
        try:
            rgb = [int(p) for p in parts[:3]]
        except ValueError:
            raise _bad(source, f"line {number} has a non-integer channel: {s!r}") from None
        color = tuple(_channel(source, f"line {number}", v) for v in rgb)
        label = parts[3].strip() if len(parts) > 3 else "#%02x%02x%02x" % tuple(rgb)
        entries.append((label, color))
    return name, entries


def parse_json(text: str, source: str) -> tuple[str, list[tuple[str, tuple[float, float, float]]]]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _bad(source, f"is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise _bad(source, "is nested too deeply to be a palette") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("paints"), list):
        raise _bad(source, "needs an object with a 'paints' list")
    entries = []
    for i, p in enumerate(doc["paints"]):
        if not isinstance(p, dict) or not isinstance(p.get("name"), str) or "color" not in p:
            raise _bad(source, f"paint {i} needs 'name' (text) and 'color'")
        if not p["name"].strip():
            raise _bad(source, f"paint {i} has an empty name; every can needs one")
        entries.append((p["name"], _color(source, f"paint '{p['name']}'", p["color"])))
    return str(doc.get("name") or Path(source).stem), entries


def build_palette(name: str, entries, source: str, max_paints: int) -> Palette:
    if not entries:
        raise _bad(source, "has no colours")
    if len(entries) > max_paints:
        raise _bad(source, f"has {len(entries)} colours, more than the {max_paints} allowed here")
    names = [n for n, _ in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise _bad(source, f"repeats the name(s) {', '.join(dup)}")
    return Palette(paints=tuple(Paint(n, c) for n, c in entries), name=name)


def check_palette_option(spec: str, allow_free: bool = True, max_paints: int = MAX_CANS) -> None:
    """For a config's __post_init__: a palette option that cannot be loaded fails when the options
    are read, before any step runs ('free' allowed where the fit may leave colours free)."""
    if not (allow_free and spec == "free"):
        load_palette(spec, max_paints)


def load_palette(spec: str, max_paints: int = MAX_CANS, calibration: str = "") -> Palette:
    """A shipped palette by name, or a ``.gpl`` / ``.json`` file; with a ``calibration`` file, each
    can it measured in its colour as painted."""
    if calibration:
        from saypaint.calibrations import calibrated_palette
        return calibrated_palette(load_palette(spec, max_paints), calibration)
    if spec in SHIPPED:
        text = resources.files("saypaint").joinpath("data", f"{spec}.gpl").read_text(encoding="utf-8")
        name, entries = parse_gpl(text, spec)
        return build_palette(name, entries, spec, max(max_paints, len(entries)) if spec != "default-24"
                             else max_paints)
    path = Path(spec)
    if path.suffix.lower() not in (".gpl", ".json"):
        raise SaypaintError(f"unknown palette '{spec}'",
                            f"give a .gpl or .json file, or one of: {', '.join(SHIPPED)}")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SaypaintError(f"palette file not found: {path}", "check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SaypaintError(f"cannot read palette {path}: {exc}", "save it as UTF-8 text") from None
    parse = parse_gpl if path.suffix.lower() == ".gpl" else parse_json
    name, entries = parse(text, path.name)
    return build_palette(name, entries, path.name, max_paints)
