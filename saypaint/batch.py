"""Many inputs compiled into one folder: a manifest line per job, any executor, resumable.

A manifest line is an input file and the options ``saypaint compile`` takes for it (``#`` starts
a comment; a relative input is relative to the manifest's folder). Job k of input ``NAME.EXT`` is
written as ``OUTDIR/k-NAME.mcap`` (k from 1, padded), atomically, so a job file there is always
whole. Resuming keeps every job whose file is there and was compiled from the same input bytes,
seed and options, and compiles the rest. A job that fails is reported in the summary and does not
stop the others. ``summary.csv`` and ``summary.json`` list every job: input, output, status,
strokes, duration, sim MSE, error.
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

from saypaint.compiling import CompileOptions, parse_compile_line
from saypaint.errors import SaypaintError
from saypaint.run.executors import ExecutorConfig, run_tasks

SUMMARY_FIELDS = ("line", "input", "output", "status", "strokes", "duration_s", "sim_mse", "wall_s", "error")
BATCH_KEY = "saypaint.batch"
"""Job-file metadata record naming the manifest line a job was compiled from (for resuming)."""


@dataclass(frozen=True)
class BatchJob:
    line: int
    input: Path
    output: Path
    options: CompileOptions
    key: str
    """What the job depends on (input bytes, options): a kept job file must carry the same."""


def _line_options(tokens: list[str], where: str) -> tuple[Path, CompileOptions]:
    """The input and compile options of one manifest line, parsed as ``saypaint compile`` reads them."""
    if not tokens:
        raise SaypaintError(f"{where}: empty line", "give an input file and its options")
    banned = {"-o", "--output"} & set(tokens)
    if banned:
        raise SaypaintError(f"{where}: {sorted(banned)[0]} has no place in a manifest", "batch names each job's "
                            "output itself; drop it")
    try:
        path, opts = parse_compile_line(tokens)
    except SaypaintError as exc:
        raise SaypaintError(f"{where}: {exc.message}", exc.hint) from None
    return Path(path), opts


def read_manifest(manifest: Path, outdir: Path) -> list[BatchJob]:
    """Every job of the manifest, checked before any runs: each line parses and names a file."""
    try:
        text = manifest.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SaypaintError(f"manifest not found: {manifest}", "check the path") from None
    except UnicodeDecodeError:
        raise SaypaintError(f"manifest {manifest} is not UTF-8 text", "write one input and its options per line") \
            from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip() and
             not line.lstrip().startswith("#")]
    if not lines:
        raise SaypaintError(f"manifest {manifest} lists no jobs", "write one input and its options per line")
    width = len(str(len(lines)))
    jobs = []
    for k, (n, line) in enumerate(lines, 1):
        where = f"{manifest.name} line {n}"
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError as exc:
            raise SaypaintError(f"{where}: {exc}", "close the quote") from None
        path, opts = _line_options(tokens, where)
        path = path if path.is_absolute() else manifest.parent / path
        if not path.is_file():
            raise SaypaintError(f"{where}: input file not found: {path}", "check the path (relative to the manifest)")
        stem = re.sub(r"[^A-Za-z0-9._-]", "_", path.stem)[:80] or "job"
        key = hashlib.sha256(path.read_bytes() + json.dumps(tokens[1:]).encode()).hexdigest()
        jobs.append(BatchJob(n, path, outdir / f"{k:0{width}d}-{stem}.mcap", opts, key))
    return jobs


def compile_job(job: BatchJob) -> dict:
    """Compile one job (in whichever process the executor gives it); its summary row."""
    from saypaint.compiling import compile_file
    start = time.perf_counter()
    result = compile_file(job.input, job.output, job.options, metadata={BATCH_KEY: {"key": job.key}})
    return {**job_row(result.job), "wall_s": round(time.perf_counter() - start, 3)}


def job_row(job) -> dict:
    """A job's figures for the summary: strokes, duration and the sim's MSE when it ran."""
    from saypaint.backends.sim import logged_mse
    return {"strokes": len(job.strokes),
            "duration_s": None if job.trajectory is None else round(job.trajectory.duration_s, 3),
            "sim_mse": logged_mse(job)}


def kept_row(job: BatchJob) -> dict | None:
    """The summary row of a job file already in the output folder from this same line, or None."""
    from saypaint.job.mcapio import read_job_file
    if not job.output.is_file():
        return None
    try:
        jf = read_job_file(job.output, messages=False)
    except SaypaintError:
        return None                                         # damaged: compiled again
    if jf.metadata.get(BATCH_KEY, {}).get("key") != job.key:
        return None
    return job_row(jf.job)


def run_batch(jobs: list[BatchJob], executor: ExecutorConfig, progress=None) -> list[dict]:
    """Compile every job not already done; one row per job, in manifest order."""
    rows: dict[int, dict] = {}
    todo = []
    for i, job in enumerate(jobs):
        kept = kept_row(job)
        if kept is not None:
            rows[i] = {**kept, "status": "kept", "wall_s": 0.0, "error": ""}
            if progress:
                progress(job, rows[i])
        else:
            job.output.unlink(missing_ok=True)             # another line's, or damaged: never left to mislead
            todo.append(i)
    if todo:
        jobs[0].output.parent.mkdir(parents=True, exist_ok=True)
    for k, result in run_tasks(compile_job, [(jobs[i],) for i in todo], executor):
        i = todo[k]
        if isinstance(result, Exception):
            message = result.one_line() if isinstance(result, SaypaintError) else f"{type(result).__name__}: {result}"
            rows[i] = {"status": "failed", "strokes": None, "duration_s": None, "sim_mse": None, "wall_s": None,
                       "error": message}
        else:
            rows[i] = {**result, "status": "ok", "error": ""}
        if progress:
            progress(jobs[i], rows[i])
    return [{"line": job.line, "input": str(job.input), "output": job.output.name, **rows[i]}
            for i, job in enumerate(jobs)]


def write_summary(rows: list[dict], outdir: Path) -> None:
    """``summary.csv`` and ``summary.json`` in the output folder, written atomically."""
    from saypaint.job.mcapio import atomic_write
    ordered = [{k: row.get(k) for k in SUMMARY_FIELDS} for row in rows]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in ordered)
    atomic_write(outdir / "summary.csv", buffer.getvalue().encode("utf-8"))
    atomic_write(outdir / "summary.json", (json.dumps(ordered, indent=1) + "\n").encode("utf-8"))
