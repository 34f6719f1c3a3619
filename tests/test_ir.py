import dataclasses

import numpy as np
import pytest
from conftest import random_job

from saypaint.errors import SaypaintError
from saypaint.job import jobjson
from saypaint.job.ir import Canvas, Job, LinkMesh, Plan, Stroke


def test_json_round_trip_is_exact():
    job = random_job(3)
    data = jobjson.dumps(job)
    back = jobjson.loads(data)
    assert jobjson.dumps(back) == data
    for a, b in zip(job.strokes, back.strokes):
        assert a.points.tobytes() == b.points.tobytes()  # bit-for-bit floats
        assert a.color == b.color
    assert back.trajectory.t.tobytes() == job.trajectory.t.tobytes()
    assert np.array_equal(back.target, job.target)
    assert back.canvas.height_m == job.canvas.height_m
    assert back.prompt == "ünïcode prompt"


def test_arrays_are_read_only_and_dataclasses_frozen():
    job = random_job()
    with pytest.raises(ValueError):
        job.strokes[0].points[0, 0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        job.prompt = "x"


@pytest.mark.parametrize("build, field", [
    (lambda: Stroke(points=np.zeros((3, 2)), widths=np.ones(3), color=(0, 0, 0)), "stroke.points"),
    (lambda: Stroke(points=np.zeros((4, 2)), widths=-np.ones(4), color=(0, 0, 0)), "stroke.widths"),
    (lambda: Stroke(points=np.full((4, 2), np.nan), widths=np.ones(4), color=(0, 0, 0)), "stroke.points"),
    (lambda: Stroke(points=np.zeros((4, 2)), widths=np.ones(4), color=(0, 2, 0)), "stroke.color"),
    (lambda: Stroke(points=np.zeros((4, 2)), widths=np.ones(4), color=(0, 0, 0), opacity=0), "stroke.opacity"),
    (lambda: Canvas(width_m=-1, height_m=1), "canvas.width_m"),
    (lambda: Canvas(width_m=1, height_m=1, raster_width=0), "canvas.raster_width"),
    (lambda: Canvas(width_m=1, height_m=1, pose=np.ones((4, 4))), "canvas.pose"),
    (lambda: Plan(order=[0, 1], reverse=[True]), "plan.reverse"),
    (lambda: LinkMesh("base", b"<?xml", (0, 0, 0), (0, 0, 0)), "joint_trajectory.meshes[base]"),
    (lambda: LinkMesh("base", b"glTF", (0, 0, np.inf), (0, 0, 0)), "joint_trajectory.meshes[base].xyz"),
])
def test_validation_names_the_field(build, field):
    with pytest.raises(SaypaintError) as err:
        build()
    assert field in str(err.value)


def test_job_cross_checks():
    c = Canvas(width_m=1, height_m=1)
    s = Stroke(points=np.zeros((4, 2)), widths=np.ones(4), color=(0, 0, 0), paint=0)
    with pytest.raises(SaypaintError, match="no palette"):
        Job(canvas=c, strokes=(s,))
    s2 = dataclasses.replace(s, paint=None)
    with pytest.raises(SaypaintError, match="plan.order"):
        Job(canvas=c, strokes=(s2, s2), plan=Plan(order=[0, 0], reverse=[False, False]))
    with pytest.raises(SaypaintError, match="target"):
        Job(canvas=c, target=np.zeros((3, 3, 3), dtype=np.uint8))


def test_loading_validates_like_construction():
    doc = jobjson.job_to_dict(random_job())
    doc["strokes"][0]["widths"][0] = 0.0
    with pytest.raises(SaypaintError, match="stroke.widths"):
        jobjson.job_from_dict(doc)
    doc = jobjson.job_to_dict(random_job())
    del doc["canvas"]
    with pytest.raises(SaypaintError, match="canvas"):
        jobjson.job_from_dict(doc)
    doc = jobjson.job_to_dict(random_job())
    doc["schema_version"] = 99
    with pytest.raises(SaypaintError, match="schema version 99"):
        jobjson.job_from_dict(doc)


def test_per_sample_arrays_are_stored_packed_exactly_and_checked_on_loading():
    import json
    job = random_job()
    data = jobjson.dumps(job)
    doc = json.loads(data)
    assert set(doc["trajectory"]["position"]) == {"dtype", "shape", "base64"}
    back = jobjson.loads(data)
    assert np.array_equal(back.trajectory.position, job.trajectory.position)
    assert np.array_equal(back.joint_trajectory.qdd, job.joint_trajectory.qdd)
    assert jobjson.job_from_dict(jobjson.job_to_dict(job)).trajectory.t.tolist() == job.trajectory.t.tolist()
    for field, value, words in [("shape", [999, 3], "bytes for shape"), ("dtype", "<f2", "packed array with dtype"),
                                ("base64", "not base64!", "invalid job document")]:
        bad = json.loads(data)
        bad["trajectory"]["position"][field] = value
        with pytest.raises(SaypaintError, match=words):
            jobjson.loads(json.dumps(bad).encode())


def test_polyline_to_bezier_is_exact_and_canvas_pixels_flip_y():
    s = Stroke(points=np.array([[0.0, 0.0], [0.3, 0.6], [0.9, 0.6]]), widths=np.array([1.0, 2.0, 3.0]),
               color=(0, 0, 0), kind="polyline")
    ctrl, w = s.bezier_points()
    assert ctrl.shape == (7, 2) and np.allclose(ctrl[3], [0.3, 0.6]) and np.allclose(ctrl[1], [0.1, 0.2])
    assert np.allclose(w, [1, 4 / 3, 5 / 3, 2, 7 / 3, 8 / 3, 3])
    assert s.length_m() == pytest.approx(np.hypot(0.3, 0.6) + 0.6)
    c = Canvas(width_m=2.0, height_m=1.0, raster_width=200, raster_height=100)
    assert np.allclose(c.to_pixels([[0.0, 1.0], [2.0, 0.0]]), [[0, 0], [200, 100]])
    assert np.allclose(c.from_pixels(c.to_pixels([[0.3, 0.7]])), [[0.3, 0.7]])


def test_the_irs_arrays_are_shared_between_jobs_only_where_nothing_can_write_to_them():
    from saypaint.job.ir import frozen_array, immutable
    mine = np.arange(6.0)
    kept = frozen_array("x", mine, np.float64, (None,))
    assert kept is not mine and not kept.flags.writeable
    mine[0] = 99.0
    assert kept[0] == 0.0                                           # a writable array is copied
    assert frozen_array("x", kept, np.float64, (None,)) is kept     # a frozen one is shared
    assert frozen_array("x", kept, np.float32, (None,)) is not kept
    view = mine[1:]
    view.setflags(write=False)
    assert not immutable(view) and frozen_array("x", view, np.float64, (None,)) is not view
    raw = np.frombuffer(b"\0" * 16, dtype=np.float64)                # a job file's bytes
    assert immutable(raw) and frozen_array("x", raw, np.float64, (2,)) is raw
    assert not immutable(np.frombuffer(bytearray(16), dtype=np.float64))
    assert frozen_array("x", kept[::2], np.float64, (3,)).flags.c_contiguous
