"""What a sheet's calibration writes: the calibration file's document and the picture of the photo,
the fitted sim and their difference side by side."""
from __future__ import annotations

import hashlib

import numpy as np

from saypaint.calibrations import calibration_document
from saypaint.compiler.calibrate.sheet_calibration import SheetCalibration
from saypaint.compiler.palette import colours as pm
from saypaint.job.ir import Job

DIFFERENCE_GAIN = 4.0
"""The difference panel shows |photo − sim| this many times over, white where they agree."""


def document(cal: SheetCalibration, job: Job, sheet: tuple[str, bytes], photos: list[tuple[str, bytes]]) -> dict:
    """The calibration file: the motion options it sets, each can on the sheet as painted, and
    where it all came from."""
    palette = job.palette.rgb_array()
    cans = []
    for k, rgb in enumerate(cal.fit.colours):
        if np.isnan(rgb).any():
            continue
        de = float(pm.delta_e(pm.lab(rgb[None]), pm.lab(palette[k][None]))[0, 0])
        cans.append({"name": job.palette.paints[k].name, "rgb": [round(float(v), 6) for v in rgb],
                     "palette_rgb": [round(float(v), 6) for v in palette[k]], "delta_e00_from_palette": round(de, 3)})
    motion = {"spray_angle_deg": round(cal.spray_angle_deg, 6), "flow_ml_s": round(cal.flow_ml_s, 8),
              "hiding": round(cal.hiding, 8), "film_um": round(cal.film_um, 6)}
    sources = {"sheet": {"path": sheet[0], "sha256": hashlib.sha256(sheet[1]).hexdigest()},
               "photos": [{"path": name, "sha256": hashlib.sha256(data).hexdigest(), "markers": list(seen[1]),
                           "marker_error_px": round(seen[2], 4)}
                          for (name, data), seen in zip(photos, cal.markers)]}
    figures = {"residual_mse": cal.fit.mse, "blur_mm": round(cal.fit.blur_m * 1000, 4),
               "flow_measured": cal.flow_measured,
               "cone_scale": round(cal.fit.cone_scale, 6), "hiding_power_scale": round(cal.fit.power_scale, 6)}
    lens = cal.lens
    figures["lens"] = None if lens is None else {
        "k1": round(float(lens.distortion[0]), 6), "k2": round(float(lens.distortion[1]), 6),
        "focal_px": round(float(lens.camera[0, 0]), 3), "corner_rms_px": round(lens.rms_px, 4),
        "pinhole_corner_rms_px": round(lens.pinhole_rms_px, 4)}
    return calibration_document(motion, cans, sources, figures)


def side_by_side(cal: SheetCalibration) -> np.ndarray:
    """(H, 3W + gaps, 3) in [0, 1]: the photo (rectified, its light taken out), the fitted sim and
    their difference, with the markers greyed out of the last two."""
    photo, sim = cal.photo, cal.fit.painting
    diff = np.clip(1.0 - DIFFERENCE_GAIN * np.abs(photo - sim), 0.0, 1.0)
    sim = np.where(cal.usable[..., None], sim, 0.8)
    diff = np.where(cal.usable[..., None], diff, 0.8)
    gap = np.ones((photo.shape[0], max(4, photo.shape[1] // 60), 3))
    return np.concatenate([photo, gap, sim, gap, diff], axis=1)
