"""Job-file channels derived from the job: pass logs, frames, target and preview images, strokes
in 3-D, the robot animating in Foxglove and the nozzle.

* ``/saypaint/log`` — ``foxglove.Log``: every pass's messages, in pass order.
* ``/tf`` — ``foxglove.FrameTransforms``: the canvas frame in the root frame ``world``, where the
  robot's base stands.
* ``/saypaint/target``, ``/saypaint/preview`` — ``foxglove.CompressedImage``: the target raster and the
  strokes rendered in painting order.
* ``/saypaint/strokes`` — ``foxglove.SceneUpdate``: every stroke as a line strip on the canvas plane.
* ``/robot/transforms`` — ``foxglove.FrameTransforms``: every URDF link's pose from ``world``, from
  Pinocchio forward kinematics of the joint trajectory, on the robot's execution clock (at most
  25 Hz, fewer for long jobs), so the URDF (attachment ``robot.urdf`` and ``/robot_description``)
  animates in Foxglove's 3-D panel. With stations, ``world`` is where the base stands at offset
  zero, and the whole arm moves with its base between stations.
* ``/robot/joint_states`` — ``foxglove.JointStates``, same clock.
* ``/nozzle/path`` — the whole nozzle path on the canvas (paint colour where spraying, grey travel).
* ``/nozzle/state`` — a sphere at the nozzle over time, in the loaded paint's colour while spraying.

Back ends log what they computed themselves (the simulated painting and time-lapse come from
``sim``); nothing here runs a back end again.
"""
from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from saypaint.job import foxglove_messages as foxglove
from saypaint.job.ir import Job
from saypaint.job.mcapio import CANVAS_FRAME, ROOT_FRAME, Attachment, Topic
from saypaint.job.pictures import png_bytes

PREVIEW_PROFILE = "spray"
PREVIEW_TOPIC = "/saypaint/preview"
_PREVIEWS: dict[str, bytes] = {}
"""Preview PNGs already made for a canvas, strokes and painting order (``preview_key``): a job
written again with the same ones (a resumed job) keeps the preview its file had instead of
rendering it again."""
MAX_ANIMATION_MESSAGES = 20_000


def log_topics(job: Job) -> list[Topic]:
    topic = Topic("/saypaint/log", "foxglove.Log")
    said = [(rec.name, level, text) for rec in job.provenance.passes for level, text in rec.messages]
    # Distinct, increasing log times keep the messages in pass order.
    topic.messages = [(i, foxglove.log(text, level, name, i)) for i, (name, level, text) in enumerate(said)]
    return [topic] if topic.messages else []


def frame_topics(job: Job) -> list[Topic]:
    tf = foxglove.frame_transform(ROOT_FRAME, CANVAS_FRAME, job.canvas.pose)
    return [Topic("/tf", "foxglove.FrameTransforms", [(0, foxglove.frame_transforms([tf]))])]


def image_topics(job: Job) -> list[Topic]:
    topics = []
    if job.target is not None:
        topics.append(Topic("/saypaint/target", "foxglove.CompressedImage",
                            [(0, foxglove.compressed_image(png_bytes(job.target), CANVAS_FRAME))]))
    if job.strokes:
        png = _PREVIEWS.get(preview_key(job))
        if png is None:
            from saypaint.compiler.render.strokes import render_strokes
            order = job.plan.order if job.plan is not None else None
            png = png_bytes(render_strokes(job.strokes, job.canvas, order=order, profile=PREVIEW_PROFILE))
        topics.append(Topic(PREVIEW_TOPIC, "foxglove.CompressedImage",
                            [(0, foxglove.compressed_image(png, CANVAS_FRAME))]))
    return topics


def preview_key(job: Job) -> str:
    """What the preview depends on: the canvas's size and colour, the strokes and their order."""
    h = hashlib.sha256()
    c = job.canvas
    h.update(repr((c.width_m, c.height_m, c.raster_width, c.raster_height, tuple(c.background))).encode())
    order = job.plan.order if job.plan is not None else np.arange(len(job.strokes))
    h.update(np.asarray(order, dtype=np.int64).tobytes())
    for s in job.strokes:
        for f in dataclasses.fields(s):
            value = getattr(s, f.name)
            h.update(np.ascontiguousarray(value).tobytes() + repr(np.shape(value)).encode()
                     if isinstance(value, np.ndarray) else repr(value).encode())
    return h.hexdigest()


def remember_preview(job: Job, png: bytes) -> None:
    """Keep ``png`` as the preview of any job with ``job``'s canvas, strokes and order."""
    _PREVIEWS[preview_key(job)] = png


def stroke_topics(job: Job) -> list[Topic]:
    """All strokes as line strips on the canvas plane (z = 0), in painting order."""
    if not job.strokes:
        return []
    order = job.plan.order if job.plan is not None else range(len(job.strokes))
    lines = []
    for rank, i in enumerate(order):
        s = job.strokes[i]
        pts = s.sample()
        xyz = np.column_stack([pts, np.full(len(pts), 1e-5 * rank)])  # later strokes drawn on top
        lines.append(foxglove.line_strip(xyz, float(np.mean(s.widths)), s.color, s.opacity))
    ent = foxglove.entity("strokes", CANVAS_FRAME, lines=lines, metadata={"count": str(len(lines))})
    border = np.array([[0, 0, 0], [job.canvas.width_m, 0, 0], [job.canvas.width_m, job.canvas.height_m, 0],
                       [0, job.canvas.height_m, 0], [0, 0, 0]], dtype=np.float64)
    frame = foxglove.entity("canvas", CANVAS_FRAME,
                            lines=[foxglove.line_strip(border, 0.003, (0.5, 0.5, 0.5))])
    return [Topic("/saypaint/strokes", "foxglove.SceneUpdate", [(0, foxglove.scene_update([frame, ent]))])]


def animation_indices(t: np.ndarray) -> np.ndarray:
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    rate = min(25.0, MAX_ANIMATION_MESSAGES / max(duration, 1e-9))
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate)
    return np.unique(np.clip(np.searchsorted(t, times), 0, len(t) - 1))


def base_positions(job: Job, samples: np.ndarray) -> np.ndarray:
    """(F, 3): where the base stands in ``world`` at those joint-trajectory samples: its offset
    along the canvas's x and y, turned into the base frame at offset zero (zeros without stations)."""
    tr = job.trajectory
    if job.stations is None or tr is None or tr.base_offset is None or len(tr.t) != len(job.joint_trajectory.t):
        return np.zeros((len(samples), 3))
    return tr.base_offset[samples] @ job.canvas.pose[:3, :2].T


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
    js_topic = Topic("/robot/joint_states", "foxglove.JointStates")
    frames = animation_indices(jt.t)
    poses = np.empty((len(frames), len(links), 4, 4))
    known = [(j, index[name]) for j, name in enumerate(jt.joint_names) if name in index]
    for f, k in enumerate(frames):
        for j, at in known:
            q_full[at] = jt.q[k, j]
        pin.framesForwardKinematics(model, data, q_full)
        poses[f] = [data.oMf[i].homogeneous for i in links]
    poses[:, :, :3, 3] += base_positions(job, frames)[:, None, :]
    # Every link of every frame converted at once; the messages are built from plain floats.
    rotations = foxglove.rotations_to_quaternions(poses[:, :, :3, :3]).tolist()
    translations = poses[:, :, :3, 3].tolist()
    names = [model.frames[i].name for i in links]
    # A link named like the root frame and at its origin (a URDF's own "world" link) is the root
    # itself: a transform to it would make the frame its own parent.
    at_root = [n == ROOT_FRAME and np.allclose(poses[:, j], np.eye(4), atol=1e-12) for j, n in enumerate(names)]
    if any(n == ROOT_FRAME for n, same in zip(names, at_root) if not same):
        names = [f"robot_{n}" if n == ROOT_FRAME else n for n in names]
        at_root = [False] * len(names)
    for f, k in enumerate(frames):
        t_ns = foxglove.nanoseconds(jt.t[k])
        tfs = [foxglove.transform(ROOT_FRAME, name, xyz, xyzw, t_ns)
               for name, xyz, xyzw, skip in zip(names, translations[f], rotations[f], at_root) if not skip]
        tf_topic.messages.append((t_ns, foxglove.frame_transforms(tfs)))
        js_topic.messages.append((t_ns, foxglove.joint_states(jt.joint_names, jt.q[k], jt.qd[k], t_ns)))
    desc = Topic("/robot_description", "std_msgs/msg/String", [(0, {"data": jt.urdf})])
    return [tf_topic, js_topic, desc, Attachment("robot.urdf", "application/xml", jt.urdf.encode("utf-8"))]


def _paint_rgb(job: Job, paint: int, stroke: int):
    if job.palette is not None and paint >= 0:
        return job.palette.paints[paint].rgb
    return job.strokes[stroke].color if stroke >= 0 else (0.5, 0.5, 0.5)


def nozzle_topics(job: Job):
    tr = job.trajectory
    if tr is None or len(tr.t) == 0:
        return []
    step = max(1, len(tr.t) // 20000)
    idx = np.arange(0, len(tr.t), step)
    pts = tr.position[idx]
    colors = [foxglove.color(_paint_rgb(job, int(tr.paint[i]), int(tr.stroke[i])) if tr.spray[i] else (0.6, 0.6, 0.6),
                             1.0 if tr.spray[i] else 0.3) for i in idx]
    line = foxglove.line_strip(pts, 0.002, (0.5, 0.5, 0.5), colors=colors)
    path = Topic("/nozzle/path", "foxglove.SceneUpdate",
                 [(0, foxglove.scene_update([foxglove.entity("nozzle-path", CANVAS_FRAME, lines=[line])]))])
    state = Topic("/nozzle/state", "foxglove.SceneUpdate")
    for k in animation_indices(tr.t):
        on = bool(tr.spray[k])
        rgb = _paint_rgb(job, int(tr.paint[k]), int(tr.stroke[k])) if on else (0.3, 0.3, 0.3)
        ball = foxglove.sphere(tr.position[k], 0.02 if on else 0.01, rgb)
        ent = foxglove.entity("nozzle", CANVAS_FRAME, foxglove.nanoseconds(tr.t[k]), spheres=[ball],
                              metadata={"spray": str(on).lower(), "paint": str(int(tr.paint[k]))})
        state.messages.append((foxglove.nanoseconds(tr.t[k]), foxglove.scene_update([ent])))
    return [path, state]
