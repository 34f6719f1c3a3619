"""A photo of a painted canvas on the job's raster, its light taken out: what a touch-up paints over.

The canvas carries the same four markers as the test sheet, so the photo is rectified as the
sheet's is. Its light is measured on bare canvas: on a photo of the canvas before it was painted,
taken from the same place under the same lamps (``bare``), or else on the canvas the job leaves
unpainted (where its sim lays no film), which a painting that covers its canvas does not have.
Several photos of the painting are averaged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.compiler.calibrate.exposure import LEAST_SHARE, light_field
from saypaint.compiler.calibrate.photo_checks import check_brightness, check_exposure, check_sharpness
from saypaint.compiler.calibrate.rectify import rectify
from saypaint.compiler.calibrate.sheet_calibration import marker_mask, markers_on_raster
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job


@dataclass(frozen=True)
class PaintingPhoto:
    image: np.ndarray
    """(H, W, 3) in [0, 1] on the job's target raster, the light taken out."""
    usable: np.ndarray
    """(H, W) bool: not under a marker."""


def _read(path: str, background) -> np.ndarray:
    from saypaint.compiler.frontends.image import decode_image
    try:
        data = open(path, "rb").read()
    except OSError as exc:
        raise SaypaintError(f"cannot read photo {path}: {exc.strerror}", "check the path") from None
    return np.asarray(decode_image(data, path, background), dtype=np.uint8)


def _rectified(path: str, job: Job, scale: float):
    photo = _read(path, job.canvas.background)
    check_brightness(photo, path)
    r = rectify(photo, job.canvas, path, scale)
    ppm = r.image.shape[1] / job.canvas.width_m
    check_sharpness(r.image, markers_on_raster(job.canvas, scale, r.markers), ppm, path)
    return r.image


def painting_photo(job: Job, photos: list[str], bare: list[str] = ()) -> PaintingPhoto:
    """The photos of ``job``'s painted canvas, averaged, on its target's raster."""
    canvas = job.canvas
    scale = job.target.shape[1] / canvas.raster_width
    usable = marker_mask(canvas, scale)
    shots = [_rectified(p, job, scale) for p in photos]
    if bare:
        lights = []
        for name in bare:
            shot = _rectified(name, job, scale)
            check_exposure(shot, usable, name)
            lights.append(light_field(shot, usable, canvas.background))
        light = np.mean(lights, axis=0)
    else:
        from saypaint.backends.sim import PAINTED_M, SimConfig, simulate
        film = simulate(job, SimConfig(scale=scale, frames=1)).film
        unpainted = usable & (film < PAINTED_M)
        if unpainted.mean() < LEAST_SHARE:
            raise SaypaintError(f"this painting leaves {unpainted.mean():.1%} of its canvas bare, too little to "
                                "measure the photo's light on", "give --bare: a photo of the canvas before it was "
                                "painted, from the same place under the same light")
        for shot, name in zip(shots, photos):
            check_exposure(shot, unpainted, name)
        light = np.mean([light_field(s, unpainted, canvas.background) for s in shots], axis=0)
    image = np.clip(np.mean(shots, axis=0) / light, 0.0, 1.0)
    return PaintingPhoto(image, usable)
