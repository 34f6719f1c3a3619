"""Every program says where it is, so a stopped job can be resumed from what its controller reports."""
import numpy as np
import pytest
from pygcode import Line
from test_backends import _run_backend, timed, tiny_job

from saypaint.backends.programs import moving_samples, spray_starts
from saypaint.backends.urscript_grammar import parse


@pytest.fixture(scope="module")
def solved():
    return _run_backend("arm", timed(tiny_job("two_cans")))


def test_the_urscript_reports_each_poses_sample_before_it(solved):
    job, files = solved
    statements = parse(files["program.script"].decode())
    reported = [s.args for k, s in enumerate(statements[:-1]) if s.kind == "progress"
                and statements[k + 1].kind == "servoj"]
    poses = [s for s in statements if s.kind == "servoj"]
    assert len(reported) == len(poses)                      # each pose right after its report
    keep = moving_samples(job.joint_trajectory.q, job.trajectory.spray, job.trajectory.paint)
    assert [v for _, v in reported] == keep.tolist() and {r for r, _ in reported} == {24}
    np.testing.assert_allclose([p.args[0] for p in poses], job.joint_trajectory.q[keep], atol=1e-6)


def test_a_program_that_ran_to_its_end_halts_when_run_again(solved):
    job, files = solved
    statements = parse(files["program.script"].decode())
    kinds = [s.kind for s in statements]
    start = kinds.index("guard")
    assert kinds[start:start + 4] == ["guard", "guard_popup", "halt", "guard_end"] and start < kinds.index("movej")
    last = [s.args[1] for s in statements if s.kind == "progress"][-1]
    assert statements[start].args == (24, last)                 # the register holds this after the last pose
    assert "already run to its end" in statements[start + 1].args[0]


def test_a_program_reports_on_the_register_the_machine_names(solved):
    from test_backends import on_machine
    job, _ = solved
    _, files = _run_backend("arm", on_machine(job, progress_register=40))
    assert b"write_output_integer_register(40, " in files["program.script"]
    assert b"write_output_integer_register(24, " not in files["program.script"]


def test_the_gcode_numbers_each_stretch_of_spraying_by_its_stroke_and_sample(solved):
    job, _ = solved
    _, files = _run_backend("gcode", job)
    lines = [Line(text) for text in files["program.gcode"].decode().splitlines()]
    comments = [ln.comment.text for ln in lines if ln.comment is not None and "stroke" in ln.comment.text]
    starts = spray_starts(job.trajectory)
    assert comments == [f"stroke {stroke}, sample {k}" for _, k, stroke in starts] and len(starts) >= 2
    tr = job.trajectory
    assert all(tr.spray[k] and not tr.spray[k - 1] and tr.stroke[k] == s for _, k, s in starts)
