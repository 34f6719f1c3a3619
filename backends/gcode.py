"""``gcode`` back end: the nozzle trajectory for an XYZ gantry or plotter carrying the spray can.

Millimetres and mm/min at this edge (G21, G90): every control sample becomes a G1 move whose feed
rate reproduces the timed speed (the first move of a run and dwells use G4 pauses instead of a
zero feed); X, Y are canvas coordinates, Z the standoff. Spray on/off are M-codes (default M3/M5),
commanded at the sample the valve latency asks for; a can change is M0 (pause for the operator)
with the can's name in a comment.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.ir import Job
from saypaint.options import check_range, option
from saypaint.passes import PassContext

from .program_text import gcode_comment
from .programs import can_label, fmt, moving_samples, paint_loads, valve_commands

# One line of G-code words (a letter and a number each), such as "M3 S1000" or "M106 P1 S255".
_GCODE_LINE = re.compile(r"[A-Za-z][+-]?[0-9]*\.?[0-9]*( +[A-Za-z][+-]?[0-9]*\.?[0-9]*)*")


@dataclass(frozen=True)
class GcodeConfig:
    spray_on: str = option("M3 S1000", "G-code that opens the spray valve")
    spray_off: str = option("M5", "G-code that closes it")
    decimate: int = option(1, "emit every n-th control sample (1: all; standing still is one G4 dwell)")

    def __post_init__(self):
        check_range("decimate", self.decimate, 1, 1000)
        for name in ("spray_on", "spray_off"):
            code = getattr(self, name)
            if len(code) > 40 or not _GCODE_LINE.fullmatch(code):
                raise SaypaintError(f"option '{name}' is {code[:40]!r}, not one line of G-code words",
                                    f"give letters with numbers only, e.g. --set {name}=M3 S1000")


def _mm(v: float) -> str:
    return f"{float(v) * 1000:.3f}"


def gcode_moves(t: np.ndarray, pos: np.ndarray) -> list[str]:
    """One line per step between consecutive samples: G1 at the feed that takes the step's time,
    or G4 (dwell) where the nozzle does not move."""
    d = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dt = np.diff(t)
    mm = (pos[1:] * 1000.0).tolist()
    feed = (d / np.maximum(dt, 1e-12) * 60_000.0).tolist()
    out = []
    for still, p, f, w in zip((d < 1e-7).tolist(), mm, feed, dt.tolist()):
        out.append("G4 P%.4f" % w if still else "G1 X%.3f Y%.3f Z%.3f F%.1f" % (p[0], p[1], p[2], f))
    return out


def gcode_program(job: Job, cfg: GcodeConfig) -> bytes:
    tr = job.trajectory
    moving = moving_samples(tr.position, tr.spray, tr.paint)
    idx = np.unique(np.r_[moving[::cfg.decimate], moving[-1]])
    events = [(t, 0, cfg.spray_on if on else cfg.spray_off) for t, on in valve_commands(tr)]
    for t, p in paint_loads(tr):
        events.append((t, -1, f"M0 (load spray can {p}: {gcode_comment(can_label(job.palette, p))})"))
    events.sort(key=lambda e: (e[0], e[1]))
    lines = [f"(saypaint: {len(idx)} moves, {fmt(tr.duration_s)} s, canvas {fmt(job.canvas.width_m)} x "
             f"{fmt(job.canvas.height_m)} m)", "G21", "G90", cfg.spray_off]
    p0 = tr.position[idx[0]]
    lines.append(f"G0 X{_mm(p0[0])} Y{_mm(p0[1])} Z{_mm(p0[2])}")
    moves = gcode_moves(tr.t[idx], tr.position[idx])
    e = 0
    for k, line in zip(idx[1:], moves):
        while e < len(events) and events[e][0] <= float(tr.t[k]) + 1e-9:
            lines.append(events[e][2])
            e += 1
        lines.append(line)
    lines += [ev[2] for ev in events[e:]] + [cfg.spray_off, "M2"]
    return ("\n".join(lines) + "\n").encode()


def gcode_backend(job: Job, cfg: GcodeConfig, ctx: PassContext):
    """XYZ gantry / plotter G-code: G1 moves with feed rates from the timing, spray as M-codes."""
    data = gcode_program(job, cfg)
    ctx.log(f"G-code: {len(data.splitlines())} lines")
    return job, {"program.gcode": data}
