"""pydiffvg behind saypaint's renderer interface (``--set renderer=diffvg``), used when it imports.

diffvg draws open cubic paths with a hard, prefiltered edge: the ``brush`` profile only, one width
per path. Its ``stroke_width`` is half the full width, and its output is RGBA over transparent, so
the background is composited here.
"""
from __future__ import annotations

import torch

from saypaint.errors import SaypaintError


def available() -> bool:
    try:
        import pydiffvg  # noqa: F401
    except ImportError:
        return False
    return True


def render_diffvg(points, widths, colors, opacity, n_segments, height, width, background,
                  profile="brush", samples=16, seed=0):
    """Same signature and result as :func:`saypaint.compiler.render.strokes.render`."""
    try:
        import pydiffvg
    except ImportError:
        raise SaypaintError("the diffvg renderer was asked for but pydiffvg is not installed",
                            "install pydiffvg from its sources, or use --set renderer=saypaint") from None
    if profile != "brush":
        raise SaypaintError("diffvg draws only the brush profile", "use --set profile=brush with renderer=diffvg")
    pydiffvg.set_device(points.device)
    shapes, groups = [], []
    for i in range(points.shape[0]):
        k = int(n_segments[i])
        shapes.append(pydiffvg.Path(num_control_points=torch.full((k,), 2, dtype=torch.int32),
                                    points=points[i, :3 * k + 1].float(), stroke_width=widths[i].mean() * 0.5,
                                    is_closed=False))
        rgba = torch.cat([colors[i], opacity[i:i + 1]]).float()
        groups.append(pydiffvg.ShapeGroup(shape_ids=torch.tensor([i]), fill_color=None, stroke_color=rgba))
    args = pydiffvg.RenderFunction.serialize_scene(width, height, shapes, groups)
    img = pydiffvg.RenderFunction.apply(width, height, 2, 2, seed, None, *args)
    bg = torch.as_tensor(background, dtype=img.dtype, device=img.device)
    alpha = img[:, :, 3:4]
    return (img[:, :, :3] * alpha + bg * (1 - alpha)).to(points.dtype)
