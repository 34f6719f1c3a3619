"""The order pass's travel model (travel_times), its route polish (timed_routes) and their effect."""
import numpy as np
from conftest import fast_motion
from conftest import random_painted_job as random_job
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import saypaint
from saypaint.compiler.order.plan import timed_polish
from saypaint.compiler.order.timed_routes import polish, route_cost
from saypaint.compiler.order.travel_times import end_states, hop_times
from saypaint.compiler.time.axis_moves import plan_moves
from saypaint.job.ir import Stroke

MODEL = fast_motion()


def _line(x0, x1, y=0.5, width=0.02):
    return Stroke(points=np.array([[x0, y], [x1, y]]), widths=np.full(2, width), kind="polyline",
                  color=(0.9, 0.1, 0.1), paint=0)


def test_a_hop_in_line_at_full_speed_is_the_time_pass_move():
    strokes = (_line(0.1, 0.3), _line(0.5, 0.7))
    ends = end_states(strokes, MODEL)
    assert np.allclose(ends.velocity[:, :, 0], 0.6)          # paint speed 0.625 m/s, capped by the x bound
    hop = hop_times(ends, 0, False, 1, False, MODEL)
    z = ends.standoff[0, 1]
    move = plan_moves([0.3, 0.5, z], [0.6, 0, 0], [0.5, 0.5, z], [0.6, 0, 0], [z + MODEL.retract_m],
                      MODEL.max_velocity, MODEL.travel_acceleration)[0]
    assert abs(hop - 0.2 / 0.6) < 1e-9 and abs(move.duration - hop) < 1e-6
    assert abs(hop_times(ends, 1, True, 0, True, MODEL) - hop) < 1e-12    # the same hop, both reversed


@settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000))
def test_hops_are_time_symmetric_and_never_above_the_time_pass_move(seed):
    job = random_job(seed, 12, kinds=("bezier", "polyline"))
    ends = end_states(job.strokes, MODEL)
    a, b = np.meshgrid(np.arange(12), np.arange(12))
    a, b = a.ravel(), b.ravel()
    rng = np.random.default_rng(seed)
    ra, rb = rng.random(len(a)) < 0.5, rng.random(len(a)) < 0.5
    hop = hop_times(ends, a, ra, b, rb, MODEL)
    assert np.allclose(hop, hop_times(ends, b, ~rb, a, ~ra, MODEL), rtol=0, atol=1e-12)
    leave_end, enter_end = np.where(ra, 0, 1), np.where(rb, 1, 0)
    sa, sb = np.where(ra, -1.0, 1.0), np.where(rb, -1.0, 1.0)
    p0 = np.c_[ends.position[a, leave_end], ends.standoff[a, leave_end]]
    v0 = np.c_[ends.velocity[a, leave_end] * sa[:, None], ends.z_rate[a, leave_end] * sa]
    p1 = np.c_[ends.position[b, enter_end], ends.standoff[b, enter_end]]
    v1 = np.c_[ends.velocity[b, enter_end] * sb[:, None], ends.z_rate[b, enter_end] * sb]
    safe = np.maximum(p0[:, 2], p1[:, 2]) + MODEL.retract_m
    moves = plan_moves(p0, v0, p1, v1, safe, MODEL.max_velocity, MODEL.travel_acceleration)
    durations = np.array([m.duration for m in moves])
    assert np.all(hop <= durations + 1e-9)                    # each axis at its fastest, unsynchronised
    assert np.median(hop / durations) > 0.9                   # and mostly what the synchronised move takes


def _neighbours(nodes):
    """Every route one reversal or one move (either way round) away."""
    k = len(nodes)
    for i in range(k):
        for j in range(i, k):
            out = nodes.copy()
            out[i:j + 1] = nodes[i:j + 1][::-1] ^ 1
            yield out
        rest = np.delete(nodes, i)
        for at in range(k):
            for node in (nodes[i], nodes[i] ^ 1):
                yield np.insert(rest, at, node)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), k=st.integers(1, 6))
def test_polish_ends_where_no_reversal_or_move_helps(seed, k):
    rng = np.random.default_rng(seed)
    table = rng.uniform(0.1, 1.0, (2 * k, 2 * k))             # not symmetric: the polish must not assume it
    entry, exit_ = rng.uniform(0.1, 1.0, 2 * k), rng.uniform(0.1, 1.0, 2 * k)
    start = 2 * rng.permutation(k) + rng.integers(0, 2, k)
    out = polish(start, table, entry, exit_)
    assert sorted((out // 2).tolist()) == list(range(k))
    cost = route_cost(out, table, entry, exit_)
    assert cost <= route_cost(start, table, entry, exit_) + 1e-12
    assert all(route_cost(nb, table, entry, exit_) >= cost - 1e-9 for nb in _neighbours(out))


def test_timing_the_order_by_travel_time_saves_real_travel_time():
    job = random_job(3, 60)
    plans = {model: saypaint.run_pass("order", job, travel_model=model) for model in ("distance", "time")}
    travel = {}
    for model, planned in plans.items():
        timed = saypaint.run_pass("time", planned)
        figures = saypaint.job_summary(timed)
        travel[model] = figures["travel_time_s"] - figures["can_change_time_s"]
    assert plans["time"].plan.order.tolist() != plans["distance"].plan.order.tolist() or \
        plans["time"].plan.reverse.tolist() != plans["distance"].plan.reverse.tolist()
    assert travel["time"] < 0.98 * travel["distance"]
    d = plans["distance"].plan
    _, _, before, after = timed_polish(job, d.order, d.reverse, np.array([s.paint for s in job.strokes]), job.motion)
    assert after < before


def test_order_and_time_fly_the_jobs_motion_model():
    """The motion pass sets the one model both passes read: faster axes, quicker travel and job."""
    job = random_job(5, 20)
    fast = saypaint.run_pass("motion", job, max_velocity=(1.2, 1.2, 0.8), max_acceleration=(6.0, 6.0, 6.0))
    assert fast.motion.max_velocity == (1.2, 1.2, 0.8) and job.motion.max_velocity == (0.6, 0.6, 0.4)
    slow_t, fast_t = (saypaint.run_pass("time", saypaint.run_pass("order", j)).trajectory for j in (job, fast))
    speed = lambda tr: np.abs(np.diff(tr.position[:, :2], axis=0) / np.diff(tr.t)[:, None]).max()  # noqa: E731
    assert speed(slow_t) <= 0.6 * 1.001 < speed(fast_t) <= 1.2 * 1.001
    def moving_off_s(tr):                                    # travelling between strokes, not standing still
        step = np.linalg.norm(np.diff(tr.position, axis=0), axis=1)
        return float(np.diff(tr.t)[~tr.spray[:-1] & (step > 1e-9)].sum())
    assert moving_off_s(fast_t) < 0.9 * moving_off_s(slow_t)
