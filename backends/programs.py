"""Robot program writers with fixed float formatting, so programs can be compared byte for byte.

SI units throughout (rad, rad/s, s); a format that wants other units converts here at its edge.
"""
from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from itertools import islice

import numpy as np

from saypaint.backends.program_text import csv_field, identifier, urscript_string
from saypaint.job.ir import JointTrajectory, Palette, Trajectory

FLOAT = "{:.6f}"


def fmt(x: float) -> str:
    s = FLOAT.format(float(x))
    return "0.000000" if s == "-0.000000" else s


TEXT_CHUNK = 1 << 16
"""Rows formatted, and program text encoded, this many at a time: a long job's text is never held
as one string beside its bytes."""


def rows(values: np.ndarray, sep: str = ",") -> list[str]:
    """Each row of a 2-D array as fixed 6-decimal text (one %-format per chunk of rows: fast for
    big jobs; a 6-decimal field is never followed by a digit, so "-0.000000" is always a whole field)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    out: list[str] = []
    template = sep.join(["%.6f"] * values.shape[1])
    for at in range(0, len(values), TEXT_CHUNK):
        part = values[at:at + TEXT_CHUNK]
        text = "\n".join([template] * len(part)) % tuple(part.ravel().tolist())
        out += text.replace("-0.000000", "0.000000").split("\n")
    return out


def encoded(head: str, lines: Iterable[str], sep: str, tail: str) -> bytes:
    """``head + sep.join(lines) + tail`` as UTF-8, ``lines`` taken and encoded a chunk at a time."""
    parts, first, lines = [head.encode()], True, iter(lines)
    while chunk := list(islice(lines, TEXT_CHUNK)):
        text = sep.join(chunk)
        parts.append((text if first else sep + text).encode())
        first = False
    parts.append(tail.encode())
    return b"".join(parts)


def moving_samples(*arrays: np.ndarray) -> np.ndarray:
    """Indices to write: every sample except those inside a run where nothing changes (a dwell, a
    can change). Times are explicit in every format, so dropping them changes no motion."""
    n = len(arrays[0])
    if n <= 2:
        return np.arange(n)
    same = np.ones(n - 1, dtype=bool)
    for a in arrays:
        a = np.asarray(a).reshape(n, -1)
        same &= np.all(a[1:] == a[:-1], axis=1)
    inner = np.zeros(n, dtype=bool)
    inner[1:-1] = same[:-1] & same[1:]
    return np.flatnonzero(~inner)


def valve_commands(traj: Trajectory) -> list[tuple[float, bool]]:
    """(command time, open?) for the valve: flow changes at each spray edge, commanded the valve's
    latency earlier (never before the trajectory starts)."""
    out = []
    s = np.r_[0, traj.spray.astype(np.int8)]   # the valve starts closed
    for i in np.flatnonzero(np.diff(s)):
        on = bool(traj.spray[i])
        lead = traj.valve_on_lead_s if on else traj.valve_off_lead_s
        out.append((max(float(traj.t[0]), float(traj.t[i]) - lead), on))
    return out


def spray_starts(traj: Trajectory) -> list[tuple[float, int, int]]:
    """(time, sample, stroke) where each stretch of spraying starts: the progress a program reports
    (a stroke turned at its cusps starts once per piece)."""
    on = traj.spray & (traj.stroke >= 0)
    first = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    return [(float(traj.t[k]), int(k), int(traj.stroke[k])) for k in first.tolist()]


def paint_loads(traj: Trajectory) -> list[tuple[float, int]]:
    """(time, can index) whenever a different can must be loaded."""
    paint = np.asarray(traj.paint)
    loaded = paint >= 0
    idx = np.flatnonzero(loaded)
    if len(idx) == 0:
        return []
    seq = paint[idx]
    change = np.r_[True, seq[1:] != seq[:-1]]
    return [(float(traj.t[i]), int(paint[i])) for i in idx[change]]


@dataclass(frozen=True)
class ToolEvents:
    """What a program tells the tool, from the trajectory: (time, slot, can) wherever a can must
    be put into a slot (every slot's first can at the job's start, before any motion; later ones
    where the tool is at rest for the swap), and (time, slot) wherever another slot is selected
    (the first at the start). A one-can tool has slot 0 only and no selections. ``full``: the
    times of the loads that put in a full can of a colour already used (where one runs out)."""

    loads: list[tuple[float, int, int]]
    selects: list[tuple[float, int]]
    full: frozenset[float] = frozenset()


def tool_events(traj: Trajectory) -> ToolEvents:
    idx = np.flatnonzero(np.asarray(traj.paint) >= 0)
    if len(idx) == 0:
        return ToolEvents([], [])
    paint = np.asarray(traj.paint)[idx]
    slot = np.zeros(len(idx), dtype=np.int64) if traj.slot is None else np.asarray(traj.slot)[idx]
    can = np.zeros(len(idx), dtype=np.int64) if traj.can is None else np.asarray(traj.can)[idx]
    firsts = np.flatnonzero(np.r_[True, (paint[1:] != paint[:-1]) | (slot[1:] != slot[:-1]) | (can[1:] != can[:-1])])
    start = float(traj.t[idx[0]])
    content: dict[int, tuple[int, int]] = {}
    seen: set[tuple[int, int]] = set()
    loads, selects, full = [], [], set()
    for k in firsts.tolist():
        when, s, p, c = float(traj.t[idx[k]]), int(slot[k]), int(paint[k]), int(can[k])
        if s not in content or content[s] != (p, c):
            at = start if s not in content else when
            loads.append((at, s, p))
            if c > 0 and (p, c) not in seen and at != start:
                full.add(at)
        seen.add((p, c))
        if traj.slot is not None and (not selects or selects[-1][1] != s):
            selects.append((start if not selects else when, s))
        content[s] = (p, c)
    return ToolEvents(sorted(loads, key=lambda e: e[0]), selects, frozenset(full))


def load_text(palette: Palette | None, can: int, slot: int, slotted: bool, clean, full: bool = False) -> str:
    """The operator's instruction for one load (slots counted from 1, as on the tool), the can's
    name made safe by ``clean`` for the program's format; ``full``: a full can, the last one of
    that colour having run out."""
    where = f" into slot {slot + 1}" if slotted else ""
    return f"Load {'a full ' if full else ''}spray can {can}{where}: {clean(can_label(palette, can))}"


def can_label(palette: Palette | None, index: int) -> str:
    """The can's name as the palette gives it (raw: each program format makes it safe itself)."""
    if palette is not None and 0 <= index < len(palette.paints):
        return palette.paints[index].name
    return f"can {index}"


@dataclass
class JointText:
    """The joint trajectory's moving samples formatted once, shared by every program writer."""

    keep: np.ndarray
    q: list[str]
    qd: list[str]
    qdd: list[str]


def joint_text(jt: JointTrajectory, traj: Trajectory) -> JointText:
    keep = moving_samples(jt.q, traj.spray, traj.paint)
    return JointText(keep, rows(jt.q[keep]), rows(jt.qd[keep]), rows(jt.qdd[keep]))


def joint_trajectory_json(jt: JointTrajectory, traj: Trajectory, text: JointText | None = None) -> bytes:
    """ROS ``trajectory_msgs/JointTrajectory`` field names (header, joint_names, points with
    positions, velocities, accelerations, effort, time_from_start {sec, nanosec}); standing-still
    runs keep their first and last points."""
    text = text or joint_text(jt, traj)
    ns = np.round(jt.t[text.keep] * 1e9).astype(np.int64).tolist()
    points = (f'{{"positions":[{a}],"velocities":[{b}],"accelerations":[{c}],"effort":[],'
              f'"time_from_start":{{"sec":{n // 1_000_000_000},"nanosec":{n % 1_000_000_000}}}}}'
              for a, b, c, n in zip(text.q, text.qd, text.qdd, ns))
    head = json.dumps({"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base"}, separators=(",", ":"))
    names = json.dumps(list(jt.joint_names), separators=(",", ":"))
    return encoded(f'{{"header":{head},"joint_names":{names},"points":[', points, ",", "]}\n")


def joint_trajectory_csv(jt: JointTrajectory, traj: Trajectory, text: JointText | None = None) -> bytes:
    """t, positions, velocities, accelerations, spray, paint; standing-still runs keep their ends."""
    text = text or joint_text(jt, traj)
    names = [csv_field(n) for n in jt.joint_names]
    head = ["t"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names] + \
        ["spray", "paint"]
    k = text.keep
    lines = (f"{t},{a},{b},{c},{s},{p}" for t, a, b, c, s, p in
             zip(rows(jt.t[k]), text.q, text.qd, text.qdd, traj.spray[k].astype(int).tolist(), traj.paint[k].tolist()))
    return encoded(",".join(head) + "\n", lines, "\n", "\n")


def already_ran(name: str, register: int) -> str:
    """The guard's words: the program ran to its end already (its progress register says so)."""
    return (f"{name} has already run to its end: output integer register {register} holds its last pose. "
            f"Painting it again doubles the film. To paint it on a fresh canvas, set the register to 0.")


def urscript(jt: JointTrajectory, traj: Trajectory, palette: Palette | None, output: int, name: str,
             text: JointText | None = None, opening: str | None = None, first_slot_output: int = 1,
             progress_register: int = 24, first_sample: int = 0) -> bytes:
    """URScript: movej to the start, then servoj at the control rate, set_digital_out for the valve
    (commanded its latency early), a blocking popup wherever a can must be loaded, and ``sleep``
    for any other time the arm stands still; ``opening``: a blocking popup before the start move
    (a station visit's: move the base first). With a tool of several slots, digital output
    ``first_slot_output + n`` selects slot n (the others off), and each popup names the slot.
    Before each pose the program writes the job's sample index of that pose (``first_sample`` +
    its index here) to ``progress_register``: the controller reports where a stopped job stopped.
    A program whose register already holds its last pose's index ran to its end: it halts at
    once (painting a finished job again doubles its film)."""
    dt = 1.0 / traj.rate_hz
    name = identifier(name)
    text = text or joint_text(jt, traj)
    last = first_sample + int(text.keep[-1])
    lines = [f"def {name}():", f"  # saypaint: {len(jt.t)} poses at {fmt(traj.rate_hz)} Hz, "
             f"{fmt(float(jt.t[-1] - jt.t[0]))} s", f"  set_digital_out({output}, False)"]
    if opening is not None:
        lines.append(f'  popup("{urscript_string(opening, 200)}", title="saypaint", blocking=True)')
    lines += [f"  if read_output_integer_register({progress_register}) == {last}:",
              f'    popup("{urscript_string(already_ran(name, progress_register), 200)}", title="saypaint", '
              "blocking=True)", "    halt", "  end"]
    lines.append("  movej([" + ", ".join(fmt(v) for v in jt.q[0]) + "], a=1.0, v=0.5)")
    events = [(t, 0, f"  set_digital_out({output}, {'True' if on else 'False'})") for t, on in valve_commands(traj)]
    tool = tool_events(traj)
    slotted = traj.slot is not None
    for t, s, p in tool.loads:
        events.append((t, -2, f'  popup("{load_text(palette, p, s, slotted, urscript_string, t in tool.full)}", '
                              f'title="saypaint", blocking=True)'))
    for k, (t, s) in enumerate(tool.selects):
        if k:
            events.append((t, -1, f"  set_digital_out({first_slot_output + tool.selects[k - 1][1]}, False)"))
        events.append((t, -1, f"  set_digital_out({first_slot_output + s}, True)"))
    events.sort(key=lambda e: (e[0], e[1]))
    keep = text.keep
    tail = f"], t={fmt(dt)}, lookahead_time=0.1, gain=300)"
    loads = {round(t, 9) for t, _, _ in tool.loads}
    times = jt.t[keep].tolist()

    def body():
        yield from lines
        e = 0
        for i, k in enumerate(keep.tolist()):
            while e < len(events) and events[e][0] <= times[i] + 1e-9:
                yield events[e][2]
                e += 1
            still = times[i] - times[i - 1] - dt if i else 0.0
            if still > 1e-9:                 # standing still: samples left out, or held (``hold_still``)
                waited = any(times[i - 1] - 1e-9 <= t <= times[i] + 1e-9 for t in loads)
                if not waited:  # a can change waits for the operator's popup instead
                    yield f"  sleep({fmt(still)})"
            yield f"  write_output_integer_register({progress_register}, {first_sample + k})"
            yield "  servoj([" + text.q[i].replace(",", ", ") + tail
        yield from (line for _, _, line in events[e:])
        yield from (f"  set_digital_out({output}, False)", "end", f"{name}()")
    return encoded("", body(), "\n", "\n")
