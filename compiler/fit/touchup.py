"""``touchup`` pass: extra strokes fitted over a photo of the painted canvas, so that the painting
comes nearer its target.

The renderer starts from the photographed canvas (``calibrate.painting_photo``: rectified by the
markers, its light taken out), not from the bare one, and the strokes are fitted as ``vectorize``
fits them — Bézier strokes with the spray cross-section, each can's colour, the widths and films
the job's cap can lay — to the job's own target, but longer and wider at the start (a mis-set
cap leaves whole areas light, not only edges). Under the markers nothing is fitted (the target
stands in for the photo there). The job's strokes become the touch-up's, in painting order;
``order``, ``time`` and the back ends follow as for any job, and the sim paints them over the
photo (``sim.over``).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from saypaint.compiler.fit.config import TouchupConfig, VectorizeConfig
from saypaint.compiler.fit.initial import image_strokes
from saypaint.compiler.fit.params import to_ir_strokes
from saypaint.compiler.fit.raster import final_mse, fit_strokes
from saypaint.compiler.fit.vectorize import bezier_settings, target_tensor
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.passes import PassContext, logged_number

PHOTO_MSE_LOGGED = "the photo's MSE against the target"


def _names(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def touchup_pass(job: Job, cfg: TouchupConfig, ctx: PassContext) -> Job:
    """Extra strokes, in the job's cans, fitted over a photo of its painted canvas towards its target."""
    from saypaint.compiler.calibrate.painting_photo import painting_photo
    if not _names(cfg.photos):
        raise SaypaintError("touchup needs a photo of the painted canvas", "give touchup.photos=PHOTO")
    if job.target is None or job.palette is None or job.motion is None:
        raise SaypaintError("touchup needs the compiled job of the painting (its target, cans and cap)",
                            "give the job file the painting was compiled to")
    photo = painting_photo(job, _names(cfg.photos), _names(cfg.bare))
    target = target_tensor(job, ctx.device)
    usable = torch.as_tensor(photo.usable, device=ctx.device)[..., None]
    background = torch.where(usable, torch.as_tensor(photo.image, dtype=torch.float32, device=ctx.device), target)
    vcfg = VectorizeConfig(strokes=cfg.strokes, iterations=cfg.iterations, segments=cfg.segments,
                           min_width_m=cfg.min_width_m,
                           max_width_m=cfg.max_width_m, can_runs=cfg.can_runs)
    settings, widths = bezier_settings(job, vcfg, ctx, job.palette)
    width_px = float(np.sqrt(settings.min_width_px * settings.max_width_px))
    h, w = target.shape[:2]
    length_px = cfg.start_length * math.hypot(h, w) / math.sqrt(2)
    before = float(((photo.image - target.cpu().numpy()) ** 2)[photo.usable].mean())
    fits = []
    for start in range(cfg.starts):
        gen = torch.Generator().manual_seed(ctx.step_seed(f"start {start}"))
        params = image_strokes(target, background, cfg.strokes, vcfg.segments, width_px, length_px, gen,
                               vcfg.profile)
        params, _ = fit_strokes(params, target, background, settings,
                                progress=lambda it: ctx.progress(it, total=cfg.iterations, desc="touchup"))
        fits.append((final_mse(params, target, background, settings), start, params))
    after, _, params = min(fits, key=lambda f: f[:2])
    ctx.log(f"{PHOTO_MSE_LOGGED} {before:.5f} (markers left out); {params.count} touch-up strokes fitted over it: "
            f"the fit's MSE {after:.5f} (the best of {cfg.starts} starts: "
            f"{', '.join(f'{f[0]:.5f}' for f in fits)})")
    strokes = tuple(dataclasses.replace(s, widths=np.clip(s.widths, *widths))
                    for s in to_ir_strokes(params, job.canvas, job.palette))
    return job.replace(strokes=strokes, plan=None, trajectory=None, joint_trajectory=None, stations=None)


def logged_photo_mse(job: Job) -> float | None:
    """The photo's MSE against the target that the last touch-up logged."""
    return logged_number(job, "touchup", PHOTO_MSE_LOGGED)


def over_photo_mse(result) -> float | None:
    """The MSE against the target of the sim's painting (``painting.png``, painted over the photo)
    of a touch-up step's result, the markers left out; None where the sim did not run."""
    from PIL import Image

    from saypaint.compiler.calibrate.sheet_calibration import marker_mask
    data = result.files.get("painting.png")
    if data is None:
        return None
    import io
    painting = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64) / 255.0
    job = result.job
    target = np.asarray(Image.fromarray(job.target).resize(painting.shape[1::-1], Image.Resampling.LANCZOS),
                        dtype=np.float64) / 255.0
    usable = marker_mask(job.canvas, painting.shape[1] / job.canvas.raster_width)
    return float(((painting - target) ** 2)[usable].mean())
