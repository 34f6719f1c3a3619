"""Stations: a canvas wider than the arm's reach painted from several base poses — the cover, the
visits and their order, the base moves in the trajectory, the arm solved per station, one program
per visit with a manifest, verified, and the base moving in the job file."""
import itertools
import json

import numpy as np
import pytest
from conftest import THREE_CANS

import saypaint
from saypaint.compiler.order.visits import compact, earliest_visits, sweep
from saypaint.compiler.stations.windows import cover_1d, grid_offsets, inside, stroke_extents
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job, Stroke
from saypaint.passes import registry, run_step

RAIL = {"layout": "rail", "speed_m_s": 0.1, "settle_s": 10.0, "margin_m": 0.06}

WINDOW = (0.6, 0.5)       # what a UR5 places comfortably (about the 0.6 m canvas it paints from one pose)


def wall_job(n: int = 90, width: float = 1.3, height: float = 0.35, seed: int = 3) -> Job:
    """Short strokes in three cans over a wall wider than one window."""
    rng = np.random.default_rng(seed)
    strokes = []
    for _ in range(n):
        p0 = rng.uniform([0.05, 0.05], [width - 0.05, height - 0.05])
        heading = rng.uniform(0, 2 * np.pi)
        p1 = np.clip(p0 + rng.uniform(0.03, 0.07) * np.array([np.cos(heading), np.sin(heading)]), 0, [width, height])
        paint = int(rng.integers(3))
        strokes.append(Stroke(points=np.array([p0, (p0 + p1) / 2, p1]), widths=np.full(3, 0.012), kind="polyline",
                              color=THREE_CANS.paints[paint].rgb, paint=paint))
    canvas = Canvas(width_m=width, height_m=height, raster_width=int(width * 200), raster_height=int(height * 200))
    job = Job(canvas=canvas, strokes=tuple(strokes), palette=THREE_CANS)
    return saypaint.run_pass("motion", job, can_change_s=2.0)


@pytest.fixture(scope="module")
def painted():
    """The wall job through stations (a rail, the window given), order, time and the UR5."""
    job = saypaint.run_pass("stations", wall_job(), poses="rail", window_m=WINDOW, settle_s=3.0)
    job = saypaint.run_pass("time", saypaint.run_pass("order", job))
    arm = run_step(registry()["arm"], job, {}, seed=0, device="cpu")
    return job, arm.job, arm.files


def test_the_fewest_windows_along_a_line_hold_every_interval():
    rng = np.random.default_rng(0)
    for _ in range(30):
        lo = rng.uniform(0, 3, 12)
        hi = lo + rng.uniform(0, 0.4, 12)
        starts = cover_1d(lo, hi, 0.5)
        held = (lo[:, None] >= np.array(starts)[None] - 1e-12) & (hi[:, None] <= np.array(starts)[None] + 0.5 + 1e-12)
        assert held.any(axis=1).all()
        # No cover with fewer windows exists: try every start at an interval's start (enough, by sliding).
        fewer = len(starts) - 1
        if fewer:
            for combo in itertools.combinations(sorted(set(lo.tolist())), fewer):
                c = np.array(combo)
                assert not ((lo[:, None] >= c[None] - 1e-12) & (hi[:, None] <= c[None] + 0.5 + 1e-12)).any(axis=1).all()


def test_a_grid_covers_every_stroke_and_its_stations_snake_between_neighbours():
    job = wall_job(200, width=1.4, height=1.0)
    lo, hi = stroke_extents(job.strokes, 0.06)
    offsets = grid_offsets(lo, hi, WINDOW)
    assert inside(lo, hi, offsets, WINDOW).any(axis=1).all()
    steps = np.linalg.norm(np.diff(offsets, axis=0), axis=1)
    assert steps.max() <= np.hypot(*WINDOW) + 1e-9                  # one station after another: neighbours
    assert len(np.unique(offsets[:, 1])) >= 2                       # rows as well as columns


def test_the_stations_pass_puts_every_stroke_wholly_inside_a_station():
    job = saypaint.run_pass("stations", wall_job(), poses="rail", window_m=WINDOW)
    st = job.stations
    assert st.layout == "rail" and len(st.offsets) == 3             # 1.3 m wide in 0.6 m windows, strokes uncut
    lo, hi = stroke_extents(job.strokes, st.margin_m)
    assert inside(lo, hi, st.offsets, st.window_m).any(axis=1).all()
    assert saypaint.run_pass("stations", wall_job()).stations is None          # off unless asked for


def test_auto_takes_a_rail_where_one_row_holds_the_strokes_else_a_grid():
    assert saypaint.run_pass("stations", wall_job(), poses="auto", window_m=WINDOW).stations.layout == "rail"
    tall = saypaint.run_pass("stations", wall_job(height=0.9), poses="auto", window_m=WINDOW).stations
    assert tall.layout == "grid" and len(np.unique(tall.offsets[:, 1])) >= 2


def test_impossible_stations_are_refused_with_the_fix():
    with pytest.raises(SaypaintError, match="larger than the 0.10 × 0.10 m window"):
        saypaint.run_pass("stations", wall_job(), poses="rail", window_m=(0.1, 0.1))
    with pytest.raises(SaypaintError, match="use stations.poses=grid"):
        saypaint.run_pass("stations", wall_job(height=0.9), poses="rail", window_m=WINDOW)
    with pytest.raises(SaypaintError, match="inside no station's window"):
        saypaint.run_pass("stations", wall_job(), poses="0,0;0.2,0", window_m=WINDOW)
    with pytest.raises(SaypaintError, match="option 'poses'"):
        saypaint.run_pass("stations", wall_job(), poses="0,0;left")


def test_visits_return_to_a_station_only_where_precedences_cross():
    # Strokes 0 and 2 only station 0 reaches, 1 only station 1; 0 → 1 → 2 must keep their order.
    cover = np.array([[True, False], [False, True], [True, False], [True, True]])
    preds = [np.array([], dtype=int), np.array([0]), np.array([1]), np.array([], dtype=int)]
    seq = sweep(2, 8, False)
    visit, stations = compact(earliest_visits(cover, preds, seq), seq)
    assert stations.tolist() == [0, 1, 0] and visit.tolist() == [0, 1, 2, 0]
    visit, stations = compact(earliest_visits(cover, [np.array([], dtype=int)] * 4, seq), seq)
    assert stations.tolist() == [0, 1] and visit.tolist() == [0, 1, 0, 0]


def test_greedy_visits_paint_every_stroke_once_after_its_predecessors():
    from saypaint.compiler.order.visits import greedy_visits
    from saypaint.job.ir import Stations
    rng = np.random.default_rng(2)
    n, s = 80, 4
    cover = rng.uniform(size=(n, s)) < 0.4
    cover[np.arange(n), rng.integers(0, s, n)] = True
    edges = np.array([(i, j) for i in range(n) for j in range(i + 1, min(n, i + 6)) if rng.uniform() < 0.3])
    stations = Stations(offsets=np.c_[np.arange(s) * 0.5, np.zeros(s)], window_m=(0.6, 0.5),
                        **RAIL)
    visit, visits = greedy_visits(cover, edges, stations)
    assert (visit >= 0).all() and np.all(visit[edges[:, 0]] <= visit[edges[:, 1]])
    assert cover[np.arange(n), visits[visit]].all() and np.all(visits[1:] != visits[:-1])
    crossing = np.array([[True, False], [False, True], [True, False], [True, True]])
    two = Stations(offsets=[[0.0, 0.0], [0.5, 0.0]], window_m=(0.6, 0.5),
                        **RAIL)
    visit, visits = greedy_visits(crossing, np.array([[0, 1], [1, 2]]), two)
    assert visits.tolist() == [0, 1, 0] and visit.tolist() == [0, 1, 2, 0]


def test_a_visit_whose_strokes_fit_other_visits_is_merged_away():
    from saypaint.compiler.order.visits import merge_visits
    cover = np.array([[True, False], [True, True], [True, False]])
    preds = [np.array([], dtype=int), np.array([0]), np.array([1])]
    succs = [np.array([1]), np.array([2]), np.array([], dtype=int)]
    visit, visits = merge_visits(np.array([0, 1, 2]), np.array([0, 1, 0]), cover, preds, succs)
    assert visits.tolist() == [0] and visit.tolist() == [0, 0, 0]
    cover[1] = [False, True]                                         # now only station 1 reaches stroke 1
    visit, visits = merge_visits(np.array([0, 1, 2]), np.array([0, 1, 0]), cover, preds, succs)
    assert visits.tolist() == [0, 1, 0] and visit.tolist() == [0, 1, 2]


def test_a_visit_loads_a_paint_fewer_where_its_strokes_of_it_fit_other_visits():
    from saypaint.compiler.order.precedence import neighbour_lists
    from saypaint.compiler.order.visits import consolidate_paints
    # Visits: station 0, 1, 0. Stroke 1 (paint 1) alone needs its can in visit 0; it may go to
    # visit 2, which loads paint 1 anyway; then so may strokes 0 (before its successor 3) and 2,
    # which empties visit 0. Stroke 4 (paint 0) stays in visit 1: only station 1 reaches it.
    cover = np.array([[True, False], [True, True], [True, False], [True, False], [False, True]])
    paints = np.array([0, 1, 0, 1, 0])
    edges = np.array([[0, 3]])
    preds, succs = neighbour_lists(edges, 5, 1), neighbour_lists(edges, 5, 0)
    visits = np.array([0, 1, 0])
    visit = consolidate_paints(np.array([0, 0, 2, 2, 1]), visits, cover, paints, preds, succs)
    assert visit.tolist() == [2, 2, 2, 2, 1]
    # Stroke 0 → 1 → 2 with 2 in visit 0: stroke 1 cannot leave visit 0.
    chain = np.array([[0, 1], [1, 2]])
    visit = consolidate_paints(np.array([0, 0, 0, 2, 1]), visits, cover, paints, neighbour_lists(chain, 5, 1),
                               neighbour_lists(chain, 5, 0))
    assert visit[1] == 0
    # At random: every precedence and every reach kept, never more loads.
    rng = np.random.default_rng(5)
    n, s = 120, 3
    cover = rng.uniform(size=(n, s)) < 0.5
    cover[np.arange(n), rng.integers(0, s, n)] = True
    paints = rng.integers(0, 6, n)
    edges = np.array([(i, j) for i in range(n) for j in range(i + 1, min(n, i + 8))
                      if paints[i] != paints[j] and rng.uniform() < 0.2])
    preds, succs = neighbour_lists(edges, n, 1), neighbour_lists(edges, n, 0)
    seq = sweep(s, 60, False)
    start, visits = compact(earliest_visits(cover, preds, seq), seq)
    visit = consolidate_paints(start, visits, cover, paints, preds, succs)
    assert np.all(visit[edges[:, 0]] <= visit[edges[:, 1]]) and cover[np.arange(n), visits[visit]].all()
    before, after = len(set(zip(start.tolist(), paints.tolist()))), len(set(zip(visit.tolist(), paints.tolist())))
    assert after < before


def test_the_plan_paints_station_by_station_keeping_every_precedence(painted):
    job, _, _ = painted
    plan, st = job.plan, job.stations
    assert np.all(np.diff(plan.visit) >= 0) and len(plan.visits) >= len(st.offsets)
    assert np.all(plan.visits[1:] != plan.visits[:-1])
    lo, hi = stroke_extents(job.strokes, st.margin_m)
    cover = inside(lo, hi, st.offsets, st.window_m)
    assert cover[plan.order, plan.visits[plan.visit]].all()            # each stroke from a station reaching it
    assert saypaint.job.ir.respects(plan.order, plan.precedence)
    assert sorted(plan.order.tolist()) == list(range(len(job.strokes)))   # every stroke, once


def test_the_base_moves_only_between_visits_with_the_valve_shut(painted):
    job, _, _ = painted
    tr, st = job.trajectory, job.stations
    moving = np.any(np.diff(tr.base_offset, axis=0) != 0, axis=1)
    assert not (tr.spray[1:] & moving).any() and not (tr.spray[:-1] & moving).any()
    stood = np.unique(tr.base_offset[np.r_[~moving, True]], axis=0)
    assert {tuple(o) for o in stood} == {tuple(st.offsets[v]) for v in job.plan.visits}
    # The nozzle, seen from the base, never jumps: it rests while the base carries it along.
    local = tr.position[:, :2] - tr.base_offset
    assert np.abs(np.diff(local, axis=0)).max() < 0.6 / tr.rate_hz * 1.5
    starts = np.flatnonzero(np.diff(np.r_[0, moving.astype(int)]) == 1)
    ends = np.flatnonzero(np.diff(np.r_[moving.astype(int), 0]) == -1) + 1
    for a, b, v in zip(starts, ends, range(1, len(job.plan.visits))):
        want = st.move_s(int(job.plan.visits[v - 1]), int(job.plan.visits[v]))
        assert abs((tr.t[b] - tr.t[a]) - want) <= 1.5 / tr.rate_hz
    # Every stroke of a visit lies inside that station's window, seen from the base.
    w = np.asarray(st.window_m)
    on = tr.spray
    assert (local[on] >= -1e-9).all() and (local[on] <= w + 1e-9).all()


def test_each_visit_has_its_program_and_all_of_them_verify(painted, tmp_path, cli):
    from saypaint.job.mcapio import write_job
    job, solved, files = painted
    visits = len(job.plan.visits)
    scripts = sorted(f for f in files if f.startswith("visit-") and f.endswith(".script"))
    assert len(scripts) == visits
    assert len([f for f in files if f.startswith("visit-") and f.endswith(".json")]) == visits
    manifest = json.loads(files["stations.json"])
    assert [v["station"] for v in manifest["visits"]] == (job.plan.visits + 1).tolist()
    assert all(v["base_move_after_s"] >= 3.0 for v in manifest["visits"][:-1])
    first = files[scripts[1]].decode().splitlines()
    # the station's popup, then the guard against a second run (its register counts the job's samples), the start move
    assert first[3].startswith('  popup("Station ') and first[8].startswith("  movej(")
    assert first[4].startswith("  if read_output_integer_register(24) == ") and first[6] == "    halt"
    write_job(solved, tmp_path / "job.mcap")
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    programs = [tmp_path / f for f in files if f.startswith("visit-")]
    r = cli("verify", tmp_path / "job.mcap", *programs)
    assert r.exit_code == 0, r.stdout + r.stderr
    # A visit's program run at another visit, or without its popup, fails.
    swapped = tmp_path / scripts[0].replace("visit-01", "visit-02")
    swapped.write_bytes(files[scripts[0]])
    silent = tmp_path / scripts[1]
    silent.write_text("\n".join(line for line in first if "Station " not in line) + "\n")
    r = cli("verify", tmp_path / "job.mcap", swapped, silent)
    assert r.exit_code == 1
    assert "names no visit" in r.stdout or "not the job's first pose" in r.stdout or "poses where" in r.stdout
    assert "does not open with the popup" in r.stdout


def test_the_arm_moves_with_its_base_in_the_job_file(painted):
    from saypaint.job.channels import base_positions, robot_topics
    _, solved, _ = painted
    tr = solved.trajectory
    ends = [0, len(tr.t) - 1]
    shift = base_positions(solved, np.array(ends))
    want = (tr.base_offset[-1] - tr.base_offset[0]) @ solved.canvas.pose[:3, :2].T
    assert np.allclose(shift[1] - shift[0], want) and np.linalg.norm(want) > 0.3
    topic = robot_topics(solved)[0]
    assert topic.name == "/robot/transforms" and len(topic.messages) > 10


def test_the_ros2_bag_moves_the_base_and_announces_each_station(painted, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from saypaint.backends.station_programs import visit_spans
    from saypaint.job.channels import base_positions
    _, solved, _ = painted
    files = run_step(registry()["ros2"], solved, {}, seed=0, device="cpu").files
    for name, data in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    got: dict = {}
    with AnyReader([tmp_path / "ros2_bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    tr = solved.trajectory
    t_ns = np.round(tr.t * 1e9).astype(np.int64)
    spans = visit_spans(tr)
    # /station: one message per visit, when the move to it starts, naming its station.
    said = got["/station"]
    assert len(said) == len(solved.plan.visits) == len(spans)
    for v, (t, msg) in enumerate(said):
        assert msg.data.startswith(f"Station {int(solved.plan.visits[v]) + 1}, visit {v + 1} ")
        assert t == (t_ns[0] if v == 0 else t_ns[spans[v - 1][1] + 1])
    # /tf: the root link in world, where the base stands at that sample; it ends at the last station.
    frames = got["/tf"]
    assert all(m.transforms[0].header.frame_id == "world" for _, m in frames)
    k = np.searchsorted(t_ns, [t for t, _ in frames])
    where = np.array([[m.transforms[0].transform.translation.x, m.transforms[0].transform.translation.y,
                       m.transforms[0].transform.translation.z] for _, m in frames])
    assert np.allclose(where, base_positions(solved, k), atol=1e-9)
    assert np.allclose(where[-1], base_positions(solved, np.array([len(tr.t) - 1]))[0], atol=1e-9)
    assert len(frames) > 2 * (len(spans) - 1)                          # every move is sampled, not jumped
    # The canvas stands in world; the runs are cut where the base has moved.
    assert got["/tf_static"][0][1].transforms[0].header.frame_id == "world"
    run_times = {t for t, _ in got["/joint_trajectory/can_runs"]}
    assert {int(t_ns[a]) for a, _ in spans[1:]} <= run_times


def test_the_job_file_keeps_stations_visits_and_the_base(painted):
    from saypaint.job import jobjson
    _, solved, _ = painted
    back = jobjson.loads(jobjson.dumps(solved))
    assert np.array_equal(back.stations.offsets, solved.stations.offsets)
    assert np.array_equal(back.plan.visits, solved.plan.visits) and np.array_equal(back.plan.visit, solved.plan.visit)
    assert np.array_equal(back.trajectory.base_offset, solved.trajectory.base_offset)
    assert jobjson.dumps(back) == jobjson.dumps(solved)


def test_a_measured_window_is_what_the_placement_reaches():
    from saypaint.compiler.time.motion import MotionConfig
    from saypaint.robot.ik import IKSettings, NozzleIK
    from saypaint.robot.machine import default_machine
    from saypaint.robot.placement import PlacementOptions
    from saypaint.robot.reach_window import places, reach_window
    from saypaint.robot.robots import load_robot
    motion = MotionConfig().motion()
    w, h = reach_window(default_machine(), PlacementOptions(), motion, 0.5)
    assert h == 0.5 and 0.6 < w < 1.6
    robot = load_robot("ur5")
    ik = NozzleIK(robot, IKSettings(nozzle_offset_m=0.1))
    assert places(w, h, robot, ik, PlacementOptions(), motion)
    assert not places(2.5, h, robot, ik, PlacementOptions(), motion)


def test_compile_paints_a_wide_svg_from_stations_and_inspect_counts_them(cli, tmp_path):
    svg = tmp_path / "wide.svg"
    lines = "".join(f'<path d="M {10 + 40 * i} {20 + 15 * (i % 3)} l 12 6" stroke="{c}" stroke-width="3" fill="none"/>'
                    for i, c in zip(range(12), ["red", "blue", "black"] * 4))
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="480" height="80" viewBox="0 0 480 80">'
                   f'{lines}</svg>')
    out = tmp_path / "wide.mcap"
    r = cli("compile", svg, "-o", out, "--set", "svg.width_m=1.4", "--set", "stations.poses=rail", "--set",
            "stations.window_m=0.6,0.4", "--backend", "arm", "-q")
    assert r.exit_code == 0, r.stderr
    r = cli("inspect", out, "--json")
    figures = json.loads(r.stdout)
    assert figures["stations"] == 3 and figures["station_visits"] >= 3 and "stations" in figures["facets"]
    r = cli("verify", out)
    assert r.exit_code == 0, r.stdout
    r = cli("compile", svg, "-o", tmp_path / "bad.mcap", "--set", "stations.poses=left")
    assert r.exit_code == 2 and "option 'poses'" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "bad.mcap").exists()


def test_a_base_move_is_thinned_to_what_a_straight_line_follows(painted, monkeypatch):
    """The arm stands still while its base moves: the job keeps the samples a straight line
    between them follows within the reach tolerance, the ends of each move, and the same programs."""
    from saypaint.backends import held_samples
    job, thinned, files = painted
    monkeypatch.setattr(held_samples, "base_move_inner", lambda traj, jt=None: np.zeros(len(traj.t), dtype=bool))
    full = run_step(registry()["arm"], job, {}, seed=0, device="cpu")
    a, b = thinned.trajectory, full.job.trajectory
    moving = np.any(np.diff(b.base_offset, axis=0) != 0, axis=1)
    assert moving.sum() > 500 and len(a.t) < len(b.t) - 0.8 * moving.sum()     # most of the moves' samples go
    at = np.searchsorted(b.t, a.t)
    assert np.array_equal(b.t[at], a.t) and a.duration_s == b.duration_s
    for name in ("position", "base_offset"):                                   # a line through the kept ones
        kept, every = getattr(a, name), getattr(b, name)
        line = np.column_stack([np.interp(b.t, a.t, kept[:, i]) for i in range(kept.shape[1])])
        assert np.abs(line - every).max() <= held_samples.BASE_MOVE_TOLERANCE_M + 1e-12, name
    from saypaint.backends.station_programs import visit_spans
    assert len(visit_spans(a)) == len(visit_spans(b)) == len(job.plan.visits)
    strip = lambda text: [x for x in text.decode().splitlines()  # noqa: E731
                          if "integer_register" not in x and "poses at" not in x]
    assert set(files) == set(full.files)
    for name in files:
        if name.endswith(".script"):
            assert strip(files[name]) == strip(full.files[name]), name
        else:
            assert files[name] == full.files[name], name
