"""Photos of a painted canvas as a phone would take them, for the tests: the canvas with its four
ArUco markers, seen through a random perspective, under uneven light and lens vignetting, with
sensor noise and JPEG compression. Each comes with the true map from the canvas to the photo."""
from __future__ import annotations

import io
import math
from dataclasses import dataclass, replace

import numpy as np
from PIL import Image

from saypaint.compiler.calibrate.rectify import marker_points
from saypaint.compiler.frontends.testsheet import MARKER_DICTIONARY, QUIET_M
from saypaint.job.ir import Canvas, Job, Paint
from saypaint.physics import spray


@dataclass(frozen=True)
class Photo:
    image: np.ndarray          # (H, W, 3) uint8, as a JPEG decodes
    canvas_to_photo: np.ndarray  # 3×3: canvas metres (x right, y up) → photo pixels (before any distortion)
    jpeg: bytes


def with_markers(painting: np.ndarray, canvas: Canvas, px_per_m: float, hide: tuple[int, ...] = ()) -> np.ndarray:
    """The painting (H, W, 3 in [0, 1]) at ``px_per_m`` with the markers printed on it (but ``hide``)."""
    import cv2
    w, h = round(canvas.width_m * px_per_m), round(canvas.height_m * px_per_m)
    out = np.asarray(Image.fromarray(np.round(np.clip(painting, 0, 1) * 255).astype(np.uint8)).resize(
        (w, h), Image.Resampling.BICUBIC), dtype=np.float64) / 255.0
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
    for k in range(4):
        if k in hide:
            continue
        tl = marker_points(k, canvas)[0]
        x, y = round(tl[0] * px_per_m), round((canvas.height_m - tl[1]) * px_per_m)
        side = round(marker_points(k, canvas)[1, 0] * px_per_m) - x
        marker = cv2.aruco.generateImageMarker(dictionary, k, side).astype(np.float64) / 255.0
        quiet = round(QUIET_M * px_per_m)                      # the white margin towards the canvas
        y0, x0 = (max(y - quiet, 0), max(x - quiet, 0))
        out[y0:y + side + quiet, x0:x + side + quiet] = 1.0
        out[y:y + side, x:x + side] = marker[..., None]
    return out


def _camera(rng: np.random.Generator, canvas: Canvas, size) -> tuple[np.ndarray, np.ndarray]:
    """(intrinsics K, canvas metres → photo pixels) of a camera looking at the canvas from in front."""
    fw, fh = size
    f = 1.1 * fw                                             # one phone, one lens: its focal length fixed
    k = np.array([[f, 0.0, (fw - 1) / 2], [0.0, f, (fh - 1) / 2], [0.0, 0.0, 1.0]])
    ax, ay, az = rng.uniform(-0.25, 0.25), rng.uniform(-0.25, 0.25), rng.uniform(-0.08, 0.08)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    rot = rz @ rx @ ry @ np.diag([1.0, -1.0, -1.0])          # canvas (x right, y up, z out) → camera
    distance = f * max(canvas.width_m / (0.7 * fw), canvas.height_m / (0.7 * fh))
    centre = np.array([canvas.width_m / 2, canvas.height_m / 2, 0.0]) + rng.uniform(-0.03, 0.03, 3) * distance
    eye = centre - distance * rot.T @ np.array([0.0, 0.0, 1.0])
    t = -rot @ eye
    return k, k @ np.c_[rot[:, :2], t]


def _distorted(scene: np.ndarray, camera: np.ndarray, k: tuple[float, float]) -> np.ndarray:
    """``scene`` as a lens with radial terms ``k`` shows it."""
    import cv2
    h, w = scene.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    pts = np.stack([xx.ravel(), yy.ravel()], -1)[:, None, :]
    source = cv2.undistortPoints(pts, camera, np.array([k[0], k[1], 0.0, 0.0, 0.0]), P=camera).reshape(h, w, 2)
    return cv2.remap(scene, source[..., 0], source[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def photograph(painting: np.ndarray, canvas: Canvas, seed: int, size=(1600, 1200), noise: float = 0.01,
               quality: int = 88, hide: tuple[int, ...] = (), wall: float = 0.85, noise_seed: int | None = None,
               blur_px: float = 0.0, distortion: tuple[float, float] | None = None) -> Photo:
    """The painted canvas photographed by a pinhole camera from a random place (tilted up to 14°
    either way, the canvas filling about 70 % of the frame), light falling off across it and
    towards the frame's edges, Gaussian sensor noise, JPEG. ``seed`` places the camera and the
    lamp, ``noise_seed`` (default: the same) draws the noise, so one scene can be photographed
    twice; ``blur_px`` defocuses the lens (σ, photo pixels); ``distortion`` (k₁, k₂, OpenCV's
    radial terms) bends it as a real lens does, after ``canvas_to_photo``'s pinhole."""
    import cv2
    rng = np.random.default_rng(seed)
    noise_rng = rng if noise_seed is None else np.random.default_rng([seed, noise_seed])
    px_per_m = 1500.0
    flat = with_markers(painting, canvas, px_per_m, hide)
    fw, fh = size
    canvas_to_flat = np.array([[px_per_m, 0, -0.5], [0, -px_per_m, canvas.height_m * px_per_m - 0.5], [0, 0, 1]])
    camera, canvas_to_photo = _camera(rng, canvas, size)
    flat_to_photo = canvas_to_photo @ np.linalg.inv(canvas_to_flat)
    scene = cv2.warpPerspective(flat, flat_to_photo, (fw, fh), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=(wall, wall, wall))
    yy, xx = np.mgrid[0:fh, 0:fw]
    r2 = ((xx - fw / 2) ** 2 + (yy - fh / 2) ** 2) / ((fw / 2) ** 2 + (fh / 2) ** 2)
    tilt = rng.uniform(-0.12, 0.12, 2)
    light = (1 - 0.25 * r2) * (1 + tilt[0] * (xx / fw - 0.5) + tilt[1] * (yy / fh - 0.5))
    scene = cv2.GaussianBlur(scene, (0, 0), blur_px) if blur_px > 0 else scene
    scene = _distorted(scene, camera, distortion) if distortion else scene
    shot = np.clip(scene * light[..., None] + noise_rng.normal(0, noise, scene.shape), 0, 1)
    buf = io.BytesIO()
    Image.fromarray(np.round(shot * 255).astype(np.uint8)).save(buf, "JPEG", quality=quality)
    return Photo(np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB")), canvas_to_photo, buf.getvalue())


@dataclass(frozen=True)
class MisSet:
    """A cap, paint and cans other than the job's: what the robot really sprays with."""

    job: Job
    flow: float
    """Each as a multiple of the job's: the flow, the cone's full angle θ, the hiding power k."""
    cone: float
    power: float
    colour_shift: dict[int, float]
    """Can → how far (ΔE76 in Lab) its colour was moved."""


def mis_set(job: Job, rng: np.random.Generator, flow=0.4, cone=0.3, power=0.5, colour_de=8.0,
            cans: tuple[int, ...] | None = None) -> MisSet:
    """``job`` with its flow, cone and hiding power each moved by up to ± the share given, and
    the colours of ``cans`` (default: those its trajectory sprays) by up to ``colour_de``."""
    from skimage.color import lab2rgb, rgb2lab
    m = job.motion
    fa, fc, fk = (1 + rng.uniform(-s, s) for s in (flow, cone, power))
    k = spray.hiding_k(m.film_m, m.hiding) * fk
    motion = replace(m, flow_m3_s=m.flow_m3_s * fa, spray_angle_rad=m.spray_angle_rad * fc,
                     hiding=-math.expm1(-k * m.film_m))
    rgb = job.palette.rgb_array().copy()
    cans = tuple(int(c) for c in np.unique(job.trajectory.paint) if c >= 0) if cans is None else cans
    moved = {}
    for c in cans:
        lab = rgb2lab(rgb[c][None, None])[0, 0]
        step = rng.normal(size=3)
        want = rng.uniform(0.5, 1.0) * colour_de
        shifted = np.clip(lab2rgb((lab + step / np.linalg.norm(step) * want)[None, None])[0, 0], 0, 1)
        moved[c] = float(np.linalg.norm(rgb2lab(shifted[None, None])[0, 0] - lab))
        rgb[c] = shifted
    palette = replace(job.palette, paints=tuple(Paint(p.name, tuple(rgb[i])) for i, p in enumerate(job.palette.paints)))
    return MisSet(job.replace(motion=motion, palette=palette), fa, fc, fk, moved)
