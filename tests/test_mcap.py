import json

import jsonschema
import numpy as np
import pytest
from conftest import random_job

import saypaint
from saypaint.errors import SaypaintError
from saypaint.job import jobjson
from saypaint.job.foxglove_messages import JSON_SCHEMAS, message_class, rotation_to_quaternion, rotations_to_quaternions
from saypaint.job.mcapio import read_job_file, write_job


def _foxglove_messages_match_schemas(jf):
    """Every channel's schema is Foxglove's published one (the SDK's FileDescriptorSet, or the JSON
    Schema of a ROS 2 name Foxglove reads) and its messages parse under it: protobuf strictly on
    reading (each message encodes back to its bytes), JSON against the JSON Schema here."""
    count = 0
    for topic, msgs in jf.topics.items():
        name, encoding, data = jf.schemas[topic]
        if encoding == "protobuf":
            assert message_class(name).get_schema().data == data, f"{topic}: {name} is not the SDK's schema"
            count += len(msgs)
            continue
        assert encoding == "jsonschema" and name in JSON_SCHEMAS, f"{topic} uses unknown schema {name}"
        schema = json.loads(data)
        assert schema == JSON_SCHEMAS[name]
        for _, msg in msgs:
            jsonschema.validate(msg, schema)
            count += 1
    return count


def test_job_file_round_trip_and_channels(tmp_path, examples):
    job = saypaint.load_input(examples / "girl_on_grass.svg")
    path = tmp_path / "job.mcap"
    write_job(job, path)
    jf = read_job_file(path)
    assert jobjson.dumps(jf.job) == jobjson.dumps(job)
    assert {"/saypaint/preview", "/saypaint/strokes", "/saypaint/log", "/tf"} <= set(jf.topics)
    assert _foxglove_messages_match_schemas(jf) >= 4
    scene = jf.topics["/saypaint/strokes"][0][1]
    strokes = [e for e in scene["entities"] if e["id"] == "strokes"][0]
    assert len(strokes["lines"]) == len(job.strokes)
    assert jf.metadata["saypaint"]["schema_version"] == str(saypaint.SCHEMA_VERSION)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_full_job_file_with_target_validates(tmp_path):
    job = random_job()
    write_job(job, tmp_path / "j.mcap")
    jf = read_job_file(tmp_path / "j.mcap")
    assert "/saypaint/target" in jf.topics
    _foxglove_messages_match_schemas(jf)
    assert jobjson.dumps(jf.job) == jobjson.dumps(job)


def test_the_mcap_library_reads_it_with_crc_validation(tmp_path, examples):
    from mcap.reader import make_reader
    write_job(saypaint.load_input(examples / "girl_on_grass.svg"), tmp_path / "j.mcap")
    with open(tmp_path / "j.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        topics = {c.topic for _, c, _ in reader.iter_messages()}
    assert "/saypaint/strokes" in topics


def test_every_damaged_byte_is_detected(tmp_path, simple_svg):
    write_job(saypaint.load_input(simple_svg), tmp_path / "j.mcap")
    data = (tmp_path / "j.mcap").read_bytes()
    bad = tmp_path / "bad.mcap"
    for offset in range(0, len(data), max(1, len(data) // 300)):
        damaged = bytearray(data)
        damaged[offset] ^= 0x41
        bad.write_bytes(bytes(damaged))
        with pytest.raises(SaypaintError, match="truncated or corrupt"):
            read_job_file(bad)
    for cut in (10, len(data) // 2, len(data) - 1):
        bad.write_bytes(data[:cut])
        with pytest.raises(SaypaintError, match="truncated or corrupt"):
            read_job_file(bad)


def test_a_reader_keeps_only_what_it_asks_for_and_still_checks_every_byte(tmp_path):
    from saypaint.job.mcapio import Attachment
    job = random_job()
    write_job(job, tmp_path / "j.mcap", [Attachment("program.script", "text/plain", b"def job():\nend\n")],
              [Attachment("robot.urdf", "application/xml", b"<robot name='r'/>")])
    whole = read_job_file(tmp_path / "j.mcap")
    assert whole.files and whole.attachments and whole.topics["/saypaint/strokes"]
    lean = read_job_file(tmp_path / "j.mcap", messages=False, files=False, attachments=False)
    assert lean.files == {} and lean.attachments == {} and not lean.topics["/saypaint/strokes"]
    assert jobjson.dumps(lean.job) == jobjson.dumps(whole.job)
    data = bytearray((tmp_path / "j.mcap").read_bytes())
    data[len(data) // 3] ^= 0x41                              # damage where the files and channels lie
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    with pytest.raises(SaypaintError, match="truncated or corrupt"):
        saypaint.read_job(tmp_path / "bad.mcap")


def test_quaternion_from_rotation():
    for angle in (0.0, 0.3, np.pi - 1e-3, -2.0):
        c, s = np.cos(angle), np.sin(angle)
        r = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        q = rotation_to_quaternion(r)
        assert np.allclose(q, [np.sin(angle / 2), 0, 0, np.cos(angle / 2)], atol=1e-9)


def test_quaternions_of_many_rotations_at_once_take_every_branch():
    from scipy.spatial.transform import Rotation
    turns = [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]  # trace ≤ 0: each axis
    m = np.concatenate([Rotation.random(200, random_state=3).as_matrix(), turns]).reshape(12, 17, 3, 3)
    q = rotations_to_quaternions(m)
    assert q.shape == (12, 17, 4) and np.all(q[..., 3] >= 0)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    assert np.allclose(Rotation.from_quat(q.reshape(-1, 4)).as_matrix(), m.reshape(-1, 3, 3), atol=1e-12)
    assert np.allclose(q.reshape(-1, 4)[-3:, :3], np.eye(3))                 # 180° about x, y, z
    assert rotation_to_quaternion(m[0, 5]) == tuple(q[0, 5])


def test_the_garbage_collector_is_as_it_was_after_a_job_file_is_written_or_read(tmp_path, simple_svg):
    import gc
    job = saypaint.load_input(simple_svg)
    for enabled in (True, False):
        gc.enable() if enabled else gc.disable()
        try:
            write_job(job, tmp_path / "j.mcap")
            assert gc.isenabled() == enabled
            read_job_file(tmp_path / "j.mcap")
            assert gc.isenabled() == enabled
        finally:
            gc.enable()


def test_per_sample_arrays_ride_beside_the_document_as_raw_bytes(tmp_path, monkeypatch):
    """The job document names each array's dtype, shape and CRC; the bytes are raw little-endian
    messages of their own channel, read back exactly. An older file's base64 arrays still read, and
    a damaged array is refused."""
    from mcap.reader import make_reader

    from saypaint.job import mcapio
    job = random_job()
    path = tmp_path / "j.mcap"
    monkeypatch.setattr(mcapio, "ARRAY_PART_BYTES", 64)            # many parts per array
    write_job(job, path)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        doc, parts = None, 0
        for _, channel, message in reader.iter_messages():
            if channel.topic == "/saypaint/job":
                doc = json.loads(message.data)
            elif channel.topic == "/saypaint/arrays":
                assert channel.message_encoding == "saypaint.array"
                parts += 1
    assert "base64" not in json.dumps(doc["trajectory"]) and "base64" not in json.dumps(doc["joint_trajectory"])
    ref = doc["trajectory"]["position"]
    assert ref["dtype"] == "<f8" and ref["shape"] == list(job.trajectory.position.shape) and "crc32" in ref
    assert parts > len(doc["trajectory"])
    assert jobjson.dumps(read_job_file(path).job) == jobjson.dumps(job)
    # A file written before the arrays moved out keeps them in its document: read as it was.
    monkeypatch.setattr(jobjson, "dumps_split", lambda j: (jobjson.dumps(j), []))
    write_job(job, tmp_path / "old.mcap")
    assert jobjson.dumps(read_job_file(tmp_path / "old.mcap").job) == jobjson.dumps(job)


def test_an_array_whose_bytes_do_not_match_its_crc_is_refused():
    job = random_job()
    doc, arrays = jobjson.dumps_split(job)
    raw = [bytes(memoryview(a).cast("B")) for a in arrays]
    assert jobjson.dumps(jobjson.loads(doc, raw)) == jobjson.dumps(job)
    damaged = list(raw)
    damaged[1] = bytes([damaged[1][0] ^ 1]) + damaged[1][1:]
    with pytest.raises(SaypaintError, match="fails its CRC-32"):
        jobjson.loads(doc, damaged)
    with pytest.raises(SaypaintError, match="bytes for shape"):
        jobjson.loads(doc, [r[:-8] if k == 0 else r for k, r in enumerate(raw)])


def test_a_large_program_file_rides_in_parts_and_reads_back_whole(tmp_path, monkeypatch):
    """No chunk holds a whole large program: a file over the part size is split (text only
    between characters), and the parts read back as the file; an incomplete file is refused."""
    from mcap.reader import make_reader

    from saypaint.job import mcapio
    from saypaint.job.mcapio import Attachment
    monkeypatch.setattr(mcapio, "FILE_PART_BYTES", 64)
    text = ("servoj([0.1, 0.2], t=0.008)  # dépôt ✓\n" * 40).encode()
    binary = bytes(range(256)) * 3
    files = [Attachment("program.script", "text/plain", text),
             Attachment("blob.bin", "application/octet-stream", binary), Attachment("empty.txt", "text/plain", b"")]
    path = tmp_path / "j.mcap"
    write_job(random_job(), path, files)
    with open(path, "rb") as f:
        messages = [json.loads(m.data) for _, c, m in make_reader(f, validate_crcs=True).iter_messages()
                    if c.topic == "/saypaint/files"]
    by_name = {}
    for m in messages:
        jsonschema.validate(m, mcapio.FILE_SCHEMA)
        by_name.setdefault(m["name"], []).append(m)
    script = by_name["program.script"]
    assert len(script) >= -(-len(text) // 64) and all(m["parts"] == len(script) for m in script)
    assert all(len(m["data"].encode()) <= 64 for m in script) and "".join(m["data"] for m in script).encode() == text
    assert [m["part"] for m in by_name["blob.bin"]] == list(range(12)) and "part" not in by_name["empty.txt"][0]
    got = read_job_file(path).files
    assert got["program.script"].data == text and got["blob.bin"].data == binary and got["empty.txt"].data == b""
    # One part lost: the file is refused, not read short.
    real = mcapio.file_messages
    monkeypatch.setattr(mcapio, "file_messages", lambda f: list(real(f))[:-1] if f.name == "blob.bin" else real(f))
    write_job(random_job(), tmp_path / "short.mcap", files)
    with pytest.raises(SaypaintError, match="program file 'blob.bin' is incomplete"):
        read_job_file(tmp_path / "short.mcap")
    assert read_job_file(tmp_path / "short.mcap", files=False).files == {}
