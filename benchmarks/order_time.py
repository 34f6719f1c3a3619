"""Ordering and timing on a 1024-stroke job.

The job: 1024 strokes fitted to skimage's astronaut (1 m canvas, 256 px, random start, 40
palette-constrained iterations with default-24, widths 8–40 mm). Compared: (a) the fit's own order,
(b) greedy nearest-neighbour with flipping that ignores precedence (and so changes the picture),
(c) saypaint's order pass. Also times both passes and the duration's ratio to its lower bound.

    python benchmarks/order_time.py [--strokes 1024] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from PIL import Image
from skimage import data

import saypaint
from saypaint.compiler.plan_metrics import endpoints, paint_changes, travel_lengths
from saypaint.compiler.renderer import render_strokes
from saypaint.ir import Canvas, Job, Plan


def fitted_job(n: int, width_m: float = 1.0) -> Job:
    img = np.asarray(Image.fromarray(data.astronaut()).resize((256, 256), Image.Resampling.LANCZOS))
    job = Job(canvas=Canvas(width_m=width_m, height_m=width_m), target=img)
    return saypaint.run_pass("vectorize", job, strokes=n, iterations=40, init="random", segments=2, seed=0)


def nearest_neighbour(job: Job) -> Plan:
    """Greedy nearest stroke end with flipping, blind to precedence and paint."""
    first, last = endpoints(job.strokes)
    n = len(first)
    left = np.ones(n, dtype=bool)
    pos = np.array([0.0, job.canvas.height_m])
    order, rev = [], []
    for _ in range(n):
        d0 = np.where(left, np.linalg.norm(first - pos, axis=1), np.inf)
        d1 = np.where(left, np.linalg.norm(last - pos, axis=1), np.inf)
        i0, i1 = int(np.argmin(d0)), int(np.argmin(d1))
        i, r = (i0, False) if d0[i0] <= d1[i1] else (i1, True)
        order.append(i)
        rev.append(r)
        left[i] = False
        pos = first[i] if r else last[i]
    return Plan(order=np.array(order), reverse=np.array(rev))


def pixels_changed(job: Job, plan: Plan) -> int:
    a = render_strokes(job.strokes, job.canvas, profile="spray")
    b = render_strokes(job.strokes, job.canvas, order=plan.order, profile="spray")
    return int(np.count_nonzero(np.abs(a - b).max(axis=-1) > 1 / 255))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    job = fitted_job(args.strokes)
    n = len(job.strokes)
    fit = Plan(order=np.arange(n), reverse=np.zeros(n, dtype=bool))
    greedy = nearest_neighbour(job)
    t0 = time.perf_counter()
    ordered = saypaint.run_pass("order", job)
    t1 = time.perf_counter()
    timed = saypaint.run_pass("time", ordered)
    t2 = time.perf_counter()
    plans = {"fit": fit, "greedy": greedy, "saypaint": ordered.plan}
    summary = saypaint.job_summary(timed)
    out = {
        "travel_m": {k: float(travel_lengths(job.strokes, p).sum()) for k, p in plans.items()},
        "paint_changes": {k: paint_changes(job.strokes, p.order) for k, p in plans.items()},
        "greedy_pixels_changed": pixels_changed(job, greedy),
        "saypaint_pixels_changed": pixels_changed(job, ordered.plan),
        "order_s": t1 - t0, "time_s": t2 - t1,
        "duration_over_bound": summary["duration_over_bound"],
    }
    if args.json:
        print(json.dumps(out))
        return
    print(f"{n} strokes, {len(job.palette.paints)} cans; duration {summary['duration_s']:.1f} s, "
          f"lower bound {summary['duration_lower_bound_s']:.1f} s")
    print(f"{'order':<10} {'travel m':>9} {'can changes':>12} {'pixels changed':>15}")
    for k in plans:
        px = {"fit": 0, "greedy": out["greedy_pixels_changed"], "saypaint": out["saypaint_pixels_changed"]}[k]
        print(f"{k:<10} {out['travel_m'][k]:>9.2f} {out['paint_changes'][k]:>12} {px:>15}")
    print(f"order pass {out['order_s']:.2f} s, time pass {out['time_s']:.2f} s, "
          f"duration / lower bound {out['duration_over_bound']:.3f}")


if __name__ == "__main__":
    main()
