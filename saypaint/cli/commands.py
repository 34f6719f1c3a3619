"""The ``saypaint`` command line.

Every user mistake surfaces as one line on stderr (``error: problem — fix``) and exit status 2;
``--debug`` shows the traceback instead. Outputs are written atomically, so a failed command leaves
no file behind.
"""
from __future__ import annotations

import base64
import dataclasses
import functools
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import click

from saypaint.compiling import COMPILE_FLAGS, FLAGS, CompileOptions, Flag, write_outputs
from saypaint.errors import SaypaintError
from saypaint.robot.machine import MachineConfig
from saypaint.run.memory import keep_freed_memory
from saypaint.run.reproducible import deterministic

EXIT_USER_ERROR = 2
MAX_RENDER_MEGAPIXELS = 64.0   # a render's size in memory grows with it (float RGB and the renderer's tiles)


def _fail(message: str) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_USER_ERROR)


def friendly(fn):
    """Map SaypaintError to one line + exit 2 (traceback with --debug)."""
    @functools.wraps(fn)
    def wrapper(*args, debug: bool = False, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SaypaintError as exc:
            if debug:
                raise
            _fail(exc.one_line())
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
    return click.option("--debug", is_flag=True, help="Show tracebacks for errors.")(wrapper)


def check_output_path(path: Path, suffix: str) -> None:
    """An output file the command can write, named for what it holds (``suffix``: .mcap or .png)."""
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise SaypaintError(f"output {path} is a folder", f"give a file name, e.g. -o {path / ('job' + suffix)}")
    if path.suffix.lower() != suffix:
        raise SaypaintError(f"output {path} does not end in {suffix}, but it is written as {suffix[1:].upper()}",
                            f"name it {path.with_suffix(suffix).name}")
    if not folder.is_dir():
        raise SaypaintError(f"cannot write {path}: folder {folder} does not exist",
                            "create the folder or choose another output path")
    if not os.access(folder, os.W_OK):
        raise SaypaintError(f"cannot write {path}: folder {folder} is not writable",
                            "choose an output folder you can write to")


def _input_file(path: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise SaypaintError(f"input file not found: {p}", "check the path")
    if not p.is_file():
        raise SaypaintError(f"input {p} is not a file", "give a file, not a folder")
    return p


class FriendlyGroup(click.Group):
    """Click's own usage errors, too, become one line and exit status 2."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        try:
            return super().main(*args, **kwargs)
        except click.exceptions.NoArgsIsHelpError as exc:
            click.echo(exc.ctx.get_help() if exc.ctx else "", err=False)
            sys.exit(0)
        except click.UsageError as exc:
            cmd = exc.ctx.command_path if exc.ctx else "saypaint"
            _fail(f"{exc.format_message()} — see '{cmd} --help'")
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("aborted", err=True)
            sys.exit(1)
        except click.ClickException as exc:
            _fail(exc.format_message())


def click_option(flag: Flag):
    """The click option of one of compile's flags (``saypaint.compiling.COMPILE_FLAGS``)."""
    if flag.switch:
        return click.option(flag.flag, flag.field, is_flag=True, help=flag.help)
    if flag.repeat:
        return click.option(flag.flag, flag.field, multiple=True, metavar=flag.metavar, help=flag.help)
    default = getattr(CompileOptions(), flag.field)
    kind = click.Choice(list(flag.choices)) if flag.choices else flag.type
    return click.option(flag.flag, flag.field, type=kind, default=default, show_default=default is not None,
                        metavar=flag.metavar, help=flag.help)


def compile_flags(command):
    """Every flag of ``COMPILE_FLAGS`` on ``command``, in the table's order."""
    for flag in reversed(COMPILE_FLAGS):
        command = click_option(flag)(command)
    return command


device_option = click_option(FLAGS["--device"])
seed_option = click_option(FLAGS["--seed"])
set_option = click_option(FLAGS["--set"])
calibration_option = click_option(FLAGS["--calibration"])
check_option = click_option(FLAGS["--check"])
progress_option = click.option("--progress/--no-progress", default=None,
                               help="Show progress bars (default: when stderr is a terminal).")


def _progress(flag: bool | None) -> bool:
    return sys.stderr.isatty() if flag is None else flag


def still_valid_files(before, after, files: dict) -> dict:
    """The program files of an earlier job file that still describe the new job: every back end
    writes them from the trajectory and the joint trajectory, so a step that changed either
    leaves none of them."""
    same = after.trajectory is before.trajectory and after.joint_trajectory is before.joint_trajectory
    return dict(files) if same else {}


@click.group(cls=FriendlyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="saypaint")
def main():
    """saypaint: compile a sentence, a picture or an SVG into a spray-painting robot job."""
    keep_freed_memory()


@main.command("compile")
@click.argument("input_path", metavar="INPUT")
@click.option("-o", "--output", "output", required=True, type=click.Path(), help="Job file to write (.mcap).")
@compile_flags
@progress_option
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
@friendly
def compile_cmd(input_path, output, progress, quiet, **flags):
    """Compile INPUT (.svg drawing, picture, or .txt prompt) into a job file.

    Runs the default pipeline for the input's kind: every step that exists, in order.
    """
    from saypaint.compiling import compile_file

    path = _input_file(input_path)
    out = Path(output)
    check_output_path(out, ".mcap")
    opts = CompileOptions(**{**flags, "assignments": tuple(flags["assignments"])})

    def report(i, n, spec, wall):
        if quiet:
            return
        if wall is None:
            click.echo(f"[{i + 1}/{n}] {spec.name} …", err=True)
        else:
            click.echo(f"[{i + 1}/{n}] {spec.name} done in {wall:.2f} s", err=True)

    result = compile_file(path, out, opts, show_progress=_progress(progress) and not quiet, on_step=report)
    if not quiet:
        click.echo(f"wrote {out} ({len(result.job.strokes)} strokes)", err=True)


@main.command("run")
@click.argument("step_name", metavar="PASS")
@click.argument("input_path", metavar="IN")
@click.option("-o", "--output", "output", required=True, type=click.Path(), help="Job file to write (.mcap).")
@seed_option
@device_option
@set_option
@calibration_option
@check_option
@progress_option
@friendly
def run_cmd(step_name, input_path, output, seed, device, assignments, calibration, check, progress):
    """Run one PASS (or back end) on the job file IN and write the result to OUT."""
    from saypaint.job.mcapio import read_job_file
    from saypaint.options import parse_assignments
    from saypaint.passes import get_step, run_step

    spec = get_step(step_name)
    options = parse_assignments(assignments)
    if calibration is not None:
        if "calibration" not in {f.name for f in dataclasses.fields(spec.config)}:
            raise SaypaintError(f"'{step_name}' takes no calibration",
                                "give --calibration to motion, palette, vectorize or draw, or to compile")
        options.setdefault("calibration", calibration)
    out = Path(output)
    check_output_path(out, ".mcap")
    if spec.kind == "frontend":
        raise SaypaintError(f"'{step_name}' is a front end and reads an input file, not a job",
                            f"use 'saypaint compile {input_path} --stop-after {step_name} -o {output}'")
    jf = read_job_file(_input_file(input_path), messages=False)
    result = run_step(spec, jf.job, options, seed=seed, device=device, check=check,
                      show_progress=_progress(progress))
    kept = still_valid_files(jf.job, result.job, jf.files)
    if len(kept) < len(jf.files):
        click.echo(f"dropped {', '.join(sorted(set(jf.files) - set(kept)))}: written for the trajectory "
                   f"'{step_name}' replaced", err=True)
    write_outputs(result, out, kept)


@main.command("passes")
@click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
@friendly
def passes_cmd(as_json):
    """List every front end, pass and back end with its options."""
    from saypaint.options import describe_options
    from saypaint.passes import STEP_KINDS, registry

    steps = sorted(registry().values(), key=lambda s: (STEP_KINDS.index(s.kind), s.name))
    rows = [{"name": s.name, "kind": s.kind, "doc": s.doc, "requires": list(s.requires),
             "provides": list(s.provides), "suffixes": list(s.suffixes),
             "options": [{"name": n, "type": t, "default": d, "help": h} for n, t, d, h in describe_options(s.config)]}
            for s in steps]
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        extra = f" ({', '.join(r['suffixes'])})" if r["suffixes"] else ""
        needs = f"  needs: {', '.join(r['requires'])}" if r["requires"] else ""
        click.echo(f"{r['name']} [{r['kind']}]{extra}: {r['doc']}{needs}")
        for o in r["options"]:
            click.echo(f"    {o['name']}={o['default']}  <{o['type']}>  {o['help']}")


@main.command("inspect")
@click.argument("job_path", metavar="JOB")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON (stable keys).")
@friendly
def inspect_cmd(job_path, as_json):
    """Summarise a job file: canvas, strokes, paints, passes and trajectory figures."""
    from saypaint.job.mcapio import read_job
    from saypaint.job.summary import format_summary, job_summary

    summary = job_summary(read_job(_input_file(job_path)))
    click.echo(json.dumps(summary, indent=2, sort_keys=True) if as_json else format_summary(summary))


@main.command("render")
@click.argument("job_path", metavar="JOB")
@click.option("-o", "--output", "output", required=True, type=click.Path(), help="PNG file to write.")
@click.option("--scale", type=click.FloatRange(0.05, 16), default=1.0, show_default=True,
              help="Multiple of the canvas raster resolution.")
@click.option("--profile", type=click.Choice(["brush", "spray"]), default="spray", show_default=True,
              help="Stroke cross-section: hard brush edge or spray-cone falloff.")
@device_option
@friendly
def render_cmd(job_path, output, scale, profile, device):
    """Render a job's strokes (in painting order) to a PNG."""
    from saypaint.compiler.render.strokes import render_strokes
    from saypaint.job.mcapio import atomic_write, read_job
    from saypaint.job.pictures import png_bytes
    from saypaint.passes import resolve_device

    out = Path(output)
    check_output_path(out, ".png")
    job = read_job(_input_file(job_path))
    if not job.strokes:
        raise SaypaintError(f"{job_path} has no strokes to render",
                            "compile it further (an SVG, or a picture once vectorised)")
    pixels = job.canvas.raster_width * job.canvas.raster_height
    if pixels * scale * scale > MAX_RENDER_MEGAPIXELS * 1e6:
        largest = math.sqrt(MAX_RENDER_MEGAPIXELS * 1e6 / pixels)
        raise SaypaintError(f"--scale {scale:g} would render {pixels * scale * scale / 1e6:,.0f} million pixels, "
                            f"more than the {MAX_RENDER_MEGAPIXELS:g} million render allows",
                            f"lower --scale to {largest:.2f} or less")
    order = job.plan.order if job.plan is not None else None
    where = resolve_device(device)
    with deterministic(where):
        img = render_strokes(job.strokes, job.canvas, order=order, profile=profile, scale=scale, device=where)
    atomic_write(out, png_bytes(img))


@main.command("batch")
@click.argument("manifest", metavar="MANIFEST")
@click.option("-o", "--output", "output", required=True, type=click.Path(), help="Folder for the job files.")
@click.option("--executor", type=click.Choice(["serial", "local", "ray"]), default="serial", show_default=True,
              help="Where the jobs run: one after another here, local worker processes, or Ray tasks.")
@click.option("--workers", type=int, default=0, show_default=True,
              help="Local processes or Ray CPUs to start (0: one per core).")
@click.option("--ray-address", default=None, metavar="ADDRESS", help="Join this Ray cluster instead of starting one.")
@progress_option
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors and failed jobs.")
@friendly
def batch_cmd(manifest, output, executor, workers, ray_address, progress, quiet):
    """Compile every job of MANIFEST (one input and its compile options per line) into a folder.

    Jobs already there from the same line are kept, so a stopped batch resumes; summary.csv and
    summary.json list every job. A failed job is reported and does not stop the others.
    """
    from saypaint.batch import read_manifest, run_batch, write_summary
    from saypaint.run.executors import ExecutorConfig
    from saypaint.run.progress import progress_counter

    outdir = Path(output)
    if outdir.exists() and not outdir.is_dir():
        raise SaypaintError(f"output {outdir} is a file", "give a folder for the job files")
    jobs = read_manifest(Path(manifest), outdir)
    gpus = 1.0 if any(j.options.device == "cuda" for j in jobs) else 0.0
    cfg = ExecutorConfig(executor, workers, ray_address, gpus)
    outdir.mkdir(parents=True, exist_ok=True)
    bar = progress_counter(len(jobs), "batch", _progress(progress) and not quiet)

    def done(job, row):
        bar.update()
        if row["status"] == "failed":
            click.echo(f"{job.output.name}: failed: {row['error']}", err=True)

    rows = run_batch(jobs, cfg, done)
    bar.close()
    write_summary(rows, outdir)
    failed = sum(r["status"] == "failed" for r in rows)
    if not quiet:
        for r in rows:
            figures = "" if r["status"] == "failed" else (f"{r['strokes']} strokes, {r['duration_s']} s"
                                                          + (f", sim MSE {r['sim_mse']}" if r["sim_mse"] is not None
                                                             else ""))
            click.echo(f"{r['output']:<40} {r['status']:<7} {figures}", err=True)
        click.echo(f"wrote {outdir / 'summary.csv'}: {len(rows) - failed} of {len(rows)} jobs done", err=True)
    if failed:
        click.echo(f"{failed} of {len(rows)} jobs failed (see {outdir / 'summary.csv'})", err=True)
        sys.exit(1)


@main.command("export")
@click.argument("job_path", metavar="JOB")
@click.option("--backend", "backend", required=True, metavar="NAME",
              help="Back end whose programs to write (see 'saypaint passes'; svg: the plotter SVG).")
@click.option("-o", "--output", "output", required=True, type=click.Path(), help="Folder to write the files into.")
@set_option
@device_option
@friendly
def export_cmd(job_path, backend, output, assignments, device):
    """Write a back end's programs for JOB into a folder (running the back end on the job)."""
    from saypaint.job.mcapio import atomic_write, read_job
    from saypaint.options import parse_assignments
    from saypaint.passes import get_step, run_step

    spec = get_step(backend, kind="backend")
    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise SaypaintError(f"output {folder} is a file", "give a folder for -o")
    job = read_job(_input_file(job_path))
    files = run_step(spec, job, parse_assignments(assignments), device=device).files
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in sorted(files.items()):
        path = inside(folder, name)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, data)
    tops = sorted({name.split("/")[0] + ("/" if "/" in name else "") for name in files})
    click.echo(f"wrote {', '.join(tops)} to {folder}", err=True)


def inside(folder: Path, name: str) -> Path:
    """``folder / name`` for a back end's file name, which may hold sub-folders ("ros2_bag/…") but
    never leads outside the folder."""
    parts = name.split("/")
    if not name or name.startswith("/") or any(p in ("", ".", "..") or "\\" in p for p in parts):
        raise SaypaintError(f"a back end named its file {name[:80]!r}, which is not a plain relative path",
                            "report this: back-end file names must stay inside the output folder")
    return folder.joinpath(*parts)


@main.command("testsheet")
@click.option("-o", "--output", "output", required=True, type=click.Path(),
              help="Job file to write (.mcap); the markers' page (NAME-markers.png) is written beside it.")
@click.option("--cans", default="", metavar="NAMES",
              help="Comma-separated names of the palette's cans to calibrate (default: the three that stand out most "
                   "from the canvas).")
@click.option("--palette", "palette", default="default-24", show_default=True, metavar="NAME|FILE",
              help="The cans the sheet is sprayed from (a shipped name or a .gpl/.json file).")
@click.option("--robot", default=None, metavar="NAME|URDF", help="The robot (machine.robot; default the UR5).")
@click.option("--backend", "backends", default=None, metavar="NAMES",
              help="Back ends to end with, comma-separated (default: arm,sim; 'none' for none).")
@set_option
@calibration_option
@device_option
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
@friendly
def testsheet_cmd(output, cans, palette, robot, backends, assignments, calibration, device, quiet):
    """A job that sprays a calibration sheet: passes, dots and layered patches per can, between ArUco markers."""
    from saypaint.compiler.frontends.testsheet import (
        MARKER_CORNERS,
        MARKER_M,
        QUIET_M,
        marker_page,
        sheet_layout,
        sheet_record,
    )
    from saypaint.compiling import write_outputs
    from saypaint.job.ir import Canvas, Job
    from saypaint.job.mcapio import atomic_write
    from saypaint.options import parse_assignments
    from saypaint.palettes import load_palette
    from saypaint.passes import registry
    from saypaint.pipelines import backend_names, run_pipeline, split_options

    out = Path(output)
    check_output_path(out, ".mcap")
    steps = registry()
    specs = [steps[n] for n in ("machine", "motion", "testsheet", "order", "time", *backend_names(backends))]
    options = split_options(parse_assignments(assignments), specs)
    options["testsheet"].setdefault("cans", cans)
    if robot:
        options["machine"].setdefault("robot", robot)
    if calibration:
        options["motion"].setdefault("calibration", calibration)
    start = Job(canvas=Canvas(width_m=1.0, height_m=1.0), palette=load_palette(palette, calibration=calibration or ""))
    result = run_pipeline(start, specs, options, seed=0, device=device, check=False, show_progress=False)
    job = result.job
    canvas, _, roles = sheet_layout(job, options["testsheet"]["cans"])
    write_outputs(result, out, metadata={"testsheet": sheet_record(roles, canvas)})
    page = out.with_name(out.stem + "-markers.png")
    atomic_write(page, marker_page())
    if not quiet:
        click.echo(f"wrote {out} ({len(job.strokes)} strokes on a {canvas.width_m:g} × {canvas.height_m:g} m canvas) "
                   f"and {page.name}: print it at 100 %, cut out each {MARKER_M * 1000:.0f} mm marker with a "
                   f"{QUIET_M * 1000:.0f} mm white margin on its inner sides and fix it inside the canvas with its "
                   f"outer corner on the corner it names "
                   f"({', '.join(f'{k} {v}' for k, v in MARKER_CORNERS.items())})", err=True)


@main.command("calibrate")
@click.argument("sheet_path", metavar="SHEET")
@click.argument("photos", metavar="PHOTO...", nargs=-1, required=True)
@click.option("-o", "--output", "output", required=True, type=click.Path(),
              help="Calibration file to write (.json); the side-by-side picture (NAME-fit.png) goes beside it.")
@click.option("--wet-film-um", type=click.FloatRange(1, 5000), default=None, metavar="UM",
              help="A wet-film gauge's reading (µm) at the centre of the first can's three-layer patch: it "
                   "measures the cap's flow apart from the paint's hiding, which a photo sees only together.")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
@friendly
def calibrate_cmd(sheet_path, photos, output, wet_film_um, quiet):
    """Fit the cap's cone and flow, the paint's hiding and the cans' colours to photos of a sprayed test sheet."""
    import numpy as np

    from saypaint.compiler.calibrate.sheet_calibration import SheetPhoto, calibrate_sheet
    from saypaint.compiler.calibrate.sheet_report import document, side_by_side
    from saypaint.compiler.frontends.image import decode_image
    from saypaint.job.mcapio import atomic_write, read_job_file
    from saypaint.job.pictures import png_bytes

    out = Path(output)
    check_output_path(out, ".json")
    sheet = _input_file(sheet_path)
    jf = read_job_file(sheet, messages=False)
    shots, raw = [], []
    for name in photos:
        data = _input_file(name).read_bytes()
        image = decode_image(data, name, jf.job.canvas.background)
        shots.append(SheetPhoto(name, np.asarray(image, dtype=np.uint8)))
        raw.append((name, data))
    cal = calibrate_sheet(jf.job, jf.metadata, shots, wet_film_um)
    doc = document(cal, jf.job, (str(sheet), sheet.read_bytes()), raw)
    picture = out.with_name(out.stem + "-fit.png")
    atomic_write(picture, png_bytes(side_by_side(cal)))
    atomic_write(out, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())
    if not quiet:
        m = doc["motion"]
        flow = "measured" if cal.flow_measured else "the motion model's: give --wet-film-um to measure it"
        click.echo(f"wrote {out} and {picture.name}: cone {m['spray_angle_deg']:.2f}°, flow {m['flow_ml_s']:.4f} mL/s "
                   f"({flow}), hiding {m['hiding']:.4f} under {m['film_um']:g} µm; "
                   + ", ".join(f"{c['name']} ΔE00 {c['delta_e00_from_palette']:.1f} from its palette colour"
                               for c in doc["cans"]) + f"; residual MSE {cal.fit.mse:.2e}", err=True)


@main.command("touchup")
@click.argument("job_path", metavar="JOB")
@click.argument("photos", metavar="PHOTO...", nargs=-1, required=True)
@click.option("-o", "--output", "output", required=True, type=click.Path(),
              help="Job file to write (.mcap); the photo as the fit saw it (NAME-photo.png) goes beside it.")
@click.option("--bare", "bare", multiple=True, metavar="PHOTO",
              help="A photo of the canvas before it was painted, from the same place under the same light; repeatable.")
@click.option("--strokes", type=click.IntRange(1, 10_000), default=64, show_default=True, help="Most extra strokes.")
@click.option("--backend", "backends", default=None, metavar="NAMES",
              help="Back ends to end with, comma-separated (default: arm,sim; 'none' for none).")
@set_option
@calibration_option
@seed_option
@device_option
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
@friendly
def touchup_cmd(job_path, photos, output, bare, strokes, backends, assignments, calibration, seed, device, quiet):
    """Extra strokes painted over a photo of the painted canvas, fitted towards the job's target: a new job."""
    from saypaint.calibrations import calibrated_job
    from saypaint.compiler.calibrate.painting_photo import painting_photo
    from saypaint.compiler.fit.touchup import logged_photo_mse, over_photo_mse
    from saypaint.job.mcapio import atomic_write, read_job_file
    from saypaint.job.pictures import png_bytes
    from saypaint.options import parse_assignments
    from saypaint.passes import registry
    from saypaint.pipelines import backend_names, run_pipeline, split_options

    out = Path(output)
    check_output_path(out, ".mcap")
    job = read_job_file(_input_file(job_path), messages=False).job
    names = [str(_input_file(p)) for p in photos]
    bares = [str(_input_file(p)) for p in bare]
    if calibration:
        job = calibrated_job(job, calibration)
    steps = registry()
    specs = [steps[n] for n in ("touchup", "stations", "order", "time", *backend_names(backends)) if n in steps]
    options = split_options(parse_assignments(assignments), specs)
    options["touchup"].update({"photos": ",".join(names), "bare": ",".join(bares), "strokes": str(strokes)})
    picture = out.with_name(out.stem + "-photo.png")
    if "sim" in options:
        atomic_write(picture, png_bytes(painting_photo(job, names, bares).image))
        options["sim"].setdefault("over", str(picture))
    try:
        result = run_pipeline(job, specs, options, seed=0 if seed is None else seed, device=device, check=False,
                              show_progress=False)
        before, after = logged_photo_mse(result.job), over_photo_mse(result)
        record = {"photo_mse": f"{before:.6g}", "strokes": str(len(result.job.strokes)),
                  "photos": json.dumps([{"path": n, "sha256": hashlib.sha256(Path(n).read_bytes()).hexdigest()}
                                        for n in names + bares])}
        if after is not None:
            record["touched_up_mse"] = f"{after:.6g}"
        write_outputs(result, out, metadata={"touchup": record})
    except BaseException:
        picture.unlink(missing_ok=True)
        raise
    if not quiet:
        sim = f", the sim's painting of them over it {after:.5f}" if after is not None else ""
        click.echo(f"wrote {out}: {len(result.job.strokes)} touch-up strokes; MSE against the target: the photo "
                   f"{before:.5f}{sim}", err=True)


@main.command("resume")
@click.argument("job_path", metavar="JOB")
@click.option("--at", "place", required=True, metavar="PLACE",
              help="Where the job stopped, as the controller reported it: sample=K (URScript's progress register; "
                   "a plain K too), stroke=N:F (stroke N, fraction F of its length painted) or time=T (seconds).")
@click.option("--backend", "backend", default=None, metavar="NAME",
              help="Back end whose programs to write (default: arm, or gcode for a G-code machine).")
@click.option("-o", "--output", "output", required=True, type=click.Path(),
              help="Folder to write the resumed job (job.mcap) and its programs into.")
@click.option("--reload", "reload", is_flag=True,
              help="Put a full can of the paint in use in first (it ran dry, or its cap clogged), at rest above "
                   "the stop.")
@set_option
@device_option
@friendly
def resume_cmd(job_path, place, backend, output, reload, assignments, device):
    """Programs that finish JOB after a stop at PLACE: lift off, approach valve shut, reopen where it stopped."""
    from saypaint.backends.arm_resume import resumed_on_the_arm
    from saypaint.compiler.resume.place import stop_sample
    from saypaint.compiler.resume.remainder import resumed
    from saypaint.job.channels import PREVIEW_TOPIC, remember_preview
    from saypaint.job.mcapio import atomic_write, read_job_file
    from saypaint.options import parse_assignments
    from saypaint.passes import get_step, run_step
    from saypaint.robot.machine import job_machine

    folder = Path(output)
    if folder.exists() and not folder.is_dir():
        raise SaypaintError(f"output {folder} is a file", "give a folder for -o")
    source = read_job_file(_input_file(job_path), messages=False, topics=(PREVIEW_TOPIC,))
    job = source.job
    if job.trajectory is None:
        raise SaypaintError(f"{job_path} has no trajectory to resume", "compile it through 'time' first")
    for _, msg in source.topics.get(PREVIEW_TOPIC, [])[:1]:   # the same strokes: the same preview
        remember_preview(job, base64.b64decode(msg["data"]))
    stop = stop_sample(job.trajectory, place)
    name = backend or ("gcode" if job_machine(job).gcode else "arm")
    options = parse_assignments(assignments)
    # On the arm, the job's own joints from where it takes up, only the approach solved; else (or
    # with arm options given) the resumed job solved whole, where the job placed the wall.
    reused = resumed_on_the_arm(job, stop, reload) if name == "arm" and not options else None
    rest, info = reused or resumed(job, stop, reload)
    if name == "arm":
        options.setdefault("use_job_pose", "true")
    result = run_step(get_step(name, kind="backend"), rest, options, device=device)
    folder.mkdir(parents=True, exist_ok=True)
    for file, data in sorted(result.files.items()):
        path = inside(folder, file)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, data)
    write_outputs(result, folder / "job.mcap")
    cut = f", stroke {info['cut'][0]} cut at {info['cut'][1]:.0%} of its sprayed samples" if info["cut"] else ""
    click.echo(f"resumed at sample {stop} (taken up from sample {info['restart']}{cut}; {info['done']} strokes "
               f"done): {result.job.trajectory.duration_s:.1f} s left; wrote job.mcap and "
               f"{', '.join(sorted(result.files))} to {folder}", err=True)


@main.command("retrieve")
@click.argument("prompt", required=False)
@click.option("--images", "images", required=True, metavar="DIR", help="Folder of candidate pictures.")
@click.option("-k", "k", type=click.IntRange(1, 1000), default=9, show_default=True, help="How many to show.")
@click.option("-o", "--output", "output", default=None, type=click.Path(), help="Contact sheet PNG to write.")
@click.option("--query-image", default=None, metavar="FILE", help="Rank by similarity to this picture instead.")
@click.option("--clip-model", default="ViT-B-32", show_default=True, help="open_clip architecture or .json config.")
@click.option("--clip-pretrained", default="laion2b_s34b_b79k", show_default=True, help="open_clip pretrained tag.")
@click.option("--clip-checkpoint", default="", help="Local CLIP weights (.pt or .safetensors).")
@click.option("--clip-dir", default="", metavar="DIR", help="A model folder written by finetune-clip.")
@click.option("--cache-dir", default=None, help="Embedding cache folder (default ~/.cache/saypaint/clip-embeddings).")
@click.option("--json", "as_json", is_flag=True, help="Print the ranking as JSON.")
@device_option
@friendly
def retrieve_cmd(prompt, images, k, output, query_image, clip_model, clip_pretrained, clip_checkpoint, clip_dir,
                 cache_dir, as_json, device):
    """Rank the pictures of --images for PROMPT (or --query-image) with CLIP; write a contact sheet."""
    from saypaint.compiler.clip.config import ClipOptions
    from saypaint.compiler.clip.retrieve import contact_sheet, list_images, rank, ranking_json
    from saypaint.job.mcapio import atomic_write
    from saypaint.job.pictures import png_bytes
    from saypaint.passes import resolve_device

    if not prompt and not query_image:
        raise SaypaintError("retrieve needs a prompt or --query-image",
                            'write saypaint retrieve "a sentence" --images DIR')
    if prompt is not None and not prompt.strip():
        raise SaypaintError("the prompt is empty", "write the sentence to search for")
    out = Path(output) if output else None
    if out is not None:
        check_output_path(out, ".png")
    files = list_images(Path(images))
    query = _input_file(query_image) if query_image else None
    where = resolve_device(device)
    clip = ClipOptions(clip_model, clip_pretrained, clip_checkpoint, clip_dir).clip(where)
    with deterministic(where):
        r = rank(clip, files, prompt=prompt, query_image=query, cache_dir=Path(cache_dir) if cache_dir else None)
    if out is not None:
        import numpy as np
        sheet = contact_sheet(r, k, prompt or f"like {Path(query_image).name}")
        atomic_write(out, png_bytes(np.asarray(sheet)))
    if as_json:
        click.echo(ranking_json(r, k))
    else:
        for i, (p, s) in enumerate(zip(r.paths[:k], r.scores[:k])):
            click.echo(f"{i + 1:>3}. {s:.4f}  {p}")
        click.echo(f"{r.hits} embeddings from the cache, {r.misses} computed", err=True)


@main.command("view")
@click.argument("job_path", metavar="JOB")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to serve on (localhost by default).")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="WebSocket port (0: any free one).")
@click.option("--speed", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True,
              help="Playback speed over the robot's clock (1: real time).")
@click.option("--once", is_flag=True, help="Play the job once, then stop (default: loop until Ctrl-C).")
@click.option("--mesh-dir", "mesh_dirs", multiple=True, type=click.Path(file_okay=False, exists=True),
              metavar="DIR", help="Folder whose sub-folders resolve package:// mesh URIs (repeatable).")
@friendly
def view_cmd(job_path, host, port, speed, once, mesh_dirs):
    """Stream JOB live to Foxglove: strokes, the nozzle and the arm over the robot's clock, the sim's time-lapse.

    Open Foxglove and connect to the WebSocket address printed; the robot's meshes come through
    the server's asset handler.
    """
    from saypaint.cli.live_view import serve

    def ready(bound):
        click.echo(f"serving {Path(job_path).name} on ws://{host}:{bound} (Foxglove: Open connection); "
                   "Ctrl-C stops", err=True)

    try:
        serve(_input_file(job_path), host=host, port=port, speed=speed, loop=not once,
              mesh_dirs=[Path(d) for d in mesh_dirs], on_ready=ready)
    except KeyboardInterrupt:
        click.echo("stopped", err=True)


@main.command("verify")
@click.argument("job_path", metavar="JOB")
@click.argument("programs", nargs=-1, metavar="[PROGRAM]...")
@click.option("--robot", default=None, metavar="NAME|FILE",
              help="Robot whose limits to check against: ur3, ur5, ur10, panda or a .urdf file "
                   "(default: the job's robot, loaded from example-robot-data).")
@click.option("--acceleration-limit", type=click.FloatRange(min=0, min_open=True),
              default=MachineConfig.acceleration_limit, show_default=True,
              help="Joint acceleration limit (rad/s²); URDFs carry none.")
@friendly
def verify_cmd(job_path, programs, robot, acceleration_limit):
    """Check JOB (and exported PROGRAM files) against the robot's and the cap's limits.

    The limits come from the robot model saypaint loads itself, never from the job. Exit status 0
    when everything holds; 1 listing every violation.
    """
    from saypaint.backends.verify import verify
    from saypaint.job.mcapio import read_job

    job = read_job(_input_file(job_path))
    problems = verify(job, [_input_file(p) for p in programs], robot=robot, acceleration_limit=acceleration_limit)
    if problems:
        for p in problems:
            click.echo(f"violation: {p}")
        click.echo(f"{len(problems)} violation(s)", err=True)
        sys.exit(1)
    checked = ["trajectory" if job.trajectory is not None else None,
               "joint trajectory" if job.joint_trajectory is not None else None] + [Path(p).name for p in programs]
    click.echo(f"ok: {', '.join(c for c in checked if c) or 'nothing to check'}")

