"""``sim`` back end: replay the timed trajectory on a simulated canvas with the spray model.

It reads only what the robot does: the trajectory (nozzle position, standoff, valve, loaded can),
the job's motion model (the cap's cone and flow, the paint's hiding) and the cans' colours — no
stroke opacity and no fitted colour. Deposition (``compiler.render.spray``): while paint flows the
cap lays Q·dt over its spot, of diameter w = 2·d·tan(θ/2) at standoff d, spread along the nozzle's
motion in that control period (sub-steps of at most σ/4, so a fast sweep paints a line, not a row
of dots; the valve opening and shutting, on average, halfway through the period after a change);
volume is conserved, so where the nozzle slows more paint lands. Each stroke's film hides
what is below by 1 − exp(−k·h), laid "over" it in painting order; films add up where strokes
overlap. Outputs: the painting (PNG), the film thickness map (PNG, white = none, black ≥ 4× the
target), a time-lapse (GIF), the painting's MSE against the target, the film figures (mean, 95th
percentile and largest where painted; the area where one pass alone lays more than the motion
model's ``max_film_m``), and the painting and time-lapse frames as job-file channels
(``/sim/painting``, ``/sim/timelapse``, on the robot's clock).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from PIL import Image

from saypaint.errors import SaypaintError
from saypaint.job import foxglove_messages as foxglove
from saypaint.job.ir import Job
from saypaint.job.mcapio import CANVAS_FRAME, Topic
from saypaint.job.pictures import gif_bytes, png_bytes
from saypaint.options import check_range, option
from saypaint.passes import PassContext, logged_number
from saypaint.physics import spray

SUBSTEP_SIGMAS = 0.25
"""Longest step between deposits, in units of the spot's σ."""


@dataclass(frozen=True)
class SimConfig:
    scale: float = option(1.0, "simulated raster size as a multiple of the canvas raster")
    frames: int = option(40, "time-lapse frames")
    frame_ms: int = option(100, "time-lapse frame duration (ms)")
    over: str = option("", "a picture (PNG) of the canvas as it stands, painted over instead of the bare canvas: "
                           "a touch-up's photo")

    def __post_init__(self):
        check_range("scale", self.scale, 0.1, 8)
        check_range("frames", self.frames, 1, 1000)
        check_range("frame_ms", self.frame_ms, 10, 10000)


@dataclass
class SimResult:
    painting: np.ndarray   # H×W×3 float in [0, 1]
    film: np.ndarray       # H×W total film (m)
    frames: list[np.ndarray]
    frame_times: list[float]
    mse: float | None
    single_pass_max_m: float
    """The thickest film one pass laid anywhere."""
    over_limit_px: int
    """Pixels where one pass alone laid more than the motion model's max_film_m."""


def deposits(t: np.ndarray, position: np.ndarray, spray_on: np.ndarray, spray_angle_rad: float, flow_m3_s: float,
             period: float):
    """(x, y, spot width, volume) of every deposit of one run of spraying samples, given with the
    samples just before and after it (not spraying) where there are such: the flow Q·dt of each
    control period between two spraying samples spread evenly along the move between them, in
    sub-steps of at most SUBSTEP_SIGMAS·σ. The valve switches at an unknown moment of the period
    between a spraying sample and a silent one (the control ``period``), on average halfway: that
    lays half a period's flow along the first (or last) half-period of the pass, extrapolated at
    the pass's speed."""
    n = len(t)
    legs = []                                   # (start, end, volume) of each sprayed stretch
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        if spray_on[k] and spray_on[k + 1]:
            legs.append((position[k], position[k + 1], flow_m3_s * dt))
            continue
        dt = min(dt, period)
        if spray_on[k] and k > 0 and spray_on[k - 1]:        # the valve shuts after sample k
            rate = (position[k] - position[k - 1]) / max(t[k] - t[k - 1], 1e-12)
            legs.append((position[k], position[k] + rate * dt / 2, flow_m3_s * dt / 2))
        elif spray_on[k]:                                    # a single spraying sample: a dot
            legs.append((position[k], position[k], flow_m3_s * dt / 2))
        elif spray_on[k + 1] and k + 2 < n and spray_on[k + 2]:  # the valve opens before sample k+1
            rate = (position[k + 2] - position[k + 1]) / max(t[k + 2] - t[k + 1], 1e-12)
            legs.append((position[k + 1] - rate * dt / 2, position[k + 1], flow_m3_s * dt / 2))
        elif spray_on[k + 1]:
            legs.append((position[k + 1], position[k + 1], flow_m3_s * dt / 2))
    if not legs:
        return np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
    a = np.array([leg[0] for leg in legs])
    b = np.array([leg[1] for leg in legs])
    volume = np.array([leg[2] for leg in legs])
    width = spray.spot_width(np.minimum(a[:, 2], b[:, 2]), spray_angle_rad)
    step = np.linalg.norm(b[:, :2] - a[:, :2], axis=1)
    count = np.maximum(1, np.ceil(step / (SUBSTEP_SIGMAS * spray.sigma(np.maximum(width, 1e-9)))).astype(np.int64))
    owner = np.repeat(np.arange(len(legs)), count)
    frac = (np.arange(len(owner)) - np.repeat(np.cumsum(count) - count, count) + 0.5) / count[owner]
    p = a[owner] + frac[:, None] * (b[owner] - a[owner])
    return p[:, 0], p[:, 1], spray.spot_width(p[:, 2], spray_angle_rad), volume[owner] / count[owner]


def canvas_as_it_stands(path: str, width: int, height: int) -> np.ndarray:
    """The picture at ``path``, on the sim's raster, in [0, 1]."""
    from saypaint.compiler.frontends.image import decode_image
    try:
        data = open(path, "rb").read()
    except OSError as exc:
        raise SaypaintError(f"cannot read sim.over {path}: {exc.strerror}", "give the photo touchup wrote") from None
    picture = decode_image(data, path, (1.0, 1.0, 1.0)).resize((width, height), Image.Resampling.LANCZOS)
    return np.asarray(picture, dtype=np.float64) / 255.0


def sprayed_runs(spray_on: np.ndarray) -> list[np.ndarray]:
    """The sample indices of each run of consecutive spraying samples, in painting order."""
    spraying = np.flatnonzero(spray_on)
    return np.split(spraying, np.flatnonzero(np.diff(spraying) != 1) + 1) if len(spraying) else []


def with_neighbours(run: np.ndarray, n: int) -> np.ndarray:
    """A run's samples with the silent ones just before and after it, where there are such."""
    ext = np.r_[run[0] - 1, run, run[-1] + 1]
    return ext[(ext >= 0) & (ext < n)]


def simulate(job: Job, cfg: SimConfig) -> SimResult:
    traj, canvas, motion = job.trajectory, job.canvas, job.motion
    if job.palette is None:
        raise SaypaintError("the sim paints with the job's cans, and this job has none", "run 'palette' first")
    h = max(1, round(canvas.raster_height * cfg.scale))
    w = max(1, round(canvas.raster_width * cfg.scale))
    ppm = w / canvas.width_m
    k_hide = spray.hiding_k(motion.film_m, motion.hiding)
    img = np.empty((h, w, 3))
    img[:] = canvas.background if not cfg.over else canvas_as_it_stands(cfg.over, w, h)
    film = np.zeros((h, w))
    colors = job.palette.rgb_array()
    runs = sprayed_runs(traj.spray)
    frame_times = list(np.linspace(traj.t[0], traj.t[-1], cfg.frames + 1)[1:])
    frames, f = [], 0
    thickest, over = 0.0, np.zeros((h, w), dtype=bool)
    for run in runs:
        while f < len(frame_times) and frame_times[f] < traj.t[run[0]]:
            frames.append(img.copy())
            f += 1
        can = int(traj.paint[run[0]])
        if not 0 <= can < len(colors):
            continue                        # verify reports spraying with no can loaded
        ext = with_neighbours(run, len(traj.t))
        x, y, spot_w, vol = deposits(traj.t[ext], traj.position[ext], traj.spray[ext], motion.spray_angle_rad,
                                     motion.flow_m3_s, 1.0 / traj.rate_hz)
        if len(x) == 0:
            continue
        px, py, spot_px = x * ppm, (canvas.height_m - y) * ppm, spot_w * ppm
        reach = 0.75 * spot_px.max() + 1
        x0, x1 = max(0, int(px.min() - reach)), min(w, int(math.ceil(px.max() + reach)) + 1)
        y0, y1 = max(0, int(py.min() - reach)), min(h, int(math.ceil(py.max() + reach)) + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        gy, gx = (np.mgrid[y0:y1, x0:x1] + 0.5) / ppm          # pixel centres, metres from the top left
        layer = np.zeros((y1 - y0, x1 - x0))
        for chunk in np.array_split(np.arange(len(px)), max(1, len(px) // 64)):
            dens = spray.spot_density(gx[None] - x[chunk, None, None],
                                      gy[None] - (canvas.height_m - y[chunk, None, None]), spot_w[chunk, None, None])
            layer += np.tensordot(vol[chunk], dens, axes=1)
        thickest = max(thickest, float(layer.max()))
        over[y0:y1, x0:x1] |= layer > motion.max_film_m * (1 + 1e-9)
        alpha = -np.expm1(-k_hide * layer)
        region = img[y0:y1, x0:x1]
        img[y0:y1, x0:x1] = region * (1 - alpha[..., None]) + colors[can] * alpha[..., None]
        film[y0:y1, x0:x1] += layer
    while f < len(frame_times):
        frames.append(img.copy())
        f += 1
    mse = None
    if job.target is not None:
        tgt = np.asarray(Image.fromarray(job.target).resize((w, h), Image.Resampling.LANCZOS), dtype=np.float64) / 255
        mse = float(np.mean((img - tgt) ** 2))
    return SimResult(img, film, frames, frame_times, mse, thickest, int(over.sum()))


PAINTED_M = 0.5e-6
"""Film below this (m) counts as unpainted in the figures: the spot's faint fringe."""


def film_figures(film: np.ndarray) -> tuple[float, float, float]:
    """(mean, 95th percentile, largest) film where painted (m)."""
    painted = film[film > PAINTED_M]
    if painted.size == 0:
        return 0.0, 0.0, 0.0
    return float(painted.mean()), float(np.percentile(painted, 95)), float(painted.max())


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


MSE_LOGGED = "MSE against the target"


def logged_mse(job: Job) -> float | None:
    """The MSE the last sim run logged in the job's provenance (None if none ran or there was no target)."""
    return logged_number(job, "sim", MSE_LOGGED)


def sim_backend(job: Job, cfg: SimConfig, ctx: PassContext):
    """Replay the trajectory with a spray deposition model: painting, film map, time-lapse, MSE."""
    if len(job.trajectory.t) == 0:
        raise SaypaintError("the job's trajectory is empty", "re-run the time pass")
    res = simulate(job, cfg)
    cap = job.motion
    mean, p95, most = film_figures(res.film)
    msg = (f"simulated {job.trajectory.duration_s:.1f} s of painting; film where painted: mean {mean * 1e6:.1f} µm, "
           f"95th percentile {p95 * 1e6:.1f} µm, thickest {most * 1e6:.1f} µm; one pass at most "
           f"{res.single_pass_max_m * 1e6:.1f} µm (limit {cap.max_film_m * 1e6:.0f} µm, exceeded on "
           f"{res.over_limit_px} px)")
    if res.mse is not None:
        msg += f"; {MSE_LOGGED} {res.mse:.5f}"
    ctx.log(msg)
    files = {"painting.png": png_bytes(res.painting), "film.png": png_bytes(film_image(res.film, cap.film_m)),
             "timelapse.gif": gif_bytes(res.frames, cfg.frame_ms)}
    return job, files, sim_topics(job, res)
