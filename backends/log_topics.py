"""Job-file channels for the back ends: the robot animating in Foxglove, the nozzle, the simulation.

* ``/robot/transforms`` — ``foxglove.FrameTransforms``: every URDF link's pose from ``base``, from
  Pinocchio forward kinematics of the joint trajectory, on the robot's execution clock (at most
  25 Hz, fewer for long jobs), so the URDF (attachment ``robot.urdf`` and ``/robot_description``)
  animates in Foxglove's 3-D panel.
* ``/robot/joint_states`` — ``sensor_msgs/msg/JointState``, same clock.
* ``/nozzle/path`` — the whole nozzle path on the canvas (paint colour where spraying, grey travel).
* ``/nozzle/state`` — a sphere at the nozzle over time, in the loaded paint's colour while spraying.
* ``/sim/painting``, ``/sim/timelapse`` — the simulated painting (at the end) and time-lapse frames
  (at their robot times), when the ``sim`` back end ran.
"""
from __future__ import annotations

import numpy as np

from saypaint import foxglove
from saypaint.ir import Job
from saypaint.mcapio import BASE_FRAME, CANVAS_FRAME, Attachment, Topic, register_topics

MAX_ANIMATION_MESSAGES = 20_000


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def animation_indices(t: np.ndarray) -> np.ndarray:
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    rate = min(25.0, MAX_ANIMATION_MESSAGES / max(duration, 1e-9))
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate)
    return np.unique(np.clip(np.searchsorted(t, times), 0, len(t) - 1))


@register_topics("robot")
def robot_topics(job: Job):
    jt = job.joint_trajectory
    if jt is None or not jt.urdf:
        return []
    import pinocchio as pin
    model = pin.buildModelFromXML(jt.urdf)
    data = model.createData()
    links = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    index = {n: model.joints[model.getJointId(n)].idx_q for n in jt.joint_names if model.existJointName(n)}
    q_full = pin.neutral(model)
    tf_topic = Topic("/robot/transforms", "foxglove.FrameTransforms")
    js_topic = Topic("/robot/joint_states", "sensor_msgs/msg/JointState")
    frames = animation_indices(jt.t)
    poses = np.empty((len(frames), len(links), 4, 4))
    known = [(j, index[name]) for j, name in enumerate(jt.joint_names) if name in index]
    for f, k in enumerate(frames):
        for j, at in known:
            q_full[at] = jt.q[k, j]
        pin.framesForwardKinematics(model, data, q_full)
        poses[f] = [data.oMf[i].homogeneous for i in links]
    # Every link of every frame converted at once; the messages are built from plain floats.
    rotations = foxglove.rotations_to_quaternions(poses[:, :, :3, :3]).tolist()
    translations = poses[:, :, :3, 3].tolist()
    names = [model.frames[i].name for i in links]
    for f, k in enumerate(frames):
        t_ns = _ns(jt.t[k])
        tfs = [foxglove.transform(BASE_FRAME, name, xyz, xyzw, t_ns)
               for name, xyz, xyzw in zip(names, translations[f], rotations[f])]
        tf_topic.messages.append((t_ns, foxglove.frame_transforms(tfs)))
        js_topic.messages.append((t_ns, foxglove.joint_state(jt.joint_names, jt.q[k], jt.qd[k], t_ns)))
    desc = Topic("/robot_description", "std_msgs/msg/String", [(0, {"data": jt.urdf})])
    return [tf_topic, js_topic, desc, Attachment("robot.urdf", "application/xml", jt.urdf.encode("utf-8"))]


def _paint_rgb(job: Job, paint: int, stroke: int):
    if job.palette is not None and paint >= 0:
        return job.palette.paints[paint].rgb
    return job.strokes[stroke].color if stroke >= 0 else (0.5, 0.5, 0.5)


@register_topics("nozzle")
def nozzle_topics(job: Job):
    tr = job.trajectory
    if tr is None or len(tr.t) == 0:
        return []
    step = max(1, len(tr.t) // 20000)
    idx = np.arange(0, len(tr.t), step)
    pts = tr.position[idx]
    colors = [foxglove.color(_paint_rgb(job, int(tr.paint[i]), int(tr.stroke[i])) if tr.spray[i] else (0.6, 0.6, 0.6),
                             1.0 if tr.spray[i] else 0.3) for i in idx]
    line = foxglove.line_strip(pts, 0.002, (0.5, 0.5, 0.5))
    line["colors"] = colors
    path = Topic("/nozzle/path", "foxglove.SceneUpdate",
                 [(0, foxglove.scene_update([foxglove.entity("nozzle-path", CANVAS_FRAME, lines=[line])]))])
    state = Topic("/nozzle/state", "foxglove.SceneUpdate")
    for k in animation_indices(tr.t):
        on = bool(tr.spray[k])
        rgb = _paint_rgb(job, int(tr.paint[k]), int(tr.stroke[k])) if on else (0.3, 0.3, 0.3)
        ball = foxglove.sphere(tr.position[k], 0.02 if on else 0.01, rgb)
        ent = foxglove.entity("nozzle", CANVAS_FRAME, _ns(tr.t[k]), spheres=[ball],
                              metadata={"spray": str(on).lower(), "paint": str(int(tr.paint[k]))})
        state.messages.append((_ns(tr.t[k]), foxglove.scene_update([ent])))
    return [path, state]


@register_topics("sim")
def sim_topics(job: Job):
    if job.trajectory is None or not any(r.name == "sim" for r in job.provenance.passes):
        return []
    from saypaint.compiler.log_topics import png_bytes
    from saypaint.passes import config_from_provenance

    from .sim import SimConfig, simulate
    res = simulate(job, config_from_provenance(job, "sim", SimConfig))
    end = _ns(job.trajectory.t[-1])
    painting = Topic("/sim/painting", "foxglove.CompressedImage",
                     [(end, foxglove.compressed_image(png_bytes(res.painting), CANVAS_FRAME, end))])
    lapse = Topic("/sim/timelapse", "foxglove.CompressedImage",
                  [(_ns(t), foxglove.compressed_image(png_bytes(f), CANVAS_FRAME, _ns(t)))
                   for t, f in zip(res.frame_times, res.frames)])
    return [painting, lapse]
