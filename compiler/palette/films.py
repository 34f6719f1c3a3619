"""Strokes that ask for a thinner film than the cap lays, painted as the colour they show.

A drawing's translucent shape (opacity 0.4, a 30 % fill) shows its colour mixed with what lies
beneath. The cap lays one film per pass: at its fastest a pass of a hatch line's width already
hides almost all of the layer below, so such a stroke cannot be painted as a thin film. It is
painted instead at the thinnest film the cap lays for its width, in the colour that makes the
same mix over what lies beneath: with a the wanted opacity, a₀ ≥ a the cap's least and b the
backdrop (the strokes painted before it, rendered with the spray profile), the colour is
b + (a / a₀)·(c − b), which over b at a₀ shows a·c + (1 − a)·b, as the drawing does.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from saypaint.job.ir import Job
from saypaint.passes import PassContext
from saypaint.physics import curvature, spray

FILM_PRECISION = 1e-4
"""Relative slack for a stroke's opacity against the cap's least (the fit keeps single precision)."""
MAX_BACKDROPS = 64
"""Most backdrops rendered; groups beyond share the latest one rendered before them."""


def least_opacities(job: Job) -> np.ndarray:
    """The thinnest film's opacity the cap can lay for each stroke (its narrowest width, tightest curve)."""
    return np.array([float(spray.opacity_range(job.motion, float(s.widths.min()), curvature.tightest_radius(s))[0])
                     for s in job.strokes])


def _groups(order: list[int], thin: np.ndarray, strokes) -> list[tuple[int, list[int]]]:
    """(position in the order, strokes) of each run of consecutive too-thin strokes of one colour and opacity."""
    out: list[tuple[int, list[int]]] = []
    for pos, i in enumerate(order):
        if not thin[i]:
            continue
        key = (strokes[i].color, strokes[i].opacity)
        if out and out[-1][0] + len(out[-1][1]) == pos and (strokes[out[-1][1][0]].color,
                                                            strokes[out[-1][1][0]].opacity) == key:
            out[-1][1].append(i)
        else:
            out.append((pos, [i]))
    return out


def composite_thin_films(job: Job, ctx: PassContext) -> Job:
    """The job with each stroke thinner than the cap's least film recoloured to show what the drawing shows."""
    from saypaint.compiler.render.strokes import render_strokes
    if job.motion is None or not job.strokes:
        return job
    least = least_opacities(job)
    wanted = np.array([s.opacity for s in job.strokes])
    thin = wanted < least * (1 - FILM_PRECISION)
    if not thin.any():
        return job
    order = list(job.plan.order) if job.plan is not None else list(range(len(job.strokes)))
    groups = _groups(order, thin, job.strokes)
    starts = sorted({pos for pos, _ in groups})
    if len(starts) > MAX_BACKDROPS:
        starts = [starts[int(k)] for k in np.linspace(0, len(starts) - 1, MAX_BACKDROPS)]
    backdrops = {pos: render_strokes(job.strokes, job.canvas, order=order[:pos], profile="spray", device=ctx.device)
                 if pos else None for pos in starts}
    strokes = list(job.strokes)
    ink, white = (0.0, 0.0, 0.0), dataclasses.replace(job.canvas, background=(1.0, 1.0, 1.0))
    for pos, members in groups:
        shown = max(p for p in starts if p <= pos) if any(p <= pos for p in starts) else 0
        backdrop = backdrops.get(shown)
        probe = [dataclasses.replace(job.strokes[i], color=ink, opacity=1.0) for i in members]
        cover = 1.0 - render_strokes(probe, white, profile="spray", device=ctx.device)[..., 0]
        if backdrop is None or cover.sum() <= 0:
            b = np.asarray(job.canvas.background)
        else:
            b = (backdrop * cover[..., None]).sum(axis=(0, 1)) / cover.sum()
        c = np.asarray(job.strokes[members[0]].color)
        for i in members:
            a, a0 = wanted[i], min(1.0, least[i])
            colour = np.clip(b + (a / a0) * (c - b), 0.0, 1.0)
            strokes[i] = dataclasses.replace(job.strokes[i], color=tuple(float(v) for v in colour), opacity=float(a0))
    ctx.log(f"{int(thin.sum())} stroke(s) in {len(groups)} group(s) ask for a thinner film than the cap lays "
            f"(opacity {wanted[thin].min():.2f}–{wanted[thin].max():.2f}, the cap's least {least[thin].min():.2f}): "
            "painted at its least in the colour they show over what lies beneath; a wider line "
            "(--set svg.hatch_width_m=…) lays a thinner film", "warning")
    return job.replace(strokes=tuple(strokes), trajectory=None, joint_trajectory=None)
