"""Each G-code dialect parsed back with pygcode and replayed: units, feeds within the machine
profile, dwells in the dialect's unit, the planner's line rate, the path within tolerance of the
trajectory at the program's own times, and the valve and can events where the job has them."""
import numpy as np
import pytest
from conftest import EXAMPLES
from pygcode import Line
from test_backends import GOLDEN, PALETTE, tiny_job

import saypaint
from saypaint.backends.gcode import GcodeConfig, writer
from saypaint.backends.gcode_dialects import DIALECTS
from saypaint.backends.programs import paint_loads, valve_commands
from saypaint.errors import SaypaintError
from saypaint.passes import get_step, run_step
from saypaint.robot.controllers import CONTROLLERS
from saypaint.robot.machine import MachineConfig

DIALECT_NAMES = ("generic", "grbl", "marlin")


def on_machine(job, dialect: str, **limits):
    """The job as painted by a G-code machine of ``dialect`` (its limits as given, else its profile's)."""
    return job.replace(machine=MachineConfig(controller=dialect, **limits).machine())


def timed_for(job, dialect: str):
    """The job on the dialect's machine, its motion model from the machine's limits, as compile gives it."""
    job = saypaint.run_pass("motion", on_machine(job, dialect))
    return saypaint.run_pass("time", saypaint.run_pass("order", job))


@pytest.fixture(scope="module")
def girl():
    """A real drawing's job before timing: 44 strokes, 24 cans."""
    from saypaint.passes import load_input
    job = load_input(EXAMPLES / "girl_on_grass.svg")
    return saypaint.run_pass("palette", job)


def gcode(job, **options) -> str:
    return run_step(get_step("gcode"), job, options).files["program.gcode"].decode()


def replay(text: str, dialect: str):
    """Walk the program as a controller would: every line parsed by pygcode, the clock advanced by
    each move's length over its feed and each dwell. Returns the moves (start time, end time, from,
    to, feed) and the codes that are not moves or dwells, with the time they take effect."""
    pos, t, moves, codes = None, 0.0, [], []
    for text_line in text.splitlines():
        words = Line(text_line).block.words
        w = {x.letter: x.value for x in words}
        if not words:
            continue
        if w.get("G") == 0:
            pos = np.array([w["X"], w["Y"], w["Z"]])
        elif w.get("G") == 1:
            new = np.array([w["X"], w["Y"], w["Z"]])
            if "S" in w:
                codes.append((t, f"S{w['S']:g}"))
            dt = np.linalg.norm(new - pos) / w["F"] * 60.0
            moves.append((t, t + dt, pos, new, w["F"]))
            pos, t = new, t + dt
        elif w.get("G") == 4:
            t += w["P"] / 1000.0 if DIALECTS[dialect].dwell_ms else w["P"]
        else:
            codes.append((t, " ".join(f"{x.letter}{x.value:g}" for x in words)))
    return moves, codes


def spray_states(codes, w):
    """(time, open?) per valve command, without the program's closing the valve first and last."""
    got = [(t, c == w.on_code) for t, c in codes if c in (w.on_code, w.off_code)]
    if got and not got[0][1]:
        got = got[1:]
    if len(got) >= 2 and not got[-1][1] and not got[-2][1]:
        got = got[:-1]
    return got


@pytest.mark.parametrize("dialect", DIALECT_NAMES)
def test_every_dialect_replays_the_trajectory_within_its_profile(girl, dialect):
    job = timed_for(girl, dialect)
    cfg = GcodeConfig()
    w = writer(job, cfg)
    text = gcode(job)
    lines = text.splitlines()
    assert lines[1:3] == ["G21", "G90"]                                            # millimetres, absolute
    assert all(len(x) <= DIALECTS[dialect].max_line_chars for x in lines)
    moves, codes = replay(text, dialect)
    tr = job.trajectory
    start = tr.t[0]

    # Feeds: every axis within the profile's limit.
    limit = np.array(CONTROLLERS[dialect].max_feed_mm_min)
    for t0, t1, a, b, f in moves:
        assert np.all(np.abs(b - a) / (t1 - t0) * 60.0 <= limit * 1.001 + 0.1)
        assert 0 < f <= np.linalg.norm(limit)

    # The program takes the trajectory's time; its path stays within the tolerance at its own times.
    ends = np.array([m[1] for m in moves])
    assert ends[-1] + start == pytest.approx(tr.t[-1], abs=0.05)
    tol_mm = cfg.tolerance_mm + 0.002                                                # + 3-decimal rounding
    sample_mm = tr.position * 1000.0
    for t0, t1, a, b, _ in moves:
        inside = (tr.t - start > t0 + 2e-3) & (tr.t - start < t1 - 2e-3)
        if not inside.any():
            continue
        d = b - a
        s = np.clip((sample_mm[inside] - a) @ d / max(d @ d, 1e-18), 0, 1)
        assert np.max(np.linalg.norm(sample_mm[inside] - (a + s[:, None] * d), axis=1)) <= tol_mm

    # The planner's line rate, at the job's speeds.
    starts = np.sort([m[0] for m in moves])
    per_second = np.searchsorted(starts, starts + 1.0 - 1e-9) - np.arange(len(starts))
    assert per_second.max() <= w.machine.planner_lines_s == CONTROLLERS[dialect].planner_lines_s
    moving = np.count_nonzero(np.any(np.diff(tr.position, axis=0) != 0, axis=1))
    assert len(moves) < moving / 3                                                 # far fewer than samples

    # The valve: each command at its time (within a control period and the feeds' rounding).
    got = spray_states(codes, w)
    want = valve_commands(tr)
    assert [on for _, on in got] == [on for _, on in want]
    np.testing.assert_allclose([t for t, _ in got], [t - start for t, _ in want], atol=1.0 / tr.rate_hz + 0.01)
    loads = [t for t, c in codes if c == "M0"]
    np.testing.assert_allclose(loads, [t - start for t, _ in paint_loads(tr)], atol=1.0 / tr.rate_hz + 0.01)


def test_grbl_switches_the_valve_inside_the_moves_and_never_stops_for_it(girl):
    job = timed_for(girl, "grbl")
    lines = gcode(job).splitlines()
    words = [[(w.letter, w.value) for w in Line(x).block.words] for x in lines]
    m_codes = [(i, w) for i, ws in enumerate(words) for w in ws if w[0] == "M"]
    assert m_codes[0] == (m_codes[0][0], ("M", 3)) and lines[m_codes[0][0]] == "M3 S0"    # laser mode, once
    between = [w for i, w in m_codes[1:-2]]
    assert set(between) == {("M", 0)}                          # only the operator's can changes, no M3/M5
    assert [w for _, w in m_codes[-2:]] == [("M", 5), ("M", 2)]
    on_moves = [x for x in lines if x.startswith("G1") and x.endswith(" S1000")]
    assert len(on_moves) == sum(1 for _, on in valve_commands(job.trajectory) if on) - \
        sum(1 for x in lines if x == "S1000")                  # the rest were standing still: S alone


def test_marlin_dwells_are_milliseconds_and_generic_dwells_seconds(girl):
    job = timed_for(girl, "generic")
    fast = {"max_feed_mm_min": (36000, 36000, 24000), "acceleration_mm_s2": (3000, 3000, 3000)}

    def dwells(text):
        return [Line(x).block.words[1].value for x in text.splitlines() if x.startswith("G4")]
    generic = np.array(dwells(gcode(job)))
    marlin = np.array(dwells(gcode(on_machine(job, "marlin", **fast))))
    assert len(marlin) == len(generic) > 6
    assert np.all(marlin == np.round(marlin))                                     # whole milliseconds
    np.testing.assert_allclose(marlin / 1000.0, generic, atol=5e-4)
    lines = gcode(job).splitlines()
    i = [k for k, x in enumerate(lines) if x.startswith("M0")][1]               # the first can change
    around = [Line(x).block.words[1].value for x in lines[i - 2:i + 2] if x.startswith("G4")]
    assert sum(around) == pytest.approx(job.motion.can_change_s, abs=0.02)


def test_a_job_timed_faster_than_the_machine_is_refused_with_the_fix(girl):
    job = timed_for(girl, "generic")                                             # 0.6 m/s: a big gantry
    with pytest.raises(SaypaintError, match="more than the grbl controller's") as err:
        gcode(on_machine(job, "grbl"))
    assert "--set machine.controller=grbl" in err.value.hint
    gcode(on_machine(job, "grbl", max_feed_mm_min=(36000, 36000, 24000), acceleration_mm_s2=(3000, 3000, 3000)))


def test_a_job_for_an_arm_is_written_for_the_generic_controller(girl):
    job = saypaint.run_pass("time", saypaint.run_pass("order", saypaint.run_pass("motion", girl)))
    assert job.machine is None
    assert gcode(job) == gcode(on_machine(job, "generic"))


def test_compile_times_the_job_to_the_machine_profile(cli, examples, tmp_path):
    from saypaint.job.mcapio import read_job
    out = tmp_path / "job.mcap"
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--backend", "gcode", "--set",
            "machine.controller=grbl", "-q")
    assert r.exit_code == 0, r.stderr
    job = read_job(out)
    assert job.motion.max_velocity == pytest.approx((10 / 60, 10 / 60, 3 / 60))
    assert job.motion.max_acceleration == pytest.approx((1.0, 1.0, 0.5))
    r = cli("compile", examples / "girl_on_grass.svg", "-o", out, "--backend", "gcode", "--set",
            "machine.controller=grbl", "--set", "motion.max_velocity=0.1,0.1,0.05", "-q")
    assert r.exit_code == 0, r.stderr
    assert read_job(out).motion.max_velocity == pytest.approx((0.1, 0.1, 0.05))


def test_grbl_valve_codes_must_be_s_words(girl):
    job = on_machine(girl, "grbl")
    with pytest.raises(SaypaintError, match="S word"):
        writer(job, GcodeConfig(spray_on="M3 S1000"))
    assert writer(job, GcodeConfig(spray_on="S255")).on_code == "S255"


@pytest.mark.parametrize("kind", ["line", "two_cans", "dot_corner"])
@pytest.mark.parametrize("dialect", ["grbl", "marlin"])
def test_dialect_programs_match_the_golden_files(kind, dialect, update_golden):
    job = timed_for(tiny_job(kind), dialect)
    assert job.palette == PALETTE
    data = gcode(job).encode()
    path = GOLDEN / kind / f"program.{dialect}.gcode"
    if update_golden:
        path.write_bytes(data)
    assert data == path.read_bytes(), f"{path.name} differs from the golden file (pytest --update-golden rewrites it)"
