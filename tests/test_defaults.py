"""Each option's default is written once: a step's config, an internal settings class, a job facet
and a CLI option that share a name share its default (or the one beside the config has none)."""
import dataclasses
import importlib
import pkgutil

import click

import saypaint
from saypaint.catalog import STEPS, load

DIFFERENT_MEANING = {
    ("palette", "FitSettings"): "the fit's can colours (a tuple), not a palette name",
    ("background", "Canvas"): "the canvas's sRGB colour; the front ends' option is its CSS text (checked below)",
    ("margin_m", "CableConfig"): "the cable robot's frame margin, not a station's",
    ("opacity", "Stroke"): "one stroke's opacity, not an option",
    ("strokes", "Job"): "the job's strokes, not how many to fit",
    ("iterations", "GaussianSettings"): "vectorize's iterations=None resolves to it (checked below)",
}


def is_options(cls: type) -> bool:
    """A class of command or step options (its fields are command-line options)."""
    return cls.__name__.endswith(("Config", "Options"))


def step_configs() -> dict[str, type]:
    return {name: load(entry.config) for name, entry in STEPS.items()}


def all_dataclasses() -> list[type]:
    found = {}
    for pkg in (saypaint, importlib.import_module("saypaint.compiler"), importlib.import_module("saypaint.backends")):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if info.name.startswith("saypaint.cli"):
                continue
            module = importlib.import_module(info.name)
            for obj in vars(module).values():
                if isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == info.name:
                    found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return list(found.values())


def defaults(cls: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}


def test_settings_and_facets_agree_with_the_options_they_mirror():
    configs = step_configs()
    option_defaults: dict[str, set] = {}
    for cfg in configs.values():
        for name, value in defaults(cfg).items():
            if value is not None:
                option_defaults.setdefault(name, set()).add(repr(value))
    others = [c for c in all_dataclasses() if c not in configs.values() and not is_options(c)]
    assert len(others) > 20
    clashes = []
    for cls in others:
        for name, value in defaults(cls).items():
            if name in option_defaults and (name, cls.__name__) not in DIFFERENT_MEANING \
                    and repr(value) not in option_defaults[name] and value is not None:
                clashes.append(f"{cls.__module__}.{cls.__name__}.{name} = {value!r}, options say "
                               f"{sorted(option_defaults[name])}")
    assert not clashes, "\n".join(clashes)


def test_the_gaussian_fit_takes_vectorize_s_steps():
    from saypaint.compiler.fit.config import VectorizeConfig
    from saypaint.compiler.fit.gaussian import GaussianSettings
    assert GaussianSettings().iterations == VectorizeConfig(method="gaussian").fit_iterations()


def test_the_canvas_background_is_the_front_ends_default():
    from saypaint.compiler.frontends.canvas import CanvasOptions, parse_color
    from saypaint.job.ir import Canvas
    assert parse_color(CanvasOptions.background, "background") == defaults(Canvas)["background"]


def test_job_facets_have_no_defaults_for_what_a_step_sets():
    """The motion model, the stations and the trajectory's timing come only from their steps (or a
    migrated older file), never from a default of their own."""
    from saypaint.job.ir import Machine, Motion, Stations, Trajectory
    assert not defaults(Motion) and not defaults(Machine)
    assert set(defaults(Stations)) == set()
    # What is absent from a job without it: the stroke under the nozzle of a hand-made trajectory,
    # the base's offset without stations, the slot selected with a one-can tool, which can of a
    # colour is in use where no can runs out.
    assert set(defaults(Trajectory)) == {"stroke", "base_offset", "slot", "can"}


def test_cli_options_share_the_step_defaults():
    from saypaint.cli import main
    from saypaint.robot.machine import MachineConfig
    verify = main.commands["verify"]
    (limit,) = [p for p in verify.params if isinstance(p, click.Option) and p.name == "acceleration_limit"]
    assert limit.default == MachineConfig().acceleration_limit
    from saypaint.compiling import COMPILE_FLAGS, CompileOptions
    compile_cmd = main.commands["compile"]
    by_name = {p.name: p for p in compile_cmd.params}
    for flag in COMPILE_FLAGS:
        if not (flag.repeat or flag.switch):
            assert by_name[flag.field].default == getattr(CompileOptions(), flag.field), flag.flag


def test_the_controllers_the_job_names_are_the_profiles_saypaint_has():
    from saypaint.job.ir import CONTROLLER_NAMES
    from saypaint.robot.controllers import CONTROLLERS
    from saypaint.robot.machine import MachineConfig
    assert set(CONTROLLER_NAMES) == set(CONTROLLERS)
    assert MachineConfig().machine().axis_velocity == (0.6, 0.6, 0.4)
