"""Timing figures of `saypaint inspect`, and a lower bound on how long the plan can take.

The bound holds for any motion that obeys the time pass's model (the same centreline points, cut
into the same pieces at cusps where the nozzle stops, the same standoffs and bounds, at full rather
than margined velocity and acceleration), so duration / bound says how much the timing and the can
changes leave on the table. Its terms:
* paint: each stroke's pieces (cut at its cusps, where the time pass stops, or turns with the
  valve shut) as fast as the paint speed Q / (h·w), the axis velocity bounds and the acceleration
  box allow — the box shared between speeding up along the path and bending round it
  (``analysis.path_speed``) — and each turn as fast as x and y can swap one piece's exit velocity
  for the next one's entry velocity and come back to the cusp; a dot is its dwell;
* travel: between consecutive strokes the slowest axis — x and y a double integrator between the
  velocities the strokes are left and entered with, no faster than their ends allow
  (``time.axis_times.axis_gap_time``), at a can change also coming to rest on the way
  (``axis_rest_gap_time``); z rises to the safe standoff (``retract_m`` above the higher
  standoff), stands still at the top, and comes back down; at a can change all three stand still
  at one moment, the leg to rest the slowest axis's and the leg on too (``analysis.common_rest``);
* the job's ends: the wait for the valve and z coming down from rest at the safe standoff before
  the first stroke, coming to rest and z back up after the last;
* both together (the bound uses this): every stroke's entry and exit speed is chosen from
  SPEED_CELLS cells by dynamic programming — ending slower shortens a U-turn but costs braking
  while spraying, so the two take ``end_speed_tradeoff_s`` more together than apart;
* can changes: the fewest any order that keeps the picture needs × can_change_s — the true minimum
  when an exhaustive search proves it within EXACT_MAX_STATES states a level or the bound meets the
  plan's count, else the lower bound from pairs and triples of paints (``analysis.changes``);
  ``fewest_paint_changes_proven`` says which. With a tool of several slots, each can beyond the
  slots' number is swapped in from the rack once (``fewest_can_swaps``), and a switch to a
  loaded slot happens on the way, its travel taking at least ``slot_switch_s`` (``order.slots``).
For an arm's job whose valve-shut moves were re-timed at the joint limits (``arm.travel=joints``),
the bound is the joints' own instead (``analysis.joint_bound``), and the nozzle model's is kept as
``duration_lower_bound_nozzle_model_s``.
``duration_lower_bound_plain_s`` is the textbook bound — paint length / paint speed, per-axis
distance / velocity bound — which ignores acceleration and so cannot be reached on curved strokes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from saypaint.compiler.analysis.changes import batch_bounds
from saypaint.compiler.analysis.common_rest import SecondLeg, common_rest_time
from saypaint.compiler.analysis.joint_bound import joint_travel_bound
from saypaint.compiler.analysis.path_speed import piece_steps, pieces_time_bounds
from saypaint.compiler.analysis.precedence import job_precedence
from saypaint.compiler.analysis.rest_times import axis_rest_gap_time
from saypaint.compiler.order.batches import fewest_batches_exact
from saypaint.compiler.order.metrics import sequence_ends, stroke_paints
from saypaint.compiler.order.slots import fewest_swaps, plan_schedule, schedule_of
from saypaint.compiler.time.axis_moves import sync_time
from saypaint.compiler.time.nozzle_paths import Dwell
from saypaint.compiler.time.trajectory import pieces_of, stroke_cans
from saypaint.job.ir import Job
from saypaint.physics import curvature, spray
from saypaint.physics.axis_times import axis_gap_time
from saypaint.run.workers import ordered_map

if TYPE_CHECKING:
    from saypaint.compiler.order.plan import Precedence


EXACT_MAX_STATES = 2000   # states a level the exhaustive change search may hold (twice the order pass's)


def fewest_changes_for(prec: Precedence, paints: np.ndarray, order: np.ndarray | None) -> tuple[int, bool]:
    """Fewest can changes any order respecting ``prec`` needs, and whether that is the proven
    minimum. Cheapest first: the paint-pair bound (``analysis.changes``), the proven minimum when the
    plan's ``order`` meets it; else an exhaustive search (``order.batches.fewest_batches_exact``, the
    order as the one to beat) that settles the minimum within EXACT_MAX_STATES states a level —
    typical of 256-stroke jobs, rare at 1024 strokes, where it gives up within a second; else the
    bound with every triple of paints too (seconds at 1024 strokes), proven when the order meets it."""
    from saypaint.compiler.order.plan import respects
    succ = prec.lists(0)
    bounds = batch_bounds(succ, paints)
    bound = max(next(bounds) - 1, 0)
    found = None if order is None or not respects(order, prec) else \
        int(np.count_nonzero(paints[order][1:] != paints[order][:-1]))
    if found is not None:
        if found <= bound:
            return bound, True
        minimum, _ = fewest_batches_exact(succ, prec.edges, paints, upper=found + 1, max_states=EXACT_MAX_STATES)
        if minimum is not None:
            return minimum - 1, True
    for tighter in bounds:
        bound = max(tighter - 1, 0)
    return bound, found is not None and found <= bound


def fewest_paint_changes(job: Job) -> tuple[int, bool]:
    """Fewest can changes for the job's strokes under the order pass's precedences, and whether
    it is the proven minimum (else a lower bound)."""
    return fewest_changes_for(job_precedence(job), stroke_paints(job.strokes),
                              None if job.plan is None else job.plan.order)


SPEED_CELLS = 12  # a stroke's entry and exit speed, 0 to the fastest there, is split into this many cells


@dataclass
class StrokeEnds:
    """Per stroke, in its own direction: at its first and last point the fastest speed the nozzle
    can have there, the unit direction of travel, the standoff and dz per canvas metre; and
    ``table[i, a, b]``, the fewest seconds spraying it takes when entered no faster than the top of
    speed cell a and left no faster than the top of cell b (cell c: c/SPEED_CELLS to
    (c + 1)/SPEED_CELLS of that fastest speed)."""

    speed: np.ndarray     # (N, 2)
    tangent: np.ndarray   # (N, 2, 2)
    standoff: np.ndarray  # (N, 2)
    slope: np.ndarray     # (N, 2)
    table: np.ndarray     # (N, SPEED_CELLS, SPEED_CELLS)


def speed_levels() -> np.ndarray:
    return np.linspace(0.0, 1.0, SPEED_CELLS + 1)


ENDS_CHUNKS = 8         # strokes are bounded in this many interleaved chunks: a fixed count, so the
                        # figures do not depend on how many cores share them
ENDS_PARALLEL_MIN = 64  # fewer strokes are bounded in this process (starting workers costs more)


def stroke_ends(job: Job, grid_m: float, cusp_turns: bool = False, bend_tolerance: float = 0.0) -> StrokeEnds:
    """The strokes as the time pass flies them on a path grid of ``grid_m``, each in the direction
    the plan paints it (the grid, and so the cusps, run from where painting starts): pieces cut at
    cusps (bounded by ``analysis.path_speed``: at rest there, or with ``cusp_turns`` sprayed at
    speed up to the cusp and turned between the two velocities, ``turning_chain``), a dot a dwell
    on its spot. The figures are in the stroke's own direction (its first point first). Strokes are
    bounded in interleaved chunks, side by side in worker processes."""
    n, cells = len(job.strokes), SPEED_CELLS
    out = StrokeEnds(np.zeros((n, 2)), np.zeros((n, 2, 2)), np.zeros((n, 2)), np.zeros((n, 2)),
                     np.zeros((n, cells, cells)))
    reverse = np.zeros(n, dtype=bool)
    if job.plan is not None:
        reverse[job.plan.order] = job.plan.reverse
    chunks = [np.arange(k, n, ENDS_CHUNKS) for k in range(min(ENDS_CHUNKS, n))]
    tasks = [([(int(i), job.strokes[i], bool(reverse[i])) for i in idx], job.motion, grid_m, cusp_turns,
              bend_tolerance) for idx in chunks]
    workers = 0 if n >= ENDS_PARALLEL_MIN else 1
    for idx, part in zip(chunks, ordered_map(_chunk_ends, tasks, workers)):
        for name in ("speed", "tangent", "standoff", "slope", "table"):
            getattr(out, name)[idx] = getattr(part, name)
    return out


def _chunk_ends(task: tuple) -> StrokeEnds:
    """``stroke_ends`` of a chunk of (index, stroke, painted reversed) triples. Pure, for a worker
    process."""
    strokes, motion, grid_m, cusp_turns, bend_tolerance = task
    n, cells = len(strokes), SPEED_CELLS
    vmax, amax = np.array(motion.max_velocity), np.array(motion.max_acceleration)
    out = StrokeEnds(np.zeros((n, 2)), np.zeros((n, 2, 2)), np.zeros((n, 2)), np.zeros((n, 2)),
                     np.zeros((n, cells, cells)))
    pieces, owner, chains = [], [], {}
    flipped = np.zeros(n, dtype=bool)
    for i, (index, s, rev) in enumerate(strokes):
        items = pieces_of(index, s, rev, motion, grid_m, cusp_turns, bend_tolerance)
        if isinstance(items[0], Dwell):
            out.table[i] += items[0].duration
            out.standoff[i] = items[0].position[2]
            continue
        steps = [piece_steps(p.way, vmax, amax) for p in items]
        first, last = steps[0], steps[-1]
        out.speed[i] = first.end_speeds[0], last.end_speeds[1]
        out.tangent[i] = first.end_tangents[0], last.end_tangents[1]
        out.slope[i] = first.end_rise[0], last.end_rise[1]
        out.standoff[i] = items[0].way[0, 2], items[-1].way[-1, 2]
        flipped[i] = rev
        if cusp_turns and len(items) > 1:
            chains[i] = steps
            continue
        pieces += list(zip(items, steps))
        owner += [i] * len(items)
    tops = speed_levels()[1:]
    for free_start in (False, True):           # a cusp end is at rest: one speed, not a cell each
        for free_end in (False, True):
            group = [k for k, (p, _) in enumerate(pieces) if (p.free_start, p.free_end) == (free_start, free_end)]
            if not group:
                continue
            who = np.array([owner[k] for k in group])
            start = tops * out.speed[who, :1] if free_start else np.zeros((len(group), 1))
            end = tops * out.speed[who, 1:] if free_end else np.zeros((len(group), 1))
            times = pieces_time_bounds([pieces[k][1] for k in group], amax, start, end)
            np.add.at(out.table, who, times)      # (cells or 1) × (cells or 1), broadcast
    for i, steps in chains.items():
        out.table[i] = turning_chain(steps, vmax, amax, np.array(motion.travel_acceleration))
    # A stroke painted reversed was bounded in that direction: its figures back in its own.
    f = flipped
    out.speed[f], out.standoff[f] = out.speed[f][:, ::-1], out.standoff[f][:, ::-1]
    out.tangent[f], out.slope[f] = -out.tangent[f][:, ::-1], -out.slope[f][:, ::-1]
    out.table[f] = np.transpose(out.table[f], (0, 2, 1))
    return out


def turning_chain(steps: list, vmax: np.ndarray, amax: np.ndarray, turn_amax: np.ndarray | None = None) -> np.ndarray:
    """(cells, cells): the fewest seconds a stroke cut at cusps takes when the nozzle turns at
    each cusp with the valve shut, as the time pass does: each piece sprayed at its paint speed up
    to the cusp (its ends there in the top speed cell: slower would lay more paint), and each turn
    from the velocity one piece is left with to the one the next is entered with, at the same
    point — no motion within the axis bounds does it quicker than the first duration both x and y
    can make (``time.axis_moves.sync_time``), the duration the time pass's own turn takes, here at
    the top cell's lowest speed (a reversal is quicker the slower it starts). The
    turns accelerate at ``turn_amax`` (the valve shut), by default ``amax``; the chain's first
    entry and last exit cells stay free (the travel before and after chooses them)."""
    turn_amax = amax if turn_amax is None else turn_amax
    tops = speed_levels()[1:]
    speeds = np.array([st.end_speeds for st in steps])                       # (P, 2)
    tables = pieces_time_bounds(steps, amax, tops * speeds[:, :1], tops * speeds[:, 1:])
    slowest = speed_levels()[-2]                       # the top cell's lower edge: the turn's speeds at least this
    v_out = np.array([slowest * speeds[j, 1] * steps[j].end_tangents[1] for j in range(len(steps) - 1)])
    v_in = np.array([slowest * speeds[j + 1, 0] * steps[j + 1].end_tangents[0] for j in range(len(steps) - 1)])
    turns = sync_time(np.zeros_like(v_out), v_out, v_in, vmax[:2], turn_amax[:2], np.zeros(len(v_out)))
    top = SPEED_CELLS - 1
    total = tables[0]
    for j, turn_s in enumerate(turns.tolist()):
        total = (total[:, top] + turn_s)[:, None] + tables[j + 1][top][None, :]
    return total


def most_in_cell(rate, cell: int):
    """The most a velocity component that is ``rate`` at full speed can be at a speed in ``cell``."""
    levels = speed_levels()
    return np.where(rate >= 0, rate * levels[cell + 1], rate * levels[cell])


def job_ends(job: Job, ends: StrokeEnds) -> tuple[np.ndarray, np.ndarray]:
    """(cells,) each: the fewest seconds before the first stroke when it is entered in cell b — the
    wait for the valve, then z coming down from rest at the safe standoff (x and y may start
    anywhere) — and after the last stroke when it is left in cell a: coming to rest, z back up at
    the safe standoff."""
    first, last = job.plan.order[0], job.plan.order[-1]
    rev_first, rev_last = bool(job.plan.reverse[0]), bool(job.plan.reverse[-1])
    motion, traj = job.motion, job.trajectory
    amax, vmax = np.array(motion.travel_acceleration), np.array(motion.max_velocity)
    e_in, s_in = (1, -1.0) if rev_first else (0, 1.0)
    e_out, s_out = (0, -1.0) if rev_last else (1, 1.0)
    falling = -ends.slope[first, e_in] * s_in * ends.speed[first, e_in]
    rising = ends.slope[last, e_out] * s_out * ends.speed[last, e_out]
    wait = max(traj.valve_on_lead_s, 1.0 / traj.rate_hz)
    before, after = np.empty(SPEED_CELLS), np.empty(SPEED_CELLS)
    rest = np.zeros(1)
    for c in range(SPEED_CELLS):
        before[c] = wait + axis_gap_time(np.array([motion.retract_m]), rest, most_in_cell(np.array([falling]), c),
                                         vmax[2], amax[2])[0]
        least = np.abs(ends.tangent[last, e_out]) * ends.speed[last, e_out] * speed_levels()[c]
        after[c] = max(float(np.max(least / amax[:2])),
                       float(axis_gap_time(np.array([motion.retract_m]), most_in_cell(np.array([rising]), c), rest,
                                           vmax[2], amax[2])[0]))
    return before, after


def cell_range(rate, cell: int) -> tuple:
    """The least and most a velocity component that is ``rate`` at full speed can be in ``cell``."""
    levels = speed_levels()
    low, high = rate * levels[cell], rate * levels[cell + 1]
    return np.minimum(low, high), np.maximum(low, high)


def gap_tables(job: Job, ends: StrokeEnds) -> np.ndarray:
    """(gaps, cells, cells): per gap of the plan, the fewest seconds travelling it takes when the
    stroke before is left in speed cell a and the next entered in cell b — the slowest axis, x and
    y a double integrator between the end velocities (a component heading away first stops:
    ``axis_gap_time``; at a can change all of it comes to rest on the way, ``axis_rest_gap_time``),
    z rising to the safe standoff (``retract_m`` above the higher standoff), standing still at the
    top, and coming back down; at a can change x, y and z also rest at one moment, so the legs to
    rest and on are each as long as their slowest axis's (``analysis.common_rest``)."""
    order, rev = job.plan.order, job.plan.reverse
    cans = stroke_cans(job.strokes)
    motion = job.motion
    change = cans[order[:-1]] != cans[order[1:]]         # where the time pass changes cans
    schedule = plan_schedule(job.plan.slot, cans[order], motion.slots)
    switch = np.zeros(len(change), dtype=bool)
    if schedule is not None:                              # a loaded slot is switched to on the way
        switch = change & (np.array(schedule.event[1:]) != "swap")
        change = change & ~switch
    vmax, amax = np.array(motion.max_velocity), np.array(motion.travel_acceleration)
    start, end = sequence_ends(job.strokes, order, rev)
    out_end = np.where(rev, 0, 1)                  # which end of the stroke painting leaves from
    in_end = 1 - out_end
    sign = np.where(rev, -1.0, 1.0)
    a, b = order[:-1], order[1:]
    v_out, v_in = ends.speed[a, out_end[:-1]], ends.speed[b, in_end[1:]]
    t_out = ends.tangent[a, out_end[:-1]] * sign[:-1, None]
    t_in = ends.tangent[b, in_end[1:]] * sign[1:, None]
    gap = start[1:] - end[:-1]
    z_out, z_in = ends.standoff[a, out_end[:-1]], ends.standoff[b, in_end[1:]]
    safe = np.maximum(z_out, z_in) + motion.retract_m
    rising = ends.slope[a, out_end[:-1]] * sign[:-1] * v_out       # dz/dt leaving at full speed, upwards
    falling = -ends.slope[b, in_end[1:]] * sign[1:] * v_in         # dz/dt arriving at full speed, downwards
    out = np.empty((len(gap), SPEED_CELLS, SPEED_CELLS))
    rest = np.zeros(len(gap))
    for ca in range(SPEED_CELLS):
        for cb in range(SPEED_CELLS):
            times, legs = [], []
            for k in range(2):
                d = gap[:, k]
                ways = []
                for toward in (np.where(d < 0, -1.0, 1.0), np.where(d < 0, 1.0, -1.0)):
                    ways.append(axis_gap_time(np.abs(d), most_in_cell(t_out[:, k] * toward * v_out, ca),
                                              most_in_cell(t_in[:, k] * toward * v_in, cb), vmax[k], amax[k]))
                free = np.where(d == 0, np.minimum(*ways), ways[0])          # at d = 0 either way is towards
                if change.any():
                    toward = np.where(d < 0, -1.0, 1.0)[change]
                    leave = cell_range(t_out[change, k] * toward * v_out[change], ca)
                    arrive = cell_range(t_in[change, k] * toward * v_in[change], cb)
                    stopping = axis_rest_gap_time(np.abs(d[change]), leave, arrive, vmax[k], amax[k])
                    free[change] = np.maximum(free[change], stopping)
                    legs.append(SecondLeg(np.abs(d[change]), leave, arrive, vmax[k], amax[k]))
                times.append(free)
            z_up = axis_gap_time(safe - z_out, most_in_cell(rising, ca), rest, vmax[2], amax[2])
            z_down = axis_gap_time(safe - z_in, most_in_cell(falling, cb), rest, vmax[2], amax[2])
            times.append(z_up + z_down)
            out[:, ca, cb] = np.max(times, axis=0)
            if change.any():                 # x, y and z stand still together while the can is swapped
                out[change, ca, cb] = np.maximum(out[change, ca, cb], common_rest_time(legs, z_up[change],
                                                                                       z_down[change]))
    out[switch] = np.maximum(out[switch], motion.slot_switch_s)
    return out


def motion_bound(job: Job, ends: StrokeEnds) -> tuple[float, float, float]:
    """Fewest seconds the plan's spraying takes, its travelling takes, and both take together: each
    stroke's entry and exit speed cell chosen jointly by dynamic programming over the plan (ending
    a stroke slower shortens a U-turn after it but costs braking while spraying)."""
    order, rev = job.plan.order, job.plan.reverse
    if len(order) == 0:
        return 0.0, 0.0, 0.0
    strokes = ends.table[order]
    strokes[rev] = np.transpose(strokes[rev], (0, 2, 1))             # (entry cell, exit cell) when painted
    gaps = gap_tables(job, ends) if len(order) > 1 else np.zeros((0, SPEED_CELLS, SPEED_CELLS))
    before, after = job_ends(job, ends)
    best = (before[:, None] + strokes[0]).min(axis=0)               # by the exit cell of the stroke so far
    for k in range(1, len(order)):
        entry = (best[:, None] + gaps[k - 1]).min(axis=0)
        best = (entry[:, None] + strokes[k]).min(axis=0)
    travel = float(gaps.min(axis=(1, 2)).sum() + before.min() + after.min())
    return float(strokes.min(axis=(1, 2)).sum()), travel, float((best + after).min())


def plain_bound_s(job: Job, changes: int, change_s: float | None = None) -> float:
    """Paint length / paint speed (capped by the axis bounds) + per-axis distance / velocity bound
    (z: the lift and back) + fewest changes: no accelerations."""
    motion = job.motion
    vmax = np.array(motion.max_velocity)
    total = 0.0
    for s in job.strokes:
        pts = s.sample()
        d = np.diff(pts, axis=0)
        seg = np.linalg.norm(d, axis=1)
        if not np.any(seg > 1e-9):
            w = float(np.max(s.widths))
            total += spray.dwell_s(motion.flow_m3_s, float(spray.stroke_film(motion, s.opacity, w)), w)
            continue
        w = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(s.widths)), s.widths)
        with np.errstate(divide="ignore", invalid="ignore"):
            axis_speed = np.min(np.where(np.abs(d) > 0, vmax[:2] / np.abs(d / seg[:, None]), np.inf), axis=1)
        v = np.minimum(spray.paint_speed(motion, s.opacity, (w[1:] + w[:-1]) / 2, curvature.tightest_radius(s)),
                       axis_speed)
        total += float(np.sum(seg[seg > 0] / v[seg > 0]))
    start, end = sequence_ends(job.strokes, job.plan.order, job.plan.reverse)
    gap = np.abs(start[1:] - end[:-1])
    if len(gap):
        per_axis = np.column_stack([gap / vmax[:2], np.full(len(gap), 2 * motion.retract_m / vmax[2])])
        total += float(per_axis.max(axis=1).sum())
    return total + (changes * motion.can_change_s if change_s is None else change_s)


def trajectory_schedule(t) -> tuple[int, int]:
    """(swaps from the rack, slot switches) the trajectory makes: each change of can is a swap
    unless the tool holds the new can in another slot already."""
    loaded = np.flatnonzero(t.paint >= 0)
    if len(loaded) == 0:
        return 0, 0
    paint = t.paint[loaded]
    firsts = np.flatnonzero(np.r_[True, paint[1:] != paint[:-1]])
    if t.slot is None:
        return len(firsts) - 1, 0
    schedule = schedule_of(paint[firsts], t.slot[loaded][firsts])
    return schedule.swaps, schedule.switches


def change_bound_s(job: Job, fewest_changes: int) -> tuple[float, int]:
    """Least time any order stands still changing cans, and the fewest swaps: with one slot every
    change is a swap; with more, each can beyond the slots comes from the rack once, and a switch
    to a loaded slot happens on the way (its travel takes at least ``slot_switch_s``)."""
    motion = job.motion
    if motion.slots <= 1:
        return fewest_changes * motion.can_change_s, fewest_changes
    swaps = fewest_swaps(stroke_paints(job.strokes), motion.slots)
    return swaps * motion.can_change_s, swaps


def time_figures(job: Job) -> dict:
    t = job.trajectory
    if t is None or len(t.t) < 2:
        return {}
    dt = np.diff(t.t)
    spraying = float(dt[t.spray[:-1]].sum())
    changes = int(np.count_nonzero((t.paint[1:] != t.paint[:-1]) & (t.paint[:-1] >= 0)))
    out = {"paint_time_s": spraying, "travel_time_s": t.duration_s - spraying, "trajectory_paint_changes": changes}
    if job.plan is not None and job.motion is not None:
        motion = job.motion
        swaps, switches = trajectory_schedule(t)
        # Without a palette the time pass loads one can for everything (time_pass), so no changes.
        fewest, proven = fewest_paint_changes(job) if all(s.paint is not None for s in job.strokes) else (0, True)
        paint, travel, together = motion_bound(job, stroke_ends(job, t.path_grid_m, t.cusp_turns, t.bend_tolerance))
        change_s, fewest_swaps_ = change_bound_s(job, fewest)
        bound = together + change_s
        out["can_change_time_s"] = swaps * motion.can_change_s + switches * motion.slot_switch_s
        out["slots"] = motion.slots
        out["can_swaps"] = swaps
        out["slot_switches"] = switches
        out["fewest_paint_changes"] = fewest
        out["fewest_paint_changes_proven"] = proven
        out["fewest_can_swaps"] = fewest_swaps_
        out["paint_time_lower_bound_s"] = paint
        out["travel_time_lower_bound_s"] = travel
        out["end_speed_tradeoff_s"] = together - paint - travel
        out["duration_lower_bound_s"] = bound
        out["duration_over_bound"] = t.duration_s / bound if bound > 0 else None
        out["duration_lower_bound_plain_s"] = plain_bound_s(job, fewest, change_s)
        if travel_at_joint_limits(job):
            # The arm re-timed the valve-shut moves at its joint limits, which the nozzle model's
            # bound above does not know: the job's bound is the joints' own (analysis.joint_bound).
            out["duration_lower_bound_nozzle_model_s"] = bound
            joints = joint_travel_bound(job, *arm_limits(job), motion.slot_switch_s)
            # Standing still counts as it stands, but for the swaps: the fewest any order needs.
            least = joints["bound_s"] - swaps * motion.can_change_s + change_s
            out["valve_shut_time_s"] = joints["valve_shut_s"]
            out["valve_shut_lower_bound_s"] = joints["valve_shut_bound_s"]
            out["duration_lower_bound_s"] = least
            out["duration_over_bound"] = t.duration_s / least if least > 0 else None
    return out


def travel_at_joint_limits(job: Job) -> bool:
    """Whether the job's trajectory is the arm's, with its valve-shut moves re-timed at the joints'
    limits (the arm step's ``travel=joints``)."""
    jt, t = job.joint_trajectory, job.trajectory
    if jt is None or len(jt.t) != len(t.t):
        return False
    arm = next((p for p in reversed(job.provenance.passes) if p.name == "arm"), None)
    return arm is not None and arm.config.get("travel", "nozzle") == "joints"


def arm_limits(job: Job) -> tuple[np.ndarray, float]:
    """The joint velocity limits and the acceleration limit the job's machine trusts its arm with."""
    from saypaint.robot.ik import machine_arm
    from saypaint.robot.machine import job_machine
    machine = job_machine(job)
    robot, _ = machine_arm(machine)
    return robot.velocity_limit * machine.velocity_scale, machine.acceleration_limit
