"""Picture front end: a PNG/JPEG becomes the job's target raster at the canvas resolution."""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from saypaint.compiler.frontends.canvas import CanvasOptions, make_canvas, parse_color, provenance_for, read_input
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.options import check_range, option
from saypaint.passes import PassContext

MAX_MEGAPIXELS = 100.0
"""Largest picture decoded by default (millions of pixels): about 400 MB as RGBA."""


def decode_image(data: bytes, name: str, background: tuple[float, float, float],
                 max_megapixels: float = MAX_MEGAPIXELS) -> Image.Image:
    """Decode fully (so truncated files fail here), refusing a picture larger than
    ``max_megapixels`` before its pixels are decompressed; turn it as its EXIF orientation says (as
    a viewer shows it) and bring its colours to sRGB from an embedded profile; flatten any alpha onto
    the background and bring every mode (16-bit and 32-bit grey, float, palette, CMYK) to 8-bit RGB
    by its own range."""
    pillow_limit = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None        # the size is checked here, against the option, before decoding
    try:
        img = Image.open(io.BytesIO(data))
        if img.width * img.height > max_megapixels * 1e6:
            raise SaypaintError(f"{name} is {img.width}×{img.height} pixels, more than the "
                                f"{max_megapixels:g} million saypaint decodes",
                                "shrink the picture, or raise the limit with --set image.max_megapixels=N")
        img.load()
        img = ImageOps.exif_transpose(img)
    except Image.DecompressionBombError as exc:
        raise SaypaintError(f"{name} is too large to decode safely ({exc})",
                            "shrink the picture, or raise the limit with --set image.max_megapixels=N") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise SaypaintError(f"{name} is not a readable image ({exc})",
                            "give an intact PNG or JPEG file") from None
    finally:
        Image.MAX_IMAGE_PIXELS = pillow_limit
    img = in_srgb(img, name)
    if img.mode.startswith("I") or img.mode == "F":
        img = Image.fromarray(_grey_to_8bit(img), "L")
    if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
        rgba = img.convert("RGBA")
        base = Image.new("RGBA", rgba.size, tuple(round(c * 255) for c in background) + (255,))
        img = Image.alpha_composite(base, rgba)
    return img.convert("RGB")


def in_srgb(img: Image.Image, name: str) -> Image.Image:
    """The picture's colours in sRGB (what the renderer and the cans' colours are in), converted
    from its embedded colour profile (a phone's Display P3, a camera's Adobe RGB) where it has one."""
    icc = img.info.get("icc_profile")
    if not icc or img.mode not in ("RGB", "RGBA", "L", "LA", "CMYK"):
        return img
    from PIL import ImageCms
    alpha = img.getchannel("A") if img.mode in ("RGBA", "LA") else None
    base = img.convert("RGB" if img.mode == "RGBA" else "L" if img.mode == "LA" else img.mode)
    try:
        out = ImageCms.profileToProfile(base, ImageCms.ImageCmsProfile(io.BytesIO(icc)),
                                        ImageCms.createProfile("sRGB"), outputMode="RGB")
    except (ImageCms.PyCMSError, OSError, ValueError) as exc:
        raise SaypaintError(f"{name}'s embedded colour profile cannot be used ({str(exc).strip() or 'unreadable'})",
                            "save the picture in sRGB, or without a colour profile") from None
    if alpha is not None:
        out.putalpha(alpha)
    return out


def _grey_to_8bit(img: Image.Image) -> np.ndarray:
    """16-bit, 32-bit integer and float grey to 8 bits: 16-bit modes by their full range, 32-bit
    integers by 16 bits when they fit (PNG's 16-bit grey) else by their own maximum, floats as
    [0, 1]."""
    arr = np.asarray(img, dtype=np.float64)
    if img.mode == "F":
        scaled = arr * 255.0
    elif img.mode.startswith("I;16") or arr.max(initial=0) <= 65535:
        scaled = arr / 257.0
    else:
        scaled = arr * (255.0 / arr.max())
    return np.clip(np.round(scaled), 0, 255).astype(np.uint8)


def target_raster(img: Image.Image, width: int, height: int) -> np.ndarray:
    """Resize with an anti-aliasing filter to the raster passes' resolution."""
    return np.asarray(img.resize((width, height), Image.Resampling.LANCZOS), dtype=np.uint8)


@dataclass(frozen=True)
class ImageOptions(CanvasOptions):
    max_megapixels: float = option(MAX_MEGAPIXELS, "largest picture decoded (millions of pixels)")

    def __post_init__(self):
        super().__post_init__()
        check_range("max_megapixels", self.max_megapixels, 0, 10_000, lo_open=True)


def image_frontend(path: Path, cfg: ImageOptions, ctx: PassContext) -> Job:
    """Picture → target raster, resized (anti-aliased) to the canvas raster resolution."""
    data = read_input(path)
    img = decode_image(data, path.name, parse_color(cfg.background, "background"), cfg.max_megapixels)
    canvas = make_canvas(cfg, img.height / img.width)
    target = target_raster(img, canvas.raster_width, canvas.raster_height)
    ctx.log(f"target {img.width}×{img.height} px → {canvas.raster_width}×{canvas.raster_height} px")
    return Job(canvas=canvas, target=target, provenance=provenance_for(path, data, "image"))
