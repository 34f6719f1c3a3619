"""Robot time: how long each job keeps the robot, and what it spends that time on.

The astronaut example, scikit-image's ``coffee`` and ``chelsea`` and the girl SVG, each compiled
with the defaults as a user would (``saypaint compile``: arm and sim), and for each: the job's
duration split into spraying, travel (moves, turns and lifts with the valve shut), slot switches
and can swaps; the can runs of the painting order; square metres an hour; the fit's MSE (its
strokes rendered in painting order), the simulated painting's MSE, PSNR and SSIM (scikit-image)
against the target; and the compile's wall time; each with a one-can tool and with a tool of six
slots (``--slots``). ``--code DIR`` compiles with the saypaint
importable from DIR instead (an older checkout with ``compiler`` and ``backends`` linked inside
its ``saypaint/``), to measure the code as it was; the figures are computed here either way.

    python benchmarks/robot_time.py [--jobs astronaut coffee chelsea girl_on_grass] [--code DIR]
                                    [--set STEP.KEY=VALUE ...] [--slots 1 6] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fidelity import picture

ROOT = Path(__file__).resolve().parents[1]
JOBS = ("astronaut", "coffee", "chelsea", "girl_on_grass")


def source(name: str, folder: Path) -> Path:
    if name == "girl_on_grass":
        return ROOT / "examples" / "girl_on_grass.svg"
    return picture(name, folder)


def split(job) -> dict:
    """The job's seconds by what the robot does: spraying, can swaps, slot switches, travel (the rest)."""
    from saypaint.compiler.analysis.duration import trajectory_schedule
    tr, motion = job.trajectory, job.motion
    dt = np.diff(tr.t)
    spray_s = float(dt[tr.spray[:-1]].sum())
    swaps, switches = trajectory_schedule(tr)
    swap_s, switch_s = swaps * motion.can_change_s, switches * motion.slot_switch_s
    runs = swaps + switches + 1 if np.any(tr.paint >= 0) else 0
    return {"job_s": tr.duration_s, "spray_s": spray_s, "swap_s": swap_s, "switch_s": switch_s,
            "travel_s": tr.duration_s - spray_s - swap_s - switch_s, "can_runs": runs}


def picture_figures(job, painting: np.ndarray) -> dict:
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    from saypaint.compiler.render.strokes import render_strokes
    if job.target is None:                         # an SVG: its strokes are the picture
        target = render_strokes(job.strokes, job.canvas, order=job.plan.order, profile="spray")
        fit_mse = 0.0
    else:
        target = job.target.astype(np.float64) / 255.0
        drawn = render_strokes(job.strokes, job.canvas, order=job.plan.order, profile="spray")
        fit_mse = float(np.mean((drawn - target) ** 2))
    return {"fit_mse": fit_mse, "sim_mse": float(np.mean((painting - target) ** 2)),
            "sim_psnr": float(peak_signal_noise_ratio(target, painting, data_range=1.0)),
            "sim_ssim": float(structural_similarity(target, painting, channel_axis=2, data_range=1.0))}


def measure(name: str, folder: Path, code: Path | None, sets: tuple[str, ...] = (), slots: int = 1) -> dict:
    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.job.mcapio import read_job
    out = folder / f"{name}-{slots}.mcap"
    if slots > 1:
        sets = (*sets, f"motion.slots={slots}")
    env = dict(os.environ)
    if code is not None:
        env["PYTHONPATH"] = str(code)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "saypaint.cli", "compile",
                    str(source(name, folder)), "-o", str(out), "-q", *[a for kv in sets for a in ("--set", kv)]],
                   check=True, env=env, cwd=folder)
    compile_s = time.perf_counter() - start
    job = read_job(out)
    painting = simulate(job, SimConfig()).painting
    area = job.canvas.width_m * job.canvas.height_m
    row = {"name": name, "slots": slots, **split(job), **picture_figures(job, painting), "compile_s": compile_s}
    row["m2_per_h"] = area / (row["job_s"] / 3600.0)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", nargs="+", default=list(JOBS), choices=JOBS)
    ap.add_argument("--code", type=Path, default=None, metavar="DIR", help="compile with the saypaint in DIR")
    ap.add_argument("--set", nargs="*", default=[], metavar="STEP.KEY=VALUE", help="compile options")
    ap.add_argument("--slots", nargs="+", type=int, default=[1, 6], help="the tool's slots, one run each")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR", help="write the compiled jobs into DIR")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = [measure(n, folder, args.code, tuple(args.set), k) for n in args.jobs for k in args.slots]
    if args.json:
        print(json.dumps({"jobs": rows}))
        return
    print(f"{'job':<14} {'slots':>5} {'job s':>7} {'spray':>6} {'travel':>7} {'switch':>6} {'swaps':>6} "
          f"{'runs':>5} {'m²/h':>6} {'fit MSE':>8} {'sim MSE':>8} {'PSNR':>6} {'SSIM':>5} {'compile s':>9}")
    for r in rows:
        print(f"{r['name']:<14} {r['slots']:>5} {r['job_s']:>7.0f} {r['spray_s']:>6.0f} {r['travel_s']:>7.0f} "
              f"{r['switch_s']:>6.0f} {r['swap_s']:>6.0f} {r['can_runs']:>5} {r['m2_per_h']:>6.2f} "
              f"{r['fit_mse']:>8.5f} {r['sim_mse']:>8.5f} {r['sim_psnr']:>6.2f} {r['sim_ssim']:>5.3f} "
              f"{r['compile_s']:>9.1f}")


if __name__ == "__main__":
    main()
