"""The nozzle trajectory solved sample by sample, complete where a solution exists.

Path-following IK is warm-started from the last solved sample (fast, and the joints move
continuously). Where it fails, the sample is tried again from random configurations within the
joint limits (deterministic draws), keeping the solution nearest the last one in joint space. A
solution on another branch (elbow, wrist) is carried backwards over the samples before it until it
meets the old branch or cannot go on, so the posture changes once. A stroke whose solution still
changes branch while it sprays is then solved again whole on one branch (``whole_strokes``), so the
change falls in a travel move. A sample that still fails is classified: out of reach
(the tip itself cannot get there, with the distance) or reachable but with no pose that points
the nozzle into the canvas; the two get different messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from saypaint.robot.ik import AXIS_TOLERANCE_RAD, NozzleIK
from saypaint.robot.robots import Robot

TRAVEL_AXIS_TOLERANCE_RAD = 0.35
"""With the valve closed the nozzle's direction paints nothing: where no pose points it exactly into
the canvas, one within 20° is accepted (the IK still aims at the exact direction)."""
BRANCH_JUMP_RAD = 0.5
"""A joint moving more than this between two samples means the solution changed branch."""
MAX_CARRY_BACK = 20_000
"""Most samples a new branch is carried backwards over."""
RESTART_GAP = 25
"""After restarts failed at a sample, the samples right after it try the warm start only, until
this many have passed (a job with an unsolvable stretch fails either way; this keeps reporting it
quick)."""


@dataclass
class PathSolution:
    q: np.ndarray
    position_error: np.ndarray
    axis_error: np.ndarray
    recovered: int
    """Samples the warm start missed and the restarts solved."""
    carried_back: int
    """Samples re-solved onto a new branch."""
    axis_tolerance: np.ndarray | float = AXIS_TOLERANCE_RAD
    whole_strokes: int = 0
    """Samples changed when strokes that changed branch were solved again whole."""

    def failed(self, tol: float) -> np.ndarray:
        return (self.position_error > tol) | (self.axis_error > self.axis_tolerance)


class PathIK:
    def __init__(self, ik: NozzleIK, robot: Robot, tol: float, restarts: int = 24, seed: int = 0):
        self.ik, self.robot, self.tol = ik, robot, tol
        lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
        hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
        rng = np.random.default_rng(seed)
        self.restarts = [rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi)) for _ in range(restarts)]
        self.lo, self.hi = lo, hi

    def ok(self, ep: float, er: float, axis_tol: float = AXIS_TOLERANCE_RAD) -> bool:
        return ep <= self.tol and er <= axis_tol

    def first(self, target, axis, seeds=()) -> np.ndarray:
        """A pose for the first sample: the given seeds, mid-range, then the restarts."""
        tries = [np.clip(np.asarray(s, dtype=float), self.lo, self.hi) for s in seeds]
        tries.append(np.where(np.isfinite(self.ik.mid), self.ik.mid, 0.0))
        best, best_err = tries[0], np.inf
        for q0 in tries + self.restarts:
            q, ep, er, _ = self.ik.solve(q0, target, axis)
            if self.ok(ep, er):
                return q
            if ep + er < best_err:
                best, best_err = q, ep + er
        return best

    def recover(self, target, axis, near: np.ndarray, axis_tol: float = AXIS_TOLERANCE_RAD):
        """The restarts' solution nearest ``near`` in joint space, or None."""
        best, best_d = None, np.inf
        for q0 in self.restarts:
            q, ep, er, _ = self.ik.solve(q0, target, axis)
            if self.ok(ep, er, axis_tol):
                d = float(np.max(np.abs(q - near)))
                if d < best_d:
                    best, best_d = (q, ep, er), d
        return best

    def solve(self, targets: np.ndarray, axis: np.ndarray, q0: np.ndarray,
              valve_closed: np.ndarray | None = None) -> PathSolution:
        """Every sample; where ``valve_closed``, the nozzle's direction may miss by
        TRAVEL_AXIS_TOLERANCE_RAD."""
        n = len(targets)
        tols = np.full(n, AXIS_TOLERANCE_RAD)
        if valve_closed is not None:
            tols[np.asarray(valve_closed, dtype=bool)] = TRAVEL_AXIS_TOLERANCE_RAD
        qs = np.empty((n, len(q0)))
        ep_all, er_all = np.empty(n), np.empty(n)
        good, recovered, carried = np.asarray(q0, dtype=float), 0, 0
        last_failed = -RESTART_GAP
        repeats = np.r_[False, np.all(targets[1:] == targets[:-1], axis=1)] if n else np.zeros(0, dtype=bool)
        for k, p in enumerate(targets):
            if repeats[k]:                                         # a dwell or a can change keeps its pose
                qs[k], ep_all[k], er_all[k] = qs[k - 1], ep_all[k - 1], er_all[k - 1]
                continue
            q, ep, er, _ = self.ik.solve(good, p, axis)
            if not self.ok(ep, er) and k - last_failed < RESTART_GAP:
                pass                                   # just after a hopeless sample: no restarts yet
            elif not self.ok(ep, er):
                found = self.recover(p, axis, good)
                if found is None and tols[k] > AXIS_TOLERANCE_RAD:
                    best = min(((q, ep, er), *[self.ik.solve(q0, p, axis)[:3] for q0 in self.restarts]),
                               key=lambda x: x[2] + (np.inf if x[1] > self.tol else 0.0))
                    found = best if self.ok(best[1], best[2], tols[k]) else None
                if found is None:
                    last_failed = k
                else:
                    q, ep, er = found
                    recovered += 1
                    if k and np.max(np.abs(q - good)) > BRANCH_JUMP_RAD:
                        carried += self._carry_back(targets, axis, qs, ep_all, er_all, k, q)
            qs[k], ep_all[k], er_all[k] = q, ep, er
            if self.ok(ep, er):
                good = q
        return PathSolution(qs, ep_all, er_all, recovered, carried, tols)

    def _carry_back(self, targets, axis, qs, ep_all, er_all, k: int, q_new: np.ndarray) -> int:
        """Re-solve samples k-1, k-2, … from the new branch until it meets the old one or fails."""
        return self._carry(targets, axis, qs, ep_all, er_all, k, q_new, max(0, k - MAX_CARRY_BACK), -1)

    def _carry(self, targets, axis, qs, ep_all, er_all, k: int, q_new: np.ndarray, stop: int, step: int) -> int:
        """Re-solve the samples from k + step towards ``stop`` (included), warm-started from
        ``q_new``, until the solution meets the old one or fails; how many changed."""
        q, count = q_new, 0
        for j in range(k + step, stop + step, step):
            if np.array_equal(targets[j], targets[j - step]):
                qs[j] = q
                continue
            qj, ep, er, _ = self.ik.solve(q, targets[j], axis)
            if not self.ok(ep, er):
                break
            met = np.max(np.abs(qj - qs[j])) < 0.05
            qs[j], ep_all[j], er_all[j] = qj, ep, er
            q, count = qj, count + 1
            if met:
                break
        return count

    def _sweep(self, targets, axis, seed: np.ndarray, backward: bool = False):
        """The samples solved in turn from ``seed``, warm start only: (q, ep, er), or None where one
        fails or the solution jumps branch."""
        order = range(len(targets) - 1, -1, -1) if backward else range(len(targets))
        qs, ep_all, er_all = np.empty((len(targets), len(seed))), np.empty(len(targets)), np.empty(len(targets))
        q = seed
        for k in order:
            qk, ep, er, _ = self.ik.solve(q, targets[k], axis)
            if not self.ok(ep, er) or np.max(np.abs(qk - q)) > BRANCH_JUMP_RAD:
                return None
            qs[k], ep_all[k], er_all[k], q = qk, ep, er, qk
        return qs, ep_all, er_all

    def whole_strokes(self, targets: np.ndarray, axis: np.ndarray, sol: PathSolution, stroke: np.ndarray) -> int:
        """Solve again, whole, each stroke whose solution changes branch or fails while it
        sprays: from its entry posture, back from its exit posture, and from every restart that
        solves its first sample, keeping the sweep that holds one branch over the whole stroke and
        starts nearest the posture coming in. The change of posture then falls in the travel moves
        either side, carried over them until it meets the old solution. Returns the samples changed."""
        q, ep_all, er_all = sol.q, sol.position_error, sol.axis_error
        stroke = np.asarray(stroke)
        step = np.abs(np.diff(q, axis=0)).max(axis=1) if len(q) > 1 else np.zeros(0)
        inside = (stroke[1:] == stroke[:-1]) & (stroke[1:] >= 0)
        bad = set(stroke[1:][inside & (step > BRANCH_JUMP_RAD)].tolist())
        bad |= set(stroke[sol.failed(self.tol) & (stroke >= 0)].tolist())
        changed = 0
        for s in sorted(bad):
            where = np.flatnonzero(stroke == s)
            a, b = int(where[0]), int(where[-1]) + 1
            coming = q[a - 1] if a else q[a]
            sweeps = [self._sweep(targets[a:b], axis, q[a]), self._sweep(targets[a:b], axis, q[b - 1], backward=True)]
            for seed in self.restarts:
                qa, ep, er, _ = self.ik.solve(seed, targets[a], axis)
                if self.ok(ep, er):
                    sweeps.append(self._sweep(targets[a:b], axis, qa))
            sweeps = [w for w in sweeps if w is not None]
            if not sweeps:
                continue
            best = min(sweeps, key=lambda w: float(np.max(np.abs(w[0][0] - coming))))
            q[a:b], ep_all[a:b], er_all[a:b] = best
            changed += b - a
            before = np.flatnonzero(stroke[:a] >= 0)
            after = np.flatnonzero(stroke[b:] >= 0)
            if a:
                changed += self._carry(targets, axis, q, ep_all, er_all, a, q[a], int(before[-1]) + 1 if len(before)
                                       else 0, -1)
            if b < len(q):
                changed += self._carry(targets, axis, q, ep_all, er_all, b - 1, q[b - 1],
                                       b + int(after[0]) - 1 if len(after) else len(q) - 1, 1)
        return changed

    def reach_gap(self, target) -> float:
        """How far the tip itself stays from ``target`` at best, the nozzle's direction left free (m)."""
        best = np.inf
        for q0 in [np.where(np.isfinite(self.ik.mid), self.ik.mid, 0.0)] + self.restarts:
            _, ep, _, _ = self.ik.solve(q0, target, np.array([0.0, 0.0, 1.0]), orient=False)
            best = min(best, ep)
            if best <= self.tol:
                break
        return best


def poses_passed(q: np.ndarray, step_rad: float = 0.05) -> np.ndarray:
    """Every solved pose, and the poses between two samples where the posture changes (a joint
    moving more than BRANCH_JUMP_RAD): the arm sweeps through those in joint space when the change
    is slowed to the limits, so they must be clear too."""
    poses = [np.asarray(q, dtype=float)]
    for k in np.flatnonzero(np.abs(np.diff(q, axis=0)).max(axis=1) > BRANCH_JUMP_RAD) if len(q) > 1 else ():
        steps = int(np.ceil(np.abs(q[k + 1] - q[k]).max() / step_rad))
        poses.append(q[k] + np.linspace(0.0, 1.0, steps + 1)[1:-1, None] * (q[k + 1] - q[k]))
    return np.vstack(poses)
