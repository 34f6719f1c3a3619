"""Builders for the Foxglove messages saypaint logs, as the ``foxglove-sdk``'s typed messages.

The SDK's classes carry Foxglove's own schemas (``foxglove.CompressedImage``, ``foxglove.SceneUpdate``,
``foxglove.FrameTransforms``, ``foxglove.JointStates``, ``foxglove.Log``, ...) and encode to protobuf,
so a job file opens in Foxglove with no plug-in. ``std_msgs/msg/String`` (the URDF on
``/robot_description``, which Foxglove's URDF layer reads) has no SDK class and stays JSON with the
JSON schema below.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from foxglove import messages as fm

JSON_SCHEMAS: dict[str, dict] = {
    "std_msgs/msg/String": {"title": "std_msgs/msg/String", "description": "", "type": "object",
                            "properties": {"data": {"type": "string"}}, "required": ["data"],
                            "additionalProperties": False},
}
"""The schemas saypaint writes as JSON Schema: those the SDK has no class for."""

LOG_LEVELS = {"debug": fm.LogLevel.Debug, "info": fm.LogLevel.Info, "warning": fm.LogLevel.Warning,
              "error": fm.LogLevel.Error, "fatal": fm.LogLevel.Fatal}


def message_class(schema: str):
    """The SDK's class for a ``foxglove.*`` schema name, or None for a JSON one."""
    if not schema.startswith("foxglove."):
        return None
    return getattr(fm, schema.removeprefix("foxglove."))


def nanoseconds(t: float) -> int:
    """Seconds on the robot's clock → integer nanoseconds, the log time of MCAP messages."""
    return int(round(t * 1e9))


def stamp(t_ns: int) -> fm.Timestamp:
    return fm.Timestamp(int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000))


def vec3(v: Sequence[float]) -> fm.Vector3:
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def point3(v: Sequence[float]) -> fm.Point3:
    return fm.Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quat(q: Sequence[float]) -> fm.Quaternion:
    """(x, y, z, w) → Foxglove quaternion."""
    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def color(rgb: Sequence[float], a: float = 1.0) -> fm.Color:
    return fm.Color(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def identity_pose() -> fm.Pose:
    return fm.Pose(position=vec3((0, 0, 0)), orientation=quat((0, 0, 0, 1)))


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


def compressed_image(png: bytes, frame_id: str, t_ns: int = 0) -> fm.CompressedImage:
    return fm.CompressedImage(timestamp=stamp(t_ns), frame_id=frame_id, data=png, format="png")


def log(message: str, level: str, name: str, t_ns: int = 0) -> fm.Log:
    return fm.Log(timestamp=stamp(t_ns), level=LOG_LEVELS.get(level, fm.LogLevel.Unknown), message=message,
                  name=name, file="", line=0)


def line_strip(points: np.ndarray, thickness: float, rgb: Sequence[float], alpha: float = 1.0,
               colors: Sequence[fm.Color] = ()) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, pose=identity_pose(), thickness=float(thickness),
                            scale_invariant=False, points=[point3(p) for p in np.asarray(points).tolist()],
                            color=color(rgb, alpha), colors=list(colors), indices=[])


def entity(entity_id: str, frame_id: str, t_ns: int = 0, lines: Iterable = (), spheres: Iterable = (),
           cubes: Iterable = (), models: Iterable = (), metadata: dict[str, str] | None = None) -> fm.SceneEntity:
    return fm.SceneEntity(timestamp=stamp(t_ns), frame_id=frame_id, id=entity_id, lifetime=fm.Duration(0, 0),
                          frame_locked=True,
                          metadata=[fm.KeyValuePair(key=k, value=v) for k, v in (metadata or {}).items()],
                          cubes=list(cubes), spheres=list(spheres), lines=list(lines), models=list(models))


def glb_model(glb: bytes, translation: Sequence[float], rotation: Sequence[float],
              rgb: Sequence[float]) -> fm.ModelPrimitive:
    """A glTF-binary model at a pose in its entity's frame (its own materials, ``rgb`` where it has none)."""
    return fm.ModelPrimitive(pose=fm.Pose(position=vec3(translation), orientation=quat(rotation)),
                             scale=vec3((1.0, 1.0, 1.0)), color=color(rgb), override_color=False, url="",
                             media_type="model/gltf-binary", data=glb)


def scene_update(entities: Iterable[fm.SceneEntity]) -> fm.SceneUpdate:
    return fm.SceneUpdate(deletions=[], entities=list(entities))


def frame_transform(parent: str, child: str, pose: np.ndarray, t_ns: int = 0) -> fm.FrameTransform:
    """``child``'s pose in ``parent``, from a 4×4 homogeneous matrix."""
    return transform(parent, child, pose[:3, 3], rotation_to_quaternion(pose[:3, :3]), t_ns)


def transform(parent: str, child: str, translation: Sequence[float], rotation: Sequence[float],
              t_ns: int = 0) -> fm.FrameTransform:
    """``child``'s pose in ``parent`` from a translation and an (x, y, z, w) quaternion."""
    return fm.FrameTransform(timestamp=stamp(t_ns), parent_frame_id=parent, child_frame_id=child,
                             translation=vec3(translation), rotation=quat(rotation))


def joint_states(names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                 t_ns: int) -> fm.JointStates:
    return fm.JointStates(timestamp=stamp(t_ns), joints=[
        fm.JointState(name=n, position=float(p), velocity=float(v)) for n, p, v in zip(names, position, velocity)])


def sphere(position, diameter: float, rgb, alpha: float = 1.0) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=fm.Pose(position=vec3(position), orientation=quat((0, 0, 0, 1))),
                              size=vec3((diameter, diameter, diameter)), color=color(rgb, alpha))


def frame_transforms(transforms: Iterable[fm.FrameTransform]) -> fm.FrameTransforms:
    return fm.FrameTransforms(transforms=list(transforms))
