"""Names from the input never become statements: can names from a palette file and joint names
from a URDF reach every program only through its format's escaping function."""
import csv
import dataclasses
import io
import json

import numpy as np
import pytest
from conftest import default_motion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pygcode import Line

import saypaint
from saypaint.backends.arm import arm_programs
from saypaint.backends.gcode import GcodeConfig, gcode_program
from saypaint.backends.urscript_grammar import parse
from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke

PLAIN = Palette(paints=(Paint("red", (0.9, 0.1, 0.1)), Paint("blue", (0.1, 0.2, 0.9)),
                        Paint("green", (0.1, 0.7, 0.2))))


@pytest.fixture(scope="module")
def solved():
    """Three strokes in three cans, timed and solved onto the UR5 once."""
    lines = [np.array([[0.05, y], [0.35, y]]) for y in (0.08, 0.15, 0.22)]
    strokes = tuple(Stroke(points=p, widths=np.full(2, 0.02), kind="polyline", color=PLAIN.paints[k].rgb, paint=k)
                    for k, p in enumerate(lines))
    job = Job(canvas=Canvas(width_m=0.4, height_m=0.3, raster_width=80, raster_height=60), strokes=strokes,
              palette=PLAIN, motion=default_motion())
    return saypaint.run_pass("arm", saypaint.run_pass("time", saypaint.run_pass("order", job)))


def renamed(job: Job, names: list[str]) -> Job:
    return job.replace(palette=Palette(paints=tuple(Paint(n, p.rgb) for n, p in zip(names, PLAIN.paints))),
                       strokes=job.strokes)


def script_shape(data: bytes) -> list[tuple]:
    """Each statement's kind and arguments, popup text left out (it carries the name)."""
    return [(s.kind, s.args if s.kind != "popup" else ()) for s in parse(data.decode())]


def gcode_shape(data: bytes) -> list[list[str]]:
    """Every line parsed by pygcode: its words, comments left out."""
    out = []
    for text in data.decode().splitlines():
        line = Line(text)
        out.append([str(w) for w in line.block.words])
        assert line.block.modal_params == []                  # every word belongs to a code: nothing stray
    return out


names = st.text(min_size=1, max_size=80).filter(lambda s: s.strip())


@settings(max_examples=500, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow,
                                                                                     HealthCheck.function_scoped_fixture])
@given(a=names, b=names, c=names)
def test_no_can_name_adds_a_statement_to_any_program(solved, a, b, c):
    if len({a, b, c}) < 3:
        return
    plain = arm_programs(solved)
    hostile = arm_programs(renamed(solved, [a, b, c]))
    assert script_shape(hostile["program.script"]) == script_shape(plain["program.script"])
    for popup in (s for s in parse(hostile["program.script"].decode()) if s.kind == "popup"):
        assert len(popup.args[0]) <= 80 and popup.args[0].startswith("Load spray can ")
    assert hostile["joint_trajectory.json"] == plain["joint_trajectory.json"]
    assert hostile["joint_trajectory.csv"] == plain["joint_trajectory.csv"]
    g_plain = gcode_program(solved, GcodeConfig())[0]
    g_hostile = gcode_program(renamed(solved, [a, b, c]), GcodeConfig())[0]
    assert gcode_shape(g_hostile) == gcode_shape(g_plain)
    assert len(g_hostile.splitlines()) == len(g_plain.splitlines())
    for line in g_hostile.decode().splitlines():
        assert not set("!~?*%;") & set(line)          # GRBL real-time commands, checksums, other comments


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(joint=st.text(min_size=1, max_size=40))
def test_no_joint_name_breaks_the_csv_or_json_programs(solved, joint):
    jt = solved.joint_trajectory
    names = (joint,) + tuple(f"{joint}{i}" for i in range(1, len(jt.joint_names)))
    files = arm_programs(solved.replace(joint_trajectory=dataclasses.replace(jt, joint_names=names)))
    rows = list(csv.reader(io.StringIO(files["joint_trajectory.csv"].decode())))
    assert len({len(r) for r in rows}) == 1 and len(rows[0]) == 3 + 3 * len(names)   # t, q, qd, qdd, spray, paint
    assert all(h == "t" or h in ("spray", "paint") or h.split("_")[0] in ("q", "qd", "qdd") for h in rows[0])
    assert json.loads(files["joint_trajectory.json"])["joint_names"] == list(names)


def test_the_valve_codes_must_be_one_line_of_gcode_words():
    with pytest.raises(SaypaintError, match="not one line of G-code words"):
        GcodeConfig(spray_on="M3 S1000\nG0 X900")
    with pytest.raises(SaypaintError, match="spray_off"):
        GcodeConfig(spray_off="M5 (x)")
    assert GcodeConfig(spray_on="M106 P1 S255").spray_on == "M106 P1 S255"
