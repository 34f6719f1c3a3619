"""The pass manager: a registry of named steps and the machinery that runs them.

Three kinds of step share one registry so that ``saypaint passes`` lists everything a user can run:
front ends (a file → a new job), passes (job → job) and back ends (job → job plus program files).
Each has a frozen-dataclass config whose fields are its CLI options, and declares the job facets
it requires and provides; the manager checks those, times the step and records it in provenance.
"""
from __future__ import annotations

import dataclasses
import hashlib
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from saypaint.catalog import BACKEND_ALIASES, STEPS, StepEntry, load
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, PassRecord
from saypaint.options import build_config, config_to_dict
from saypaint.run.reproducible import deterministic

STEP_KINDS = ("frontend", "pass", "backend")


@dataclass
class PassContext:
    """What a running step may use besides its job and config: device, seed, logging, progress."""

    name: str
    seed: int = 0
    device: str = "cpu"
    show_progress: bool = False
    messages: list[tuple[str, str]] = field(default_factory=list)

    def log(self, text: str, level: str = "info") -> None:
        self.messages.append((level, text))

    def step_seed(self, salt: str = "") -> int:
        """A 63-bit seed derived from the job's seed and this step's name (stable across processes)."""
        digest = hashlib.sha256(f"{self.seed}:{self.name}:{salt}".encode()).digest()
        return int.from_bytes(digest[:8], "little") >> 1

    def rng(self, salt: str = "") -> np.random.Generator:
        return np.random.default_rng(self.step_seed(salt))

    def progress(self, iterable: Iterable, total: int | None = None, desc: str | None = None):
        from saypaint.run.progress import progress_bar
        return progress_bar(iterable, total=total, desc=desc or self.name, enabled=self.show_progress)


@dataclass(frozen=True)
class StepSpec:
    """A registered step; its function and config class are imported on first use."""

    name: str
    entry: StepEntry

    @property
    def kind(self) -> str:
        return self.entry.kind

    @property
    def requires(self) -> tuple[str, ...]:
        return self.entry.requires

    @property
    def provides(self) -> tuple[str, ...]:
        return self.entry.provides

    @property
    def suffixes(self) -> tuple[str, ...]:
        return self.entry.suffixes

    @property
    def fn(self) -> Callable[..., Any]:
        return load(self.entry.function)

    @property
    def config(self) -> type:
        cls = load(self.entry.config)
        if not dataclasses.is_dataclass(cls) or not cls.__dataclass_params__.frozen:
            raise TypeError(f"{self.name}: config must be a frozen dataclass")
        return cls

    @property
    def doc(self) -> str:
        return self.entry.summary


def registry() -> dict[str, StepSpec]:
    """Every step by name (nothing is imported until a step's function or config is used)."""
    return {name: StepSpec(name, entry) for name, entry in STEPS.items()}


def get_step(name: str, kind: str | None = None) -> StepSpec:
    if kind == "backend":
        name = BACKEND_ALIASES.get(name, name)
    steps = registry()
    spec = steps.get(name)
    if spec is None or (kind is not None and spec.kind != kind):
        names = sorted(n for n, s in steps.items() if kind is None or s.kind == kind)
        what = kind.replace("frontend", "front end") if kind else "step"
        raise SaypaintError(f"unknown {what} '{name}'",
                            f"choose one of: {', '.join(names)} (see 'saypaint passes')")
    return spec


def frontend_for(path: Path) -> StepSpec:
    suffix = path.suffix.lower()
    fronts = [s for s in registry().values() if s.kind == "frontend"]
    for spec in fronts:
        if suffix in spec.suffixes:
            return spec
    known = sorted({x for s in fronts for x in s.suffixes})
    raise SaypaintError(f"unsupported input type '{suffix or path.name}' for {path}",
                        f"give a file ending in one of {', '.join(known)}")


def check_requires(spec: StepSpec, job: Job) -> None:
    missing = [r for r in spec.requires if r not in job.facets()]
    if not missing:
        return
    providers = sorted({s.name for s in registry().values() for m in missing
                        if m in s.provides and m not in s.requires})
    hint = (f"run {' or '.join(repr(p) for p in providers)} first" if providers
            else "this job cannot provide it yet")
    raise SaypaintError(f"pass '{spec.name}' needs {', '.join(missing)}, which this job lacks", hint)


def resolve_device(device: str, torch_used: bool = True) -> str:
    """The device a step runs on. ``auto`` is the GPU where CUDA has one, for a step that uses
    torch at all (``torch_used``: its module imported it); one that does not runs on the CPU
    without paying for torch's import."""
    if device not in ("auto", "cpu", "cuda"):
        raise SaypaintError(f"unknown device '{device}'", "use --device auto, cpu or cuda")
    if device == "cpu" or (device == "auto" and not torch_used):
        return "cpu"
    import torch
    if torch.cuda.is_available():
        return "cuda"
    if device == "cuda":
        raise SaypaintError("--device cuda was asked for but no CUDA GPU is available",
                            "use --device auto or --device cpu")
    return "cpu"


def _record(job: Job, name: str, cfg: Any, wall_s: float, ctx: PassContext) -> Job:
    rec = PassRecord(name=name, config=config_to_dict(cfg), wall_s=wall_s, messages=tuple(ctx.messages))
    prov = dataclasses.replace(job.provenance, passes=job.provenance.passes + (rec,))
    return job.replace(provenance=prov)


class StepResult(NamedTuple):
    """What a step made: the new job, program files by name, and job-file channels it computed
    (a back end's own results, such as the simulated painting)."""

    job: Job
    files: dict[str, bytes]
    topics: list


def run_step(spec: StepSpec, subject: Any, options: dict[str, Any] | None = None, *,
             seed: int | None = None, device: str = "auto", show_progress: bool = False,
             check: bool = False) -> StepResult:
    """Run one step on a job (or, for a front end, on a path).

    Front ends are ``fn(path, config, ctx) -> Job``, passes ``fn(job, config, ctx) -> Job``, back
    ends ``fn(job, config, ctx) -> (Job, files)`` or ``(Job, files, topics)``."""
    cfg = build_config(spec.config, dict(options or {}), spec.name)
    if spec.kind == "frontend":
        job_seed = 0 if seed is None else seed
    else:
        check_requires(spec, subject)
        job_seed = subject.provenance.seed if seed is None else seed
    fn = spec.fn                                   # the step's module imported: torch too, if it uses it
    ctx = PassContext(name=spec.name, seed=job_seed, device=resolve_device(device, "torch" in sys.modules),
                      show_progress=show_progress)
    start = time.perf_counter()
    files: dict[str, bytes] = {}
    topics: list = []
    with deterministic(ctx.device):
        if spec.kind == "frontend":
            new = fn(Path(subject), cfg, ctx)
            new = new.replace(provenance=dataclasses.replace(new.provenance, seed=job_seed))
        elif spec.kind == "backend":
            new, files, *more = fn(subject, cfg, ctx)
            topics = list(more[0]) if more else []
        else:
            new = fn(subject, cfg, ctx)
    if not isinstance(new, Job):
        raise TypeError(f"step '{spec.name}' returned {type(new).__name__}, not a Job")
    new = _record(new, spec.name, cfg, time.perf_counter() - start, ctx)
    if check:  # after recording, so invariants can read the configuration the step ran with
        from saypaint.job.invariants import check_invariants
        check_invariants(spec.name, None if spec.kind == "frontend" else subject, new)
    return StepResult(new, files, topics)


def run_pass(name: str, job: Job, *, seed: int | None = None, device: str = "auto",
             check: bool = False, **options: Any) -> Job:
    """Run the named pass on ``job`` with ``options`` as its config fields; returns the new job."""
    spec = get_step(name)
    if spec.kind == "frontend":
        raise SaypaintError(f"'{name}' is a front end, not a pass", "use saypaint.load_input(path)")
    return run_step(spec, job, options, seed=seed, device=device, check=check).job


def load_input(path: str | Path, *, seed: int = 0, device: str = "auto", **options: Any) -> Job:
    """Read a prompt, picture or SVG through the front end its suffix selects."""
    p = Path(path)
    if not p.is_file():
        raise SaypaintError(f"input file not found: {p}", "check the path")
    return run_step(frontend_for(p), p, options, seed=seed, device=device).job


def logged_number(job, step: str, label: str) -> float | None:
    """The number that follows ``label`` in the messages the last run of ``step`` logged in the
    job's provenance (None where it did not run or did not say)."""
    for record in reversed(job.provenance.passes):
        if record.name == step:
            for _, text in record.messages:
                if label in text:
                    return float(text.rsplit(label, 1)[1].split()[0])
            return None
    return None
