"""Wall-sized jobs and many jobs: the mural, the tiled fit on Ray, a batch on Ray, order+time per stroke.

(a) **mural**: end to end, each step a process of its own. ``saypaint compile`` of skimage's
astronaut stretched to a 1024×512 picture on a 3 m × 1.5 m canvas at 8 192 strokes, fitted as
256 px tiles on local workers (150 of 225 steps at half resolution; ``--fit-set`` chooses another
schedule), painted by the UR5 from stations (``stations.poses=auto``) with an
eight-can turret (``--robot-set`` chooses another), by the cable robot (which takes the whole
wall) and the sim; then ``export --backend arm``, ``verify`` of every visit's program and
``inspect``: each step's wall time and peak memory, the fit's MSE, the job's length and m²/h, and
the default compile of ``examples/astronaut.png`` timed in the same run as the yardstick. (b) the same kind of tiled fit
(``vectorize`` alone) on Ray with 1 worker and with 2: the speed-up on a started cluster whose
workers have imported torch, and with the start (``ray.init`` and the imports) counted.
(c) ``saypaint batch`` of 8 jobs of the SVG example (seeds 1–8, the default back ends) serially and
on Ray with 2 workers. (d) ``order`` then ``time`` on synthetic jobs of 1k–32k strokes at the
mural's density (random three-point strokes 4–12 cm long, 10–30 mm wide, in the 24 cans, on a
canvas that grows with the count; the order pass's stroke limit raised to the count): wall time
per stroke and peak memory, each count in a process of its own. ``--quick`` runs a 512×256 mural
at 2 048 strokes, a smaller tiled fit, and (d) up to 4k strokes.

    python benchmarks/scale.py [--quick] [--skip PARTS] [--robot-set K=V ...] [--fit-set K=V ...] [--keep DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image
from skimage import data

import saypaint
from saypaint.job.ir import Canvas, Job, Stroke
from saypaint.job.mcapio import read_job
from saypaint.palettes import load_palette
from saypaint.run.memory import keep_freed_memory

ROOT = Path(__file__).resolve().parents[1]
STROKES_PER_M2 = 8192 / (3.0 * 1.5)


def mural_picture(width: int, height: int, path: Path) -> None:
    Image.fromarray(data.astronaut()).resize((width, height), Image.Resampling.LANCZOS).save(path)


MURAL_ROBOT = ("motion.slots=8",)
"""The mural's robot (the benchmark may choose one): the UR5 from stations, its tool a turret of
eight cans, so that most colour changes are a slot switch (0.5 s) rather than a can swap (15 s)."""
MURAL_FIT = ("vectorize.iterations=225", "vectorize.coarse_share=0.667", "vectorize.layer_from=0")
"""The mural's fit schedule (the benchmark may choose one): 150 of its 225 steps at half the
resolution, where a step costs about a third, then 75 at full; the strokes kept in can layers
from the first step. About the time of 150 steps at full, at a lower error."""
MURAL_ROBOT_NAME = "UR5 from stations (stations.poses=auto), an eight-can turret (motion.slots=8)"
FIT_LOG = re.compile(r"MSE ([0-9.]+); within \d+ px of a tile border ([0-9.]+), elsewhere ([0-9.]+)")


PEAK_WRAPPER = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
                "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); "
                "sys.exit(r.returncode)")
"""Runs a command as its only child, then prints that child's peak RSS (KiB, the largest of its
processes) as its last line of stderr: each step's peak is its own, not the benchmark's so far."""


def saypaint_cli(*args: str) -> tuple[subprocess.CompletedProcess, float, float]:
    """``saypaint ARGS`` in a child process: its result, wall seconds and peak RSS (GiB)."""
    cmd = [sys.executable, "-c", PEAK_WRAPPER, sys.executable, "-m", "saypaint.cli", *args]
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    head, _, peak = result.stderr.rstrip("\n").rpartition("\n")
    result = subprocess.CompletedProcess(cmd[3:], result.returncode, result.stdout, head)
    return result, seconds, int(peak) / 2 ** 20


def checked(result: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    if result.returncode != 0:
        raise SystemExit(f"saypaint {result.args[3]} failed ({result.returncode}): "
                         f"{(result.stdout + result.stderr).strip()[-1500:]}")
    return result


def astronaut_compile_s(folder: Path) -> float:
    """The default compile of examples/astronaut.png, timed here so the mural's time has a yardstick."""
    result, seconds, _ = saypaint_cli("compile", str(ROOT / "examples" / "astronaut.png"), "-o",
                                      str(folder / "astronaut.mcap"), "-q")
    checked(result)
    return seconds


def run_mural(folder: Path, width: int, strokes: int, tile_px: int, robot: tuple[str, ...] = MURAL_ROBOT,
              fit_sets: tuple[str, ...] = MURAL_FIT) -> dict:
    """The mural end to end, each step a child process: compile, export the arm's programs, verify
    them against the job, and inspect it; each step's wall time and peak memory."""
    picture = folder / "mural.png"
    mural_picture(width, width // 2, picture)
    out = folder / "mural.mcap"
    sets = ["image.width_m=3", f"image.raster={width}", f"vectorize.strokes={strokes}", f"vectorize.tile_px={tile_px}",
            "stations.poses=auto", *robot, *fit_sets]
    compiled, compile_s, compile_gib = saypaint_cli(
        "compile", str(picture), "-o", str(out), "-q", "--backend", "arm,cable,sim", "--executor", "local",
        "--workers", "2", *[a for kv in sets for a in ("--set", kv)])
    checked(compiled)
    job = read_job(out)
    programs = folder / "mural-programs"
    exported, export_s, export_gib = saypaint_cli("export", str(out), "--backend", "arm", "-o", str(programs))
    checked(exported)
    visits = sorted(str(p) for p in programs.glob("visit-*.script"))
    verified, verify_s, verify_gib = saypaint_cli("verify", str(out), *visits)
    inspected, inspect_s, inspect_gib = saypaint_cli("inspect", str(out))
    checked(inspected)
    said = {} if verified.returncode == 0 else {     # what went wrong (a -9: killed, out of memory)
        "verify_exit": verified.returncode, "verify_said": (verified.stdout + verified.stderr).strip()[-2000:]}
    fit = next((m.group(1, 2, 3) for r in job.provenance.passes if r.name == "vectorize"
                for _, text in r.messages if (m := FIT_LOG.search(text))), (None, None, None))
    area = job.canvas.width_m * job.canvas.height_m
    job_s = float(job.trajectory.duration_s)
    return {"strokes": len(job.strokes), "stations": len(job.stations.offsets), "visits": len(job.plan.visits),
            "robot": MURAL_ROBOT_NAME if robot == MURAL_ROBOT else " ".join(robot) or "UR5 from stations",
            "fit_schedule": " ".join(fit_sets) or "the default",
            "verified": verified.returncode == 0, "verify_ok": verified.returncode == 0, **said,
            "visit_programs": len(visits), "total_s": compile_s, "compile_peak_rss_gib": compile_gib,
            "export_s": export_s, "export_peak_rss_gib": export_gib, "verify_s": verify_s,
            "verify_peak_rss_gib": verify_gib, "inspect_s": inspect_s, "inspect_peak_rss_gib": inspect_gib,
            "end_to_end_s": compile_s + export_s + verify_s,
            "peak_rss_gib": max(compile_gib, export_gib, verify_gib, inspect_gib),
            "canvas_m": [job.canvas.width_m, job.canvas.height_m],
            "passes_s": {r.name: r.wall_s for r in job.provenance.passes},
            "fit_mse": None if fit[0] is None else float(fit[0]),
            "fit_mse_near_tile_borders": None if fit[1] is None else float(fit[1]),
            "fit_mse_elsewhere": None if fit[2] is None else float(fit[2]),
            "duration_s": job_s, "job_s": job_s, "m2_per_h": area / (job_s / 3600.0),
            "samples": len(job.trajectory.t), "job_file_mb": out.stat().st_size / 1e6}


def _warm_worker() -> int:
    """A Ray worker with torch and the fitting code imported (what a worker pays once)."""
    import os
    import time as clock

    import saypaint.compiler.fit.tiles  # noqa: F401
    clock.sleep(0.5)                    # long enough that every worker gets one
    return os.getpid()


def tiled_fit_seconds(size: int, strokes: int, iterations: int, tile_px: int, workers: int) -> tuple[float, float]:
    """The tiled fit on a Ray cluster of ``workers`` CPUs: seconds on the started cluster whose
    workers have imported torch, and seconds including starting it (ray.init and the imports)."""
    import ray
    img = np.asarray(Image.fromarray(data.astronaut()).resize((size, size), Image.Resampling.LANCZOS))
    job = saypaint.run_pass("motion", Job(canvas=Canvas(width_m=1.0, height_m=1.0, raster_width=size,
                                                        raster_height=size), target=img))
    start = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    try:
        ray.get([ray.remote(num_cpus=1)(_warm_worker).remote() for _ in range(workers)])
        warm = time.perf_counter()
        saypaint.run_pass("vectorize", job, strokes=strokes, iterations=iterations, tile_px=tile_px,
                          executor="ray", workers=workers, seed=0)
        end = time.perf_counter()
    finally:
        ray.shutdown()
    return end - warm, end - start


def batch_seconds(folder: Path, executor: str) -> float:
    svg = folder / "girl_on_grass.svg"
    svg.write_bytes((ROOT / "examples" / "girl_on_grass.svg").read_bytes())
    manifest = folder / "jobs.txt"
    manifest.write_text("".join(f"girl_on_grass.svg --seed {k}\n" for k in range(1, 9)))
    cmd = [sys.executable, "-m", "saypaint.cli", "batch", str(manifest), "-o", str(folder / f"out-{executor}"),
           "--executor", executor, "--workers", "2", "-q"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - start


def synthetic_job(n: int, seed: int = 0) -> Job:
    """``n`` random short strokes in the 24 cans at the mural's density, palette assigned."""
    rng = np.random.default_rng(seed)
    area = n / STROKES_PER_M2
    height = float(np.sqrt(area / 2))
    width = 2 * height
    palette = load_palette("default-24")
    strokes = []
    for _ in range(n):
        start = rng.uniform([0.05, 0.05], [width - 0.05, height - 0.05])
        heading = rng.uniform(0, 2 * np.pi)
        length = rng.uniform(0.04, 0.12)
        bend = rng.uniform(-0.6, 0.6)
        dirs = [heading, heading + bend]
        pts = [start]
        for d in dirs:
            pts.append(np.clip(pts[-1] + 0.5 * length * np.array([np.cos(d), np.sin(d)]), 0, [width, height]))
        paint = int(rng.integers(len(palette.paints)))
        strokes.append(Stroke(points=np.array(pts), widths=np.full(3, rng.uniform(0.010, 0.030)), kind="polyline",
                              color=palette.paints[paint].rgb, paint=paint))
    px = int(round(width * 427))
    canvas = Canvas(width_m=width, height_m=height, raster_width=px, raster_height=max(1, int(round(height * 427))))
    return saypaint.run_pass("motion", Job(canvas=canvas, strokes=tuple(strokes), palette=palette))


def order_time_once(n: int) -> dict:
    """``order`` then ``time`` on a synthetic job of n strokes, in this process."""
    job = synthetic_job(n)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    saypaint.run_pass("time", saypaint.run_pass("order", job, max_strokes=max(n, 10_000)))
    seconds = time.perf_counter() - start
    peak = max(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return {"s_per_stroke": seconds / n, "peak_rss_gib": peak / 2 ** 20}


def order_time_per_stroke(n: int) -> dict:
    """``order_time_once`` in a child process, so each count's peak memory is its own."""
    out = subprocess.run([sys.executable, __file__, "--order-one", str(n)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--skip", default="", help="comma-separated parts to leave out: mural,tiles,batch,order")
    ap.add_argument("--robot-set", action="append", default=None, metavar="STEP.KEY=VALUE",
                    help="the mural's robot, as compile's --set options (default: " + " ".join(MURAL_ROBOT) + ")")
    ap.add_argument("--fit-set", action="append", default=None, metavar="vectorize.KEY=VALUE",
                    help="the mural's fit schedule, as compile's --set options (default: " + " ".join(MURAL_FIT) + ")")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR",
                    help="write the jobs and programs into DIR and keep them (default: a temporary folder)")
    ap.add_argument("--order-one", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.order_one:
        keep_freed_memory()                              # as the CLI does
        print(json.dumps(order_time_once(args.order_one)))
        return
    skip = set(filter(None, args.skip.split(",")))
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) if args.keep is None else args.keep
        folder.mkdir(parents=True, exist_ok=True)
        if "mural" not in skip:
            out["astronaut_compile_s"] = astronaut_compile_s(folder)
            robot = MURAL_ROBOT if args.robot_set is None else tuple(args.robot_set)
            out["mural"] = run_mural(folder, 512 if args.quick else 1024, 2048 if args.quick else 8192,
                                     128 if args.quick else 256, robot,
                                     MURAL_FIT if args.fit_set is None else tuple(args.fit_set))
            out["mural"]["astronaut_compile_s"] = out["astronaut_compile_s"]
            out["mural"]["end_to_end_over_astronaut"] = out["mural"]["end_to_end_s"] / out["astronaut_compile_s"]
        if "tiles" not in skip:
            size, strokes, iterations = (256, 256, 20) if args.quick else (512, 1024, 40)
            (one, one_cold), (two, two_cold) = (tiled_fit_seconds(size, strokes, iterations, 128, w) for w in (1, 2))
            out["tiled_fit_s"] = {"1": one, "2": two, "1_with_start": one_cold, "2_with_start": two_cold}
            out["tiled_fit_speedup_2_workers"] = one / two
            out["tiled_fit_speedup_2_workers_with_start"] = one_cold / two_cold
        if "batch" not in skip:
            out["batch"] = {"serial_s": batch_seconds(folder, "serial"), "ray_s": batch_seconds(folder, "ray")}
        if "order" not in skip:
            counts = (1000, 4000) if args.quick else (1000, 4000, 8000, 16000, 32000)
            runs = {str(n): order_time_per_stroke(n) for n in counts}
            out["order_time_s_per_stroke"] = {n: r["s_per_stroke"] for n, r in runs.items()}
            out["order_time_peak_rss_gib"] = {n: r["peak_rss_gib"] for n, r in runs.items()}
    if args.json:
        print(json.dumps(out))
        return
    for key, value in out.items():
        print(f"{key}: {json.dumps(value)}")
    if "mural" in out:
        m = out["mural"]
        print(f"mural ({m['robot']}; fit {m['fit_schedule']}): {m['strokes']} strokes, fit MSE {m['fit_mse']}; "
              f"end to end "
              f"{m['end_to_end_s']:.0f} s ({m['end_to_end_over_astronaut']:.1f}× the astronaut's "
              f"{m['astronaut_compile_s']:.0f} s), peak {m['peak_rss_gib']:.2f} GiB; verify "
              f"{'passes' if m['verify_ok'] else 'FAILS'} ({m['verify_peak_rss_gib']:.2f} GiB), inspect "
              f"{m['inspect_peak_rss_gib']:.2f} GiB; job {m['job_s'] / 3600:.2f} h, {m['m2_per_h']:.3f} m²/h")


if __name__ == "__main__":
    main()
