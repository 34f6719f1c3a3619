"""The report's Stage II-A method: SLIC regions + Gaussian trajectories, all regions batched.

128×128 picture (skimage's astronaut), K ≈ 50 regions, N = 8 points, 80 SGD iterations; prints the
time (segmentation + fit + composite) and the final masked MSE (eq. 11 against the picture).

    python benchmarks/fit_gaussian.py [--regions 50] [--points 8] [--iters 80] [--repeats 3] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import torch
from skimage import data, transform

from saypaint.compiler.fit.gaussian import GaussianSettings
from saypaint.compiler.fit.regions import fit_gaussian_regions
from saypaint.run.reproducible import deterministic


def run_once(regions: int, points: int, iters: int, adaptive: bool, device: str) -> dict:
    image = transform.resize(data.astronaut(), (128, 128), anti_aliasing=True)
    s = GaussianSettings(regions=regions, points=points, iterations=iters, adaptive_points=adaptive)
    start = time.perf_counter()
    result = fit_gaussian_regions(image, s, (1.0, 1.0, 1.0), device)
    if device == "cuda":
        torch.cuda.synchronize()
    return {"total_s": time.perf_counter() - start, "final_mse": result.mse,
            "regions": int(result.regions.colors.shape[0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--regions", type=int, default=50)
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--iters", type=int, default=80)
    ap.add_argument("--adaptive", action="store_true", help="adaptive points per region")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    with deterministic(args.device):               # as the passes run (saypaint.run.reproducible)
        runs = sorted((run_once(args.regions, args.points, args.iters, args.adaptive, args.device)
                       for _ in range(args.repeats)), key=lambda r: r["total_s"])
    row = runs[len(runs) // 2]
    if args.json:
        print(json.dumps(row))
        return
    print(f"device {args.device}, {args.threads} threads, median of {args.repeats} run(s); report: ≈ 60 s")
    print(f"{'regions':>8} {'points':>7} {'iters':>6} {'total s':>8} {'masked MSE':>11}")
    print(f"{row['regions']:>8} {args.points:>7} {args.iters:>6} {row['total_s']:>8.3f} {row['final_mse']:>11.5f}")


if __name__ == "__main__":
    main()
