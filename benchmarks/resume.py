"""Resume: random stops over the astronaut's job, each resumed and painted on what had been painted.

The astronaut is compiled with the defaults (or ``--job`` is read); ``--stops`` places are drawn
at random over its samples (seeded); for each the job is resumed there (``compiler.resume``) and the
sim paints what the robot ran, the job's samples before the stop and then the resumed
trajectory, to compare with the uninterrupted painting: the largest film over its film in the
uninterrupted job (pixels with at least a tenth of the target film), the share of painted
pixels that differ by more than 1/255, and the MSE. ``resume_s`` is the median wall time of
``saypaint resume`` (the arm's programs included) at three of the stops, each a fresh process.

    python benchmarks/resume.py [--job JOB] [--stops 50] [--seed 0] [--json]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.compiler.resume.remainder import as_run, resumed
    from saypaint.job.mcapio import read_job
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--job", type=Path, default=None, help="a compiled job (default: compile the astronaut)")
    ap.add_argument("--stops", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.job
        if path is None:
            path = Path(tmp) / "astronaut.mcap"
            subprocess.run([sys.executable, "-m", "saypaint.cli", "compile", str(ROOT / "examples" / "astronaut.png"),
                            "-o", str(path), "-q"], check=True, cwd=tmp)
        job = read_job(path)
        traj = job.trajectory
        full = simulate(job, SimConfig())
        painted = full.film > 1e-7
        enough = full.film > 0.1 * job.motion.film_m
        last = int(np.flatnonzero(traj.spray)[-1])
        stops = np.sort(np.random.default_rng(args.seed).integers(1, last, args.stops))
        rows = []
        for stop in stops.tolist():
            start = time.perf_counter()
            rest, info = resumed(job, stop)
            library_s = time.perf_counter() - start
            both = simulate(job.replace(trajectory=as_run(traj, stop, rest.trajectory)), SimConfig())
            diff = np.abs(both.painting - full.painting).max(axis=2)
            rows.append({"stop": stop, "mid_stroke": info["cut"] is not None,
                         "film_ratio": float((both.film[enough] / full.film[enough]).max()),
                         "pixels_over_1_255": float((diff > 1 / 255)[painted].mean()),
                         "mse": float(np.mean((both.painting - full.painting) ** 2)), "library_s": library_s})
        times = []
        for stop in stops[::max(1, len(stops) // 3)][:3].tolist():
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "saypaint.cli", "resume", str(path), "--at", f"sample={stop}",
                            "-o", str(Path(tmp) / f"resumed-{stop}")], check=True, cwd=tmp, capture_output=True)
            times.append(time.perf_counter() - start)
    out = {"stops": len(rows), "mid_stroke_stops": sum(r["mid_stroke"] for r in rows),
           "max_seam_film_over_uninterrupted": max(r["film_ratio"] for r in rows),
           "worst_pixels_over_1_255": max(r["pixels_over_1_255"] for r in rows),
           "worst_mse_vs_uninterrupted": max(r["mse"] for r in rows),
           "resume_s": float(np.median(times)), "resume_library_s": float(np.median([r["library_s"] for r in rows]))}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for key, value in out.items():
        print(f"{key:<36} {value:.6g}" if isinstance(value, float) else f"{key:<36} {value}")


if __name__ == "__main__":
    main()
