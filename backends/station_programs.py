"""One program per station visit, and a manifest, for an arm that paints from stations.

Between visits the base moves while the arm holds still with the valve shut (the time pass's base
move), so each visit is a program of its own: the samples from the end of one base move to the
start of the next, its clock starting at zero. A URScript visit opens with a blocking popup naming
the station and where the base goes, so the operator (or the mobile base's controller) moves it
before the arm starts. ``stations.json`` lists the stations, and the visits in order with their
programs, times and the base move after each.
"""
from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np

from saypaint.backends.programs import fmt
from saypaint.job.ir import Job, JointTrajectory, Trajectory

PROGRAM_NAME = re.compile(r"visit-(\d{2,})-station-(\d{2,})\.(script|json|csv)$")


def visit_spans(traj: Trajectory) -> list[tuple[int, int]]:
    """(first, last) sample of each visit: the runs where the base stands still at one offset for
    more than one sample (the samples of a base move lie between them)."""
    if traj.base_offset is None:
        return [(0, len(traj.t) - 1)]
    same = np.all(traj.base_offset[1:] == traj.base_offset[:-1], axis=1)
    edges = np.flatnonzero(np.diff(np.r_[False, same, False].astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def sliced(job: Job, first: int, last: int) -> Job:
    """The job's trajectory and joint trajectory from sample ``first`` to ``last``, times from zero."""
    tr, jt = job.trajectory, job.joint_trajectory
    cut = slice(first, last + 1)
    t0 = tr.t[first]
    traj = replace(tr, t=tr.t[cut] - t0, position=tr.position[cut], spray=tr.spray[cut], paint=tr.paint[cut],
                   stroke=tr.stroke[cut], base_offset=None if tr.base_offset is None else tr.base_offset[cut],
                   slot=None if tr.slot is None else tr.slot[cut], can=None if tr.can is None else tr.can[cut])
    joints = None if jt is None else JointTrajectory(robot=jt.robot, joint_names=jt.joint_names, t=jt.t[cut] - t0,
                                                     q=jt.q[cut], qd=jt.qd[cut], qdd=jt.qdd[cut], urdf=jt.urdf,
                                                     meshes=jt.meshes)
    return job.replace(trajectory=traj, joint_trajectory=joints)


def program_stem(visit: int, station: int) -> str:
    return f"visit-{visit + 1:02d}-station-{station + 1:02d}"


def station_popup(job: Job, visit: int) -> str:
    station = int(job.plan.visits[visit])
    x, y = job.stations.offsets[station]
    return (f"Station {station + 1}, visit {visit + 1} of {len(job.plan.visits)}: move the base to x={fmt(x)} m, "
            f"y={fmt(y)} m along the canvas, then continue")


def visit_job(job: Job, stem: str) -> tuple[Job, str, int] | None:
    """The part of ``job`` a visit program named like ``stem`` covers, its opening popup and the
    job's sample it starts at; None when the name is not a visit program's or names a visit the job
    does not have."""
    m = PROGRAM_NAME.match(stem)
    if m is None or job.stations is None or job.plan is None or job.plan.visits is None:
        return None
    visit, station = int(m.group(1)) - 1, int(m.group(2)) - 1
    spans = visit_spans(job.trajectory)
    if not 0 <= visit < len(spans) or visit >= len(job.plan.visits) or int(job.plan.visits[visit]) != station:
        return None
    return sliced(job, *spans[visit]), station_popup(job, visit), int(spans[visit][0])


def manifest(job: Job, files: dict[str, str]) -> bytes:
    """``stations.json``: the stations, and each visit's station, program files, times and move after."""
    st, tr = job.stations, job.trajectory
    spans = visit_spans(tr)
    visits = []
    for v, (a, b) in enumerate(spans):
        after = float(tr.t[spans[v + 1][0]] - tr.t[b]) if v + 1 < len(spans) else 0.0
        visits.append({"visit": v + 1, "station": int(job.plan.visits[v]) + 1, "programs": files[v],
                       "start_s": float(tr.t[a]), "end_s": float(tr.t[b]), "base_move_after_s": after})
    doc = {"layout": st.layout, "window_m": list(st.window_m), "canvas_pose_at_offset_zero": job.canvas.pose.tolist(),
           "stations": [{"station": k + 1, "offset_m": [float(x), float(y)]} for k, (x, y) in enumerate(st.offsets)],
           "visits": visits}
    return (json.dumps(doc, indent=1) + "\n").encode()
