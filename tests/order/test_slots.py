"""A tool of several slots: paging the cans under the painting order, the time it saves, and the
programs that select the slots (URScript outputs, G-code tool numbers, a ROS 2 topic), checked
by verify and read back by each ecosystem's library."""
import itertools
import re

import numpy as np
import pytest
from conftest import default_motion

import saypaint
from saypaint.backends.verify import verify
from saypaint.compiler.analysis.duration import time_figures, trajectory_schedule
from saypaint.compiler.order.slots import fewest_swaps, page_slots, schedule_of
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke


def fewest_swaps_by_search(cans, slots: int) -> int:
    """The true fewest swaps for this order: every choice of which loaded can to take out."""
    best = [10 ** 9]

    def go(k, loaded: frozenset, swaps: int):
        if swaps >= best[0]:
            return
        if k == len(cans):
            best[0] = swaps
            return
        c = cans[k]
        if c in loaded:
            go(k + 1, loaded, swaps)
        elif len(loaded) < slots:
            go(k + 1, loaded | {c}, swaps)
        else:
            for out in loaded:
                go(k + 1, (loaded - {out}) | {c}, swaps + 1)
    go(0, frozenset(), 0)
    return best[0]


@pytest.mark.parametrize("seed", range(40))
def test_paging_takes_the_fewest_swaps_any_schedule_can(seed):
    rng = np.random.default_rng(seed)
    cans = rng.integers(0, rng.integers(2, 7), size=rng.integers(1, 11)).tolist()
    slots = int(rng.integers(1, 4))
    schedule = page_slots(cans, slots)
    assert schedule.swaps == fewest_swaps_by_search(cans, slots)
    assert schedule.swaps >= fewest_swaps(cans, slots)
    assert schedule_of(cans, schedule.slot).event == schedule.event       # the plan's slots say the same
    changes = sum(a != b for a, b in itertools.pairwise(cans))
    assert schedule.swaps + schedule.switches == changes                  # each change is one or the other
    assert schedule.slot.max() < slots


def test_paging_takes_out_a_can_no_later_stroke_needs_first():
    # A, B, C, A on two slots: C must come in; B is never needed again, A is: B goes.
    schedule = page_slots([0, 1, 2, 0], 2)
    assert schedule.slot.tolist() == [0, 1, 1, 0]
    assert schedule.event == ("load", "load", "swap", "switch")
    assert (schedule.swaps, schedule.switches) == (1, 2)
    # Several cans needed again: the one needed last goes.
    assert page_slots([0, 1, 2, 3, 1, 0, 2], 3).event[3] == "swap"
    assert page_slots([0, 1, 2, 3, 1, 0, 2], 3).slot[3] == 2              # C (needed last) goes, not A or B
    assert page_slots([0, 1, 2, 0, 1, 2], 3).swaps == 0
    assert fewest_swaps([0, 1, 2, 3, 1], 2) == 2


def test_runs_move_past_free_neighbours_to_save_swaps():
    from saypaint.compiler.order.slots import fewer_swaps, schedule_cost
    free = np.zeros((4, 4), dtype=bool)
    # A B A B on one slot: three swaps; the second A moves next to the first: one.
    order = fewer_swaps([0, 1, 0, 1], free, 1, 15.0, 0.5)
    assert [[0, 1, 0, 1][r] for r in order] in ([0, 0, 1, 1], [1, 1, 0, 0])
    # The B between must come before the second A: the first A moves instead, after the Bs.
    held = free.copy()
    held[1, 2] = True
    order = fewer_swaps([0, 1, 0, 1], held, 1, 15.0, 0.5)
    assert order.index(1) < order.index(2) and [[0, 1, 0, 1][r] for r in order] == [1, 1, 0, 0]
    # Every run held in place: nothing moves.
    assert fewer_swaps([0, 1, 0, 1], np.triu(np.ones((4, 4), dtype=bool), 1), 1, 15.0, 0.5) == [0, 1, 2, 3]
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(2, 9))
        cans = rng.integers(0, 5, n).tolist()
        before = np.triu(rng.random((n, n)) < 0.2, 1)
        slots = int(rng.integers(1, 4))
        order = fewer_swaps(cans, before, slots, 15.0, 0.5)
        assert sorted(order) == list(range(n))
        rank = np.argsort(order)
        assert all(rank[i] < rank[j] for i, j in zip(*np.nonzero(before)))          # precedence kept
        assert schedule_cost([cans[r] for r in order], slots, 15.0, 0.5) <= schedule_cost(cans, slots, 15.0, 0.5)


PALETTE = Palette(paints=(Paint("red", (0.9, 0.1, 0.1)), Paint("blue", (0.1, 0.2, 0.9)),
                          Paint("green", (0.1, 0.7, 0.2))))


def crossing_job(slots: int) -> Job:
    """Four strokes across one spot in cans red, blue, green, red: the picture fixes their order."""
    canvas = Canvas(width_m=0.4, height_m=0.3, raster_width=80, raster_height=60)
    ends = [((0.05, 0.15), (0.35, 0.15)), ((0.2, 0.03), (0.2, 0.27)), ((0.08, 0.05), (0.32, 0.25)),
            ((0.08, 0.25), (0.32, 0.05))]
    strokes = tuple(Stroke(points=np.array(e), widths=np.full(2, 0.02), kind="polyline",
                           color=PALETTE.paints[p].rgb, opacity=1.0, paint=p) for e, p in zip(ends, (0, 1, 2, 0)))
    motion = saypaint.run_pass("motion", Job(canvas=canvas, strokes=strokes, palette=PALETTE), slots=slots).motion
    assert motion.slots == slots
    return saypaint.run_pass("time", saypaint.run_pass("order", Job(canvas=canvas, strokes=strokes,
                                                                    palette=PALETTE, motion=motion)))


def test_a_loaded_can_costs_a_slot_switch_not_a_swap():
    one, three = crossing_job(1), crossing_job(3)
    assert one.plan.order.tolist() == three.plan.order.tolist() == [0, 1, 2, 3]
    assert one.trajectory.slot is None and three.plan.slot.tolist() == [0, 1, 2, 0]
    assert trajectory_schedule(one.trajectory) == (3, 0) and trajectory_schedule(three.trajectory) == (0, 3)
    m = three.motion
    # A swap stops for can_change_s; a switch happens on the way, without stopping, in a move
    # that lasts at least slot_switch_s.
    saved = one.trajectory.duration_s - three.trajectory.duration_s
    assert saved >= 3 * (m.can_change_s - m.slot_switch_s) and saved < 3 * m.can_change_s + 6
    tr = three.trajectory
    change = np.flatnonzero(tr.slot[1:] != tr.slot[:-1]) + 1
    assert len(change) == 3 and not tr.spray[change].any() and not tr.spray[change - 1].any()
    shut = np.flatnonzero(np.diff(np.r_[0, (~tr.spray).astype(np.int8), 0]))
    for k in change:
        a, b = next((a, b) for a, b in zip(shut[::2], shut[1::2]) if a <= k < b)
        assert tr.t[b] - tr.t[a - 1] >= m.slot_switch_s - 1e-9                   # the move lasts long enough
        assert np.ptp(tr.position[a:b, :2], axis=0).max() > 0                    # and is one: no stop for it
    painted = tr.spray & (tr.stroke >= 0)
    assert (tr.paint[painted] == np.array([s.paint for s in three.strokes])[tr.stroke[painted]]).all()
    figures = time_figures(three)
    assert (figures["can_swaps"], figures["slot_switches"], figures["fewest_can_swaps"]) == (0, 3, 0)
    assert figures["can_change_time_s"] == pytest.approx(3 * m.slot_switch_s)
    assert 1.0 <= figures["duration_over_bound"] < 1.3
    two = crossing_job(2)
    assert trajectory_schedule(two.trajectory) == (1, 2)
    assert time_figures(two)["fewest_can_swaps"] == 1


def test_the_slot_schedule_survives_the_job_file(tmp_path):
    from saypaint.job.mcapio import read_job, write_job
    job = crossing_job(3)
    write_job(job, tmp_path / "job.mcap")
    back = read_job(tmp_path / "job.mcap")
    assert back.plan.slot.tolist() == job.plan.slot.tolist()
    assert np.array_equal(back.trajectory.slot, job.trajectory.slot) and back.motion == job.motion


def _backend(name, job, **options):
    from saypaint.passes import get_step, run_step
    return run_step(get_step(name), job, options)[:2]


def test_urscript_selects_slots_by_output_and_verify_checks_them(tmp_path):
    job, files = _backend("arm", crossing_job(2))
    script = files["program.script"].decode()
    loads = re.findall(r'popup\("Load spray can (\d+) into slot (\d+): ', script)
    assert loads == [("0", "1"), ("1", "2"), ("2", "2")]                 # both slots at the start, then the swap
    selects = re.findall(r"set_digital_out\(([12]), True\)", script)
    assert selects == ["1", "2", "1"]                                       # the swap keeps slot 2 selected
    (tmp_path / "program.script").write_bytes(files["program.script"])
    assert verify(job, [tmp_path / "program.script"]) == []
    # Selecting the wrong slot, or loading the wrong can, is caught.
    wrong = script.replace("set_digital_out(1, True)", "set_digital_out(2, True)", 2)
    (tmp_path / "wrong.script").write_text(wrong)
    assert any("selects the tool's slots" in p for p in verify(job, [tmp_path / "wrong.script"]))
    swapped = script.replace("Load spray can 2 into slot 2", "Load spray can 2 into slot 1")
    (tmp_path / "swapped.script").write_text(swapped)
    assert any("not the job's cans" in p for p in verify(job, [tmp_path / "swapped.script"]))


def test_verify_fails_a_trajectory_that_sprays_a_stroke_from_another_can():
    import dataclasses
    job = crossing_job(2)
    tr = job.trajectory
    paint = tr.paint.copy()
    paint[paint == 2] = 1                                                 # the green stroke from the blue can
    bad = job.replace(trajectory=dataclasses.replace(tr, paint=paint))
    assert any("another can than its own" in p for p in verify(bad, []))


def test_gcode_selects_slots_by_tool_number(tmp_path):
    import pygcode
    _, files = _backend("gcode", crossing_job(2))
    text = files["program.gcode"].decode()
    words = [str(w) for line in text.splitlines() for w in pygcode.Line(line).block.words if w.letter == "T"]
    assert words == ["T1", "T2", "T1"]
    assert re.findall(r"M0 \(load spray can (\d) into slot (\d):", text) == [("0", "1"), ("1", "2"), ("2", "2")]
    _, one = _backend("gcode", crossing_job(1))
    assert "T1" not in one["program.gcode"].decode() and "into slot" not in one["program.gcode"].decode()


def test_ros2_bag_publishes_the_selected_slot(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    job, _ = _backend("arm", crossing_job(2))
    _, files = _backend("ros2", job)
    for name, data in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    folder = next(p.parent for p in tmp_path.rglob("metadata.yaml"))
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/tool/slot"]
        slots = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(connections=conns)]
    assert slots == [1, 2, 1]


def test_a_slot_output_on_the_valve_is_refused():
    from saypaint.errors import SaypaintError
    from saypaint.robot.machine import MachineConfig
    job = crossing_job(2).replace(machine=MachineConfig(spray_output=2).machine())
    with pytest.raises(SaypaintError, match="valve's output 2"):
        _backend("arm", job)


def test_motion_defaults_keep_a_one_can_tool():
    assert default_motion().slots == 1
