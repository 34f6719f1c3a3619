"""What is left of a job after a stop, as a trajectory: lift off, approach, and the rest as planned.

The samples before the stop ran; from the stop on nothing did. The resumed trajectory lifts the
nozzle off where it stopped, travels (valve shut, at the motion model's travel limits, over the
safe standoff) to the start of the stretch of spraying it stopped in, runs that stretch's painted
part again with the valve shut — along the stroke's own path, at its own speed — and goes on with
the job's own samples from the stop, valve and all. So the spray reopens exactly where it
stopped, at the speed it had, and every sample from the stop on is the job's: nothing is painted
twice, and the seam is only the valve's own switching. A stop between strokes resumes from the
stop itself, the approach bringing the nozzle to the state the job had there. Asked to reload
(the can ran dry, the cap clogged), the nozzle first lifts straight off and rests there while a
full can of the paint in use goes in (``can_change_s``), the cans of that colour after it
numbered on by one.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from saypaint.compiler.time.axis_moves import plan_moves
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Trajectory


def restart_sample(traj: Trajectory, stop: int) -> int:
    """Where the resumed job takes up the job's samples: the start of the stretch of spraying the
    stop fell in (run again with the valve shut up to the stop), else the stop itself."""
    if stop > 0 and traj.spray[stop] and traj.spray[stop - 1]:
        off = np.flatnonzero(~traj.spray[:stop])
        return int(off[-1]) + 1 if len(off) else 0
    return stop


def _velocity(traj: Trajectory, k: int) -> np.ndarray:
    if k == 0:
        return np.zeros(3)
    return (traj.position[k] - traj.position[k - 1]) * traj.rate_hz


def _take(traj: Trajectory, a: int) -> dict:
    opt = lambda x: None if x is None else x[a:]   # noqa: E731
    return {"position": traj.position[a:], "spray": traj.spray[a:].copy(), "paint": traj.paint[a:],
            "stroke": traj.stroke[a:], "base_offset": opt(traj.base_offset), "slot": opt(traj.slot),
            "can": opt(traj.can)}


def _timed_move(p0, v0, p1, v1, safe: float, motion, rate_hz: float, share: float) -> np.ndarray:
    """A valve-shut move on whole control periods at ``share`` of the travel acceleration: its
    samples from its start (not its end)."""
    amax = tuple(a * share for a in motion.travel_acceleration)
    first = plan_moves(p0, v0, p1, v1, [safe], motion.max_velocity, amax)[0]
    periods = max(1, math.ceil(first.duration * rate_hz - 1e-9))
    move = plan_moves(p0, v0, p1, v1, [safe], motion.max_velocity, amax, [periods / rate_hz])[0]
    return move(np.arange(periods) / rate_hz)


def resumed_trajectory(job: Job, stop: int, reload: bool = False, share: float = 1.0) -> Trajectory:
    """The trajectory that finishes ``job`` after its samples from ``stop`` on did not run; with
    ``reload``, a full can of the paint in use goes in at rest above the stop first. The approach
    moves at ``share`` of the travel acceleration (less where an arm's joints need it)."""
    traj, motion = job.trajectory, job.motion
    restart = restart_sample(traj, stop)
    here = traj.position[max(stop - 1, 0)]        # where the robot stands, stopped
    target, v1 = traj.position[restart], _velocity(traj, restart)
    safe = max(here[2], target[2]) + motion.retract_m
    lead = max(1, math.ceil(0.2 * traj.rate_hz))  # at rest where it stopped, valve shut, before lifting off
    parts = [np.repeat(here[None], lead, axis=0)]
    wait = 0
    if reload:
        top = np.r_[here[:2], safe]
        parts.append(_timed_move(here, np.zeros(3), top, np.zeros(3), safe, motion, traj.rate_hz, share))
        wait = max(2, math.ceil(motion.can_change_s * traj.rate_hz))
        parts.append(np.repeat(top[None], wait, axis=0))
        here = top
    parts.append(_timed_move(here, np.zeros(3), target, v1, safe, motion, traj.rate_hz, share))
    approach = np.concatenate(parts)
    rest = _take(traj, restart)
    rest["spray"][:stop - restart] = False        # the painted part, run again with the valve shut
    n = len(approach)
    fill = lambda x, value: None if x is None else np.r_[np.full((n,) + x.shape[1:], value, dtype=x.dtype), x]  # noqa: E731
    base = rest["base_offset"]
    paint = fill(rest["paint"], rest["paint"][0])
    can = fill(rest["can"], rest["can"][0]) if rest["can"] is not None else None
    if reload:                                    # the can in use is a full one from halfway through the wait
        swapped = np.arange(len(paint)) >= n - len(parts[-1]) - wait // 2
        can = np.zeros(len(paint), dtype=np.int64) if can is None else can.copy()
        can[swapped & (paint == paint[0])] += 1
    return dataclasses.replace(
        traj, t=traj.t[0] + np.r_[np.arange(n) / traj.rate_hz, traj.t[restart:] - traj.t[restart] + n / traj.rate_hz],
        position=np.r_[approach, rest["position"]], spray=np.r_[np.zeros(n, dtype=bool), rest["spray"]],
        paint=paint, stroke=fill(rest["stroke"], -1),
        base_offset=None if base is None else np.r_[np.repeat(base[:1], n, axis=0), base],
        slot=fill(rest["slot"], rest["slot"][0]) if rest["slot"] is not None else None, can=can)


def resumed(job: Job, stop: int, reload: bool = False, share: float = 1.0) -> tuple[Job, dict]:
    """The job to run after a stop at sample ``stop``, and what the stop left: the sample the job is
    taken up from, how many strokes were done, the stroke cut (and the share of its sprayed
    samples that ran), how long the resumed job is."""
    if job.trajectory is None or job.motion is None:
        raise SaypaintError("the job has no trajectory to resume", "compile it through 'time' first")
    traj = job.trajectory
    if not traj.spray[stop:].any():
        raise SaypaintError(f"nothing is left to paint from sample {stop} on: the job had sprayed all its strokes",
                            "give an earlier place")
    ids = traj.stroke[traj.spray & (traj.stroke >= 0)]
    last = {int(s): int(k) for k, s in zip(np.flatnonzero(traj.spray & (traj.stroke >= 0)), ids)}
    done = sum(1 for k in last.values() if k < stop)
    cut = None
    if stop > 0 and traj.spray[stop] and traj.spray[stop - 1] and traj.stroke[stop] >= 0:
        s = int(traj.stroke[stop])
        mine = np.flatnonzero(traj.spray & (traj.stroke == s))
        cut = (s, float(np.count_nonzero(mine < stop)) / len(mine))
    new = resumed_trajectory(job, stop, reload, share)
    info = {"stop": stop, "restart": restart_sample(traj, stop), "done": done, "cut": cut,
            "duration_s": new.duration_s}
    return job.replace(trajectory=new, joint_trajectory=None), info


def as_run(traj: Trajectory, stop: int, rest: Trajectory) -> Trajectory:
    """What the robot ran: ``traj``'s samples before ``stop``, then the resumed trajectory ``rest``
    (its clock moved on), as one trajectory the sim can paint."""
    head = {"t": traj.t[:stop], "position": traj.position[:stop], "spray": traj.spray[:stop],
            "paint": traj.paint[:stop], "stroke": traj.stroke[:stop]}
    if not stop:
        return rest
    both = lambda x, y: None if x is None or y is None else np.concatenate([x[:stop], y])   # noqa: E731
    return dataclasses.replace(
        traj, t=np.r_[head["t"], rest.t - rest.t[0] + head["t"][-1] + 1.0 / traj.rate_hz],
        position=np.r_[head["position"], rest.position], spray=np.r_[head["spray"], rest.spray],
        paint=np.r_[head["paint"], rest.paint], stroke=np.r_[head["stroke"], rest.stroke],
        base_offset=both(traj.base_offset, rest.base_offset), slot=both(traj.slot, rest.slot),
        can=both(traj.can, rest.can))
