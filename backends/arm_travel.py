"""Travel at the arm's own limits: the valve-shut moves between sprayed pieces timed by the joints.

The time pass flies travel and turns under the controller's Cartesian bounds, the same everywhere
on the canvas, which is what the arm can follow at its worst pose. Once the path is solved:
* a turn at a cusp becomes a joint-space move: each joint its own time-optimal three-phase profile
  from the joint state the piece before leaves in to the one the next piece starts in, all
  synchronised on the first whole number of control periods they can make (the time pass's axis
  profiles, here per joint), kept where forward kinematics shows the nozzle clear of the canvas;
* any other move (travel between strokes, with its lift; a turn that would come too near) keeps
  its path and only its timing changes: the fastest parameterisation of the joint path under the
  joint velocity and acceleration limits, by a backward pass (the fastest speed at each grid point
  from which the end is still reachable) and a forward pass (accelerating flat out within it), on
  the samples' own grid, as in TOPP, entered and left at the pieces' speed, its top speed capped to
  fill whole control periods.
Every sprayed sample keeps its place along the path, only earlier. A move that stands still on the
way (a can swap) or switches slots keeps its timing, and so does one that would break a limit
where the arm's check differentiates across its ends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from saypaint.job.ir import Trajectory
from saypaint.robot.torques import derivatives

LIMIT_SHARES = (0.9, 1.0)
"""Of the joint limits, the share a re-timed move plans with: 0.9 leaves the arm's own check
(which differentiates the samples again) some room; a move whose ends are already sprayed near
the limits is planned with all of them, and the arm's check slows what still breaks one."""
TURNING_SHARE = 0.7
"""Of the acceleration limit, the share q''·ṡ² may take for a joint that turns round within a grid
step (its q'·s̈ term, left out there, takes the rest)."""
CAP_BISECTIONS = 50


@dataclass
class Retimed:
    traj: Trajectory
    q: np.ndarray
    moves: int
    before_s: float
    after_s: float


def least_shut_periods(traj: Trajectory) -> int:
    """The fewest control periods from a sprayed sample to the next with the valve shut between:
    the open command, sent its latency early, must come after the close (``valve_commands``)."""
    return int(math.floor(max(0.0, traj.valve_on_lead_s - traj.valve_off_lead_s) * traj.rate_hz + 1e-9)) + 2


def shut_moves(spray: np.ndarray, q: np.ndarray) -> list[tuple[int, int]]:
    """(p, r): runs of valve-shut samples strictly between sprayed samples p and r in which the
    arm never stands still."""
    n = len(spray)
    same = np.r_[np.all(q[1:] == q[:-1], axis=1), False]
    out = []
    edges = np.flatnonzero(np.diff(np.r_[0, (~spray).astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        p, r = a - 1, b
        if p < 0 or r >= n or r - p < 3 or same[p:r].any():
            continue
        out.append((int(p), int(r)))
    return out


def control_lines(q: np.ndarray, ds: float, vlim: np.ndarray, alim: float):
    """Along a joint path q(s) sampled every ``ds``: the most ṡ² each point allows on its own,
    and the joints' bounds on s̈ as lines in x = ṡ²: s̈ ≤ c − d·x and s̈ ≥ −c − d·x (per joint with
    a moving q')."""
    d1 = np.gradient(q, ds, axis=0)
    d2 = np.gradient(d1, ds, axis=0)
    # A joint whose q' changes sign within a grid step (it turns round there) bounds only ṡ²:
    # its q'·s̈ is small beside q''·ṡ², which may take TURNING_SHARE of its limit.
    moving = np.abs(d1) > np.maximum(2 * ds * np.abs(d2), 1e-9)
    safe = np.where(moving, d1, 1.0)
    c = np.where(moving, alim / np.abs(safe), np.inf)
    d = np.where(moving, d2 / safe, 0.0)
    speed = np.abs(d1) > 1e-9
    xmax = np.min(np.where(speed, (vlim / np.where(speed, np.abs(d1), 1.0)) ** 2, np.inf), axis=1)
    turning = ~moving & (np.abs(d2) > 1e-12)
    xmax = np.minimum(xmax, np.min(np.where(turning, TURNING_SHARE * alim / np.maximum(np.abs(d2), 1e-300), np.inf),
                                   axis=1))
    # Some s̈ must fit every joint's band: −c_j − d_j x ≤ c_l − d_l x for every pair.
    gap = d[:, :, None] - d[:, None, :]
    room = c[:, :, None] + c[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        pair = np.where((gap > 1e-12) & np.isfinite(room), room / np.where(gap > 1e-12, gap, 1.0), np.inf)
    xmax = np.minimum(xmax, pair.reshape(len(q), -1).min(axis=1))
    return xmax, c, d


def fastest_profile(q: np.ndarray, ds: float, vlim: np.ndarray, alim: float) -> np.ndarray | None:
    """ṡ² at each sample of the path for the fastest motion that leaves and arrives at ṡ = 1 (the
    path's own timing at its ends); None where that end speed cannot be held."""
    xmax, c, d = control_lines(q, ds, vlim, alim)
    n = len(q)
    if xmax[0] < 1.0 - 1e-9 or xmax[-1] < 1.0 - 1e-9:
        return None
    reach = np.empty(n)                  # backward: the most ṡ² from which ṡ = 1 at the end is reachable
    reach[-1] = 1.0
    for k in range(n - 2, -1, -1):
        slope = 1.0 - 2 * ds * d[k]
        rise = reach[k + 1] + 2 * ds * c[k]          # braking hardest: x + 2ds(−c − d x) ≤ reach[k+1]
        keep = 2 * ds * c[k]                         # and going on at all: x + 2ds(c − d x) ≥ 0
        with np.errstate(divide="ignore", invalid="ignore"):
            most = np.where(slope > 1e-12, rise / np.where(slope > 1e-12, slope, 1.0), np.inf)
            going = np.where(slope < -1e-12, keep / np.where(slope < -1e-12, -slope, 1.0), np.inf)
        reach[k] = min(xmax[k], float(most.min()), float(going.min()))
    if reach[0] < 1.0 - 1e-9:
        return None
    x = np.empty(n)
    x[0] = 1.0
    for k in range(n - 1):                           # forward: flat out, within what can still stop
        up = float(np.min(c[k] - d[k] * x[k]))
        x[k + 1] = max(0.0, min(reach[k + 1], x[k] + 2 * ds * up))
    if abs(x[-1] - 1.0) > 1e-6 or not np.all(x > 0):
        return None
    x[-1] = 1.0
    return x


def duration(x: np.ndarray, ds: float) -> float:
    r = np.sqrt(x)
    return float(np.sum(2 * ds / (r[1:] + r[:-1])))


def capped(x: np.ndarray, ds: float, target: float) -> np.ndarray:
    """The profile with its top speed lowered until it takes ``target`` (≥ its own duration)."""
    lo, hi = 1.0, float(x.max())
    for _ in range(CAP_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if duration(np.minimum(x, mid), ds) > target:
            lo = mid
        else:
            hi = mid
    return np.minimum(x, hi)


def within_limits(x: np.ndarray, q: np.ndarray, ds: float, vlim: np.ndarray, alim: float) -> bool:
    """Whether the profile keeps the joint limits at every grid point (s̈ constant between points)."""
    xmax, c, d = control_lines(q, ds, vlim, alim)
    u = np.diff(x) / (2 * ds)
    ok = x <= xmax * (1 + 1e-6)
    for part in (slice(0, -1), slice(1, None)):     # the interval's s̈ at both of its ends
        xs, cs, dsl = x[part], c[part], d[part]
        ok_u = np.all((u[:, None] <= cs - dsl * xs[:, None] + 1e-9) & (u[:, None] >= -cs - dsl * xs[:, None] - 1e-9),
                      axis=1)
        if not ok_u.all():
            return False
    return bool(ok.all())


def path_at(x: np.ndarray, ds: float, times: np.ndarray) -> np.ndarray:
    """The path parameter s (from 0) at each time of the profile (ṡ² linear in s between points)."""
    r = np.sqrt(x)
    t = np.r_[0.0, np.cumsum(2 * ds / (r[1:] + r[:-1]))]
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(x) - 2)
    tau = times - t[k]
    u = (x[k + 1] - x[k]) / (2 * ds)
    return np.minimum(k * ds + r[k] * tau + 0.5 * u * tau * tau, (len(x) - 1) * ds)


def path_retimed(traj: Trajectory, q: np.ndarray, p: int, r: int, vlim: np.ndarray, alim: float):
    """The move's inner samples (joints, nozzle) along its own path at the joint limits, or None."""
    from scipy.interpolate import CubicSpline
    dt, steps = 1.0 / traj.rate_hz, r - p
    x = next((x for share in LIMIT_SHARES
              if (x := fastest_profile(q[p:r + 1], dt, vlim * share, alim * share)) is not None), None)
    if x is None:
        return None
    periods = max(math.ceil(duration(x, dt) / dt - 1e-9), least_shut_periods(traj))
    while periods < steps:
        trial = capped(x, dt, periods * dt)
        if within_limits(trial, q[p:r + 1], dt, vlim, alim):
            s = path_at(trial, dt, np.arange(1, periods) * dt)
            grid = np.arange(steps + 1) * dt
            return CubicSpline(grid, q[p:r + 1], axis=0)(s), CubicSpline(grid, traj.position[p:r + 1], axis=0)(s)
        periods += 1
    return None


def end_velocity(q: np.ndarray, spray: np.ndarray, k: int, dt: float, side: int) -> np.ndarray | None:
    """The joints' velocity at sprayed sample k from the sprayed samples on one side of it (−1:
    before, +1: after): the piece's own, not the move's; second order where the piece has three
    samples there, first where it has two, None where it has one."""
    n = len(q)
    have = [0 <= k + j * side < n and bool(spray[k + j * side]) for j in (1, 2)]
    if have[0] and have[1]:
        return side * (-3 * q[k] + 4 * q[k + side] - q[k + 2 * side]) / (2 * dt)
    if have[0]:
        return side * (q[k + side] - q[k]) / dt
    return None


def joint_turns(traj: Trajectory, q: np.ndarray, moves: list[tuple[int, int]], vlim: np.ndarray, alim: float,
                height, clear_m: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Turns at cusps as joint-space moves: every joint its own time-optimal three-phase profile
    from the state the piece before leaves in to the one the next piece starts in, synchronised
    on the first whole number of control periods all can make; the nozzle where the joints put it
    (``height(joints, p)``: the nozzle's positions in the trajectory's frame, the base where it
    stands at sample p). Per move index, its inner samples (joints, nozzle), for those that are
    quicker so and keep the nozzle no nearer the canvas than ``clear_m`` (the lift) or than the
    pieces paint from. All moves are solved together."""
    from saypaint.compiler.time.axis_moves import AxisProfiles, cruise_speed, sync_time
    dt = 1.0 / traj.rate_hz
    share = LIMIT_SHARES[0]
    vmax, amax = vlim * share, np.full(len(vlim), alim * share)
    which, v0, v1 = [], [], []
    for k, (p, r) in enumerate(moves):
        a, b = end_velocity(q, traj.spray, p, dt, -1), end_velocity(q, traj.spray, r, dt, 1)
        if a is not None and b is not None and np.all(np.abs(a) <= vmax) and np.all(np.abs(b) <= vmax):
            which.append(k)
            v0.append(a)
            v1.append(b)
    if not which:
        return {}
    v0, v1 = np.array(v0), np.array(v1)
    p_of = np.array([moves[k][0] for k in which])
    r_of = np.array([moves[k][1] for k in which])
    d = q[r_of] - q[p_of]
    T = sync_time(d, v0, v1, vmax, amax, np.full(len(which), least_shut_periods(traj) * dt))
    for _ in range(8):                                 # onto the control clock
        whole = np.ceil(T / dt - 1e-9) * dt
        T = sync_time(d, v0, v1, vmax, amax, whole)
        if np.all(np.abs(T - whole) <= 1e-12):
            break
    periods = np.round(T / dt).astype(np.int64)
    ok = (np.abs(T - periods * dt) <= 1e-12) & (periods < r_of - p_of)
    vc = cruise_speed(d, T[:, None], v0, v1, vmax, amax)
    out = {}
    for g in np.flatnonzero(ok).tolist():
        p, r = int(p_of[g]), int(r_of[g])
        inner = AxisProfiles(q[p], v0[g], v1[g], vc[g], T[g], amax)(np.arange(1, periods[g]) * dt)[0]
        nozzle = height(inner, p)
        if len(inner) and nozzle[:, 2].min() >= min(clear_m, traj.position[p, 2], traj.position[r, 2]):
            out[which[g]] = (inner, nozzle)
    return out


def retime_travel(traj: Trajectory, q: np.ndarray, vlim: np.ndarray, alim: float, nozzle=None,
                  clear_m: float = 0.0) -> Retimed:
    """Every valve-shut move between sprayed samples timed at the joint limits: a turn at a cusp
    as a joint-space move where ``nozzle`` (joint samples → nozzle positions in the trajectory's
    frame) shows it ``clear_m`` clear of the canvas, any other along its own path."""
    dt = 1.0 / traj.rate_hz
    # Moves on the control clock with one can throughout (a slot switch on the way keeps its time).
    moves = [(p, r) for p, r in shut_moves(traj.spray, q)
             if abs(traj.t[r] - traj.t[p] - (r - p) * dt) <= 1e-6 * dt and traj.paint[p] == traj.paint[r]]
    turns = [k for k, (p, r) in enumerate(moves) if traj.stroke[p] == traj.stroke[r] >= 0]
    joint = {} if nozzle is None else {turns[k]: v for k, v in joint_turns(
        traj, q, [moves[k] for k in turns], vlim, alim, nozzle, clear_m).items()}
    pieces = []
    for k, (p, r) in enumerate(moves):
        done = joint.get(k)
        if done is None:
            done = path_retimed(traj, q, p, r, vlim, alim)
        if done is not None:
            pieces.append((p, r, *done))
    if not pieces:
        return Retimed(traj, q, 0, 0.0, 0.0)
    new, new_q, spans = _assemble(traj, q, pieces, dt)
    # The arm's check differentiates the samples across a move's ends too: a move that breaks a
    # limit there keeps its old timing.
    qd, qdd = derivatives(new.t, new_q)
    over = (np.max(np.abs(qd) / vlim, axis=1) > 1.0) | (np.max(np.abs(qdd), axis=1) > alim)
    bad = {k for k, (a, b) in enumerate(spans) if over[max(a - 2, 0):b + 3].any()}
    if bad:
        pieces = [piece for k, piece in enumerate(pieces) if k not in bad]
        if not pieces:
            return Retimed(traj, q, 0, 0.0, 0.0)
        new, new_q, spans = _assemble(traj, q, pieces, dt)
    before = sum(float(traj.t[r] - traj.t[p]) for p, r, _, _ in pieces)
    after = sum((len(inner) + 1) * dt for _, _, inner, _ in pieces)
    return Retimed(new, new_q, len(pieces), before, after)


def _assemble(traj: Trajectory, q: np.ndarray, pieces, dt: float):
    """The trajectory and joint path with each move's inner samples replaced by the re-timed ones,
    and where each move's samples now lie (first, last)."""
    n = len(traj.t)
    src, t, qs, pos, shut, spans = [], [], [], [], [], []
    shift, at, length = 0.0, 0, 0
    for p, r, new_q, new_pos in pieces:
        keep = np.arange(at, p + 1)
        src.append(keep)
        t.append(traj.t[keep] - shift)
        qs.append(q[keep])
        pos.append(traj.position[keep])
        shut.append(np.zeros(len(keep), dtype=bool))
        length += len(keep)
        m = len(new_q)
        src.append(np.full(m, r - 1))                # inside the move: the state of its last shut sample
        t.append(traj.t[p] - shift + np.arange(1, m + 1) * dt)
        qs.append(new_q)
        pos.append(new_pos)
        shut.append(np.ones(m, dtype=bool))
        spans.append((length - 1, length + m))
        length += m
        shift += (r - p - (m + 1)) * dt
        at = r
    keep = np.arange(at, n)
    src.append(keep)
    t.append(traj.t[keep] - shift)
    qs.append(q[keep])
    pos.append(traj.position[keep])
    shut.append(np.zeros(len(keep), dtype=bool))
    src, inside = np.concatenate(src), np.concatenate(shut)
    new = replace(traj, t=np.concatenate(t), position=np.concatenate(pos),
                  spray=np.where(inside, False, traj.spray[src]), paint=traj.paint[src],
                  stroke=np.where(inside, -1, traj.stroke[src]),
                  base_offset=None if traj.base_offset is None else traj.base_offset[src],
                  slot=None if traj.slot is None else traj.slot[src],
                  can=None if traj.can is None else traj.can[src])
    return new, np.concatenate(qs), spans
