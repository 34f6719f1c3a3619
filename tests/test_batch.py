"""``saypaint batch``: a manifest of jobs, one summary, failures isolated, resumed where it
stopped, the same bytes whichever executor ran it."""
import csv
import json

import pytest

from saypaint.job import jobjson
from saypaint.job.mcapio import read_job_file


@pytest.fixture
def manifest(tmp_path, examples, simple_svg):
    (tmp_path / "in").mkdir()
    girl = tmp_path / "in" / "girl.svg"
    girl.write_bytes((examples / "girl_on_grass.svg").read_bytes())
    simple_svg.rename(tmp_path / "in" / "simple.svg")
    m = tmp_path / "in" / "jobs.txt"
    m.write_text("# input and compile options, one job per line\n"
                 "girl.svg --backend sim\n"
                 "\n"
                 "simple.svg --backend gcode --seed 3   # a comment\n"
                 "simple.svg --backend gcode --set time.nonsense=1\n")
    return m


def _content(path):
    jf = read_job_file(path)
    return jobjson.dumps(jf.job, timings=False), jf.topics, {k: v.data for k, v in jf.files.items()}


def test_a_batch_compiles_every_line_reports_a_failure_and_resumes(cli, manifest, tmp_path):
    out = tmp_path / "out"
    r = cli("batch", manifest, "-o", out, "--no-progress")
    assert r.exit_code == 1, r.stderr
    assert "1 of 3 jobs failed" in r.stderr and "time has no option 'nonsense'" in r.stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [row["status"] for row in rows] == ["ok", "ok", "failed"]
    assert [row["output"] for row in rows] == ["1-girl.mcap", "2-simple.mcap", "3-simple.mcap"]
    assert [row["line"] for row in rows] == ["2", "4", "5"]
    assert int(rows[0]["strokes"]) == 44 and float(rows[0]["duration_s"]) > 100
    assert rows[2]["error"].startswith("time has no option 'nonsense'")
    assert json.loads((out / "summary.json").read_text())[1]["strokes"] == 2
    assert not (out / "3-simple.mcap").exists()
    job = read_job_file(out / "2-simple.mcap").job
    assert job.provenance.seed == 3 and "program.gcode" in read_job_file(out / "2-simple.mcap").files
    first = (out / "1-girl.mcap").read_bytes()

    (out / "2-simple.mcap").write_bytes((out / "2-simple.mcap").read_bytes()[:-100])    # cut short
    r = cli("batch", manifest, "-o", out, "--no-progress")
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [row["status"] for row in rows] == ["kept", "ok", "failed"]
    assert (out / "1-girl.mcap").read_bytes() == first
    read_job_file(out / "2-simple.mcap")                                     # whole again

    manifest.write_text(manifest.read_text().replace("--seed 3", "--seed 4"))
    r = cli("batch", manifest, "-o", out, "--no-progress")
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [row["status"] for row in rows] == ["kept", "ok", "failed"]      # a changed line is compiled again
    assert read_job_file(out / "2-simple.mcap").job.provenance.seed == 4


@pytest.mark.parametrize("line, problem", [
    ("missing.svg", "input file not found"),
    ("simple.svg -o x.mcap", "-o has no place in a manifest"),
    ("simple.svg --colour red", "no such option: --colour"),
    ('simple.svg --set "time.x=1', "No closing quotation"),
])
def test_a_broken_manifest_line_stops_the_batch_before_any_job(cli, manifest, tmp_path, line, problem):
    manifest.write_text(f"simple.svg\n{line}\n")
    r = cli("batch", manifest, "-o", tmp_path / "out")
    assert r.exit_code == 2
    assert problem in r.stderr and "jobs.txt line 2" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_serial_local_workers_and_ray_give_the_same_bytes(cli, manifest, tmp_path):
    manifest.write_text("girl.svg --backend gcode --seed 5\nsimple.svg --backend sim\n")
    outputs = {}
    for executor in ("serial", "local", "ray"):
        out = tmp_path / executor
        r = cli("batch", manifest, "-o", out, "--executor", executor, "--workers", "2", "-q")
        assert r.exit_code == 0, r.stderr
        outputs[executor] = [_content(out / name) for name in ("1-girl.mcap", "2-simple.mcap")]
    assert outputs["serial"] == outputs["local"] == outputs["ray"]
