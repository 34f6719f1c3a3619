"""A photo of the canvas brought onto the canvas frame by its four ArUco markers.

The test sheet's markers (``frontends.testsheet``) sit inside the canvas's corners, each with its
outer corner on the corner it names, so each marker's four corners are known points of the canvas.
OpenCV finds them in the photo (``cv2.aruco``), a homography from those points maps the photo onto
the canvas (RANSAC, so one misread corner does not bend it), and the photo is resampled onto the
canvas raster, x to the right and y up as the canvas frame has them. A photo that shows fewer than
three of the markers is refused: the homography would rest on too few of the canvas's points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.compiler.frontends.testsheet import MARKER_CORNERS, MARKER_DICTIONARY, MARKER_M
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas

FEWEST_MARKERS = 3
RANSAC_PX = 3.0
"""Largest reprojection error (photo pixels) a marker corner may have and still count."""


@dataclass(frozen=True)
class Rectified:
    """The photo on the canvas raster (H, W, 3 in [0, 1]), the homography (photo px → canvas m),
    the markers seen, and the corners' largest reprojection error (photo px)."""

    image: np.ndarray
    homography: np.ndarray
    markers: tuple[int, ...]
    worst_px: float


def marker_points(k: int, canvas: Canvas, side_m: float = MARKER_M) -> np.ndarray:
    """Marker k's corners on the canvas (m), in OpenCV's order: the printed marker's top-left,
    top-right, bottom-right, bottom-left."""
    w, h = canvas.width_m, canvas.height_m
    left = {0: 0.0, 1: w - side_m, 2: w - side_m, 3: 0.0}[k]
    top = {0: h, 1: h, 2: side_m, 3: side_m}[k]
    return np.array([[left, top], [left + side_m, top], [left + side_m, top - side_m], [left, top - side_m]])


def find_markers(photo: np.ndarray) -> dict[int, np.ndarray]:
    """The sheet's markers the photo shows: id → its four corners (photo px)."""
    import cv2
    grey = cv2.cvtColor(np.ascontiguousarray(photo), cv2.COLOR_RGB2GRAY) if photo.ndim == 3 else photo
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX     # corners to a fraction of a pixel
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, params).detectMarkers(grey)
    found = {}
    for c, k in zip(corners, [] if ids is None else ids.ravel().tolist()):
        if k in MARKER_CORNERS and k not in found:
            found[int(k)] = np.asarray(c, dtype=np.float64).reshape(4, 2)
    return found


def rectify(photo: np.ndarray, canvas: Canvas, name: str = "the photo", scale: float = 1.0) -> Rectified:
    """``photo`` (H, W, 3 uint8, as decoded) on ``canvas``'s raster at ``scale``: each raster
    pixel the photo's value at its centre (interpolated, not averaged, so that a fit that samples
    the sim at pixel centres sees the same thing)."""
    import cv2
    found = find_markers(photo)
    if len(found) < FEWEST_MARKERS:
        raise SaypaintError(f"{name} shows {len(found)} of the sheet's 4 markers (ids 0–3, {MARKER_DICTIONARY})",
                            "photograph the whole canvas with its four markers in view, lit and in focus")
    ids = sorted(found)
    src = np.concatenate([found[k] for k in ids])
    dst = np.concatenate([marker_points(k, canvas) for k in ids])
    onto = raster_of(canvas, scale)
    raster = dst @ onto[:2, :2].T + onto[:2, 2]
    photo_ppm, ppm = _px_per_m(src, dst), onto[0, 0]
    to_raster, _ = cv2.findHomography(src, raster, cv2.RANSAC, RANSAC_PX * ppm / max(photo_ppm, 1e-9))
    if to_raster is None:
        raise SaypaintError(f"{name}'s markers do not lie where a flat canvas puts them",
                            "photograph the canvas flat and whole, its four markers in view")
    size = raster_size(canvas, scale)
    image = cv2.warpPerspective(np.ascontiguousarray(photo), to_raster, (size[1], size[0]),
                                flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    back = cv2.perspectiveTransform(src[None], to_raster)[0]
    worst = float(np.max(np.linalg.norm(back - raster, axis=1)) * photo_ppm / ppm)
    return Rectified(image.astype(np.float64) / 255.0, np.linalg.inv(onto) @ to_raster, tuple(ids), worst)


def raster_size(canvas: Canvas, scale: float = 1.0) -> tuple[int, int]:
    """(rows, columns) of the canvas raster at ``scale``, as the sim sizes it."""
    return max(1, round(canvas.raster_height * scale)), max(1, round(canvas.raster_width * scale))


def raster_of(canvas: Canvas, scale: float = 1.0) -> np.ndarray:
    """Canvas metres (x right, y up) → raster pixel centres (column, row from the top), as a 3×3."""
    ppm = raster_size(canvas, scale)[1] / canvas.width_m
    return np.array([[ppm, 0.0, -0.5], [0.0, -ppm, canvas.height_m * ppm - 0.5], [0.0, 0.0, 1.0]])


def _px_per_m(src: np.ndarray, dst: np.ndarray) -> float:
    """The photo's scale: pixels per canvas metre, from the marker corners' spread."""
    return float(np.sqrt(np.cov(src.T).trace() / max(np.cov(dst.T).trace(), 1e-18)))
