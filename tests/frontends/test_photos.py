"""Photos as phones take them: the EXIF orientation applied, an embedded colour profile converted
to sRGB, in every step that reads a picture."""
import io
import struct

import numpy as np
import pytest
from PIL import Image

from saypaint.compiler.frontends.image import decode_image
from saypaint.errors import SaypaintError

WHITE = (1.0, 1.0, 1.0)
P3_PRIMARIES_D50 = ((0.5151, 0.2412, -0.0011), (0.2920, 0.6922, 0.0419), (0.1571, 0.0666, 0.7841))
"""Display P3's red, green and blue in XYZ, adapted to the ICC's D50 white (Bradford)."""
SRGB_PRIMARIES_D50 = ((0.4361, 0.2225, 0.0139), (0.3851, 0.7169, 0.0971), (0.1431, 0.0606, 0.7141))


def matrix_profile(primaries, gamma: float) -> bytes:
    """A minimal ICC v2 RGB display profile: three primaries (XYZ, D50) and one gamma curve."""
    def s15(v: float) -> bytes:
        return struct.pack(">i", round(v * 65536))

    def xyz(v) -> bytes:
        return b"XYZ " + b"\0" * 4 + b"".join(s15(c) for c in v)

    def text(s: str) -> bytes:
        raw = s.encode("ascii") + b"\0"
        return b"desc" + b"\0" * 4 + struct.pack(">I", len(raw)) + raw + b"\0" * (4 + 4 + 2 + 1 + 67)

    curve = b"curv" + b"\0" * 4 + struct.pack(">I", 1) + struct.pack(">H", round(gamma * 256)) + b"\0\0"
    tags = [(b"desc", text("test wide gamut")), (b"wtpt", xyz((0.9642, 1.0, 0.8249))),
            (b"rXYZ", xyz(primaries[0])), (b"gXYZ", xyz(primaries[1])), (b"bXYZ", xyz(primaries[2])),
            (b"rTRC", curve), (b"gTRC", curve), (b"bTRC", curve),
            (b"cprt", b"text" + b"\0" * 4 + b"none\0\0\0\0")]
    offset = 128 + 4 + 12 * len(tags)
    table, body = b"", b""
    for sig, data in tags:
        table += sig + struct.pack(">II", offset + len(body), len(data))
        body += data + b"\0" * (-len(data) % 4)
    size = offset + len(body)
    header = (struct.pack(">I", size) + b"lcms" + struct.pack(">I", 0x02100000) + b"mntrRGB XYZ "
              + b"\0" * 12 + b"acsp" + b"APPL" + b"\0" * 4 + b"\0" * 4 + b"\0" * 4 + b"\0" * 8 + b"\0" * 4
              + s15(0.9642) + s15(1.0) + s15(0.8249) + b"lcms" + b"\0" * 44)
    assert len(header) == 128
    return header + struct.pack(">I", len(tags)) + table + body


def _encoded(img: Image.Image, fmt: str = "JPEG", **save) -> bytes:
    buf = io.BytesIO()
    img.save(buf, fmt, **save)
    return buf.getvalue()


def test_a_portrait_photo_tagged_rotate_90_is_painted_upright():
    from skimage import data
    coffee = Image.fromarray(data.coffee())                      # 600 × 400, landscape as stored
    exif = Image.Exif()
    exif[0x0112] = 6                                              # rotate 90° clockwise to display
    shown = decode_image(_encoded(coffee, quality=95, exif=exif), "coffee.jpg", WHITE)
    assert shown.size == (400, 600)                              # portrait, as the phone showed it
    plain = decode_image(_encoded(coffee, quality=95), "coffee.jpg", WHITE)
    want = np.rot90(np.asarray(plain), k=-1)                     # clockwise
    assert np.abs(np.asarray(shown, dtype=float) - want).mean() < 1.0


def test_a_wide_gamut_profile_is_converted_to_srgb():
    rgb = np.array([[[200, 100, 50], [40, 160, 220]]], dtype=np.uint8).repeat(8, 0).repeat(8, 1)
    img = Image.fromarray(rgb)
    p3 = decode_image(_encoded(img, "PNG", icc_profile=matrix_profile(P3_PRIMARIES_D50, 2.2)), "p3.png", WHITE)
    as_srgb = decode_image(_encoded(img, "PNG"), "plain.png", WHITE)
    np.testing.assert_array_equal(np.asarray(as_srgb), rgb)       # no profile: taken as sRGB
    # The same numbers in P3 are a more saturated colour: by hand, P3 (gamma 2.2) → XYZ → sRGB.
    got = np.asarray(p3, dtype=float)[0, 0]
    assert got[0] > rgb[0, 0, 0] + 10                           # redder than the numbers read as sRGB
    np.testing.assert_allclose(got, by_hand(rgb[0, 0], P3_PRIMARIES_D50), atol=2)
    # A profile of sRGB's primaries changes only the curve.
    same = decode_image(_encoded(img, "PNG", icc_profile=matrix_profile(SRGB_PRIMARIES_D50, 2.2)), "s.png", WHITE)
    np.testing.assert_allclose(np.asarray(same, dtype=float)[0, -1], by_hand(rgb[0, -1], SRGB_PRIMARIES_D50), atol=2)


def by_hand(value, primaries) -> np.ndarray:
    """8-bit values under a gamma-2.2 profile of these primaries, in sRGB (its own curve)."""
    lin = (np.asarray(value, dtype=float) / 255) ** 2.2
    out = np.clip(np.linalg.solve(np.array(SRGB_PRIMARIES_D50).T, np.array(primaries).T @ lin), 0, 1)
    return 255 * np.where(out <= 0.0031308, 12.92 * out, 1.055 * out ** (1 / 2.4) - 0.055)


def test_a_broken_colour_profile_is_refused_with_the_fix():
    img = Image.fromarray(np.full((4, 4, 3), 128, dtype=np.uint8))
    with pytest.raises(SaypaintError, match="colour profile.*sRGB"):
        decode_image(_encoded(img, "PNG", icc_profile=b"not a profile at all, just bytes" * 4), "bad.png", WHITE)


def test_the_image_front_end_lays_a_portrait_photo_on_a_portrait_canvas(tmp_path):
    from skimage import data

    import saypaint
    exif = Image.Exif()
    exif[0x0112] = 6
    path = tmp_path / "coffee.jpg"
    path.write_bytes(_encoded(Image.fromarray(data.coffee()), quality=90, exif=exif))
    job = saypaint.load_input(path)
    assert job.canvas.height_m > job.canvas.width_m
    assert job.target.shape[0] > job.target.shape[1]
