"""``ros2`` back end: the job as a ROS 2 bag (MCAP storage, ``ros2`` profile, CDR), written with rosbags.

A ros2_control user replays it, or feeds its trajectories to ``joint_trajectory_controller``:

* ``/joint_trajectory`` — ``trajectory_msgs/msg/JointTrajectory``: the whole job, one message;
* ``/joint_trajectory/can_runs`` — the same motion cut where a can is loaded or the base has
  moved to another station, one message per run, logged when the run starts and timed from it
  (the controller gets the next run once the operator has loaded the can or moved the base);
* ``/joint_states`` — ``sensor_msgs/msg/JointState`` at every control sample;
* ``/spray`` — ``std_msgs/msg/Bool`` at each valve command (the latency's lead already applied);
* ``/progress/stroke`` — ``std_msgs/msg/UInt32``: the stroke each stretch of spraying paints, when it
  starts; point i of ``/joint_trajectory`` is the job's sample i, so the controller's feedback on
  the trajectory (its desired point's time) says where a stopped job stopped;
* ``/can`` — ``std_msgs/msg/String``: the can's name each time a different can must be loaded
  (with a tool of several slots: "Load spray can N into slot S: name", every slot's first can at
  the start);
* ``/tool/slot`` — with a tool of several slots only, ``std_msgs/msg/UInt8``: the slot (from 1)
  selected, at the start and at each change;
* ``/tf_static`` — ``tf2_msgs/msg/TFMessage``: the canvas frame in the robot's root link; with
  stations, in ``world`` (where the root link stands at offset zero);
* ``/tf`` — with stations only: the root link in ``world`` when the job starts and at every
  sample of a base move;
* ``/station`` — with stations only, ``std_msgs/msg/String``: the station and where the base goes,
  when each visit's base move starts (the first visit's when the job starts);
* ``/robot_description`` — ``std_msgs/msg/String``: the URDF.

Log times are the robot's clock in nanoseconds from the job's start. The trajectories' header
stamps are zero, which the controller reads as "start on receipt".
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saypaint.backends.programs import can_label, load_text, spray_starts, tool_events, valve_commands
from saypaint.backends.station_programs import station_popup, visit_spans
from saypaint.errors import SaypaintError
from saypaint.job.channels import base_positions
from saypaint.job.foxglove_messages import nanoseconds, rotations_to_quaternions
from saypaint.job.ir import Job
from saypaint.options import option
from saypaint.passes import PassContext

BAG = "ros2_bag"
"""The bag's folder among the back end's files (the bag is a folder: metadata.yaml and one .mcap)."""

CANVAS_FRAME = "canvas"
WORLD_FRAME = "world"
DISTROS = ("humble", "jazzy", "kilted")


@dataclass(frozen=True)
class Ros2Config:
    distro: str = option("jazzy", "ROS 2 distribution whose message definitions the bag records: "
                                  "humble, jazzy or kilted")

    def __post_init__(self):
        if self.distro not in DISTROS:
            raise SaypaintError(f"option 'distro' is {self.distro!r}, not a ROS 2 distribution saypaint knows",
                                f"choose one of {', '.join(DISTROS)}")


def typestore(distro: str):
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(getattr(Stores, f"ROS2_{distro.upper()}"))


def root_link(urdf: str) -> str:
    """The URDF's root link: the frame the arm's base (and so the canvas pose) is expressed in."""
    import pinocchio as pin
    model = pin.buildModelFromXML(urdf)
    return next(f.name for f in model.frames if f.type == pin.FrameType.BODY)


def run_starts(paint: np.ndarray, n: int, arrivals=()) -> np.ndarray:
    """First sample of each run: the job's start, every sample where another can is loaded, and
    the ``arrivals`` (with stations, the first sample after each base move)."""
    loaded = np.flatnonzero(np.asarray(paint) >= 0)
    seq = np.asarray(paint)[loaded]
    change = loaded[1:][seq[1:] != seq[:-1]]
    return np.unique(np.r_[0, change, np.asarray(arrivals, dtype=np.int64)]).clip(0, max(n - 1, 0))


def base_samples(base_offset: np.ndarray) -> np.ndarray:
    """The first sample and every sample whose base offset differs from the one before."""
    moved = np.flatnonzero(np.any(base_offset[1:] != base_offset[:-1], axis=1)) + 1
    return np.r_[0, moved].astype(np.int64)


class _Messages:
    """Builders for the bag's messages from one typestore's classes."""

    def __init__(self, store):
        self.store = store
        T = store.types
        self.Time, self.Duration = T["builtin_interfaces/msg/Time"], T["builtin_interfaces/msg/Duration"]
        self.Header, self.String, self.Bool = T["std_msgs/msg/Header"], T["std_msgs/msg/String"], T["std_msgs/msg/Bool"]
        self.UInt8, self.UInt32 = T["std_msgs/msg/UInt8"], T["std_msgs/msg/UInt32"]
        self.Trajectory = T["trajectory_msgs/msg/JointTrajectory"]
        self.Point = T["trajectory_msgs/msg/JointTrajectoryPoint"]
        self.JointState = T["sensor_msgs/msg/JointState"]
        self.TF, self.Stamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/TransformStamped"]
        self.Transform, self.Vector3 = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/Vector3"]
        self.Quaternion = T["geometry_msgs/msg/Quaternion"]

    def header(self, t_ns: int, frame: str = ""):
        return self.Header(stamp=self.Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000), frame_id=frame)

    def trajectory(self, names, t_ns: np.ndarray, q, qd, qdd):
        empty = np.zeros(0)
        points = [self.Point(positions=q[k], velocities=qd[k], accelerations=qdd[k], effort=empty,
                             time_from_start=self.Duration(sec=int(d // 1_000_000_000),
                                                           nanosec=int(d % 1_000_000_000)))
                  for k, d in enumerate((t_ns - t_ns[0]).tolist())]
        return self.Trajectory(header=self.header(0), joint_names=list(names), points=points)

    def joint_state(self, names, t_ns: int, q, qd):
        return self.JointState(header=self.header(t_ns), name=list(names), position=q, velocity=qd,
                               effort=np.zeros(0))

    def transform(self, parent: str, child: str, pose: np.ndarray, t_ns: int = 0):
        x, y, z, w = rotations_to_quaternions(pose[:3, :3]).tolist()
        tf = self.Transform(translation=self.Vector3(x=float(pose[0, 3]), y=float(pose[1, 3]), z=float(pose[2, 3])),
                            rotation=self.Quaternion(x=x, y=y, z=z, w=w))
        return self.TF(transforms=[self.Stamped(header=self.header(t_ns, parent), child_frame_id=child, transform=tf)])


def _latched_qos():
    """Transient-local QoS, so a late subscriber still gets the URDF and the static transform."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    never = QosTime(sec=9223372036, nsec=854775807)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, never, never,
                QosLiveliness.AUTOMATIC, never, False)]


def bag_messages(job: Job, msgs: _Messages):
    """(topic, type, latched, [(log time ns, message)]) for every topic of the bag, in a fixed order."""
    jt, tr = job.joint_trajectory, job.trajectory
    t_ns = np.array([nanoseconds(t) for t in tr.t.tolist()], dtype=np.int64)
    names, q, qd, qdd = jt.joint_names, jt.q, jt.qd, jt.qdd
    whole = msgs.trajectory(names, t_ns, q, qd, qdd)
    stations = job.stations is not None and tr.base_offset is not None
    starts = run_starts(tr.paint, len(t_ns), [a for a, _ in visit_spans(tr)[1:]] if stations else ())
    ends = np.r_[starts[1:] + 1, len(t_ns)]           # a run ends where the next begins (shared sample)
    runs = [(int(t_ns[a]), msgs.trajectory(names, t_ns[a:b], q[a:b], qd[a:b], qdd[a:b]))
            for a, b in zip(starts.tolist(), ends.tolist())]
    states = [(int(t), msgs.joint_state(names, int(t), q[k], qd[k])) for k, t in enumerate(t_ns.tolist())]
    spray = [(nanoseconds(t), msgs.Bool(data=on)) for t, on in valve_commands(tr)]
    tool = tool_events(tr)
    slotted = tr.slot is not None
    cans = [(nanoseconds(t), msgs.String(data=load_text(job.palette, p, s, slotted, str, True) if t in tool.full
                                         else load_text(job.palette, p, s, True, str) if slotted
                                         else can_label(job.palette, p))) for t, s, p in tool.loads]
    slots = [("/tool/slot", "std_msgs/msg/UInt8", False,
              [(nanoseconds(t), msgs.UInt8(data=s + 1)) for t, s in tool.selects])] if slotted else []
    t0 = int(t_ns[0])
    root = root_link(jt.urdf)
    tf = msgs.transform(WORLD_FRAME if stations else root, CANVAS_FRAME, job.canvas.pose)
    moving = base_topics(job, msgs, t_ns, root) if stations else []
    return [
        ("/robot_description", "std_msgs/msg/String", True, [(t0, msgs.String(data=jt.urdf))]),
        ("/tf_static", "tf2_msgs/msg/TFMessage", True, [(t0, tf)]),
        *moving,
        ("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", False, [(t0, whole)]),
        ("/joint_trajectory/can_runs", "trajectory_msgs/msg/JointTrajectory", False, runs),
        ("/joint_states", "sensor_msgs/msg/JointState", False, states),
        ("/spray", "std_msgs/msg/Bool", False, spray),
        ("/progress/stroke", "std_msgs/msg/UInt32", False,
         [(nanoseconds(t), msgs.UInt32(data=stroke)) for t, _, stroke in spray_starts(tr)]),
        ("/can", "std_msgs/msg/String", False, cans),
        *slots,
    ]


def base_topics(job: Job, msgs: _Messages, t_ns: np.ndarray, root: str) -> list:
    """``/tf`` (the root link in ``world`` wherever the base stands or moves) and ``/station`` (each
    visit's station, announced when the base move to it starts)."""
    tr = job.trajectory
    where = base_positions(job, np.arange(len(t_ns)))
    pose = np.eye(4)
    frames = []
    for k in base_samples(tr.base_offset).tolist():
        pose[:3, 3] = where[k]
        frames.append((int(t_ns[k]), msgs.transform(WORLD_FRAME, root, pose, int(t_ns[k]))))
    spans = visit_spans(tr)
    announced = [0] + [b + 1 for _, b in spans[:-1]]          # a move starts the sample after a visit ends
    said = [(int(t_ns[min(k, len(t_ns) - 1)]), msgs.String(data=station_popup(job, v)))
            for v, k in enumerate(announced)]
    return [("/tf", "tf2_msgs/msg/TFMessage", False, frames), ("/station", "std_msgs/msg/String", False, said)]


def write_bag(job: Job, folder: Path, distro: str) -> None:
    """Write the bag into ``folder`` (which must not exist): zstd-compressed chunks, bag format 9."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
    store = typestore(distro)
    msgs = _Messages(store)
    writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        for topic, msgtype, latched, items in bag_messages(job, msgs):
            conn = writer.add_connection(topic, msgtype, typestore=store,
                                         offered_qos_profiles=_latched_qos() if latched else ())
            for t_ns, msg in items:
                writer.write(conn, t_ns, store.serialize_cdr(msg, msgtype))


def ros2_backend(job: Job, cfg: Ros2Config, ctx: PassContext):
    """ROS 2 bag (MCAP, CDR): joint trajectories for ros2_control, joint states, spray and can events, TF, URDF."""
    if not job.joint_trajectory.urdf:
        raise SaypaintError("the job's joint trajectory carries no URDF", "run the 'arm' back end on the job first")
    with tempfile.TemporaryDirectory(prefix="saypaint-ros2-") as tmp:
        folder = Path(tmp) / BAG
        write_bag(job, folder, cfg.distro)
        files = {f"{BAG}/{p.name}": p.read_bytes() for p in sorted(folder.iterdir())}
    ctx.log(f"ROS 2 bag ({cfg.distro}): {len(job.trajectory.t)} joint states, "
            f"{sum(len(d) for d in files.values()) / 1e6:.1f} MB")
    return job, files
