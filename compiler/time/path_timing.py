"""Time-optimal parameterisation of one sprayed piece of a stroke with TOPPRA (seidel solver).

The path has five axes: x, y, z with per-axis velocity and acceleration bounds; τ, the paint time
along the canvas (∫ ds / v_paint), whose velocity bound 1 is exactly ds/dt ≤ v_paint; and s, the
path coordinate itself, unbounded, carried so samples can be evaluated along the path. A piece
that ends at a stroke's end may pass it at speed: TOPPRA is then given the fastest speed there
from which the rest of the piece is still controllable (the travel before or after brings or takes
it); a cusp is passed at rest.

TOPPRA enforces bounds at its grid points only; the result is checked between them (analytic
derivatives at twice the control rate) and re-solved with the grid refined where a tight curve
breaks a bound there.
"""
from __future__ import annotations

import numpy as np

VELOCITY_MARGIN = 0.995     # fractions of the x, y, z bounds given to TOPPRA (it enforces them at grid
ACCELERATION_MARGIN = 0.98  # points; the margins keep the samples in between inside on the first solve)
FREE = 1e6                  # bound on axes that have none
GRID_PER_RADIUS = 0.05      # grid step: this fraction of the local radius of curvature ...
GRID_MAX_M = 0.01           # ... at most this (straight runs need few points: their bounds are constant)
GRID_MIN_M = 0.00002        # ... and at least this (a curl of the centreline can have a 0.1 mm radius)
CURVATURE_PROBES = 8        # curvature is probed this many times per waypoint interval: a spline's
                            # tightest bend can lie between waypoints
BEND_CHANGE = 0.3           # grid step: at most this share of the curvature (+ 1 / BEND_SCALE_M) per
BEND_SCALE_M = 0.1          # the curvature's rate of change — where the bend tightens, the
                            # acceleration between grid points drifts from what TOPPRA saw at them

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
    of curvature of the x, y, z path (s is close to arc length, so |q''| is the curvature), and no
    more than BEND_CHANGE × (curvature + 1/BEND_SCALE_M) / |dq''/ds|, between GRID_MIN_M and the
    larger of grid_m and GRID_MAX_M."""
    u = np.arange(CURVATURE_PROBES) / CURVATURE_PROBES
    probes = np.r_[(ss[:-1, None] + np.diff(ss)[:, None] * u[None, :]).ravel(), ss[-1]]
    q2 = path(probes, 2)[:, :3]
    curvature = np.linalg.norm(q2, axis=1)
    step = np.clip(GRID_PER_RADIUS / np.maximum(curvature, 1e-9), min(GRID_MIN_M, grid_m), max(GRID_MAX_M, grid_m))
    drift = np.linalg.norm(np.diff(q2, axis=0), axis=1) / np.maximum(np.diff(probes), 1e-12)
    bend = BEND_CHANGE * (np.maximum(curvature[:-1], curvature[1:]) + 1 / BEND_SCALE_M) / np.maximum(drift, 1e-12)
    step = np.minimum(step, np.maximum(np.minimum(np.r_[bend, bend[-1]], np.r_[bend[0], bend]), GRID_MIN_M))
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

    x, y: a C² cubic spline through the waypoints (the centreline is smooth); z: the standoff,
    linear between waypoints (exact, no ringing); τ: paint time, its slope the spline's canvas
    speed |xy'| over the interval's paint speed; s: the coordinate itself. A plain module-level
    class, so solved pieces pickle."""

    dof = 5

    def __init__(self, ss: np.ndarray, way: np.ndarray):
        from scipy.interpolate import CubicSpline
        self.ss, self.zt = ss, way[:, 2:4]
        self.xy = CubicSpline(ss, way[:, :2])
        self.slope = np.diff(self.zt, axis=0) / np.diff(ss)[:, None]
        chord = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
        self.pace = np.diff(way[:, 3]) / np.maximum(chord, 1e-300)     # 1 / paint speed per interval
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


def speed_cap(path, s: float, vmax: tuple) -> float:
    """Fastest path speed the velocity bounds (as given to TOPPRA) allow at s."""
    d = np.abs(path(np.array([s]), 1)[0, :4])
    v = np.r_[np.array(vmax) * VELOCITY_MARGIN, 1.0]
    return float(np.min(np.where(d > 1e-12, v / np.maximum(d, 1e-300), np.inf)))


_FREE_END: list = []


def free_end_toppra():
    """TOPPRA whose path may end at any speed up to ``end_cap`` rather than at one given speed:
    its controllable sets are computed once, from that range, and reused by the forward pass (which
    then ends as fast as the path allows). Built on first use: toppra is slow to import."""
    if not _FREE_END:
        import toppra.algorithm as algo

        class FreeEndTOPPRA(algo.TOPPRA):
            end_cap = 0.0
            _sets = None

            def compute_controllable_sets(self, sdmin, sdmax):
                if self._sets is None:
                    self._sets = super().compute_controllable_sets(0.0, self.end_cap)
                return self._sets

        _FREE_END.append(FreeEndTOPPRA)
    return _FREE_END[0]


def fastest_speeds(path, grid: np.ndarray, vmax: tuple, amax: tuple, free_start: bool,
                   free_end: bool) -> np.ndarray | None:
    """TOPPRA's path speeds passing the piece's ends at rest (a cusp) or, at a free end, as fast as
    the rest of the piece allows: the top of the first controllable set (a hair under, so rounding
    does not trip the solve), and wherever the forward pass arrives."""
    inst = free_end_toppra()(constraints(tuple(vmax), tuple(amax)), path, gridpoints=grid, solver_wrapper="seidel")
    inst.end_cap = speed_cap(path, grid[-1], vmax) if free_end else 0.0
    top = inst.compute_controllable_sets(0.0, 0.0)[0, 1]
    if not np.isfinite(top):
        return None
    _, sd, _ = inst.compute_parameterization(float(np.sqrt(top)) * (1 - 1e-6) if free_start else 0.0, 0.0)
    return sd if sd is not None and np.all(np.isfinite(sd)) else None


def solve_ends(path, grid: np.ndarray, vmax: tuple, amax: tuple, start: float, end: float) -> np.ndarray | None:
    """TOPPRA from ``start`` to ``end``, easing both (at last to rest) if that has no solution."""
    for f in (1.0, 0.97, 0.9, 0.7, 0.0):
        sd = toppra_speeds(path, grid, vmax, amax, start * f, end * f)
        if sd is not None:
            return sd
    return None


def solve_piece(path: NozzlePath, ss: np.ndarray, vmax: tuple, amax: tuple, grid_m: float,
                rate_hz: float, free_start: bool = False, free_end: bool = False) -> ConstantAcceleration:
    """The time-optimal motion along one piece's path, passing its free ends at the fastest
    controllable speed, re-solved until the motion between grid points keeps every bound: each
    re-solve splits the grid intervals (and their neighbours) where a check at twice the control
    rate found a bound broken, and solves again only a window around them, between the speeds
    already found at its ends (the whole piece when that fails)."""
    bound_v, bound_a = np.array(vmax), np.array(amax)
    probes, step = curvature_steps(path, ss, grid_m)
    grid = gridpoints(probes, step)
    sd = fastest_speeds(path, grid, vmax, amax, free_start, free_end)
    if sd is None:            # rare: TOPPRA finds no solution on this grid; try an even one, at rest
        grid = np.linspace(0, ss[-1], max(13, min(4000, int(ss[-1] / step.min()) + 1)))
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
            full = solve_ends(path, new_grid, vmax, amax, sd[0], sd[-1])
            return (new_grid, full) if full is not None else (grid, sd)
        new_sd[ia:ib + 1] = part
    return new_grid, new_sd


def prepare(vmax: tuple, amax: tuple) -> None:
    """Import toppra and build the constraints once, before worker processes fork (toppra is slow
    to import; forked workers inherit both)."""
    import toppra.algorithm  # noqa: F401
    constraints(tuple(vmax), tuple(amax))


def timed_piece(piece, index: int, vmax: tuple, amax: tuple, grid_m: float, rate_hz: float) -> TimedPiece:
    """A nozzle_paths.Piece of stroke ``index`` solved (pure, so pieces can be solved in any process)."""
    ss = path_coordinate(piece.way)
    path = NozzlePath(ss, piece.way)
    traj = solve_piece(path, ss, vmax, amax, grid_m, rate_hz, piece.free_start, piece.free_end)
    return TimedPiece(index, traj)


class TimedPiece:
    """A solved piece of one stroke: duration, samples, and position and velocity at both ends
    (where the travel before and after it starts and ends)."""

    def __init__(self, stroke: int, traj: ConstantAcceleration):
        self.stroke, self.traj = stroke, traj
        self.duration = float(traj.duration)
        ends = traj.grid[[0, -1]]
        q, d1 = traj.path(ends), traj.path(ends, 1)
        self.start, self.end = q[0, :3].copy(), q[1, :3].copy()
        self.start_velocity, self.end_velocity = d1[0, :3] * traj.sd[0], d1[1, :3] * traj.sd[-1]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Positions (N, 3) at times ``t`` from the piece's start."""
        return self.traj(np.clip(t, 0.0, self.duration))[:, :3]
