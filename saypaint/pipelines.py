"""Default pipelines per input kind, and the runner that executes a sequence of steps.

Each list names steps in order; a step that is not registered (not built yet, or an optional
extra not installed) is skipped, so ``compile`` runs every stage that exists. Back ends follow
(``--backend``; by default the arm, then the simulated canvas replaying what the arm will run).
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from saypaint.catalog import BACKEND_ALIASES
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.options import build_config
from saypaint.passes import StepResult, StepSpec, frontend_for, registry, run_step

DEFAULT_PIPELINES: dict[str, tuple[str, ...]] = {
    "svg": ("svg", "machine", "motion", "palette", "stations", "order", "time"),
    "image": ("image", "machine", "motion", "vectorize", "palette", "stations", "order", "time"),
    "prompt": ("prompt", "machine", "motion", "draw", "palette", "stations", "order", "time"),
}


DEFAULT_BACKENDS = ("arm", "sim")


def pipeline_for(path: Path, stop_after: str | None = None, backends: str | None = None,
                 images: bool = False) -> list[StepSpec]:
    """The default steps for ``path``'s kind; ``backends`` ('a,b' or 'none') picks the back ends;
    ``images``: a prompt is answered by retrieving a picture and vectorising it, not by drawing."""
    front = frontend_for(path)
    steps = registry()
    names = [n for n in DEFAULT_PIPELINES[front.name] if n in steps and steps[n].kind != "backend"]
    if images:
        if front.name != "prompt":
            raise SaypaintError("--images only applies to a .txt prompt", "leave it out for pictures and SVGs")
        names = [x for n in names for x in (("retrieve", "vectorize") if n == "draw" else (n,))]
    names += list(backend_names(backends))
    if stop_after is not None:
        if stop_after not in names:
            raise SaypaintError(f"'{stop_after}' is not a step of the {front.name} pipeline",
                                f"choose one of: {', '.join(names)}")
        names = names[:names.index(stop_after) + 1]
    return [steps[n] for n in names]


def backend_names(backends: str | None) -> tuple[str, ...]:
    """The back ends ``backends`` names ('a,b' or 'none'; None: the default ones), each checked."""
    steps = registry()
    chosen = DEFAULT_BACKENDS if backends is None else \
        tuple(BACKEND_ALIASES.get(b.strip(), b.strip()) for b in backends.split(",")
              if b.strip() and b.strip() != "none")
    for b in chosen:
        if b not in steps or steps[b].kind != "backend":
            known = sorted(n for n, s in steps.items() if s.kind == "backend")
            raise SaypaintError(f"unknown back end '{b}'", f"choose from {', '.join(known)} or none")
    return chosen


def split_options(assignments: dict[str, str], steps: list[StepSpec]) -> dict[str, dict[str, str]]:
    """``{"svg.margin": "0.1"}`` → ``{"svg": {"margin": "0.1"}}``, each step checked to be in the pipeline."""
    names = [s.name for s in steps]
    out: dict[str, dict[str, str]] = {n: {} for n in names}
    for key, value in assignments.items():
        step, dot, opt = key.partition(".")
        if not dot or not opt:
            raise SaypaintError(f"--set {key}=… does not name a step",
                                f"write --set STEP.{key}=VALUE with STEP one of {', '.join(names)}")
        if step not in out:
            raise SaypaintError(f"--set {key}: step '{step}' is not in this pipeline",
                                f"steps are: {', '.join(names)}")
        out[step][opt] = value
    return out


def apply_shared_option(key: str, value: str, steps: list[StepSpec], options: dict[str, dict[str, Any]]) -> None:
    """A compile-wide option (``--clip-model`` …) for every step that has it, unless --set chose."""
    for step in steps:
        if key in {f.name for f in dataclasses.fields(step.config)} and key not in options[step.name]:
            options[step.name][key] = value


def apply_palette_option(spec: str, steps: list[StepSpec], options: dict[str, dict[str, Any]]) -> None:
    """``compile --palette X``: every step with a ``palette`` option gets X unless --set chose one.
    'free' leaves the fit's colours free; the palette pass then still needs real cans."""
    for step in steps:
        fields = {f.name for f in dataclasses.fields(step.config)}
        if "palette" not in fields or "palette" in options[step.name]:
            continue
        if spec == "free" and step.name == "palette":
            continue
        options[step.name]["palette"] = spec


def check_options(steps: list[StepSpec], options: dict[str, dict[str, Any]]) -> None:
    """Build every step's config before the first step runs, so a bad option fails at once and
    not after the steps before it (a fit can take minutes)."""
    for spec in steps:
        build_config(spec.config, dict(options.get(spec.name, {})), spec.name, set_prefix=f"{spec.name}.")


def run_pipeline(path: Path | Job, steps: list[StepSpec], options: dict[str, dict[str, Any]], *, seed: int,
                 device: str, check: bool, show_progress: bool,
                 on_step: Callable[[int, int, StepSpec, float | None], None] | None = None
                 ) -> StepResult:
    """Run the front end on ``path`` (or start from a job, ``path`` a Job, with passes only) then
    every step; returns the job with every back end's files and channels."""
    check_options(steps, options)
    subject: Any = path
    files: dict[str, bytes] = {}
    topics: list = []
    for i, spec in enumerate(steps):
        if on_step:
            on_step(i, len(steps), spec, None)
        start = time.perf_counter()
        subject, produced, channels = run_step(spec, subject, options.get(spec.name, {}), seed=seed, device=device,
                                               show_progress=show_progress, check=check)
        files.update(produced)
        topics += channels
        if on_step:
            on_step(i, len(steps), spec, time.perf_counter() - start)
    return StepResult(subject, files, topics)
