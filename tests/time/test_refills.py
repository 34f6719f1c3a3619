"""Where a can runs out: full cans at can changes or between strokes, never inside one; each
can's paint within its capacity; the programs telling the operator, and verify checking it."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "backends"))
from test_backends import PALETTE, default_motion, on_machine, timed  # noqa: E402

from saypaint.compiler.time.paint_use import paint_use_figures, volumes_per_can  # noqa: E402
from saypaint.compiler.time.refills import can_numbers, plan_refills  # noqa: E402
from saypaint.errors import SaypaintError  # noqa: E402
from saypaint.job.ir import Canvas, Job, Stroke  # noqa: E402


def test_a_run_longer_than_a_can_gets_full_cans_between_strokes():
    r = plan_refills(np.zeros(3, dtype=int), np.arange(3), np.array([0.3, 0.3, 0.3]), {0}, 0.5)
    assert r.between == {1, 2} and not r.at_loads


def test_a_can_that_will_not_last_is_replaced_at_the_load_that_comes_anyway():
    r = plan_refills(np.array([0, 0, 1, 0]), np.arange(4), np.array([0.3, 0.1, 0.1, 0.3]), {0, 2, 3}, 0.5)
    assert r.at_loads == {3} and not r.between
    # Enough left for the next run: the partly used can goes back in.
    r = plan_refills(np.array([0, 1, 0]), np.arange(3), np.array([0.2, 0.1, 0.2]), {0, 1, 2}, 0.5)
    assert r.count == 0


def test_a_refill_never_splits_a_stroke_turned_at_its_cusps():
    # Pieces 0 and 1 are one stroke: the full can goes in before it, not between its pieces.
    r = plan_refills(np.zeros(3, dtype=int), np.array([0, 1, 1]), np.array([0.3, 0.15, 0.15]), {0}, 0.5)
    assert r.between == {1}
    with pytest.raises(SaypaintError, match="more than a can holds.*can_capacity_ml"):
        plan_refills(np.zeros(2, dtype=int), np.array([0, 0]), np.array([0.3, 0.3]), {0}, 0.5)


def test_each_sample_knows_which_can_of_its_colour_it_sprays_from():
    t = np.arange(6.0)
    paint = np.array([0, 0, 1, 1, 0, 0])
    np.testing.assert_array_equal(can_numbers(t, paint, [(1.0, 0), (3.5, 1)]), [0, 1, 0, 0, 1, 1])


def _lines(paints, ys, xs=(0.05, 0.35)) -> Job:
    canvas = Canvas(width_m=0.4, height_m=0.3, raster_width=80, raster_height=60)
    strokes = tuple(Stroke(points=np.array([[xs[0], y], [xs[1], y]]), widths=np.full(2, 0.02), kind="polyline",
                           color=PALETTE.paints[p].rgb, paint=p) for p, y in zip(paints, ys))
    return Job(canvas=canvas, strokes=strokes, palette=PALETTE, motion=default_motion())


@pytest.fixture(scope="module")
def refilled():
    """Six lines of one can and two of another, the cans holding 2.5 lines' worth of paint."""
    job = _lines([0] * 6 + [1] * 2, [0.03 + 0.04 * k for k in range(6)] + [0.06, 0.2])
    plain = timed(job)
    line_m3 = paint_use_figures(plain)["paint_use_ml"][PALETTE.paints[0].name] * 1e-6 / 6
    return plain, timed(on_machine(job, can_capacity_ml=2.5 * line_m3 * 1e6)), line_m3


def test_no_can_sprays_more_than_it_holds_and_the_refills_wait_at_rest(refilled):
    plain, job, line_m3 = refilled
    tr = job.trajectory
    assert plain.trajectory.can is None and tr.can is not None
    capacity = job.machine.can_capacity_m3
    used = volumes_per_can(tr, job.motion.flow_m3_s)
    assert max(used.values()) <= capacity * (1 + 1e-9)
    assert sorted(k for k in used if k[0] == 0) == [(0, 0), (0, 1), (0, 2)]          # six lines: three cans
    assert paint_use_figures(job)["cans_to_buy"][PALETTE.paints[0].name] == 3
    assert paint_use_figures(job)["full_cans_put_in"] == 2
    change = np.flatnonzero(np.diff(tr.can) != 0) + 1
    same_paint = change[tr.paint[change] == tr.paint[change - 1]]
    assert len(same_paint) == 2
    for k in same_paint:
        assert not tr.spray[k - 1:k + 1].any()
        still = np.all(tr.position[k - 10:k + 10] == tr.position[k], axis=1)
        assert still.all()                                                        # at rest, the tool swapped
    # Each stop costs about a can change: the job is longer by two of them, less the travel they replace.
    extra = tr.duration_s - plain.trajectory.duration_s
    assert 2 * job.motion.can_change_s - 2.0 <= extra <= 2 * job.motion.can_change_s + 2.0


def test_the_programs_tell_the_operator_to_load_a_full_can_and_verify_checks_it(refilled, tmp_path):
    from saypaint.backends.verify import verify
    from saypaint.passes import get_step, run_step
    _, job, _ = refilled
    solved, files = run_step(get_step("arm"), job, {})[:2]
    script = files["program.script"].decode()
    assert script.count('popup("Load a full spray can 0') == 2
    path = tmp_path / "program.script"
    path.write_bytes(files["program.script"])
    assert verify(solved, [path]) == []
    path.write_text(script.replace("Load a full spray can 0", "Load spray can 0"))
    assert any("not the job's cans" in p for p in verify(solved, [path]))
    # A can that would hold less than the job sprays from it fails the job itself.
    smaller = on_machine(solved, can_capacity_ml=solved.machine.can_capacity_m3 * 1e6 / 2)
    assert any("spray more than" in p and "a can holds" in p for p in verify(smaller, []))
    _, gcode = run_step(get_step("gcode"), job, {})[:2]
    text = gcode["program.gcode"].decode()
    assert text.count("M0 (load a full spray can 0") == 2


def test_a_can_that_would_not_last_goes_in_full_at_its_next_load():
    # A horizontal line under a vertical one under another horizontal: the order is A, B, A.
    canvas = Canvas(width_m=0.4, height_m=0.3, raster_width=80, raster_height=60)
    a1 = Stroke(points=np.array([[0.05, 0.15], [0.35, 0.15]]), widths=np.full(2, 0.02), kind="polyline",
                color=PALETTE.paints[0].rgb, paint=0)
    b = Stroke(points=np.array([[0.2, 0.02], [0.2, 0.28]]), widths=np.full(2, 0.02), kind="polyline",
               color=PALETTE.paints[1].rgb, paint=1)
    a2 = Stroke(points=np.array([[0.05, 0.16], [0.35, 0.16]]), widths=np.full(2, 0.02), kind="polyline",
                color=PALETTE.paints[0].rgb, paint=0)
    job = Job(canvas=canvas, strokes=(a1, b, a2), palette=PALETTE, motion=default_motion())
    plain = timed(job)
    assert list(np.array([0, 1, 0])) == [int(job.strokes[i].paint) for i in plain.plan.order]
    line_ml = paint_use_figures(plain)["paint_use_ml"][PALETTE.paints[0].name] / 2
    full = timed(on_machine(job, can_capacity_ml=1.5 * line_ml))
    assert full.trajectory.duration_s == pytest.approx(plain.trajectory.duration_s, abs=1e-9)   # no stop added
    assert paint_use_figures(full)["full_cans_put_in"] == 1
    from saypaint.backends.programs import tool_events
    tool = tool_events(full.trajectory)
    assert len(tool.loads) == 3 and tool.full == {tool.loads[2][0]}


def test_a_job_file_records_the_paint_it_uses(tmp_path):
    import json

    from saypaint.job.mcapio import read_job_file
    svg = Path(__file__).resolve().parents[2] / "examples" / "girl_on_grass.svg"
    out = tmp_path / "girl.mcap"
    from click.testing import CliRunner

    from saypaint.cli import main
    r = CliRunner().invoke(main, ["compile", str(svg), "-o", str(out), "-q", "--backend", "none",
                                  "--set", "machine.can_capacity_ml=0.4"])
    assert r.exit_code == 0, r.output
    f = read_job_file(out)
    record = f.metadata["paint_use"]
    figures = paint_use_figures(f.job)
    assert json.loads(record["paint_use_ml"]) == pytest.approx(figures["paint_use_ml"])
    assert json.loads(record["cans_to_buy"]) == figures["cans_to_buy"]
    assert float(record["can_capacity_ml"]) == pytest.approx(0.4)
    assert int(record["full_cans_put_in"]) >= 1 and max(json.loads(record["cans_to_buy"]).values()) >= 2


def test_a_tool_of_several_slots_swaps_the_full_can_into_the_slot_in_use(refilled, tmp_path):
    import dataclasses

    from saypaint.backends.verify import verify
    from saypaint.passes import get_step, run_step
    _, job, _ = refilled
    two = timed(job.replace(motion=dataclasses.replace(job.motion, slots=2), plan=None, trajectory=None))
    assert paint_use_figures(two)["full_cans_put_in"] == 2
    solved, files = run_step(get_step("arm"), two, {})[:2]
    script = files["program.script"].decode()
    assert script.count('popup("Load a full spray can 0 into slot') == 2
    path = tmp_path / "program.script"
    path.write_bytes(files["program.script"])
    assert verify(solved, [path]) == []
