"""A calibration sheet: what a cap and its cans lay, sprayed so that a photo can measure it.

For each chosen can, one row: straight passes at three standoffs (so three spot widths) and three
speeds each (the film the time pass lays follows the stroke's opacity), dots (valve pulses at rest)
at the three standoffs for the deposit's profile, and square patches laid one, two and three
times over, film on film, for the hiding. The cap's cone and flow, the paint's hiding and each
can's colour as painted are what a photo of the sheet shows. Four ArUco markers
(``DICT_4X4_50``, ids 0–3), printed on a page of their own, are fixed at the canvas's corners; the
strokes keep clear of them. The sheet is an ordinary job: the steps after a front end order, time
and solve it, and it verifies and exports like any other. What each stroke is (its kind, can,
standoff, commanded speed, layer) goes into the job file as the ``testsheet`` metadata record.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job, Motion, Palette, Stroke
from saypaint.options import option
from saypaint.passes import PassContext
from saypaint.physics import spray

MARKER_DICTIONARY = "DICT_4X4_50"
MARKER_M = 0.04
"""A printed marker's side (m)."""
QUIET_M = MARKER_M / 6
"""The white margin a marker keeps on its two sides inside the canvas (one of its cells): a
detector finds a marker only against white, and a painting may reach the canvas's corners."""
MARGIN_M = MARKER_M + 0.02
"""Clear of the markers: no stroke comes nearer a canvas edge."""
STANDOFFS_M = (0.02, 0.04, 0.07)
SPEED_SHARES = (0.15, 0.5, 0.85)
"""Where in each width's range of opacities (so of films, so of speeds) its three passes lie."""
PASS_M = 0.1
ROW_M = 0.11
PATCH_M = 0.05
PATCH_LAYERS = (1, 2, 3)
PATCH_SHARE = 0.02
"""The patches' film: near the thinnest the cap lays (its fastest pass), so that each layer shows."""
WIDTH_M = 0.75
MARKER_CORNERS = {0: "top-left", 1: "top-right", 2: "bottom-right", 3: "bottom-left"}


@dataclass(frozen=True)
class SheetStroke:
    """What one stroke of the sheet measures."""

    kind: str               # pass, dot or patch
    can: int
    standoff_m: float
    speed_m_s: float | None
    layer: int = 0


def sheet_canvas(cans: int, background=(1.0, 1.0, 1.0)) -> Canvas:
    """The sheet's canvas: a row per can between the markers' margins."""
    height = 2 * MARGIN_M + ROW_M * cans
    return Canvas(width_m=WIDTH_M, height_m=round(height, 6), background=tuple(background), raster_width=300,
                  raster_height=int(round(300 * height / WIDTH_M)))


def chosen_cans(palette: Palette, names: str | None, background=(1.0, 1.0, 1.0)) -> list[int]:
    """The palette indices of ``names`` (comma-separated), or the three cans that stand out most
    from the canvas (a photo measures those best), in palette order."""
    if not names:
        far = np.linalg.norm(palette.rgb_array() - np.asarray(background), axis=1)
        return sorted(np.argsort(-far, kind="stable")[:3].tolist())
    index = {p.name.lower(): k for k, p in enumerate(palette.paints)}
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    missing = [n for n in wanted if n.lower() not in index]
    if missing or not wanted:
        raise SaypaintError(f"no can named {', '.join(repr(n) for n in missing) or 'at all'} in palette "
                            f"'{palette.name}'", f"choose from: {', '.join(p.name for p in palette.paints)}")
    return list(dict.fromkeys(index[n.lower()] for n in wanted))


def _line(points, width: float, opacity: float, palette: Palette, can: int) -> Stroke:
    pts = np.asarray(points, dtype=float)
    return Stroke(points=pts, widths=np.full(len(pts), width), kind="polyline", color=palette.paints[can].rgb,
                  opacity=float(opacity), paint=can)


def sheet_strokes(canvas: Canvas, motion: Motion, palette: Palette,
                  cans: list[int]) -> tuple[tuple[Stroke, ...], list[SheetStroke]]:
    """The sheet's strokes and what each measures: a row per can, from the top."""
    widths = [float(spray.spot_width(d, motion.spray_angle_rad)) for d in STANDOFFS_M]
    strokes, roles = [], []
    for row, can in enumerate(cans):
        top = canvas.height_m - MARGIN_M - row * ROW_M
        y = top - 0.01
        for width, standoff in zip(widths, STANDOFFS_M):
            y -= width / 2
            lo, hi = (float(v) for v in spray.opacity_range(motion, width))
            for k, share in enumerate(SPEED_SHARES):
                opacity = lo + share * (hi - lo)
                x0 = MARGIN_M + k * (PASS_M + 0.02)
                strokes.append(_line([[x0, y], [x0 + PASS_M, y]], width, opacity, palette, can))
                roles.append(SheetStroke("pass", can, standoff,
                                         float(spray.paint_speed(motion, opacity, np.array([width]))[0])))
            y -= width / 2 + 0.006
        x = MARGIN_M + 3 * (PASS_M + 0.02)
        for width, standoff in zip(widths, STANDOFFS_M):
            strokes.append(_line([[x + width / 2, top - 0.01 - widths[-1] / 2]], width, 0.9, palette, can))
            roles.append(SheetStroke("dot", can, standoff, None))
            x += width + 0.01
        width, standoff = widths[0], STANDOFFS_M[0]
        lo, hi = (float(v) for v in spray.opacity_range(motion, width))
        opacity = lo + PATCH_SHARE * (hi - lo)
        speed = float(spray.paint_speed(motion, opacity, np.array([width]))[0])
        x = canvas.width_m - MARGIN_M - len(PATCH_LAYERS) * (PATCH_M + 0.01) + 0.01
        for layers in PATCH_LAYERS:
            rows = np.arange(top - 0.01 - width / 2, top - 0.01 - PATCH_M, -width / 2)
            for layer in range(layers):
                for yy in rows:
                    strokes.append(_line([[x, yy], [x + PATCH_M, yy]], width, opacity, palette, can))
                    roles.append(SheetStroke("patch", can, standoff, speed, layer + 1))
            x += PATCH_M + 0.01
    return tuple(strokes), roles


def sheet_record(roles: list[SheetStroke], canvas: Canvas) -> dict[str, str]:
    """The ``testsheet`` metadata record: every stroke's role, and where the markers go."""
    corners = {0: (0.0, canvas.height_m), 1: (canvas.width_m, canvas.height_m), 2: (canvas.width_m, 0.0),
               3: (0.0, 0.0)}
    return {"strokes": json.dumps([r.__dict__ for r in roles], sort_keys=True),
            "markers": json.dumps({"dictionary": MARKER_DICTIONARY, "size_m": MARKER_M,
                                   "corners": {str(k): {"corner": MARKER_CORNERS[k], "at_m": list(v)}
                                               for k, v in corners.items()}}, sort_keys=True)}


def marker_page(dpi: int = 300) -> bytes:
    """An A4 page (PNG) with the four markers at their printed size, each named by its corner."""
    import cv2
    from PIL import Image, ImageDraw, ImageFont

    from saypaint.job.pictures import png_bytes
    px_per_m = dpi / 0.0254
    page = Image.new("L", (round(0.21 * px_per_m), round(0.297 * px_per_m)), 255)
    draw = ImageDraw.Draw(page)
    font = ImageFont.load_default(size=round(0.004 * px_per_m))
    side = round(MARKER_M * px_per_m)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
    for k, corner in MARKER_CORNERS.items():
        x = round((0.03 + (k % 2) * 0.09) * px_per_m)
        y = round((0.04 + (k // 2) * 0.11) * px_per_m)
        page.paste(Image.fromarray(cv2.aruco.generateImageMarker(dictionary, k, side)), (x, y))
        draw.text((x, y + side + 12), f"marker {k}: the canvas's {corner} corner", fill=0, font=font)
    draw.text((round(0.03 * px_per_m), round(0.26 * px_per_m)),
              f"Print at 100 %: each marker {MARKER_M * 1000:.0f} mm.\nCut it out with a {QUIET_M * 1000:.0f} mm "
              "white margin on the two sides that face into the canvas,\nand fix it inside the canvas, its outer "
              "corner on the canvas corner", fill=0, font=font)
    return png_bytes(np.stack([np.asarray(page)] * 3, axis=-1))


@dataclass(frozen=True)
class TestsheetConfig:
    cans: str = option("", "comma-separated names of the palette's cans to calibrate (empty: the three that stand "
                           "out most from the canvas)")


def sheet_layout(job: Job, cans_spec: str) -> tuple[Canvas, tuple[Stroke, ...], list[SheetStroke]]:
    """The sheet's canvas, strokes and what each measures, for the job's palette and motion model."""
    cans = chosen_cans(job.palette, cans_spec, job.canvas.background)
    canvas = sheet_canvas(len(cans), job.canvas.background)
    return (canvas, *sheet_strokes(canvas, job.motion, job.palette, cans))


def testsheet_pass(job: Job, cfg: TestsheetConfig, ctx: PassContext) -> Job:
    """The calibration sheet's strokes for the job's cans, cap and motion model, on its own canvas."""
    canvas, strokes, roles = sheet_layout(job, cfg.cans)
    kinds = {k: sum(r.kind == k for r in roles) for k in ("pass", "dot", "patch")}
    ctx.log(f"test sheet {canvas.width_m:g} × {canvas.height_m:g} m: {len({r.can for r in roles})} cans, "
            f"{kinds['pass']} passes, {kinds['dot']} dots, {kinds['patch']} patch lines")
    return job.replace(canvas=canvas, strokes=strokes, plan=None, trajectory=None, joint_trajectory=None)
