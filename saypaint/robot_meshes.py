"""``/robot/meshes``: the arm's visual meshes inside the job file, so Foxglove draws the robot with
no package paths to resolve.

Each link's URDF visual meshes become one ``foxglove.SceneEntity`` in that link's frame (the frames
``/robot/transforms`` animates, ``frame_locked`` so the mesh follows its link) with a
``ModelPrimitive`` per mesh: glTF-binary written by trimesh (Collada read through pycollada),
turned from the URDF's Z-up into glTF's Y-up, which Foxglove turns back. A mesh file that cannot be
found or read is left out and named in the entity's metadata.
"""
from __future__ import annotations

import numpy as np

from . import foxglove_messages as foxglove
from .ir import Job
from .mcapio import ROOT_FRAME, Topic

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
MESH_GREY = (0.75, 0.75, 0.78)


def glb_bytes(path: str, scale) -> bytes:
    """A mesh file as glTF-binary, scaled, Y-up."""
    import trimesh
    scene = trimesh.load(path, force="scene")
    scene.apply_transform(Z_UP_TO_Y_UP @ np.diag([*np.asarray(scale, dtype=float), 1.0]))
    return scene.export(file_type="glb")


def mesh_topics(job: Job) -> list[Topic]:
    jt = job.joint_trajectory
    if jt is None or not jt.urdf:
        return []
    import pinocchio as pin

    from saypaint.backends.robots import load_robot, robots_dir
    try:
        robot = load_robot(jt.robot) if jt.robot in ("ur3", "ur5", "ur10", "panda") else None
    except Exception:   # noqa: BLE001 — a job from a robot saypaint cannot load draws without meshes
        robot = None
    if robot is None or robot.urdf_text != jt.urdf:
        return []                                  # meshes only for the model whose URDF the job carries
    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    visual = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                   package_dirs=[str(robots_dir().parent.parent)])
    data = full.createData()
    pin.framesForwardKinematics(full, data, pin.neutral(full))
    by_link: dict[str, list] = {}
    missing: dict[str, list[str]] = {}
    cache: dict[tuple, bytes] = {}
    for g in visual.geometryObjects:
        link = full.frames[g.parentFrame].name
        # The mesh in its link's frame: constant, as the link is rigid on its joint.
        rel = data.oMf[g.parentFrame].inverse() * data.oMi[g.parentJoint] * g.placement
        key = (g.meshPath, tuple(np.round(g.meshScale, 12)))
        try:
            if key not in cache:
                cache[key] = glb_bytes(g.meshPath, g.meshScale)
        except Exception:   # noqa: BLE001 — trimesh raises many types for files it cannot read
            missing.setdefault(link, []).append(g.meshPath.rsplit("/", 1)[-1])
            continue
        pose = foxglove.fm.Pose(position=foxglove.vec3(rel.translation),
                                orientation=foxglove.quat(foxglove.rotation_to_quaternion(rel.rotation)))
        by_link.setdefault(link, []).append(foxglove.fm.ModelPrimitive(
            pose=pose, scale=foxglove.vec3((1.0, 1.0, 1.0)), color=foxglove.color(MESH_GREY),
            override_color=False, url="", media_type="model/gltf-binary", data=cache[key]))
    entities = [foxglove.entity(f"mesh:{link}", ROOT_FRAME if link == ROOT_FRAME else link, models=models,
                                metadata={"link": link, "missing": ",".join(missing.get(link, []))})
                for link, models in sorted(by_link.items())]
    return [Topic("/robot/meshes", "foxglove.SceneUpdate", [(0, foxglove.scene_update(entities))])] if entities else []
