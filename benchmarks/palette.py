"""Palette constraint benchmark: four ways to end a 256-stroke fit painted only with default-24.

skimage's astronaut at 256², 256 strokes (image initialisation, spray profile), equal total
iterations, final MSE of:
  free        free colours, no palette (the floor, not paintable);
  snap        free fit, then each stroke snapped to its nearest can (CIEDE2000);
  periodic    free fit snapping every 10 iterations after half the run, every iteration in the
              last 10 % (as the FRIDA painter does);
  constrained saypaint's palette-constrained fit (annealed softmax over cans, one-hot at the end).
Also times the palette pass itself: assigning 1024 strokes to default-24, and selecting 24 cans
from the 200-colour catalogue for 1024 strokes.

    python benchmarks/palette.py [--iters 150] [--strokes 256] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from skimage import data, transform

from saypaint.compiler.fit.initial import default_length_px, image_strokes
from saypaint.compiler.fit.raster import FitSettings, final_mse, fit_strokes
from saypaint.compiler.palette.colours import assign, delta_e, lab, select
from saypaint.palettes import load_palette
from saypaint.run.reproducible import deterministic


def snap(colors: torch.Tensor, cans: np.ndarray) -> torch.Tensor:
    idx = assign(delta_e(lab(colors.detach().double().numpy()), lab(cans)))
    return torch.tensor(cans[idx], dtype=colors.dtype)


def fit(variant: str, iters: int, n: int, cans: np.ndarray, seed: int) -> float:
    tgt = torch.tensor(transform.resize(data.astronaut(), (256, 256), anti_aliasing=True), dtype=torch.float32)
    bg = torch.ones(3)
    gen = torch.Generator().manual_seed(seed)
    params = image_strokes(tgt, bg, n, 2, 4.5, default_length_px(256, 256), gen, "spray")
    s = FitSettings(iterations=iters, min_width_px=2.0, max_width_px=10.24, profile="spray",
                    palette=tuple(map(tuple, cans)) if variant == "constrained" else None)

    def on_step(it, loss):
        late = it >= iters - max(1, iters // 10)
        if variant == "periodic" and (late or (it >= iters // 2 and it % 10 == 0)):
            with torch.no_grad():
                params.colors.copy_(snap(params.colors, cans))

    fit_strokes(params, tgt, bg, s, on_step=on_step)
    if variant in ("snap", "periodic"):
        params.colors = snap(params.colors, cans)
    return final_mse(params, tgt, bg, s)


def pass_timings(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    colors = rng.uniform(0, 1, (1024, 3))
    weights = rng.uniform(1, 50, 1024)
    cans = load_palette("default-24").rgb_array()
    catalogue = load_palette("catalogue-200").rgb_array()
    t0 = time.perf_counter()
    assign(delta_e(lab(colors), lab(cans)))
    t1 = time.perf_counter()
    sel = select(delta_e(lab(colors), lab(catalogue)) * weights[:, None], 24, points=lab(colors),
                 rng=np.random.default_rng(seed))
    t2 = time.perf_counter()
    return {"assign_1024_s": t1 - t0, "select_200_s": t2 - t1, "select_method": sel.method,
            "select_gap": (sel.objective - sel.bound) / max(sel.objective, 1e-12)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iters", type=int, default=150)
    ap.add_argument("--strokes", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cans = load_palette("default-24").rgb_array()
    with deterministic("cpu"):                     # as the passes run (saypaint.run.reproducible)
        result = {v: fit(v, args.iters, args.strokes, cans, args.seed)
                  for v in ("free", "snap", "periodic", "constrained")}
    timings = pass_timings(args.seed)
    if args.json:
        print(json.dumps(result))
        return
    print(f"astronaut 256², {args.strokes} strokes, {args.iters} iterations, default-24 cans")
    print(f"{'variant':<12} {'final MSE':>10}")
    for k, v in result.items():
        print(f"{k:<12} {v:>10.5f}")
    print(f"constrained vs snap: {100 * (1 - result['constrained'] / result['snap']):.1f} % lower MSE; "
          f"vs periodic: {100 * (1 - result['constrained'] / result['periodic']):.1f} % lower")
    print(f"palette pass: assign 1024 strokes {timings['assign_1024_s']:.3f} s; select 24 of 200 cans for 1024 "
          f"strokes {timings['select_200_s']:.2f} s ({timings['select_method']}, gap to bound "
          f"{100 * timings['select_gap']:.2f} %)")


if __name__ == "__main__":
    main()
