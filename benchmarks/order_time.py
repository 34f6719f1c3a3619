"""Ordering and timing on a 1024-stroke job.

The job: 1024 strokes fitted to skimage's astronaut (1 m canvas, 256 px, random start, 40
palette-constrained iterations with default-24, widths 8–40 mm). Compared: (a) the fit's own order,
(b) greedy nearest-neighbour with flipping that ignores precedence (and so changes the picture),
the same greedy choosing by saypaint's objective (travel time + can-change time, still blind to
precedence), (c) saypaint's order pass, the same with ``travel_model=distance`` (no travel-time stage), and saypaint
with can changes free (``can_change_s=0``: travel alone); and the fewest metres any order the
precedences allow can travel (``analysis.routes``: a lower bound, so a precedence-keeping order
shorter than greedy's exists only if it lies under greedy's travel), and the same bound under the
plain overlap rule alone — strokes of different paint whose footprints share a pixel stay
ordered (``analysis.overlap.overlap_edges``), without the per-pixel budget.
Also times both passes and ``saypaint inspect``'s figures (the lower bound's search included), median of
``--repeats`` runs, and reports the duration's ratio to its lower bound.

    python benchmarks/order_time.py [--strokes 1024] [--init random|image] [--sweeps N] [--repeats 3] [--json]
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
from saypaint.compiler.analysis.overlap import overlap_edges
from saypaint.compiler.analysis.routes import BOUND_MAX_STROKES, least_travel_m, route_figures
from saypaint.compiler.order import routes as stroke_routes
from saypaint.compiler.order.metrics import endpoints, paint_changes, travel_lengths
from saypaint.compiler.order.plan import start_point
from saypaint.compiler.order.precedence import neighbour_lists
from saypaint.compiler.render.strokes import render_strokes
from saypaint.job.ir import Canvas, Job, Plan


def fitted_job(n: int, width_m: float = 1.0, init: str = "random") -> Job:
    """The benchmark's job: ``init="random"`` is the quick default (40 iterations from a random
    start, curly strokes); ``"image"`` is what `compile` makes (the vectorize pass's defaults)."""
    img = np.asarray(Image.fromarray(data.astronaut()).resize((256, 256), Image.Resampling.LANCZOS))
    job = saypaint.run_pass("motion", Job(canvas=Canvas(width_m=width_m, height_m=width_m), target=img))
    if init == "image":
        return saypaint.run_pass("vectorize", job, strokes=n, segments=2, seed=0)
    return saypaint.run_pass("vectorize", job, strokes=n, iterations=40, init="random", segments=2, seed=0)


def nearest_neighbour(job: Job) -> Plan:
    """Greedy nearest stroke end with flipping, blind to precedence and paint, from the order pass's start."""
    first, last = endpoints(job.strokes)
    order, reverse = stroke_routes.nearest_neighbour(start_point(job), first, last)
    return Plan(order=order, reverse=reverse)


def nearest_by_objective(job: Job) -> Plan:
    """Greedy nearest stroke end by the order pass's objective — travel / travel_speed plus
    can_change_s for a change (its defaults) — with flipping, blind to precedence."""
    from saypaint.compiler.order.metrics import stroke_paints
    from saypaint.compiler.order.plan import OrderConfig
    cfg, change_s = OrderConfig(), job.motion.can_change_s
    first, last = endpoints(job.strokes)
    paints = stroke_paints(job.strokes)
    left = np.ones(len(first), dtype=bool)
    pos, paint = start_point(job), -1
    order, reverse = [], []
    for _ in range(len(first)):
        d0, d1 = np.hypot(*(first - pos).T), np.hypot(*(last - pos).T)
        cost = np.minimum(d0, d1) / cfg.travel_speed + np.where((paints != paint) & (paint >= 0), change_s, 0.0)
        i = int(np.argmin(np.where(left, cost, np.inf)))
        rev = bool(d1[i] < d0[i])
        order.append(i)
        reverse.append(rev)
        left[i], paint = False, paints[i]
        pos = first[i] if rev else last[i]
    return Plan(order=np.array(order), reverse=np.array(reverse))


def overlap_rule_travel_bound(job: Job) -> float | None:
    """The fewest metres any order keeping the plain overlap rule alone can travel: strokes of different
    paint whose footprints share a pixel (α_i·α_j > 0) keep the fit's order (None above
    ``BOUND_MAX_STROKES``, as ``inspect``'s bound)."""
    if len(job.strokes) > BOUND_MAX_STROKES:
        return None
    edges = overlap_edges(job.strokes, job.canvas)
    return least_travel_m(*endpoints(job.strokes), neighbour_lists(edges, len(job.strokes), 0))


def pixels_changed(job: Job, plan: Plan) -> int:
    a = render_strokes(job.strokes, job.canvas, profile="spray")
    b = render_strokes(job.strokes, job.canvas, order=plan.order, profile="spray")
    return int(np.count_nonzero(np.abs(a - b).max(axis=-1) > 1 / 255))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, default=1024)
    ap.add_argument("--init", choices=("random", "image"), default="random",
                    help="random: 40 iterations from a random start (default); image: the vectorize defaults")
    ap.add_argument("--sweeps", type=int, default=None,
                    help="the order pass's improvement sweeps (default: the pass's own default)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each pass (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    job = fitted_job(args.strokes, init=args.init)
    n = len(job.strokes)
    fit = Plan(order=np.arange(n), reverse=np.zeros(n, dtype=bool))
    greedy = nearest_neighbour(job)
    greedy_objective = nearest_by_objective(job)
    order_s, time_s = [], []
    order_options = {} if args.sweeps is None else {"sweeps": args.sweeps}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        ordered = saypaint.run_pass("order", job, **order_options)
        t1 = time.perf_counter()
        timed = saypaint.run_pass("time", ordered)
        t2 = time.perf_counter()
        order_s.append(t1 - t0)
        time_s.append(t2 - t1)
    changes_free = saypaint.run_pass("motion", job, can_change_s=0.0)
    travel_only = saypaint.run_pass("order", changes_free, **order_options)
    by_distance = saypaint.run_pass("order", job, travel_model="distance", **order_options)
    plans = {"fit": fit, "greedy": greedy, "greedy_objective": greedy_objective, "saypaint": ordered.plan,
             "saypaint_by_distance": by_distance.plan, "saypaint_travel_only": travel_only.plan}
    inspect_s = []
    for _ in range(args.repeats):              # the figures `saypaint inspect` prints, the bound's search included
        t0 = time.perf_counter()
        summary = saypaint.job_summary(timed)
        inspect_s.append(time.perf_counter() - t0)
    travel_bound = summary.get("travel_length_lower_bound_m")
    bound_s = []                               # the travel bound alone (precedences already worked out)
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        route_figures(timed)
        bound_s.append(time.perf_counter() - t0)
    distance_summary = saypaint.job_summary(saypaint.run_pass("time", by_distance))
    out = {
        "travel_m": {k: float(travel_lengths(job.strokes, p).sum()) for k, p in plans.items()},
        "paint_changes": {k: paint_changes(job.strokes, p.order) for k, p in plans.items()},
        "travel_lower_bound_m": travel_bound,
        "travel_lower_bound_overlap_rule_m": overlap_rule_travel_bound(job),
        "greedy_pixels_changed": pixels_changed(job, greedy),
        "greedy_objective_pixels_changed": pixels_changed(job, greedy_objective),
        "saypaint_pixels_changed": pixels_changed(job, ordered.plan),
        "order_s": float(np.median(order_s)), "time_s": float(np.median(time_s)),
        "order_runs_s": order_s, "time_runs_s": time_s,
        "inspect_s": float(np.median(inspect_s)), "inspect_runs_s": inspect_s,
        "travel_bound_s": float(np.median(bound_s)),
        "duration_over_bound": summary["duration_over_bound"],
        "duration_s": summary["duration_s"], "duration_lower_bound_s": summary["duration_lower_bound_s"],
        "paint_time_s": summary["paint_time_s"], "can_change_time_s": summary["can_change_time_s"],
        "travel_time_s": summary["travel_time_s"] - summary["can_change_time_s"],
        "travel_time_by_distance_s": distance_summary["travel_time_s"] - distance_summary["can_change_time_s"],
        "duration_over_bound_by_distance": distance_summary["duration_over_bound"],
        "paint_time_lower_bound_s": summary["paint_time_lower_bound_s"],
        "travel_time_lower_bound_s": summary["travel_time_lower_bound_s"],
        "end_speed_tradeoff_s": summary["end_speed_tradeoff_s"],
        "fewest_paint_changes": summary["fewest_paint_changes"],
        "duration_over_plain_bound": summary["duration_s"] / summary["duration_lower_bound_plain_s"],
    }
    if args.json:
        print(json.dumps(out))
        return
    print(f"{n} strokes, {len(job.palette.paints)} cans; duration {summary['duration_s']:.1f} s "
          f"({summary['paint_time_s']:.1f} s spraying, {out['travel_time_s']:.1f} s travelling, "
          f"{summary['can_change_time_s']:.0f} s changing cans), lower bound {summary['duration_lower_bound_s']:.1f} s "
          f"({out['paint_time_lower_bound_s']:.1f} + {out['travel_time_lower_bound_s']:.1f} + "
          f"{out['end_speed_tradeoff_s']:.1f} s + at least "
          f"{summary['fewest_paint_changes']} can changes)")
    print(f"{'order':<22} {'travel m':>9} {'can changes':>12} {'pixels changed':>15}")
    pixels = {"fit": 0, "greedy": out["greedy_pixels_changed"],
              "greedy_objective": out["greedy_objective_pixels_changed"], "saypaint": out["saypaint_pixels_changed"],
              "saypaint_by_distance": pixels_changed(job, by_distance.plan),
              "saypaint_travel_only": pixels_changed(job, travel_only.plan)}
    for k in plans:
        print(f"{k:<22} {out['travel_m'][k]:>9.2f} {out['paint_changes'][k]:>12} {pixels[k]:>15}")
    if travel_bound is not None:
        print(f"{'any keeping the picture':<22} {'≥ ' + format(travel_bound, '.2f'):>9} (lower bound on travel, "
              f"{out['travel_bound_s']:.2f} s)")
    if out["travel_lower_bound_overlap_rule_m"] is not None:
        print(f"{'any keeping the rule':<22} {'≥ ' + format(out['travel_lower_bound_overlap_rule_m'], '.2f'):>9} "
              f"(the plain overlap rule: different cans whose footprints share a pixel stay ordered)")
    print(f"order pass {out['order_s']:.2f} s, time pass {out['time_s']:.2f} s, inspect {out['inspect_s']:.2f} s "
          f"(medians of {args.repeats}), "
          f"duration / lower bound {out['duration_over_bound']:.3f} "
          f"({out['duration_over_plain_bound']:.3f} over the plain bound without accelerations); ordered by "
          f"distance alone (travel_model=distance): {out['travel_time_by_distance_s']:.1f} s travelling, "
          f"ratio {out['duration_over_bound_by_distance']:.3f}")


if __name__ == "__main__":
    main()
