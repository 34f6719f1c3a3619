"""Foxglove message schemas (JSON Schema) and builders for the messages saypaint logs.

The schema names and fields are Foxglove's own (``foxglove.CompressedImage``, ``foxglove.SceneUpdate``,
``foxglove.FrameTransforms``, ``foxglove.Log``, ...) so a job file opens in Foxglove with no plug-in.
Builders always fill every field, so a message validates against its schema exactly.
"""
from __future__ import annotations

import base64
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

_NUM = {"type": "number"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


def _obj(title: str, props: dict[str, Any], description: str = "") -> dict:
    return {"title": title, "description": description, "type": "object", "properties": props,
            "required": sorted(props), "additionalProperties": False}


def _arr(item: dict) -> dict:
    return {"type": "array", "items": item}


TIME = _obj("time", {"sec": {"type": "integer", "minimum": 0},
                     "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
DURATION = _obj("duration", {"sec": {"type": "integer"},
                             "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
VECTOR3 = _obj("foxglove.Vector3", {"x": _NUM, "y": _NUM, "z": _NUM})
POINT3 = _obj("foxglove.Point3", {"x": _NUM, "y": _NUM, "z": _NUM})
QUATERNION = _obj("foxglove.Quaternion", {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
POSE = _obj("foxglove.Pose", {"position": VECTOR3, "orientation": QUATERNION})
COLOR = _obj("foxglove.Color", {k: {"type": "number", "minimum": 0, "maximum": 1} for k in "rgba"})
KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": _STR, "value": _STR})
LINE = _obj("foxglove.LinePrimitive", {
    "type": {"type": "integer", "enum": [0, 1, 2], "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
    "pose": POSE, "thickness": {"type": "number", "minimum": 0}, "scale_invariant": _BOOL,
    "points": _arr(POINT3), "color": COLOR, "colors": _arr(COLOR),
    "indices": _arr({"type": "integer", "minimum": 0})})
SPHERE = _obj("foxglove.SpherePrimitive", {"pose": POSE, "size": VECTOR3, "color": COLOR})
CUBE = _obj("foxglove.CubePrimitive", {"pose": POSE, "size": VECTOR3, "color": COLOR})
_GENERIC_ARRAY = _arr({"type": "object"})
ENTITY = _obj("foxglove.SceneEntity", {
    "timestamp": TIME, "frame_id": _STR, "id": _STR, "lifetime": DURATION, "frame_locked": _BOOL,
    "metadata": _arr(KEY_VALUE), "arrows": _GENERIC_ARRAY, "cubes": _arr(CUBE), "spheres": _arr(SPHERE),
    "cylinders": _GENERIC_ARRAY, "lines": _arr(LINE), "triangles": _GENERIC_ARRAY, "texts": _GENERIC_ARRAY,
    "models": _GENERIC_ARRAY})
DELETION = _obj("foxglove.SceneEntityDeletion", {
    "timestamp": TIME, "type": {"type": "integer", "enum": [0, 1], "description": "0 MATCHING_ID, 1 ALL"},
    "id": _STR})
FRAME_TRANSFORM = _obj("foxglove.FrameTransform", {
    "timestamp": TIME, "parent_frame_id": _STR, "child_frame_id": _STR, "translation": VECTOR3,
    "rotation": QUATERNION})

SCHEMAS: dict[str, dict] = {
    "foxglove.CompressedImage": _obj("foxglove.CompressedImage", {
        "timestamp": TIME, "frame_id": _STR,
        "data": {"type": "string", "contentEncoding": "base64"}, "format": _STR},
        "A compressed image"),
    "foxglove.Log": _obj("foxglove.Log", {
        "timestamp": TIME,
        "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5],
                  "description": "0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
        "message": _STR, "name": _STR, "file": _STR, "line": {"type": "integer", "minimum": 0}},
        "A log message"),
    "foxglove.SceneUpdate": _obj("foxglove.SceneUpdate", {
        "deletions": _arr(DELETION), "entities": _arr(ENTITY)}, "An update to the entities in a 3D scene"),
    "foxglove.FrameTransforms": _obj("foxglove.FrameTransforms", {"transforms": _arr(FRAME_TRANSFORM)},
                                     "A list of transforms"),
    "foxglove.FrameTransform": FRAME_TRANSFORM,
    # ROS 2 message names, which Foxglove also understands (it has no joint-state schema of its own).
    "sensor_msgs/msg/JointState": _obj("sensor_msgs/msg/JointState", {
        "header": _obj("std_msgs/msg/Header", {"stamp": _obj("builtin_interfaces/msg/Time", {
            "sec": {"type": "integer"}, "nanosec": {"type": "integer", "minimum": 0}}), "frame_id": _STR}),
        "name": _arr(_STR), "position": _arr(_NUM), "velocity": _arr(_NUM), "effort": _arr(_NUM)}),
    "std_msgs/msg/String": _obj("std_msgs/msg/String", {"data": _STR}),
}

LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def nanoseconds(t: float) -> int:
    """Seconds on the robot's clock → integer nanoseconds, the log time of MCAP messages."""
    return int(round(t * 1e9))


def stamp(t_ns: int) -> dict:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def vec3(v: Sequence[float]) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def quat(q: Sequence[float]) -> dict:
    """(x, y, z, w) → Foxglove quaternion."""
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def color(rgb: Sequence[float], a: float = 1.0) -> dict:
    return {"r": float(rgb[0]), "g": float(rgb[1]), "b": float(rgb[2]), "a": float(a)}


IDENTITY_POSE = {"position": vec3((0, 0, 0)), "orientation": quat((0, 0, 0, 1))}


def rotations_to_quaternions(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) → unit quaternions (..., 4) as (x, y, z, w), w ≥ 0, all at once
    (a robot's animation has hundreds of thousands). Shepperd's method: from the trace where it is
    positive, else from the largest diagonal entry, so no division comes near zero."""
    m = np.asarray(r, dtype=np.float64)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    tr = np.trace(m, axis1=1, axis2=2)
    case = np.where(tr > 0, 3, np.argmax(np.diagonal(m, axis1=1, axis2=2), axis=1))
    w = case == 3
    s = 2.0 * np.sqrt(tr[w] + 1.0)
    q[w] = np.column_stack([(m[w, 2, 1] - m[w, 1, 2]) / s, (m[w, 0, 2] - m[w, 2, 0]) / s,
                            (m[w, 1, 0] - m[w, 0, 1]) / s, 0.25 * s])
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        rows = case == i
        mi = m[rows]
        s = 2.0 * np.sqrt(1.0 + mi[:, i, i] - mi[:, j, j] - mi[:, k, k])
        part = np.empty((len(mi), 4))
        part[:, i] = 0.25 * s
        part[:, j] = (mi[:, j, i] + mi[:, i, j]) / s
        part[:, k] = (mi[:, k, i] + mi[:, i, k]) / s
        part[:, 3] = (mi[:, k, j] - mi[:, j, k]) / s
        q[rows] = part
    q /= np.sqrt(np.einsum("ni,ni->n", q, q))[:, None]
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(shape + (4,))


def rotation_to_quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """One 3×3 rotation matrix → (x, y, z, w), w ≥ 0 (``rotations_to_quaternions``)."""
    return tuple(rotations_to_quaternions(r).tolist())


def compressed_image(png: bytes, frame_id: str, t_ns: int = 0) -> dict:
    return {"timestamp": stamp(t_ns), "frame_id": frame_id, "data": base64.b64encode(png).decode("ascii"),
            "format": "png"}


def log(message: str, level: str, name: str, t_ns: int = 0) -> dict:
    return {"timestamp": stamp(t_ns), "level": LOG_LEVELS.get(level, 0), "message": message, "name": name,
            "file": "", "line": 0}


def line_strip(points: np.ndarray, thickness: float, rgb: Sequence[float], alpha: float = 1.0) -> dict:
    return {"type": 0, "pose": IDENTITY_POSE, "thickness": float(thickness), "scale_invariant": False,
            "points": [vec3(p) for p in points], "color": color(rgb, alpha), "colors": [], "indices": []}


def entity(entity_id: str, frame_id: str, t_ns: int = 0, lines: Iterable[dict] = (),
           spheres: Iterable[dict] = (), cubes: Iterable[dict] = (), metadata: dict[str, str] | None = None) -> dict:
    return {"timestamp": stamp(t_ns), "frame_id": frame_id, "id": entity_id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True,
            "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
            "arrows": [], "cubes": list(cubes), "spheres": list(spheres), "cylinders": [], "lines": list(lines),
            "triangles": [], "texts": [], "models": []}


def scene_update(entities: Iterable[dict]) -> dict:
    return {"deletions": [], "entities": list(entities)}


def frame_transform(parent: str, child: str, pose: np.ndarray, t_ns: int = 0) -> dict:
    """``child``'s pose in ``parent``, from a 4×4 homogeneous matrix."""
    return transform(parent, child, pose[:3, 3], rotation_to_quaternion(pose[:3, :3]), t_ns)


def transform(parent: str, child: str, translation: Sequence[float], rotation: Sequence[float],
              t_ns: int = 0) -> dict:
    """``child``'s pose in ``parent`` from a translation and an (x, y, z, w) quaternion."""
    return {"timestamp": stamp(t_ns), "parent_frame_id": parent, "child_frame_id": child,
            "translation": vec3(translation), "rotation": quat(rotation)}


def joint_state(names, position, velocity, t_ns: int) -> dict:
    return {"header": {"stamp": {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)},
                       "frame_id": ""},
            "name": list(names), "position": [float(v) for v in position], "velocity": [float(v) for v in velocity],
            "effort": []}


def sphere(position, diameter: float, rgb, alpha: float = 1.0) -> dict:
    return {"pose": {"position": vec3(position), "orientation": quat((0, 0, 0, 1))},
            "size": vec3((diameter, diameter, diameter)), "color": color(rgb, alpha)}


def frame_transforms(transforms: Iterable[dict]) -> dict:
    return {"transforms": list(transforms)}
