"""Travel at the arm's joint limits: turns at cusps as joint-space moves and the other valve-shut
moves re-timed along their own path, faster, within the limits, every sprayed sample where it
was, clear of the canvas by the lift; and the joints' own lower bound on such a job."""
import math

import numpy as np
import pytest

from saypaint.backends.arm_travel import capped, duration, fastest_profile, within_limits
from saypaint.job.ir import Trajectory
from saypaint.job.mcapio import read_job
from saypaint.robot.torques import derivatives


def test_one_joint_speeds_up_to_its_limit_and_back_as_a_double_integrator():
    dt, w, steps = 0.008, 0.4, 200                       # a joint moving at 0.4 rad/s for 1.6 s
    q = (np.arange(steps + 1) * dt * w)[:, None]
    vmax, amax = np.array([2.0]), 8.0
    x = fastest_profile(q, dt, vmax, amax)
    distance = w * steps * dt
    ramp = (vmax[0] ** 2 - w ** 2) / amax                 # both ramps' distance together
    best = 2 * (vmax[0] - w) / amax + (distance - ramp) / vmax[0]
    assert duration(x, dt) == pytest.approx(best, rel=0.01)
    assert x[0] == x[-1] == 1.0 and np.sqrt(x.max()) * w == pytest.approx(vmax[0], rel=1e-3)
    target = math.ceil(duration(x, dt) / dt) * dt
    slower = capped(x, dt, target)
    assert duration(slower, dt) == pytest.approx(target, abs=1e-9)
    assert within_limits(slower, q, dt, vmax, amax)
    assert not within_limits(x * 1.5, q, dt, vmax, amax)


def test_an_end_speed_beyond_the_limit_is_left_alone():
    q = (np.arange(50) * 0.008 * 3.0)[:, None]            # 3 rad/s against a 2 rad/s limit
    assert fastest_profile(q, 0.008, np.array([2.0]), 8.0) is None


@pytest.fixture(scope="module")
def girl(tmp_path_factory):
    """The girl SVG compiled with the defaults, and again with travel as the time pass flew it."""
    from click.testing import CliRunner

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("girl")
    svg = str(__import__("conftest").ROOT / "examples" / "girl_on_grass.svg")
    jobs = {}
    for travel in ("joints", "nozzle"):
        out = folder / f"{travel}.mcap"
        r = CliRunner().invoke(main, ["compile", svg, "-o", str(out), "-q", "--set", f"arm.travel={travel}"])
        assert r.exit_code == 0, r.output
        jobs[travel] = read_job(out)
    return jobs


def test_joint_travel_is_faster_and_sprays_the_same_samples(girl):
    fast, slow = girl["joints"].trajectory, girl["nozzle"].trajectory
    assert fast.duration_s < slow.duration_s - 1.0
    assert np.count_nonzero(fast.spray) == np.count_nonzero(slow.spray)
    assert np.array_equal(fast.position[fast.spray], slow.position[slow.spray])
    assert np.array_equal(fast.stroke[fast.spray], slow.stroke[slow.spray])


def test_joint_travel_keeps_the_joint_limits(girl):
    from saypaint.robot.ik import machine_arm
    from saypaint.robot.machine import job_machine
    job = girl["joints"]
    machine = job_machine(job)
    robot, _ = machine_arm(machine)
    qd, qdd = derivatives(job.joint_trajectory.t, job.joint_trajectory.q)
    assert np.max(np.abs(qd) / (robot.velocity_limit * machine.velocity_scale)) <= 1.0
    assert np.max(np.abs(qdd)) <= machine.acceleration_limit * 1.0001


def test_every_travel_move_stays_above_the_canvas_by_the_lift_in_the_arms_kinematics(girl):
    from saypaint.robot.ik import machine_arm
    from saypaint.robot.machine import job_machine
    job = girl["joints"]
    tr, jt, motion = job.trajectory, job.joint_trajectory, job.motion
    _, ik = machine_arm(job_machine(job))
    inverse = np.linalg.inv(job.canvas.pose)
    height = np.array([(inverse @ np.r_[ik.nozzle(q)[0], 1.0])[2] for q in jt.q])
    assert np.abs(height - tr.position[:, 2]).max() < 2e-4          # FK agrees with the nozzle path
    shut = np.flatnonzero(np.diff(np.r_[0, (~tr.spray).astype(np.int8), 0]))
    checked = turns = 0
    for a, b in zip(shut[::2], shut[1::2]):
        if a == 0 or b >= len(tr.t):
            continue                                   # the job's ends
        low = min(height[a - 1], height[b])
        if tr.stroke[a - 1] == tr.stroke[b]:           # a turn at a cusp: no lift, never nearer than the lift
            assert height[a:b].min() >= min(low, motion.retract_m) - 2e-4
            turns += 1
            continue
        top = max(tr.position[a - 1, 2], tr.position[b, 2]) + motion.retract_m
        assert height[a:b].min() >= low - 2e-4
        assert height[a:b].max() >= top - 2e-4
        checked += 1
    assert checked >= 20 and turns >= 20


def test_a_turn_is_a_joint_space_move_near_the_joints_own_bound(girl):
    from saypaint.compiler.analysis.duration import time_figures
    figures = time_figures(girl["joints"])
    assert figures["duration_over_bound"] >= 1.0
    assert figures["valve_shut_lower_bound_s"] <= figures["valve_shut_time_s"]
    assert figures["duration_lower_bound_nozzle_model_s"] > figures["duration_lower_bound_s"]
    slow = time_figures(girl["nozzle"])
    assert "valve_shut_lower_bound_s" not in slow and slow["duration_over_bound"] >= 1.0


def test_the_joints_bound_is_a_double_integrators_time():
    from saypaint.compiler.analysis.joint_bound import move_bounds
    vlim, alim = np.array([3.0, 3.0]), 10.0
    rest = np.zeros((1, 2))
    # From rest to rest over 0.4 rad (the other joint still): accelerate and brake, 2·√(d/a).
    t = move_bounds(rest, rest, np.array([[0.4, 0.0]]), rest, vlim, alim)[0]
    assert t == pytest.approx(2 * math.sqrt(0.4 / alim))
    # A reversal in place: 1 rad/s one way to 1 rad/s the other takes at least 2 / a.
    t = move_bounds(rest, np.array([[1.0, 0.0]]), rest, np.array([[-1.0, 0.0]]), vlim, alim)[0]
    assert t >= 2 / alim - 1e-9


def _two_sprays(gap: int, speed: float):
    """One joint at ``speed`` rad/s throughout (the nozzle along x with it): 50 samples sprayed,
    ``gap`` shut, 50 sprayed, one stroke."""
    n, dt = 100 + gap, 0.008
    q = (np.arange(n) * dt * speed)[:, None]
    spray = np.ones(n, dtype=bool)
    spray[50:50 + gap] = False
    position = np.c_[q[:, 0] * 0.1, np.zeros(n), np.full(n, 0.02)]
    traj = Trajectory(t=np.arange(n) * dt, position=position, spray=spray, paint=np.zeros(n, dtype=np.int64),
                      rate_hz=1 / dt, valve_on_lead_s=0.04, valve_off_lead_s=0.02, path_grid_m=0.001,
                      cusp_turns=True, bend_tolerance=0.0005, stroke=np.where(spray, 0, -1))
    return traj, q


def test_no_move_is_quicker_than_the_valve_can_shut_and_open_again():
    from saypaint.backends.arm_travel import least_shut_periods, retime_travel
    from saypaint.backends.programs import valve_commands
    traj, q = _two_sprays(30, 0.5)
    assert least_shut_periods(traj) == 4           # 20 ms between the latencies: 3 shut samples, 24 ms
    # At the joint limits far above the move's speed, the move would take a period or two.
    fast = retime_travel(traj, q, np.array([50.0]), 5000.0)
    assert fast.moves == 1
    tr = fast.traj
    edges = np.diff(np.r_[0, tr.spray.astype(np.int8), 0])
    shut, opened = np.flatnonzero(edges == -1)[0], np.flatnonzero(edges == 1)[1]
    assert round((tr.t[opened] - tr.t[shut - 1]) * tr.rate_hz) == 4
    commands = [t for t, _ in valve_commands(tr)]
    assert np.all(np.diff(commands) > 0)


def test_verify_fails_a_valve_shut_for_less_than_its_latencies_allow():
    from saypaint.backends.verify import check_trajectory
    from saypaint.compiler.time.motion import MotionConfig
    from saypaint.job.ir import Canvas, Job
    canvas = Canvas(width_m=1, height_m=1, raster_width=8, raster_height=8)
    for gap, fails in ((1, True), (2, True), (3, False)):
        traj, _ = _two_sprays(gap, 0.5)
        job = Job(canvas=canvas, motion=MotionConfig().motion(), trajectory=traj)
        said = [m for m in check_trajectory(job) if "cannot shut and open again" in m]
        assert bool(said) == fails, (gap, said)
