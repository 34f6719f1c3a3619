"""``time`` pass: the plan becomes a timed nozzle trajectory sampled at the control rate.

Standoff from width. A spray cap makes a cone of full angle θ, so at standoff d it paints a spot of
diameter w = 2·d·tan(θ/2): d = w / (2·tan(θ/2)), clamped to [d_min, d_max]; a stroke whose width
needs a standoff outside that range by more than 0.5 % cannot be painted with this cap and is
reported (all of them in one error, with the range of widths the cap can make).

Flux model. The cap delivers paint at a volume flow Q (mL/s); sweeping a band of width w at speed v
lays Q / (v·w) of paint per unit area. To lay the target wet film h (µm), the nozzle may go at most
v_paint = Q / (h·w) along the canvas; slower lays more (which the simulated canvas shows).

Motion. Each stroke is sprayed along its centreline, time-parameterised by TOPPRA under the per-axis
velocity and acceleration bounds and ds/dt ≤ v_paint (``time.path_timing``), entered and left at the
fastest speed from which the stroke stays controllable, so the film is even from its first
millimetre and the spray switches at its ends instead of starting and stopping on the canvas
(which pools paint). At a cusp inside a stroke it turns with the valve shut (``cusps=turn``) or
stops there, spraying on (``cusps=stop``); bends too tight for the paint speed are rounded or
turned at (``time.nozzle_paths``); dots are a dwell laying the film over the spot. Between strokes
the nozzle travels spray off (``time.axis_moves``) at the motion model's travel acceleration: from
the velocity one stroke ends with to the velocity the next starts with, x and y each time-optimal
and synchronised, z rising to the safe standoff (``retract_m`` above the
higher of the two standoffs, stopping there) and coming down. A can change comes to rest at the
safe standoff (after braking, or where the next stroke's run-up starts: the quicker), waits
``can_change_s`` there, and starts again from rest; the job starts and ends at rest the same way.
With a tool of several slots, a change to a can already loaded is no stop: the tool selects its
slot on the way, the move lasting at least ``slot_switch_s`` (``order.slots`` says which changes
are swaps), and each sample records the slot selected. Where a can would run dry (``time.refills``), a full
one goes in at a can change, or the nozzle stops between two strokes as for a can change.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from saypaint.compiler.order.metrics import stroke_paints
from saypaint.compiler.order.slots import plan_schedule
from saypaint.compiler.time.axis_moves import Move, plan_moves, stopping_point
from saypaint.compiler.time.nozzle_paths import Dwell, stroke_pieces
from saypaint.compiler.time.path_timing import TimedPiece, prepare, timed_piece
from saypaint.compiler.time.refills import can_numbers, piece_volumes, plan_refills
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Motion, Trajectory
from saypaint.options import check_range, option
from saypaint.passes import PassContext
from saypaint.physics import curvature, spray
from saypaint.robot.machine import job_machine
from saypaint.run.workers import ordered_map


@dataclass(frozen=True)
class TimeConfig:
    valve_on_lead_s: float = option(0.04, "valve opening latency: programs command it this much earlier (s)")
    valve_off_lead_s: float = option(0.02, "valve closing latency: programs command it this much earlier (s)")
    rate_hz: float = option(125.0, "control rate the trajectory is sampled at (Hz)")
    grid_m: float = option(0.004, "TOPPRA grid spacing on gentle curves (m); finer where the path bends")
    cusps: Literal["stop", "turn"] = option("turn", "at a stroke's cusp: stop: stop there, spraying (extra paint "
                                            "round the cusp); turn: shut the valve and turn at the standoff, "
                                            "each side painted at speed (slower: the turn overshoots and comes "
                                            "back)")
    bend_tolerance: float = option(0.1, "largest sideways step off the fitted centreline, as a share of the "
                                   "stroke's width, that rounding a bend too tight for its paint speed may take "
                                   "(0: follow every bend, slowing down there and laying more paint)")
    workers: int = option(0, "processes solving TOPPRA pieces in parallel (0: one per CPU core); "
                          "the trajectory does not depend on it")

    def __post_init__(self):
        check_range("valve_on_lead_s", self.valve_on_lead_s, 0, 5)
        check_range("valve_off_lead_s", self.valve_off_lead_s, 0, 5)
        check_range("rate_hz", self.rate_hz, 1, 10000)
        check_range("grid_m", self.grid_m, 1e-4, 0.1)
        check_range("bend_tolerance", self.bend_tolerance, 0, 1)
        check_range("workers", self.workers, 0, 256)


@dataclass
class Segment:
    """A stretch of the trajectory: its duration and a sampler t ↦ (positions (N, 3), loaded paint,
    spray on?, stroke under the nozzle or −1), t from the segment's start; ``base``: where the
    arm's base moves from and to over it (stations), None where it stands."""

    duration: float
    sample: object
    base: tuple[np.ndarray, np.ndarray] | None = None


def smooth_step(u: np.ndarray) -> np.ndarray:
    """0 → 1 with zero velocity and acceleration at both ends (a minimum-jerk profile)."""
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def base_move(spot: np.ndarray, start: np.ndarray, end: np.ndarray, duration: float, paint: int) -> Segment:
    """The base moving between stations, valve shut, the arm holding still: the nozzle moves with
    the base, by the base's offset, over the canvas."""
    shift = np.r_[end - start, 0.0]

    def sample(t):
        n = len(t)
        along = smooth_step(np.asarray(t) / duration)
        return spot[None] + along[:, None] * shift[None], np.full(n, paint), np.zeros(n, dtype=bool), np.full(n, -1)
    return Segment(duration, sample, (np.asarray(start, dtype=float), np.asarray(end, dtype=float)))


def still(position: np.ndarray, duration: float, paint: int, stroke: int) -> Segment:
    """Standing at one spot: spraying a dot (stroke ≥ 0) or waiting (stroke −1)."""
    def sample(t):
        n = len(t)
        return np.repeat(position[None], n, 0), np.full(n, paint), np.full(n, stroke >= 0), np.full(n, stroke)
    return Segment(duration, sample)


def piece_segment(piece: TimedPiece, paint: int) -> Segment:
    def sample(t):
        n = len(t)
        return piece.sample(t), np.full(n, paint), np.ones(n, dtype=bool), np.full(n, piece.stroke)
    return Segment(piece.duration, sample)


def move_segment(move: Move, paint: int, then: int | None = None) -> Segment:
    """Travel with the valve shut; with ``then``, the tool selects that can's slot halfway."""
    def sample(t):
        n = len(t)
        cans = np.full(n, paint) if then is None else np.where(np.asarray(t) < move.duration / 2, paint, then)
        return move(t), cans, np.zeros(n, dtype=bool), np.full(n, -1)
    return Segment(move.duration, sample)


def check_widths(job: Job, motion: Motion) -> None:
    lo, hi = motion.min_standoff_m, motion.max_standoff_m
    bad = []
    for i, s in enumerate(job.strokes):
        d = motion.standoff(s.widths)
        if d.min() < lo * 0.995 or d.max() > hi * 1.005:
            bad.append(f"{i} ({s.widths.min() * 1000:.1f}–{s.widths.max() * 1000:.1f} mm)")
    if bad:
        w_lo, w_hi = motion.spot_width(lo), motion.spot_width(hi)
        more = f" and {len(bad) - 8} more" if len(bad) > 8 else ""
        raise SaypaintError(f"{len(bad)} stroke(s) are wider or narrower than the cap can spray: strokes "
                            f"{', '.join(bad[:8])}{more}; this cap ({math.degrees(motion.spray_angle_rad):g}° cone, "
                            f"standoff "
                            f"{lo:g}–{hi:g} m) paints widths {w_lo * 1000:.1f}–{w_hi * 1000:.1f} mm",
                            "change spray_angle_deg or the standoff range, or refit with widths in that range")


def stroke_points(stroke, reverse: bool, grid_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centreline points evenly spaced along the arc, half a grid step apart, and the width at each,
    in painting direction. Even spacing makes the turn between neighbours measure curvature, so only
    real cusps read as corners, and wiggles far smaller than a spray spot are not followed."""
    if stroke.kind == "polyline":
        pts = stroke.points
        widths = stroke.widths
    else:
        segments = max((len(stroke.points) - 1) // 3, 1)
        pts = stroke.sample(max(16, int(math.ceil(8 * stroke.length_m() / segments / grid_m))))
        widths = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(stroke.widths)), stroke.widths)
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        if arc[-1] > 0:
            at = np.linspace(0, arc[-1], max(2, int(math.ceil(2 * arc[-1] / grid_m)) + 1))
            pts = np.column_stack([np.interp(at, arc, pts[:, 0]), np.interp(at, arc, pts[:, 1])])
            widths = np.interp(at, arc, widths)
    return (pts[::-1], widths[::-1]) if reverse else (pts, widths)


def pieces_of(index: int, stroke, reverse: bool, motion: Motion, grid_m: float, turn_at_cusps: bool = False,
              bend_tolerance: float = 0.0) -> list:
    """What the nozzle does over one stroke in painting direction: a dwell (a dot) or the pieces
    between its cusps (``time.nozzle_paths``), bends rounded where the paint speed cannot hold
    them, by at most ``bend_tolerance`` of the width. The duration's lower bound (``analysis``)
    uses the same."""
    radius = curvature.tightest_radius(stroke)

    def speed(width):
        return spray.paint_speed(motion, stroke.opacity, width, radius)

    def dwell(width: float) -> float:
        return spray.dwell_s(motion.flow_m3_s, float(spray.stroke_film(motion, stroke.opacity, width)), width)

    return stroke_pieces(index, *stroke_points(stroke, reverse, grid_m), motion.standoff, speed, dwell, grid_m,
                         turn_at_cusps, spray.curve_acceleration(motion), bend_tolerance)


PARALLEL_MIN_RUNS = 16   # fewer can runs are timed in this process (starting workers costs more)


def time_run(args) -> list[list]:
    """One can's run of strokes, (index, stroke, reversed?) in painting order → per stroke its
    dwell or its TOPPRA-timed pieces. Pure, so runs can be timed in worker processes."""
    strokes, motion, cfg = args
    out = []
    for i, s, rev in strokes:
        items = pieces_of(i, s, rev, motion, cfg.grid_m, cfg.cusps == "turn", cfg.bend_tolerance)
        out.append([p if isinstance(p, Dwell) else timed_piece(p, i, motion.max_velocity, motion.max_acceleration,
                                                               cfg.grid_m, cfg.rate_hz) for p in items])
    return out


def stroke_cans(strokes) -> np.ndarray:
    """The can each stroke is sprayed from: its paint, or one can for all without a palette."""
    if all(s.paint is not None for s in strokes):
        return stroke_paints(strokes)
    return np.zeros(len(strokes), dtype=np.int64)


def can_runs(plan, paints: np.ndarray) -> list[list[tuple[int, bool]]]:
    """The plan split into runs of consecutive strokes with one paint (and, with stations, one visit)."""
    runs: list[list[tuple[int, bool]]] = []
    visit = plan.visit if plan.visit is not None else np.zeros(len(plan.order), dtype=np.int64)
    for k, (i, rev) in enumerate(zip(plan.order.tolist(), plan.reverse.tolist())):
        if not runs or paints[runs[-1][-1][0]] != paints[i] or visit[k] != visit[k - 1]:
            runs.append([])
        runs[-1].append((i, rev))
    return runs


def entry_state(items: list) -> tuple[np.ndarray, np.ndarray]:
    """Where and how fast a stroke is entered (a dot: at rest on its spot)."""
    first = items[0]
    return (first.position, np.zeros(3)) if isinstance(first, Dwell) else (first.start, first.start_velocity)


def exit_state(items: list) -> tuple[np.ndarray, np.ndarray]:
    last = items[-1]
    return (last.position, np.zeros(3)) if isinstance(last, Dwell) else (last.end, last.end_velocity)


def travel_plan(strokes: list[tuple[int, list]], motion: Motion, shifts: dict[int, np.ndarray] | None = None,
                switches: frozenset[int] = frozenset(), rests: frozenset[int] = frozenset(),
                least_shut_s: float = 0.0) -> list[list[Move]]:
    """Per gap before each stroke (paint, items) the moves that lead to it — from rest before the
    first stroke and after each can change — and, last, the move to rest after the final stroke.
    A can change stops at the safe standoff either where braking flat out after the last stroke
    ends or where the run-up to the next one starts, whichever makes the two moves quicker. Before
    stroke k in ``shifts`` the base moves by that offset while the nozzle rests, so the way on
    starts that much further along (the rest spot chosen the same way). Before stroke k in
    ``switches`` the tool selects another loaded slot on the way: no stop, the move lasting at
    least ``slot_switch_s``. Before stroke k in ``rests`` the nozzle comes to rest as for a can
    change (a full can of the same paint). A move between two strokes without a stop lasts at
    least ``least_shut_s``: the valve cannot shut and open again quicker. All moves found in one
    vectorised search."""
    amax = np.array(motion.travel_acceleration)
    shifts = shifts or {}
    legs = []        # (p0, v0, p1, v1, safe, gap, choice, least) — gap: before stroke k, or len for the end
    for k, (paint, items) in enumerate(strokes):
        p1, v1 = entry_state(items)
        if k == 0:
            safe = p1[2] + motion.retract_m
            rest = np.r_[stopping_point(p1[:2], -v1[:2], amax[:2]), safe]
            legs.append((rest, np.zeros(3), p1, v1, safe, k, 0, 0.0))
        elif (paint != strokes[k - 1][0] and k not in switches) or k in shifts or k in rests:
            p0, v0 = exit_state(strokes[k - 1][1])
            safe = max(p0[2], p1[2]) + motion.retract_m
            shift = np.r_[shifts.get(k, np.zeros(2)), 0.0]
            for choice, xy in enumerate((stopping_point(p0[:2], v0[:2], amax[:2]),
                                         stopping_point(p1[:2], -v1[:2], amax[:2]) - shift[:2])):
                rest = np.r_[xy, safe]
                legs += [(p0, v0, rest, np.zeros(3), safe, k, choice, 0.0),
                         (rest + shift, np.zeros(3), p1, v1, safe, k, choice, 0.0)]
        else:
            p0, v0 = exit_state(strokes[k - 1][1])
            turn = items[0].stroke == strokes[k - 1][1][-1].stroke     # a cusp's turn: no need to lift
            least = max(least_shut_s, motion.slot_switch_s if paint != strokes[k - 1][0] else 0.0)
            legs.append((p0, v0, p1, v1, max(p0[2], p1[2]) + (0.0 if turn else motion.retract_m), k, 0, least))
    p0, v0 = exit_state(strokes[-1][1])
    safe = p0[2] + motion.retract_m
    legs.append((p0, v0, np.r_[stopping_point(p0[:2], v0[:2], amax[:2]), safe], np.zeros(3), safe,
                 len(strokes), 0, 0.0))
    cols = list(zip(*legs))
    moves = plan_moves(np.array(cols[0]), np.array(cols[1]), np.array(cols[2]), np.array(cols[3]),
                       np.array(cols[4]), motion.max_velocity, motion.travel_acceleration, np.array(cols[7]))
    choices: list[dict[int, list[Move]]] = [{} for _ in range(len(strokes) + 1)]
    for move, gap, choice in zip(moves, cols[5], cols[6]):
        choices[gap].setdefault(choice, []).append(move)
    return [min(c.values(), key=lambda ms: sum(m.duration for m in ms)) for c in choices]


def shortest_shut(cfg: TimeConfig) -> float:
    """The shortest time the valve can be shut between two sprays: its open command, sent its
    latency early, must come after the close (sent the close's latency early), by one control
    period; one more period for the samples' rounding of the move."""
    return max(0.0, cfg.valve_on_lead_s - cfg.valve_off_lead_s) + 2.0 / cfg.rate_hz


def time_pass(job: Job, cfg: TimeConfig, ctx: PassContext) -> Job:
    """Plan → nozzle trajectory: standoff from width, TOPPRA under paint-speed and axis bounds, travel moves."""
    motion = job.motion
    check_widths(job, motion)
    paints = stroke_cans(job.strokes)
    runs = can_runs(job.plan, paints)
    prepare(motion.max_velocity, motion.max_acceleration)
    work = [([(i, job.strokes[i], rev) for i, rev in run], motion, cfg) for run in runs]
    solved = list(ctx.progress(ordered_map(time_run, work, cfg.workers, PARALLEL_MIN_RUNS), total=len(runs),
                               desc="time"))
    visit_of = dict(zip(job.plan.order.tolist(), (job.plan.visit if job.plan.visit is not None
                                                  else np.zeros(len(job.plan.order), dtype=np.int64)).tolist()))
    strokes = [(int(paints[run[0][0]]), items) for run, timed in zip(runs, solved) for items in timed]
    visits = [visit_of[run[0][0]] for run, timed in zip(runs, solved) for _ in timed]
    if cfg.cusps == "turn":                       # each piece between cusps is painted like a stroke
        visits = [v for (_, items), v in zip(strokes, visits) for _ in items]
        strokes = [(paint, [item]) for paint, items in strokes for item in items]
    base = base_offsets(job, visits)
    shifts = {k: base[k] - base[k - 1] for k in range(1, len(strokes)) if visits[k] != visits[k - 1]}
    schedule = plan_schedule(job.plan.slot, paints[job.plan.order], motion.slots) if job.strokes else None
    event = dict(zip(job.plan.order.tolist(), schedule.event)) if schedule is not None else {}
    switches = frozenset(k for k in range(1, len(strokes)) if strokes[k][0] != strokes[k - 1][0]
                         and event.get(strokes[k][1][0].stroke, "swap") != "swap")
    refills = plan_refills(np.array([p for p, _ in strokes]), np.array([items[0].stroke for _, items in strokes]),
                           piece_volumes([sum(item.duration for item in items) for _, items in strokes],
                                         motion.flow_m3_s, 1.0 / cfg.rate_hz),
                           {0} | {k for k in range(1, len(strokes))
                                  if strokes[k][0] != strokes[k - 1][0] and k not in switches},
                           job_machine(job).can_capacity_m3)
    moves = travel_plan(strokes, motion, shifts, switches, refills.between, shortest_shut(cfg))
    segments: list[Segment] = []
    full: list[tuple[int, int]] = []         # (segment index, paint): a full can goes in as it starts
    for k, (paint, items) in enumerate(strokes):
        before = moves[k]
        if k == 0:
            # Wait at rest where the run-up starts, spray off, long enough for the valve to open in time.
            segments.append(still(before[0](np.zeros(1))[0], max(cfg.valve_on_lead_s, 1.0 / cfg.rate_hz), paint, -1))
        elif len(before) == 2:   # a can change or a base move: come to rest, wait (the can swapped halfway), go
            old = strokes[k - 1][0]
            segments.append(move_segment(before[0], old))
            spot = before[1](np.zeros(1))[0] - np.r_[shifts.get(k, np.zeros(2)), 0.0]
            if paint != old or k in refills.between:   # a swap (or, at a base move, a switch) at rest
                half = (motion.slot_switch_s if k in switches else motion.can_change_s) / 2
                segments.append(still(spot, half, old, -1))
                if k in refills.between or k in refills.at_loads:
                    full.append((len(segments), paint))
                segments.append(still(spot, half, paint, -1))
            if k in shifts:
                a, b = job.plan.visits[visits[k - 1]], job.plan.visits[visits[k]]
                segments.append(base_move(spot, base[k - 1], base[k], job.stations.move_s(int(a), int(b)), paint))
        if k in switches and len(before) == 1:      # the slot switches on the way, halfway
            segments.append(move_segment(before[-1], strokes[k - 1][0], paint))
        else:
            segments.append(move_segment(before[-1], paint))
        for item in items:
            segments.append(still(item.position, item.duration, paint, item.stroke) if isinstance(item, Dwell)
                            else piece_segment(item, paint))
    segments.append(move_segment(moves[-1][0], strokes[-1][0]))
    traj = sample_segments(segments, cfg, base[0] if job.plan.visits is not None else None)
    if schedule is not None:
        traj = dataclasses.replace(traj, slot=sample_slots(traj.paint, schedule, paints[job.plan.order]))
    if full:
        starts = np.r_[0.0, np.cumsum([seg.duration for seg in segments])]
        traj = dataclasses.replace(traj, can=can_numbers(traj.t, traj.paint, [(starts[i], p) for i, p in full]))
        ctx.log(f"{refills.count} full can(s) put in where a can runs out ({job_machine(job).can_capacity_m3 * 1e6:g} "
                f"mL each): {len(refills.at_loads)} at can changes, {len(refills.between)} with a stop of their own")
    paint_time = float(np.count_nonzero(traj.spray)) / cfg.rate_hz
    share = speed_fidelity(job.strokes, motion, traj)
    if schedule is not None:
        changes = f"{schedule.swaps} can swaps, {schedule.switches} slot switches"
    else:
        changes = f"{sum(strokes[k][0] != strokes[k - 1][0] for k in range(1, len(strokes)))} can changes"
    moved = f", {len(shifts)} base moves" if shifts else ""
    ctx.log(f"trajectory {traj.duration_s:.1f} s ({paint_time:.1f} s spraying, {changes}{moved}) at "
            f"{cfg.rate_hz:g} Hz, {len(traj.t)} samples; {share * 100:.1f} % of the painted length within "
            f"±{SPEED_TOLERANCE * 100:.0f} % of its commanded speed")
    thick = [i for i, s in enumerate(job.strokes)
             if spray.wanted_film(motion, s.opacity)
             < spray.film_range(motion, float(s.widths.min()), curvature.tightest_radius(s))[0] * (1 - FIT_PRECISION)]
    if thick:
        ctx.log(f"{len(thick)} stroke(s) ask for a thinner film than the cap lays at their fastest (first: "
                f"{thick[:5]}): they get the thinnest it can, and so more paint than the fit wanted", "warning")
    return job.replace(trajectory=traj, joint_trajectory=None)


FIT_PRECISION = 1e-4
"""Relative slack for a fitted stroke's film against the cap's range: the fit keeps opacities in
single precision, so one at a bound may miss it by a few parts in a million."""

SPEED_TOLERANCE = 0.10
"""A painted stretch keeps its film when it moves within this fraction of its commanded speed."""


def commanded_speeds(strokes, motion: Motion, traj: Trajectory) -> np.ndarray:
    """The paint speed each spraying sample's stroke commands at that sample's spot width (the
    standoff sets the width), NaN elsewhere."""
    out = np.full(len(traj.t), np.nan)
    on = np.flatnonzero(traj.spray & (traj.stroke >= 0))
    width = motion.spot_width(traj.position[on, 2])
    opacity = np.array([s.opacity for s in strokes])[traj.stroke[on]]
    radius = np.array([curvature.tightest_radius(s) for s in strokes])[traj.stroke[on]]
    out[on] = spray.paint_speed(motion, opacity, width, radius)
    return out


def speed_fidelity(strokes, motion: Motion, traj: Trajectory) -> float:
    """The share of the painted length flown within ±SPEED_TOLERANCE of its commanded speed
    (between consecutive samples of one stroke; dots, which stand still by design, left out)."""
    want = commanded_speeds(strokes, motion, traj)
    step = np.linalg.norm(np.diff(traj.position[:, :2], axis=0), axis=1)
    speed = step / np.diff(traj.t)
    same = traj.spray[:-1] & traj.spray[1:] & (traj.stroke[:-1] == traj.stroke[1:]) & (traj.stroke[:-1] >= 0)
    if not same.any() or step[same].sum() == 0:
        return 1.0
    cmd = want[:-1][same]
    ok = np.abs(speed[same] - cmd) <= SPEED_TOLERANCE * cmd
    return float(step[same][ok].sum() / step[same].sum())


def sample_slots(paint: np.ndarray, schedule, cans: np.ndarray) -> np.ndarray:
    """The slot selected at each sample: each run of one can in the samples is one run of the
    plan's cans, sprayed from that run's slot."""
    firsts = np.flatnonzero(np.r_[True, cans[1:] != cans[:-1]])
    run = np.cumsum(np.r_[True, paint[1:] != paint[:-1]]) - 1
    return schedule.slot[firsts][np.minimum(run, len(firsts) - 1)]


def base_offsets(job: Job, visits: list[int]) -> list[np.ndarray]:
    """Per stroke, where the base stands (its station's offset; zeros without stations)."""
    if job.stations is None or job.plan.visits is None:
        return [np.zeros(2)] * len(visits)
    return [job.stations.offsets[job.plan.visits[v]] for v in visits]


def sample_segments(segments: list[Segment], cfg: TimeConfig, base: np.ndarray | None = None) -> Trajectory:
    """Sample every segment on one global clock at the control rate (strictly increasing times);
    with ``base`` (the first station's offset), where the base stands at each sample too."""
    dt = 1.0 / cfg.rate_hz
    ts, pos, spray, paint, stroke, offsets = [], [], [], [], [], []
    t0 = 0.0
    here = None if base is None else np.asarray(base, dtype=float)
    for seg in segments:
        n0 = int(math.ceil(t0 / dt - 1e-9))
        n1 = int(math.ceil((t0 + seg.duration) / dt - 1e-9))
        t = np.arange(n0, n1) * dt
        if len(t):
            p, pt, sp, st = seg.sample(t - t0)
            ts.append(t)
            pos.append(p)
            spray.append(sp)
            paint.append(pt)
            stroke.append(st)
            if here is not None:
                if seg.base is None:
                    offsets.append(np.repeat(here[None], len(t), 0))
                else:
                    along = smooth_step((t - t0) / seg.duration)
                    offsets.append(seg.base[0][None] + along[:, None] * (seg.base[1] - seg.base[0])[None])
        if here is not None and seg.base is not None:
            here = seg.base[1]
        t0 += seg.duration
    last = segments[-1]
    end_p, end_paint, _, _ = last.sample(np.array([last.duration]))
    ts.append(np.array([max(t0, (ts[-1][-1] + dt) if ts else 0.0)]))
    pos.append(end_p)
    spray.append(np.array([False]))
    paint.append(end_paint)
    stroke.append(np.array([-1]))
    if here is not None:
        offsets.append(here[None])
    return Trajectory(t=np.concatenate(ts), position=np.concatenate(pos), spray=np.concatenate(spray),
                      paint=np.concatenate(paint), rate_hz=cfg.rate_hz, stroke=np.concatenate(stroke),
                      valve_on_lead_s=cfg.valve_on_lead_s, valve_off_lead_s=cfg.valve_off_lead_s,
                      path_grid_m=cfg.grid_m, cusp_turns=cfg.cusps == "turn", bend_tolerance=cfg.bend_tolerance,
                      base_offset=np.concatenate(offsets) if here is not None else None)
