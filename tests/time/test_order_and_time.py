import dataclasses
import math

import numpy as np
import pytest
from conftest import THREE_CANS, fast_motion
from conftest import random_painted_job as random_job
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import saypaint
from saypaint.compiler.order.plan import precedence, respects
from saypaint.compiler.time.axis_moves import feasible, plan_moves, sync_time
from saypaint.compiler.time.trajectory import TimeConfig
from saypaint.errors import SaypaintError
from saypaint.job.invariants import check_invariants
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke
from saypaint.physics import spray

PALETTE = THREE_CANS
MOTION = fast_motion()


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40))
def test_order_is_a_permutation_respecting_every_precedence_and_keeps_the_picture(seed, n):
    job = random_job(seed, n)
    out = saypaint.run_pass("order", job)
    assert sorted(out.plan.order.tolist()) == list(range(n))
    prec = precedence(job)
    assert respects(out.plan.order, prec)
    check_invariants("order", job, out)  # rendering in the new order equals the fit's within 1/255


def test_precedence_only_between_overlapping_strokes_of_different_paint():
    line = np.array([[0.2, 0.5], [0.4, 0.5], [0.6, 0.5], [0.8, 0.5]])
    far = line + [0, 0.4]
    s = lambda pts, p: Stroke(points=pts, widths=np.full(4, 0.05), color=PALETTE.paints[p].rgb, paint=p)  # noqa: E731
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64),
              strokes=(s(line, 0), s(line, 0), s(line, 1), s(far, 2)), palette=PALETTE)
    edges = {tuple(e) for e in precedence(job).edges.tolist()}
    assert edges == {(0, 2), (1, 2)}  # same paint commutes; the far stroke overlaps nothing


def test_no_order_the_precedences_allow_changes_the_picture_of_near_identical_cans():
    # Twenty semi-transparent strokes on one spot from cans 0.0024 apart: every swap of two is too
    # faint to see (α_i·α_j·|c_i − c_j| under half a level), but painted sorted by colour they shift
    # the spot by 3.5 levels. A test weighing the colours would let them commute; overlap alone
    # keeps every pair ordered.
    from saypaint.compiler.render.strokes import render_strokes
    colours = [(0.5 + 0.0024 * k, 0.5, 0.5) for k in range(20)]
    palette = Palette(paints=tuple(Paint(f"can {k}", c) for k, c in enumerate(colours)))
    cans = np.random.default_rng(0).permutation(20)
    line = np.array([[0.2, 0.5], [0.4, 0.5], [0.6, 0.5], [0.8, 0.5]])
    strokes = tuple(Stroke(points=line + [0, 0.002 * i], widths=np.full(4, 0.08), color=colours[k], paint=int(k),
                           opacity=0.2) for i, k in enumerate(cans))
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=96, raster_height=96), strokes=strokes,
              palette=palette, motion=MOTION)
    by_colour = np.argsort(cans)
    fit = render_strokes(strokes, job.canvas, profile="spray")
    assert np.abs(render_strokes(strokes, job.canvas, order=by_colour, profile="spray") - fit).max() > 2 / 255
    assert not respects(by_colour, precedence(job))
    check_invariants("order", job, saypaint.run_pass("order", job))


def test_the_plan_carries_the_precedences_it_was_ordered_under():
    """inspect's figures read them from the plan; a plan without them (older job files) gets them
    worked out again under the order pass's recorded options, and they are the same."""
    from saypaint.compiler.analysis.precedence import job_precedence
    job = saypaint.run_pass("order", random_job(2, 30))
    reduced = precedence(job).reduced().edges
    assert np.array_equal(job.plan.precedence, reduced) and len(reduced) > 0
    assert np.array_equal(job_precedence(job).edges, reduced)
    bare = job.replace(plan=dataclasses.replace(job.plan, precedence=None))
    assert np.array_equal(job_precedence(bare).edges, reduced)
    swapped = saypaint.Plan(order=job.plan.order[::-1].copy(), reverse=job.plan.reverse, precedence=reduced)
    with pytest.raises(SaypaintError, match="breaks the plan's own precedences"):
        job.replace(plan=swapped)


def test_order_saves_travel_and_can_changes():
    job = random_job(3, 60)
    out = saypaint.run_pass("order", job)
    s = saypaint.job_summary(out)
    fit = saypaint.job_summary(job.replace(plan=saypaint.Plan(order=np.arange(60), reverse=np.zeros(60, bool))))
    assert s["travel_length_m"] < 0.6 * fit["travel_length_m"]
    assert s["paint_changes"] < fit["paint_changes"]


def test_later_improvement_sweeps_look_again_only_where_moves_were_and_still_gain():
    """Sweeps after the first try only runs near what the last sweep moved; on three 150-stroke
    jobs they still lower the objective (travel plus can changes), by more than 0.5 % together,
    and keep every precedence; run on from one sweep's result they never raise it."""
    from saypaint.compiler.order.plan import Costs, OrderConfig, improve
    totals = []
    for seed in (5, 6, 7):
        job = random_job(seed, 150)
        one = saypaint.run_pass("order", job, sweeps=1, travel_model="distance")
        many = saypaint.run_pass("order", job, sweeps=10, travel_model="distance")
        costs = Costs(job, OrderConfig())
        assert respects(many.plan.order, precedence(job))
        totals.append((costs.total(one.plan.order, one.plan.reverse), costs.total(many.plan.order, many.plan.reverse)))
        assert totals[-1][1] < totals[-1][0]
    assert sum(m for _, m in totals) < 0.995 * sum(o for o, _ in totals)
    prec = precedence(job).reduced()
    again = improve(one.plan.order, one.plan.reverse, prec, costs, 3, 9)     # the other nine sweeps
    assert costs.total(*again) <= costs.total(one.plan.order, one.plan.reverse)


def _timed(job, **time_options):
    job = job if job.motion is not None else job.replace(motion=MOTION)
    return saypaint.run_pass("time", saypaint.run_pass("order", job), **time_options)


@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(1, 12))
def test_trajectory_properties(seed, n):
    job = random_job(seed, n, kinds=("bezier", "polyline"))
    out = _timed(job)
    t = out.trajectory
    dt = np.diff(t.t)
    assert np.all(dt > 0)                                               # strictly increasing time
    assert np.allclose(dt[:-1], 1 / TimeConfig().rate_hz, atol=1e-9)             # control-rate samples
    vel = np.diff(t.position, axis=0) / dt[:, None]
    vmax = np.array(MOTION.max_velocity)
    # Tolerance: 5 % on the bounds, for finite differences of 125 Hz samples (8 ms apart).
    assert np.all(np.abs(vel[:-1]) <= vmax * 1.05 + 1e-6), np.abs(vel).max(0)
    acc = np.diff(vel[:-1], axis=0) / dt[1:-1, None]
    assert np.all(np.abs(acc) <= np.array(MOTION.max_acceleration) * 1.05 + 1e-6), np.abs(acc).max(0)
    step = np.linalg.norm(np.diff(t.position, axis=0), axis=1)
    assert step.max() <= np.linalg.norm(vmax) / TimeConfig().rate_hz * 1.05   # continuous: no jumps
    assert not np.any(t.spray & (t.stroke < 0))                        # spray off throughout travel
    assert np.all(t.stroke[t.spray] >= 0)
    z = t.position[:, 2]
    assert np.all(z[t.spray] >= MOTION.min_standoff_m - 1e-9) and np.all(z[t.spray] <= MOTION.max_standoff_m + 1e-9)
    assert np.all(z >= MOTION.min_standoff_m - 1e-9)
    assert set(np.unique(t.stroke[t.stroke >= 0])) == set(range(n))    # every stroke painted
    for i, s in enumerate(job.strokes):                                 # at its width's standoff
        zs = z[t.stroke == i]
        assert np.allclose(zs, s.widths[0] / (2 * math.tan(MOTION.spray_angle_rad / 2)), atol=1e-6)


def test_paint_speed_follows_the_flux_model():
    line = np.array([[0.1, 0.5], [0.4, 0.5], [0.6, 0.5], [0.9, 0.5]])
    job = Job(canvas=Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64),
              strokes=(Stroke(points=line, widths=np.full(4, 0.05), color=(0, 0, 0)),))
    out = _timed(job)
    t = out.trajectory
    v = np.linalg.norm(np.diff(t.position[:, :2], axis=0), axis=1) * t.rate_hz
    v_paint = float(spray.paint_speed(MOTION, 1.0, 0.05))  # Q·g(0)/h: opaque, 50 mm, the thickest film
    assert v[t.spray[:-1]].max() == pytest.approx(v_paint, rel=0.03)
    assert t.valve_on_lead_s == 0.04 and t.valve_off_lead_s == 0.02


def test_dots_duplicates_and_sharp_corners():
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    dot = Stroke(points=np.array([[0.5, 0.5]]), widths=np.array([0.03]), color=(0, 0, 0), kind="polyline")
    dup = Stroke(points=np.array([[0.2, 0.2], [0.2, 0.2], [0.4, 0.2], [0.4, 0.2]]), widths=np.full(4, 0.02),
                 color=(0, 0, 0), kind="polyline")
    corner = Stroke(points=np.array([[0.6, 0.2], [0.9, 0.2], [0.9, 0.5]]), widths=np.full(3, 0.02),
                    color=(0, 0, 0), kind="polyline")
    out = _timed(Job(canvas=c, strokes=(dot, dup, corner)), cusps="turn")
    t = out.trajectory
    dwell = np.count_nonzero(t.stroke == 0) / t.rate_hz
    # Standing still lays Q·t·p(0) at the spot's centre, p(0) = (1 − e^−4.5)/(2πσ²(1 − 5.5·e^−4.5)):
    # an opaque dot stands until that is the thickest film allowed.
    sigma, cut = 0.03 / 4, np.exp(-4.5)
    p0 = (1 - cut) / (2 * np.pi * sigma ** 2 * (1 - 5.5 * cut))
    assert dwell == pytest.approx(MOTION.max_film_m / (MOTION.flow_m3_s * p0), abs=2 / t.rate_hz)
    # At the corner the valve shuts and the nozzle turns, spray off: both sides are painted at speed.
    on = np.flatnonzero(t.stroke == 2)
    assert np.count_nonzero(np.diff(on) > 1) == 1                  # two passes, a turn between them
    both = np.flatnonzero((t.stroke[:-1] == 2) & (t.stroke[1:] == 2))
    v = np.linalg.norm(np.diff(t.position[:, :2], axis=0), axis=1) * t.rate_hz
    v_paint = float(spray.paint_speed(MOTION, 1.0, 0.02))
    assert v[both].min() == pytest.approx(v_paint, rel=0.02) and v[both].max() == pytest.approx(v_paint, rel=0.02)
    assert np.linalg.norm(t.position[on[-1], :2] - [0.9, 0.5]) < 0.01


def test_with_cusps_stop_a_stroke_stops_at_its_cusp_spraying():
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    corner = Stroke(points=np.array([[0.6, 0.2], [0.9, 0.2], [0.9, 0.5]]), widths=np.full(3, 0.02),
                    color=(0, 0, 0), kind="polyline")
    t = _timed(Job(canvas=c, strokes=(corner,)), cusps="stop").trajectory
    on = np.flatnonzero(t.stroke == 0)
    assert np.all(np.diff(on) == 1)                                 # one pass through the stop
    p = t.position[on, :2]
    near = np.linalg.norm(p - [0.9, 0.2], axis=1) < 0.004
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) * t.rate_hz
    assert v[near[:-1]].min() < 0.3 * v.max()  # slows for the corner


def test_widths_the_cap_cannot_make_are_one_error_listing_them():
    job = random_job(1, 6)
    wide = dataclasses.replace(job.strokes[2], widths=np.full(4, 0.5))
    job = job.replace(strokes=job.strokes[:2] + (wide,) + job.strokes[3:])
    with pytest.raises(SaypaintError, match=r"1 stroke\(s\).*strokes 2 \(500.0–500.0 mm\).*5.4–160.8 mm"):
        _timed(job)


def test_time_needs_a_plan():
    with pytest.raises(SaypaintError, match="needs plan.*'order'"):
        saypaint.run_pass("time", random_job(0, 3))


def _first_feasible_by_scan(d, v0, v1, vmax, amax, t_from=0.0, step=2e-5):
    T = np.arange(0, 4, step)
    ok = feasible(T, d, v0, v1, vmax, amax) & (T >= t_from)
    return T[np.argmax(ok)]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(d=st.floats(-0.3, 0.3), v0=st.floats(-0.6, 0.6), v1=st.floats(-0.6, 0.6), t_from=st.sampled_from([0.0, 0.3]))
def test_sync_time_is_the_first_duration_an_axis_can_make(d, v0, v1, t_from):
    """Against a scan of every duration on a 20 µs grid — including the gaps a fast short hop has."""
    got = float(sync_time([[d]], [[v0]], [[v1]], [0.6], [3.0], [t_from])[0])
    ref = _first_feasible_by_scan(d, v0, v1, 0.6, 3.0, t_from)
    assert feasible(np.array([got]), d, v0, v1, 0.6, 3.0)[0] and got >= t_from - 1e-12
    assert ref - 2e-5 <= got <= ref + 1e-9


def test_a_short_hop_at_full_speed_takes_no_detour():
    """Leaving and arriving at the speed bound 1 cm apart: 1/60 s straight on — the durations just
    after it are infeasible (the gap), and the search must not step over the island."""
    assert float(sync_time([[0.01]], [[0.6]], [[0.6]], [0.6], [3.0], [0.0])[0]) == pytest.approx(0.01 / 0.6)
    assert not feasible(np.array([0.1]), 0.01, 0.6, 0.6, 0.6, 3.0)[0]


def test_moves_keep_the_bounds_and_meet_both_states():
    rng = np.random.default_rng(0)
    g = 40
    p0 = np.c_[rng.uniform(0, 1, (g, 2)), rng.uniform(0.02, 0.05, g)]
    p1 = np.c_[p0[:, :2] + rng.normal(0, 0.05, (g, 2)), rng.uniform(0.02, 0.05, g)]
    v0 = np.c_[rng.uniform(-0.6, 0.6, (g, 2)), rng.uniform(-0.05, 0.05, g)]
    v1 = np.c_[rng.uniform(-0.6, 0.6, (g, 2)), rng.uniform(-0.05, 0.05, g)]
    vmax, amax = np.array([0.6, 0.6, 0.4]), np.array([3.0, 3.0, 3.0])
    safe = np.maximum(p0[:, 2], p1[:, 2]) + 0.01
    for k, m in enumerate(plan_moves(p0, v0, p1, v1, safe, vmax, amax)):
        t = np.linspace(0, m.duration, 4001)
        q = m(t)
        assert np.allclose(q[0], p0[k], atol=1e-9) and np.allclose(q[-1], p1[k], atol=1e-9)
        _, v, a = m.xy(t)
        assert np.allclose(v[0], v0[k, :2], atol=1e-9) and np.allclose(v[-1], v1[k, :2], atol=1e-6)
        assert np.all(np.abs(v) <= vmax[:2] + 1e-9) and np.all(np.abs(a) <= amax[:2] + 1e-9)
        assert q[:, 2].max() == pytest.approx(safe[k], abs=1e-7)            # the lift reaches the safe standoff
        vz = np.diff(q[:, 2]) / np.diff(t)
        assert np.all(np.abs(vz) <= vmax[2] + 1e-6)
        # The slowest axis sets the duration: no axis (nor the lift) could have done it faster.
        fastest = max(_first_feasible_by_scan(p1[k, i] - p0[k, i], v0[k, i], v1[k, i], vmax[i], amax[i], step=1e-4)
                      for i in range(2))
        assert m.duration >= fastest - 1e-4


def test_inspect_reports_timing_figures(cli, tmp_path, examples):
    out = tmp_path / "j.mcap"
    assert cli("compile", examples / "girl_on_grass.svg", "-o", out, "-q", "--backend", "none").exit_code == 0
    import json
    s = json.loads(cli("inspect", out, "--json").stdout)
    assert s["duration_s"] > s["paint_time_s"] > 0 and s["travel_length_m"] > 0 and s["paint_changes"] >= 1
    assert s["duration_over_bound"] >= 1.0 and s["fewest_paint_changes"] <= s["paint_changes"]
    assert s["travel_time_s"] + s["paint_time_s"] == pytest.approx(s["duration_s"], rel=1e-6)


def _speeds(t):
    return np.linalg.norm(np.diff(t.position[:, :2], axis=0), axis=1) * t.rate_hz


def test_strokes_of_one_can_are_flown_through_at_paint_speed():
    """Within a can's batch the nozzle enters each stroke already at paint speed (even film from the
    first millimetre) — the first one too, after a run-up from rest — leaves the last one at paint
    speed, and never stops between strokes; it lifts to the safe standoff between them."""
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    rows = [np.array([[0.2, y], [0.8, y]]) for y in (0.3, 0.5, 0.7)]
    job = Job(canvas=c, strokes=tuple(Stroke(points=p, widths=np.full(2, 0.05), kind="polyline", color=(0, 0, 0))
                                      for p in rows))
    timed = _timed(job)
    t = timed.trajectory
    v, v_paint = _speeds(t), float(spray.paint_speed(MOTION, 1.0, 0.05))
    for i in timed.plan.order:                         # strokes entered from travel or the run-up
        on = np.flatnonzero(t.stroke == i)
        assert v[on[0]] == pytest.approx(v_paint, rel=0.05)
    last = np.flatnonzero(t.stroke == timed.plan.order[-1])
    assert v[last[-2]] == pytest.approx(v_paint, rel=0.05)   # and left at speed, braking to rest after it
    first = job.strokes[timed.plan.order[0]]
    entry = first.points[-1] if timed.plan.reverse[0] else first.points[0]
    run_up = v_paint ** 2 / (2 * MOTION.travel_acceleration[0])    # flat out from rest to paint speed
    assert np.linalg.norm(t.position[0, :2] - entry) == pytest.approx(run_up, rel=0.02)   # starts behind it
    first_off = np.flatnonzero(t.stroke == timed.plan.order[0])[-1]
    last_on = np.flatnonzero(t.stroke == timed.plan.order[-1])[0]
    assert v[first_off:last_on].min() > 0.2 * v_paint    # no stop between the first stroke's end and the last's start
    travel = (t.stroke < 0) & (np.arange(len(t.t)) > first_off) & (np.arange(len(t.t)) < last_on)
    assert t.position[travel, 2].max() == pytest.approx(MOTION.standoff(0.05) + MOTION.retract_m, abs=1e-4)
    painted = t.spray[:-1] & t.spray[1:]
    assert np.all(v[painted] <= v_paint * 1.03)        # never faster than the film allows


@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(2, 14))
def test_duration_is_never_below_its_lower_bound(seed, n):
    s = saypaint.job_summary(_timed(random_job(seed, n, kinds=("bezier", "polyline"))))
    assert s["duration_s"] >= s["duration_lower_bound_s"] > 0
    assert s["fewest_paint_changes"] <= s["paint_changes"]


def test_parallel_solving_gives_the_same_trajectory(monkeypatch):
    from saypaint.compiler.time import trajectory as time_pass
    monkeypatch.setattr(time_pass, "PARALLEL_MIN_RUNS", 1)
    job = saypaint.run_pass("order", random_job(5, 20))
    one = saypaint.run_pass("time", job, workers=1).trajectory
    two = saypaint.run_pass("time", job, workers=2).trajectory
    for name in ("t", "position", "spray", "paint", "stroke"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name


@pytest.mark.parametrize("d, u0, u1", [(0.3, 0.0, 0.0), (0.02, 0.0, 0.0), (0.3, 0.4, 0.1), (0.05, 0.5, 0.5),
                                       (0.2, 0.0, 0.55), (0.01, 0.5, 0.0)])
def test_axis_travel_time_is_the_fastest_trapezoid(d, u0, u1):
    """Leaving at most u0 and arriving at most u1: no accelerate–cruise–brake profile (searched over
    its peak speed and entry/exit speeds) beats the closed form, and the best comes within 0.5 %."""
    from saypaint.physics.axis_times import axis_travel_time
    vmax, amax = 0.6, 3.0
    got = float(axis_travel_time(np.array([d]), np.array([u0]), np.array([u1]), vmax, amax)[0])
    if u0 == u1 == 0:
        assert got == pytest.approx(float(sync_time([[d]], [[0.0]], [[0.0]], [vmax], [amax], [0.0])[0]), rel=1e-9)
    best = np.inf
    for a in np.linspace(0, u0, 21):
        for b in np.linspace(0, u1, 21):
            for peak in np.linspace(max(a, b), vmax, 121):
                ramp = (2 * peak ** 2 - a * a - b * b) / (2 * amax)
                if ramp <= d + 1e-12:
                    best = min(best, (2 * peak - a - b) / amax + (d - ramp) / peak if peak > 0 else np.inf)
    assert got <= best + 1e-9 and got >= 0.995 * best - 1e-9


@pytest.mark.parametrize("cusps", ["turn", "stop"])
def test_no_stroke_is_sprayed_quicker_than_its_bound(cusps):
    """The time pass spends on every stroke, from its first spraying sample to its last (turns at
    its cusps included), at least the time the lower bound allows it (whatever its entry and exit
    speed), to within a sample at either end."""
    from saypaint.compiler.analysis.duration import stroke_ends
    job = random_job(11, 10, kinds=("bezier", "polyline"))
    t = _timed(job, cusps=cusps).trajectory
    assert t.cusp_turns == (cusps == "turn")
    least = stroke_ends(job, TimeConfig().grid_m, t.cusp_turns, t.bend_tolerance).table.min(axis=(1, 2))
    dt = np.diff(t.t)
    on = t.spray[:-1] & (t.stroke[:-1] >= 0)
    sprayed = np.bincount(t.stroke[:-1][on], weights=dt[on], minlength=len(job.strokes))
    starts = t.spray & (t.stroke >= 0) & ~np.r_[False, t.spray[:-1]]
    passes = np.bincount(t.stroke[starts], minlength=len(job.strokes))
    assert (cusps == "turn") == bool(np.any(passes > 1))        # the random polylines have cusps
    spent = np.array([t.t[np.flatnonzero(t.stroke == i)[[0, -1]]] @ [-1, 1] + 1 / t.rate_hz
                      for i in range(len(job.strokes))])
    assert np.all(spent >= least - 2 / t.rate_hz)
    assert sprayed.sum() <= 1.1 * least.sum()


def test_a_u_turn_between_strokes_still_enters_at_paint_speed():
    """Two rows 1.5 cm apart, painted there and back: the travel loops round so the second row is
    entered at paint speed too, and takes no longer than the slower axis needs."""
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    rows = [np.array([[0.2, 0.5], [0.8, 0.5]]), np.array([[0.8, 0.515], [0.2, 0.515]])]
    job = Job(canvas=c, strokes=tuple(Stroke(points=p, widths=np.full(2, 0.05), kind="polyline", color=(0, 0, 0))
                                      for p in rows))
    v_paint = float(spray.paint_speed(MOTION, 1.0, 0.05))
    out = _timed(job)
    t = out.trajectory
    first, second = (np.flatnonzero(t.stroke == i) for i in out.plan.order)
    assert _speeds(t)[second[0]] == pytest.approx(v_paint, rel=0.03)
    gap = t.t[second[0]] - t.t[first[-1]]
    # x turns round from +v_paint to −v_paint (2·v_paint/a) while z rises 1 cm and comes down, each
    # rest to rest (2·√(0.01/a) apiece), at the travel acceleration: the slower of the two, a sample
    # step either side.
    a = MOTION.travel_acceleration[0]
    need = max(2 * v_paint / a, 4 * np.sqrt(0.01 / a))
    assert need - 2 / t.rate_hz <= gap <= need + 2 / t.rate_hz


def test_a_can_change_waits_where_the_two_moves_are_quickest():
    """Two strokes of different paints on one line, the second straight ahead: flying on and
    stopping where its run-up starts beats braking at once and setting off again from there."""
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    parts = [np.array([[0.1, 0.5], [0.3, 0.5]]), np.array([[0.7, 0.5], [0.9, 0.5]])]
    job = Job(canvas=c, strokes=tuple(Stroke(points=p, widths=np.full(2, 0.05), kind="polyline",
                                             color=PALETTE.paints[k].rgb, paint=k) for k, p in enumerate(parts)),
              palette=PALETTE)
    out = _timed(job)
    t = out.trajectory
    still = np.flatnonzero((t.paint == out.strokes[out.plan.order[1]].paint) & (t.stroke < 0))
    wait = t.position[still[0], 0]                    # where the new can is loaded (standing still)
    start = job.strokes[out.plan.order[1]].points[-1 if out.plan.reverse[1] else 0, 0]
    v_paint = float(spray.paint_speed(MOTION, 1.0, 0.05))
    run_up = v_paint ** 2 / (2 * MOTION.travel_acceleration[0])
    assert abs(wait - start) == pytest.approx(run_up, abs=1e-3)   # the run-up's start


def test_the_bound_sees_the_stop_for_a_can_change():
    """Two strokes of different paints on one line: the arm must come to rest for the change, and
    the bound counts that stop (flying through it, it was 1 % under the duration)."""
    c = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
    parts = [np.array([[0.1, 0.5], [0.3, 0.5]]), np.array([[0.7, 0.5], [0.9, 0.5]])]
    job = Job(canvas=c, strokes=tuple(Stroke(points=p, widths=np.full(2, 0.05), kind="polyline",
                                             color=PALETTE.paints[k].rgb, paint=k) for k, p in enumerate(parts)),
              palette=PALETTE)
    s = saypaint.job_summary(_timed(job))
    assert s["fewest_paint_changes"] == 1
    assert 1.0 <= s["duration_over_bound"] <= 1.007


def test_greedy_gives_up_once_another_start_is_cheaper():
    from saypaint.compiler.order.plan import Costs, OrderConfig, greedy
    job = random_job(3, 60)
    prec, costs = precedence(job).reduced(), Costs(job, OrderConfig())
    whole = greedy(job, prec, costs)
    total = costs.total(*whole)
    assert greedy(job, prec, costs, give_up_above=total - 1e-6) is None
    again = greedy(job, prec, costs, give_up_above=total + 1e-6)
    assert np.array_equal(again[0], whole[0]) and np.array_equal(again[1], whole[1])


def _square(x):
    return x * x


def _both_ways_in_a_pool_worker(_):
    from saypaint.run.workers import ordered_map, side_by_side
    return list(ordered_map(_square, [1, 2, 3], workers=2, min_items=1)), side_by_side(_square, 4, 5)


def test_worker_pools_run_in_process_inside_a_daemonic_worker():
    # A user's own multiprocessing pool worker may not fork children: the passes then run serially.
    import multiprocessing
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.map(_both_ways_in_a_pool_worker, [0]) == [([1, 4, 9], (16, 25))]
