"""One input compiled into one job file: the pipeline for its kind, with the compile command's
options, written atomically. The ``compile`` command and ``batch`` both call it.

``COMPILE_FLAGS`` is the one list of what ``compile`` takes besides its input and output: the CLI
builds its options from it, and a batch manifest's lines are parsed by it (``parse_compile_line``)
without the CLI, so the two cannot drift apart.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from saypaint.errors import SaypaintError
from saypaint.passes import StepResult


@dataclass(frozen=True)
class CompileOptions:
    """What ``saypaint compile`` takes besides its input and output."""

    seed: int | None = None
    device: str = "auto"
    assignments: tuple[str, ...] = ()
    stop_after: str | None = None
    images: str | None = None
    clip_model: str | None = None
    clip_pretrained: str | None = None
    clip_checkpoint: str | None = None
    clip_dir: str | None = None
    backends: str | None = None
    palette: str | None = None
    calibration: str | None = None
    executor: str | None = None
    workers: int | None = None
    ray_address: str | None = None
    check: bool = False


@dataclass(frozen=True)
class Flag:
    """One command-line flag of ``compile``: the CompileOptions field it sets and its help."""

    flag: str
    field: str
    help: str
    type: type = str
    choices: tuple[str, ...] = ()
    metavar: str | None = None
    repeat: bool = False
    switch: bool = False


COMPILE_FLAGS: tuple[Flag, ...] = (
    Flag("--seed", "seed", "Random seed (compile: default 0; run: the job's seed).", type=int),
    Flag("--device", "device", "Where tensor work runs; auto uses CUDA when present.", choices=("auto", "cpu", "cuda")),
    Flag("--set", "assignments", "Set a step option; repeatable. compile takes STEP.KEY=VALUE.", metavar="KEY=VALUE",
         repeat=True),
    Flag("--stop-after", "stop_after", "Stop the pipeline after this step.", metavar="STEP"),
    Flag("--images", "images", "For a prompt: retrieve the best picture of DIR with CLIP and vectorise it (instead "
         "of draw).", metavar="DIR"),
    Flag("--clip-model", "clip_model", "open_clip architecture or .json config (default ViT-B-32)."),
    Flag("--clip-pretrained", "clip_pretrained", "open_clip pretrained tag (default laion2b_s34b_b79k)."),
    Flag("--clip-checkpoint", "clip_checkpoint", "Local CLIP weights (.pt or .safetensors)."),
    Flag("--clip-dir", "clip_dir", "A model folder written by finetune-clip.", metavar="DIR"),
    Flag("--backend", "backends", "Back ends to end with, comma-separated (default: arm,sim; 'none' for none).",
         metavar="NAMES"),
    Flag("--palette", "palette", "Cans for every step that takes a palette (default-24 unless set; 'free' fits "
         "free colours).", metavar="NAME|FILE"),
    Flag("--calibration", "calibration", "A calibration.json from 'saypaint calibrate': the cap, the paint and "
         "the cans' colours as measured.", metavar="FILE"),
    Flag("--executor", "executor", "Where a step's independent pieces (vectorize's tiles) run: here (default), "
         "local worker processes, or Ray tasks. The job is the same bytes on each.",
         choices=("serial", "local", "ray")),
    Flag("--workers", "workers", "Local processes or Ray CPUs to start (0: one per core).", type=int),
    Flag("--ray-address", "ray_address", "Join this Ray cluster instead of starting one.", metavar="ADDRESS"),
    Flag("--check", "check", "Check IR invariants after every step.", switch=True),
)
FLAGS = {f.flag: f for f in COMPILE_FLAGS}


class _LineParser(argparse.ArgumentParser):
    def error(self, message):
        raise SaypaintError(message, "use the options 'saypaint compile' takes")


def parse_compile_line(tokens: list[str]) -> tuple[str, CompileOptions]:
    """The input and options of ``compile``'s arguments, as ``saypaint compile`` reads them."""
    parser = _LineParser(prog="compile", add_help=False, allow_abbrev=False, exit_on_error=False)
    parser.add_argument("input")
    defaults = CompileOptions()
    for f in COMPILE_FLAGS:
        if f.switch:
            parser.add_argument(f.flag, dest=f.field, action="store_true")
        elif f.repeat:
            parser.add_argument(f.flag, dest=f.field, action="append", default=[])
        else:
            parser.add_argument(f.flag, dest=f.field, type=f.type, choices=f.choices or None,
                                default=getattr(defaults, f.field))
    try:
        ns, extra = parser.parse_known_args(tokens)
    except argparse.ArgumentError as exc:
        raise SaypaintError(str(exc), "use the options 'saypaint compile' takes") from None
    if extra:
        what = "no such option" if extra[0].startswith("-") else "unexpected argument"
        raise SaypaintError(f"{what}: {extra[0]}", "use the options 'saypaint compile' takes")
    values = {f.field: getattr(ns, f.field) for f in COMPILE_FLAGS}
    values["assignments"] = tuple(values["assignments"])
    return ns.input, CompileOptions(**values)


def compile_file(path: Path, out: Path, opts: CompileOptions, show_progress: bool = False,
                 on_step: Callable | None = None, metadata: dict[str, dict[str, str]] | None = None) -> StepResult:
    """Run the default pipeline for ``path`` with ``opts`` and write the job file ``out`` (with
    ``metadata`` records beside the job's own)."""
    from saypaint.options import parse_assignments
    from saypaint.pipelines import apply_palette_option, apply_shared_option, pipeline_for, run_pipeline, split_options
    steps = pipeline_for(path, opts.stop_after, opts.backends, images=opts.images is not None)
    options = split_options(parse_assignments(opts.assignments), steps)
    if opts.palette is not None:
        apply_palette_option(opts.palette, steps, options)
    for key in ("images", "calibration", "clip_model", "clip_pretrained", "clip_checkpoint", "clip_dir", "executor",
                "workers", "ray_address"):
        value = getattr(opts, key)
        if value is not None:
            apply_shared_option(key, value, steps, options)
    result = run_pipeline(path, steps, options, seed=0 if opts.seed is None else opts.seed, device=opts.device,
                          check=opts.check, show_progress=show_progress, on_step=on_step)
    write_outputs(result, out, metadata=metadata)
    return result


MEDIA_TYPES = {".json": "application/json", ".csv": "text/csv", ".script": "text/plain", ".gcode": "text/plain",
               ".png": "image/png", ".gif": "image/gif", ".txt": "text/plain"}



def write_outputs(result, out: Path, previous=None, metadata: dict[str, dict[str, str]] | None = None) -> None:
    """Write the job file with the back ends' files and channels, and the paint the job uses as a
    metadata record (``paint_use``); files from an earlier job file are kept unless a step rewrote
    them."""
    from saypaint.compiler.time.paint_use import paint_use_record
    from saypaint.job.mcapio import Attachment, write_job
    record = paint_use_record(result.job)
    metadata = {**(metadata or {}), **({"paint_use": record} if record else {})}
    merged = dict(previous or {})
    merged.update({name: Attachment(name, MEDIA_TYPES.get(Path(name).suffix, "application/octet-stream"), data)
                   for name, data in result.files.items()})
    write_job(result.job, out, merged.values(), result.topics, metadata)
