"""A stopped job resumed paints nothing twice: stops injected everywhere, the painted-then-resumed
canvas simulated and compared with the uninterrupted one."""
import numpy as np
import pytest
from conftest import EXAMPLES

from saypaint.backends.sim import SimConfig, simulate
from saypaint.compiler.resume.place import stop_sample
from saypaint.compiler.resume.remainder import as_run, restart_sample, resumed
from saypaint.errors import SaypaintError
from saypaint.job.mcapio import read_job

FILM_RATIO = 1.15
"""No pixel's film more than this over its film in the uninterrupted job."""


def seam_pixels(job, painting) -> float:
    """The pixels one spot covers (its cut Gaussian reaches 0.75 of its width from the centre): a
    seam changes the painting only where the stopped spot lay."""
    width = float(job.motion.spot_width(job.trajectory.position[job.trajectory.spray, 2]).max())
    pixel = job.canvas.width_m / painting.shape[1]
    return np.pi * (0.75 * width / pixel) ** 2


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The girl SVG and a small picture, compiled with the defaults (arm and sim)."""
    from click.testing import CliRunner
    from PIL import Image

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("resume")
    picture = folder / "blobs.png"
    yy, xx = np.mgrid[0:48, 0:48]
    img = np.full((48, 48, 3), 255, np.uint8)
    img[(yy - 18) ** 2 + (xx - 16) ** 2 < 100] = (200, 30, 40)
    img[(yy - 30) ** 2 + (xx - 32) ** 2 < 120] = (30, 60, 190)
    Image.fromarray(img).save(picture)
    jobs = {}
    for name, src, extra in (("girl", EXAMPLES / "girl_on_grass.svg", []),
                             ("picture", picture, ["--set", "image.raster=48", "--set", "vectorize.strokes=16",
                                                   "--set", "vectorize.iterations=10"])):
        out = folder / f"{name}.mcap"
        r = CliRunner().invoke(main, ["compile", str(src), "-o", str(out), "-q", *extra])
        assert r.exit_code == 0, r.output
        jobs[name] = out
    return jobs


def _stops(traj, rng):
    """Stops of every kind: mid-stroke, mid-travel, at rest in a can change, the first sample, the
    last that leaves something to paint."""
    on = traj.spray
    spraying = np.flatnonzero(on[2:-1] & on[1:-2] & on[:-3] & on[3:]) + 2     # a period or more from a switch
    travel = np.flatnonzero(~traj.spray)
    step = np.linalg.norm(np.diff(traj.position, axis=0), axis=1)
    resting = np.flatnonzero((step < 1e-9) & ~traj.spray[1:]) + 1
    last = int(np.flatnonzero(traj.spray)[-1])
    picks = [0, last]
    for pool, n in ((spraying, 8), (travel[travel < last], 5), (resting[resting < last], 3)):
        if len(pool):
            picks += rng.choice(pool, min(n, len(pool)), replace=False).tolist()
    return sorted(set(int(k) for k in picks))


@pytest.mark.parametrize("name", ["girl", "picture"])
def test_stops_anywhere_resume_to_the_uninterrupted_painting(compiled, name):
    job = read_job(compiled[name])
    traj = job.trajectory
    full = simulate(job, SimConfig())
    painted = full.film > 0.1 * job.motion.film_m
    kinds = set()
    for stop in _stops(traj, np.random.default_rng(7)):
        rest, info = resumed(job, stop)
        assert rest.trajectory.spray[:np.argmax(rest.trajectory.spray)].sum() == 0
        kinds.add("mid-stroke" if info["cut"] else "between strokes")
        both = simulate(job.replace(trajectory=as_run(traj, stop, rest.trajectory)), SimConfig())
        ratio = float((both.film[painted] / full.film[painted]).max())
        changed = int((np.abs(both.painting - full.painting).max(axis=2) > 1 / 255).sum())
        assert ratio <= FILM_RATIO and changed <= seam_pixels(job, full.painting), (stop, info, ratio, changed)
        # the sprayed samples from the stop on are the job's own, where the robot runs them
        n = int(np.count_nonzero(traj.spray[stop:]))
        np.testing.assert_array_equal(rest.trajectory.position[rest.trajectory.spray][-n:],
                                      traj.position[stop:][traj.spray[stop:]])
    assert kinds == {"mid-stroke", "between strokes"}


def test_a_stop_within_a_period_of_the_valve_opening_costs_no_more_than_that_period(compiled):
    """Stopped one sample after its valve opened, a pass has laid half a period's paint as a dot:
    the seam's only extra is the valve's own switching, one control period's flow at most."""
    job = read_job(compiled["girl"])
    traj = job.trajectory
    full = simulate(job, SimConfig())
    pixel_area = (job.canvas.width_m / full.film.shape[1]) ** 2
    opens = np.flatnonzero(traj.spray[1:] & ~traj.spray[:-1]) + 1
    for stop in (opens[3:6] + 1).tolist():
        rest, _ = resumed(job, stop)
        both = simulate(job.replace(trajectory=as_run(traj, stop, rest.trajectory)), SimConfig())
        extra = (both.film.sum() - full.film.sum()) * pixel_area
        assert abs(extra) <= job.motion.flow_m3_s / traj.rate_hz * 1.01, stop
        changed = int((np.abs(both.painting - full.painting).max(axis=2) > 1 / 255).sum())
        assert changed <= seam_pixels(job, full.painting), (stop, changed)


def test_a_stop_mid_stroke_runs_its_painted_part_again_with_the_valve_shut(compiled):
    job = read_job(compiled["girl"])
    traj = job.trajectory
    stop = int(np.flatnonzero(traj.spray[1:] & traj.spray[:-1])[200]) + 1
    start = restart_sample(traj, stop)
    assert start < stop and traj.spray[start:stop].all() and not traj.spray[start - 1]
    rest, info = resumed(job, stop)
    r = rest.trajectory
    n = len(traj.t) - start
    np.testing.assert_array_equal(r.position[-n:], traj.position[start:])    # along its own path, at its speed
    assert not r.spray[-n:][:stop - start].any() and r.spray[-n:][stop - start]
    assert r.position[:, 2].max() >= traj.position[stop - 1, 2] + job.motion.retract_m - 1e-9   # lifted off
    assert info["cut"][0] == int(traj.stroke[stop]) and 0 < info["cut"][1] < 1


def test_places_resolve_to_samples_and_places_not_in_the_job_are_refused(compiled):
    traj = read_job(compiled["girl"]).trajectory
    k = int(np.flatnonzero(traj.spray)[50])
    assert stop_sample(traj, f"sample={k}") == k == stop_sample(traj, str(k))
    assert stop_sample(traj, f"time={float(traj.t[k])!r}") == k
    s = int(traj.stroke[k])
    assert stop_sample(traj, f"stroke={s}:0") == int(np.flatnonzero(traj.spray & (traj.stroke == s))[0])
    mid = stop_sample(traj, f"stroke={s}:0.5")
    assert traj.stroke[mid] == s
    for bad, words in (("sample=-1", "not in the job"), (f"sample={len(traj.t)}", "not in the job"),
                       ("time=1e9", "not in the job"), ("stroke=9999:0.5", "sprays no stroke 9999"),
                       (f"stroke={s}:1.5", "must lie in 0–1"), ("depth=3", "unknown kind of place"),
                       ("sample=abc", "is not a number")):
        with pytest.raises(SaypaintError, match=words):
            stop_sample(traj, bad)


def test_resume_writes_programs_that_verify_and_refuses_a_finished_job(cli, compiled, tmp_path):
    job = read_job(compiled["girl"])
    k = int(np.flatnonzero(job.trajectory.spray)[300])
    out = tmp_path / "resumed"
    r = cli("resume", compiled["girl"], "--at", f"sample={k}", "-o", out)
    assert r.exit_code == 0, r.stderr
    assert {"job.mcap", "program.script", "joint_trajectory.json"} <= {p.name for p in out.iterdir()}
    v = cli("verify", out / "job.mcap", out / "program.script", out / "joint_trajectory.json")
    assert v.exit_code == 0 and v.stdout.startswith("ok:"), v.stdout + v.stderr
    again = read_job(out / "job.mcap")
    np.testing.assert_array_equal(again.canvas.pose, job.canvas.pose)        # the wall where it was
    from saypaint.job.mcapio import read_job_file
    previews = [read_job_file(p, messages=False, topics=("/saypaint/preview",)).topics["/saypaint/preview"]
                for p in (compiled["girl"], out / "job.mcap")]
    assert previews[0][0][1]["data"] == previews[1][0][1]["data"]              # the same strokes, the same preview
    last = int(np.flatnonzero(job.trajectory.spray)[-1]) + 1
    for place, words in ((f"sample={last}", "nothing is left to paint"), ("sample=99999999", "not in the job")):
        r = cli("resume", compiled["girl"], "--at", place, "-o", tmp_path / "again")
        assert r.exit_code == 2 and words in r.stderr and "Traceback" not in r.stderr
        assert not (tmp_path / "again").exists()


def test_the_resumed_arm_keeps_the_jobs_own_joints_and_solves_only_the_approach(compiled):
    from saypaint.backends.arm_resume import resumed_on_the_arm
    from saypaint.robot.ik import machine_arm
    from saypaint.robot.machine import job_machine
    job = read_job(compiled["girl"])
    traj, jt = job.trajectory, job.joint_trajectory
    stop = int(np.flatnonzero(traj.spray[1:] & traj.spray[:-1])[400]) + 1
    rest, info = resumed_on_the_arm(job, stop)
    joints = rest.joint_trajectory
    kept = len(traj.t) - info["restart"]
    np.testing.assert_array_equal(joints.q[-kept:], jt.q[info["restart"]:])
    np.testing.assert_allclose(np.diff(joints.t[-kept:]), np.diff(traj.t[info["restart"]:]), atol=1e-12)
    np.testing.assert_allclose(joints.q[0], jt.q[stop - 1], atol=1e-6)           # leaves the pose it stopped in
    _, ik = machine_arm(job_machine(job))
    inverse = np.linalg.inv(job.canvas.pose)
    for k in range(0, len(joints.t) - kept, 7):                                 # the approach where the nozzle goes
        tip = (inverse @ np.r_[ik.nozzle(joints.q[k])[0], 1.0])[:3]
        assert np.linalg.norm(tip - rest.trajectory.position[k]) < 1e-4


def test_a_reload_rests_above_the_stop_while_a_full_can_goes_in(cli, compiled, tmp_path):
    from saypaint.backends.programs import tool_events
    job = read_job(compiled["girl"])
    traj = job.trajectory
    stop = int(np.flatnonzero(traj.spray[1:] & traj.spray[:-1])[250]) + 1
    plain, _ = resumed(job, stop)
    again, _ = resumed(job, stop, reload=True)
    r = again.trajectory
    extra = r.duration_s - plain.trajectory.duration_s
    assert job.motion.can_change_s <= extra <= job.motion.can_change_s + 2.0
    tool = tool_events(r)
    assert len(tool.full) == 1
    (when,) = tool.full
    k = int(np.searchsorted(r.t, when))
    assert not r.spray[:k].any() and r.paint[k] == traj.paint[stop]
    assert r.position[k, 2] >= traj.position[stop - 1, 2] + job.motion.retract_m - 1e-9     # lifted off, at rest
    np.testing.assert_array_equal(r.position[k - 5:k + 5], np.repeat(r.position[k][None], 10, axis=0))
    out = tmp_path / "reloaded"
    res = cli("resume", compiled["girl"], "--at", f"sample={stop}", "--reload", "-o", out)
    assert res.exit_code == 0, res.stderr
    assert (out / "program.script").read_text().count('popup("Load a full spray can') == 1
    v = cli("verify", out / "job.mcap", out / "program.script")
    assert v.exit_code == 0 and v.stdout.startswith("ok:"), v.stdout + v.stderr


def test_resume_renders_nothing_again_and_needs_no_torch(compiled, tmp_path):
    """The resumed job's strokes and order are the job's: its preview is the job file's own, and
    no step of a resume on the arm imports torch (what a resume waits for is the arm's approach)."""
    import subprocess
    import sys
    code = ("import sys; from saypaint.cli import main; "
            f"main(['resume', {str(compiled['girl'])!r}, '--at', 'sample=4000', '-o', {str(tmp_path / 'r')!r}], "
            "standalone_mode=False); print('torch' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False"
    assert (tmp_path / "r" / "job.mcap").exists()
