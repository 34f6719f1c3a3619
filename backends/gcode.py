"""``gcode`` back end: the nozzle trajectory for an XYZ gantry or plotter carrying the spray can.

Millimetres and mm/min at this edge (G21, G90). The path is cut into as few G1 moves as keep
within ``tolerance_mm`` of the trajectory (gcode_paths.py), each at the feed that takes the time
the trajectory takes, so the controller's planner gets few enough lines a second (``planner_lines_s``)
at the job's speeds; standing still is a G4 dwell in the unit the dialect reads. X, Y are canvas
coordinates, Z the standoff. The valve switches at the sample nearest its command time (the
valve's latency already applied): M-code lines, or on GRBL the S word of the moves themselves.
Each stretch of spraying is announced by a comment naming its stroke and first sample (the
progress a stopped job is resumed from). A can change is M0 (pause for the operator) with the
can's name in a comment; with a tool of
several slots the comment names the slot too, and ``T<n>`` selects slot n. The dialect is the
job's machine's controller (``--set machine.controller=grbl``; a job for an arm is written for the
generic one); the machine step gave the motion model that controller's limits, and a job timed
faster than they allow is refused.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from saypaint.backends.gcode_dialects import DIALECTS, Dialect
from saypaint.backends.gcode_paths import deviation, peak_line_rate, simplify, still_steps
from saypaint.backends.program_text import gcode_comment
from saypaint.backends.programs import fmt, load_text, moving_samples, spray_starts, tool_events, valve_commands
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Machine
from saypaint.options import check_range, option
from saypaint.passes import PassContext
from saypaint.robot.machine import MachineConfig, job_machine

# One line of G-code words (a letter and a number each), such as "M3 S1000" or "M106 P1 S255".
_GCODE_LINE = re.compile(r"[A-Za-z][+-]?[0-9]*\.?[0-9]*( +[A-Za-z][+-]?[0-9]*\.?[0-9]*)*")
_S_WORD = re.compile(r"S[0-9]+(\.[0-9]+)?")


@dataclass(frozen=True)
class GcodeConfig:
    spray_on: str = option("", "G-code that opens the valve (default: the dialect's: M3 S1000; grbl: the S word "
                               "S1000; marlin: M106 S255)")
    spray_off: str = option("", "G-code that closes it (default: M5; grbl: S0; marlin: M107)")
    tolerance_mm: float = option(0.1, "farthest the G-code path may pass from the trajectory (mm): the moves "
                                      "are as few as keep within it")

    def __post_init__(self):
        check_range("tolerance_mm", self.tolerance_mm, 0, 100, lo_open=True)
        for name in ("spray_on", "spray_off"):
            code = getattr(self, name)
            if code and (len(code) > 40 or not _GCODE_LINE.fullmatch(code)):
                raise SaypaintError(f"option '{name}' is {code[:40]!r}, not one line of G-code words",
                                    f"give letters with numbers only, e.g. --set {name}=M3 S1000")


@dataclass(frozen=True)
class Writer:
    """What one program is written for: the controller's dialect and limits, and the valve's codes."""

    dialect: Dialect
    machine: Machine
    on_code: str
    off_code: str


def writer(job: Job, cfg: GcodeConfig) -> Writer:
    """The job's machine's G-code controller (an arm's job: the generic one), with the valve codes
    checked against how that controller switches the valve."""
    machine = job_machine(job)
    if not machine.gcode:
        machine = MachineConfig(controller="generic").machine()
    dialect = DIALECTS[machine.controller]
    for name in ("spray_on", "spray_off"):
        code = getattr(cfg, name)
        if code and dialect.inline_spray and not _S_WORD.fullmatch(code):
            raise SaypaintError(f"option '{name}' is {code!r}, but on {dialect.name} the valve is the S word "
                                "of the moves", f"give an S word, e.g. --set {name}=S1000")
    return Writer(dialect, machine, cfg.spray_on or dialect.spray_on, cfg.spray_off or dialect.spray_off)


def check_timing_fits(job: Job, w: Writer) -> None:
    """Refuse a job timed faster than the machine can move: the controller would run it slower,
    and every stroke would get more paint than the fit asked for."""
    if job.motion is None:
        return
    for key, allowed, unit in (("max_velocity", w.machine.axis_velocity, "m/s"),
                               ("max_acceleration", w.machine.axis_acceleration, "m/s²")):
        timed = tuple(getattr(job.motion, key))
        if any(a > b * (1 + 1e-6) for a, b in zip(timed, allowed)):
            want = ",".join(f"{v:g}" for v in allowed)
            raise SaypaintError(
                f"the job was timed for {key.replace('max_', '')} up to {','.join(f'{v:g}' for v in timed)} {unit}, "
                f"more than the {w.dialect.name} controller's {want} {unit}",
                f"compile with --set machine.controller={w.dialect.name} (the timing then follows its limits), "
                f"or --set motion.{key}={want}")


def _mm(v: float) -> str:
    return f"{float(v) * 1000:.3f}"


def program_lines(t: np.ndarray, pos: np.ndarray, keep: np.ndarray, dialect: Dialect) -> list[tuple[int, str, bool]]:
    """(start sample, text, is a move) per line between consecutive kept samples: G1 at the feed
    that takes the line's time, or a dwell where the nozzle stands still."""
    a, b = keep[:-1], keep[1:]
    d = np.linalg.norm(pos[b] - pos[a], axis=1)
    dt = t[b] - t[a]
    feed = (d / np.maximum(dt, 1e-12) * 60_000.0).tolist()
    mm = (pos[b] * 1000.0).tolist()
    out = []
    for k, still, p, f, w in zip(a.tolist(), (d < 1e-7).tolist(), mm, feed, dt.tolist()):
        if still:
            out.append((k, dialect.dwell(w), False))
        else:
            out.append((k, "G1 X%.3f Y%.3f Z%.3f F%.1f" % (p[0], p[1], p[2], f), True))
    return out


PROGRESS = -3
"""The events' order key of a progress comment (before a load, a slot and the valve at its sample);
the path is not broken for it."""


def _events(job: Job, w: Writer, t: np.ndarray) -> list[tuple[int, int, str, bool]]:
    """(sample, order, code, is a valve S word) for each valve command and can load, at the
    written sample nearest its time."""
    tr = job.trajectory
    limit = w.dialect.max_line_chars - len("M0 (load a full spray can 99: )")
    out = []

    def nearest(time: float) -> int:
        k = int(np.searchsorted(t, time))
        return k if k == 0 or (k < len(t) and t[k] - time < time - t[k - 1]) else k - 1

    tool = tool_events(tr)
    slotted = tr.slot is not None
    limit -= len(" into slot 99") if slotted else 0
    for time, slot, p in tool.loads:
        text = load_text(job.palette, p, slot, slotted, lambda name: gcode_comment(name, limit), time in tool.full)
        out.append((nearest(time), -2, f"M0 ({text[0].lower()}{text[1:]})", False))
    if slotted:
        out += [(nearest(time), -1, f"T{slot + 1}", False) for time, slot in tool.selects]
    for time, on in valve_commands(tr):
        out.append((nearest(time), 0, w.on_code if on else w.off_code, w.dialect.inline_spray))
    out += [(nearest(time), PROGRESS, f"(stroke {stroke}, sample {k})", False) for time, k, stroke in spray_starts(tr)]
    return sorted(out, key=lambda e: (e[0], e[1]))


def gcode_program(job: Job, cfg: GcodeConfig) -> tuple[bytes, dict]:
    """The program and its figures: moves, the peak line rate and the largest path deviation."""
    tr = job.trajectory
    w = writer(job, cfg)
    dialect = w.dialect
    idx = moving_samples(tr.position, tr.spray, tr.paint)
    t, pos = tr.t[idx], tr.position[idx]
    events = _events(job, w, t)
    still = still_steps(pos)
    starts_or_stops = np.flatnonzero(still[1:] != still[:-1]) + 1     # samples where standing still begins or ends
    breaks = np.r_[[e[0] for e in events if e[1] != PROGRESS], starts_or_stops].astype(np.int64)
    keep = simplify(pos, breaks, cfg.tolerance_mm * 1e-3)
    lines = program_lines(t, pos, keep, dialect)
    moves = [k for k, _, move in lines if move]
    figures = {"moves": len(moves), "lines_per_s": peak_line_rate(t[moves]) if moves else 0.0,
               "deviation_mm": deviation(pos, keep) * 1000.0}
    header = gcode_comment(f"saypaint {dialect.name}: {len(lines)} moves, {fmt(tr.duration_s)} s, canvas "
                           f"{fmt(job.canvas.width_m)} x {fmt(job.canvas.height_m)} m", dialect.max_line_chars - 2)
    out = [f"({header})", "G21", "G90"]
    out += ["M3 S0"] if dialect.inline_spray else [w.off_code]
    p0 = pos[0]
    out.append(f"G0 X{_mm(p0[0])} Y{_mm(p0[1])} Z{_mm(p0[2])}")
    e = 0
    for k, text, move in lines:
        s_word = ""
        while e < len(events) and events[e][0] <= k:
            _, _, code, inline = events[e]
            if inline and move:
                s_word = code                     # laser mode: the S word rides on the move, no stop
            else:
                out.append(code)
            e += 1
        out.append(f"{text} {s_word}" if s_word else text)
    out += [ev[2] for ev in events[e:]]
    out += [w.off_code, *dialect.end]
    return ("\n".join(out) + "\n").encode(), figures


def gcode_backend(job: Job, cfg: GcodeConfig, ctx: PassContext):
    """XYZ gantry / plotter G-code (generic, GRBL, Marlin): G1 moves within a tolerance, feeds from the timing."""
    w = writer(job, cfg)
    check_timing_fits(job, w)
    data, fig = gcode_program(job, cfg)
    ctx.log(f"G-code ({w.dialect.name}): {len(data.splitlines())} lines, {fig['moves']} moves, at most "
            f"{fig['lines_per_s']:.0f} moves/s, path within {fig['deviation_mm']:.3f} mm of the trajectory")
    if w.machine.planner_lines_s is not None and fig["lines_per_s"] > w.machine.planner_lines_s:
        ctx.log(f"{fig['lines_per_s']:.0f} moves/s is more than the planner's {w.machine.planner_lines_s:g}: raise "
                "--set gcode.tolerance_mm or slow the job (--set motion.max_velocity=…)", "warning")
    return job, {"program.gcode": data}
