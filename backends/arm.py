"""``arm`` back end: the nozzle trajectory solved onto any URDF arm through Pinocchio.

The canvas is placed in the robot's base frame as a wall facing the robot (by default where the
placement search finds every stroke reachable with the most joint-limit margin and no collision,
trying the next placement if the solved path collides between its probes; or at a given centre),
each sample's nozzle tip is solved by damped-least-squares IK (see saypaint.robot.ik) warm-started from the
previous one (strokes that change posture while spraying solved again whole, saypaint.robot.ik_path; samples
that come near the wall or another link steered away through the null space, saypaint.robot.clearance), and
the joint motion is checked against the URDF's velocity limits and an acceleration limit; where
they are exceeded the trajectory is slowed there — a smooth local time warp, ramping in and
out over ``WARP_RAMP_S`` — until they hold (which lays more paint on those stretches; the log says
how much of the job was slowed and by how much). Standing still, such as a can change, is never
stretched. Before that check, turns at cusps become joint-space moves and the other valve-shut
moves are re-timed along their paths at the joint limits (``arm_travel.py``, ``travel=joints``).
With stations the arm is placed and solved for what it sees from its base (the path less the
base's offset, on one station's window). Outputs: the joint trajectory as JSON with ROS
JointTrajectory field names and as CSV, and URScript for UR arms; with stations also one program
per visit and the manifest ``stations.json`` (station_programs.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from saypaint.backends.arm_travel import retime_travel
from saypaint.backends.held_samples import hold_still
from saypaint.backends.programs import joint_text, joint_trajectory_csv, joint_trajectory_json, urscript
from saypaint.backends.station_programs import manifest, program_stem, sliced, station_popup, visit_spans
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, JointTrajectory, Trajectory
from saypaint.options import check_range, option
from saypaint.passes import PassContext
from saypaint.robot.clearance import open_clearance
from saypaint.robot.collisions import CollisionModel
from saypaint.robot.ik import NozzleIK, machine_arm
from saypaint.robot.ik_path import PathIK, PathSolution, poses_passed
from saypaint.robot.machine import job_machine
from saypaint.robot.meshes import link_meshes
from saypaint.robot.placement import PlacementOptions, ranked_placements, wall_pose
from saypaint.robot.robots import NAMED
from saypaint.robot.torques import derivatives, safety_problems

# A UR elbow-up pose facing +x with the tool horizontal: a good first guess for a wall in front.
UR_SEED = (0.0, -1.9, 2.0, -0.1, math.pi / 2, 0.0)


@dataclass(frozen=True)
class ArmConfig(PlacementOptions):
    canvas_centre: tuple[float, float, float] | Literal["auto"] = option(
        "auto", "canvas centre in the base frame (m), e.g. 0.40,0,0.25, or auto: the placement in front of the "
                "robot (within placement_*) that reaches every stroke with the most joint-limit margin and no "
                "collision")
    canvas_tilt_deg: float = option(0.0, "lean of the canvas's top away from the robot (degrees; 0: a wall)")
    use_job_pose: bool = option(False, "keep the job's own canvas pose instead of canvas_centre/yaw")
    clearance_m: float = option(0.02, "clearance kept between links and from the wall where the null space "
                                      "allows: closer samples are steered away (m; 0: off)")
    travel: Literal["joints", "nozzle"] = option(
        "joints", "valve-shut moves between sprayed pieces (turns, travel): joints: re-timed at the arm's joint "
                  "limits along the same path; nozzle: as the time pass timed them, under the controller's bounds")

    def __post_init__(self):
        super().__post_init__()
        check_range("clearance_m", self.clearance_m, 0, 0.5)


def nozzle_targets(traj: Trajectory, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nozzle positions in the base frame, and the nozzle axis (into the canvas)."""
    return traj.position @ pose[:3, :3].T + pose[:3, 3], -pose[:3, 2]


def solve_path(robot, ik: NozzleIK, targets: np.ndarray, axis: np.ndarray, tol: float,
               valve_closed: np.ndarray | None = None, stroke: np.ndarray | None = None) -> PathSolution:
    """Every sample solved (saypaint.robot.ik_path), starting from the UR seed on a UR arm; with ``stroke``
    (each sample's stroke, -1 in travel), a stroke that changed branch is solved again whole."""
    path = PathIK(ik, robot, tol)
    seeds = [UR_SEED[:len(robot.lower)]] if robot.is_ur else []
    q0 = path.first(targets[0], axis, seeds)
    sol = path.solve(targets, axis, q0, valve_closed)
    if stroke is not None:
        sol.whole_strokes = path.whole_strokes(targets, axis, sol, stroke)
    return sol


def unsolved_error(traj: Trajectory, targets: np.ndarray, sol: PathSolution, path: PathIK) -> SaypaintError:
    """Name what failed: samples out of reach (with how far), or reachable samples where no pose
    points the nozzle into the canvas. Reach is never blamed for an IK failure."""
    bad = np.flatnonzero(sol.failed(path.tol))
    picks = bad[np.linspace(0, len(bad) - 1, min(len(bad), 12)).astype(int)]
    gaps = np.array([path.reach_gap(targets[i]) for i in picks])
    strokes = sorted(set(int(s) for s in traj.stroke[bad] if s >= 0))
    listed = ", ".join(str(s) for s in strokes[:8]) + (f" and {len(strokes) - 8} more" if len(strokes) > 8 else "")
    travel = " and travel moves" if np.any(traj.stroke[bad] < 0) else ""
    what = f"strokes {listed}{travel}" if strokes else "travel moves"
    share = f"{len(bad)} of {len(traj.t)} samples"
    if np.any(gaps > path.tol):
        return SaypaintError(f"the robot cannot reach {what} ({share}): the nozzle tip stays up to "
                             f"{gaps.max() * 1000:.0f} mm out of reach",
                             "move the canvas closer (arm.canvas_centre), use a smaller canvas, or another robot")
    return SaypaintError(f"the robot reaches {what} ({share}), but no pose found there points the nozzle "
                         "into the canvas", "turn or move the canvas (arm.canvas_yaw_deg, arm.canvas_centre), "
                         "or mount the nozzle differently (machine.tool_frame, machine.nozzle_offset_m)")


NEED_SLACK = 1e-9    # a need this close to 1 is rounding in the smoothing filters, not a broken limit
WARP_RAMP_S = 0.05   # a local slowdown starts this long before the fast spot and ends this long after:
#                      short, so slowing a travel move spills little into the strokes beside it


def slowdown_needed(t: np.ndarray, q: np.ndarray, vlim: np.ndarray, alim: float, rate_hz: float) -> np.ndarray:
    """Per sample, how much slower the motion must go there (≥ 1), spread over WARP_RAMP_S either
    side and smoothed so the warp itself adds little acceleration."""
    from scipy.ndimage import maximum_filter1d, uniform_filter1d
    qd, qdd = derivatives(t, q)
    need = np.maximum(np.max(np.abs(qd) / vlim, axis=1), np.sqrt(np.max(np.abs(qdd), axis=1) / alim))
    need = np.maximum(need, 1.0)
    ramp = max(1, int(round(WARP_RAMP_S * rate_hz)))
    need = np.maximum(uniform_filter1d(maximum_filter1d(need, 2 * ramp + 1, mode="nearest"), ramp, mode="nearest"), 1.0)
    same = np.all(q[1:] == q[:-1], axis=1)             # standing still (a dwell, a can change): never stretched
    still = np.r_[same[0], same[1:] & same[:-1], same[-1]] if len(same) else np.zeros(len(q), dtype=bool)
    return np.where(still, 1.0, need)


def whole_period_stretch(dt: np.ndarray, f: np.ndarray, period: float) -> np.ndarray:
    """Each sample interval's new length under the per-sample stretch ``f``, with every slowed
    stretch made longer by a whole number of control periods (its excess scaled up to the next
    one): outside the slowed stretches, resampled times then fall on the old samples, and the
    valve switches where it did."""
    excess = dt * ((f[1:] + f[:-1]) / 2 - 1.0)
    slowed = excess > 1e-15
    edges = np.flatnonzero(np.diff(np.r_[False, slowed, False].astype(np.int8)))
    for a, b in zip(edges[::2], edges[1::2]):
        total = excess[a:b].sum()
        excess[a:b] *= math.ceil(total / period - 1e-9) * period / total
    return dt + np.where(slowed, excess, 0.0)


def retime(traj: Trajectory, q: np.ndarray, factor) -> tuple[Trajectory, np.ndarray]:
    """Stretch time by ``factor`` (one number, or one per sample; a stretch's added time rounded
    up to whole control periods) and resample at the control rate (linear in q and position)."""
    dt = 1.0 / traj.rate_hz
    f = np.broadcast_to(np.asarray(factor, dtype=float), traj.t.shape)
    step = np.diff(traj.t) * (f[1:] + f[:-1]) / 2 if np.ndim(factor) == 0 else \
        whole_period_stretch(np.diff(traj.t), f, dt)
    warped = np.r_[0.0, np.cumsum(step)]                 # new time of each old sample
    t_new = np.arange(0.0, warped[-1] + 0.5 * dt, dt)
    src = np.interp(t_new, warped, traj.t)
    idx = np.clip(np.searchsorted(traj.t, src + 1e-6 * dt, side="right") - 1, 0, len(traj.t) - 1)
    on_sample = np.abs(src - traj.t[idx]) < 1e-6 * dt
    src = np.where(on_sample, traj.t[idx], src)
    pos = np.column_stack([np.interp(src, traj.t, traj.position[:, i]) for i in range(3)])
    qn = np.column_stack([np.interp(src, traj.t, q[:, i]) for i in range(q.shape[1])])
    # A resampled point between two old samples lies between their positions: it sprays only where
    # both did, so paint never flows on the way out of a stroke into its travel move.
    after = np.minimum(idx + 1, len(traj.t) - 1)
    spray = traj.spray[idx] & (traj.spray[after] | on_sample)
    base = None if traj.base_offset is None else \
        np.column_stack([np.interp(src, traj.t, traj.base_offset[:, i]) for i in range(2)])
    new = replace(traj, t=t_new + traj.t[0], position=pos, spray=spray, paint=traj.paint[idx],
                  stroke=traj.stroke[idx], base_offset=base, slot=None if traj.slot is None else traj.slot[idx],
                  can=None if traj.can is None else traj.can[idx])
    return new, qn


def arm_programs(job: Job) -> dict[str, bytes]:
    """The program files for the job's joint trajectory."""
    jt, traj = job.joint_trajectory, job.trajectory
    text = joint_text(jt, traj)
    files = {"joint_trajectory.json": joint_trajectory_json(jt, traj, text),
             "joint_trajectory.csv": joint_trajectory_csv(jt, traj, text)}
    if jt.robot.lower().startswith("ur"):
        files["program.script"] = urscript(jt, traj, job.palette, job_machine(job).spray_output, "saypaint_job", text,
                                           first_slot_output=first_slot_output(job),
                                           progress_register=job_machine(job).progress_register)
    del text                                    # the visits format their own samples
    if job.stations is not None and traj.base_offset is not None:
        files.update(visit_programs(job))
    return files


def nozzle_positions(ik: NozzleIK, pose: np.ndarray, traj: Trajectory):
    """Joint samples → the nozzle tip in the trajectory's frame (the canvas's, plus the base's
    offset at sample k where the base moves between stations)."""
    inverse = np.linalg.inv(pose)

    def at(qs: np.ndarray, k: int) -> np.ndarray:
        tips = np.array([ik.nozzle(qq)[0] for qq in qs]).reshape(-1, 3)
        local = tips @ inverse[:3, :3].T + inverse[:3, 3]
        if traj.base_offset is not None:
            local[:, :2] += traj.base_offset[k]
        return local
    return at


def first_slot_output(job: Job) -> int:
    """The digital output selecting the tool's first slot; its slots' outputs must miss the valve's."""
    machine = job_machine(job)
    slots = job.motion.slots if job.motion is not None and job.trajectory.slot is not None else 1
    if slots > 1:
        used = range(machine.slot_output, machine.slot_output + slots)
        if machine.spray_output in used or used[-1] > 15:
            clash = f"include the valve's output {machine.spray_output}" if machine.spray_output in used \
                else "run past output 15"
            raise SaypaintError(f"the tool's {slots} slots take digital outputs {used[0]}–{used[-1]}, which {clash}",
                                "set --set machine.slot_output=N so that N … N+slots−1 lies in 0–15 and misses "
                                "machine.spray_output")
    return machine.slot_output


def visit_programs(job: Job) -> dict[str, bytes]:
    """Per station visit, its joint trajectory (JSON, and URScript on a UR arm opening with the
    station's popup), and the manifest ``stations.json``."""
    spans = visit_spans(job.trajectory)
    if len(spans) != len(job.plan.visits):
        raise AssertionError(f"{len(spans)} stretches between base moves for {len(job.plan.visits)} visits; a bug")
    files, names = {}, []
    for v, (a, b) in enumerate(spans):
        part = sliced(job, a, b)
        jt, traj = part.joint_trajectory, part.trajectory
        text = joint_text(jt, traj)
        stem = program_stem(v, int(job.plan.visits[v]))
        files[f"{stem}.json"] = joint_trajectory_json(jt, traj, text)
        if jt.robot.lower().startswith("ur"):
            files[f"{stem}.script"] = urscript(jt, traj, job.palette, job_machine(job).spray_output,
                                               f"saypaint_visit_{v + 1}", text, station_popup(job, v),
                                               first_slot_output(job), job_machine(job).progress_register, a)
        names.append(sorted(f for f in files if f.startswith(stem)))
    files["stations.json"] = manifest(job, names)
    return files


def solved_already(job: Job) -> bool:
    """The job already holds this robot's joint trajectory for its current trajectory (as when a
    compiled job is exported): the programs are written from it rather than solved again."""
    jt = job.joint_trajectory
    if jt is None or job.trajectory is None:
        return False
    spec = job_machine(job).robot
    name = Path(spec).stem if spec.lower().endswith(".urdf") else spec.lower()
    return jt.robot == name and np.array_equal(jt.t, job.trajectory.t)


def place_and_solve(job: Job, traj: Trajectory, robot, ik: NozzleIK, cfg: ArmConfig, ctx: PassContext):
    """The canvas pose and the path solved there: the configured pose, or with canvas_centre=auto
    the best placements in turn until one solves every sample."""
    if cfg.use_job_pose:
        poses = [(job.canvas.pose, None)]
    elif cfg.canvas_centre == "auto":
        ranked = ranked_placements(job.canvas, traj, robot, ik, cfg)
        if not ranked:
            raise SaypaintError(f"no canvas placement within placement_distance_m {cfg.placement_distance_m} and "
                                f"placement_height_m {cfg.placement_height_m} lets {robot.name} reach every stroke",
                                "widen the placement ranges, use a smaller canvas, or another robot")
        poses = [(p.pose, p) for p in ranked]
    else:
        poses = [(wall_pose(job.canvas, cfg.canvas_centre, cfg.canvas_yaw_deg, cfg.canvas_tilt_deg), None)]
    for k, (pose, found) in enumerate(poses):
        targets, axis = nozzle_targets(traj, pose)
        sol = solve_path(robot, ik, targets, axis, cfg.reach_tolerance_m, ~traj.spray, traj.stroke)
        if not sol.failed(cfg.reach_tolerance_m).any():
            if found is not None and k < len(poses) - 1 and \
                    CollisionModel(robot, pose).contacts(poses_passed(sol.q), first_only=True):
                ctx.log(f"placement choice {k + 1}: the arm collides somewhere along the path; trying the next")
                continue
            if found is not None:
                ctx.log(f"placement: canvas centre ({', '.join(f'{v:.3f}' for v in found.centre)}) m, tilt "
                        f"{found.tilt_deg:.0f}°, joint-limit margin {found.margin * 100:.0f} % of the range "
                        f"(choice {k + 1} of {found.tried} placements tried)")
            return replace(job.canvas, pose=pose), sol, targets
        if k == len(poses) - 1:
            raise unsolved_error(traj, targets, sol, PathIK(ik, robot, cfg.reach_tolerance_m))
    raise AssertionError("unreachable")


def from_the_base(job: Job, traj: Trajectory) -> tuple[Job, Trajectory]:
    """What the arm sees from its base. With stations, the nozzle path less the base's offset at
    each sample, on a canvas the size of one station's window: the arm is placed and solved for
    that, and the canvas's pose found is its pose with the base at offset zero (at offset o the
    canvas stands at that pose moved by −o along its own x and y)."""
    if job.stations is None or traj.base_offset is None:
        return job, traj
    w, h = job.stations.window_m
    window = replace(job.canvas, width_m=w, height_m=h)
    local = replace(traj, position=traj.position - np.column_stack([traj.base_offset, np.zeros(len(traj.t))]),
                    base_offset=None)
    return job.replace(canvas=window, stations=None, trajectory=local, plan=None), local


def user_meshes(robot, machine, ctx: PassContext) -> tuple:
    """A user URDF's visual meshes, for the job to carry (a shipped robot's are drawn from
    example-robot-data when the job file is written)."""
    if machine.robot.lower() in NAMED:
        return ()
    meshes, left_out = link_meshes(robot.urdf_path)
    if left_out:
        ctx.log(f"{robot.name}: meshes left out of the job file's 3-D view: {'; '.join(left_out[:6])}"
                + (f" and {len(left_out) - 6} more" if len(left_out) > 6 else ""), "warning")
    return meshes


def arm_backend(job: Job, cfg: ArmConfig, ctx: PassContext):
    """Solve the trajectory onto a URDF arm (Pinocchio IK), check joint limits, write JSON/CSV/URScript."""
    if solved_already(job):
        ctx.log(f"{job.joint_trajectory.robot}: using the job's joint trajectory ({len(job.joint_trajectory.t)} poses)")
        return job, arm_programs(job)
    machine = job_machine(job)
    robot, ik = machine_arm(machine)
    traj = job.trajectory
    seen, local = from_the_base(job, traj)
    placed, sol, targets = place_and_solve(seen, local, robot, ik, cfg, ctx)
    canvas = replace(job.canvas, pose=placed.pose)
    collisions = CollisionModel(robot, canvas.pose)
    steered = open_clearance(ik, collisions, sol.q, targets, nozzle_targets(local, canvas.pose)[1],
                             cfg.reach_tolerance_m, np.broadcast_to(sol.axis_tolerance, len(targets)),
                             cfg.clearance_m, traj.rate_hz)
    if steered.near:
        ctx.log(f"clearance: {steered.near} samples came within {cfg.clearance_m * 1000:.0f} mm (links or wall); "
                f"steered through the null space, {steered.cleared} now clear, the closest at "
                f"{steered.worst_m * 1000:.1f} mm")
    q, err = steered.q, sol.position_error
    if sol.recovered:
        ctx.log(f"IK: the warm start missed {sol.recovered} samples, solved by restarts; {sol.carried_back} "
                "samples re-solved onto the new posture")
    if sol.whole_strokes:
        ctx.log(f"IK: strokes that changed posture while spraying solved again whole on one posture "
                f"({sol.whole_strokes} samples)")
    vlim = robot.velocity_limit * machine.velocity_scale
    if cfg.travel == "joints":
        fast = retime_travel(traj, q, vlim, machine.acceleration_limit, nozzle_positions(ik, canvas.pose, traj),
                             job.motion.retract_m)
        if fast.moves:
            ctx.log(f"travel at the joint limits: {fast.moves} valve-shut moves between sprayed pieces re-timed "
                    f"along their paths, {fast.before_s:.1f} s → {fast.after_s:.1f} s; the job "
                    f"{traj.duration_s:.1f} s → {fast.traj.duration_s:.1f} s")
            traj, q = fast.traj, fast.q
    duration = traj.duration_s
    slowest = 1.0
    for _ in range(8):
        need = slowdown_needed(traj.t, q, vlim, machine.acceleration_limit, traj.rate_hz)
        if need.max() <= 1.0 + NEED_SLACK:
            break
        slowest = max(slowest, float(need.max()))
        traj, q = retime(traj, q, np.where(need > 1.0 + NEED_SLACK, need * 1.02, 1.0))
    qd, qdd = derivatives(traj.t, q)
    over = max(float(np.max(np.abs(qd) / vlim)), math.sqrt(float(np.max(np.abs(qdd))) / machine.acceleration_limit))
    if over > 1.0:                                   # what the local warp left: slow everything a little
        traj, q = retime(traj, q, over * 1.02)
        qd, qdd = derivatives(traj.t, q)
    if traj.duration_s > duration:
        ctx.log(f"joint limits needed the trajectory slowed locally, by up to {slowest:.2f}×: "
                f"{duration:.1f} s → {traj.duration_s:.1f} s; the slowed stretches get up to {slowest:.2f}× "
                "the target film", "warning")
    for problem in safety_problems(robot, canvas.pose, traj.t, q, qd, qdd, collisions):
        ctx.log(f"{problem} ('saypaint verify' fails this job)", "warning")
    jt = JointTrajectory(robot=robot.name, joint_names=robot.joint_names, t=traj.t, q=q, qd=qd, qdd=qdd,
                         urdf=robot.urdf_text, meshes=user_meshes(robot, machine, ctx))
    ctx.log(f"{robot.name}: {len(traj.t)} poses solved, largest nozzle error {err.max() * 1e3:.3f} mm; peak joint "
            f"speed {np.max(np.abs(qd) / robot.velocity_limit) * 100:.0f} % of the URDF limit")
    solved = len(traj.t)
    traj, jt = hold_still(traj, jt)
    if len(traj.t) < solved:
        ctx.log(f"standing still held, not sampled: {len(traj.t)} samples kept of {solved}")
    new = job.replace(canvas=canvas, trajectory=traj, joint_trajectory=jt)
    return new, arm_programs(new)
