"""Lossless JSON for the job.

Floats are written with Python's shortest round-trip repr, so ``loads(dumps(job))`` rebuilds every
float bit for bit; the target raster (uint8) travels as base64. The output is canonical (sorted
keys, no spaces) so equal jobs give equal bytes.
"""
from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

from .errors import SaypaintError
from .ir import (Canvas, InputRecord, Job, JointTrajectory, Paint, Palette, PassRecord, Plan,
                 Provenance, Stroke, Trajectory)


def _stroke(s: Stroke) -> dict:
    return {"kind": s.kind, "points": s.points.tolist(), "widths": s.widths.tolist(),
            "color": list(s.color), "opacity": s.opacity, "paint": s.paint}


def _palette(p: Palette) -> dict:
    return {"name": p.name, "paints": [{"name": c.name, "rgb": list(c.rgb)} for c in p.paints]}


def provenance_dict(p: Provenance, timings: bool = True) -> dict:
    """Provenance as JSON-ready data (the job file's metadata holds it too)."""
    return {
        "inputs": [{"path": i.path, "sha256": i.sha256, "kind": i.kind} for i in p.inputs],
        "seed": p.seed,
        "passes": [{"name": r.name, "config": dict(r.config), "wall_s": r.wall_s if timings else 0.0,
                    "messages": [list(m) for m in r.messages]} for r in p.passes],
        "versions": dict(p.versions),
    }


def job_to_dict(job: Job, timings: bool = True) -> dict:
    """The job as JSON-ready data; ``timings=False`` zeroes wall-clock figures (for comparisons)."""
    c = job.canvas
    out: dict[str, Any] = {
        "schema_version": job.schema_version,
        "canvas": {"width_m": c.width_m, "height_m": c.height_m, "background": list(c.background),
                   "raster_width": c.raster_width, "raster_height": c.raster_height,
                   "pose": c.pose.tolist()},
        "strokes": [_stroke(s) for s in job.strokes],
        "palette": _palette(job.palette) if job.palette else None,
        "plan": ({"order": job.plan.order.tolist(), "reverse": job.plan.reverse.tolist()}
                 if job.plan else None),
        "trajectory": None,
        "joint_trajectory": None,
        "target": None,
        "prompt": job.prompt,
        "provenance": provenance_dict(job.provenance, timings),
    }
    if job.trajectory is not None:
        t = job.trajectory
        out["trajectory"] = {"t": t.t.tolist(), "position": t.position.tolist(), "spray": t.spray.tolist(),
                             "paint": t.paint.tolist(), "rate_hz": t.rate_hz, "stroke": t.stroke.tolist(),
                             "valve_on_lead_s": t.valve_on_lead_s, "valve_off_lead_s": t.valve_off_lead_s}
    if job.joint_trajectory is not None:
        j = job.joint_trajectory
        out["joint_trajectory"] = {"robot": j.robot, "joint_names": list(j.joint_names), "t": j.t.tolist(),
                                   "q": j.q.tolist(), "qd": j.qd.tolist(), "qdd": j.qdd.tolist(),
                                   "urdf": j.urdf}
    if job.target is not None:
        out["target"] = {"shape": list(job.target.shape),
                         "base64": base64.b64encode(job.target.tobytes()).decode("ascii")}
    return out


def dumps(job: Job, timings: bool = True) -> bytes:
    return json.dumps(job_to_dict(job, timings), sort_keys=True, separators=(",", ":"),
                      allow_nan=False, ensure_ascii=False).encode("utf-8")


def _target(d: dict) -> np.ndarray:
    shape = tuple(int(v) for v in d["shape"])
    raw = base64.b64decode(d["base64"], validate=True)
    if len(raw) != int(np.prod(shape)):
        raise ValueError(f"target has {len(raw)} bytes for shape {shape}")
    return np.frombuffer(raw, dtype=np.uint8).reshape(shape)


def job_from_dict(d: dict) -> Job:
    """Rebuild (and so validate) a job; a malformed document raises a SaypaintError naming the field."""
    try:
        c = d["canvas"]
        canvas = Canvas(width_m=c["width_m"], height_m=c["height_m"], background=tuple(c["background"]),
                        raster_width=c["raster_width"], raster_height=c["raster_height"],
                        pose=np.array(c["pose"], dtype=np.float64))
        strokes = tuple(Stroke(points=np.array(s["points"], dtype=np.float64).reshape(-1, 2),
                               widths=s["widths"], color=tuple(s["color"]), kind=s["kind"],
                               opacity=s["opacity"], paint=s["paint"]) for s in d["strokes"])
        palette = None
        if d.get("palette"):
            p = d["palette"]
            palette = Palette(paints=tuple(Paint(x["name"], tuple(x["rgb"])) for x in p["paints"]),
                              name=p["name"])
        plan = Plan(order=d["plan"]["order"], reverse=d["plan"]["reverse"]) if d.get("plan") else None
        traj = None
        if d.get("trajectory"):
            t = d["trajectory"]
            traj = Trajectory(t=t["t"], position=np.array(t["position"], dtype=np.float64).reshape(-1, 3),
                              spray=t["spray"], paint=t["paint"], rate_hz=t["rate_hz"], stroke=t["stroke"],
                              valve_on_lead_s=t["valve_on_lead_s"], valve_off_lead_s=t["valve_off_lead_s"])
        jt = None
        if d.get("joint_trajectory"):
            j = d["joint_trajectory"]
            n = len(j["joint_names"])
            jt = JointTrajectory(robot=j["robot"], joint_names=tuple(j["joint_names"]), t=j["t"],
                                 q=np.array(j["q"], dtype=np.float64).reshape(-1, n),
                                 qd=np.array(j["qd"], dtype=np.float64).reshape(-1, n),
                                 qdd=np.array(j["qdd"], dtype=np.float64).reshape(-1, n), urdf=j.get("urdf", ""))
        pv = d["provenance"]
        prov = Provenance(
            inputs=tuple(InputRecord(i["path"], i["sha256"], i["kind"]) for i in pv["inputs"]),
            seed=int(pv["seed"]),
            passes=tuple(PassRecord(r["name"], dict(r["config"]), float(r["wall_s"]),
                                    tuple((str(a), str(b)) for a, b in r["messages"])) for r in pv["passes"]),
            versions=dict(pv["versions"]))
        return Job(canvas=canvas, strokes=strokes, palette=palette, plan=plan, trajectory=traj,
                   joint_trajectory=jt, target=_target(d["target"]) if d.get("target") else None,
                   prompt=d.get("prompt"), provenance=prov, schema_version=d["schema_version"])
    except SaypaintError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise SaypaintError(f"invalid job document: {type(exc).__name__}: {exc}",
                            "re-create the job with 'saypaint compile'") from None


def loads(data: bytes) -> Job:
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SaypaintError(f"job document is not valid JSON: {exc}",
                            "re-create the job with 'saypaint compile'") from None
    if not isinstance(doc, dict):
        raise SaypaintError("job document is not a JSON object", "re-create the job with 'saypaint compile'")
    return job_from_dict(doc)
