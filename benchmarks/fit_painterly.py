"""Painterly fit benchmark (issue 3's protocol, the one diffvg was measured with on this machine kind).

skimage's astronaut resized to 256×256 (anti-aliased); N open cubic Bézier strokes of 1–2 segments,
start uniform on the canvas, each next control point jittered within ±0.025 of the canvas size;
full width 2 px clamped to [2, 4] px; random RGBA; white background; brush profile; MSE;
Adam 1.0 / 0.1 / 0.01; 150 iterations; 2 threads; fixed seed.

    python benchmarks/fit_painterly.py [--ns 64 256 1024] [--iters 150] [--repeats 3] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from skimage import data, transform

from saypaint.compiler.fit.initial import random_strokes
from saypaint.compiler.fit.raster import FitSettings, final_mse, fit_strokes
from saypaint.run.reproducible import deterministic

DIFFVG_CPU = {64: (1.12, 0.108), 256: (1.71, 0.0152), 1024: (2.71, 0.0037)}  # s/iter, final MSE


def target(device: str) -> torch.Tensor:
    img = transform.resize(data.astronaut(), (256, 256), anti_aliasing=True)
    return torch.tensor(img, dtype=torch.float32, device=device)


def run_once(n: int, iters: int, device: str, seed: int) -> dict:
    tgt = target(device)
    bg = torch.ones(3, device=device)
    gen = torch.Generator().manual_seed(seed)
    params = random_strokes(n, 256, 256, max_segments=2, jitter=0.025, width_px=2.0, gen=gen, device=device)
    settings = FitSettings(iterations=iters, lr_points=1.0, lr_widths=0.1, lr_colors=0.01, min_width_px=2.0,
                           max_width_px=4.0, learn_opacity=True, min_opacity=0.0, profile="brush")
    stamps = []

    def on_step(it, loss):
        if device == "cuda":
            torch.cuda.synchronize()
        stamps.append(time.perf_counter())

    start = time.perf_counter()
    fit_strokes(params, tgt, bg, settings, on_step=on_step)
    total = time.perf_counter() - start
    per_iter = [b - a for a, b in zip([start] + stamps[:-1], stamps)]
    return {"N": n, "median_s_per_iter": statistics.median(per_iter), "total_s": total,
            "final_mse": final_mse(params, tgt, bg, settings)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--iters", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=1, help="runs per N; the median run is reported")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for n in args.ns:
        with deterministic(args.device):           # as the passes run (saypaint.run.reproducible)
            runs = [run_once(n, args.iters, args.device, args.seed) for _ in range(args.repeats)]
        runs.sort(key=lambda r: r["median_s_per_iter"])
        rows.append(runs[len(runs) // 2])
    if args.json:
        print(json.dumps(rows))
        return
    print(f"device {args.device}, {args.threads} threads, {args.iters} iterations, median of {args.repeats} run(s)")
    print(f"{'N':>6} {'s/iter':>9} {'total s':>9} {'final MSE':>10} {'diffvg s/iter':>14} {'speed-up':>9} "
          f"{'diffvg MSE':>11}")
    for r in rows:
        ref = DIFFVG_CPU.get(r["N"])
        ref_s = f"{ref[0]:.2f}" if ref else "-"
        speed = f"{ref[0] / r['median_s_per_iter']:.1f}×" if ref else "-"
        ref_mse = f"{ref[1]:.4f}" if ref else "-"
        print(f"{r['N']:>6} {r['median_s_per_iter']:>9.4f} {r['total_s']:>9.2f} {r['final_mse']:>10.5f} "
              f"{ref_s:>14} {speed:>9} {ref_mse:>11}")


if __name__ == "__main__":
    main()
