"""Back ends on a 1024-stroke job: IK rate, program export time, simulation time.

The job is the one ``order_time.py`` builds (astronaut, 1024 strokes, default-24) on a 0.6 m
square canvas (a UR5's reach), ordered and timed. IK poses per second counts every control sample solved warm-started from the previous one
on the UR5 (samples where the nozzle stands still reuse the previous pose); export is writing every
back end's programs for the solved job (arm JSON/CSV/URScript, G-code, cable); sim is the
deposition replay.

    python benchmarks/backends.py [--strokes 1024] [--json]
"""
from __future__ import annotations

import argparse
import json
import time

import torch

import saypaint
from saypaint.backends.arm import ArmConfig, first_configuration, nozzle_targets, solve_all, wall_pose
from saypaint.backends.ik import IKSettings, NozzleIK
from saypaint.backends.robots import load_robot
from saypaint.backends.sim import SimConfig, simulate
from saypaint.passes import get_step, run_step

from order_time import fitted_job


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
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
    solved, _ = run_step(get_step("arm"), job)
    t1 = time.perf_counter()
    sizes = {}
    for name in ("arm", "gcode", "cable"):
        _, files = run_step(get_step(name), solved)
        sizes.update({k: len(v) for k, v in files.items()})
    export_s = time.perf_counter() - t1
    t2 = time.perf_counter()
    simulate(solved, SimConfig())
    sim_s = time.perf_counter() - t2
    out = {"ik_poses_per_s": len(targets) / ik_s, "export_s": export_s, "sim_s": sim_s}
    if args.json:
        print(json.dumps(out))
        return
    print(f"{len(job.strokes)} strokes, {len(targets)} control samples ({job.trajectory.duration_s:.0f} s at "
          f"{job.trajectory.rate_hz:g} Hz)")
    print(f"IK (UR5, warm-started)  {out['ik_poses_per_s']:>10.0f} poses/s  ({ik_s:.1f} s)")
    print(f"export (all programs)   {export_s:>10.2f} s  ({sum(sizes.values()) / 1e6:.1f} MB in {len(sizes)} files)")
    print(f"sim                     {sim_s:>10.2f} s")


if __name__ == "__main__":
    main()
