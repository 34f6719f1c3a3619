"""``saypaint view``: the job streamed through the Foxglove SDK's WebSocket server, read by a
WebSocket client speaking Foxglove's protocol, and the asset handler's refusals."""
import json
import struct
import threading
import time

import pytest
from websockets.sync.client import connect

from saypaint.cli.live_view import asset_handler, job_channels, package_roots, serve
from saypaint.job.mcapio import write_job
from saypaint.robot.robots import robots_dir

MESH = "package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"


@pytest.fixture(scope="module")
def job_file(tmp_path_factory):
    import sys
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent / "backends"))
    from test_backends import _run_backend, timed, tiny_job
    job = _run_backend("arm", timed(tiny_job("two_cans")))[0]
    path = tmp_path_factory.mktemp("view") / "job.mcap"
    write_job(job, path)
    return path


def _server(job_file, **kw):
    ready, stop = threading.Event(), threading.Event()
    port = []

    def on_ready(p):
        port.append(p)
        ready.set()
    thread = threading.Thread(target=serve, args=(job_file,), daemon=True,
                              kwargs=dict(port=0, on_ready=on_ready, should_stop=stop.is_set, **kw))
    thread.start()
    assert ready.wait(20)
    return port[0], stop, thread


def _binary(ws, opcode, count, timeout=20.0):
    """The next ``count`` binary frames with ``opcode``, skipping text and other frames."""
    out, end = [], time.monotonic() + timeout
    while len(out) < count and time.monotonic() < end:
        frame = ws.recv(timeout=max(0.01, end - time.monotonic()))
        if isinstance(frame, bytes) and frame[0] == opcode:
            out.append(frame)
    return out


def test_a_foxglove_client_gets_every_channel_static_and_timed_messages_and_meshes(job_file):
    channels = {c.topic: c for c in job_channels(job_file)[0]}
    assert channels["/saypaint/strokes"].static and not channels["/robot/joint_states"].static
    port, stop, thread = _server(job_file, speed=20.0)
    try:
        with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
            advertised = {}
            while set(channels) - set(advertised):
                msg = ws.recv(timeout=10)
                if isinstance(msg, str):
                    doc = json.loads(msg)
                    if doc["op"] == "advertise":
                        advertised.update({c["topic"]: c for c in doc["channels"]})
            assert advertised["/robot/joint_states"]["schemaName"] == "foxglove.JointStates"
            assert advertised["/robot/joint_states"]["encoding"] == "protobuf"
            assert advertised["/robot_description"]["encoding"] == "json"
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": advertised["/saypaint/strokes"]["id"]},
                {"id": 2, "channelId": advertised["/robot/joint_states"]["id"]}]}))
            frames = _binary(ws, 0x01, 6)
            by_sub = {}
            for f in frames:
                sub, = struct.unpack_from("<I", f, 1)
                by_sub.setdefault(sub, []).append(f[13:])
            assert by_sub[1][0] == channels["/saypaint/strokes"].messages[0][1]     # sent on subscribing
            states = [d for _, d in channels["/robot/joint_states"].messages]
            got = by_sub[2]
            assert len(got) >= 3 and all(g in states for g in got)
            assert [states.index(g) for g in got] == sorted(states.index(g) for g in got)   # the robot's order

            ws.send(json.dumps({"op": "fetchAsset", "uri": MESH, "requestId": 7}))
            ws.send(json.dumps({"op": "fetchAsset", "uri": "package://example-robot-data/../../etc/passwd",
                                "requestId": 8}))
            replies = {}
            for f in _binary(ws, 0x04, 2):
                request, status, length = struct.unpack_from("<IBI", f, 1)
                replies[request] = (status, f[10 + length:])
            mesh = (robots_dir().parent / MESH.removeprefix("package://example-robot-data/")).read_bytes()
            assert replies[7] == (0, mesh)
            assert replies[8][0] == 1
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive()


def test_the_asset_handler_serves_meshes_inside_their_packages_only(tmp_path):
    (tmp_path / "my_arm" / "meshes").mkdir(parents=True)
    (tmp_path / "my_arm" / "meshes" / "link.stl").write_bytes(b"solid x")
    (tmp_path / "secret.stl").write_bytes(b"no")
    (tmp_path / "my_arm" / "meshes" / "notes.txt").write_bytes(b"no")
    fetch = asset_handler(package_roots([tmp_path]), b"<robot/>")
    assert fetch("package://my_arm/meshes/link.stl") == b"solid x"
    assert fetch("robot.urdf") == b"<robot/>"
    for bad in ("package://my_arm/../secret.stl", "package://my_arm/meshes/notes.txt", "file:///etc/passwd",
                "package://nobody/link.stl", "/etc/passwd", "package://my_arm/", "package://my_arm/%2e%2e/x.stl"):
        assert fetch(bad) is None, bad
    (tmp_path / "my_arm" / "meshes" / "escape.stl").symlink_to(tmp_path / "secret.stl")
    assert fetch("package://my_arm/meshes/escape.stl") is None                 # a link out of the package


def test_view_refuses_a_missing_file_and_a_bad_speed(cli, tmp_path, job_file):
    r = cli("view", tmp_path / "none.mcap")
    assert r.exit_code == 2 and "not found" in r.stderr
    r = cli("view", job_file, "--speed", "0")
    assert r.exit_code == 2
