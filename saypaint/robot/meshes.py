"""``/robot/meshes``: the arm's visual meshes inside the job file, so Foxglove draws the robot with
no package paths to resolve.

Each link's URDF visual meshes become one ``foxglove.SceneEntity`` in that link's frame (the frames
``/robot/transforms`` animates, ``frame_locked`` so the mesh follows its link) with a
``ModelPrimitive`` per mesh at the visual's origin: glTF-binary written by trimesh (Collada read
through pycollada), turned from the URDF's Z-up into glTF's Y-up, which Foxglove turns back.

A robot saypaint ships, whose URDF the job carries unchanged, is drawn from example-robot-data's
files when the job file is written. A user's URDF has its meshes converted by the arm back end
(``link_meshes``) and carried in the job itself, so its file needs no mesh files beside it; they
are looked up only where such a URDF's meshes live (``mesh_path``), never from a path in a job
file. A mesh file that cannot be found or read is left out and named: in the entity's metadata
for a shipped robot, in the arm's log for a user's URDF.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from saypaint.job import foxglove_messages as foxglove
from saypaint.job.ir import Job
from saypaint.job.mcapio import Topic

MESH_SUFFIXES = (".dae", ".stl", ".obj", ".ply", ".glb", ".gltf", ".off")
PACKAGE_SEARCH = 4
"""How many folders above a user URDF package://NAME/ may find the package folder NAME (a ROS
package: NAME/urdf/robot.urdf beside NAME/meshes/)."""
MAX_MESH_BYTES = 16_000_000
"""A user URDF whose converted meshes would add more than this to the job carries none."""
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
MESH_GREY = (0.75, 0.75, 0.78)


def glb_bytes(path: str, scale) -> bytes:
    """A mesh file as glTF-binary, scaled, Y-up."""
    import trimesh
    scene = trimesh.load(path, force="scene")
    scene.apply_transform(Z_UP_TO_Y_UP @ np.diag([*np.asarray(scale, dtype=float), 1.0]))
    return scene.export(file_type="glb")


def mesh_path(filename: str, urdf_path: Path) -> Path | None:
    """Where a user URDF's mesh reference points, if that is a mesh file where its meshes may live:
    package://NAME/… inside the folder NAME that holds the URDF (up to PACKAGE_SEARCH levels up)
    or inside example-robot-data; a relative or file:// path inside the URDF's folder or the one
    above it. Anything else, a climb out or an absolute path elsewhere included, is None."""
    from saypaint.robot.robots import robots_dir
    share = robots_dir().parent.parent.resolve()
    base = urdf_path.resolve().parent
    if filename.startswith("package://"):
        package, _, rest = filename.removeprefix("package://").partition("/")
        roots = [r for r in [base, *list(base.parents)[:PACKAGE_SEARCH]] if r.name == package] + [share / package]
        candidates = [(r / rest, r) for r in roots]
    else:
        path = Path(filename.removeprefix("file://"))
        candidates = [(base / path, root) for root in (base, base.parent)]
    for path, root in candidates:
        resolved = path.resolve()
        if resolved.is_relative_to(root) and resolved.suffix.lower() in MESH_SUFFIXES and resolved.is_file():
            return resolved
    return None


def visuals(urdf_path: Path, shipped: bool = True) -> list[tuple[str, str | None, np.ndarray, np.ndarray, tuple]]:
    """(link, mesh file or None where it cannot be used, origin xyz, origin rpy, scale) for each
    mesh visual of a URDF (its origin is in the link's own frame). A shipped URDF's package://
    meshes are example-robot-data's; a user's are looked up by ``mesh_path``."""
    from saypaint.robot.robots import robots_dir
    share = robots_dir().parent.parent
    out = []
    for link in ET.parse(urdf_path).getroot().iter("link"):
        for visual in link.iter("visual"):
            mesh = visual.find("geometry/mesh")
            name = mesh.get("filename", "") if mesh is not None else ""
            if not name or (shipped and not name.startswith("package://")):
                continue
            if shipped:
                path: str | None = str(share / name.removeprefix("package://"))
            else:
                found = mesh_path(name, urdf_path)
                path = str(found) if found else None
            origin = visual.find("origin")
            xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
            rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
            scale = tuple(float(v) for v in mesh.get("scale", "1 1 1").split())
            out.append((link.get("name"), path, xyz, rpy, scale))
    return out


def link_meshes(urdf_path: Path) -> tuple[tuple, list[str]]:
    """A user URDF's visual meshes as ``LinkMesh``es for the job, and the references left out
    (not found where its meshes may live, unreadable, or over MAX_MESH_BYTES in all)."""
    from saypaint.job.ir import LinkMesh
    meshes, left_out, cache, total = [], [], {}, 0
    for link, path, xyz, rpy, scale in visuals(urdf_path, shipped=False):
        try:
            if path is None:
                raise FileNotFoundError
            if (path, scale) not in cache:
                cache[(path, scale)] = glb_bytes(path, scale)
        except Exception:   # noqa: BLE001 — trimesh raises many types for files it cannot read
            left_out.append(f"{link}: {Path(path).name if path else 'a mesh outside the robot folder'}")
            continue
        total += len(cache[(path, scale)])
        meshes.append(LinkMesh(link, cache[(path, scale)], tuple(xyz), tuple(rpy)))
    if total > MAX_MESH_BYTES:
        return (), [f"all meshes: {total / 1e6:.0f} MB, over {MAX_MESH_BYTES / 1e6:.0f} MB"]
    return tuple(meshes), left_out


def mesh_topics(job: Job) -> list[Topic]:
    jt = job.joint_trajectory
    if jt is None or not jt.urdf:
        return []
    import pinocchio as pin
    by_link: dict[str, list] = {}
    missing: dict[str, list[str]] = {}
    if jt.meshes:
        for m in jt.meshes:
            rotation = foxglove.rotation_to_quaternion(pin.rpy.rpyToMatrix(*m.rpy))
            by_link.setdefault(m.link, []).append(foxglove.glb_model(m.glb, m.xyz, rotation, MESH_GREY))
        return _topic(by_link, missing)
    from saypaint.robot.robots import NAMED, load_robot
    robot = load_robot(jt.robot) if jt.robot in NAMED else None
    if robot is None or robot.urdf_text != jt.urdf:
        return []                  # a changed or user URDF is drawn only from the meshes the job carries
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
    return _topic(by_link, missing)


def _topic(by_link: dict[str, list], missing: dict[str, list[str]]) -> list[Topic]:
    entities = [foxglove.entity(f"mesh:{link}", link, models=models,
                                metadata={"link": link, "missing": ",".join(missing.get(link, []))})
                for link, models in sorted(by_link.items())]
    return [Topic("/robot/meshes", "foxglove.SceneUpdate", [(0, foxglove.scene_update(entities))])] if entities else []
