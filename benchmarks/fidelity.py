"""What the robot paints against what the fit drew: the astronaut example and scikit-image's
``coffee`` and ``chelsea``, each compiled with the defaults as a user would (``saypaint compile``).

For each picture: the fit's MSE (its strokes rendered in painting order, as ``saypaint render``
draws them), the simulated painting's MSE (the ``sim`` back end replaying the trajectory), their
ratio, the film where painted (mean, 95th percentile, largest, and the largest one pass laid), the
share of painted length flown within ±10 % of its commanded speed, the painting's duration, and
every pass's wall time. Run with ``PYTHONPATH`` pointing at an older checkout to measure it as the
baseline: the figures are computed with the code that made the job.

    python benchmarks/fidelity.py [--pictures astronaut coffee chelsea] [--set STEP.KEY=VALUE ...] [--json]

``--set`` is passed to every ``saypaint compile``, to measure an option against the defaults.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
PICTURES = ("astronaut", "coffee", "chelsea")


def picture(name: str, folder: Path) -> Path:
    if name == "astronaut":
        return ROOT / "examples" / "astronaut.png"
    from skimage import data
    path = folder / f"{name}.png"
    Image.fromarray(getattr(data, name)()).save(path)
    return path


def render(job) -> np.ndarray:
    if hasattr(job, "motion"):
        from saypaint.compiler.render.strokes import render_strokes
    else:                                                        # before the stage folders
        from saypaint.compiler.renderer import render_strokes
    order = job.plan.order if job.plan is not None else None
    return render_strokes(job.strokes, job.canvas, order=order, profile="spray")


def speed_share(job) -> float:
    """Share of painted length within ±10 % of the commanded speed."""
    from saypaint.compiler.time.trajectory import speed_fidelity
    return speed_fidelity(job.strokes, job.motion, job.trajectory)


def measure(name: str, folder: Path, sets: tuple[str, ...] = ()) -> dict:
    from saypaint.backends.sim import SimConfig, simulate
    from saypaint.job.mcapio import read_job
    src = picture(name, folder)
    out = folder / f"{name}.mcap"
    extra = [arg for kv in sets for arg in ("--set", kv)]
    subprocess.run([sys.executable, "-m", "saypaint.cli", "compile", str(src), "-o", str(out), "-q", *extra],
                   check=True)
    job = read_job(out)
    target = job.target.astype(np.float64) / 255.0
    fit_mse = float(np.mean((render(job) - target) ** 2))
    res = simulate(job, SimConfig())
    painted = res.film[res.film > 0.5e-6]
    tr = job.trajectory
    dt = np.diff(tr.t)
    return {"name": name, "fit_mse": fit_mse, "sim_mse": res.mse, "sim_over_fit": res.mse / fit_mse,
            "film_um_mean": float(painted.mean() * 1e6), "film_um_p95": float(np.percentile(painted, 95) * 1e6),
            "film_um_max": float(painted.max() * 1e6),
            "film_um_single_pass_max": float(getattr(res, "single_pass_max_m", float("nan")) * 1e6),
            "over_limit_px": int(getattr(res, "over_limit_px", -1)),
            "speed_within_10pct": speed_share(job), "paint_s": float(dt[tr.spray[:-1]].sum()),
            "duration_s": tr.duration_s, "strokes": len(job.strokes),
            "passes_s": {r.name: r.wall_s for r in job.provenance.passes}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pictures", nargs="+", default=list(PICTURES), choices=PICTURES)
    ap.add_argument("--set", nargs="*", default=[], metavar="STEP.KEY=VALUE", help="compile options")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR", help="write the compiled jobs into DIR")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        rows = [measure(n, folder, tuple(args.set)) for n in args.pictures]
    if args.json:
        print(json.dumps({"pictures": rows}))
        return
    print(f"{'picture':<10} {'fit MSE':>8} {'sim MSE':>8} {'ratio':>6} {'film µm mean/p95/max':>22} "
          f"{'1 pass max':>10} {'speed ±10%':>10} {'paint s':>8}")
    for r in rows:
        print(f"{r['name']:<10} {r['fit_mse']:>8.5f} {r['sim_mse']:>8.5f} {r['sim_over_fit']:>6.2f} "
              f"{r['film_um_mean']:>7.1f}/{r['film_um_p95']:>6.1f}/{r['film_um_max']:>7.1f} "
              f"{r['film_um_single_pass_max']:>10.1f} {r['speed_within_10pct'] * 100:>9.1f}% {r['paint_s']:>8.1f}")
        print("           passes: " + ", ".join(f"{k} {v:.1f} s" for k, v in r["passes_s"].items()))


if __name__ == "__main__":
    main()
