"""The ROS 2 bag, read back with rosbags' AnyReader as a ROS user would, and checked against the job."""
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from test_backends import _run_backend, timed, tiny_job

from saypaint.backends.programs import paint_loads, valve_commands
from saypaint.backends.ros2_bag import BAG, run_starts
from saypaint.errors import SaypaintError
from saypaint.job.mcapio import write_job


@pytest.fixture(scope="module")
def solved():
    job = timed(tiny_job("two_cans"))
    return _run_backend("arm", job)[0]


def _write(files: dict, folder: Path) -> Path:
    for name, data in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    return folder / BAG


def _read(bag: Path) -> dict:
    """Every message of the bag by topic: (log time ns, message), with each topic's type and QoS."""
    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, {"type": conn.msgtype, "qos": conn.ext.offered_qos_profiles, "msgs": []})
        for conn, t, raw in reader.messages():
            out[conn.topic]["msgs"].append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def _seconds(d) -> float:
    return d.sec + d.nanosec * 1e-9


def test_anyreader_reads_every_point_time_and_event_of_the_job(solved, tmp_path):
    job, files = _run_backend("ros2", solved)
    assert sorted(files) == [f"{BAG}/metadata.yaml", f"{BAG}/{BAG}.mcap"]
    assert files[f"{BAG}/{BAG}.mcap"][:8] == b"\x89MCAP0\r\n"
    topics = _read(_write(files, tmp_path))
    jt, tr = job.joint_trajectory, job.trajectory
    assert {k: v["type"] for k, v in topics.items()} == {
        "/robot_description": "std_msgs/msg/String", "/tf_static": "tf2_msgs/msg/TFMessage",
        "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
        "/joint_trajectory/can_runs": "trajectory_msgs/msg/JointTrajectory",
        "/joint_states": "sensor_msgs/msg/JointState", "/spray": "std_msgs/msg/Bool", "/can": "std_msgs/msg/String",
        "/progress/stroke": "std_msgs/msg/UInt32"}

    (_, whole), = topics["/joint_trajectory"]["msgs"]
    assert list(whole.joint_names) == list(jt.joint_names)
    assert len(whole.points) == len(jt.t)
    np.testing.assert_allclose([_seconds(p.time_from_start) for p in whole.points], jt.t - jt.t[0], atol=1e-9)
    np.testing.assert_array_equal(np.array([p.positions for p in whole.points]), jt.q)
    np.testing.assert_array_equal(np.array([p.velocities for p in whole.points]), jt.qd)
    np.testing.assert_array_equal(np.array([p.accelerations for p in whole.points]), jt.qdd)

    states = topics["/joint_states"]["msgs"]
    assert len(states) == len(jt.t)
    np.testing.assert_allclose([t * 1e-9 for t, _ in states], jt.t, atol=1e-9)
    np.testing.assert_allclose([_seconds(m.header.stamp) for _, m in states], jt.t, atol=1e-9)
    np.testing.assert_array_equal(np.array([m.position for _, m in states]), jt.q)
    assert all(list(m.name) == list(jt.joint_names) for _, m in states)

    spray = [(t * 1e-9, m.data) for t, m in topics["/spray"]["msgs"]]
    want = valve_commands(tr)
    assert [on for _, on in spray] == [on for _, on in want] and len(want) >= 4
    np.testing.assert_allclose([t for t, _ in spray], [t for t, _ in want], atol=1e-9)
    cans = [(t * 1e-9, m.data) for t, m in topics["/can"]["msgs"]]
    assert [name for _, name in cans] == ["red", "blue"]
    np.testing.assert_allclose([t for t, _ in cans], [t for t, _ in paint_loads(tr)], atol=1e-9)

    progress = [(t * 1e-9, m.data) for t, m in topics["/progress/stroke"]["msgs"]]
    starts = np.flatnonzero(tr.spray & ~np.r_[False, tr.spray[:-1]])
    assert [stroke for _, stroke in progress] == tr.stroke[starts].tolist() and len(progress) >= 2
    np.testing.assert_allclose([t for t, _ in progress], tr.t[starts], atol=1e-9)

    (_, desc), = topics["/robot_description"]["msgs"]
    assert desc.data == jt.urdf and "<robot" in desc.data
    (_, tf), = topics["/tf_static"]["msgs"]
    (stamped,) = tf.transforms
    assert (stamped.header.frame_id, stamped.child_frame_id) == ("world", "canvas")
    v, r = stamped.transform.translation, stamped.transform.rotation
    np.testing.assert_allclose([v.x, v.y, v.z], job.canvas.pose[:3, 3], atol=1e-12)
    x, y, z, w = r.x, r.y, r.z, r.w                     # the quaternion rotates canvas x onto the pose's x
    rx = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    np.testing.assert_allclose(rx, job.canvas.pose[:3, 0], atol=1e-9)
    for latched in ("/robot_description", "/tf_static"):
        assert topics[latched]["qos"][0].durability.name == "TRANSIENT_LOCAL"


def test_can_runs_cut_the_motion_where_a_can_is_loaded(solved, tmp_path):
    job, files = _run_backend("ros2", solved)
    runs = _read(_write(files, tmp_path))["/joint_trajectory/can_runs"]["msgs"]
    jt = job.joint_trajectory
    starts = run_starts(job.trajectory.paint, len(jt.t))
    assert len(runs) == len(starts) == 2
    for (t_ns, run), a in zip(runs, starts):
        assert t_ns == round(jt.t[a] * 1e9)
        assert (run.header.stamp.sec, run.header.stamp.nanosec) == (0, 0)        # start on receipt
        np.testing.assert_allclose(_seconds(run.points[-1].time_from_start) + jt.t[a],
                                   jt.t[min(a + len(run.points) - 1, len(jt.t) - 1)], atol=1e-9)
        np.testing.assert_array_equal(run.points[0].positions, jt.q[a])
    # Consecutive runs meet at one shared pose, and together they cover the job.
    assert sum(len(r.points) for _, r in runs) == len(jt.t) + len(runs) - 1
    np.testing.assert_array_equal(runs[0][1].points[-1].positions, runs[1][1].points[0].positions)


def test_the_bag_is_the_same_bytes_every_time(solved):
    a = _run_backend("ros2", solved)[1]
    b = _run_backend("ros2", solved)[1]
    assert a == b


def test_export_writes_the_bag_folder_and_a_job_without_an_arm_is_refused(solved, tmp_path, cli):
    job_path = tmp_path / "job.mcap"
    write_job(solved, job_path)
    out = tmp_path / "out"
    r = cli("export", job_path, "--backend", "ros2", "-o", out)
    assert r.exit_code == 0, r.stderr
    assert "ros2_bag/" in r.stderr
    assert sorted(p.name for p in (out / BAG).iterdir()) == ["metadata.yaml", f"{BAG}.mcap"]
    assert _read(out / BAG)["/joint_states"]["msgs"]

    bare = tmp_path / "bare.mcap"
    write_job(solved.replace(joint_trajectory=None), bare)
    r = cli("export", bare, "--backend", "ros2", "-o", tmp_path / "none")
    assert r.exit_code == 2
    assert "joint_trajectory" in r.stderr and "'arm' first" in r.stderr
    assert not (tmp_path / "none").exists()


def test_a_back_end_file_name_cannot_lead_outside_the_output_folder(tmp_path):
    from saypaint.cli.commands import inside
    assert inside(tmp_path, "ros2_bag/x.mcap") == tmp_path / "ros2_bag" / "x.mcap"
    for bad in ("../x", "a/../../x", "/etc/x", "a//b", "", "a\\..\\b"):
        with pytest.raises(SaypaintError):
            inside(tmp_path, bad)


def test_an_unknown_distribution_is_refused_with_the_choices():
    from saypaint.backends.ros2_bag import Ros2Config
    with pytest.raises(SaypaintError, match="humble, jazzy, kilted"):
        Ros2Config(distro="rolling-2099")


def test_the_exported_urdf_loads_in_pinocchio_with_every_mesh_resolved(solved, tmp_path):
    """The URDF a ROS user gets (the bag's /robot_description, the job file's robot.urdf) builds a
    model with the job's joints and a visual model whose every mesh file exists."""
    import pinocchio as pin

    from saypaint.job.mcapio import read_job_file
    from saypaint.robot.robots import robots_dir
    job, files = _run_backend("ros2", solved)
    (_, desc), = _read(_write(files, tmp_path))["/robot_description"]["msgs"]
    write_job(job, tmp_path / "job.mcap")
    attached = read_job_file(tmp_path / "job.mcap").attachments["robot.urdf"].decode()
    assert attached == desc.data
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(desc.data)
    model = pin.buildModelFromUrdf(str(urdf))
    assert set(job.joint_trajectory.joint_names) <= {model.names[i] for i in range(model.njoints)}
    share = robots_dir().parent.parent                      # package://example-robot-data/… resolves here
    visual = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=[str(share)])
    assert visual.ngeoms >= 6
    assert all(Path(g.meshPath).is_file() for g in visual.geometryObjects)
