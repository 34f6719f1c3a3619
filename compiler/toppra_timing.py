"""Time-optimal parameterisation of one rest-to-rest nozzle piece with TOPPRA (seidel solver).

The path has five axes: x, y, z with per-axis velocity and acceleration bounds; τ, the paint time
along the canvas (∫ ds / v_paint), whose velocity bound 1 is exactly ds/dt ≤ v_paint on strokes
(connectors hold τ, so they are free of it); and s, the path coordinate itself, unbounded, carried
so each sample knows which stroke — or travel — it is on.

TOPPRA enforces bounds at its grid points only; the result is checked between them (analytic
derivatives at twice the control rate) and re-solved with the grid refined where a tight curve
breaks a bound there.
"""
from __future__ import annotations

import numpy as np

from .nozzle_paths import lift_profile

VELOCITY_MARGIN = 0.99      # fractions of the x, y, z bounds given to TOPPRA (it enforces them at grid
ACCELERATION_MARGIN = 0.95  # points; the margins keep the samples in between inside on the first solve)
FREE = 1e6                  # bound on axes that have none
GRID_PER_RADIUS = 0.1       # grid step: this fraction of the local radius of curvature ...
GRID_MAX_M = 0.02           # ... at most this (straight runs need few points: their bounds are constant)
GRID_MIN_M = 0.00002        # ... and at least this (a tight connector turn can have a 0.1 mm radius)
CURVATURE_PROBES = 8        # curvature is probed this many times per waypoint interval: a spline's
                            # tightest bend can lie between waypoints

_CONSTRAINTS: dict = {}


def constraints(vmax: tuple, amax: tuple):
    """TOPPRA's velocity and acceleration constraints, built once per bounds (costly constructors)."""
    key = (vmax, amax)
    if key not in _CONSTRAINTS:
        import toppra.constraint as constraint
        v = np.r_[np.array(vmax) * VELOCITY_MARGIN, 1.0, FREE]
        a = np.r_[np.array(amax) * ACCELERATION_MARGIN, FREE, FREE]
        _CONSTRAINTS[key] = [
            constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            constraint.JointAccelerationConstraint(np.column_stack([-a, a]),
                                                   discretization_scheme=constraint.DiscretizationType.Interpolation)]
    return _CONSTRAINTS[key]


def curvature_steps(path, ss: np.ndarray, grid_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Probe points along the path and the wanted grid step at each: GRID_PER_RADIUS of the radius
    of curvature of the x, y, z path (s is close to arc length, so |q''| is the curvature), between
    GRID_MIN_M and the larger of grid_m and GRID_MAX_M."""
    u = np.arange(CURVATURE_PROBES) / CURVATURE_PROBES
    probes = np.r_[(ss[:-1, None] + np.diff(ss)[:, None] * u[None, :]).ravel(), ss[-1]]
    curvature = np.linalg.norm(path(probes, 2)[:, :3], axis=1)
    step = np.clip(GRID_PER_RADIUS / np.maximum(curvature, 1e-9), min(GRID_MIN_M, grid_m), max(GRID_MAX_M, grid_m))
    # A probe's step holds for the stretch around it: take the smaller of each pair of neighbours.
    step = np.minimum(step, np.r_[step[1:], step[-1]])
    step = np.minimum(step, np.r_[step[0], step[:-1]])
    return probes, step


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
    profile, evaluated analytically; τ: paint time, its slope the spline's canvas speed |xy'| over
    the interval's paint speed (held on connectors); s: the coordinate itself. A plain module-level
    class, so solved pieces pickle."""

    dof = 5

    def __init__(self, ss: np.ndarray, way: np.ndarray, lifts: np.ndarray):
        from scipy.interpolate import CubicSpline
        self.ss, self.zt = ss, way[:, 2:4]
        self.xy = CubicSpline(ss, way[:, :2])
        self.slope = np.diff(self.zt, axis=0) / np.diff(ss)[:, None]
        chord = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
        self.pace = np.diff(way[:, 3]) / np.maximum(chord, 1e-300)     # 1 / paint speed per interval (0: travel)
        self.lifts = lifts
        self.lift_s = np.column_stack([ss[lifts[:, 0].astype(int)], ss[lifts[:, 1].astype(int)]])
        self.path_interval = np.array([ss[0], ss[-1]])
        self._memo: dict = {}

    def __call__(self, s, order: int = 0) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        key = (order, len(s), s.tobytes())
        if key not in self._memo:            # TOPPRA asks for the same grid once per constraint
            if len(self._memo) >= 6:
                self._memo.pop(next(iter(self._memo)))
            value = self._evaluate(s, order)
            value.flags.writeable = False    # shared between callers: nobody may change it in place
            self._memo[key] = value
        return self._memo[key]

    def __getstate__(self):
        return {**self.__dict__, "_memo": {}}

    def _evaluate(self, s: np.ndarray, order: int) -> np.ndarray:
        xy = self.xy(s, order)
        if order == 0:
            zt = np.column_stack([np.interp(s, self.ss, self.zt[:, 0]), np.interp(s, self.ss, self.zt[:, 1])])
        else:
            i = np.clip(np.searchsorted(self.ss, s, side="right") - 1, 0, len(self.slope) - 1)
            zt = self.slope[i].copy() if order == 1 else np.zeros((len(s), 2))
            # τ' = |xy'| / v_paint: the spline's own canvas speed, so τ̇ ≤ 1 is exactly ds/dt ≤ v_paint
            # even where the spline bulges between waypoints.
            d1 = xy if order == 1 else self.xy(s, 1)
            norm = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
            zt[:, 1] = self.pace[i] * (norm if order == 1 else np.einsum("ij,ij->i", d1, xy) / norm)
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
        return np.column_stack([xy, zt, lin])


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


REFINES = 6                 # re-solves with the grid refined where the motion between grid points breaks a bound
WINDOW_M = 0.06             # a re-solve spans this much path either side of where a bound broke


class PathWindow:
    """A stretch [lo, hi] of a path, for TOPPRA (which wants the grid to span the whole path)."""

    def __init__(self, path, lo: float, hi: float):
        self.path, self.dof, self.path_interval = path, path.dof, np.array([lo, hi])

    def __call__(self, s, order: int = 0):
        return self.path(s, order)


def toppra_speeds(path, grid: np.ndarray, vmax: tuple, amax: tuple, start: float = 0.0,
                  end: float = 0.0) -> np.ndarray | None:
    """TOPPRA's path speeds at the grid points from path speed ``start`` to ``end``, or None when
    it finds none."""
    import toppra.algorithm as algo
    inst = algo.TOPPRA(constraints(tuple(vmax), tuple(amax)), path, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = inst.compute_parameterization(start, end)
    return sd if sd is not None and np.all(np.isfinite(sd)) else None


def broken_bounds(traj: ConstantAcceleration, bound_v: np.ndarray, bound_a: np.ndarray, rate_hz: float):
    """Worst ratio of speed to bound (accelerations by the square root) at twice the control rate —
    the τ axis too, so ds/dt ≤ v_paint holds between grid points — and the path coordinates where
    some bound is broken."""
    t = np.linspace(0, traj.duration, max(8, int(traj.duration * rate_hz * 2)))
    vel, acc = traj.derivatives(t)
    ratio = np.maximum(np.maximum(np.max(np.abs(vel[:, :3]) / bound_v, axis=1), vel[:, 3]),
                       np.sqrt(np.max(np.abs(acc[:, :3]) / bound_a, axis=1)))
    return float(ratio.max()), traj._at(t[ratio > 1.001])[0]


def solve_piece(path: NozzlePath, ss: np.ndarray, vmax: tuple, amax: tuple, grid_m: float,
                rate_hz: float) -> ConstantAcceleration:
    """The time-optimal motion along one piece's path, re-solved until the motion between grid
    points keeps every bound: each re-solve splits the grid intervals (and their neighbours) where
    a check at twice the control rate found a bound broken, and solves again only a window around
    them, between the speeds already found at its ends (the whole piece when that fails)."""
    bound_v, bound_a = np.array(vmax), np.array(amax)
    probes, step = curvature_steps(path, ss, grid_m)
    # Grid points where spraying starts or stops: between grid points the speed follows the faster
    # end, so a stroke entered from a fast connector needs its bound right at its first point.
    spraying = path.pace > 0
    edges = ss[1:-1][spraying[1:] != spraying[:-1]]
    grid = np.union1d(gridpoints(probes, step), edges)
    sd = toppra_speeds(path, grid, vmax, amax)
    if sd is None:            # rare: TOPPRA finds no solution on this grid; try an even one
        grid = np.union1d(np.linspace(0, ss[-1], max(13, min(4000, int(ss[-1] / step.min()) + 1))), edges)
        sd = toppra_speeds(path, grid, vmax, amax)
        if sd is None:
            raise RuntimeError("TOPPRA found no parameterisation")
    for _ in range(REFINES):
        traj = ConstantAcceleration(path, grid, sd)
        over, where = broken_bounds(traj, bound_v, bound_a, rate_hz)
        if over <= 1.001:
            return traj
        bad = np.searchsorted(grid, where, side="right") - 1
        k = np.unique(np.clip(np.r_[bad - 1, bad, bad + 1], 0, len(grid) - 2))
        extra = (grid[k, None] + np.diff(grid)[k, None] * np.array([0.25, 0.5, 0.75])).ravel()
        grid, sd = resolve_windows(path, grid, sd, extra, where, vmax, amax)
    traj = ConstantAcceleration(path, grid, sd)
    over, _ = broken_bounds(traj, bound_v, bound_a, rate_hz)
    if over <= 1.001:
        return traj
    # Still over after the re-solves: slow this piece uniformly by what is left (speeds / over,
    # accelerations / over²).
    return ConstantAcceleration(path, grid, sd / (over * 1.001))


def resolve_windows(path, grid: np.ndarray, sd: np.ndarray, extra: np.ndarray, where: np.ndarray,
                    vmax: tuple, amax: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Grid with ``extra`` points and the speeds on it: TOPPRA again on windows of WINDOW_M either
    side of the broken spots ``where`` (merged where they overlap), the speeds outside kept."""
    lo, hi = np.maximum(where - WINDOW_M, grid[0]), np.minimum(where + WINDOW_M, grid[-1])
    order = np.argsort(lo)
    lo, hi = lo[order], np.maximum.accumulate(hi[order])
    starts = np.r_[True, lo[1:] > hi[:-1]]
    spans = zip(lo[starts], np.r_[hi[np.flatnonzero(starts)[1:] - 1], hi[-1]])
    new_grid = np.union1d(grid, extra)
    new_sd = np.interp(new_grid, grid, sd)              # placeholder outside windows is exact: kept points
    kept = np.isin(new_grid, grid)
    for a, b in spans:
        ia = int(np.searchsorted(new_grid, a, side="right") - 1)      # window ends on existing points
        ib = int(np.searchsorted(new_grid, b, side="left"))
        while ia > 0 and not kept[ia]:
            ia -= 1
        while ib < len(new_grid) - 1 and not kept[ib]:
            ib += 1
        sub = new_grid[ia:ib + 1]
        part = toppra_speeds(PathWindow(path, sub[0], sub[-1]), sub, vmax, amax, new_sd[ia], new_sd[ib])
        if part is None:                                 # the window's ends are out of reach: all again
            full = toppra_speeds(path, new_grid, vmax, amax)
            return (new_grid, full) if full is not None else (grid, sd)
        new_sd[ia:ib + 1] = part
    return new_grid, new_sd


def prepare(vmax: tuple, amax: tuple) -> None:
    """Import toppra and build the constraints once, before worker processes fork (toppra is slow
    to import; forked workers inherit both)."""
    import toppra.algorithm  # noqa: F401
    constraints(tuple(vmax), tuple(amax))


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
