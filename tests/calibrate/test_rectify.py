"""A photographed canvas brought back onto the canvas frame by its ArUco markers: the homography
within a third of a millimetre over synthetic phone photos, the picture back in place; a photo without
enough markers refused in one line."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_photos import photograph  # noqa: E402

from saypaint.compiler.calibrate.rectify import rectify  # noqa: E402
from saypaint.compiler.frontends.testsheet import MARGIN_M, sheet_canvas  # noqa: E402
from saypaint.errors import SaypaintError  # noqa: E402


@pytest.fixture(scope="module")
def sheet():
    """A sheet-sized canvas with a pattern that shows any misplacement: bars and blocks of colour."""
    canvas = sheet_canvas(3)
    h, w = canvas.raster_height, canvas.raster_width
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.ones((h, w, 3))
    img[(xx // 12) % 2 == 0] *= (0.9, 0.6, 0.3)
    img[(yy // 15) % 3 == 0] *= (0.3, 0.5, 0.9)
    return canvas, img


def _canvas_points(canvas, n=200, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform([MARGIN_M, MARGIN_M], [canvas.width_m - MARGIN_M, canvas.height_m - MARGIN_M], (n, 2))


def _apply(h, pts):
    p = np.c_[pts, np.ones(len(pts))] @ h.T
    return p[:, :2] / p[:, 2:]


@pytest.mark.parametrize("seed", range(5))
def test_the_markers_put_the_photo_back_on_the_canvas_within_a_third_of_a_millimetre(sheet, seed):
    canvas, img = sheet
    photo = photograph(img, canvas, seed)
    r = rectify(photo.image, canvas)
    assert r.markers == (0, 1, 2, 3)
    pts = _canvas_points(canvas)
    back = _apply(r.homography, _apply(photo.canvas_to_photo, pts))
    assert np.abs(back - pts).max() < 3e-4                              # 0.3 mm (found: 0.04–0.08 mm)
    # The picture is where it was: inside the margins it matches the painting up to the light.
    m = round(MARGIN_M * canvas.raster_width / canvas.width_m)
    got, want = r.image[m:-m, m:-m], img[m:-m, m:-m]
    corr = np.corrcoef(got.mean(axis=2).ravel(), want.mean(axis=2).ravel())[0, 1]
    assert corr > 0.9


def test_three_markers_are_enough_and_fewer_are_refused(sheet):
    canvas, img = sheet
    r = rectify(photograph(img, canvas, 7, hide=(2,)).image, canvas)
    assert r.markers == (0, 1, 3)
    with pytest.raises(SaypaintError, match="shows 2 of the sheet's 4 markers.*in view"):
        rectify(photograph(img, canvas, 8, hide=(0, 3)).image, canvas, "photo.jpg")
    with pytest.raises(SaypaintError, match="shows 0 of"):
        rectify(np.full((300, 400, 3), 128, np.uint8), canvas)


def test_the_light_is_taken_out_by_the_unpainted_canvas(sheet):
    from saypaint.compiler.calibrate.exposure import light_field, normalised
    canvas, img = sheet
    painted = img.copy()
    h, w = painted.shape[:2]
    bare = np.ones((h, w), dtype=bool)
    bare[h // 4:3 * h // 4, w // 5:4 * w // 5] = False                # the painted middle, the margins bare
    painted[bare] = 1.0
    r = rectify(photograph(painted, canvas, 3).image, canvas)
    m = round(MARGIN_M * canvas.raster_width / canvas.width_m)
    inner = (slice(m, -m), slice(m, -m))
    unpainted = bare.copy()
    unpainted[:m], unpainted[-m:], unpainted[:, :m], unpainted[:, -m:] = False, False, False, False   # markers
    before = float(np.mean((r.image[inner] - painted[inner]) ** 2))
    after = float(np.mean((normalised(r.image, unpainted, canvas.background)[inner] - painted[inner]) ** 2))
    assert after < before / 5 and after < 3e-4, (before, after)              # found: 7–10× lower, ~1.2e-4
    gain = light_field(r.image, unpainted, canvas.background)
    assert 0.6 < gain.min() < gain.max() < 1.2                         # vignetting and a tilted lamp, no more
    with pytest.raises(SaypaintError, match="unpainted.*margins bare"):
        light_field(r.image, np.zeros((h, w), dtype=bool), canvas.background)
