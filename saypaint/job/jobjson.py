"""Lossless JSON for the job.

Floats are written with Python's shortest round-trip repr, so ``loads(dumps(job))`` rebuilds every
float bit for bit; the target raster (uint8) travels as base64. The output is canonical (sorted
keys, no spaces) so equal jobs give equal bytes.
"""
from __future__ import annotations

import base64
import dataclasses
import json
import math
import zlib
from typing import Any

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import (
    SCHEMA_VERSION,
    Canvas,
    InputRecord,
    Job,
    JointTrajectory,
    LinkMesh,
    Machine,
    Motion,
    Paint,
    Palette,
    PassRecord,
    Plan,
    Provenance,
    Stations,
    Stroke,
    Trajectory,
)


def _stroke(s: Stroke) -> dict:
    return {"kind": s.kind, "points": s.points.tolist(), "widths": s.widths.tolist(),
            "color": list(s.color), "opacity": s.opacity, "paint": s.paint}


def _palette(p: Palette) -> dict:
    return {"name": p.name, "paints": [{"name": c.name, "rgb": list(c.rgb)} for c in p.paints]}


def _motion(m: Motion) -> dict:
    return {f.name: list(getattr(m, f.name)) if isinstance(getattr(m, f.name), tuple) else getattr(m, f.name)
            for f in dataclasses.fields(Motion)}


def _machine(m: Machine) -> dict:
    return {f.name: list(getattr(m, f.name)) if isinstance(getattr(m, f.name), tuple) else getattr(m, f.name)
            for f in dataclasses.fields(Machine)}


def _plan(p: Plan) -> dict:
    out = {"order": p.order.tolist(), "reverse": p.reverse.tolist(),
           "precedence": None if p.precedence is None else p.precedence.tolist()}
    if p.visit is not None:
        out["visit"], out["visits"] = p.visit.tolist(), p.visits.tolist()
    if p.slot is not None:
        out["slot"] = p.slot.tolist()
    if p.profile is not None:
        out["profile"], out["overlap_tolerance"] = p.profile, p.overlap_tolerance
    return out


def _stations(s: Stations) -> dict:
    return {"offsets": s.offsets.tolist(), "window_m": list(s.window_m), "layout": s.layout,
            "speed_m_s": s.speed_m_s, "settle_s": s.settle_s, "margin_m": s.margin_m}


def provenance_dict(p: Provenance, timings: bool = True) -> dict:
    """Provenance as JSON-ready data (the job file's metadata holds it too)."""
    return {
        "inputs": [{"path": i.path, "sha256": i.sha256, "kind": i.kind,
                    **({"left_out": dict(i.left_out)} if i.left_out else {})} for i in p.inputs],
        "seed": p.seed,
        "passes": [{"name": r.name, "config": dict(r.config), "wall_s": r.wall_s if timings else 0.0,
                    "messages": [list(m) for m in r.messages]} for r in p.passes],
        "versions": dict(p.versions),
    }


PACKED_DTYPES = {"<f8": np.float64, "<i8": np.int64, "|b1": np.bool_}
"""The dtypes a per-sample array may be packed as."""


def _packed(a: np.ndarray, sink: list[np.ndarray] | None = None) -> dict:
    """A per-sample array as its little-endian bytes in base64: exact, and a fraction of the text
    and memory of a list of numbers (a wall-sized job has millions of samples). With ``sink`` the
    bytes stay out of the document: the array is appended there and the document holds its index
    and CRC-32 (the job file stores them as raw bytes beside the document)."""
    a = np.ascontiguousarray(a, dtype=np.dtype(a.dtype).newbyteorder("<"))
    if sink is None:
        return {"dtype": a.dtype.str, "shape": list(a.shape), "base64": base64.b64encode(a.tobytes()).decode("ascii")}
    sink.append(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "array": len(sink) - 1,
            "crc32": zlib.crc32(memoryview(a).cast("B"))}


def _array(value):
    """A list of numbers as written by ``job_to_dict``, or an array written by ``_packed``."""
    if not isinstance(value, dict):
        return value
    if "array" in value:
        raise ValueError("an array kept beside the document, read without it")
    dtype = PACKED_DTYPES.get(value.get("dtype"))
    shape = value.get("shape")
    if dtype is None or not isinstance(shape, list) or not all(isinstance(v, int) and v >= 0 for v in shape):
        raise ValueError(f"packed array with dtype {value.get('dtype')!r} and shape {shape!r}")
    raw = base64.b64decode(value["base64"], validate=True)
    if len(raw) != int(np.prod(shape)) * np.dtype(dtype).itemsize:
        raise ValueError(f"packed array has {len(raw)} bytes for shape {shape}")
    return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape).astype(dtype)


def job_to_dict(job: Job, timings: bool = True, packed: bool = False,
                sink: list[np.ndarray] | None = None) -> dict:
    """The job as JSON-ready data; ``timings=False`` zeroes wall-clock figures (for comparisons);
    ``packed``: the per-sample arrays (trajectory, joint trajectory) as base64 bytes instead of
    lists, or with ``sink`` appended there and referred to by index."""
    arr = (lambda a: _packed(a, sink)) if packed else (lambda a: a.tolist())
    c = job.canvas
    out: dict[str, Any] = {
        "schema_version": job.schema_version,
        "canvas": {"width_m": c.width_m, "height_m": c.height_m, "background": list(c.background),
                   "raster_width": c.raster_width, "raster_height": c.raster_height,
                   "pose": c.pose.tolist()},
        "strokes": [_stroke(s) for s in job.strokes],
        "palette": _palette(job.palette) if job.palette else None,
        "motion": _motion(job.motion) if job.motion else None,
        "plan": _plan(job.plan) if job.plan else None,
        "stations": _stations(job.stations) if job.stations else None,
        "machine": _machine(job.machine) if job.machine else None,
        "trajectory": None,
        "joint_trajectory": None,
        "target": None,
        "prompt": job.prompt,
        "provenance": provenance_dict(job.provenance, timings),
    }
    if job.trajectory is not None:
        t = job.trajectory
        out["trajectory"] = {"t": arr(t.t), "position": arr(t.position), "spray": arr(t.spray),
                             "paint": arr(t.paint), "rate_hz": t.rate_hz, "stroke": arr(t.stroke),
                             "valve_on_lead_s": t.valve_on_lead_s, "valve_off_lead_s": t.valve_off_lead_s,
                             "path_grid_m": t.path_grid_m, "cusp_turns": t.cusp_turns,
                             "bend_tolerance": t.bend_tolerance}
        if t.base_offset is not None:
            out["trajectory"]["base_offset"] = arr(t.base_offset)
        if t.slot is not None:
            out["trajectory"]["slot"] = arr(t.slot)
        if t.can is not None:
            out["trajectory"]["can"] = arr(t.can)
    if job.joint_trajectory is not None:
        j = job.joint_trajectory
        out["joint_trajectory"] = {"robot": j.robot, "joint_names": list(j.joint_names), "t": arr(j.t),
                                   "q": arr(j.q), "qd": arr(j.qd), "qdd": arr(j.qdd),
                                   "urdf": j.urdf}
        if j.meshes:
            out["joint_trajectory"]["meshes"] = [
                {"link": m.link, "xyz": list(m.xyz), "rpy": list(m.rpy),
                 "glb_base64": base64.b64encode(m.glb).decode("ascii")} for m in j.meshes]
    if job.target is not None:
        out["target"] = {"shape": list(job.target.shape),
                         "base64": base64.b64encode(job.target.tobytes()).decode("ascii")}
    return out


def dumps(job: Job, timings: bool = True) -> bytes:
    return json.dumps(job_to_dict(job, timings, packed=True), sort_keys=True, separators=(",", ":"),
                      allow_nan=False, ensure_ascii=False).encode("utf-8")


def dumps_split(job: Job) -> tuple[bytes, list[np.ndarray]]:
    """The job document with its per-sample arrays kept out of it, and those arrays (little-endian,
    contiguous) in the order the document's ``"array"`` indices name them."""
    sink: list[np.ndarray] = []
    doc = json.dumps(job_to_dict(job, True, packed=True, sink=sink), sort_keys=True, separators=(",", ":"),
                     allow_nan=False, ensure_ascii=False).encode("utf-8")
    return doc, sink


ARRAY_SECTIONS = ("trajectory", "joint_trajectory")
"""The document's sections whose values may be arrays kept beside it."""


def _placed(doc: dict, arrays: list[bytes]) -> dict:
    """The document with every array reference in its array sections replaced by the array, its
    length and CRC-32 checked."""
    out = dict(doc)
    for name in ARRAY_SECTIONS:
        section = doc.get(name)
        if isinstance(section, dict):
            out[name] = {k: _from_raw(v, arrays) if isinstance(v, dict) and "array" in v else v
                         for k, v in section.items()}
    return out


def _from_raw(value: dict, arrays: list[bytes]) -> np.ndarray:
    dtype, shape, index = PACKED_DTYPES.get(value.get("dtype")), value.get("shape"), value.get("array")
    if dtype is None or not isinstance(shape, list) or not all(isinstance(v, int) and v >= 0 for v in shape) \
            or not isinstance(index, int) or not 0 <= index < len(arrays):
        raise ValueError(f"array reference {index!r} with dtype {value.get('dtype')!r} and shape {shape!r}")
    raw = arrays[index]
    if len(raw) != int(np.prod(shape)) * np.dtype(dtype).itemsize:
        raise ValueError(f"array {index} has {len(raw)} bytes for shape {shape}")
    if zlib.crc32(raw) != value.get("crc32"):
        raise ValueError(f"array {index} fails its CRC-32")
    return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape).astype(dtype, copy=False)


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
        plan = None
        if d.get("plan"):
            p = d["plan"]
            edges = p.get("precedence")
            plan = Plan(order=p["order"], reverse=p["reverse"],
                        precedence=None if edges is None else np.array(edges, dtype=np.int64).reshape(-1, 2),
                        visit=p.get("visit"), visits=p.get("visits"), profile=p.get("profile"),
                        overlap_tolerance=p.get("overlap_tolerance"), slot=p.get("slot"))
        stations = None
        if d.get("stations"):
            s = d["stations"]
            stations = Stations(offsets=np.array(s["offsets"], dtype=np.float64).reshape(-1, 2),
                                window_m=tuple(s["window_m"]), layout=s["layout"], speed_m_s=s["speed_m_s"],
                                settle_s=s["settle_s"], margin_m=s["margin_m"])
        motion = Motion(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in {**LEGACY_MOTION, **d["motion"]}.items()}) if d.get("motion") else None
        machine = Machine(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in {**LEGACY_MACHINE, **d["machine"]}.items()}) \
            if d.get("machine") else None
        traj = None
        if d.get("trajectory"):
            t = d["trajectory"]
            traj = Trajectory(t=_array(t["t"]),
                              position=np.asarray(_array(t["position"]), dtype=np.float64).reshape(-1, 3),
                              spray=_array(t["spray"]), paint=_array(t["paint"]), rate_hz=t["rate_hz"],
                              stroke=_array(t["stroke"]),
                              valve_on_lead_s=t["valve_on_lead_s"], valve_off_lead_s=t["valve_off_lead_s"],
                              path_grid_m=t["path_grid_m"], cusp_turns=t.get("cusp_turns", False),
                              bend_tolerance=t.get("bend_tolerance", 0.0),
                              base_offset=None if t.get("base_offset") is None else
                              np.asarray(_array(t["base_offset"]), dtype=np.float64).reshape(-1, 2),
                              slot=None if t.get("slot") is None else _array(t["slot"]),
                              can=None if t.get("can") is None else _array(t["can"]))
        jt = None
        if d.get("joint_trajectory"):
            j = d["joint_trajectory"]
            n = len(j["joint_names"])
            jt = JointTrajectory(robot=j["robot"], joint_names=tuple(j["joint_names"]), t=_array(j["t"]),
                                 q=np.asarray(_array(j["q"]), dtype=np.float64).reshape(-1, n),
                                 qd=np.asarray(_array(j["qd"]), dtype=np.float64).reshape(-1, n),
                                 qdd=np.asarray(_array(j["qdd"]), dtype=np.float64).reshape(-1, n),
                                 urdf=j.get("urdf", ""),
                                 meshes=tuple(LinkMesh(str(m["link"]), base64.b64decode(m["glb_base64"], validate=True),
                                                       tuple(m["xyz"]), tuple(m["rpy"]))
                                              for m in j.get("meshes", ())))
        pv = d["provenance"]
        prov = Provenance(
            inputs=tuple(InputRecord(i["path"], i["sha256"], i["kind"],
                                     {str(k): int(v) for k, v in i.get("left_out", {}).items()})
                         for i in pv["inputs"]),
            seed=int(pv["seed"]),
            passes=tuple(PassRecord(r["name"], dict(r["config"]), float(r["wall_s"]),
                                    tuple((str(a), str(b)) for a, b in r["messages"])) for r in pv["passes"]),
            versions=dict(pv["versions"]))
        return Job(canvas=canvas, strokes=strokes, palette=palette, motion=motion, plan=plan, trajectory=traj,
                   joint_trajectory=jt, target=_target(d["target"]) if d.get("target") else None,
                   prompt=d.get("prompt"), provenance=prov, schema_version=d["schema_version"], stations=stations,
                   machine=machine)
    except SaypaintError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise SaypaintError(f"invalid job document: {type(exc).__name__}: {exc}",
                            "re-create the job with 'saypaint compile'") from None


LEGACY_MOTION = {"hiding": 0.95, "max_film_m": 75e-6, "travel_acceleration_share": 1.0, "slots": 1,
                 "slot_switch_s": 0.5}
"""What a motion model written before these fields existed had: the paint's hiding, its sag limit,
travel at the full acceleration bounds, and a tool holding one can."""

LEGACY_MACHINE = {"slot_output": 1, "progress_register": 24, "can_capacity_m3": 400e-6}
"""What a machine written before these fields existed had: a tool's first slot on output 1, and
its progress reported in register 24 (its programs, written again, report it there)."""

# The motion options of saypaint 0.1's ``time`` and ``order`` passes (job schema 1), in their units.
_V1_MOTION = {"spray_angle_deg": 30.0, "min_standoff_m": 0.01, "max_standoff_m": 0.30, "flow_ml_s": 0.5,
              "film_um": 40.0, "max_velocity": (0.6, 0.6, 0.4), "max_acceleration": (3.0, 3.0, 3.0),
              "retract_m": 0.01, "can_change_s": 15.0}


def migrate_v1(doc: dict) -> dict:
    """A schema-1 job document as schema 2: the motion model, which schema 1 kept only in the
    options of the ``time`` (else ``order``) pass that ran, becomes the job's ``motion`` facet, and
    the trajectory records the path grid it was timed on."""
    doc = dict(doc)
    records = [r for r in doc.get("provenance", {}).get("passes", []) if isinstance(r, dict)]
    source = next((r for name in ("time", "order") for r in reversed(records) if r.get("name") == name), None)
    if source is not None:
        opts = {**_V1_MOTION, **{k: v for k, v in dict(source.get("config", {})).items() if k in _V1_MOTION}}
        doc["motion"] = {"spray_angle_rad": math.radians(opts["spray_angle_deg"]),
                         "min_standoff_m": opts["min_standoff_m"], "max_standoff_m": opts["max_standoff_m"],
                         "flow_m3_s": opts["flow_ml_s"] * 1e-6, "film_m": opts["film_um"] * 1e-6,
                         "max_velocity": list(opts["max_velocity"]), "max_acceleration": list(opts["max_acceleration"]),
                         "retract_m": opts["retract_m"], "can_change_s": opts["can_change_s"]}
    timing = next((r for r in reversed(records) if r.get("name") == "time"), None)
    if isinstance(doc.get("trajectory"), dict):
        grid = dict(timing.get("config", {})).get("grid_m", 0.004) if timing is not None else 0.004
        doc["trajectory"] = {**doc["trajectory"], "path_grid_m": grid}
    doc["schema_version"] = SCHEMA_VERSION
    return doc


_PRE_MACHINE = {"robot": "ur5", "tool_frame": "", "keep_joints": [], "nozzle_offset_m": None, "velocity_scale": 1.0,
                "acceleration_limit": 15.0, "spray_output": 0, "slot_output": 1}
"""The arm back end's options that became the machine facet, with their values then."""


def migrate_machine(doc: dict) -> dict:
    """A timed job document from before the machine facet: the robot its arm back end ran with (the
    last ``arm`` step's options) and, where the gcode back end ran, its controller become the
    job's machine, once, with the axis limits the job was timed to, so exporting it again paints
    with the same robot."""
    records = [r for r in doc.get("provenance", {}).get("passes", []) if isinstance(r, dict)]
    arm = next((r for r in reversed(records) if r.get("name") == "arm"), None)
    gcode = next((r for r in reversed(records) if r.get("name") == "gcode"), None)
    motion = doc.get("motion")
    if (arm is None and gcode is None) or not isinstance(motion, dict):
        return doc
    opts = dict(arm.get("config", {})) if arm is not None else {}
    machine = {k: opts.get(k, v) for k, v in _PRE_MACHINE.items()}
    gopts = dict(gcode.get("config", {})) if gcode is not None else {}
    dialect = gopts.get("dialect", "generic") if gcode is not None else "ur"
    machine.update(controller=dialect, axis_velocity=motion.get("max_velocity"),
                   axis_acceleration=motion.get("max_acceleration"),
                   planner_lines_s=gopts.get("planner_lines_s") if gcode is not None else None)
    return {**doc, "machine": machine}


def loads(data: bytes, arrays: list[bytes] | None = None) -> Job:
    """The job in document ``data``; ``arrays``: the raw bytes of the arrays it keeps beside it."""
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SaypaintError(f"job document is not valid JSON: {exc}",
                            "re-create the job with 'saypaint compile'") from None
    except RecursionError:
        raise SaypaintError("job document is nested too deeply to be a job",
                            "re-create the job with 'saypaint compile'") from None
    if not isinstance(doc, dict):
        raise SaypaintError("job document is not a JSON object", "re-create the job with 'saypaint compile'")
    if doc.get("schema_version") == 1:
        doc = migrate_v1(doc)
    if "machine" not in doc:
        doc = migrate_machine(doc)
    if arrays is not None:
        try:
            doc = _placed(doc, arrays)
        except ValueError as exc:
            raise SaypaintError(f"invalid job: {exc}", "rebuild the job with 'saypaint compile'") from None
    return job_from_dict(doc)
