"""Photos a calibration cannot use, found before they bend the fit: too dark, too blurred, or of
another sheet. Each is refused in one line that says what to do instead."""
from __future__ import annotations

import numpy as np

from saypaint.errors import SaypaintError

DARKEST = 0.12
"""The bare canvas's median brightness in the photo below which it is too dark to measure."""
BLUR_LIMIT_M = 0.0012
"""The blur (σ) beyond which the photo's edges are too soft to measure the narrowest spot."""
STRAY_SHARE = 0.03
"""Of the photo's clearly painted pixels, the share allowed where the sheet lays no paint."""
MISSING_SHARE = 0.25
"""Of the pixels the sheet paints solidly at any cap, the share allowed to look bare."""
PAINTED = 0.2
"""A pixel this far (in any channel) from the canvas colour is clearly painted."""


BRIGHTEST_DARK = 0.25
"""A photo whose brightest twentieth is below this (of white) is too dark for its markers to be found."""


def check_brightness(photo: np.ndarray, name: str) -> None:
    """Before the markers are looked for: a photo too dark to show them is named as such."""
    level = float(np.percentile(photo.mean(axis=2) if photo.ndim == 3 else photo, 95)) / 255.0
    if level < BRIGHTEST_DARK:
        raise SaypaintError(f"{name} is too dark: its brightest parts are at {level:.0%} of white",
                            "photograph the sheet in brighter, even light (no flash), exposed for the canvas")


def check_exposure(raw: np.ndarray, bare: np.ndarray, name: str) -> None:
    """``raw``: the rectified photo before its light is taken out; ``bare``: the canvas's bare pixels."""
    level = float(np.median(raw[bare].mean(axis=1))) if bare.any() else 0.0
    if level < DARKEST:
        raise SaypaintError(f"{name} is too dark: the bare canvas is at {level:.0%} of white",
                            "photograph the sheet in brighter, even light (no flash), exposed for the canvas")


def marker_sharpness(rectified: np.ndarray, corners_px: list[np.ndarray]) -> float:
    """Mean square of the Laplacian over the markers' squares, per unit of their variance: what a
    blur lowers."""
    import cv2
    grey = rectified.mean(axis=2)
    lap = cv2.Laplacian(grey, cv2.CV_64F)
    num = den = 0.0
    for c in corners_px:
        (c0, r0), (c1, r1) = np.floor(c.min(axis=0)).astype(int), np.ceil(c.max(axis=0)).astype(int)
        r0, c0 = max(r0, 0), max(c0, 0)
        patch = grey[r0:r1, c0:c1]
        if patch.size:
            num += float((lap[r0:r1, c0:c1][1:-1, 1:-1] ** 2).mean())
            den += float(patch.var())
    return num / max(den, 1e-12)


def check_sharpness(rectified: np.ndarray, markers: dict[int, np.ndarray], ppm: float, name: str) -> None:
    """Refuse a photo whose markers (id → corners on the raster, px) are softer than the same
    markers drawn sharp and blurred by ``BLUR_LIMIT_M``: the limit is found on the ideal picture
    itself, so it needs no tuning per resolution."""
    import cv2

    from saypaint.compiler.frontends.testsheet import MARKER_DICTIONARY
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
    ideal = np.ones(rectified.shape[:2])
    for k, c in markers.items():
        (c0, r0), (c1, r1) = np.round(c.min(axis=0) + 0.5).astype(int), np.round(c.max(axis=0) + 0.5).astype(int)
        marker = cv2.aruco.generateImageMarker(dictionary, k, 600).astype(np.float64) / 255.0
        r0c, c0c = max(r0, 0), max(c0, 0)
        r1c, c1c = min(r1, ideal.shape[0]), min(c1, ideal.shape[1])
        if r1c > r0c and c1c > c0c:
            drawn = cv2.resize(marker, (c1 - c0, r1 - r0), interpolation=cv2.INTER_AREA)
            ideal[r0c:r1c, c0c:c1c] = drawn[r0c - r0:r1c - r0, c0c - c0:c1c - c0]
    soft = cv2.GaussianBlur(ideal, (0, 0), BLUR_LIMIT_M * ppm)
    corners = list(markers.values())
    limit = marker_sharpness(np.repeat(soft[..., None], 3, axis=2), corners)
    seen = marker_sharpness(rectified, corners)
    if seen < limit:
        raise SaypaintError(f"{name} is too blurred to measure the cap (its markers' edges are softer than a "
                            f"{BLUR_LIMIT_M * 1000:.1f} mm blur)",
                            "hold the camera still, focus on the sheet, and photograph it square on")


def check_same_sheet(image: np.ndarray, background, reached: np.ndarray, solid: np.ndarray, usable: np.ndarray,
                     name: str) -> None:
    """``image``: the photo, light taken out; ``reached``: where the sheet can lay paint at the
    widest cap; ``solid``: where it paints clearly at the narrowest and weakest; ``usable``: not
    the markers."""
    painted = (np.abs(image - np.asarray(background)[None, None]).max(axis=2) > PAINTED) & usable
    stray = float((painted & ~reached).sum()) / max(float(painted.sum()), 1.0)
    missing = float((solid & ~painted).sum()) / max(float(solid.sum()), 1.0)
    if stray > STRAY_SHARE or missing > MISSING_SHARE:
        raise SaypaintError(f"{name} does not show this sheet: {stray:.0%} of its paint lies where the sheet has "
                            f"none and {missing:.0%} of the sheet's strokes are not in it",
                            "photograph the sheet this job sprayed, or give the job that sprayed this sheet")
