"""``saypaint verify``: check a job — and program files exported from it — before a robot runs them.

Checks: time strictly increasing; standoff within the cap's range while spraying; the nozzle over
the canvas while spraying; spray off throughout travel and only with a can loaded; joint positions
within the URDF limits; joint velocities (from the positions, not trusting stored derivatives)
within the URDF limits and accelerations within the arm's limit. A joint-trajectory program (ROS
JSON, CSV or URScript) must pass the same joint checks and follow the job's joint trajectory.
"""
from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.ir import Job
from saypaint.passes import config_from_provenance

TOLERANCE = 0.05          # 5 % over a velocity or acceleration bound (finite differences at 125 Hz)
CANVAS_MARGIN_M = 1e-3
MATCH_RAD = 1e-4           # program positions carry 6 decimals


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
    return out


def _limits(job: Job):
    from .arm import ArmConfig
    from .robots import load_robot
    jt = job.joint_trajectory
    import pinocchio as pin
    model = pin.buildModelFromXML(jt.urdf) if jt.urdf else load_robot(jt.robot).model
    lo, hi, vel = [], [], []
    for name in jt.joint_names:
        j = model.joints[model.getJointId(name)]
        lo.append(model.lowerPositionLimit[j.idx_q])
        hi.append(model.upperPositionLimit[j.idx_q])
        vel.append(model.velocityLimit[j.idx_v])
    arm = config_from_provenance(job, "arm", ArmConfig)
    return np.array(lo), np.array(hi), np.array(vel) * arm.velocity_scale, arm.acceleration_limit


def check_joints(job: Job, t: np.ndarray, q: np.ndarray, names, what: str = "joint trajectory") -> list[str]:
    lo, hi, vmax, amax = _limits(job)
    out = []
    if np.any(np.diff(t) <= 0):
        out.append(f"{what}: time is not strictly increasing")
        return out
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


def read_program(path: Path) -> tuple[np.ndarray | None, np.ndarray, list[str] | None]:
    """(times or None, positions, joint names or None) from a ROS-JSON, CSV or URScript program."""
    suffix = path.suffix.lower()
    if suffix not in (".json", ".csv", ".script"):
        raise SaypaintError(f"unsupported program type {path.suffix} for {path.name}",
                            "verify .json, .csv or .script programs")
    try:
        text = path.read_text(encoding="utf-8")     # a binary file fails here (UnicodeDecodeError)
        if suffix == ".json":
            doc = json.loads(text)
            pts = doc["points"]
            t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts])
            return t, np.array([p["positions"] for p in pts], dtype=float), list(doc["joint_names"])
        if suffix == ".csv":
            rows = list(csv.reader(io.StringIO(text)))
            head = rows[0]
            cols = [i for i, h in enumerate(head) if h.startswith("q_")]
            data = np.array([[float(r[i]) for i in [0] + cols] for r in rows[1:]])
            return data[:, 0], data[:, 1:], [head[i][2:] for i in cols]
        # .script: poses only (sleeps and popups make its timing the job's)
        qs = [[float(v) for v in m.group(1).split(",")] for m in re.finditer(r"servoj\(\[([^\]]*)\]", text)]
        return None, np.array(qs, dtype=float), None
    except (KeyError, IndexError, ValueError, TypeError, json.JSONDecodeError) as exc:
        what = f"no {exc} field" if isinstance(exc, KeyError) else str(exc)
        raise SaypaintError(f"cannot read program {path.name} as an arm's joint trajectory ({what})",
                            "verify the arm back end's files from 'saypaint export': joint_trajectory.json, "
                            "joint_trajectory.csv, program.script") from None


def check_program(job: Job, path: Path) -> list[str]:
    t, q, names = read_program(path)       # an unreadable program is the user's error, whatever the job
    jt = job.joint_trajectory
    if jt is None:
        return [f"{path.name}: the job has no joint trajectory to check it against"]
    from .programs import moving_samples
    names = names or list(jt.joint_names)
    if names != list(jt.joint_names):
        return [f"{path.name}: joints {names} differ from the job's {list(jt.joint_names)}"]
    if t is None:
        idx = moving_samples(jt.q, job.trajectory.spray, job.trajectory.paint)  # the poses a script lists
        t = jt.t[idx[:len(q)]]
    else:
        idx = np.clip(np.searchsorted(jt.t, t - 1e-7), 0, len(jt.t) - 1)
    out = check_joints(job, t, q, names, path.name)
    if len(q) != len(idx) or len(q) == 0:
        out.append(f"{path.name}: {len(q)} poses where the job has {len(idx)}")
        return out
    dev = np.abs(q - jt.q[idx]).max(axis=1)
    if np.any(dev > MATCH_RAD):
        out.append(f"{path.name}: departs from the job's joint trajectory by up to {dev.max():.4f} rad: "
                   f"{_first(dev > MATCH_RAD, t)}")
    return out


def verify(job: Job, programs: list[Path]) -> list[str]:
    problems = check_trajectory(job)
    if job.joint_trajectory is not None:
        jt = job.joint_trajectory
        problems += check_joints(job, jt.t, jt.q, jt.joint_names)
    for p in programs:
        problems += check_program(job, p)
    return problems
