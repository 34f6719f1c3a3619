"""Deterministic picture encoding for job files, programs and the CLI."""
from __future__ import annotations

import io

import numpy as np
from PIL import Image


def to_uint8(img: np.ndarray) -> np.ndarray:
    """[0, 1] floats → uint8, rounded to nearest."""
    return np.clip(np.round(np.asarray(img) * 255.0), 0, 255).astype(np.uint8)


def png_bytes(img: np.ndarray) -> bytes:
    """Deterministic PNG encoding of an H×W×3 uint8 or [0, 1] float image."""
    arr = img if img.dtype == np.uint8 else to_uint8(img)
    buf = io.BytesIO()
    Image.fromarray(arr, "RGB").save(buf, format="PNG", optimize=False, compress_level=6)
    return buf.getvalue()


def gif_bytes(frames: list[np.ndarray], frame_ms: int) -> bytes:
    """An endlessly looping GIF of [0, 1] float frames."""
    images = [Image.fromarray(to_uint8(fr)) for fr in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=frame_ms, loop=0)
    return buf.getvalue()
