"""Back ends on a 1024-stroke job: IK rate, program export time, simulation time, job file I/O.

The job is the one ``order_time.py`` builds (astronaut, 1024 strokes, default-24) on a 0.6 m
square canvas (a UR5's reach), ordered and timed. IK poses per second counts every control sample
solved warm-started from the previous one on the UR5 (samples where the nozzle stands still reuse
the previous pose); export is writing every
back end's programs for the solved job (arm JSON/CSV/URScript, G-code, cable); sim is the
deposition replay. The job file is what ``compile`` writes for it (the solved and simulated job,
every channel and the programs): written, read back as ``read_job`` reads it (the job alone, for a
pass or ``inspect``), and read with every message decoded (``read_job_file``); medians of
``--repeats``.

    python benchmarks/backends.py [--strokes 1024] [--repeats 3] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import torch
from order_time import fitted_job

import saypaint
from saypaint.backends.arm import ArmConfig, first_configuration, nozzle_targets, solve_all, wall_pose
from saypaint.backends.ik import IKSettings, NozzleIK
from saypaint.backends.robots import load_robot
from saypaint.backends.sim import SimConfig, simulate
from saypaint.mcapio import Attachment, read_job, read_job_file, write_job
from saypaint.passes import get_step, run_step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="job file writes and reads (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    job = saypaint.run_pass("time", saypaint.run_pass("order", fitted_job(args.strokes, 0.6)))
    cfg = ArmConfig()
    robot = load_robot(cfg.robot)
    ik = NozzleIK(robot, IKSettings(nozzle_offset_m=cfg.nozzle_offset_m))
    pose = wall_pose(job.canvas, cfg.canvas_centre, cfg.canvas_yaw_deg)
    targets, axis = nozzle_targets(job.trajectory, pose)
    q0 = first_configuration(ik, targets[0], axis, robot, cfg.reach_tolerance_m)
    t0 = time.perf_counter()
    solve_all(ik, targets, axis, q0)
    ik_s = time.perf_counter() - t0
    solved = run_step(get_step("arm"), job).job
    t1 = time.perf_counter()
    programs = {}
    for name in ("arm", "gcode", "cable"):
        files = run_step(get_step(name), solved).files
        programs.update(files)
    sizes = {k: len(v) for k, v in programs.items()}
    export_s = time.perf_counter() - t1
    t2 = time.perf_counter()
    simulate(solved, SimConfig())
    sim_s = time.perf_counter() - t2
    out = {"ik_poses_per_s": len(targets) / ik_s, "export_s": export_s, "sim_s": sim_s,
           **job_file_times(solved, programs, args.repeats)}
    if args.json:
        print(json.dumps(out))
        return
    print(f"{len(job.strokes)} strokes, {len(targets)} control samples ({job.trajectory.duration_s:.0f} s at "
          f"{job.trajectory.rate_hz:g} Hz)")
    print(f"IK (UR5, warm-started)  {out['ik_poses_per_s']:>10.0f} poses/s  ({ik_s:.1f} s)")
    print(f"export (all programs)   {export_s:>10.2f} s  ({sum(sizes.values()) / 1e6:.1f} MB in {len(sizes)} files)")
    print(f"sim                     {sim_s:>10.2f} s")
    print(f"job file write          {out['job_file_write_s']:>10.2f} s  ({out['job_file_mb']:.1f} MB)")
    print(f"job file read (job)     {out['job_file_read_s']:>10.2f} s")
    print(f"job file read (all)     {out['job_file_read_all_s']:>10.2f} s  (every message decoded)")


def job_file_times(solved, programs: dict[str, bytes], repeats: int) -> dict:
    """Seconds to write the job file ``compile`` would write for ``solved`` and to read it back."""
    simulated = run_step(get_step("sim"), solved)
    files = [Attachment(name, "application/octet-stream", data) for name, data in programs.items()]
    times = {"job_file_write_s": [], "job_file_read_s": [], "job_file_read_all_s": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "job.mcap"
        for _ in range(repeats):
            for key, step in (("job_file_write_s", lambda: write_job(simulated.job, path, files, simulated.topics)),
                              ("job_file_read_s", lambda: read_job(path)),
                              ("job_file_read_all_s", lambda: read_job_file(path))):
                t0 = time.perf_counter()
                step()
                times[key].append(time.perf_counter() - t0)
        size = path.stat().st_size
    return {**{k: statistics.median(v) for k, v in times.items()}, "job_file_mb": size / 1e6}


if __name__ == "__main__":
    main()
