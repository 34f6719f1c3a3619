"""The job file: one MCAP per job, Foxglove-viewable, from which any pass can resume.

Contents: the job itself (lossless JSON) on the channel ``/saypaint/job``, back-end program files
on ``/saypaint/files`` (both inside zstd-compressed chunks — MCAP attachments are stored
uncompressed, so only small files such as the URDF are attachments), provenance as metadata, and
Foxglove channels built from the job by topic providers (target and preview images, strokes in
3-D, pass logs, frames, and whatever back ends add) as the Foxglove SDK's protobuf messages. The
SDK's MCAP writer writes it; the ``mcap`` library reads it. Channels that are not trajectories
are logged at time 0; trajectory topics use the robot's execution clock. CRCs everywhere.
Writing goes to a temporary file renamed into place; reading validates every CRC.
"""
from __future__ import annotations

import base64
import errno
import gc
import json
import os
import shutil
import struct
import tempfile
import zlib
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.records import Attachment as Attachment_
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from saypaint.catalog import TOPICS, load
from saypaint.errors import SaypaintError
from saypaint.job import foxglove_messages, jobjson
from saypaint.job.ir import Job

JOB_TOPIC = "/saypaint/job"
FILES_TOPIC = "/saypaint/files"
ARRAYS_TOPIC = "/saypaint/arrays"
ARRAY_ENCODING = "saypaint.array"
"""The per-sample arrays' channel: each message an 8-byte header (the array's index in the job
document and the part's number, uint32 little-endian) and then raw little-endian bytes."""
ARRAY_SCHEMA = (b"uint32 little-endian: the array's index in /saypaint/job; uint32 little-endian: the part; "
                b"then the part's raw little-endian bytes (dtype, shape and CRC-32 in the job document)")
ARRAY_PART_BYTES = 8 << 20
"""An array is logged in parts of at most this many bytes (chunks stay a few MiB)."""
JOB_SCHEMA = {"title": "saypaint.Job", "description": "The saypaint job IR (see the README)", "type": "object"}
FILE_SCHEMA = {"title": "saypaint.File", "description": "A program file written by a back end (a large one in parts, "
               "their data concatenated in order)", "type": "object",
               "properties": {"name": {"type": "string"}, "media_type": {"type": "string"},
                              "data": {"type": "string"}, "encoding": {"type": "string", "enum": ["utf-8", "base64"]},
                              "part": {"type": "integer", "minimum": 0}, "parts": {"type": "integer", "minimum": 1}},
               "required": ["name", "media_type", "data", "encoding"], "additionalProperties": False}
FILE_PART_BYTES = 8 << 20
"""A program file is logged in parts of at most this many bytes, so no chunk holds a whole large
program and a reader that skips the files never holds one."""
PROFILE = "saypaint"
CANVAS_FRAME = "canvas"
ROOT_FRAME = "world"
"""The root of the job file's transform tree: the robot's base sits at its origin, and no link or
canvas frame shares its name (a URDF link named like it, at the origin, is the same frame)."""


@dataclass
class Topic:
    """Messages for one channel under a Foxglove schema: (log time ns, message) pairs, each message
    the SDK's typed message for a ``foxglove.*`` schema (protobuf) or a JSON-ready dict for the
    others (``foxglove.JSON_SCHEMAS``)."""

    name: str
    schema: str
    messages: list[tuple[int, Any]] = field(default_factory=list)


@dataclass
class Attachment:
    name: str
    media_type: str
    data: bytes


def job_topics(job: Job) -> list[Topic | Attachment]:
    """Every channel the registry's topic providers derive from the job."""
    items: list = []
    for ref in TOPICS.values():
        items.extend(load(ref)(job))
    return items


_ENCODER = json.JSONEncoder(separators=(",", ":"), sort_keys=True, allow_nan=False)   # one for all messages


def _encode(msg: dict) -> bytes:
    return _ENCODER.encode(msg).encode("utf-8")


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while a job file is built or read back: a long job's
    messages and arrays are millions of small dicts and lists, none of them in a cycle, which the
    collector would otherwise walk again and again as they pile up."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def write_job(job: Job, path: str | Path, attachments: Iterable[Attachment] = (),
              topics: Iterable[Topic | Attachment] = (), metadata: dict[str, dict[str, str]] | None = None) -> None:
    """Write the job file atomically: a temporary file in the same folder, renamed into place.
    ``attachments`` are the back ends' program files; ``topics`` the channels back ends computed;
    ``metadata`` more metadata records (name → string map) beside the job's own."""
    with _collector_paused():
        _write_job_file(job, attachments, list(topics), metadata or {}, Path(path))


def _write_job_file(job: Job, attachments: Iterable[Attachment], extra: list,
                    metadata: dict[str, dict[str, str]], target: Path) -> None:
    """The whole job file, written by the Foxglove SDK's MCAP writer into a temporary folder, then
    copied into place atomically (never held whole in memory): every channel the providers
    derive and the back ends computed (the SDK's typed messages as protobuf, the rest as JSON), the
    job, its files, attachments, metadata. Zstd chunks and CRCs everywhere; single-threaded, so the
    bytes are the same on every run."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    def json_schema(name: str, schema: dict):
        return foxglove.Schema(name=name, encoding="jsonschema", data=_encode(schema))

    items = job_topics(job) + extra
    derived = {a.name: a for a in items if isinstance(a, Attachment)}
    options = MCAPWriteOptions(profile=PROFILE, compression_threads=0, calculate_chunk_crcs=True,
                               calculate_data_section_crc=True, calculate_summary_section_crc=True,
                               calculate_attachment_crcs=True)
    context = foxglove.Context()                 # this file's own channels, never a live server's
    with tempfile.TemporaryDirectory(prefix="saypaint-job-") as tmp:
        path = Path(tmp) / "job.mcap"
        writer = foxglove.open_mcap(path, context=context, writer_options=options)
        try:
            for topic in sorted((t for t in items if isinstance(t, Topic)), key=lambda t: t.name):
                typed = foxglove_messages.message_class(topic.schema)
                if typed is not None:
                    channel = foxglove.Channel(topic.name, schema=typed.get_schema(), message_encoding="protobuf",
                                               context=context)
                    for t_ns, msg in topic.messages:
                        channel.log(msg.encode(), log_time=t_ns)
                else:
                    channel = foxglove.Channel(topic.name, message_encoding="json", context=context,
                                               schema=json_schema(topic.schema,
                                                                  foxglove_messages.JSON_SCHEMAS[topic.schema]))
                    for t_ns, msg in topic.messages:
                        channel.log(_encode(msg), log_time=t_ns)
            channel = foxglove.Channel(JOB_TOPIC, schema=json_schema("saypaint.Job", JOB_SCHEMA),
                                       message_encoding="json", context=context)
            doc, arrays = jobjson.dumps_split(job)
            channel.log(doc, log_time=0)
            if arrays:
                channel = foxglove.Channel(ARRAYS_TOPIC, message_encoding=ARRAY_ENCODING, context=context,
                                           schema=foxglove.Schema(name="saypaint.Array", encoding=ARRAY_ENCODING,
                                                                  data=ARRAY_SCHEMA))
                for index, a in enumerate(arrays):
                    raw = memoryview(a).cast("B")
                    for part, at in enumerate(range(0, max(len(raw), 1), ARRAY_PART_BYTES)):
                        channel.log(struct.pack("<II", index, part) + bytes(raw[at:at + ARRAY_PART_BYTES]), log_time=0)
            files = sorted(attachments, key=lambda a: a.name)
            if files:
                channel = foxglove.Channel(FILES_TOPIC, schema=json_schema("saypaint.File", FILE_SCHEMA),
                                           message_encoding="json", context=context)
                for f in files:
                    for message in file_messages(f):
                        channel.log(_encode(message), log_time=0)
            for name in sorted(derived):
                att = derived[name]
                writer.attach(log_time=0, create_time=0, name=att.name, media_type=att.media_type, data=att.data)
            prov = jobjson.provenance_dict(job.provenance)
            writer.write_metadata("saypaint", {"schema_version": str(job.schema_version),
                                               "provenance": json.dumps(prov, sort_keys=True)})
            for name in sorted(metadata):
                writer.write_metadata(name, dict(metadata[name]))
        finally:
            writer.close()
        with open(path, "rb") as written:
            atomic_write(target, written)


def is_utf8(data: bytes) -> bool:
    """Whether ``data`` is UTF-8 text; ASCII (every program saypaint writes) without decoding it."""
    if data.isascii():
        return True
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def file_pieces(data: bytes, text: bool, size: int) -> list[tuple[int, int]]:
    """Where ``data`` is cut into pieces of at most ``size`` bytes (start, end); text only between
    characters."""
    pieces, at = [], 0
    while at < len(data) or not pieces:
        end = min(at + size, len(data))
        while text and end < len(data) and end > at + 1 and (data[end] & 0xC0) == 0x80:
            end -= 1                                  # not inside a UTF-8 character
        pieces.append((at, end))
        at = end
    return pieces


def file_messages(f: Attachment) -> Iterator[dict]:
    """A file's messages on ``/saypaint/files``: one, or its parts in order where it is larger
    than ``FILE_PART_BYTES``; made one at a time, so a large file is never held twice."""
    text = is_utf8(f.data)
    pieces = file_pieces(f.data, text, FILE_PART_BYTES)
    view = memoryview(f.data)
    for k, (start, end) in enumerate(pieces):
        piece = view[start:end]
        msg = {"name": f.name, "media_type": f.media_type,
               "data": str(piece, "utf-8") if text else base64.b64encode(piece).decode("ascii"),
               "encoding": "utf-8" if text else "base64"}
        if len(pieces) > 1:
            msg.update(part=k, parts=len(pieces))
        yield msg


def file_piece(msg: dict) -> tuple[str, str, bytes, int, int]:
    """(name, media type, data, part, parts) of one message."""
    raw = msg["data"].encode("utf-8") if msg["encoding"] == "utf-8" else base64.b64decode(msg["data"])
    return msg["name"], msg["media_type"], raw, int(msg.get("part", 0)), int(msg.get("parts", 1))


def atomic_write(path: Path, data: bytes | BinaryIO) -> None:
    """Write bytes (or a binary file's contents, copied a block at a time) to ``path`` so that it
    is either the old file or the whole new one, and nothing
    else is ever left: the data goes into an unnamed file (Linux ``O_TMPFILE``) that gets a name
    only once complete, so even a SIGKILL leaves nothing behind. Where the file system has no
    unnamed files, a named temporary is used, and the leftovers of a killed writer are removed the
    next time one writes into that folder."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SaypaintError(f"cannot write {path}: folder {folder} does not exist",
                            "create the folder or choose another output path")
    try:
        _write_unnamed(folder, path, data)
        return
    except _NoUnnamedFiles:
        pass
    except OSError as exc:
        raise SaypaintError(f"cannot write {path}: {exc.strerror}",
                            "choose an output path you can write to") from None
    _remove_leftovers(folder, path.name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise SaypaintError(f"cannot write {path}: {exc.strerror}",
                            "choose an output folder you can write to") from None
    try:
        with os.fdopen(fd, "wb") as f:
            _put(f, data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise SaypaintError(f"cannot write {path}: {exc.strerror}",
                            "choose an output path you can write to") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _put(f, data: bytes | BinaryIO) -> None:
    if isinstance(data, (bytes, bytearray, memoryview)):
        f.write(data)
    else:
        shutil.copyfileobj(data, f, 8 << 20)


class _NoUnnamedFiles(Exception):
    """The platform or file system has no O_TMPFILE."""


def _write_unnamed(folder: Path, path: Path, data: bytes) -> None:
    flag = getattr(os, "O_TMPFILE", None)
    if flag is None or not Path("/proc/self/fd").is_dir():
        raise _NoUnnamedFiles
    try:
        fd = os.open(folder, flag | os.O_WRONLY, 0o644)
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL, errno.ENOENT):
            raise _NoUnnamedFiles from None
        raise
    try:
        with os.fdopen(fd, "wb", closefd=False) as f:
            _put(f, data)
            f.flush()
            os.fsync(fd)
        os.fchmod(fd, 0o644)
        # The complete file gets a name beside the target, then takes the target's place.
        staged = folder / f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp"
        if not _link_unnamed(fd, staged):
            raise _NoUnnamedFiles
        try:
            os.replace(staged, path)
        except BaseException:
            staged.unlink(missing_ok=True)
            raise
    finally:
        os.close(fd)


_AT_FDCWD, _AT_EMPTY_PATH = -100, 0x1000


def _link_unnamed(fd: int, target: Path) -> bool:
    """Give the unnamed file ``fd`` the name ``target``: linkat with AT_EMPTY_PATH (it needs
    CAP_DAC_READ_SEARCH), else through /proc/self/fd; False when neither is allowed here."""
    import ctypes
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.linkat(fd, b"", _AT_FDCWD, os.fsencode(target), _AT_EMPTY_PATH) == 0:
            return True
    except (OSError, AttributeError):
        pass
    try:
        os.link(f"/proc/self/fd/{fd}", target, follow_symlinks=True)
        return True
    except OSError:
        return False


def _remove_leftovers(folder: Path, name: str) -> None:
    """Temporaries of writers of ``name`` in ``folder`` whose process is gone (killed mid-write)."""
    for tmp in folder.glob(f".{name}.*.tmp"):
        parts = tmp.name[len(name) + 2:].split(".")
        pid = int(parts[0]) if parts and parts[0].isdigit() else None
        if pid is None:
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except PermissionError:
            pass


_MAGIC_LEN = 8
_FOOTER_CRC_END = _MAGIC_LEN + 4  # the summary CRC and the closing magic follow the covered bytes


def _check_summary_crc(stream, footer: Footer) -> None:
    """The stream reader skips the summary section's CRC; check it as the MCAP spec defines it
    (from the file, the summary being small)."""
    if footer.summary_crc == 0:
        return
    size = os.fstat(stream.fileno()).st_size if hasattr(stream, "fileno") else len(stream.getbuffer())
    start = footer.summary_start or (size - _MAGIC_LEN - 29)
    stream.seek(start)
    if zlib.crc32(stream.read(size - _FOOTER_CRC_END - start)) != footer.summary_crc:
        raise ValueError("crc validation failed in the summary section")


def _corrupt(path: Path, why: str) -> SaypaintError:
    return SaypaintError(f"{path} is not a readable saypaint job file ({why})",
                         "it is truncated or corrupt: re-create it with 'saypaint compile'")


@dataclass
class JobFile:
    """A job file read back: the job, its files and attachments, its messages by topic (decoded JSON)."""

    job: Job
    files: dict[str, Attachment]
    attachments: dict[str, bytes]
    topics: dict[str, list[tuple[int, dict]]]
    """topic → (log time, message as a dict): JSON decoded, protobuf decoded with the file's schema."""
    schemas: dict[str, tuple[str, str, bytes]]
    """topic → (schema name, schema encoding, schema data)."""
    metadata: dict[str, dict[str, str]]


def read_job_file(path: str | Path, messages: bool = True, topics: tuple[str, ...] = (), files: bool = True,
                  attachments: bool = True) -> JobFile:
    """Read and CRC-validate a job file; every record is read, so corruption anywhere is caught,
    but only what is asked for is kept: without ``messages`` only the ``topics`` named are
    decoded, without ``files`` or ``attachments`` the back ends' files or the attachments are
    left out. The file is streamed, not read whole, so reading it costs what is kept."""
    path = Path(path)
    try:
        stream = open(path, "rb", buffering=1 << 20)
    except FileNotFoundError:
        raise SaypaintError(f"job file not found: {path}", "check the path") from None
    except OSError as exc:
        raise SaypaintError(f"cannot read {path}: {exc.strerror}", "check the file's permissions") from None
    with stream, _collector_paused():
        return _job_file_from(path, stream, messages, topics, files, attachments)


def _job_file_from(path: Path, stream, messages: bool, wanted: tuple[str, ...] = (), keep_files: bool = True,
                   keep_attachments: bool = True) -> JobFile:
    """The job file in the binary ``stream`` (read from ``path``, which error messages name)."""
    header = None
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    topics: dict[str, list[tuple[int, dict]]] = {}
    schemas: dict[str, tuple[str, str, bytes]] = {}
    seen_schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    files: dict[str, Attachment] = {}
    parts: dict[int, dict[int, bytes]] = {}
    pieces: dict[str, tuple[str, int, dict[int, bytes]]] = {}
    job_bytes = None
    complete = False
    try:
        # The stream reader checks the data-section CRC (which covers attachments and metadata) and
        # every chunk's CRC as it goes; the seeking reader checks chunks only.
        for record in StreamReader(stream, validate_crcs=True).records:
            if isinstance(record, Header):
                header = record
            elif isinstance(record, Schema):
                seen_schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = seen_schemas.get(record.schema_id)
                if schema is not None and record.topic not in schemas:
                    schemas[record.topic] = (schema.name, schema.encoding, bytes(schema.data))
                topics.setdefault(record.topic, [])
            elif isinstance(record, Message):
                topic = channels[record.channel_id].topic
                if topic == JOB_TOPIC:
                    job_bytes = bytes(record.data)
                elif topic == ARRAYS_TOPIC:
                    index, part = struct.unpack_from("<II", record.data)
                    parts.setdefault(index, {})[part] = record.data[8:]
                elif topic == FILES_TOPIC:
                    if keep_files:
                        name, media_type, raw, part, count = file_piece(json.loads(record.data))
                        pieces.setdefault(name, (media_type, count, {}))[2][part] = raw
                elif messages or topic in wanted:
                    topics[topic].append((record.log_time, _decoded(channels[record.channel_id],
                                                                    seen_schemas, record.data)))
            elif isinstance(record, Attachment_):
                if keep_attachments:
                    attachments[record.name] = bytes(record.data)
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                complete, footer = True, record
        if complete:
            _check_summary_crc(stream, footer)                 # once the reader is done with the stream
    except Exception as exc:  # the mcap reader raises many types on damaged input
        raise _corrupt(path, f"{type(exc).__name__}: {exc}".strip(": ")) from None
    if not complete or header is None:
        raise _corrupt(path, "it ends before its footer")
    if header.profile != PROFILE or job_bytes is None:
        raise _corrupt(path, "it holds no saypaint job")
    for internal in (JOB_TOPIC, FILES_TOPIC, ARRAYS_TOPIC):
        topics.pop(internal, None)
        schemas.pop(internal, None)
    if any(i != k for k, i in enumerate(sorted(parts))) or \
            any(sorted(p) != list(range(len(p))) for p in parts.values()):
        raise _corrupt(path, "its per-sample arrays are incomplete")
    for name, (media_type, count, got) in pieces.items():
        if sorted(got) != list(range(count)):
            raise _corrupt(path, f"its program file {name!r} is incomplete")
        files[name] = Attachment(name, media_type, b"".join(got[k] for k in range(count)))
    arrays = []
    for index in sorted(parts):       # each array's parts let go as it is joined: one copy at a time
        arrays.append(b"".join(v for _, v in sorted(parts.pop(index).items())))
    return JobFile(jobjson.loads(job_bytes, arrays), files, attachments, topics, schemas, metadata)


def _decoded(channel: Channel, schemas: dict[int, Schema], data: bytes) -> dict:
    if channel.message_encoding == "protobuf":
        from saypaint.job.protodecode import decode
        schema = schemas[channel.schema_id]
        return decode(schema.name, schema.data, data)
    return json.loads(data)


def read_job(path: str | Path) -> Job:
    """The job alone: no messages, files or attachments kept."""
    return read_job_file(path, messages=False, files=False, attachments=False).job
