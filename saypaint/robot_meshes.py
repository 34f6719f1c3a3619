"""``/robot/meshes``: the arm's visual meshes inside the job file, so Foxglove draws the robot with
no package paths to resolve.

Each link's URDF visual meshes become one ``foxglove.SceneEntity`` in that link's frame (the frames
``/robot/transforms`` animates, ``frame_locked`` so the mesh follows its link) with a
``ModelPrimitive`` per mesh at the visual's origin: glTF-binary written by trimesh (Collada read
through pycollada), turned from the URDF's Z-up into glTF's Y-up, which Foxglove turns back. Only
the robots saypaint ships, whose URDF the job carries unchanged, get meshes (their files are
read from example-robot-data, never from a path in the job). A mesh file that cannot be read is
left out and named in the entity's metadata.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from . import foxglove_messages as foxglove
from .ir import Job
from .mcapio import Topic

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
MESH_GREY = (0.75, 0.75, 0.78)


def glb_bytes(path: str, scale) -> bytes:
    """A mesh file as glTF-binary, scaled, Y-up."""
    import trimesh
    scene = trimesh.load(path, force="scene")
    scene.apply_transform(Z_UP_TO_Y_UP @ np.diag([*np.asarray(scale, dtype=float), 1.0]))
    return scene.export(file_type="glb")


def visuals(urdf_path: Path) -> list[tuple[str, str, np.ndarray, np.ndarray, tuple[float, float, float]]]:
    """(link, mesh file, origin xyz, origin rpy, scale) for each mesh visual of a shipped URDF (its
    origin is in the link's own frame)."""
    from saypaint.backends.robots import robots_dir
    share = robots_dir().parent.parent
    out = []
    for link in ET.parse(urdf_path).getroot().iter("link"):
        for visual in link.iter("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None or not mesh.get("filename", "").startswith("package://"):
                continue
            origin = visual.find("origin")
            xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
            rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
            scale = tuple(float(v) for v in mesh.get("scale", "1 1 1").split())
            out.append((link.get("name"), str(share / mesh.get("filename").removeprefix("package://")), xyz, rpy,
                        scale))
    return out


def mesh_topics(job: Job) -> list[Topic]:
    jt = job.joint_trajectory
    if jt is None or not jt.urdf:
        return []
    import pinocchio as pin

    from saypaint.backends.robots import NAMED, load_robot
    robot = load_robot(jt.robot) if jt.robot in NAMED else None
    if robot is None or robot.urdf_text != jt.urdf:
        return []                  # meshes only for a shipped robot whose URDF the job carries unchanged
    by_link: dict[str, list] = {}
    missing: dict[str, list[str]] = {}
    cache: dict[tuple, bytes] = {}
    for link, path, xyz, rpy, scale in visuals(robot.urdf_path):
        try:
            if (path, scale) not in cache:
                cache[(path, scale)] = glb_bytes(path, scale)
        except Exception:   # noqa: BLE001 — trimesh raises many types for files it cannot read
            missing.setdefault(link, []).append(Path(path).name)
            continue
        rotation = foxglove.rotation_to_quaternion(pin.rpy.rpyToMatrix(*rpy))
        by_link.setdefault(link, []).append(foxglove.glb_model(cache[(path, scale)], xyz, rotation, MESH_GREY))
    entities = [foxglove.entity(f"mesh:{link}", link, models=models,
                                metadata={"link": link, "missing": ",".join(missing.get(link, []))})
                for link, models in sorted(by_link.items())]
    return [Topic("/robot/meshes", "foxglove.SceneUpdate", [(0, foxglove.scene_update(entities))])] if entities else []
