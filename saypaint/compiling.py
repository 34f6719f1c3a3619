"""One input compiled into one job file: the pipeline for its kind, with the compile command's
options, written atomically. The ``compile`` command and ``batch`` both call it."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .passes import StepResult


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
    executor: str | None = None
    workers: int | None = None
    ray_address: str | None = None
    check: bool = False


def compile_file(path: Path, out: Path, opts: CompileOptions, show_progress: bool = False,
                 on_step: Callable | None = None, metadata: dict[str, dict[str, str]] | None = None) -> StepResult:
    """Run the default pipeline for ``path`` with ``opts`` and write the job file ``out`` (with
    ``metadata`` records beside the job's own)."""
    from .options import parse_assignments
    from .pipelines import (
        apply_machine_profile,
        apply_palette_option,
        apply_shared_option,
        apply_station_robot,
        pipeline_for,
        run_pipeline,
        split_options,
    )
    steps = pipeline_for(path, opts.stop_after, opts.backends, images=opts.images is not None)
    options = split_options(parse_assignments(opts.assignments), steps)
    if opts.palette is not None:
        apply_palette_option(opts.palette, steps, options)
    for key in ("images", "clip_model", "clip_pretrained", "clip_checkpoint", "clip_dir", "executor", "workers",
                "ray_address"):
        value = getattr(opts, key)
        if value is not None:
            apply_shared_option(key, value, steps, options)
    apply_machine_profile(steps, options)
    apply_station_robot(steps, options)
    result = run_pipeline(path, steps, options, seed=0 if opts.seed is None else opts.seed, device=opts.device,
                          check=opts.check, show_progress=show_progress, on_step=on_step)
    write_outputs(result, out, metadata=metadata)
    return result


MEDIA_TYPES = {".json": "application/json", ".csv": "text/csv", ".script": "text/plain", ".gcode": "text/plain",
               ".png": "image/png", ".gif": "image/gif", ".txt": "text/plain"}



def write_outputs(result, out: Path, previous=None, metadata: dict[str, dict[str, str]] | None = None) -> None:
    """Write the job file with the back ends' files and channels; files from an earlier job file
    are kept unless a step rewrote them."""
    from .mcapio import Attachment, write_job
    merged = dict(previous or {})
    merged.update({name: Attachment(name, MEDIA_TYPES.get(Path(name).suffix, "application/octet-stream"), data)
                   for name, data in result.files.items()})
    write_job(result.job, out, merged.values(), result.topics, metadata)
