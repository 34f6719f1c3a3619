"""Job-file channels for the raster and stroke stages: target, preview render, strokes in 3-D."""
from __future__ import annotations

import io

import numpy as np
from PIL import Image

from saypaint import foxglove
from saypaint.ir import Job
from saypaint.mcapio import CANVAS_FRAME, Topic, register_topics

from .renderer import render_strokes, to_uint8

PREVIEW_PROFILE = "spray"


def png_bytes(img: np.ndarray) -> bytes:
    """Deterministic PNG encoding of an H×W×3 uint8 or [0, 1] float image."""
    arr = img if img.dtype == np.uint8 else to_uint8(img)
    buf = io.BytesIO()
    Image.fromarray(arr, "RGB").save(buf, format="PNG", optimize=False, compress_level=6)
    return buf.getvalue()


@register_topics("images")
def image_topics(job: Job) -> list[Topic]:
    topics = []
    if job.target is not None:
        topics.append(Topic("/saypaint/target", "foxglove.CompressedImage",
                            [(0, foxglove.compressed_image(png_bytes(job.target), CANVAS_FRAME))]))
    if job.strokes:
        order = job.plan.order if job.plan is not None else None
        img = render_strokes(job.strokes, job.canvas, order=order, profile=PREVIEW_PROFILE)
        topics.append(Topic("/saypaint/preview", "foxglove.CompressedImage",
                            [(0, foxglove.compressed_image(png_bytes(img), CANVAS_FRAME))]))
    return topics


@register_topics("strokes")
def stroke_topics(job: Job) -> list[Topic]:
    """All strokes as line strips on the canvas plane (z = 0), in painting order."""
    if not job.strokes:
        return []
    order = job.plan.order if job.plan is not None else range(len(job.strokes))
    lines = []
    for rank, i in enumerate(order):
        s = job.strokes[i]
        pts = s.sample()
        xyz = np.column_stack([pts, np.full(len(pts), 1e-5 * rank)])  # later strokes drawn on top
        lines.append(foxglove.line_strip(xyz, float(np.mean(s.widths)), s.color, s.opacity))
    ent = foxglove.entity("strokes", CANVAS_FRAME, lines=lines, metadata={"count": str(len(lines))})
    border = np.array([[0, 0, 0], [job.canvas.width_m, 0, 0], [job.canvas.width_m, job.canvas.height_m, 0],
                       [0, job.canvas.height_m, 0], [0, 0, 0]], dtype=np.float64)
    frame = foxglove.entity("canvas", CANVAS_FRAME,
                            lines=[foxglove.line_strip(border, 0.003, (0.5, 0.5, 0.5))])
    return [Topic("/saypaint/strokes", "foxglove.SceneUpdate", [(0, foxglove.scene_update([frame, ent]))])]
