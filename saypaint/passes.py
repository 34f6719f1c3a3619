"""The pass manager: a registry of named steps and the machinery that runs them.

Three kinds of step share one registry so that ``saypaint passes`` lists everything a user can run:
front ends (a file → a new job), passes (job → job) and back ends (job → job plus program files).
Each has a frozen-dataclass config whose fields are its CLI options, and declares the job facets
it requires and provides; the manager checks those, times the step and records it in provenance.
"""
from __future__ import annotations

import dataclasses
import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .errors import SaypaintError
from .ir import Job, PassRecord
from .options import build_config, config_to_dict
from .reproducible import deterministic

KINDS = ("frontend", "pass", "backend")


@dataclass
class PassContext:
    """What a running step may use besides its job and config: device, seed, logging, progress."""

    name: str
    seed: int = 0
    device: str = "cpu"
    show_progress: bool = False
    messages: list[tuple[str, str]] = field(default_factory=list)
    output_dir: Path | None = None
    """Where a back end writes its program files (None: keep them in memory only)."""

    def log(self, text: str, level: str = "info") -> None:
        self.messages.append((level, text))

    def step_seed(self, salt: str = "") -> int:
        """A 63-bit seed derived from the job's seed and this step's name (stable across processes)."""
        digest = hashlib.sha256(f"{self.seed}:{self.name}:{salt}".encode()).digest()
        return int.from_bytes(digest[:8], "little") >> 1

    def rng(self, salt: str = "") -> np.random.Generator:
        return np.random.default_rng(self.step_seed(salt))

    def progress(self, iterable: Iterable, total: int | None = None, desc: str | None = None):
        from .progress import progress_bar
        return progress_bar(iterable, total=total, desc=desc or self.name, enabled=self.show_progress)


@dataclass(frozen=True)
class StepSpec:
    name: str
    kind: str
    fn: Callable[..., Any]
    config: type
    requires: tuple[str, ...] = ()
    provides: tuple[str, ...] = ()
    suffixes: tuple[str, ...] = ()
    """Front ends only: the input file suffixes they read."""

    @property
    def doc(self) -> str:
        text = (self.fn.__doc__ or "").strip()
        return text.splitlines()[0] if text else ""


_REGISTRY: dict[str, StepSpec] = {}


def _register(kind: str, name: str, config: type, requires=(), provides=(), suffixes=()):
    if not dataclasses.is_dataclass(config) or not config.__dataclass_params__.frozen:
        raise TypeError(f"{name}: config must be a frozen dataclass")

    def deco(fn):
        if name in _REGISTRY:
            raise ValueError(f"step '{name}' is registered twice")
        _REGISTRY[name] = StepSpec(name, kind, fn, config, tuple(requires), tuple(provides),
                                   tuple(s.lower() for s in suffixes))
        return fn
    return deco


def register_pass(name: str, config: type, requires=(), provides=()):
    """Register ``fn(job, config, ctx) -> Job`` as a pass."""
    return _register("pass", name, config, requires, provides)


def register_frontend(name: str, config: type, suffixes: Iterable[str], provides=()):
    """Register ``fn(path, config, ctx) -> Job`` as the front end for files with these suffixes."""
    return _register("frontend", name, config, (), provides, tuple(suffixes))


def register_backend(name: str, config: type, requires=(), provides=()):
    """Register ``fn(job, config, ctx) -> (Job, {filename: bytes})`` as a back end."""
    return _register("backend", name, config, requires, provides)


def _load_builtin() -> None:
    # Importing the packages registers their steps.
    from . import backends, compiler  # noqa: F401


def registry() -> dict[str, StepSpec]:
    _load_builtin()
    return dict(_REGISTRY)


def get_step(name: str, kind: str | None = None) -> StepSpec:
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


def resolve_device(device: str) -> str:
    if device not in ("auto", "cpu", "cuda"):
        raise SaypaintError(f"unknown device '{device}'", "use --device auto, cpu or cuda")
    if device == "cpu":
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


def run_step(spec: StepSpec, subject: Any, options: dict[str, Any] | None = None, *,
             seed: int | None = None, device: str = "auto", show_progress: bool = False,
             check: bool = False, output_dir: Path | None = None) -> tuple[Job, dict[str, bytes]]:
    """Run one step on a job (or, for a front end, on a path); returns the new job and any files."""
    cfg = build_config(spec.config, dict(options or {}), spec.name)
    if spec.kind == "frontend":
        job_seed = 0 if seed is None else seed
    else:
        check_requires(spec, subject)
        job_seed = subject.provenance.seed if seed is None else seed
    ctx = PassContext(name=spec.name, seed=job_seed, device=resolve_device(device),
                      show_progress=show_progress, output_dir=output_dir)
    start = time.perf_counter()
    files: dict[str, bytes] = {}
    with deterministic(ctx.device):
        if spec.kind == "frontend":
            new = spec.fn(Path(subject), cfg, ctx)
            new = new.replace(provenance=dataclasses.replace(new.provenance, seed=job_seed))
        elif spec.kind == "backend":
            new, files = spec.fn(subject, cfg, ctx)
        else:
            new = spec.fn(subject, cfg, ctx)
    if not isinstance(new, Job):
        raise TypeError(f"step '{spec.name}' returned {type(new).__name__}, not a Job")
    new = _record(new, spec.name, cfg, time.perf_counter() - start, ctx)
    if check:  # after recording, so invariants can read the configuration the step ran with
        from .invariants import check_invariants
        check_invariants(spec.name, None if spec.kind == "frontend" else subject, new)
    return new, files


def run_pass(name: str, job: Job, *, seed: int | None = None, device: str = "auto",
             check: bool = False, **options: Any) -> Job:
    """Run the named pass on ``job`` with ``options`` as its config fields; returns the new job."""
    spec = get_step(name)
    if spec.kind == "frontend":
        raise SaypaintError(f"'{name}' is a front end, not a pass", "use saypaint.load_input(path)")
    return run_step(spec, job, options, seed=seed, device=device, check=check)[0]


def config_from_provenance(job: Job, name: str, config_cls: type):
    """The configuration the last run of step ``name`` used on this job (its defaults if none ran).
    Options a later saypaint retired are left out, so older job files still read."""
    rec = next((r for r in reversed(job.provenance.passes) if r.name == name), None)
    if rec is None:
        return config_cls()
    known = {f.name for f in dataclasses.fields(config_cls)}
    return config_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in rec.config.items() if k in known})


def load_input(path: str | Path, *, seed: int = 0, device: str = "auto", **options: Any) -> Job:
    """Read a prompt, picture or SVG through the front end its suffix selects."""
    p = Path(path)
    if not p.is_file():
        raise SaypaintError(f"input file not found: {p}", "check the path")
    return run_step(frontend_for(p), p, options, seed=seed, device=device)[0]
