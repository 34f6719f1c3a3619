"""``sim`` back end: replay the timed trajectory on a simulated canvas with a spray deposition model.

Deposition. Every control sample while paint flows, the cap lays Q·dt of paint over its spot: the
spot's diameter at standoff d is w = 2·d·tan(θ/2) (the cap of the job's motion model), its profile the
renderer's ``spray`` cross-section (σ = w/4, cut off at 0.75·w), normalised so the volume is
conserved. So where the nozzle slows — corners, dots, starts and stops — more paint lands.
Opacity accumulates physically: a film of thickness h hides the layer below by 1 − exp(−k·h),
with k set so the target film hides ``hiding`` of it (stroke opacity scales that). Each stroke's
paint is laid "over" what is there, in painting order.
Outputs: the painting (PNG), the film thickness map (PNG, white = none, black ≥ 4× the target),
a time-lapse (GIF), the painting's MSE against the target, and the painting and time-lapse frames
as job-file channels (``/sim/painting``, ``/sim/timelapse``, on the robot's clock).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from PIL import Image

from saypaint import foxglove
from saypaint.errors import SaypaintError
from saypaint.ir import Job
from saypaint.mcapio import CANVAS_FRAME, Topic
from saypaint.options import check_range, option
from saypaint.passes import PassContext
from saypaint.pictures import gif_bytes, png_bytes

SPRAY_CUT = math.exp(-4.5)


@dataclass(frozen=True)
class SimConfig:
    scale: float = option(1.0, "simulated raster size as a multiple of the canvas raster")
    hiding: float = option(0.95, "fraction of the layer below that the target film hides")
    frames: int = option(40, "time-lapse frames")
    frame_ms: int = option(100, "time-lapse frame duration (ms)")

    def __post_init__(self):
        check_range("scale", self.scale, 0.1, 8)
        check_range("hiding", self.hiding, 0.01, 0.9999)
        check_range("frames", self.frames, 1, 1000)
        check_range("frame_ms", self.frame_ms, 10, 10000)


def _spot(dx: np.ndarray, dy: np.ndarray, w: np.ndarray) -> np.ndarray:
    sigma = w / 4
    g = np.exp(-0.5 * (dx * dx + dy * dy) / (sigma * sigma))
    return np.maximum(0.0, (g - SPRAY_CUT) / (1 - SPRAY_CUT))


@dataclass
class SimResult:
    painting: np.ndarray   # H×W×3 float in [0, 1]
    film: np.ndarray       # H×W total film (m)
    frames: list[np.ndarray]
    frame_times: list[float]
    mse: float | None


def simulate(job: Job, cfg: SimConfig) -> SimResult:
    traj, canvas = job.trajectory, job.canvas
    cap = job.motion
    h = max(1, round(canvas.raster_height * cfg.scale))
    w = max(1, round(canvas.raster_width * cfg.scale))
    ppm = w / canvas.width_m
    pixel_area = (1 / ppm) ** 2
    k_hide = -math.log(1 - cfg.hiding) / cap.film_m
    img = np.empty((h, w, 3))
    img[:] = canvas.background
    film = np.zeros((h, w))
    dt = np.diff(traj.t, append=traj.t[-1])
    colors = job.palette.rgb_array() if job.palette is not None else None
    spraying = np.flatnonzero(traj.spray)
    runs = np.split(spraying, np.flatnonzero(np.diff(spraying) != 1) + 1) if len(spraying) else []
    frame_times = list(np.linspace(traj.t[0], traj.t[-1], cfg.frames + 1)[1:])
    frames, f = [], 0
    for run in runs:
        while f < len(frame_times) and frame_times[f] < traj.t[run[0]]:
            frames.append(img.copy())
            f += 1
        stroke_id = int(traj.stroke[run[0]])
        stroke = job.strokes[stroke_id] if stroke_id >= 0 else None
        if colors is not None and traj.paint[run[0]] >= 0:
            color = colors[traj.paint[run[0]]]
        else:
            color = np.array(stroke.color if stroke is not None else (0.0, 0.0, 0.0))
        opacity = stroke.opacity if stroke is not None else 1.0
        px = traj.position[run, 0] * ppm
        py = (canvas.height_m - traj.position[run, 1]) * ppm
        spot_w = 2 * traj.position[run, 2] * cap.tan_half * ppm
        reach = 0.75 * spot_w.max() + 1
        x0, x1 = max(0, int(px.min() - reach)), min(w, int(math.ceil(px.max() + reach)) + 1)
        y0, y1 = max(0, int(py.min() - reach)), min(h, int(math.ceil(py.max() + reach)) + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        gy, gx = np.mgrid[y0:y1, x0:x1] + 0.5
        layer = np.zeros((y1 - y0, x1 - x0))
        for chunk in np.array_split(np.arange(len(run)), max(1, len(run) // 64)):
            prof = _spot(gx[None] - px[chunk, None, None], gy[None] - py[chunk, None, None], spot_w[chunk, None, None])
            # Volume conservation: each sample's Q·dt spread over its spot's (continuous) area.
            norm = np.pi * (spot_w[chunk] / 4) ** 2 * 2 * (1 - SPRAY_CUT * (1 + 4.5)) / (1 - SPRAY_CUT)
            vol = cap.flow_m3_s * dt[run[chunk]]
            layer += np.tensordot(vol / (norm * pixel_area), prof, axes=1)
        alpha = opacity * (1 - np.exp(-k_hide * layer))
        region = img[y0:y1, x0:x1]
        img[y0:y1, x0:x1] = region * (1 - alpha[..., None]) + color * alpha[..., None]
        film[y0:y1, x0:x1] += layer
    while f < len(frame_times):
        frames.append(img.copy())
        f += 1
    mse = None
    if job.target is not None:
        tgt = np.asarray(Image.fromarray(job.target).resize((w, h), Image.Resampling.LANCZOS), dtype=np.float64) / 255
        mse = float(np.mean((img - tgt) ** 2))
    return SimResult(img, film, frames, frame_times, mse)


def film_image(film: np.ndarray, target_m: float) -> np.ndarray:
    """Film thickness as grey: white = none, black ≥ four times the target film."""
    v = np.clip(film / (4 * target_m), 0, 1)
    return np.repeat((1 - v)[..., None], 3, axis=2)


def sim_topics(job: Job, res: SimResult) -> list[Topic]:
    """The simulated painting at the end of the job and the time-lapse frames at their robot times."""
    end = foxglove.nanoseconds(job.trajectory.t[-1])
    painting = Topic("/sim/painting", "foxglove.CompressedImage",
                     [(end, foxglove.compressed_image(png_bytes(res.painting), CANVAS_FRAME, end))])
    lapse = Topic("/sim/timelapse", "foxglove.CompressedImage",
                  [(ns, foxglove.compressed_image(png_bytes(f), CANVAS_FRAME, ns))
                   for ns, f in ((foxglove.nanoseconds(t), f) for t, f in zip(res.frame_times, res.frames))])
    return [painting, lapse]


def sim_backend(job: Job, cfg: SimConfig, ctx: PassContext):
    """Replay the trajectory with a spray deposition model: painting, film map, time-lapse, MSE."""
    if len(job.trajectory.t) == 0:
        raise SaypaintError("the job's trajectory is empty", "re-run the time pass")
    res = simulate(job, cfg)
    cap = job.motion
    painted = res.film > 0
    mean_film = float(res.film[painted].mean()) if painted.any() else 0.0
    msg = (f"simulated {job.trajectory.duration_s:.1f} s of painting; mean film where painted "
           f"{mean_film * 1e6:.1f} µm (target {cap.film_m * 1e6:.0f} µm), thickest {res.film.max() * 1e6:.1f} µm")
    if res.mse is not None:
        msg += f"; MSE against the target {res.mse:.5f}"
    ctx.log(msg)
    files = {"painting.png": png_bytes(res.painting), "film.png": png_bytes(film_image(res.film, cap.film_m)),
             "timelapse.gif": gif_bytes(res.frames, cfg.frame_ms)}
    return job, files, sim_topics(job, res)
