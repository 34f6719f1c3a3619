"""Canvas options shared by every front end, and the helpers that turn them into a Canvas."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from PIL import ImageColor

from saypaint.errors import SaypaintError
from saypaint.job.ir import MAX_RASTER_SIDE, Canvas, InputRecord, Provenance
from saypaint.options import check_range, option

MAX_CANVAS_M = 1000.0
"""Widest canvas a job may have (m): a wall larger than any robot paints."""

VERSIONED_PACKAGES = ("saypaint", "numpy", "scipy", "torch", "scikit-image", "pillow", "svgelements", "shapely",
                      "hershey-fonts", "fonttools", "mcap")


@dataclass(frozen=True)
class CanvasOptions:
    width_m: float = option(0.6, "canvas width in metres (0.6 m: within a UR5's reach)")
    height_m: float = option(0.0, "canvas height in metres; 0 keeps the input's aspect ratio")
    raster: int = option(256, "raster width in pixels used by raster passes (height follows the aspect)")
    background: str = option("#ffffff", "canvas colour (CSS colour: name, #rrggbb, rgb(...))")

    def __post_init__(self):
        check_range("width_m", self.width_m, 0, MAX_CANVAS_M, lo_open=True)
        check_range("height_m", self.height_m, 0, MAX_CANVAS_M)
        check_range("raster", self.raster, 1, MAX_RASTER_SIDE)
        parse_color(self.background, "background")


def parse_color(text: str, name: str) -> tuple[float, float, float]:
    try:
        rgb = ImageColor.getrgb(text)
    except ValueError:
        raise SaypaintError(f"option '{name}' is not a colour: {text!r}",
                            "use a CSS colour such as white, #f0e0d0 or rgb(240,224,208)") from None
    return tuple(c / 255.0 for c in rgb[:3])


def make_canvas(opts: CanvasOptions, aspect_h_over_w: float) -> Canvas:
    """A canvas of the configured size; a zero height follows the input's aspect ratio."""
    height = opts.height_m if opts.height_m > 0 else opts.width_m * aspect_h_over_w
    raster_h = max(1, round(opts.raster * height / opts.width_m))
    if raster_h > MAX_RASTER_SIDE:
        raise SaypaintError(f"the canvas raster would be {opts.raster}×{raster_h} pixels",
                            f"lower --set raster so both sides stay ≤ {MAX_RASTER_SIDE}")
    return Canvas(width_m=opts.width_m, height_m=height, background=parse_color(opts.background, "background"),
                  raster_width=opts.raster, raster_height=raster_h)


def package_versions() -> dict[str, str]:
    out = {}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def provenance_for(path: Path, data: bytes, kind: str, left_out: dict[str, int] | None = None) -> Provenance:
    record = InputRecord(path=path.name, sha256=hashlib.sha256(data).hexdigest(), kind=kind, left_out=left_out or {})
    return Provenance(inputs=(record,), versions=package_versions())


def read_input(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise SaypaintError(f"input file not found: {path}", "check the path") from None
    except OSError as exc:
        raise SaypaintError(f"cannot read {path}: {exc.strerror}", "check the file's permissions") from None
