"""A sprayed test sheet's photos → the cap's cone and flow, the paint's hiding, the cans' colours.

Each photo is decoded as a viewer shows it (EXIF orientation, ICC profile), undistorted where
three or more photos tell the lens (``lens``), rectified onto the sheet's canvas by its markers,
checked (dark, blurred, another sheet), and its light taken out on the canvas the sheet leaves
bare; several photos are averaged. The sheet's own trajectory, replayed by the differentiable
deposit model, is then fitted to it (``sheet_fit``). A photo shows the cap's flow Q and the
paint's hiding power k only as their product (the alpha of every film is 1 − exp(−k·Q·F)), so the
flow is measured apart only from a wet-film gauge's reading on the first can's three-layer patch;
without one it stays the motion model's, and the hiding carries the product.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import torch

from saypaint.compiler.calibrate.deposit_model import WIDEST, deposit_model, run_deposits
from saypaint.compiler.calibrate.exposure import normalised
from saypaint.compiler.calibrate.lens import Lens, lens_from_photos, undistorted
from saypaint.compiler.calibrate.photo_checks import check_brightness, check_exposure, check_same_sheet, check_sharpness
from saypaint.compiler.calibrate.rectify import marker_points, raster_of, raster_size, rectify
from saypaint.compiler.calibrate.sheet_fit import SheetFit, fit_sheet
from saypaint.compiler.frontends.testsheet import QUIET_M
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job
from saypaint.physics import spray

SCALES = (1.0, 2.0)
"""The fit's rasters, as multiples of the sheet's: coarse for the start, fine to finish."""
MARKER_CLEAR_M = QUIET_M + 0.003
"""Around each marker, left out of the fit and of the light: its white margin, its paper's edge."""
GAUGE_SQUARE_M = 0.02
"""Side of the square at the patch's centre over which a gauge's reading is compared."""


@dataclass(frozen=True)
class SheetPhoto:
    name: str
    image: np.ndarray
    """(H, W, 3) uint8 as decoded."""


@dataclass(frozen=True)
class SheetCalibration:
    fit: SheetFit
    spray_angle_deg: float
    flow_ml_s: float
    flow_measured: bool
    hiding: float
    film_um: float
    photo: np.ndarray
    """(H, W, 3) the photos rectified, their light taken out, averaged, on the fine raster."""
    usable: np.ndarray
    """(H, W) bool: the pixels the fit compared (not the markers)."""
    markers: list[tuple[str, tuple[int, ...], float]]
    """Per photo: its name, the markers seen, their corners' largest error (photo px)."""
    lens: Lens | None = None
    """The lens's distortion, where the photos told it (and it was taken out of them)."""


def sheet_roles(metadata: dict[str, dict[str, str]]) -> list[dict]:
    """The test sheet's stroke roles, or a one-line refusal for a job that is not a test sheet."""
    record = metadata.get("testsheet")
    if not record or "strokes" not in record:
        raise SaypaintError("this job file is not a test sheet (it has no 'testsheet' record)",
                            "give the job 'saypaint testsheet' wrote, the one whose sheet was photographed")
    return json.loads(record["strokes"])


def marker_mask(canvas: Canvas, scale: float) -> np.ndarray:
    """(H, W) true away from the markers' squares (and MARKER_CLEAR_M round them)."""
    onto = raster_of(canvas, scale)
    h, w = raster_size(canvas, scale)
    rows, cols = np.mgrid[0:h, 0:w]
    keep = np.ones((h, w), dtype=bool)
    for k in range(4):
        pts = marker_points(k, canvas)
        lo, hi = pts.min(axis=0) - MARKER_CLEAR_M, pts.max(axis=0) + MARKER_CLEAR_M
        (c0, r1), (c1, r0) = (np.array([*lo, 1.0]) @ onto.T)[:2], (np.array([*hi, 1.0]) @ onto.T)[:2]
        keep &= ~((cols >= c0) & (cols <= c1) & (rows >= r0) & (rows <= r1))
    return keep


def markers_on_raster(canvas: Canvas, scale: float, ids) -> dict[int, np.ndarray]:
    onto = raster_of(canvas, scale)
    return {k: (np.c_[marker_points(k, canvas), np.ones(4)] @ onto.T)[:, :2] for k in ids}


def gauge_patch(job: Job, roles: list[dict]) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower-left, upper-right) in m of the square a wet-film gauge reads: the centre of the
    first can's three-layer patch."""
    deepest = max((r["layer"] for r in roles if r["kind"] == "patch"), default=0)
    first = next((r["can"] for r in roles if r["kind"] == "patch"), None)
    pts = [s.points for s, r in zip(job.strokes, roles) if r["kind"] == "patch" and r["layer"] == deepest
           and r["can"] == first]
    if not pts:
        return None
    allp = np.concatenate(pts)
    centre = (allp.min(axis=0) + allp.max(axis=0)) / 2
    return centre - GAUGE_SQUARE_M / 2, centre + GAUGE_SQUARE_M / 2


def unit_film_at(model, cone_scale: float, box, canvas: Canvas) -> float:
    """The mean film (m) per unit flow (m³/s) the sheet lays over ``box`` at this cone."""
    with torch.no_grad():
        film = model.films(torch.tensor(cone_scale, dtype=torch.float64)).numpy()
    total = np.bincount(model.pixel_of_key.numpy(), film, minlength=model.height * model.width)
    rows, cols = np.mgrid[0:model.height, 0:model.width]
    x, y = (cols + 0.5) / model.ppm, canvas.height_m - (rows + 0.5) / model.ppm
    inside = ((x >= box[0][0]) & (x <= box[1][0]) & (y >= box[0][1]) & (y <= box[1][1])).ravel()
    return float(total[inside].mean()) if inside.any() else 0.0


def normalised_photo(photo: SheetPhoto, canvas: Canvas, scale: float, model, usable: np.ndarray,
                     checks: bool = True):
    """(the photo on the sheet's raster at ``scale``, its light taken out on the canvas the sheet
    leaves bare; the rectification), refusing a dark or blurred photo when ``checks``."""
    r = rectify(photo.image, canvas, photo.name, scale)
    bare = usable & ~model.reached
    if checks:
        check_exposure(r.image, bare, photo.name)
        check_sharpness(r.image, markers_on_raster(canvas, scale, r.markers), model.ppm, photo.name)
    return normalised(r.image, bare, canvas.background), r


def calibrate_sheet(job: Job, metadata: dict[str, dict[str, str]], photos: list[SheetPhoto],
                    wet_film_um: float | None = None) -> SheetCalibration:
    """Fit the job's cap, paint and cans to the photos of the sheet it sprayed."""
    roles = sheet_roles(metadata)
    if job.trajectory is None or job.motion is None or job.palette is None:
        raise SaypaintError("the test sheet's job has no trajectory", "give the job file 'saypaint testsheet' wrote")
    canvas, motion = job.canvas, job.motion
    deps = run_deposits(job)
    models = [deposit_model(job, s, deps) for s in SCALES]
    usable = [marker_mask(canvas, s) for s in SCALES]
    k0 = spray.hiding_k(motion.film_m, motion.hiding)
    solid = _solid(models[0], job.palette, k0 * motion.flow_m3_s)
    sums = [np.zeros((m.height, m.width, 3)) for m in models]
    seen = []
    for photo in photos:
        check_brightness(photo.image, photo.name)
    lens = lens_from_photos([p.image for p in photos], canvas)
    if lens is not None:
        photos = [SheetPhoto(p.name, undistorted(p.image, lens)) for p in photos]
    for photo in photos:
        for level, (scale, model) in enumerate(zip(SCALES, models)):
            final = level == len(SCALES) - 1
            image, r = normalised_photo(photo, canvas, scale, model, usable[level], checks=final)
            if final:
                seen.append((photo.name, r.markers, r.worst_px))
            if level == 0:
                check_same_sheet(image, canvas.background, model.reached, solid & usable[0], usable[0], photo.name)
            sums[level] += image
    means = [s / len(photos) for s in sums]
    fit = fit_sheet([(m, p, u) for m, p, u in zip(models, means, usable)], k0 * motion.flow_m3_s)
    angle = 2 * math.atan(math.tan(motion.spray_angle_rad / 2) * fit.cone_scale)
    flow, measured = motion.flow_m3_s, False
    if wet_film_um is not None:
        box = gauge_patch(job, roles)
        unit = unit_film_at(models[-1], fit.cone_scale, box, canvas) if box is not None else 0.0
        if unit <= 0:
            raise SaypaintError("this sheet has no layered patch for a wet-film reading",
                                "spray a sheet with 'saypaint testsheet' and read its three-layer patch")
        flow, measured = wet_film_um * 1e-6 / unit, True
    k = fit.power_scale * k0 * motion.flow_m3_s / flow
    hiding = -math.expm1(-k * motion.film_m)
    return SheetCalibration(fit, math.degrees(angle), flow * 1e6, measured, hiding, motion.film_m * 1e6,
                            means[-1], usable[-1], seen, lens)


def _solid(model, palette, power0: float) -> np.ndarray:
    """Where the sheet paints clearly (twice ``PAINTED`` from the canvas) even with the narrowest,
    weakest cap the fit allows."""
    from saypaint.compiler.calibrate.photo_checks import PAINTED
    from saypaint.compiler.calibrate.sheet_fit import POWER_GRID
    with torch.no_grad():
        weakest = torch.tensor(power0 * math.exp(POWER_GRID[0]), dtype=torch.float64)
        colours = torch.as_tensor(palette.rgb_array(), dtype=torch.float64)
        painting = model.painting(torch.tensor(1.0 / WIDEST, dtype=torch.float64), weakest, colours).numpy()
    dev = np.abs(painting - model.background[None]).max(axis=1)
    return (dev > 2 * PAINTED).reshape(model.height, model.width)
