"""Back ends on a 1024-stroke job: IK rate, program export time, simulation time, job file I/O.

The job is the one ``order_time.py`` builds (astronaut, 1024 strokes, default-24) on a 0.6 m
square canvas (a UR5's reach), ordered and timed; the Panda paints it on a 0.45 m canvas
(``ROBOT_CANVAS_M``: at 0.6 m its travel moves, which reach 6 cm past the canvas, leave no
placement with every probe reachable). Per robot (UR5, UR10, Panda), at the placement
``canvas_centre=auto`` finds: the placement search's time, the share of the control samples that
have a solution which the IK solves (``ik_success``; a sample the path IK misses counts as having
one when any of ``DENSE_RESTARTS`` fresh starts solves it, and ``no_solution`` counts those none
does), IK poses per second (every sample, warm-started, with the fallbacks; samples where the
nozzle stands still reuse the previous pose), and collision-check samples per second; and the arm
back end's wall time with the share its checks take (the clearance check on the solved path, the
collision check and inverse dynamics on the final one). The top-level ``ik_poses_per_s`` is the
UR5's. Export is writing every back end's programs for the solved job (arm JSON/CSV/URScript, G-code, cable); sim is the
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

import numpy as np
import torch
from order_time import fitted_job

import saypaint
from saypaint.backends.arm import ArmConfig, nozzle_targets, solve_path
from saypaint.backends.sim import SimConfig, simulate
from saypaint.errors import SaypaintError
from saypaint.job.mcapio import Attachment, read_job, read_job_file, write_job
from saypaint.passes import get_step, run_step
from saypaint.robot.collisions import CollisionModel
from saypaint.robot.ik import machine_arm
from saypaint.robot.ik_path import PathIK
from saypaint.robot.machine import MachineConfig
from saypaint.robot.placement import ranked_placements
from saypaint.robot.torques import safety_problems


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strokes", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="job file writes and reads (the median is reported)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    job = saypaint.run_pass("time", saypaint.run_pass("order", fitted_job(args.strokes, 0.6)))
    robots = {name: robot_figures(job if name not in ROBOT_CANVAS_M else
                                  saypaint.run_pass("time", saypaint.run_pass("order", fitted_job(
                                      args.strokes, ROBOT_CANVAS_M[name]))), name)
              for name in ("ur5", "ur10", "panda")}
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
    out = {"ik_poses_per_s": robots["ur5"]["ik_poses_per_s"], "export_s": export_s, "sim_s": sim_s,
           **job_file_times(solved, programs, args.repeats), "robots": robots}
    if args.json:
        print(json.dumps(out))
        return
    print(f"{len(job.strokes)} strokes, {len(job.trajectory.t)} control samples ({job.trajectory.duration_s:.0f} s at "
          f"{job.trajectory.rate_hz:g} Hz)")
    for name, r in robots.items():
        print(f"{name:<6} {r.get('canvas_m', 0):.2f} m canvas, placement {r['placement_s']:.1f} s, IK success "
              f"{r['ik_success'] * 100:.2f} % ({r.get('no_solution', 0)} samples without a solution), "
              f"{r['ik_poses_per_s']:.0f} poses/s, collisions {r['collision_samples_per_s']:.0f} samples/s, "
              + (f"arm {r['arm_s']:.1f} s of which checks {r['safety_share'] * 100:.0f} %" if r["arm_s"] is not None
                 else f"arm failed: {r['error']}"))
    print(f"export (all programs)   {export_s:>10.2f} s  ({sum(sizes.values()) / 1e6:.1f} MB in {len(sizes)} files)")
    print(f"sim                     {sim_s:>10.2f} s")
    print(f"job file write          {out['job_file_write_s']:>10.2f} s  ({out['job_file_mb']:.1f} MB)")
    print(f"job file read (job)     {out['job_file_read_s']:>10.2f} s")
    print(f"job file read (all)     {out['job_file_read_all_s']:>10.2f} s  (every message decoded)")


ROBOT_CANVAS_M = {"panda": 0.45}
DENSE_RESTARTS = 400
MOST_CHECKED = 60
"""Missed samples checked for a solution (evenly spread; the share found solvable is scaled up)."""


def has_solution(robot, ik, target, axis, axis_tol: float, tol: float) -> bool:
    """Whether any of DENSE_RESTARTS starts within the joint limits solves the sample."""
    dense = PathIK(ik, robot, tol, restarts=DENSE_RESTARTS, seed=12345)
    return any(dense.ok(*ik.solve(q0, target, axis)[1:3], axis_tol) for q0 in dense.restarts)


def ik_success(robot, ik, sol, targets, axis, tol: float) -> tuple[float, int]:
    """The share of the samples with a solution that the path IK solved, and how many have none."""
    missed = np.flatnonzero(sol.failed(tol))
    if not len(missed):
        return 1.0, 0
    checked = missed[np.linspace(0, len(missed) - 1, min(len(missed), MOST_CHECKED)).astype(int)]
    tols = np.broadcast_to(sol.axis_tolerance, len(targets))
    solvable = sum(has_solution(robot, ik, targets[k], axis, tols[k], tol) for k in checked)
    missed_solvable = solvable * len(missed) / len(checked)
    without = round(len(missed) - missed_solvable)
    return float(1.0 - missed_solvable / (len(targets) - without)), without


def robot_figures(job, name: str) -> dict:
    """Placement, IK and collision figures for one robot at the automatic placement."""
    cfg = ArmConfig(canvas_centre="auto")
    machine = MachineConfig(robot=name).machine()
    robot, ik = machine_arm(machine)
    t0 = time.perf_counter()
    ranked = ranked_placements(job.canvas, job.trajectory, robot, ik, cfg)
    placement_s = time.perf_counter() - t0
    if not ranked:
        return {"placement_s": placement_s, "ik_success": 0.0, "ik_poses_per_s": 0.0,
                "collision_samples_per_s": 0.0, "arm_s": 0.0, "safety_share": 0.0}
    pose = ranked[0].pose
    targets, axis = nozzle_targets(job.trajectory, pose)
    t0 = time.perf_counter()
    sol = solve_path(robot, ik, targets, axis, cfg.reach_tolerance_m, ~job.trajectory.spray, job.trajectory.stroke)
    ik_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    CollisionModel(robot, pose).contacts(sol.q)
    collision_s = time.perf_counter() - t0
    success, without = ik_success(robot, ik, sol, targets, axis, cfg.reach_tolerance_m)
    figures = {"placement_s": placement_s, "ik_success": success, "no_solution": without,
               "samples": len(targets), "canvas_m": job.canvas.width_m,
               "ik_poses_per_s": len(targets) / ik_s, "collision_samples_per_s": len(targets) / collision_s}
    t0 = time.perf_counter()
    try:
        solved = run_step(get_step("arm"), job.replace(machine=machine), {"canvas_centre": "auto"}).job
    except SaypaintError as exc:                    # the figures above still say how far it got
        return {**figures, "arm_s": None, "safety_share": None, "error": str(exc)}
    arm_s = time.perf_counter() - t0
    jt = solved.joint_trajectory
    t0 = time.perf_counter()
    collisions = CollisionModel(robot, solved.canvas.pose)
    collisions.near(sol.q, cfg.clearance_m)                      # the clearance check before any steering
    safety_problems(robot, solved.canvas.pose, jt.t, jt.q, jt.qd, jt.qdd, collisions)
    safety_s = time.perf_counter() - t0
    return {**figures, "arm_s": arm_s, "safety_share": safety_s / max(arm_s - safety_s, 1e-9)}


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
