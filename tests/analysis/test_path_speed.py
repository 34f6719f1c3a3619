"""The paint term of the duration's lower bound: never above what a real motion takes, and close."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import fast_motion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from saypaint.compiler.analysis.path_speed import piece_steps, pieces_time_bounds
from saypaint.compiler.time import path_timing as toppra_timing
from saypaint.compiler.time.nozzle_paths import Piece, stroke_waypoints
from saypaint.compiler.time.trajectory import TimeConfig, pieces_of
from saypaint.job.ir import Stroke
from saypaint.physics import spray

CFG = fast_motion()
GRID_M = TimeConfig().grid_m


def straight(length: float, width: float) -> np.ndarray:
    pts = np.array([[0.1, 0.3], [0.1 + length, 0.3]])
    return stroke_waypoints(pts, np.full(2, width), CFG.standoff, lambda w: spray.paint_speed(CFG, 1.0, w), GRID_M)


def bounds(ways, start, end) -> np.ndarray:
    steps = [piece_steps(w, np.array(CFG.max_velocity), np.array(CFG.max_acceleration)) for w in ways]
    return pieces_time_bounds(steps, CFG.max_acceleration, start, end)


def test_a_straight_piece_takes_exactly_its_trapezoid():
    """Straight along x from rest to rest: accelerate at a_x to min(v_paint, v_x), cruise, brake."""
    for length, width in ((0.2, 0.02), (0.2, 0.05), (0.01, 0.05)):
        v = min(float(spray.paint_speed(CFG, 1.0, width)), CFG.max_velocity[0])
        a = CFG.max_acceleration[0]
        exact = length / v + v / a if length >= v * v / a else 2 * np.sqrt(length / a)
        got = bounds([straight(length, width)], [0.0], [0.0])
        assert got[0] == pytest.approx(exact, rel=2e-3)
        free = bounds([straight(length, width)], [np.inf], [np.inf])
        assert free[0] == pytest.approx(length / v, rel=2e-3)


def _fine_toppra(piece: Piece) -> float:
    """A motion that keeps every bound, as quick as TOPPRA at the full bounds gets on a 0.2 mm grid:
    between grid points it may break a bound by a factor r, and slowed by r it keeps them all."""
    ss = toppra_timing.path_coordinate(piece.way)
    path = toppra_timing.NozzlePath(ss, piece.way)
    grid = np.linspace(0, ss[-1], int(ss[-1] / 0.0002) + 2)
    sd = toppra_timing.fastest_speeds(path, grid, CFG.max_velocity, CFG.max_acceleration,
                                      piece.free_start, piece.free_end)
    traj = toppra_timing.ConstantAcceleration(path, grid, sd)
    over, _ = toppra_timing.broken_bounds(traj, np.array(CFG.max_velocity), np.array(CFG.max_acceleration), 4000)
    return traj.duration * max(over, 1.0)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_no_motion_beats_the_bound_and_the_best_comes_close(seed):
    """Curly strokes: a motion keeping every bound (TOPPRA at the full bounds on a fine grid, slowed
    by what it breaks between grid points) never takes less than the bound, and at most 3 % more
    in all."""
    rng = np.random.default_rng(seed)
    pieces = []
    for i in range(4):
        pts = 0.5 + np.cumsum(rng.uniform(-0.05, 0.05, (4, 2)), 0)
        s = Stroke(points=pts, widths=np.full(4, rng.uniform(0.01, 0.05)), kind="bezier", color=(0, 0, 0))
        pieces += pieces_of(i, s, bool(i % 2), CFG, GRID_M)
    pieces = [p for p in pieces if isinstance(p, Piece)]
    caps = np.array([(np.inf if p.free_start else 0.0, np.inf if p.free_end else 0.0) for p in pieces])
    bound = bounds([p.way for p in pieces], caps[:, 0], caps[:, 1])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(toppra_timing, "VELOCITY_MARGIN", 1.0)
        mp.setattr(toppra_timing, "ACCELERATION_MARGIN", 1.0)
        mp.setattr(toppra_timing, "_CONSTRAINTS", {})
        best = np.array([_fine_toppra(p) for p in pieces])
    assert np.all(bound <= best * (1 + 1e-6))
    assert bound.sum() >= best.sum() / 1.03


def _curly_pieces(seed: int, count: int) -> list[Piece]:
    rng = np.random.default_rng(seed)
    pieces = []
    for i in range(count):
        pts = 0.5 + np.cumsum(rng.uniform(-0.05, 0.05, (4, 2)), 0)
        s = Stroke(points=pts, widths=np.full(4, rng.uniform(0.01, 0.05)), kind="bezier", color=(0, 0, 0))
        pieces += [p for p in pieces_of(i, s, False, CFG, GRID_M) if isinstance(p, Piece)]
    return pieces


def test_steps_are_shorter_where_the_path_bends_and_that_tightens_the_bound(monkeypatch):
    """A straight piece keeps the fewest steps a knot interval; curly ones get more where they bend,
    and their bound rises towards the time a real motion takes (never above it: the test above)."""
    from saypaint.compiler.analysis import path_speed as path_speed_bounds
    from saypaint.compiler.analysis.path_speed import STRAIGHT_SUBSTEPS, SUBSTEPS, substeps
    way = straight(0.2, 0.03)
    ss = toppra_timing.path_coordinate(way)
    assert np.all(substeps(toppra_timing.NozzlePath(ss, way), ss) == STRAIGHT_SUBSTEPS)
    pieces = _curly_pieces(3, 6)
    counts = np.concatenate([substeps(toppra_timing.NozzlePath(toppra_timing.path_coordinate(p.way), p.way),
                                      toppra_timing.path_coordinate(p.way)) for p in pieces])
    assert counts.max() == SUBSTEPS and counts.min() >= STRAIGHT_SUBSTEPS and counts.mean() > 2 * STRAIGHT_SUBSTEPS
    caps = np.array([(np.inf if p.free_start else 0.0, np.inf if p.free_end else 0.0) for p in pieces])
    adaptive = bounds([p.way for p in pieces], caps[:, 0], caps[:, 1]).sum()
    monkeypatch.setattr(path_speed_bounds, "SUBSTEPS", STRAIGHT_SUBSTEPS)
    uniform = bounds([p.way for p in pieces], caps[:, 0], caps[:, 1]).sum()
    assert adaptive > uniform * 1.005


def test_each_step_integrated_once_per_distinct_line_gives_every_pairs_sum():
    """The sum over steps, computed once per distinct forward and backward line, equals
    ``step_times`` summed over every step for every pair of entry and exit speed."""
    from saypaint.compiler.analysis import path_speed as psb
    pieces = _curly_pieces(7, 3) + [straight(0.01, 0.05)]
    steps = [piece_steps(p.way if isinstance(p, Piece) else p, np.array(CFG.max_velocity),
                         np.array(CFG.max_acceleration)) for p in pieces]
    steps.sort(key=lambda p: -len(p.limit))
    st_, amax = psb.stack(steps), np.array(CFG.max_acceleration)
    behind = psb.stack([p.reversed() for p in steps])
    speeds = np.array([0.0, 0.05, 0.1, np.inf])
    norms = np.array([p.end_norms for p in steps])
    fx, fu = psb.sweep(st_, (speeds[None] / norms[:, :1]) ** 2, amax)
    bx, bu = psb.sweep(behind, (speeds[None] / norms[:, 1:]) ** 2, amax)
    n = np.repeat(st_.points, len(speeds))[:, None]
    j = np.arange(st_.limit.shape[1])[None, :]
    bx = np.take_along_axis(bx, np.clip(n - 1 - j, 0, None), axis=1).reshape(len(steps), len(speeds), -1)
    bu = np.take_along_axis(bu, np.clip(n - 2 - j[:, :-1], 0, None), axis=1).reshape(len(steps), len(speeds), -1)
    fx, fu = fx.reshape(len(steps), len(speeds), -1), fu.reshape(len(steps), len(speeds), -1)
    got = psb._summed_step_times(st_, fx[..., :-1], fu, bx[..., 1:], bu)
    every = psb.step_times(st_.length[:, None, None], fx[:, :, None, :-1], fu[:, :, None], bx[:, None, :, 1:],
                           bu[:, None], st_.step_limit[:, None, None])
    real = np.arange(st_.length.shape[1]) < (st_.points - 1)[:, None]
    want = np.where(real[:, None, None], every, 0.0).sum(axis=-1)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    assert np.all(np.diff(got, axis=1) <= 1e-12) and np.all(np.diff(got, axis=2) <= 1e-12)  # faster ends: quicker
    assert np.ptp(got[0]) > 0.01                                   # the entry and exit speeds matter here


def test_stroke_ends_do_not_depend_on_the_worker_processes(monkeypatch):
    """Strokes are bounded in a fixed number of chunks, so workers or none give the same table."""
    from saypaint.compiler.analysis import duration as duration_bound
    from saypaint.job.ir import Canvas, Job
    rng = np.random.default_rng(2)
    strokes = tuple(Stroke(points=0.5 + np.cumsum(rng.uniform(-0.04, 0.04, (4, 2)), 0), widths=np.full(4, 0.02),
                           kind="bezier", color=(0, 0, 0)) for _ in range(duration_bound.ENDS_PARALLEL_MIN))
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64), strokes=strokes,
              motion=CFG)
    here = duration_bound.stroke_ends(job, GRID_M)
    monkeypatch.setattr(duration_bound, "ENDS_PARALLEL_MIN", 10 ** 9)
    alone = duration_bound.stroke_ends(job, GRID_M)
    assert np.array_equal(here.table, alone.table) and np.array_equal(here.speed, alone.speed)
    assert np.all(here.table > 0)


def test_slower_ends_take_longer():
    """Capping the entry and exit speed (as a can change's stop does) only adds time, and from rest
    a 20 cm straight takes the braking distance's extra v/a at each end."""
    way = straight(0.2, 0.05)
    caps = np.array([np.inf, 0.2, 0.1, 0.0])      # the paint speed is 0.25 m/s
    got = bounds([way] * 4, caps, caps)
    assert np.all(np.diff(got) > 0)
    v, a = float(spray.paint_speed(CFG, 1.0, 0.05)), CFG.max_acceleration[0]
    assert got[-1] - got[0] == pytest.approx(v / a, rel=5e-3)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(d=st.floats(1e-4, 0.3), v0=st.floats(-0.5, 0.5), v1=st.floats(-0.5, 0.5))
def test_a_gap_never_beats_its_axis_bound(d, v0, v1):
    """Leaving at v0 and arriving at v1 (towards the goal; negative: heading away), the exact
    fastest move (``time.axis_moves``) is never quicker than the bound, which is exact when arriving at
    rest after heading away."""
    from saypaint.compiler.time.axis_moves import sync_time
    from saypaint.physics.axis_times import axis_gap_time
    vmax, amax = 0.6, 3.0
    exact = float(sync_time([[d]], [[v0]], [[v1]], np.array([vmax]), np.array([amax]), [0.0])[0])
    bound = float(axis_gap_time(np.array([d]), np.array([v0]), np.array([v1]), vmax, amax)[0])
    assert bound <= exact + 1e-9
    if v0 <= 0 and v1 == 0:
        assert bound == pytest.approx(exact, rel=1e-6, abs=1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(p=st.floats(-0.3, 0.3), u=st.floats(-0.6, 0.6))
def test_coming_to_rest_at_a_point_takes_the_fastest_such_move(p, u):
    from saypaint.compiler.analysis.rest_times import axis_stop_time
    from saypaint.compiler.time.axis_moves import sync_time
    exact = float(sync_time([[p]], [[u]], [[0.0]], np.array([0.6]), np.array([3.0]), [0.0])[0])
    # abs: sync_time takes a move of under a femtometre as none; the closed form gives 2·√(p/a) < 0.1 µs.
    assert float(axis_stop_time(p, u, 0.6, 3.0)) == pytest.approx(exact, rel=1e-9, abs=1e-7)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(d=st.floats(0.0, 0.3), u=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
       w=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)))
def test_a_stop_on_the_way_never_beats_the_rest_bound_and_the_best_meets_it(d, u, w):
    """Over every place to stop and every end speed in the ranges (a dense grid, with the goal and
    the start on it where the time has a cusp), no move with a stop is quicker than the bound, and
    the quickest is within 5 ms of it (the grid's spacing near a cusp)."""
    from saypaint.compiler.analysis.rest_times import axis_rest_gap_time, axis_stop_time
    (u_lo, u_hi), (w_lo, w_hi) = sorted(u), sorted(w)
    bound = float(axis_rest_gap_time(np.array(d), (u_lo, u_hi), (w_lo, w_hi), 0.6, 3.0))
    stops = np.r_[np.linspace(-0.4, 0.7, 4401), 0.0, d][:, None]
    first = axis_stop_time(stops, np.linspace(u_lo, u_hi, 201)[None], 0.6, 3.0).min(axis=1)
    second = axis_stop_time(stops - d, -np.linspace(w_lo, w_hi, 201)[None], 0.6, 3.0).min(axis=1)
    best = float((first + second).min())
    assert bound <= best + 1e-12
    assert best - bound <= 5e-3


def test_the_joint_minimum_is_the_best_choice_of_end_speeds(monkeypatch):
    """Three strokes painted there and back: dynamic programming over the speed cells finds the
    cheapest choice of every stroke's entry and exit cell, the job's start and end included
    (checked against all of them, with 4 cells so that there are 4⁶ choices, not 12⁶)."""
    import itertools

    import saypaint
    from saypaint.compiler.analysis import duration as duration_bound
    from saypaint.compiler.analysis.duration import gap_tables, job_ends, motion_bound, stroke_ends
    monkeypatch.setattr(duration_bound, "SPEED_CELLS", 4)
    SPEED_CELLS = 4
    from saypaint.job.ir import Canvas, Job
    rows = [np.array([[0.2, 0.5 + 0.02 * k], [0.6, 0.5 + 0.02 * k]])[::(-1) ** k] for k in range(3)]
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64),
              strokes=tuple(Stroke(points=p, widths=np.full(2, 0.02), kind="polyline", color=(0, 0, 0)) for p in rows))
    job = saypaint.run_pass("time", saypaint.run_pass("order", job.replace(motion=CFG)))
    ends = stroke_ends(job, GRID_M)
    paint, travel, together = motion_bound(job, ends)
    tables = ends.table[job.plan.order]
    tables[job.plan.reverse] = np.transpose(tables[job.plan.reverse], (0, 2, 1))
    gaps = gap_tables(job, ends)
    before, after = job_ends(job, ends)
    best = min(before[c[0]] + sum(tables[k, c[2 * k], c[2 * k + 1]] for k in range(3))
               + sum(gaps[k, c[2 * k + 1], c[2 * k + 2]] for k in range(2)) + after[c[5]]
               for c in itertools.product(range(SPEED_CELLS), repeat=6))
    assert together == pytest.approx(best, rel=1e-12)
    # Turning round between rows takes longer at full speed than the lift, so slowing down for it
    # costs spraying time: together they take longer than each at its own fastest.
    assert paint == pytest.approx(tables[:, -1, -1].sum())
    assert travel == pytest.approx(gaps.min(axis=(1, 2)).sum() + before.min() + after.min())
    assert together > paint + travel + 0.01


def test_small_jobs_come_close_to_their_bound():
    """A dot, a stroke with a right-angle corner, and both with a dot of another colour: the
    duration (with its start from rest and end at rest) is never below the bound and within 15 % of
    it (the bound lets x and y start anywhere, so it leaves out the run-up from rest, which the
    gentler travel acceleration makes longer: 1.136 on the corner). Without a palette the time pass
    loads one can for everything, so the bound counts no can change either."""
    import saypaint
    from saypaint.job.ir import Canvas, Job
    dot = Stroke(points=np.array([[0.3, 0.3], [0.3, 0.3]]), widths=np.full(2, 0.03), kind="polyline", color=(0, 0, 0))
    corner = Stroke(points=np.array([[0.5, 0.5], [0.7, 0.5], [0.7, 0.7]]), widths=np.full(3, 0.03), kind="polyline",
                    color=(0, 0, 0))
    red = Stroke(points=np.array([[0.6, 0.3]] * 2), widths=np.full(2, 0.02), kind="polyline", color=(1, 0, 0))
    canvas = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    for strokes in ((dot,), (corner,), (dot, corner, red)):
        job = Job(canvas=canvas, strokes=strokes, motion=CFG)
        s = saypaint.job_summary(saypaint.run_pass("time", saypaint.run_pass("order", job), cusps="stop"))
        assert s["fewest_paint_changes"] == 0
        assert 1.0 <= s["duration_over_bound"] <= 1.15
    # Turning at the corner with the valve shut: still never below the bound, which counts the turn.
    job = Job(canvas=canvas, strokes=(corner,), motion=CFG)
    turned = saypaint.run_pass("time", saypaint.run_pass("order", job), cusps="turn")
    s = saypaint.job_summary(turned)
    assert turned.trajectory.cusp_turns and 1.0 <= s["duration_over_bound"] <= 1.7


def test_axes_that_stand_still_together_never_beat_the_common_rest_bound():
    """A can change: x, y and z must all be at rest at one moment. Over a fine grid of rest points
    for x and y, the quickest legs to rest and on (each axis at its best speed in its range, z
    rising to rest and falling from it) never beat ``common_rest_time``, which comes within 10 ms of
    that grid's best and is, on the whole, well above each axis resting on its own."""
    from saypaint.compiler.analysis.common_rest import SecondLeg, common_rest_time
    from saypaint.compiler.analysis.rest_times import axis_rest_gap_time, fewest_stop_time
    rng = np.random.default_rng(1)
    n, vmax, amax = 60, 0.6, 3.0
    dist = np.abs(rng.normal(0, 0.15, (n, 2)))
    leave_lo, arrive_lo = rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-0.5, 0.5, (n, 2))
    leave_hi = leave_lo + rng.choice([0.0, 0.05, 0.2], (n, 2))
    arrive_hi = arrive_lo + rng.choice([0.0, 0.05, 0.2], (n, 2))
    z_up, z_down = rng.uniform(0.05, 0.2, n), rng.uniform(0.05, 0.2, n)
    legs = [SecondLeg(dist[:, k], (leave_lo[:, k], leave_hi[:, k]), (arrive_lo[:, k], arrive_hi[:, k]), vmax, amax)
            for k in range(2)]
    bound = common_rest_time(legs, z_up, z_down)
    alone = np.maximum.reduce([z_up + z_down] + [
        axis_rest_gap_time(dist[:, k], (leave_lo[:, k], leave_hi[:, k]), (arrive_lo[:, k], arrive_hi[:, k]), vmax, amax)
        for k in range(2)])
    for g in range(n):
        firsts, seconds = [], []
        for k in range(2):
            p = np.linspace(-0.7, dist[g, k] + 0.7, 1201)
            firsts.append(fewest_stop_time(p, leave_lo[g, k], leave_hi[g, k], vmax, amax))
            seconds.append(fewest_stop_time(p - dist[g, k], -arrive_hi[g, k], -arrive_lo[g, k], vmax, amax))
        grid = (np.maximum(np.maximum.outer(*firsts), z_up[g]) + np.maximum(np.maximum.outer(*seconds), z_down[g]))
        assert bound[g] <= grid.min() + 1e-9
        assert bound[g] >= grid.min() - 0.01
    assert np.all(bound >= alone - 0.007) and np.mean(bound - alone) > 0.02
