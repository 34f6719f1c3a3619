"""A rectified photo's light taken out: exposure, white balance and uneven light from the canvas itself.

Where the canvas is unpainted it is the canvas's own colour, whatever the camera and the lamps did
to it. A photo's light multiplies what it shows (the exposure and white balance per channel, the
lens's vignetting and a lamp's fall-off across the canvas), so its logarithm, over the unpainted
pixels, less the canvas colour's, is the light's: a smooth field, fitted per channel as a
polynomial in the canvas's x and y by least squares, and divided out everywhere.
"""
from __future__ import annotations

import numpy as np

from saypaint.errors import SaypaintError

DEGREE = 3
"""Of the light's polynomial in x and y: vignetting and a tilted lamp, seen through a perspective."""
LEAST_SHARE = 0.05
"""Of the canvas that must be unpainted for the light to be measured."""


def _terms(u: np.ndarray, v: np.ndarray, degree: int) -> np.ndarray:
    return np.stack([u ** i * v ** j for i in range(degree + 1) for j in range(degree + 1 - i)], axis=-1)


def light_field(image: np.ndarray, unpainted: np.ndarray, background, degree: int = DEGREE) -> np.ndarray:
    """(H, W, 3) the light's gain at every pixel, from ``image`` (H, W, 3 in [0, 1]) where
    ``unpainted`` (H, W) is true and the canvas is ``background``."""
    if unpainted.mean() < LEAST_SHARE:
        raise SaypaintError(f"only {unpainted.mean():.1%} of the photographed canvas is unpainted",
                            "photograph a sheet with its margins bare, so its light can be measured")
    h, w = unpainted.shape
    v, u = np.mgrid[0:h, 0:w]
    terms = _terms(u / max(w - 1, 1) - 0.5, v / max(h - 1, 1) - 0.5, degree)
    rows = terms[unpainted]
    gain = np.empty(image.shape)
    for c in range(3):
        seen = np.log(np.clip(image[..., c][unpainted], 1e-4, None)) - np.log(max(float(background[c]), 1e-4))
        coef, *_ = np.linalg.lstsq(rows, seen, rcond=None)
        gain[..., c] = np.exp(terms @ coef)
    return gain


def normalised(image: np.ndarray, unpainted: np.ndarray, background, degree: int = DEGREE) -> np.ndarray:
    """The image as the canvas would look under even, white light of the camera's exposure."""
    return np.clip(image / light_field(image, unpainted, background, degree), 0.0, 1.0)
