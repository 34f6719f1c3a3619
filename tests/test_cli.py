import json
import os

import numpy as np

from saypaint.job import jobjson
from saypaint.job.mcapio import read_job
from saypaint.job.summary import SUMMARY_KEYS


def test_compile_inspect_render(cli, tmp_path, examples):
    job_path, png = tmp_path / "job.mcap", tmp_path / "p.png"
    r = cli("compile", examples / "girl_on_grass.svg", "-o", job_path, "--set", "svg.width_m=0.8", "--check",
            "--backend", "none")
    assert r.exit_code == 0, r.stderr
    assert "[1/" in r.stderr and "wrote" in r.stderr
    r = cli("inspect", job_path, "--json")
    assert r.exit_code == 0, r.stderr
    summary = json.loads(r.stdout)
    assert set(SUMMARY_KEYS) <= set(summary)
    assert summary["canvas"]["width_m"] == 0.8 and summary["strokes"] == len(read_job(job_path).strokes) > 20
    assert summary["passes"][0]["name"] == "svg" and summary["paint_length_m"] > 1.0
    assert "strokes" in cli("inspect", job_path).stdout
    r = cli("render", job_path, "-o", png, "--scale", "0.5")
    assert r.exit_code == 0, r.stderr
    from PIL import Image
    img = Image.open(png)
    assert img.size == (128, 96)


def test_stop_after_and_prompt(cli, tmp_path, examples):
    out = tmp_path / "p.mcap"
    r = cli("compile", examples / "prompt.txt", "-o", out, "--stop-after", "prompt", "-q")
    assert r.exit_code == 0, r.stderr
    assert read_job(out).prompt == "A small girl on the grass play"


def _one_line_error(r, *words):
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr)
    # Progress lines ("[1/3] svg …") may precede it; the error itself is exactly one line.
    lines = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("[")]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error: ") and "Traceback" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert " — " in lines[0] or "see '" in lines[0], "the message names no fix"


def _bad_inputs(tmp_path, examples):
    corrupt_png = tmp_path / "broken.png"
    corrupt_png.write_bytes((examples / "astronaut.png").read_bytes()[:400])
    no_paths = tmp_path / "empty.svg"
    no_paths.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"></svg>')
    empty_prompt = tmp_path / "empty.txt"
    empty_prompt.write_text("   \n")
    latin1 = tmp_path / "latin1.txt"
    latin1.write_bytes("café".encode("latin-1"))
    notes = tmp_path / "notes.docx"
    notes.write_text("x")
    good_job = tmp_path / "good.mcap"
    from click.testing import CliRunner

    from saypaint.cli import main  # noqa: F401  (ensure registry import works)
    from saypaint.cli import main as entry
    CliRunner().invoke(entry, ["compile", str(examples / "girl_on_grass.svg"), "-o", str(good_job), "-q",
                               "--backend", "none"])
    truncated = tmp_path / "trunc.mcap"
    truncated.write_bytes(good_job.read_bytes()[:-100])
    flipped = tmp_path / "flip.mcap"
    data = bytearray(good_job.read_bytes())
    data[len(data) // 2] ^= 0xFF
    flipped.write_bytes(bytes(data))
    binary_script = tmp_path / "arm.script"
    binary_script.write_bytes(bytes(range(128, 256)))
    cables_json = tmp_path / "cables.json"                      # another back end's program
    cables_json.write_text('{"cables": []}')
    svg = str(examples / "girl_on_grass.svg")
    return [
        (["compile", tmp_path / "missing.svg"], ["not found"]),
        (["compile", notes], ["unsupported input type '.docx'"]),
        (["compile", corrupt_png], ["not a readable image"]),
        (["compile", no_paths], ["no drawable paths"]),
        (["compile", empty_prompt], ["is empty"]),
        (["compile", latin1], ["not UTF-8"]),
        (["compile", svg, "--set", "svg.nope=1"], ["no option 'nope'"]),
        (["compile", svg, "--set", "svg.width_m=wide"], ["width_m", "must be a number"]),
        (["compile", svg, "--set", "svg.width_m=-1"], ["width_m"]),
        (["compile", svg, "--set", "width_m=1"], ["does not name a step"]),
        (["compile", svg, "--stop-after", "nope"], ["not a step"]),
        (["compile", svg, "--set", "order.travel_model=fast"], ["travel_model", "time, distance"]),
        (["compile", svg, "--set", "motion.max_velocity=1,1"], ["motion option 'max_velocity'"]),
        (["run", "nope", good_job], ["unknown step 'nope'"]),
        (["run", "svg", good_job], ["front end"]),
        (["inspect", truncated], ["truncated or corrupt"]),
        (["inspect", flipped], ["truncated or corrupt"]),
        (["render", truncated], ["truncated or corrupt"]),
        (["compile", svg, "--device", "tpu"], ["tpu"]),
        (["compile", svg, "-o", tmp_path / "out" / "job.json"], ["does not end in .mcap", "job.mcap"]),
        (["render", good_job, "-o", tmp_path / "out" / "preview.jpg"], ["does not end in .png", "preview.png"]),
        (["verify", good_job, good_job], ["unsupported program type .mcap"]),
        (["verify", good_job, binary_script], ["cannot read program arm.script", "saypaint export"]),
        (["verify", good_job, cables_json], ["as an arm's joint trajectory (no 'points' field)", "program.script"]),
    ]


def test_every_bad_input_is_one_line_exit_2_and_leaves_no_file(cli, tmp_path, examples):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for args, words in _bad_inputs(tmp_path, examples):
        out = out_dir / ("result.png" if args[0] == "render" else "result.mcap")
        full = [*args] if args[0] in ("inspect", "verify") or "-o" in args else [*args, "-o", out]
        r = cli(*full)
        _one_line_error(r, *words)
        assert list(out_dir.iterdir()) == [], f"{args} left {list(out_dir.iterdir())}"


def test_a_late_steps_bad_option_stops_compile_before_the_first_step(cli, tmp_path, examples):
    svg = examples / "girl_on_grass.svg"
    for args, words in ((["--set", "sim.nope=1"], ["sim has no option 'nope'"]),
                        (["--set", "order.beam_width=wide"],
                         ["order option 'beam_width'", "--set order.beam_width=<int>"]),
                        (["--set", "machine.velocity_scale=2"],
                         ["machine: option 'velocity_scale'", "--set machine.velocity_scale="]),
                        (["--set", "motion.min_standoff_m=0.5"], ["motion: max_standoff_m must exceed min_standoff_m"]),
                        (["--palette", "nosuch"], ["palette: unknown palette 'nosuch'"]),
                        (["--set", "palette.cans=3"], ["has 24 cans, more than cans=3", "--set palette.mode=select"])):
        r = cli("compile", svg, "-o", tmp_path / "job.mcap", *args)
        _one_line_error(r, *words)
        assert "[1/" not in r.stderr, f"{args}: a step ran before the option was checked"


def test_unwritable_output(cli, tmp_path, examples):
    svg = examples / "girl_on_grass.svg"
    _one_line_error(cli("compile", svg, "-o", tmp_path / "no" / "such" / "dir.mcap"), "does not exist")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):  # root ignores permission bits; use a path under a file instead
            target = tmp_path / "file"
            target.write_text("x")
            _one_line_error(cli("compile", svg, "-o", target / "job.mcap"), "does not exist")
        else:
            _one_line_error(cli("compile", svg, "-o", locked / "job.mcap"), "not writable")
    finally:
        locked.chmod(0o700)
    _one_line_error(cli("compile", svg, "-o", tmp_path), "is a folder")


def test_debug_shows_the_traceback(cli, tmp_path):
    r = cli("compile", tmp_path / "missing.svg", "-o", tmp_path / "x.mcap", "--debug")
    assert r.exit_code != 0 and r.exception is not None
    assert type(r.exception).__name__ == "SaypaintError"


def test_click_usage_errors_are_one_line(cli, tmp_path, examples):
    _one_line_error(cli("compile", examples / "girl_on_grass.svg"), "-o")
    _one_line_error(cli("frobnicate"), "frobnicate")


def test_run_resumes_from_a_job_file(cli, tmp_path, examples):
    """A job stopped after ``order`` and resumed by ``run time`` is the job compile times itself."""
    import saypaint
    src, out, whole = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "whole.mcap"
    assert cli("compile", examples / "girl_on_grass.svg", "-o", src, "-q", "--stop-after", "order").exit_code == 0
    assert read_job(src).trajectory is None
    r = cli("run", "time", src, "-o", out, "--set", "rate_hz=100")
    assert r.exit_code == 0, r.stderr
    resumed = read_job(out)
    assert resumed.trajectory is not None and resumed.trajectory.rate_hz == 100
    assert [p.name for p in resumed.provenance.passes][-2:] == ["order", "time"]
    in_python = saypaint.run_pass("time", read_job(src), rate_hz=100)
    assert np.array_equal(resumed.trajectory.position, in_python.trajectory.position)
    assert cli("compile", examples / "girl_on_grass.svg", "-o", whole, "-q", "--stop-after", "time",
               "--set", "time.rate_hz=100").exit_code == 0
    assert jobjson.dumps(read_job(whole), timings=False) == jobjson.dumps(resumed, timings=False)
