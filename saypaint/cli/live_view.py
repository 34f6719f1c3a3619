"""``saypaint view``: a job file streamed live to Foxglove through the SDK's WebSocket server.

Every channel of the job file is advertised with its own schema and encoding. Channels logged at
time 0 (strokes, nozzle path, target, preview, canvas frame, URDF) are sent to each client that
subscribes; trajectory channels (the arm's links and joints, the nozzle, the sim's time-lapse) are
played over the robot's clock at ``speed`` times real time, with the server's time following it.
The robot's meshes are served through the SDK's asset handler: ``package://`` URIs resolve in
example-robot-data and in the folders given, never outside them.
"""
from __future__ import annotations

import io
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from saypaint.errors import SaypaintError

MESH_SUFFIXES = (".stl", ".dae", ".obj", ".glb", ".gltf", ".ply", ".png", ".jpg", ".jpeg", ".urdf", ".xacro")
"""What the asset handler serves: meshes, their textures and robot descriptions."""


@dataclass
class Channel:
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    messages: list[tuple[int, bytes]] = field(default_factory=list)

    @property
    def static(self) -> bool:
        return all(t == 0 for t, _ in self.messages)


def job_channels(path: Path) -> tuple[list[Channel], bytes | None]:
    """Every Foxglove channel of a job file with its raw messages (the job's own channels left out),
    and its URDF attachment. The file is CRC-checked first, as every job file saypaint reads."""
    from mcap.reader import make_reader

    from saypaint.job.mcapio import FILES_TOPIC, JOB_TOPIC, read_job_file
    urdf = read_job_file(path, messages=False).attachments.get("robot.urdf")
    out: dict[str, Channel] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(io.BufferedReader(f)).iter_messages(log_time_order=True):
            if channel.topic in (JOB_TOPIC, FILES_TOPIC):
                continue
            ch = out.get(channel.topic)
            if ch is None:
                ch = out[channel.topic] = Channel(channel.topic, schema.name, schema.encoding, bytes(schema.data),
                                                  channel.message_encoding)
            ch.messages.append((message.log_time, bytes(message.data)))
    return [out[k] for k in sorted(out)], urdf


def package_roots(extra: Iterable[Path] = ()) -> dict[str, Path]:
    """``package://NAME/…`` → the folder NAME resolves in: example-robot-data's share folder, and
    each extra folder's sub-folders by name."""
    from saypaint.robot.robots import robots_dir
    roots = {"example-robot-data": robots_dir().parent.resolve()}
    for folder in extra:
        for sub in sorted(Path(folder).iterdir()):
            if sub.is_dir():
                roots.setdefault(sub.name, sub.resolve())
    return roots


def asset_handler(roots: dict[str, Path], urdf: bytes | None) -> Callable[[str], bytes | None]:
    """The SDK's asset handler: a mesh's bytes for a ``package://`` URI inside a known package, the
    job's URDF for ``robot.urdf``; None (not found) for anything else, such as a path that climbs
    out of its package or a file that is not a mesh."""
    def fetch(uri: str) -> bytes | None:
        if uri in ("robot.urdf", "package://saypaint/robot.urdf"):
            return urdf
        if not uri.startswith("package://"):
            return None
        name, _, rest = uri.removeprefix("package://").partition("/")
        root = roots.get(name)
        if root is None or not rest or Path(rest).suffix.lower() not in MESH_SUFFIXES:
            return None
        target = (root / rest).resolve()
        if not target.is_relative_to(root) or not target.is_file():
            return None
        return target.read_bytes()
    return fetch


class _Listener:
    """Sends a static channel's messages to the server whenever a client subscribes to it."""

    def __init__(self, static: dict[int, tuple]):
        self.static = static

    def on_subscribe(self, client, channel) -> None:
        entry = self.static.get(channel.id)
        if entry is not None:
            sdk_channel, messages = entry
            for _, data in messages:
                sdk_channel.log(data, log_time=time.time_ns())


def serve(path: Path, *, host: str = "127.0.0.1", port: int = 8765, speed: float = 1.0, loop: bool = True,
          mesh_dirs: Iterable[Path] = (), on_ready: Callable[[int], None] | None = None,
          should_stop: Callable[[], bool] = lambda: False) -> int:
    """Stream the job until interrupted (or once, with ``loop=False``); returns the port served."""
    import foxglove
    from foxglove.websocket import Capability

    if speed <= 0:
        raise SaypaintError(f"--speed is {speed}, not a positive factor", "give e.g. --speed 1 (real time) or 10")
    channels, urdf = job_channels(path)
    context = foxglove.Context()
    sdk = {c.topic: foxglove.Channel(c.topic, message_encoding=c.message_encoding, context=context,
                                     schema=foxglove.Schema(name=c.schema_name, encoding=c.schema_encoding,
                                                            data=c.schema_data))
           for c in channels}
    listener = _Listener({sdk[c.topic].id(): (sdk[c.topic], c.messages) for c in channels if c.static})
    try:
        server = foxglove.start_server(name=f"saypaint {path.name}", host=host, port=port, context=context,
                                       capabilities=[Capability.Time], server_listener=listener,
                                       asset_handler=asset_handler(package_roots(mesh_dirs), urdf))
    except Exception as exc:                     # the SDK raises its own error types for a busy port
        raise SaypaintError(f"cannot serve on {host}:{port}: {exc}",
                            "give another --port (0: any free one)") from None
    try:
        if on_ready:
            on_ready(server.port)
        timed = sorted((t, c.topic, data) for c in channels if not c.static for t, data in c.messages)
        if not timed:                                    # nothing moves: serve the static channels
            _sleep_until(float("inf") if loop else time.monotonic() + 1.0, should_stop)
            return server.port
        while True:
            start = time.monotonic()
            for t_ns, topic, data in timed:
                _sleep_until(start + t_ns * 1e-9 / speed, should_stop)
                if should_stop():
                    return server.port
                server.broadcast_time(t_ns)
                sdk[topic].log(data, log_time=t_ns)
            if not loop or should_stop():
                return server.port
    finally:
        server.stop()


def _sleep_until(deadline: float, should_stop: Callable[[], bool]) -> None:
    """Sleep until the monotonic clock reaches ``deadline``, waking to check ``should_stop``."""
    while not should_stop():
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.2))
