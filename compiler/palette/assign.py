"""``palette`` pass: every stroke gets a spray can.

Each stroke weighs in by its visible area in the current painting order (what a viewer sees of it),
and colour error is CIEDE2000. Modes:

* ``fixed`` — exactly the given cans; each stroke takes its nearest (ΔE) can.
* ``select`` — at most ``cans`` cans chosen from a larger catalogue to minimise the visible-area
  weighted ΔE: facility location, solved with cvxpy (see palette_math.select); the objective and
  a lower bound are logged.
* ``design`` — ``cans`` free colours (custom-mixed paint): alternating assignment and a QP centre
  update inside the sRGB gamut box (cvxpy/OSQP).

Strokes that already carry indices into an identical palette (a palette-constrained fit) keep them.
A stroke that asks for a thinner film than the cap lays first takes the colour it shows over what
lies beneath (``films``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from saypaint.calibrations import CALIBRATION_HELP, with_record
from saypaint.compiler.palette import colours as pm
from saypaint.compiler.palette.films import composite_thin_films
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Paint, Palette
from saypaint.options import check_range, option
from saypaint.palettes import MAX_CANS, MAX_CATALOGUE, load_palette
from saypaint.passes import PassContext


@dataclass(frozen=True)
class PaletteConfig:
    mode: Literal["fixed", "select", "design"] = option("fixed", "fixed: use the given cans; select: choose from "
                                                       "a catalogue; design: free colours")
    palette: str = option("default-24", "cans (fixed) or catalogue (select): a shipped name or a .gpl/.json file")
    cans: int = option(24, "most cans a job may use (select and design choose this many)")
    solver: Literal["auto", "milp", "lp"] = option("auto", "select: MILP when a solver is installed, or force the "
                                                   "LP relaxation + rounding + local improvement")
    design_iterations: int = option(20, "design: alternations of assignment and QP centre update")
    calibration: str = option("", CALIBRATION_HELP)

    def __post_init__(self):
        check_range("cans", self.cans, 1, MAX_CANS)
        check_range("design_iterations", self.design_iterations, 1, 1000)
        if self.mode == "design":
            return
        paints = len(load_palette(self.palette, max_paints=MAX_CATALOGUE, calibration=self.calibration).paints)
        if self.mode == "fixed" and paints > self.cans:
            raise SaypaintError(f"palette '{self.palette}' has {paints} cans, more than cans={self.cans}",
                                "use --set mode=select to choose that many from it, or a palette with fewer cans")


def _order(job: Job):
    return job.plan.order if job.plan is not None else None


def stroke_weights(job: Job, device: str) -> np.ndarray:
    """Visible area (pixels) of each stroke in the current painting order; never zero."""
    from saypaint.compiler.render.strokes import visible_areas
    return visible_areas(job.strokes, job.canvas, order=_order(job), device=device) + 1e-6


def _apply(job: Job, palette: Palette, assignment: np.ndarray) -> Job:
    rgb = palette.rgb_array()
    strokes = tuple(replace(s, paint=int(a), color=tuple(rgb[a])) for s, a in zip(job.strokes, assignment))
    return job.replace(strokes=strokes, palette=palette, trajectory=None, joint_trajectory=None)


def _already_assigned(job: Job, palette: Palette) -> bool:
    return (job.palette == palette and all(s.paint is not None for s in job.strokes))


def palette_pass(job: Job, cfg: PaletteConfig, ctx: PassContext) -> Job:
    """Give every stroke a spray can: fixed cans, cans selected from a catalogue, or designed colours."""
    job = with_record(job, cfg.calibration)
    job = composite_thin_films(job, ctx)
    colors = np.array([s.color for s in job.strokes])
    target_lab = pm.lab(colors)
    if cfg.mode == "fixed":
        palette = load_palette(cfg.palette, max_paints=cfg.cans, calibration=cfg.calibration)
        if _already_assigned(job, palette):
            ctx.log(f"strokes already use the {len(palette.paints)} cans of '{palette.name}' (constrained fit)")
            return job
        cost = pm.delta_e(target_lab, pm.lab(palette.rgb_array()))
        assignment = pm.assign(cost)
        weights = stroke_weights(job, ctx.device)
        err = float((cost[np.arange(len(cost)), assignment] * weights).sum() / weights.sum())
        ctx.log(f"assigned {len(colors)} strokes to the {len(palette.paints)} cans of '{palette.name}': "
                f"visible-area weighted mean ΔE2000 {err:.2f}")
        return _apply(job, palette, assignment)

    weights = stroke_weights(job, ctx.device)
    if cfg.mode == "select":
        catalogue = load_palette(cfg.palette, max_paints=MAX_CATALOGUE, calibration=cfg.calibration)
        cost_w = pm.delta_e(target_lab, pm.lab(catalogue.rgb_array())) * weights[:, None]
        try:
            sel = pm.select(cost_w, cfg.cans, cfg.solver, points=target_lab, rng=ctx.rng("select"))
        except RuntimeError as exc:
            raise SaypaintError(f"palette select: {exc}", "use --set solver=lp or install HiGHS (highspy)") from None
        palette = Palette(paints=tuple(catalogue.paints[i] for i in sel.chosen),
                          name=f"{cfg.cans} from {catalogue.name}")
        total = weights.sum()
        ctx.log(f"selected {len(sel.chosen)} of {len(catalogue.paints)} cans by {sel.method}: weighted mean ΔE2000 "
                f"{sel.objective / total:.3f}, lower bound {sel.bound / total:.3f} "
                f"(gap {100 * (sel.objective - sel.bound) / max(sel.objective, 1e-12):.2f} %)")
        return _apply(job, palette, sel.assignment)

    centres, assignment, history = pm.design(colors, weights, cfg.cans, ctx.rng("design"), cfg.design_iterations)
    used = np.unique(assignment)
    remap = np.full(len(centres), -1)
    remap[used] = np.arange(len(used))
    paints = tuple(Paint(f"mix-{j + 1:02d} #{''.join(f'{round(c * 255):02x}' for c in centres[i])}", tuple(centres[i]))
                   for j, i in enumerate(used))
    palette = Palette(paints=paints, name=f"designed {len(paints)}")
    ctx.log(f"designed {len(paints)} colours: weighted mean ΔE2000 {history[0] / weights.sum():.3f} → "
            f"{history[-1] / weights.sum():.3f} in {len(history) - 1} alternations")
    return _apply(job, palette, remap[assignment])
