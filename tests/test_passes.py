import dataclasses
import json
import subprocess
import sys
from dataclasses import dataclass
from typing import Literal, Optional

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
    maybe: Optional[int] = option(None, "optional")


@pytest.fixture
def demo_pass(monkeypatch):
    """A temporary pass that scales stroke widths; it needs strokes and is removed afterwards."""
    passes.registry()  # import the built-in steps first, so they register in the real registry
    registry = dict(passes._REGISTRY)
    monkeypatch.setattr(passes, "_REGISTRY", registry)

    @passes.register_pass("demo_scale", DemoConfig, requires=("strokes",), provides=("strokes",))
    def demo_scale(job, cfg, ctx):
        """Scale every stroke's width."""
        ctx.log(f"scaling by {cfg.factor}")
        return job.replace(strokes=tuple(dataclasses.replace(s, widths=s.widths * cfg.factor) for s in job.strokes))
    return "demo_scale"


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
    with pytest.raises(SaypaintError, match="needs strokes.*run 'draw' or 'svg' or 'vectorize' first"):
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


def test_readme_documents_every_step_and_option():
    from conftest import ROOT
    readme = (ROOT / "README.md").read_text()
    for name, spec in saypaint.registry().items():
        assert f"`{name}`" in readme, f"README does not document step {name}"
        for f in dataclasses.fields(spec.config):
            assert f"`{f.name}`" in readme, f"README does not document option {name}.{f.name}"


def test_device_resolution():
    assert passes.resolve_device("cpu") == "cpu"
    assert passes.resolve_device("auto") in ("cpu", "cuda")
    with pytest.raises(SaypaintError, match="device"):
        passes.resolve_device("tpu")


def test_a_retired_option_in_an_older_job_file_is_left_out():
    """A job timed by an older saypaint records an option the time pass no longer has: its figures
    still come from the options it does have."""
    import dataclasses as dc

    from saypaint.compiler.time_pass import TimeConfig
    from saypaint.ir import Canvas, Job, PassRecord, Provenance
    from saypaint.passes import config_from_provenance
    old = PassRecord("time", {"retract_m": 0.02, "lead_share": 0.5, "max_velocity": [1.0, 1.0, 0.5]})
    job = Job(canvas=Canvas(width_m=1, height_m=1), provenance=dc.replace(Provenance(), passes=(old,)))
    cfg = config_from_provenance(job, "time", TimeConfig)
    assert cfg.retract_m == 0.02 and cfg.max_velocity == (1.0, 1.0, 0.5)


def test_passes_run_with_torchs_deterministic_kernels_on_the_cpu_only(monkeypatch):
    import torch

    from saypaint.reproducible import deterministic
    passes.registry()
    registry = dict(passes._REGISTRY)
    monkeypatch.setattr(passes, "_REGISTRY", registry)
    seen = []

    @passes.register_pass("demo_probe", DemoConfig)
    def demo_probe(job, cfg, ctx):
        """Record whether torch's deterministic kernels are on."""
        seen.append(torch.are_deterministic_algorithms_enabled())
        return job

    job = saypaint.ir.Job(canvas=saypaint.ir.Canvas(width_m=1.0, height_m=1.0))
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
             "from saypaint.reproducible import deterministic\n"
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
             "passes.registry()\n"
             "print('cvxpy' in sys.modules)\n"
             "from saypaint.compiler import palette_math\n"
             "print(bool(palette_math._installed(('OSQP', 'HIGHS'))), 'cvxpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True"]
