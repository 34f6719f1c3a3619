import dataclasses
import json
import subprocess
import sys
from dataclasses import dataclass
from typing import Literal

import pytest

import saypaint
from saypaint import passes
from saypaint.errors import SaypaintError
from saypaint.options import build_config, option, parse_assignments, parse_value


@dataclass(frozen=True)
class DemoConfig:
    factor: float = option(2.0, "scale factor")
    count: int = option(3, "how many")
    mode: Literal["a", "b"] = option("a", "which mode")
    flag: bool = option(False, "a switch")
    pair: tuple[float, float] = option((1.0, 2.0), "two numbers")
    maybe: int | None = option(None, "optional")


def demo_scale(job, cfg, ctx):
    """Scale every stroke's width."""
    ctx.log(f"scaling by {cfg.factor}")
    return job.replace(strokes=tuple(dataclasses.replace(s, widths=s.widths * cfg.factor) for s in job.strokes))


def add_step(monkeypatch, name: str, function: str, **entry) -> str:
    """Register a step of this module in the table for one test."""
    from saypaint import catalog
    steps = dict(catalog.STEPS)
    steps[name] = catalog.StepEntry("pass", f"{__name__}:{function}", f"{__name__}:DemoConfig", **entry)
    monkeypatch.setattr(catalog, "STEPS", steps)
    monkeypatch.setattr(passes, "STEPS", steps)
    return name


@pytest.fixture
def demo_pass(monkeypatch):
    """A temporary pass that scales stroke widths; it needs strokes and is removed afterwards."""
    return add_step(monkeypatch, "demo_scale", "demo_scale", requires=("strokes",), provides=("strokes",))


def test_option_parsing_is_typed():
    cfg = build_config(DemoConfig, {"factor": "0.5", "count": "7", "mode": "b", "flag": "yes",
                                    "pair": "3,4", "maybe": "none"}, "demo")
    assert cfg == DemoConfig(0.5, 7, "b", True, (3.0, 4.0), None)
    assert build_config(DemoConfig, {"factor": 1, "maybe": 5}, "demo").maybe == 5
    for key, value, words in [("factor", "abc", "number"), ("count", "1.5", "integer"), ("mode", "c", "one of a, b"),
                              ("flag", "maybe", "true or false"), ("pair", "1", "2 comma-separated")]:
        with pytest.raises(SaypaintError) as err:
            build_config(DemoConfig, {key: value}, "demo")
        assert key in str(err.value) and words in str(err.value)
    with pytest.raises(SaypaintError, match="no option 'nope'.*factor"):
        build_config(DemoConfig, {"nope": "1"}, "demo")
    with pytest.raises(SaypaintError, match="key=value"):
        parse_assignments(["novalue"])
    assert parse_value(float, " 1e-3 ") == 1e-3


def test_run_pass_records_provenance_and_checks_requirements(demo_pass, simple_svg):
    job = saypaint.load_input(simple_svg)
    out = saypaint.run_pass(demo_pass, job, factor=3.0)
    assert out.strokes[0].widths[0] == pytest.approx(3 * job.strokes[0].widths[0])
    rec = out.provenance.passes[-1]
    assert rec.name == demo_pass and rec.config["factor"] == 3.0 and rec.wall_s >= 0
    assert rec.messages == (("info", "scaling by 3.0"),)
    assert job.strokes[0].widths[0] != out.strokes[0].widths[0]  # the input job is untouched
    empty = job.replace(strokes=())
    with pytest.raises(SaypaintError,
                       match="needs strokes.*run 'draw' or 'svg' or 'testsheet' or 'touchup' or 'vectorize' first"):
        saypaint.run_pass(demo_pass, empty)
    with pytest.raises(SaypaintError, match="unknown step 'nope'"):
        saypaint.run_pass("nope", job)


def test_every_registered_step_is_listed_by_the_cli_with_its_options(cli):
    result = cli("passes", "--json")
    assert result.exit_code == 0, result.stderr
    listed = {row["name"]: row for row in json.loads(result.stdout)}
    reg = saypaint.registry()
    assert set(listed) == set(reg)
    assert {"svg", "image", "prompt", "vectorize", "draw", "retrieve", "palette", "order", "time", "arm", "sim",
            "gcode", "cable"} <= set(reg)
    for name, spec in reg.items():
        fields = [f.name for f in dataclasses.fields(spec.config)]
        assert [o["name"] for o in listed[name]["options"]] == fields
        assert listed[name]["kind"] == spec.kind and listed[name]["doc"], name
        assert all(o["help"] for o in listed[name]["options"]), f"{name} has an undocumented option"
        # Every default, written the way the listing shows it, parses back to itself.
        defaults = {o["name"]: o["default"] for o in listed[name]["options"]}
        rebuilt = build_config(spec.config, {k: v for k, v in defaults.items()}, name)
        assert rebuilt == spec.config()
    text = cli("passes")
    assert text.exit_code == 0 and "svg [frontend]" in text.stdout


def test_device_resolution():
    assert passes.resolve_device("cpu") == "cpu"
    assert passes.resolve_device("auto") in ("cpu", "cuda")
    with pytest.raises(SaypaintError, match="device"):
        passes.resolve_device("tpu")


def test_a_schema_1_job_gets_its_motion_model_from_the_pass_that_flew_it():
    """Schema 1 kept the motion model only in the time (else order) pass's options: reading such a
    file migrates it into the job's motion facet, in SI units, once."""
    import math

    from saypaint.compiler.time.motion import MotionConfig
    from saypaint.job import jobjson
    from saypaint.job.ir import Canvas, Job, PassRecord, Provenance
    records = (PassRecord("order", {"flow_ml_s": 0.9}),
               PassRecord("time", {"flow_ml_s": 0.8, "film_um": 30.0, "max_velocity": [1.0, 1.0, 0.5],
                                   "can_change_s": 20.0, "grid_m": 0.003}))
    job = Job(canvas=Canvas(width_m=1, height_m=1), provenance=Provenance(passes=records))
    doc = json.loads(jobjson.dumps(job))
    doc["schema_version"] = 1
    del doc["motion"]
    motion = jobjson.loads(json.dumps(doc).encode()).motion
    want = MotionConfig(flow_ml_s=0.8, film_um=30.0, max_velocity=(1.0, 1.0, 0.5), can_change_s=20.0,
                        travel_acceleration_share=1.0).motion()                  # as schema 1 flew it
    assert motion == want and motion.flow_m3_s == 0.8e-6 and motion.spray_angle_rad == math.radians(30)
    doc["provenance"]["passes"] = doc["provenance"]["passes"][:1]              # ordered, never timed
    assert jobjson.loads(json.dumps(doc).encode()).motion.flow_m3_s == 0.9e-6
    doc["provenance"]["passes"] = []
    assert jobjson.loads(json.dumps(doc).encode()).motion is None


PROBED: list[bool] = []


def demo_probe(job, cfg, ctx):
    """Record whether torch's deterministic kernels are on."""
    import torch
    PROBED.append(torch.are_deterministic_algorithms_enabled())
    return job


def test_passes_run_with_torchs_deterministic_kernels_on_the_cpu_only(monkeypatch):
    import torch

    from saypaint.run.reproducible import deterministic
    add_step(monkeypatch, "demo_probe", "demo_probe")
    seen = PROBED
    seen.clear()

    job = saypaint.job.ir.Job(canvas=saypaint.job.ir.Canvas(width_m=1.0, height_m=1.0))
    before = torch.are_deterministic_algorithms_enabled()
    saypaint.run_pass("demo_probe", job, device="cpu")
    assert seen == [True] and torch.are_deterministic_algorithms_enabled() == before   # restored
    with deterministic("cuda"):
        assert torch.are_deterministic_algorithms_enabled() == before                  # left alone
    with pytest.raises(RuntimeError):
        with deterministic("cpu"):
            raise RuntimeError("a failing pass")
    assert torch.are_deterministic_algorithms_enabled() == before


def test_deterministic_kernels_switch_on_without_importing_torchs_compiler():
    # torch.use_deterministic_algorithms imports torch._inductor (1.2 s a command); the flag alone is enough.
    probe = ("import sys, torch\n"
             "from saypaint.run.reproducible import deterministic\n"
             "with deterministic('cpu'):\n"
             "    on = torch.are_deterministic_algorithms_enabled()\n"
             "print(on, torch.are_deterministic_algorithms_enabled(), 'torch._inductor' in sys.modules)\n"
             "import torch._inductor.config as inductor\n"      # once something else loads the compiler ...
             "with deterministic('cpu'):\n"
             "    during = inductor.deterministic\n"
             "print(during, inductor.deterministic)\n")            # ... its flag follows too
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False", "False", "True", "False"]


def test_loading_every_pass_leaves_cvxpy_unimported_until_a_palette_is_solved():
    probe = ("import sys\n"
             "from saypaint import passes\n"
             "for step in passes.registry().values():\n"
             "    step.fn, step.config\n"
             "print('cvxpy' in sys.modules)\n"
             "from saypaint.compiler.palette import colours\n"
             "print(bool(colours._installed(('OSQP', 'HIGHS'))), 'cvxpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True"]


def test_the_reference_is_generated_from_the_code():
    from conftest import ROOT

    from saypaint.cli.reference import reference_markdown
    text = reference_markdown()
    assert (ROOT / "docs" / "reference.md").read_text(encoding="utf-8") == text, \
        "docs/reference.md is stale: run python -m saypaint.cli.reference"
    for name, spec in saypaint.registry().items():
        assert f"#### `{name}`" in text
        for f in dataclasses.fields(spec.config):
            assert f"`{name}.{f.name}`" in text


def test_each_steps_listing_line_is_where_its_docstring_starts():
    for name, spec in saypaint.registry().items():
        doc = " ".join((spec.fn.__doc__ or "").split())
        assert spec.doc and doc.startswith(spec.doc), f"{name}: the catalog's summary and the docstring differ"


def test_listing_imports_no_torch_and_a_compile_no_analysis(simple_svg, tmp_path):
    """The catalog is lazy: `passes` and `--help` load no step's heavy code, and a compile (with
    its default back ends) never loads the lower-bound machinery that only `inspect` needs."""
    probe = ("import sys\n"
             "from click.testing import CliRunner\n"
             "from saypaint.cli import main\n"
             "for args in (['passes'], ['--help']):\n"
             "    assert CliRunner().invoke(main, args).exit_code == 0\n"
             "print('torch' in sys.modules)\n"
             "r = CliRunner().invoke(main, ['compile', sys.argv[1], '-o', sys.argv[2], '-q'])\n"
             "assert r.exit_code == 0, r.output\n"
             "print('torch' in sys.modules, sorted(m for m in sys.modules if '.analysis' in m))\n")
    out = subprocess.run([sys.executable, "-c", probe, str(simple_svg), str(tmp_path / "j.mcap")],
                         capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[:2] == ["False", "True []"]


def test_the_machine_step_chooses_the_robot_once_and_a_new_one_drops_what_it_timed(examples):
    """Every later step reads the machine from the job: motion takes its controller's axis limits,
    and choosing another machine drops the trajectory that was timed for the old one."""
    import saypaint
    job = saypaint.load_input(examples / "girl_on_grass.svg")
    job = saypaint.run_pass("machine", job, robot="panda", controller="grbl", spray_output=3)
    assert (job.machine.robot, job.machine.controller, job.machine.spray_output) == ("panda", "grbl", 3)
    timed = saypaint.run_pass("time", saypaint.run_pass("order", saypaint.run_pass("motion", job)))
    assert timed.motion.max_velocity == pytest.approx((10 / 60, 10 / 60, 3 / 60))        # GRBL's feeds
    again = saypaint.run_pass("machine", timed, robot="panda", controller="grbl", spray_output=3)
    assert again.trajectory is not None                                                # the same machine
    other = saypaint.run_pass("machine", timed, robot="ur10")
    assert other.trajectory is None and other.plan is not None
    assert any("the machine changed" in m for level, m in other.provenance.passes[-1].messages if level == "warning")


def test_an_older_job_gets_its_machine_from_the_arm_it_was_solved_for():
    """A job file from before the machine facet names its robot only in the arm step's options:
    read back, that robot becomes its machine, with the axis limits the job was timed to."""
    from saypaint.compiler.time.motion import MotionConfig
    from saypaint.job import jobjson
    from saypaint.job.ir import Canvas, Job, PassRecord, Provenance
    motion = MotionConfig(max_velocity=(0.5, 0.5, 0.3)).motion()
    records = (PassRecord("arm", {"robot": "panda", "nozzle_offset_m": 0.2, "spray_output": 2, "clearance_m": 0.02}),)
    doc = json.loads(jobjson.dumps(Job(canvas=Canvas(width_m=1, height_m=1), motion=motion,
                                       provenance=Provenance(passes=records))))
    del doc["machine"]
    machine = jobjson.loads(json.dumps(doc).encode()).machine
    assert (machine.robot, machine.nozzle_offset_m, machine.spray_output, machine.controller) == ("panda", 0.2, 2, "ur")
    assert machine.axis_velocity == (0.5, 0.5, 0.3)
    doc["provenance"]["passes"] = []
    assert jobjson.loads(json.dumps(doc).encode()).machine is None
