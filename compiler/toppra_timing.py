"""Time-optimal parameterisation of one rest-to-rest nozzle piece with TOPPRA (seidel solver).

The path has five axes: x, y, z with per-axis velocity and acceleration bounds; τ, the paint time
along the canvas (∫ ds / v_paint), whose velocity bound 1 is exactly ds/dt ≤ v_paint on strokes
(connectors hold τ, so they are free of it); and s, the path coordinate itself, unbounded, carried
so each sample knows which stroke — or travel — it is on.

TOPPRA enforces bounds at its grid points only; the result is checked between them (analytic
derivatives at twice the control rate) and re-solved on a finer grid with more margin where a tight
curve breaks a bound there.
"""
from __future__ import annotations

import math

import numpy as np

from .nozzle_paths import lift_profile

VELOCITY_MARGIN = 0.97      # fractions of the x, y, z bounds given to TOPPRA (it enforces them at grid
ACCELERATION_MARGIN = 0.85  # points; the margins keep the samples in between inside on the first solve)
FREE = 1e6                  # bound on axes that have none
GRID_PER_RADIUS = 0.1       # grid step: this fraction of the local radius of curvature ...
GRID_MAX_M = 0.02           # ... at most this (straight runs need few points: their bounds are constant)
GRID_MIN_M = 0.0003         # ... and at least this

_CONSTRAINTS: dict = {}


def constraints(vmax: tuple, amax: tuple, shrink: float):
    """TOPPRA's velocity and acceleration constraints, built once per bounds (costly constructors)."""
    key = (vmax, amax, shrink)
    if key not in _CONSTRAINTS:
        import toppra.constraint as constraint
        v = np.r_[np.array(vmax) * VELOCITY_MARGIN * shrink, 1.0, FREE]
        a = np.r_[np.array(amax) * ACCELERATION_MARGIN * shrink, FREE, FREE]
        _CONSTRAINTS[key] = [
            constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            constraint.JointAccelerationConstraint(np.column_stack([-a, a]),
                                                   discretization_scheme=constraint.DiscretizationType.Interpolation)]
    return _CONSTRAINTS[key]


def curvature_steps(path, ss: np.ndarray, grid_m: float) -> np.ndarray:
    """Wanted grid step at each waypoint: GRID_PER_RADIUS of the radius of curvature of the x, y, z
    path (s is close to arc length, so |q''| is the curvature), between GRID_MIN_M and the larger of
    grid_m and GRID_MAX_M."""
    curvature = np.linalg.norm(path(ss, 2)[:, :3], axis=1)
    return np.clip(GRID_PER_RADIUS / np.maximum(curvature, 1e-9), min(GRID_MIN_M, grid_m), max(GRID_MAX_M, grid_m))


def gridpoints(ss: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Grid points whose spacing follows ``step`` (at least 12 intervals)."""
    count = np.r_[0.0, np.cumsum(np.diff(ss) / ((step[1:] + step[:-1]) / 2))]
    n = max(12, int(np.ceil(count[-1])))
    return np.interp(np.linspace(0, count[-1], n + 1), count, ss)


class NozzlePath:
    """The geometric path TOPPRA parameterises (its path interface: called with s and a derivative
    order, ``dof``, ``path_interval``): x, y, z, τ, s over the path coordinate s.

    x, y: a C² cubic spline through the waypoints (the centreline and connectors are smooth);
    z: the standoff, linear between stroke waypoints (exact, no ringing) and the connectors' C² lift
    profile, evaluated analytically; τ: linear (exactly 1 / v_paint per metre on strokes, held on
    connectors); s: the coordinate itself. A plain module-level class, so solved pieces pickle."""

    dof = 5

    def __init__(self, ss: np.ndarray, way: np.ndarray, lifts: np.ndarray):
        from scipy.interpolate import CubicSpline
        self.ss, self.zt = ss, way[:, 2:4]
        self.xy = CubicSpline(ss, way[:, :2])
        self.slope = np.diff(self.zt, axis=0) / np.diff(ss)[:, None]
        self.lifts = lifts
        self.lift_s = np.column_stack([ss[lifts[:, 0].astype(int)], ss[lifts[:, 1].astype(int)]])
        self.path_interval = np.array([ss[0], ss[-1]])

    def __call__(self, s, order: int = 0) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if order == 0:
            zt = np.column_stack([np.interp(s, self.ss, self.zt[:, 0]), np.interp(s, self.ss, self.zt[:, 1])])
        else:
            i = np.clip(np.searchsorted(self.ss, s, side="right") - 1, 0, len(self.slope) - 1)
            zt = self.slope[i] if order == 1 else np.zeros((len(s), 2))
        if len(self.lift_s):
            k = np.searchsorted(self.lift_s[:, 0], s, side="right") - 1
            inside = (k >= 0) & (s <= self.lift_s[np.maximum(k, 0), 1])
            if inside.any():
                k = k[inside]
                lo, hi = self.lift_s[k, 0], self.lift_s[k, 1]
                u = (s[inside] - lo) / (hi - lo)
                lift = self.lifts[k]
                zt[inside, 0] = lift_profile(u, lift[:, 2], lift[:, 3], lift[:, 4], order) / (hi - lo) ** order
        lin = s if order == 0 else np.full(len(s), 1.0 if order == 1 else 0.0)
        return np.column_stack([self.xy(s, order), zt, lin])


class ConstantAcceleration:
    """The motion TOPPRA's solution describes: path speed squared linear in s between grid points
    (constant path acceleration), evaluated vectorised. Between grid points it obeys the same
    model TOPPRA constrained, unlike a spline fitted through the grid points' times."""

    def __init__(self, path, grid: np.ndarray, sd: np.ndarray):
        self.path, self.grid = path, grid
        self.sd = np.maximum(sd, 0.0)
        ds = np.diff(grid)
        self.sdd = (self.sd[1:] ** 2 - self.sd[:-1] ** 2) / (2 * ds)
        dt = 2 * ds / np.maximum(self.sd[1:] + self.sd[:-1], 1e-12)
        self.t = np.r_[0.0, np.cumsum(dt)]
        self.duration = float(self.t[-1])

    def _at(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.sdd) - 1)
        dt = t - self.t[i]
        s = np.minimum(self.grid[i] + self.sd[i] * dt + 0.5 * self.sdd[i] * dt * dt, self.grid[i + 1])
        return s, self.sd[i] + self.sdd[i] * dt, self.sdd[i]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.path(self._at(t)[0])

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration of every axis at times ``t``."""
        s, sd, sdd = self._at(t)
        d1, d2 = self.path(s, 1), self.path(s, 2)
        return d1 * sd[:, None], d2 * (sd * sd)[:, None] + d1 * sdd[:, None]


def path_coordinate(way: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(way[:, :3], axis=0), axis=1))]


def solve_piece(path: NozzlePath, ss: np.ndarray, vmax: tuple, amax: tuple, grid_m: float,
                rate_hz: float) -> ConstantAcceleration:
    """The time-optimal motion along one piece's path, re-solved until the motion between grid
    points keeps every bound."""
    import toppra.algorithm as algo

    bound_v, bound_a = np.array(vmax), np.array(amax)
    step = curvature_steps(path, ss, grid_m)
    shrink = 1.0
    for _ in range(4):
        found = None
        for grid in (gridpoints(ss, step), np.linspace(0, ss[-1], max(13, int(ss[-1] / step.min()) + 1))):
            inst = algo.TOPPRA(constraints(tuple(vmax), tuple(amax), shrink), path, gridpoints=grid,
                               solver_wrapper="seidel")
            _, sd, _ = inst.compute_parameterization(0.0, 0.0)
            if sd is not None and np.all(np.isfinite(sd)):
                found = grid, sd
                break
        if found is None:
            raise RuntimeError("TOPPRA found no parameterisation")
        traj = ConstantAcceleration(path, *found)
        vel, acc = traj.derivatives(np.linspace(0, traj.duration, max(8, int(traj.duration * rate_hz * 2))))
        over = max(float(np.max(np.abs(vel[:, :3]) / bound_v)), math.sqrt(float(np.max(np.abs(acc[:, :3]) / bound_a))))
        if over <= 1.001:
            return traj
        step, shrink = step / 2, shrink * 0.85
    # Still over after the re-solves: slow this piece uniformly by what is left (speeds / over,
    # accelerations / over²).
    return ConstantAcceleration(path, found[0], found[1] / (over * 1.001))


def prepare(vmax: tuple, amax: tuple) -> None:
    """Import toppra and build the constraints once, before worker processes fork (toppra is slow
    to import; forked workers inherit both)."""
    import toppra.algorithm  # noqa: F401
    constraints(tuple(vmax), tuple(amax), 1.0)


def timed_piece(piece, vmax: tuple, amax: tuple, grid_m: float, rate_hz: float) -> "TimedPiece":
    """A nozzle_paths.Piece solved (pure, so pieces can be solved in any process)."""
    ss = path_coordinate(piece.way)
    traj = solve_piece(NozzlePath(ss, piece.way, piece.lifts), ss, vmax, amax, grid_m, rate_hz)
    return TimedPiece(piece.way, ss, piece.stroke, traj)


class TimedPiece:
    """A solved piece: duration and samples of position and of the stroke under the nozzle."""

    def __init__(self, way: np.ndarray, ss: np.ndarray, stroke: np.ndarray, traj: ConstantAcceleration):
        self.ss, self.stroke_of_interval, self.traj = ss, stroke, traj
        self.duration = float(traj.duration)
        self.start, self.end = way[0, :3], way[-1, :3]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) and stroke index (−1: travel) at times ``t`` from the piece's start."""
        q = self.traj(np.clip(t, 0.0, self.duration))
        interval = np.clip(np.searchsorted(self.ss, q[:, 4], side="right") - 1, 0, len(self.stroke_of_interval) - 1)
        return q[:, :3], self.stroke_of_interval[interval]
