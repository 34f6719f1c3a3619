"""How far the fewest-can-changes search and its lower bound are from the true minimum.

On the first m strokes of the order/time benchmark's job (``order_time.fitted_job``: astronaut,
1 m canvas, 1024 strokes fitted from a random start, or ``--init image``), with the order pass's
own precedences: the changes of the pass's beam search and local search, forwards and backwards (its defaults; without
the pass's last, exhaustive step, whose cap the larger of these jobs exceed), the
provable lower bound ``inspect`` divides by (``analysis.changes.fewest_changes``), and the true
minimum, proven by exhaustive search (``order.batches.fewest_batches_exact``) when its levels stay
under ``--max-states`` (it grows exponentially with m: past that it reports none).

    python benchmarks/can_changes.py [--strokes 128 256] [--init random|image] [--max-states 50000] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import torch
from order_time import fitted_job

from saypaint.compiler.analysis.changes import fewest_changes
from saypaint.compiler.order.batches import fewest_batches_exact, paint_sequence
from saypaint.compiler.order.metrics import stroke_paints
from saypaint.compiler.order.plan import OrderConfig, precedence


def measure(job, m: int, max_states: int) -> dict:
    part = job.replace(strokes=job.strokes[:m])
    cfg = OrderConfig()
    prec = precedence(part, cfg.profile, overlap_tolerance=cfg.overlap_tolerance).reduced()
    succ, paints = prec.lists(0), stroke_paints(part.strokes)
    found = len(paint_sequence(succ, prec.edges, paints, cfg.beam_width, cfg.sequence_rounds))
    start = time.perf_counter()
    minimum, peak = fewest_batches_exact(succ, prec.edges, paints, upper=found, max_states=max_states)
    return {"strokes": m, "precedences": len(prec.edges), "search_changes": found - 1,
            "bound_changes": fewest_changes(succ, paints),
            "exact_changes": None if minimum is None else minimum - 1,
            "exact_s": time.perf_counter() - start, "peak_states": peak}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, nargs="+", default=[128, 256])
    ap.add_argument("--init", choices=("random", "image"), default="random")
    ap.add_argument("--max-states", type=int, default=50_000, help="give up when one level holds more states")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    job = fitted_job(1024, init=args.init)
    rows = [measure(job, m, args.max_states) for m in args.strokes]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print("| strokes | precedences | search changes | lower bound | true minimum | exhaustive search |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        exact = "over the cap" if r["exact_changes"] is None else str(r["exact_changes"])
        print(f"| {r['strokes']} | {r['precedences']} | {r['search_changes']} | {r['bound_changes']} | {exact} "
              f"| {r['exact_s']:.1f} s, {r['peak_states']} states at most |")


if __name__ == "__main__":
    main()
