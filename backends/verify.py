"""``saypaint verify``: check a job — and program files exported from it — before a robot runs them.

The checker trusts only what saypaint loads itself: joint limits come from the robot model it
loads (example-robot-data by the job's robot name, or the URDF named with ``--robot``), never
from the URDF or options embedded in the job under test, and a job whose embedded URDF differs
from that model fails. The acceleration limit, which URDFs do not carry, is the command's option.

Checks on the job: time strictly increasing; standoff within the motion model's range while
spraying; the nozzle over the canvas while spraying; spray off throughout travel and only with a
can loaded; joint positions within the limits, velocities (from the positions, not the stored
derivatives) within the limits and accelerations within the arm's limit; no link of the arm in
the wall behind the canvas or in another link (collisions.py), and no joint torque beyond the
URDF's effort limit.

Checks on a program: it parses (URScript against the grammar of what the back end writes, every
statement); every number is finite; it covers the whole job, pose for pose; its own motion —
rebuilt from the program alone (servoj targets and periods, sleeps, valve outputs, popups) — keeps
the same joint limits and follows the job's joint trajectory and timing; its valve opens and
closes and its cans are loaded where the job's spray plan says. A station visit's program
(``visit-VV-station-SS``) is checked against its visit's stretch of the job, and must open with the
popup that sends the base to that station.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saypaint.backends.program_text import csv_field, urscript_string
from saypaint.backends.programs import load_text, moving_samples, tool_events, valve_commands
from saypaint.backends.station_programs import visit_job
from saypaint.backends.urscript_grammar import GUARD, ScriptError, parse
from saypaint.compiler.time.paint_use import volumes_per_can
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.robot.machine import MachineConfig, job_machine

TOLERANCE = 0.05          # 5 % over a velocity or acceleration bound (finite differences at 125 Hz)
CANVAS_MARGIN_M = 1e-3
MATCH_RAD = 1e-4           # program positions carry 6 decimals
MATCH_S = 2e-6             # program times carry 6 decimals


@dataclass(frozen=True)
class Limits:
    """Per joint of the job, in its order: position range and velocity limit; one acceleration limit."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: float


def _first(mask: np.ndarray, t: np.ndarray) -> str:
    i = int(np.flatnonzero(mask)[0])
    return f"{int(mask.sum())} sample(s), first at t = {t[i]:.3f} s"


def check_trajectory(job: Job) -> list[str]:
    tr = job.trajectory
    if tr is None:
        return []
    motion = job.motion
    if motion is None:
        return ["the job has a trajectory but no motion model to check it against: compile it again"]
    out = []
    if np.any(np.diff(tr.t) <= 0):
        out.append("trajectory time is not strictly increasing")
    z = tr.position[:, 2]
    lo, hi = motion.min_standoff_m, motion.max_standoff_m
    bad = tr.spray & ((z < lo - 1e-9) | (z > hi + 1e-9))
    if bad.any():
        out.append(f"standoff outside {lo}–{hi} m while spraying: {_first(bad, tr.t)}")
    x, y = tr.position[:, 0], tr.position[:, 1]
    off = tr.spray & ((x < -CANVAS_MARGIN_M) | (y < -CANVAS_MARGIN_M) | (x > job.canvas.width_m + CANVAS_MARGIN_M)
                      | (y > job.canvas.height_m + CANVAS_MARGIN_M))
    if off.any():
        out.append(f"spraying off the canvas: {_first(off, tr.t)}")
    travel = tr.spray & (tr.stroke < 0)
    if travel.any():
        out.append(f"spray on during travel: {_first(travel, tr.t)}")
    empty = tr.spray & (tr.paint < 0)
    if empty.any():
        out.append(f"spraying with no can loaded: {_first(empty, tr.t)}")
    commands = np.array([t for t, _ in valve_commands(tr)])
    early = np.flatnonzero(np.diff(commands) <= 0)
    if len(early):
        i = int(early[0])
        out.append(f"the valve cannot shut and open again as quickly as the job asks: {len(early)} place(s), "
                   f"first at t = {commands[i]:.3f} s, where a command must be sent before the one before it "
                   f"(its latencies {tr.valve_on_lead_s} s to open, {tr.valve_off_lead_s} s to shut): compile it again")
    out += check_cans(job)
    return out


def check_cans(job: Job) -> list[str]:
    """Every stroke sprayed with its own can, from a slot the tool has, changed only at rest."""
    tr, out = job.trajectory, []
    painted = tr.spray & (tr.stroke >= 0) & (tr.stroke < len(job.strokes))
    if painted.any() and all(s.paint is not None for s in job.strokes):
        need = np.array([s.paint for s in job.strokes], dtype=np.int64)[tr.stroke[painted]]
        wrong = np.zeros(len(tr.t), dtype=bool)
        wrong[np.flatnonzero(painted)] = tr.paint[painted] != need
        if wrong.any():
            out.append(f"a stroke sprayed from another can than its own: {_first(wrong, tr.t)}")
    out += check_capacity(job)
    if tr.can is not None:
        swapped = np.r_[False, tr.can[1:] != tr.can[:-1]]
        busy = swapped & (tr.spray | np.r_[False, tr.spray[:-1]])
        if busy.any():
            out.append(f"a full can goes in while spraying: {_first(busy, tr.t)}")
    if tr.slot is not None:
        slots = job.motion.slots
        if int(tr.slot.max(initial=0)) >= slots:
            out.append(f"the trajectory selects slot {int(tr.slot.max()) + 1} of a tool with {slots}")
        moved = np.r_[False, (tr.slot[1:] != tr.slot[:-1]) | (tr.paint[1:] != tr.paint[:-1])]
        busy = moved & (tr.spray | np.r_[False, tr.spray[:-1]])
        if busy.any():
            out.append(f"a can or slot changes while spraying: {_first(busy, tr.t)}")
    return out


def check_capacity(job: Job) -> list[str]:
    """No can sprays more paint than a can holds."""
    capacity = job_machine(job).can_capacity_m3
    over = [(k, v) for k, v in sorted(volumes_per_can(job.trajectory, job.motion.flow_m3_s).items())
            if v > capacity * (1 + 1e-9)]
    if not over:
        return []
    (paint, can), v = over[0]
    return [f"{len(over)} can(s) spray more than the {capacity * 1e6:g} mL a can holds (first: can {can + 1} of "
            f"paint {paint}, {v * 1e6:.3f} mL): compile it again through 'time', which puts in full cans"]


def trusted_robot(job: Job, robot: str | None):
    from saypaint.robot.robots import NAMED, load_robot
    spec = robot or job.joint_trajectory.robot
    if robot is None and spec.lower() not in NAMED:
        raise SaypaintError(f"the job's robot '{job.joint_trajectory.robot}' is not one saypaint ships, so its "
                            "limits are unknown", "name its URDF with --robot FILE.urdf")
    return load_robot(spec)


def check_safety(job: Job, model) -> list[str]:
    """Collisions with the wall behind the canvas and between links, and torques over the URDF's
    effort limits, at every sample (velocities and accelerations from the positions)."""
    from saypaint.robot.torques import derivatives, safety_problems
    jt = job.joint_trajectory
    if set(jt.joint_names) != set(model.joint_names):
        return [f"collisions and torques not checked: the job moves {', '.join(jt.joint_names)}, robot "
                f"{model.name} has {', '.join(model.joint_names)}"]
    order = [jt.joint_names.index(n) for n in model.joint_names]
    q = jt.q if order == list(range(len(order))) else jt.q[:, order]
    qd, qdd = derivatives(jt.t, q)
    return safety_problems(model, job.canvas.pose, jt.t, q, qd, qdd)


def trusted_limits(job: Job, model, acceleration_limit: float) -> tuple[Limits | None, list[str]]:
    """The limits of ``model`` (the robot saypaint loads itself, ``trusted_robot``) for the job's
    joints, and the problems found on the way (an embedded URDF that differs, joints it lacks)."""
    jt = job.joint_trajectory
    problems = []
    if jt.urdf and jt.urdf != model.urdf_text:
        problems.append(f"the job's embedded URDF differs from robot {model.name}'s model ({model.urdf_path.name}): "
                        "its limits are not trusted")
    missing = [n for n in jt.joint_names if n not in model.joint_names]
    if missing:
        problems.append(f"joints {', '.join(missing)} are not joints of robot {model.name} "
                        f"({', '.join(model.joint_names)})")
        return None, problems
    at = [model.joint_names.index(n) for n in jt.joint_names]
    return Limits(model.lower[at], model.upper[at], model.velocity_limit[at], acceleration_limit), problems


def check_joints(limits: Limits, t: np.ndarray, q: np.ndarray, names, what: str = "joint trajectory") -> list[str]:
    out = []
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(t)):
        return [f"{what}: holds positions or times that are not finite numbers"]
    if np.any(np.diff(t) <= 0):
        return [f"{what}: time is not strictly increasing"]
    lo, hi, vmax, amax = limits.lower, limits.upper, limits.velocity, limits.acceleration
    for j, name in enumerate(names):
        below, above = q[:, j] < lo[j] - 1e-9, q[:, j] > hi[j] + 1e-9
        if below.any() or above.any():
            out.append(f"{what}: {name} outside its limits [{lo[j]:.3f}, {hi[j]:.3f}] rad: {_first(below | above, t)}")
    if len(t) >= 3:
        qd = np.gradient(q, t, axis=0)
        qdd = np.gradient(qd, t, axis=0)
        for j, name in enumerate(names):
            fast = np.abs(qd[:, j]) > vmax[j] * (1 + TOLERANCE)
            if fast.any():
                out.append(f"{what}: {name} faster than {vmax[j]:.3f} rad/s (peak {np.abs(qd[:, j]).max():.3f}): "
                           f"{_first(fast, t)}")
            hard = np.abs(qdd[:, j]) > amax * (1 + TOLERANCE)
            if hard.any():
                out.append(f"{what}: {name} accelerates beyond {amax:.1f} rad/s² (peak {np.abs(qdd[:, j]).max():.1f}): "
                           f"{_first(hard, t)}")
    return out


@dataclass
class Program:
    """What a program commands, rebuilt from its text alone."""

    t: np.ndarray | None
    """Pose times on the program's own clock (None: the format has no clock of its own)."""
    q: np.ndarray
    names: list[str] | None
    script: list | None = None
    """URScript statements, when the program is a script."""


def _unreadable(path: Path, what: str) -> SaypaintError:
    return SaypaintError(f"cannot read program {path.name} as an arm's joint trajectory ({what})",
                         "verify the arm back end's files from 'saypaint export': joint_trajectory.json, "
                         "joint_trajectory.csv, program.script")


def read_program(path: Path) -> Program:
    """A ROS-JSON, CSV or URScript program as poses (and times where the format has them)."""
    suffix = path.suffix.lower()
    if suffix not in (".json", ".csv", ".script"):
        raise SaypaintError(f"unsupported program type {path.suffix} for {path.name}",
                            "verify .json, .csv or .script programs")
    try:
        text = path.read_text(encoding="utf-8")     # a binary file fails here (UnicodeDecodeError)
    except UnicodeDecodeError:
        raise _unreadable(path, "it is not UTF-8 text") from None
    try:
        if suffix == ".json":
            doc = json.loads(text, parse_constant=lambda c: math.nan)
            pts = doc["points"]
            if not isinstance(pts, list) or not pts:
                raise _unreadable(path, "it has no points")
            t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts],
                         dtype=float)
            q = np.array([p["positions"] for p in pts], dtype=float)
            return Program(t, q.reshape(len(pts), -1), [str(n) for n in doc["joint_names"]])
        if suffix == ".csv":
            rows = list(csv.reader(io.StringIO(text)))
            if len(rows) < 2:
                raise _unreadable(path, "it has no rows")
            head = rows[0]
            cols = [i for i, h in enumerate(head) if h.startswith("q_")]
            data = np.array([[float(r[i]) for i in [0] + cols] for r in rows[1:]])
            return Program(data[:, 0], data[:, 1:], [head[i][2:] for i in cols])
        statements = parse(text)        # a ScriptError is a violation, not a reading error: the caller's
        q = np.array([s.args[0] for s in statements if s.kind == "servoj"], dtype=float)
        return Program(None, q, None, statements)
    except (SaypaintError, ScriptError):
        raise
    except RecursionError:
        raise _unreadable(path, "it is nested too deeply") from None
    except (KeyError, IndexError, ValueError, TypeError, AttributeError, json.JSONDecodeError) as exc:
        what = f"no {exc} field" if isinstance(exc, KeyError) else str(exc)
        raise _unreadable(path, what) from None


def _event_poses(times: list[float], pose_t: np.ndarray) -> list[int]:
    """For each event time, how many of the program's poses come before it (events are written
    before the first pose at or after their time)."""
    return [int(np.searchsorted(pose_t, t - 1e-9, side="left")) for t in times]


def check_script(job: Job, limits: Limits, prog: Program, name: str, output: int,
                 opening: str | None = None, first_sample: int = 0) -> list[str]:
    """A URScript program against the job: its own clock, valve, cans, start move and progress
    reports; with ``opening`` (a station visit's program), that popup first, before the start move,
    and its poses reported from the job's sample ``first_sample``."""
    jt, traj = job.joint_trajectory, job.trajectory
    keep = moving_samples(jt.q, traj.spray, traj.paint)
    pose_t = jt.t[keep]
    dt = 1.0 / traj.rate_hz
    out: list[str] = []
    statements = prog.script
    first_slot = job_machine(job).slot_output
    slot_outputs = [] if traj.slot is None else list(range(first_slot, first_slot + job.motion.slots))
    if opening is not None:
        first = next((s for s in statements if s.kind in ("popup", "movej", "servoj")), None)
        if first is None or first.kind != "popup" or first.args[0] != urscript_string(opening, 200):
            out.append(f"{name}: does not open with the popup that sends the base to its station ({opening!r})")
        else:
            statements = [s for s in statements if s is not first]
    guard = [s for s in statements if s.kind in GUARD]
    last = first_sample + int(keep[-1])
    register = job_machine(job).progress_register
    if [s.kind for s in guard] != list(GUARD) or guard[0].args != (register, last) \
            or any(statements.index(s) != statements.index(guard[0]) + k for k, s in enumerate(guard)):
        out.append(f"{name}: does not halt when run again after it ran to its end (expected the guard "
                   f"'if read_output_integer_register({register}) == {last}:' … 'halt')")
    statements = [s for s in statements if s.kind not in GUARD]
    moves = [s for s in statements if s.kind == "movej"]
    if len(moves) != 1 or statements.index(moves[0]) > 2:
        out.append(f"{name}: expected one movej to the start before the first pose, found {len(moves)}")
    elif np.abs(np.array(moves[0].args[0]) - jt.q[0]).max() > MATCH_RAD:
        out.append(f"{name}: movej goes to {list(moves[0].args[0])}, not the job's first pose")
    elif moves[0].args[1] > limits.acceleration or moves[0].args[2] > float(limits.velocity.min()):
        out.append(f"{name}: movej's a={moves[0].args[1]} or v={moves[0].args[2]} exceed the arm's limits")
    # The program's own clock: each servoj takes its t, each sleep its seconds; a popup blocks
    # (the can change's wait is the operator's), adding none.
    # The writer's framing: the valve shut before the start move and again as the last statement.
    framing = [s for s in statements[:statements.index(moves[0])] if s.kind == "set_digital_out"][:1] if moves else []
    if statements[-1].kind == "set_digital_out":
        framing.append(statements[-1])
    if len(framing) != 2 or any(s.args != (output, False) for s in framing):
        out.append(f"{name}: the valve is not shut before the start move and at the end")
    clock, times, periods, waits, events, since_pose = 0.0, [], [], [], [], 0.0
    reported, last_report = [], None
    for s in statements:
        if any(s is f for f in framing):
            continue
        if s.kind == "progress":
            if s.args[0] != register:
                out.append(f"{name}: line {s.line} writes register {s.args[0]}, not the progress register {register}")
            last_report = s.args[1]
            continue
        if s.kind == "servoj":
            reported.append(-1 if last_report is None else last_report)
            last_report = None
            clock += s.args[1]
            times.append(clock)
            periods.append(s.args[1])
            waits.append(since_pose)
            since_pose = 0.0
        elif s.kind == "sleep":
            clock += s.args[0]
            since_pose += s.args[0]
        elif s.kind == "set_digital_out":
            if s.args[0] in slot_outputs and s.args[0] != output:
                events.append((len(times), "slot", (slot_outputs.index(s.args[0]), s.args[1])))
                continue
            if s.args[0] != output:
                out.append(f"{name}: line {s.line} sets digital output {s.args[0]}, not the valve's {output}")
            events.append((len(times), "valve", s.args[1]))
        elif s.kind == "popup":
            events.append((len(times), "can", s.args[0]))
    if len(times) != len(keep):
        out.append(f"{name}: {len(times)} poses where the job has {len(keep)}: it does not cover the whole job")
        return out
    wrong_report = np.array(reported) != first_sample + keep
    if wrong_report.any():
        k = int(np.flatnonzero(wrong_report)[0])
        out.append(f"{name}: reports sample {reported[k]} before pose {k}, which is the job's sample "
                   f"{first_sample + int(keep[k])}" if reported[k] >= 0 else
                   f"{name}: does not report its progress before pose {k}")
    wrong_period = np.abs(np.array(periods) - dt) > MATCH_S
    if wrong_period.any():
        k = int(np.flatnonzero(wrong_period)[0])
        out.append(f"{name}: servoj t={periods[k]} at pose {k}, where the control period is {dt:.6f} s")
    # Between two poses the program waits what the job stands still, except where a can is loaded
    # in between: there the popup waits for the operator.
    tool, valve_plan = tool_events(traj), valve_commands(traj)
    load_plan = [(t, p) for t, _, p in tool.loads]
    loads = [t for t, _ in load_plan]
    slot_plan = [(t, sel) for k, (t, s) in enumerate(tool.selects)
                 for sel in ([(tool.selects[k - 1][1], False)] if k else []) + [(s, True)]]
    expected = np.r_[0.0, np.diff(pose_t) - dt]
    load_t = np.array(loads)
    for i in range(1, len(expected)):
        if len(load_t) and np.any((load_t >= pose_t[i - 1] - 1e-9) & (load_t <= pose_t[i] + 1e-9)):
            expected[i] = 0.0
    gap = np.abs(np.array(waits) - expected) > MATCH_S
    if gap.any():
        k = int(np.flatnonzero(gap)[0])
        out.append(f"{name}: waits {waits[k]:.6f} s before pose {k}, where the job waits {expected[k]:.6f} s")
    dev = np.abs(prog.q - jt.q[keep]).max(axis=1)
    if np.any(dev > MATCH_RAD):
        out.append(f"{name}: departs from the job's joint trajectory by up to {dev.max():.4f} rad: "
                   f"{_first(dev > MATCH_RAD, pose_t)}")
    out += check_joints(limits, np.array(times), prog.q, list(jt.joint_names), name)
    # The valve and the cans where the spray plan puts them, and the valve shut at the end.
    valve = [(i, "valve", on) for i, (_, on) in zip(_event_poses([t for t, _ in valve_plan], pose_t), valve_plan)]
    cans = [(i, "can", p) for i, (_, p) in zip(_event_poses(loads, pose_t), load_plan)]
    want = valve
    got = [e for e in events if e[1] == "valve"]
    if got != want:
        first = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
        g = got[first] if first < len(got) else None
        w = want[first] if first < len(want) else None
        out.append(f"{name}: the valve does not follow the job's spray plan: the program's command {first + 1} "
                   f"is {_describe(g)}, the job's {_describe(w)}")
    got_cans = [(i, p) for i, kind, p in events if kind == "can"]
    slotted = traj.slot is not None
    if [i for i, _ in got_cans] != [i for i, _, _ in cans] or \
            any(not text.startswith(load_text(job.palette, p, s, slotted, lambda _: "", t in tool.full))
                for (_, text), (t, s, p) in zip(got_cans, tool.loads)):
        out.append(f"{name}: loads cans at {len(got_cans)} places where the job changes can {len(cans)} times, "
                   "or not the job's cans")
    want_slots = [(i, "slot", sel) for i, sel in zip(_event_poses([t for t, _ in slot_plan], pose_t),
                                                       [sel for _, sel in slot_plan])]
    got_slots = [e for e in events if e[1] == "slot"]
    if got_slots != want_slots:
        out.append(f"{name}: selects the tool's slots {len(got_slots)} times where the job does "
                   f"{len(want_slots)}, or not where the job changes slot")
    return out


def _describe(event) -> str:
    if event is None:
        return "missing"
    return f"{'open' if event[2] else 'close'} before pose {event[0]}"


def check_program(job: Job, limits: Limits | None, path: Path, output: int) -> list[str]:
    try:
        prog = read_program(path)   # an unreadable program is the user's error, whatever the job
    except ScriptError as exc:
        return [f"{path.name} is not a program saypaint writes, so it is not run: {exc}"]
    jt = job.joint_trajectory
    if jt is None:
        return [f"{path.name}: the job has no joint trajectory to check it against"]
    if limits is None:
        return []                   # the joints themselves are already reported
    visit = visit_job(job, path.name)
    if job.stations is not None and visit is None and path.name.startswith("visit-"):
        return [f"{path.name}: names no visit of this job's stations (see stations.json)"]
    opening, first_sample = None, 0
    if visit is not None:
        job, opening, first_sample = visit
        jt = job.joint_trajectory
    if prog.script is not None:
        return check_script(job, limits, prog, path.name, output, opening, first_sample)
    expected = [csv_field(n) for n in jt.joint_names] if path.suffix.lower() == ".csv" else list(jt.joint_names)
    if prog.names != expected:
        return [f"{path.name}: joints {prog.names} differ from the job's {expected}"]
    keep = moving_samples(jt.q, job.trajectory.spray, job.trajectory.paint)
    out = check_joints(limits, prog.t, prog.q, prog.names, path.name)
    if len(prog.q) != len(keep):
        out.append(f"{path.name}: {len(prog.q)} poses where the job has {len(keep)}: it does not cover the whole job")
        return out
    late = np.abs(prog.t - jt.t[keep]) > MATCH_S
    if late.any():
        out.append(f"{path.name}: its times depart from the job's: {_first(late, jt.t[keep])}")
    dev = np.abs(prog.q - jt.q[keep]).max(axis=1)
    if np.all(np.isfinite(dev)) and np.any(dev > MATCH_RAD):
        out.append(f"{path.name}: departs from the job's joint trajectory by up to {dev.max():.4f} rad: "
                   f"{_first(dev > MATCH_RAD, jt.t[keep])}")
    return out


def verify(job: Job, programs: list[Path], robot: str | None = None,
           acceleration_limit: float = MachineConfig.acceleration_limit) -> list[str]:
    """Every problem found with the job and each program (an empty list: all hold)."""
    if not (math.isfinite(acceleration_limit) and acceleration_limit > 0):
        raise SaypaintError(f"--acceleration-limit is {acceleration_limit}", "give a positive number of rad/s²")
    problems = check_trajectory(job)
    limits = None
    if job.joint_trajectory is not None:
        jt = job.joint_trajectory
        model = trusted_robot(job, robot)
        limits, found = trusted_limits(job, model, acceleration_limit)
        problems += found
        if limits is not None:
            problems += check_joints(limits, jt.t, jt.q, jt.joint_names)
            problems += check_safety(job, model)
    output = job_machine(job).spray_output
    for p in programs:
        problems += check_program(job, limits, p, output)
    return problems
