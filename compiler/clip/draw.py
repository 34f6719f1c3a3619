"""Stage I+II, ``draw``: prompt → strokes end to end (the CLIPDraw recipe).

Strokes are rendered differentiably; each step makes 4 augmented copies (RandomPerspective(0.5)
then RandomResizedCrop to CLIP's input, scale 0.7–0.9), and Adam (1.0 / 0.1 / 0.01 for points /
widths / colours, the points' rate annealed by a cosine to a tenth) maximises their mean cosine
similarity to the prompt minus the similarity to any negative prompts. The report's improvements,
each an option: a background colour suited to the prompt (flat swatches — the palette's cans when
one is set — ranked by CLIP), initialisation from a picture (the job's target, e.g. from
``retrieve``), and random restarts (R starts, the best few kept after a few dozen steps and
continued). With a palette, colours are tied to its cans during the fit (annealed softmax over
per-stroke logits, one-hot for the last fifth). No host–device sync in the loop except every
``report_every`` steps for the progress bar.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch

from saypaint.compiler.clip.config import DrawConfig
from saypaint.compiler.clip.model import Clip
from saypaint.compiler.fit import bounds
from saypaint.compiler.fit.config import can_runs_budget
from saypaint.compiler.fit.initial import default_length_px, image_strokes, random_strokes
from saypaint.compiler.fit.params import StrokeParams, to_ir_strokes
from saypaint.compiler.fit.raster import (
    FitSettings,
    LayerSchedule,
    initial_logits,
    make_optimizer,
    palette_colors,
    project,
    render_params,
)
from saypaint.compiler.fit.vectorize import paintable_widths
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.palettes import load_palette
from saypaint.passes import PassContext

SWATCHES = {"white": (1.0, 1.0, 1.0), "black": (0.05, 0.05, 0.05), "grey": (0.5, 0.5, 0.5),
            "sky": (0.55, 0.75, 0.95), "grass": (0.35, 0.65, 0.3), "sand": (0.9, 0.8, 0.6),
            "night": (0.1, 0.1, 0.3), "red": (0.8, 0.2, 0.2)}


class Augment:
    """RandomPerspective(distortion 0.5) then RandomResizedCrop(size, scale 0.7–0.9, ratio 3/4–4/3)
    per copy, as torchvision defines them, written with grid_sample and slicing so gradients flow
    (torchvision's perspective kernel fills its border in place, which autograd cannot follow).
    Random numbers come from ``generator``, or torch's global generator (seeded by the pass)."""

    def __init__(self, size: int, copies: int, distortion: float = 0.5, scale=(0.7, 0.9), ratio=(3 / 4, 4 / 3),
                 generator: torch.Generator | None = None):
        self.size, self.copies, self.distortion, self.scale, self.ratio = size, copies, distortion, scale, ratio
        self.generator = generator

    def _perspective(self, x: torch.Tensor) -> torch.Tensor:
        _, h, w = x.shape
        dx, dy = self.distortion * w / 2, self.distortion * h / 2
        r = torch.rand(8, generator=self.generator).tolist()
        start = [(0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1)]
        end = [(r[0] * dx, r[1] * dy), (w - 1 - r[2] * dx, r[3] * dy), (w - 1 - r[4] * dx, h - 1 - r[5] * dy),
               (r[6] * dx, h - 1 - r[7] * dy)]
        # Homography taking output (end) coordinates back to input (start) coordinates.
        a = []
        b = []
        for (x0, y0), (x1, y1) in zip(start, end):
            a.append([x1, y1, 1, 0, 0, 0, -x0 * x1, -x0 * y1])
            a.append([0, 0, 0, x1, y1, 1, -y0 * x1, -y0 * y1])
            b += [x0, y0]
        c = np.linalg.solve(np.array(a, dtype=np.float64), np.array(b, dtype=np.float64))
        hm = torch.tensor(np.r_[c, 1.0].reshape(3, 3), dtype=x.dtype, device=x.device)
        ys, xs = torch.meshgrid(torch.arange(h, dtype=x.dtype, device=x.device),
                                torch.arange(w, dtype=x.dtype, device=x.device), indexing="ij")
        pts = torch.stack([xs, ys, torch.ones_like(xs)], -1) @ hm.T
        src = pts[..., :2] / pts[..., 2:]
        grid = torch.stack([src[..., 0] / (w - 1) * 2 - 1, src[..., 1] / (h - 1) * 2 - 1], -1)
        return torch.nn.functional.grid_sample(x[None], grid[None], mode="bilinear", padding_mode="zeros",
                                               align_corners=True)[0]

    def _crop(self, x: torch.Tensor) -> torch.Tensor:
        _, h, w = x.shape
        area = h * w
        for _ in range(10):
            u = float(torch.rand(1, generator=self.generator))
            v = float(torch.rand(1, generator=self.generator))
            target = area * (self.scale[0] + (self.scale[1] - self.scale[0]) * u)
            log_r = math.log(self.ratio[0]) + (math.log(self.ratio[1]) - math.log(self.ratio[0])) * v
            aspect = math.exp(log_r)
            cw, ch = int(round(math.sqrt(target * aspect))), int(round(math.sqrt(target / aspect)))
            if 0 < cw <= w and 0 < ch <= h:
                top = int(torch.randint(0, h - ch + 1, (1,), generator=self.generator))
                left = int(torch.randint(0, w - cw + 1, (1,), generator=self.generator))
                break
        else:
            ch, cw, top, left = h, w, 0, 0
        crop = x[:, top:top + ch, left:left + cw]
        return torch.nn.functional.interpolate(crop[None], size=(self.size, self.size), mode="bilinear",
                                               align_corners=False)[0]

    def __call__(self, img: torch.Tensor) -> torch.Tensor:
        x = img.permute(2, 0, 1)
        return torch.stack([self._crop(self._perspective(x)) for _ in range(self.copies)])


def similarity(clip: Clip, img: torch.Tensor, text: torch.Tensor, negatives: torch.Tensor | None,
               weight: float, augment: Augment) -> torch.Tensor:
    """Mean cosine similarity of the augmented copies to the prompt, minus weighted negatives."""
    emb = clip.encode_images(augment(img.clamp(0, 1)))
    score = (emb @ text).mean()
    if negatives is not None:
        score = score - weight * (emb @ negatives.T).mean()
    return score


@torch.no_grad()
def best_background(clip: Clip, text: torch.Tensor, colors: dict[str, tuple]) -> tuple[str, tuple]:
    """The flat swatch CLIP finds most similar to the prompt."""
    names = list(colors)
    flat = torch.tensor([colors[n] for n in names], dtype=torch.float32, device=clip.device)
    imgs = flat[:, :, None, None].expand(-1, 3, clip.image_size, clip.image_size)
    scores = clip.encode_images(imgs) @ text
    i = int(torch.argmax(scores))
    return names[i], colors[names[i]]


@dataclass
class Run:
    params: StrokeParams
    logits: torch.Tensor | None
    opt: torch.optim.Adam
    score: float = -math.inf
    augment: Augment | None = None
    """The run's own augmentations (a restart's); None: the pass's shared ones."""


def start_run(cfg: DrawConfig, job: Job, settings: FitSettings, cans, background, gen, device) -> Run:
    h, w = job.canvas.raster_height, job.canvas.raster_width
    width_px = math.sqrt(settings.min_width_px * settings.max_width_px)
    if cfg.init == "target":
        if job.target is None:
            raise SaypaintError("draw init=target needs a target picture", "run retrieve first or use init=random")
        tgt = torch.as_tensor(np.asarray(job.target, dtype=np.float32) / 255.0, device=device)
        p = image_strokes(tgt, background, cfg.strokes, cfg.segments, width_px, default_length_px(h, w), gen,
                          cfg.profile)
    else:
        p = random_strokes(cfg.strokes, h, w, cfg.segments, 0.1, width_px, gen, device=device)
        p.opacity = torch.ones_like(p.opacity)
    for t in (p.points, p.widths, p.colors):
        t.requires_grad_(True)
    logits = None
    if cans is not None:
        logits = initial_logits(p.colors.detach(), cans)
        p.colors.requires_grad_(False)
    return Run(p, logits, make_optimizer(p, settings, logits))


def draw_step(run: Run, it: int, total: int, cfg: DrawConfig, settings: FitSettings, clip: Clip, text, neg, cans,
          background, augment, h: int, w: int) -> torch.Tensor:
    for group in run.opt.param_groups[:1]:
        group["lr"] = cfg.lr_points * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * it / max(1, total))))
    run.opt.zero_grad(set_to_none=True)
    if run.logits is not None:
        hard = it >= total - max(1, total // 5)
        run.params.colors = palette_colors(run.logits, cans, settings, it, hard)
    img = render_params(run.params, h, w, background, settings)
    score = similarity(clip, img, text, neg, cfg.negative_weight, run.augment or augment)
    (-score).backward()
    run.opt.step()
    project(run.params, settings, h, w)
    if run.logits is not None and settings.can_runs is not None:
        layers = LayerSchedule(settings)
        if layers.due(it):
            layers.layer(run.params, run.opt, run.logits, None)
    return score.detach()


def restart_task(cfg: DrawConfig, job: Job, settings: FitSettings, cans, background, text, neg, seeds: tuple[int, int],
                 steps: int, device: str) -> dict:
    """One restart's first ``steps`` steps, single-threaded with deterministic kernels so that it
    gives the same bits in this process, a local worker or a Ray task: its strokes, colour logits,
    optimiser state, similarity and augmentation generator's state. Pure, for any executor."""
    from saypaint.run.reproducible import deterministic
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        clip = cfg.clip(device)
        init, augmenting = (torch.Generator().manual_seed(s) for s in seeds)
        run = start_run(cfg, job, settings, cans, background, init, device)
        run.augment = Augment(clip.image_size, cfg.augmentations, generator=augmenting)
        h, w = job.canvas.raster_height, job.canvas.raster_width
        with deterministic(device):
            for it in range(steps):
                run.score = draw_step(run, it, cfg.iterations, cfg, settings, clip, text, neg, cans, background,
                                      None, h, w)
    finally:
        torch.set_num_threads(threads)
    p = run.params
    return {"params": [t.detach().cpu() for t in p.tensors()], "n_segments": p.n_segments.cpu(),
            "logits": None if run.logits is None else run.logits.detach().cpu(), "opt": run.opt.state_dict(),
            "score": float(run.score), "augment": augmenting.get_state()}


def resumed(state: dict, settings: FitSettings, cans, image_size: int, copies: int, device: str) -> Run:
    """A restart's run rebuilt from ``restart_task``'s result, to go on where it stopped."""
    points, widths, colors, opacity = (t.to(device) for t in state["params"])
    params = StrokeParams(points, widths, colors, opacity, state["n_segments"].to(device))
    logits = None if state["logits"] is None else state["logits"].to(device)
    for t in (params.points, params.widths) + ((params.colors,) if logits is None else ()):
        t.requires_grad_(True)
    if logits is not None:
        logits.requires_grad_(True)
    opt = make_optimizer(params, settings, logits)
    opt.load_state_dict(state["opt"])
    augmenting = torch.Generator()
    augmenting.set_state(state["augment"])
    return Run(params, logits, opt, state["score"], Augment(image_size, copies, generator=augmenting))


def restarted(cfg: DrawConfig, job: Job, settings: FitSettings, cans, background, text, neg, first: int,
              image_size: int, ctx: PassContext) -> list[Run]:
    """Every restart's first steps as independent tasks (each seeded from the pass and its number,
    so the executor never changes the result); the ``keep`` best, ready to go on."""
    from saypaint.run.executors import run_tasks, step_executor
    executor = step_executor(cfg, ctx.device)
    tasks = [(cfg, job, settings, cans, background, text, neg,
              (ctx.step_seed(f"init {r}"), ctx.step_seed(f"augment {r}")), first, ctx.device)
             for r in range(cfg.restarts)]
    states: list = [None] * len(tasks)
    for i, result in ctx.progress(run_tasks(restart_task, tasks, executor), total=len(tasks), desc="restarts"):
        if isinstance(result, Exception):
            raise result
        states[i] = result
    scores = np.array([s["score"] for s in states])
    kept = np.argsort(-scores, kind="stable")[:cfg.keep]
    best = np.round(np.sort(scores)[::-1], 4).tolist()
    ctx.log(f"{cfg.restarts} restarts after {first} steps: similarities {best}; kept {cfg.keep}")
    return [resumed(states[i], settings, cans, image_size, cfg.augmentations, ctx.device) for i in kept]


def draw_pass(job: Job, cfg: DrawConfig, ctx: PassContext) -> Job:
    """Prompt → strokes: maximise CLIP similarity of augmented renders to the prompt (CLIPDraw)."""
    device = ctx.device
    clip = cfg.clip(device)
    torch.manual_seed(ctx.step_seed("augment"))  # the augmentations draw from torch's global generator
    text = clip.encode_texts([job.prompt])[0]
    neg = clip.encode_texts(list(cfg.negative)) if cfg.negative else None
    palette = None if cfg.palette == "free" else load_palette(cfg.palette, calibration=cfg.calibration)
    cans = None if palette is None else torch.tensor(palette.rgb_array(), dtype=torch.float32, device=device)
    canvas = job.canvas
    if cfg.background == "auto":
        swatches = {p.name: p.rgb for p in palette.paints} if palette is not None else SWATCHES
        name, rgb = best_background(clip, text, swatches)
        canvas = replace(canvas, background=tuple(float(v) for v in rgb))
        ctx.log(f"background: {name} (best suited to the prompt among {len(swatches)} swatches)")
    job = job.replace(canvas=canvas)
    h, w = canvas.raster_height, canvas.raster_width
    ppm = canvas.pixels_per_m
    min_width_m, max_width_m = paintable_widths(job, cfg.min_width_m, cfg.max_width_m, ctx)
    settings = FitSettings(iterations=cfg.iterations, lr_points=cfg.lr_points, lr_widths=cfg.lr_widths,
                           lr_colors=cfg.lr_colors, min_width_px=min_width_m * ppm,
                           max_width_px=max_width_m * ppm, learn_opacity=False, profile=cfg.profile,
                           palette=None if palette is None else tuple(map(tuple, palette.rgb_array())),
                           tau_start=1.0, tau_end=0.02, can_runs=can_runs_budget(cfg.can_runs, "draw"),
                           opacity_bounds=bounds.fit_bounds(job.motion, ppm) if cfg.profile == "spray" else None)
    background = torch.tensor(canvas.background, dtype=torch.float32, device=device)
    augment = Augment(clip.image_size, cfg.augmentations)
    first = min(cfg.restart_iterations, cfg.iterations) if cfg.restarts > 1 else 0
    if cfg.restarts > 1:      # every restart runs a few dozen steps, as a task of its own; keep the best
        runs = restarted(cfg, job, settings, cans, background, text, neg, first, clip.image_size, ctx)
    else:
        runs = [start_run(cfg, job, settings, cans, background, torch.Generator().manual_seed(ctx.step_seed("init")),
                          device)]

    def advance(run: Run, it: int) -> None:
        run.score = draw_step(run, it, cfg.iterations, cfg, settings, clip, text, neg, cans, background, augment, h, w)

    bar = ctx.progress(range(first, cfg.iterations), total=cfg.iterations - first, desc="draw")
    for it in bar:
        for run in runs:
            advance(run, it)
        if hasattr(bar, "set_postfix") and (it % cfg.report_every == 0 or it == cfg.iterations - 1):
            bar.set_postfix(similarity=f"{float(max(r.score for r in runs)):.4f}")
    with torch.no_grad():  # final similarity of each kept run (no augmentation noise: the mean of 8 copies)
        final = []
        for run in runs:
            if run.logits is not None:
                run.params.paint = torch.argmax(run.logits, dim=1)
                run.params.colors = cans[run.params.paint].clone()
            img = render_params(run.params, h, w, background, settings)
            final.append(float(similarity(clip, img, text, neg, cfg.negative_weight, Augment(clip.image_size, 8))))
    best = runs[int(np.argmax(final))]
    ctx.log(f"drew {cfg.strokes} strokes in {cfg.iterations} steps with CLIP {clip.key}: similarity {max(final):.4f}")
    return job.replace(strokes=to_ir_strokes(best.params, canvas, palette), palette=palette, plan=None,
                       trajectory=None, joint_trajectory=None)
