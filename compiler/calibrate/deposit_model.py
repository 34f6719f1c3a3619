"""The sim's painting of a trajectory as a differentiable function of the cap's cone, its flow
times the paint's hiding power, and the cans' colours.

The robot's path is fixed — a calibration measures the cap and the paint on a sheet whose
trajectory is known — so everything the sim computes from the path alone is computed once: the
deposits of every sprayed run (``backends.sim.deposits`` at unit flow, so each deposit's volume is
its share of the spray time), and, for every deposit, the pixels its spot can reach at the widest
cone the fit allows, with their distances. What the cap and the paint set stays in torch: the
spot's σ = d·tan(θ/2)/2 from the cone, the deposit p(r) (the cut Gaussian of
``saypaint.physics.spray``), a run's film F per unit flow, its alpha 1 − exp(−s·F) with s = k·Q
(a photo shows the flow Q and the hiding power k only as this product), and the composite "over"
in painting order, done for every pixel at once from each run's film and the film of the runs
laid over it. Deposits of a run closer than half a spot's σ are merged (their sum differs from the
sim's finer steps by far less than a photo's noise), which keeps the pixel pairs few.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from saypaint.backends.sim import deposits, sprayed_runs, with_neighbours
from saypaint.compiler.calibrate.rectify import raster_size
from saypaint.job.ir import Job
from saypaint.physics import spray

MERGE_SIGMAS = 0.5
"""Deposits of one run nearer than this many σ (at the job's cone) become one."""
WIDEST = 1.6
"""The widest cone the fit allows, as a multiple of the job's tan(θ/2): pixel pairs reach that far."""
MOST_BLUR_M = 0.0015
"""The most blur (σ, m) a photo may have: pixel pairs reach that much farther."""


@dataclass(frozen=True)
class RunDeposits:
    """Every sprayed run's deposits at unit flow: position (m), standoff (m), spray time (s)."""

    run: np.ndarray
    x: np.ndarray
    y: np.ndarray
    standoff: np.ndarray
    seconds: np.ndarray
    can: np.ndarray
    """Per run: the can loaded (−1: none, which the sim skips)."""


def _merged(x, y, d, seconds, spacing):
    """One run's deposits merged into bins ``spacing`` long along their path (time-weighted means)."""
    step = np.hypot(np.diff(x), np.diff(y))
    bins = np.floor(np.r_[0.0, np.cumsum(step)] / spacing).astype(np.int64)
    _, inverse = np.unique(bins, return_inverse=True)
    total = np.bincount(inverse, seconds)
    mean = [np.bincount(inverse, seconds * v) / np.maximum(total, 1e-300) for v in (x, y, d)]
    return (*mean, total)


def run_deposits(job: Job) -> RunDeposits:
    """The deposits the sim lays for ``job``'s trajectory, at unit flow, merged."""
    traj, motion = job.trajectory, job.motion
    parts, cans = [], []
    for r, run in enumerate(sprayed_runs(traj.spray)):
        ext = with_neighbours(run, len(traj.t))
        x, y, width, seconds = deposits(traj.t[ext], traj.position[ext], traj.spray[ext], motion.spray_angle_rad,
                                        1.0, 1.0 / traj.rate_hz)
        cans.append(int(traj.paint[run[0]]))
        if len(x) == 0:
            continue
        d = spray.standoff_for_width(width, motion.spray_angle_rad)
        spacing = MERGE_SIGMAS * float(spray.sigma(np.min(width)))
        merged = _merged(x, y, d, seconds, max(spacing, 1e-6))
        parts.append((np.full(len(merged[0]), r), *merged))
    if not parts:
        empty = np.zeros(0)
        return RunDeposits(empty.astype(np.int64), empty, empty, empty, empty, np.asarray(cans, dtype=np.int64))
    cols = [np.concatenate(c) for c in zip(*parts)]
    return RunDeposits(cols[0].astype(np.int64), *cols[1:], can=np.asarray(cans, dtype=np.int64))


@dataclass
class DepositModel:
    """The pixel pairs of a job's deposits on a raster, sorted for compositing, and the torch
    function from (cone scale, hiding power, colours) to the painting."""

    height: int
    width: int
    ppm: float
    tan_half: float
    """tan(θ/2) of the job's cone: the fit's cone is a multiple of it."""
    background: np.ndarray
    can_of_key: torch.Tensor
    pixel_of_key: torch.Tensor
    pair_key: torch.Tensor
    pair_r2: torch.Tensor
    pair_d: torch.Tensor
    pair_seconds: torch.Tensor
    later: torch.Tensor
    """Per key (run, pixel), sorted by pixel then run: index of the pixel's last key (for suffix sums)."""
    reached: np.ndarray
    """(H, W) bool: pixels some deposit reaches at the widest cone."""

    @property
    def keys(self) -> int:
        return len(self.can_of_key)

    def films(self, cone_scale: torch.Tensor, blur_m: torch.Tensor | float = 0.0) -> torch.Tensor:
        """Per key, the film (m per unit flow, m³/s) that run lays on that pixel, seen through a
        photo's blur of σ ``blur_m`` (which widens every spot alike: σ² adds)."""
        spot = self.pair_d * (self.tan_half * cone_scale * 0.5)
        var = spot * spot + blur_m * blur_m
        g = torch.exp(-0.5 * self.pair_r2 / var)
        p = (g - spray._CUT).clamp(min=0.0) / (spray._NORM * var)
        return torch.zeros(self.keys, dtype=p.dtype).index_add_(0, self.pair_key, self.pair_seconds * p)

    def weights(self, cone_scale: torch.Tensor, power: torch.Tensor, blur_m: torch.Tensor | float = 0.0):
        """(background's share per pixel (P,), each can's share per pixel (cans, P)): the painting
        is background·T + Σ colour·W, linear in the colours."""
        film = self.films(cone_scale, blur_m)
        hidden = power * film                                   # −log(1 − α) of each key
        inclusive = torch.cumsum(hidden, 0)
        total = inclusive[self.later]                           # the pixel's all-keys sum, per key
        above = total - inclusive                               # the runs laid after this one there
        share = -torch.expm1(-hidden) * torch.exp(-above)
        pixels = self.height * self.width
        bare = torch.exp(-torch.zeros(pixels, dtype=film.dtype).index_add_(0, self.pixel_of_key, hidden))
        cans = int(self.can_of_key.max()) + 1 if self.keys else 0
        w = torch.zeros(cans * pixels, dtype=film.dtype).index_add_(0, self.can_of_key * pixels + self.pixel_of_key,
                                                                     share)
        return bare, w.reshape(cans, pixels)

    def painting(self, cone_scale, power, colours: torch.Tensor, blur_m=0.0) -> torch.Tensor:
        """(H·W, 3) the painting with these parameters (colours (cans, 3))."""
        bare, w = self.weights(cone_scale, power, blur_m)
        bg = torch.as_tensor(self.background, dtype=bare.dtype)
        return bare[:, None] * bg[None] + w.T @ colours[: w.shape[0]]


def deposit_model(job: Job, scale: float, deps: RunDeposits | None = None) -> DepositModel:
    """The pixel pairs of ``job``'s deposits on its canvas raster at ``scale``."""
    canvas, motion = job.canvas, job.motion
    deps = run_deposits(job) if deps is None else deps
    h, w = raster_size(canvas, scale)
    ppm = w / canvas.width_m
    tan_half = math.tan(motion.spray_angle_rad / 2)
    keep = deps.can[deps.run] >= 0
    x, y, d, sec, run = (a[keep] for a in (deps.x, deps.y, deps.standoff, deps.seconds, deps.run))
    reach_m = 3 * np.hypot(d * tan_half * WIDEST / 2, MOST_BLUR_M)   # 3σ at the widest cone, blurred
    cx, cy = x * ppm - 0.5, (canvas.height_m - y) * ppm - 0.5  # pixel coordinates of each centre
    radius = np.ceil(reach_m * ppm).astype(np.int64)
    pix, dep, r2 = [], [], []
    for rad in np.unique(radius):
        which = np.flatnonzero(radius == rad)
        oy, ox = np.mgrid[-rad:rad + 1, -rad:rad + 1]
        ox, oy = ox.ravel(), oy.ravel()
        col = np.round(cx[which])[:, None].astype(np.int64) + ox[None]
        row = np.round(cy[which])[:, None].astype(np.int64) + oy[None]
        dist2 = ((col + 0.5) / ppm - x[which, None]) ** 2 \
            + ((row + 0.5) / ppm - (canvas.height_m - y[which, None])) ** 2
        ok = (col >= 0) & (col < w) & (row >= 0) & (row < h) & (dist2 < reach_m[which, None] ** 2)
        pix.append((row * w + col)[ok])
        dep.append(np.broadcast_to(which[:, None], ok.shape)[ok])
        r2.append(dist2[ok])
    pix, dep, r2 = (np.concatenate(a) if a else np.zeros(0, dtype=t) for a, t in
                    zip((pix, dep, r2), (np.int64, np.int64, np.float64)))
    runs = int(run.max()) + 1 if len(run) else 0
    code = pix * max(runs, 1) + run[dep]                       # sorted by pixel, then run (painting order)
    keys, pair_key = np.unique(code, return_inverse=True)
    key_pixel, key_run = keys // max(runs, 1), keys % max(runs, 1)
    last = np.r_[np.flatnonzero(np.diff(key_pixel)), len(keys) - 1] if len(keys) else np.zeros(0, dtype=np.int64)
    later = np.repeat(last, np.diff(np.r_[-1, last]))
    reached = np.zeros(h * w, dtype=bool)
    reached[key_pixel] = True
    t = torch.as_tensor
    return DepositModel(h, w, ppm, tan_half, np.asarray(canvas.background, dtype=np.float64),
                        t(deps.can[key_run]), t(key_pixel), t(pair_key), t(r2), t(d[dep]), t(sec[dep]), t(later),
                        reached.reshape(h, w))
