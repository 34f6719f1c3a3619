"""verify trusts only the robot: every tampered program or job is rejected, everything export
writes passes."""
import json
import re

import numpy as np
import pytest
from conftest import EXAMPLES

import saypaint
from saypaint.job import jobjson
from saypaint.job.mcapio import Attachment, read_job_file, write_job


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The SVG example compiled with its default back ends, its job file and the arm's programs."""
    from click.testing import CliRunner

    from saypaint.cli import main
    folder = tmp_path_factory.mktemp("exported")
    job = folder / "job.mcap"
    runner = CliRunner()
    assert runner.invoke(main, ["compile", str(EXAMPLES / "girl_on_grass.svg"), "-o", str(job), "-q"]).exit_code == 0
    for backend in ("arm", "gcode", "cable"):
        assert runner.invoke(main, ["export", str(job), "--backend", backend, "-o", str(folder)]).exit_code == 0
    return folder


def _verify(cli, folder, *programs, job="job.mcap"):
    return cli("verify", folder / job, *[folder / p for p in programs])


def test_every_program_export_writes_passes(cli, exported):
    r = _verify(cli, exported, "joint_trajectory.json", "joint_trajectory.csv", "program.script")
    assert r.exit_code == 0 and r.stdout.startswith("ok:"), r.stdout + r.stderr


def _tampered(folder, name, edit, out_name=None):
    text = (folder / name).read_text()
    new = edit(text)
    assert new != text
    target = folder / (out_name or f"tampered_{name}")
    target.write_text(new)
    return target.name


def _script_edit(pattern, repl, count=0):
    return lambda text: re.sub(pattern, repl, text, count=count, flags=re.M)


SCRIPT_TAMPERING = {
    "servoj 8 times faster": (_script_edit(r"t=0\.008000", "t=0.001000"),
                              "servoj t=0.001 at pose 0, where the control period is 0.008000 s"),
    "every sleep set to 0": (_script_edit(r"sleep\([0-9.]+\)", "sleep(0.000000)"),
                             "waits 0.000000 s before pose"),
    "the valve held open": (_script_edit(r"^  set_digital_out\(0, False\)\n", ""),
                            "the valve does not follow the job's spray plan"),
    "a movej to 7 rad": (_script_edit(r"movej\(\[[-0-9.]+", "movej([7.000000", count=1),
                         "movej goes to [7.0, "),
    "an inserted speedj": (_script_edit(r"^(  servoj.*)$", r"\1\n  speedj([1, 1, 1, 1, 1, 1], 4.0, 0.1)", count=1),
                           "is not a statement saypaint writes: '  speedj("),
    "an inserted movel": (_script_edit(r"^(  servoj.*)$", r"\1\n  movel(p[0.5, 0, 0.3, 0, 0, 0])", count=1),
                          "is not a statement saypaint writes: '  movel("),
    "a second program": (lambda text: text + "def evil():\n  set_digital_out(0, True)\nend\nevil()\n",
                         "the program does not end with 'end' and 'saypaint_job()'"),
    "cut to 10 poses": (lambda text: "\n".join([line for line in text.splitlines() if "servoj" in line][:10]).join(
        ["\n".join(text.splitlines()[:4]) + "\n", "\n  set_digital_out(0, False)\nend\nsaypaint_job()\n"]),
        "10 poses where the job has"),
    "a popup breaking out of its string": (_script_edit(
        r'popup\("Load spray can (\d+): [^"]*"',
        r'popup("x", title="a")\n  movej([7, 7, 7, 7, 7, 7], a=40, v=30)\n  popup("y"'),
        "is not a statement saypaint writes: '  popup(\"x\", title=\"a\")'"),
    "a progress report that lies": (_script_edit(r"^  write_output_integer_register\(24, 0\)$",
                                                 "  write_output_integer_register(24, 999999)", count=1),
                                    "reports sample 999999 before pose 0, which is the job's sample 0"),
    "progress on another register": (_script_edit(r"register\(24, ", "register(7, ", count=1),
                                     "writes register 7, not the progress register 24"),
    "the guard against a second run taken out": (_script_edit(r"^    halt\n", "", count=1),
                                                  "does not halt when run again after it ran to its end"),
    "a pose without its report": (_script_edit(r"^  write_output_integer_register\(24, 0\)\n", "", count=1),
                                  "does not report its progress before pose 0"),
}
"""How each script is tampered with, and the reason verify must give for refusing it."""


@pytest.mark.parametrize("how", sorted(SCRIPT_TAMPERING))
def test_a_tampered_script_is_rejected_for_its_own_reason(cli, exported, how):
    edit, reason = SCRIPT_TAMPERING[how]
    name = _tampered(exported, "program.script", edit, f"{how.replace(' ', '_')}.script")
    r = _verify(cli, exported, name)
    assert r.exit_code == 1, (how, r.stdout, r.stderr)
    assert f"violation: {name}" in r.stdout and reason in r.stdout, r.stdout
    assert "Traceback" not in r.stdout + r.stderr


def _json_edit(edit):
    def run(text):
        doc = json.loads(text)
        edit(doc)
        return json.dumps(doc)
    return run


def _nan(doc):
    doc["points"][5]["positions"][2] = float("nan")


JSON_TAMPERING = {
    "a NaN joint position": (_json_edit(_nan), "holds positions or times that are not finite numbers"),
    "cut to 10 points": (_json_edit(lambda d: d.update(points=d["points"][:10])), "10 poses where the job has"),
}


@pytest.mark.parametrize("how", sorted(JSON_TAMPERING))
def test_a_tampered_json_program_is_rejected_for_its_own_reason(cli, exported, how):
    edit, reason = JSON_TAMPERING[how]
    name = _tampered(exported, "joint_trajectory.json", edit, f"{how.replace(' ', '_')}.json")
    r = _verify(cli, exported, name)
    assert r.exit_code == 1 and f"violation: {name}: {reason}" in r.stdout, (how, r.stdout, r.stderr)


def test_a_csv_program_cut_short_is_rejected(cli, exported):
    name = _tampered(exported, "joint_trajectory.csv", lambda t: "\n".join(t.splitlines()[:11]) + "\n")
    r = _verify(cli, exported, name)
    assert r.exit_code == 1 and "does not cover the whole job" in r.stdout


def _rewrite_job(folder, out_name, edit):
    """The job file rewritten as anyone can: edit its job document and write it back, CRCs and all."""
    jf = read_job_file(folder / "job.mcap", messages=False)
    doc = jobjson.job_to_dict(jf.job)
    edit(doc)
    job = jobjson.job_from_dict(doc)
    write_job(job, folder / out_name, [Attachment(a.name, a.media_type, a.data) for a in jf.files.values()])
    return out_name


def _rewrite_document(folder, out_name, edit, monkeypatch):
    """The job file with its JSON document edited as text is, even into one no job can be: written
    with valid CRCs, so only the reader's own checks stand between it and the checker."""
    jf = read_job_file(folder / "job.mcap", messages=False)
    plain = jobjson.job_to_dict

    def edited(job, *args, **kwargs):
        doc = plain(job, *args, **kwargs)
        edit(doc)
        return doc
    with monkeypatch.context() as m:
        m.setattr(jobjson, "job_to_dict", edited)
        write_job(jf.job, folder / out_name, [Attachment(a.name, a.media_type, a.data) for a in jf.files.values()])
    return out_name


def test_a_job_with_widened_limits_in_its_urdf_is_rejected(cli, exported):
    def widen(doc):
        jt = doc["joint_trajectory"]
        jt["urdf"] = re.sub(r'lower="[^"]+"', 'lower="-100"', re.sub(r'upper="[^"]+"', 'upper="100"', jt["urdf"]))
        jt["urdf"] = re.sub(r'velocity="[^"]+"', 'velocity="1000"', jt["urdf"])
        jt["q"] = [[q + (9.0 if j == 0 else 0.0) for j, q in enumerate(row)] for row in jt["q"]]
    name = _rewrite_job(exported, "widened.mcap", widen)
    r = cli("verify", exported / name)
    assert r.exit_code == 1
    assert "embedded URDF differs" in r.stdout and "outside its limits" in r.stdout


def test_a_job_with_a_recorded_acceleration_limit_widened_is_judged_by_the_checker_s_own(cli, exported):
    def loosen(doc):
        doc["machine"]["acceleration_limit"] = 1e9
        jt = doc["joint_trajectory"]
        jt["q"] = [[q + (0.3 * np.sin(40 * i / 125) if j == 0 else 0.0) for j, q in enumerate(row)]
                   for i, row in enumerate(jt["q"])]
    name = _rewrite_job(exported, "loose.mcap", loosen)
    r = cli("verify", exported / name)
    assert r.exit_code == 1 and "accelerates beyond 15.0" in r.stdout


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["joint_trajectory"].update(joint_names=["nope"] + d["joint_trajectory"]["joint_names"][1:]),
     "are not joints of robot ur5"),
    (lambda d: d["machine"].update(spray_output="abc"), "invalid job: machine.spray_output"),
])
def test_a_broken_job_is_one_line_not_a_traceback(cli, exported, edit, words, monkeypatch):
    name = _rewrite_document(exported, "broken.mcap", edit, monkeypatch)
    r = cli("verify", exported / name, exported / "program.script")
    assert r.exit_code in (1, 2) and words in r.stdout + r.stderr, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr


def test_a_json_program_without_points_is_one_line(cli, exported):
    (exported / "empty.json").write_text('{"joint_names": [], "points": []}')
    r = _verify(cli, exported, "empty.json")
    assert r.exit_code == 2 and "has no points" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_robot_saypaint_does_not_ship_needs_its_urdf(cli, exported, tmp_path):
    def rename(doc):
        doc["joint_trajectory"]["robot"] = "my_arm"
    name = _rewrite_job(exported, "mine.mcap", rename)
    r = cli("verify", exported / name)
    assert r.exit_code == 2 and "--robot" in r.stderr
    from saypaint.robot.robots import load_robot
    urdf = tmp_path / "ur5.urdf"
    urdf.write_text(load_robot("ur5").urdf_text)
    r = cli("verify", exported / name, "--robot", urdf)
    assert r.exit_code == 0, r.stdout + r.stderr
    assert saypaint.read_job(exported / name).joint_trajectory.robot == "my_arm"
