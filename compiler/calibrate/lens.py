"""A lens's radial distortion, from several photos of the same markers, taken out before rectifying.

A homography maps a flat canvas onto a pinhole camera's picture; a real lens bends straight lines
(barrel or pincushion), so the canvas between the markers lands a little off where the homography
puts it. The sixteen marker corners of each photo are known points of the canvas plane; with
photos from several places (different perspectives) OpenCV's camera calibration fits the focal
length and the radial terms k₁, k₂ (the principal point at the picture's centre, square pixels,
no tangential term: what a handful of points can carry), and each photo is undistorted before its
markers are found again and it is rectified. Fewer photos, photos of different sizes or a fit
that explains the corners no better than no distortion does leave the photos as they are.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.compiler.calibrate.rectify import find_markers, marker_points
from saypaint.job.ir import Canvas

FEWEST_PHOTOS = 3
GAIN = 0.7
"""The fit's corner error must fall below this share of a pinhole's (no distortion) to be used."""


@dataclass(frozen=True)
class Lens:
    camera: np.ndarray
    """3×3 intrinsic matrix."""
    distortion: np.ndarray
    """OpenCV's (k₁, k₂, p₁, p₂, k₃)."""
    rms_px: float
    pinhole_rms_px: float


def _views(photos: list[np.ndarray], canvas: Canvas):
    obj, img = [], []
    for photo in photos:
        found = find_markers(photo)
        if len(found) < 3:
            return None
        ids = sorted(found)
        obj.append(np.concatenate([np.c_[marker_points(k, canvas), np.zeros(4)] for k in ids]).astype(np.float32))
        img.append(np.concatenate([found[k] for k in ids]).astype(np.float32))
    return obj, img


def lens_from_photos(photos: list[np.ndarray], canvas: Canvas) -> Lens | None:
    """The lens of ``photos`` (H, W, 3 uint8, one camera), or None where they cannot tell it."""
    import cv2
    if len(photos) < FEWEST_PHOTOS or len({p.shape[:2] for p in photos}) != 1:
        return None
    views = _views(photos, canvas)
    if views is None:
        return None
    h, w = photos[0].shape[:2]
    guess = np.array([[max(h, w), 0.0, (w - 1) / 2], [0.0, max(h, w), (h - 1) / 2], [0.0, 0.0, 1.0]])
    fixed = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO \
        | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    pinhole, *_ = cv2.calibrateCamera(*views, (w, h), guess.copy(), np.zeros(5),
                                      flags=fixed | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2)
    rms, camera, dist, *_ = cv2.calibrateCamera(*views, (w, h), guess.copy(), np.zeros(5), flags=fixed)
    if not np.isfinite(rms) or rms > GAIN * pinhole:
        return None
    return Lens(camera, dist.ravel(), float(rms), float(pinhole))


def undistorted(photo: np.ndarray, lens: Lens) -> np.ndarray:
    """``photo`` as a pinhole camera of the same intrinsics would have taken it."""
    import cv2
    return cv2.undistort(np.ascontiguousarray(photo), lens.camera, lens.distortion)
