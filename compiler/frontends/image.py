"""Picture front end: a PNG/JPEG becomes the job's target raster at the canvas resolution."""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from saypaint.compiler.frontends.canvas import CanvasOptions, make_canvas, parse_color, provenance_for, read_input
from saypaint.errors import SaypaintError
from saypaint.ir import Job
from saypaint.passes import PassContext


def decode_image(data: bytes, name: str, background: tuple[float, float, float]) -> Image.Image:
    """Decode fully (so truncated files fail here) and flatten any alpha onto the background."""
    try:
        img = Image.open(io.BytesIO(data))
        img.load()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise SaypaintError(f"{name} is not a readable image ({exc})",
                            "give an intact PNG or JPEG file") from None
    if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
        rgba = img.convert("RGBA")
        base = Image.new("RGBA", rgba.size, tuple(round(c * 255) for c in background) + (255,))
        img = Image.alpha_composite(base, rgba)
    return img.convert("RGB")


def target_raster(img: Image.Image, width: int, height: int) -> np.ndarray:
    """Resize with an anti-aliasing filter to the raster passes' resolution."""
    return np.asarray(img.resize((width, height), Image.Resampling.LANCZOS), dtype=np.uint8)


@dataclass(frozen=True)
class ImageOptions(CanvasOptions):
    pass


def image_frontend(path: Path, cfg: ImageOptions, ctx: PassContext) -> Job:
    """Picture → target raster, resized (anti-aliased) to the canvas raster resolution."""
    data = read_input(path)
    img = decode_image(data, path.name, parse_color(cfg.background, "background"))
    canvas = make_canvas(cfg, img.height / img.width)
    target = target_raster(img, canvas.raster_width, canvas.raster_height)
    ctx.log(f"target {img.width}×{img.height} px → {canvas.raster_width}×{canvas.raster_height} px")
    return Job(canvas=canvas, target=target, provenance=provenance_for(path, data, "image"))
