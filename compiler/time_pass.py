"""``time`` pass: the plan becomes a timed nozzle trajectory sampled at the control rate.

Standoff from width. A spray cap makes a cone of full angle θ, so at standoff d it paints a spot of
diameter w = 2·d·tan(θ/2): d = w / (2·tan(θ/2)), clamped to [d_min, d_max]; a stroke whose width
needs a standoff outside that range by more than 0.5 % cannot be painted with this cap and is
reported (all of them in one error, with the range of widths the cap can make).

Flux model. The cap delivers paint at a volume flow Q (mL/s); sweeping a band of width w at speed v
lays Q / (v·w) of paint per unit area. To lay the target wet film h (µm), the nozzle may go at most
v_paint = Q / (h·w) along the canvas; slower lays more (which the simulated canvas shows).

Each stroke's nozzle path (x, y, z = standoff, plus an extra axis τ = ∫ ds / v_paint(s), the
"paint time" along the canvas, whose velocity bound is 1 — exactly ds/dt ≤ v_paint(s), also where
the width varies along the stroke) is time-parameterised by TOPPRA (seidel solver) under
per-axis velocity and acceleration bounds, from rest to rest. Duplicate points are dropped, straight
runs densified so the spline follows them, the path is split where it turns by more than 30° (the
nozzle stops at such a corner, still spraying, rather than swinging wide), and a stroke with no
length is a dot:
a dwell laying the film over its spot. Travel between strokes: spray off, lift to the safe standoff
while moving, a straight rest-to-rest move in the canvas plane (trapezoidal, time-optimal under the
same bounds), lowering to the next start; a can change waits ``can_change_s`` at the safe standoff.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.ir import Job, Trajectory
from saypaint.options import check_range, option
from saypaint.passes import PassContext, config_from_provenance, register_pass
from saypaint.summary import register_figures

from .plan_metrics import sequence_ends, stroke_paints


@dataclass(frozen=True)
class TimeConfig:
    spray_angle_deg: float = option(30.0, "full angle θ of the cap's spray cone (degrees)")
    min_standoff_m: float = option(0.01, "closest the nozzle may paint from the canvas (m)")
    max_standoff_m: float = option(0.30, "farthest the nozzle may paint from the canvas (m)")
    flow_ml_s: float = option(0.5, "paint flow of the cap Q (mL/s)")
    film_um: float = option(40.0, "target wet film thickness h (µm); sets the paint speed Q/(h·w)")
    max_velocity: tuple[float, float, float] = option((0.6, 0.6, 0.4), "velocity bound per axis x,y,z (m/s)")
    max_acceleration: tuple[float, float, float] = option((3.0, 3.0, 3.0), "acceleration bound per axis x,y,z (m/s²)")
    retract_m: float = option(0.01, "lift above the higher of the two standoffs during travel (m)")
    can_change_s: float = option(15.0, "time to change the spray can (s)")
    valve_on_lead_s: float = option(0.04, "valve opening latency: programs command it this much earlier (s)")
    valve_off_lead_s: float = option(0.02, "valve closing latency: programs command it this much earlier (s)")
    rate_hz: float = option(125.0, "control rate the trajectory is sampled at (Hz)")
    grid_m: float = option(0.004, "TOPPRA grid spacing along each stroke (m)")

    def __post_init__(self):
        check_range("spray_angle_deg", self.spray_angle_deg, 1, 170)
        check_range("min_standoff_m", self.min_standoff_m, 0, None, lo_open=True)
        if self.max_standoff_m <= self.min_standoff_m:
            raise SaypaintError("max_standoff_m must exceed min_standoff_m", "set min_standoff_m < max_standoff_m")
        check_range("flow_ml_s", self.flow_ml_s, 0, None, lo_open=True)
        check_range("film_um", self.film_um, 0, None, lo_open=True)
        for name in ("max_velocity", "max_acceleration"):
            if any(v <= 0 for v in getattr(self, name)):
                raise SaypaintError(f"option '{name}' needs three positive values", f"use --set {name}=1,1,0.5")
        check_range("retract_m", self.retract_m, 0, None)
        check_range("can_change_s", self.can_change_s, 0, None)
        check_range("valve_on_lead_s", self.valve_on_lead_s, 0, 5)
        check_range("valve_off_lead_s", self.valve_off_lead_s, 0, 5)
        check_range("rate_hz", self.rate_hz, 1, 10000)
        check_range("grid_m", self.grid_m, 1e-4, 0.1)

    @property
    def tan_half(self) -> float:
        return math.tan(math.radians(self.spray_angle_deg) / 2)

    def standoff(self, width):
        return np.asarray(width) / (2 * self.tan_half)

    def paint_speed(self, width):
        """v = Q / (h·w), m/s (Q in m³/s, h in m)."""
        return (self.flow_ml_s * 1e-6) / (self.film_um * 1e-6 * np.asarray(width))


# ---------------------------------------------------------------- rest-to-rest straight moves

def move_time(distance: float, vmax: float, amax: float) -> float:
    """Minimum time of a rest-to-rest move along a line (trapezoid or triangle profile)."""
    if distance <= 0:
        return 0.0
    if distance <= vmax * vmax / amax:
        return 2 * math.sqrt(distance / amax)
    return distance / vmax + vmax / amax


def move_profile(t: np.ndarray, distance: float, duration: float, amax: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration along a rest-to-rest move of ``distance`` in ``duration``,
    using the trapezoid with acceleration ``amax`` that takes exactly that long."""
    if distance <= 0 or duration <= 0:
        z = np.zeros_like(t)
        return z, z, z
    # Cruise speed v solving duration = distance / v + v / amax (the slower root fits the time).
    disc = max(duration * duration - 4 * distance / amax, 0.0)
    v = (duration - math.sqrt(disc)) * amax / 2
    ta = v / amax
    t = np.clip(t, 0, duration)
    acc_phase, dec_phase = t < ta, t > duration - ta
    s = np.where(acc_phase, 0.5 * amax * t ** 2,
                 np.where(dec_phase, distance - 0.5 * amax * (duration - t) ** 2, 0.5 * amax * ta ** 2 + v * (t - ta)))
    sd = np.where(acc_phase, amax * t, np.where(dec_phase, amax * (duration - t), v))
    sdd = np.where(acc_phase, amax, np.where(dec_phase, -amax, 0.0))
    return s, sd, sdd


def line_limits(direction: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[float, float]:
    """Scalar speed and acceleration along a unit direction that respect every axis bound."""
    d = np.abs(direction)
    with np.errstate(divide="ignore"):
        v = np.min(np.where(d > 1e-12, vmax / d, np.inf))
        a = np.min(np.where(d > 1e-12, amax / d, np.inf))
    return float(v), float(a)


@dataclass
class Segment:
    """A piece of the trajectory: duration and a sampler t ↦ (positions, spray)."""

    duration: float
    sample: object
    spray: bool
    stroke: int
    paint: int


def travel_segment(p0: np.ndarray, p1: np.ndarray, cfg: TimeConfig, dwell: float, paint_before: int,
                   paint_after: int) -> Segment:
    """Lift, cross, lower, with lift and lower overlapping the crossing. A can change first lifts
    straight up, waits ``dwell`` there standing still (the can is swapped halfway), then crosses."""
    vmax, amax = np.array(cfg.max_velocity), np.array(cfg.max_acceleration)
    safe = max(p0[2], p1[2]) + cfg.retract_m
    delta = p1[:2] - p0[:2]
    dist = float(np.linalg.norm(delta))
    u = delta / dist if dist > 0 else np.array([1.0, 0.0])
    v_xy, a_xy = line_limits(np.r_[u, 0.0], vmax, amax)
    t_xy = move_time(dist, v_xy, a_xy)
    up, down = safe - p0[2], safe - p1[2]
    t_up, t_down = move_time(up, vmax[2], amax[2]), move_time(down, vmax[2], amax[2])
    if dwell > 0:
        t_lift, t_cross = t_up, max(t_xy, t_down)     # lift alone, dwell, then cross and lower
        lift_during_cross = 0.0
    else:
        t_lift, t_cross = 0.0, max(t_xy, t_up + t_down)
        lift_during_cross = up
    pre = t_lift + dwell
    duration = pre + t_cross

    def sample(t):
        tc = np.clip(t - pre, 0.0, t_cross)
        if dist > 0:
            s, _, _ = move_profile(tc, dist, t_cross, a_xy)
        else:
            s = np.zeros_like(t)
        xy = p0[:2] + s[:, None] * u
        if dwell > 0:
            z_up, _, _ = move_profile(np.minimum(t, t_lift), up, t_lift, amax[2])
        else:
            z_up, _, _ = move_profile(np.minimum(tc, t_up), lift_during_cross, t_up, amax[2])
        z_down, _, _ = move_profile(np.clip(tc - (t_cross - t_down), 0, t_down), down, t_down, amax[2])
        z = p0[2] + z_up - z_down
        paint = np.where(t < t_lift + dwell / 2, paint_before, paint_after) if dwell > 0 else \
            np.full(len(t), paint_after)
        return np.column_stack([xy, z]), paint
    return Segment(duration, sample, False, -1, paint_after)


# ---------------------------------------------------------------- strokes through TOPPRA

def stroke_path(points: np.ndarray, widths: np.ndarray, cfg: TimeConfig):
    """(M, 4) waypoints (x, y, standoff, paint time τ), duplicates removed and straight runs
    densified to the grid spacing."""
    pts = np.column_stack([points, cfg.standoff(widths)])
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-7]
    pts, w = pts[keep], np.asarray(widths)[keep]
    if len(pts) >= 2:
        dense, dw = [pts[0]], [w[0]]
        for a, b, wa, wb in zip(pts[:-1], pts[1:], w[:-1], w[1:]):
            k = max(1, int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / cfg.grid_m)))
            f = np.arange(1, k + 1)[:, None] / k
            dense.extend(a + f * (b - a))
            dw.extend(wa + f[:, 0] * (wb - wa))
        pts, w = np.array(dense), np.array(dw)
    ds = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    v = cfg.paint_speed((w[1:] + w[:-1]) / 2) if len(w) > 1 else np.zeros(0)
    tau = np.r_[0.0, np.cumsum(ds / v)] if len(ds) else np.zeros(1)
    return np.column_stack([pts, tau])


_CONSTRAINTS: dict = {}
GRID_MARGIN = 0.8  # TOPPRA bounds hold at grid points; 80 % of them keeps most samples in between inside


def constraints(cfg: TimeConfig, margin: float = GRID_MARGIN):
    """TOPPRA's velocity and acceleration constraints, built once per configuration (their
    constructors are costly): x, y, z bounds (times GRID_MARGIN: TOPPRA enforces them at its grid
    points only), and dτ/dt ≤ 1 on the paint-time axis."""
    key = (cfg.max_velocity, cfg.max_acceleration, margin)
    if key not in _CONSTRAINTS:
        import toppra.constraint as constraint
        vmax = np.r_[np.array(cfg.max_velocity) * margin, 1.0]
        amax = np.r_[np.array(cfg.max_acceleration) * margin, 1e6]
        _CONSTRAINTS[key] = [
            constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
            constraint.JointAccelerationConstraint(np.column_stack([-amax, amax]),
                                                   discretization_scheme=constraint.DiscretizationType.Interpolation)]
    return _CONSTRAINTS[key]


def toppra_stroke(way: np.ndarray, cfg: TimeConfig):
    """Time-optimal rest-to-rest parameterisation of one stroke path; returns a trajectory object.

    TOPPRA enforces the bounds at grid points; the result is checked between them (analytic
    derivatives at twice the control rate) and re-solved on a finer grid with more margin
    where a tight curve breaks a bound there."""
    import toppra as ta
    import toppra.algorithm as algo

    ss = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(way[:, :3], axis=0), axis=1))]
    path = ta.SplineInterpolator(ss, way)
    vmax, amax = np.array(cfg.max_velocity), np.array(cfg.max_acceleration)
    grid, margin = cfg.grid_m, GRID_MARGIN
    for attempt in range(4):
        n_grid = int(np.clip(ss[-1] / grid, 12, 4000)) + 1
        inst = algo.TOPPRA(constraints(cfg, margin), path, gridpoints=np.linspace(0, ss[-1], n_grid),
                           solver_wrapper="seidel")
        traj = inst.compute_trajectory(0.0, 0.0)
        if traj is None:
            raise RuntimeError("TOPPRA found no parameterisation")
        ts = np.linspace(0, traj.duration, max(8, int(traj.duration * cfg.rate_hz * 2)))
        ok = (np.all(np.abs(traj(ts, 1)[:, :3]) <= vmax * 1.001)
              and np.all(np.abs(traj(ts, 2)[:, :3]) <= amax * 1.001))
        if ok:
            return traj
        grid, margin = grid / 2, margin * 0.85
    return traj


CORNER_DEG = 30.0


def corner_splits(way: np.ndarray) -> list[int]:
    """Indices where the path turns by more than CORNER_DEG: the nozzle stops there, spraying."""
    d = np.diff(way[:, :2], axis=0)
    n = np.linalg.norm(d, axis=1)
    d = d / np.maximum(n, 1e-12)[:, None]
    cos = np.einsum("ij,ij->i", d[:-1], d[1:])
    return [int(i) + 1 for i in np.flatnonzero(cos < np.cos(np.radians(CORNER_DEG)))]


def stroke_segment(points, widths, cfg: TimeConfig, stroke: int, paint: int) -> Segment:
    way = stroke_path(points, widths, cfg)
    if len(way) < 2 or way[-1, 3] < 1e-9 and np.linalg.norm(way[-1, :3] - way[0, :3]) < 1e-6:
        # A dot: dwell long enough to lay the film over the spot.
        w = float(np.max(widths))
        dwell = cfg.film_um * 1e-6 * math.pi * (w / 2) ** 2 / (cfg.flow_ml_s * 1e-6)
        p = way[0, :3]
        return Segment(dwell, lambda t: (np.repeat(p[None], len(t), 0), np.full(len(t), paint)), True, stroke, paint)
    cuts = [0] + corner_splits(way) + [len(way) - 1]
    pieces = [toppra_stroke(way[a:b + 1], cfg) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
    ends = np.cumsum([p.duration for p in pieces])
    starts = ends - np.array([p.duration for p in pieces])

    def sample(t):
        out = np.empty((len(t), 3))
        which = np.clip(np.searchsorted(ends, t, side="right"), 0, len(pieces) - 1)
        for k in np.unique(which):
            m = which == k
            out[m] = pieces[k](np.clip(t[m] - starts[k], 0, pieces[k].duration))[:, :3]
        return out, np.full(len(t), paint)
    return Segment(float(ends[-1]), sample, True, stroke, paint)


def check_widths(job: Job, cfg: TimeConfig) -> None:
    lo, hi = cfg.min_standoff_m, cfg.max_standoff_m
    bad = []
    for i, s in enumerate(job.strokes):
        d = cfg.standoff(s.widths)
        if d.min() < lo * 0.995 or d.max() > hi * 1.005:
            bad.append(f"{i} ({s.widths.min() * 1000:.1f}–{s.widths.max() * 1000:.1f} mm)")
    if bad:
        w_lo, w_hi = 2 * lo * cfg.tan_half, 2 * hi * cfg.tan_half
        more = f" and {len(bad) - 8} more" if len(bad) > 8 else ""
        raise SaypaintError(f"{len(bad)} stroke(s) are wider or narrower than the cap can spray: strokes "
                            f"{', '.join(bad[:8])}{more}; this cap ({cfg.spray_angle_deg:g}° cone, standoff "
                            f"{lo:g}–{hi:g} m) paints widths {w_lo * 1000:.1f}–{w_hi * 1000:.1f} mm",
                            "change spray_angle_deg or the standoff range, or refit with widths in that range")


def fewest_changes(job: Job) -> int:
    """A lower bound on can changes: one fewer than the paints used, and at least the longest chain of
    precedences (consecutive strokes on a chain differ in paint, so every link is a change)."""
    from .order_pass import OrderConfig, heights, precedence
    cfg = config_from_provenance(job, "order", OrderConfig)
    chain = int(heights(precedence(job, cfg.profile, "cpu", cfg.overlap_tolerance)).max(initial=0))
    return max(len(np.unique(stroke_paints(job.strokes))) - 1, chain)


def lower_bound_s(job: Job, cfg: TimeConfig, changes: int | None = None) -> float:
    """Paint length / paint speed + the fastest straight travel moves + the fewest can changes."""
    order, reverse = job.plan.order, job.plan.reverse
    vmax, amax = np.array(cfg.max_velocity), np.array(cfg.max_acceleration)
    paint = 0.0
    for s in job.strokes:
        pts = s.sample()
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        w = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(s.widths)), s.widths)
        v = np.minimum(cfg.paint_speed((w[1:] + w[:-1]) / 2), min(vmax[:2]))
        paint += float((seg / v).sum())
    start, end = sequence_ends(job.strokes, order, reverse)
    travel = 0.0
    for a, b in zip(end[:-1], start[1:]):
        d = b - a
        dist = float(np.linalg.norm(d))
        if dist > 0:
            v, acc = line_limits(np.r_[d / dist, 0.0], vmax, amax)
            travel += move_time(dist, v, acc)
    changes = fewest_changes(job) if changes is None else changes
    return paint + travel + changes * cfg.can_change_s


@register_pass("time", TimeConfig, requires=("plan",), provides=("trajectory",))
def time_pass(job: Job, cfg: TimeConfig, ctx: PassContext) -> Job:
    """Plan → nozzle trajectory: standoff from width, TOPPRA under paint-speed and axis bounds, travel moves."""
    check_widths(job, cfg)
    paints = stroke_paints(job.strokes) if all(s.paint is not None for s in job.strokes) else \
        np.zeros(len(job.strokes), dtype=np.int64)
    segments: list[Segment] = []
    prev_end, prev_paint = None, -1
    for k in ctx.progress(range(len(job.plan.order)), total=len(job.plan.order), desc="time"):
        i, rev = int(job.plan.order[k]), bool(job.plan.reverse[k])
        s = job.strokes[i]
        pts = s.sample()[::-1] if rev else s.sample()
        widths = np.interp(np.linspace(0, 1, len(pts)), np.linspace(0, 1, len(s.widths)),
                           s.widths[::-1] if rev else s.widths)
        seg = stroke_segment(pts, widths, cfg, i, int(paints[i]))
        start = np.r_[pts[0], cfg.standoff(widths[0])]
        if prev_end is None:
            # Wait at the first start, spray off, long enough for the valve to be opened in time.
            wait = max(cfg.valve_on_lead_s, 1.0 / cfg.rate_hz)
            segments.append(Segment(wait, lambda t, p=start, c=int(paints[i]): (np.repeat(p[None], len(t), 0),
                                                                                 np.full(len(t), c)),
                                    False, -1, int(paints[i])))
        if prev_end is not None:
            dwell = cfg.can_change_s if paints[i] != prev_paint else 0.0
            segments.append(travel_segment(prev_end, start, cfg, dwell, prev_paint, int(paints[i])))
        segments.append(seg)
        prev_end = np.r_[pts[-1], cfg.standoff(widths[-1])]
        prev_paint = int(paints[i])
    traj = sample_segments(segments, cfg)
    paint_time = float(np.count_nonzero(traj.spray)) / cfg.rate_hz
    # The lower bound and the ratio to it are figures of `saypaint inspect` (time_figures): computing
    # them needs the order pass's precedence graph again, which this pass has no use for.
    ctx.log(f"trajectory {traj.duration_s:.1f} s ({paint_time:.1f} s spraying) at {cfg.rate_hz:g} Hz, "
            f"{len(traj.t)} samples")
    return job.replace(trajectory=traj, joint_trajectory=None)


def sample_segments(segments: list[Segment], cfg: TimeConfig) -> Trajectory:
    """Sample every segment on one global clock at the control rate (strictly increasing times)."""
    dt = 1.0 / cfg.rate_hz
    ts, pos, spray, paint, stroke = [], [], [], [], []
    t0 = 0.0
    for seg in segments:
        n0 = int(math.ceil(t0 / dt - 1e-9))
        n1 = int(math.ceil((t0 + seg.duration) / dt - 1e-9))
        t = np.arange(n0, n1) * dt
        if len(t):
            p, pt = seg.sample(t - t0)
            ts.append(t)
            pos.append(p)
            spray.append(np.full(len(t), seg.spray))
            paint.append(pt)
            stroke.append(np.full(len(t), seg.stroke))
        t0 += seg.duration
    last = segments[-1]
    end_p, end_paint = last.sample(np.array([last.duration]))
    ts.append(np.array([max(t0, (ts[-1][-1] + dt) if ts else 0.0)]))
    pos.append(end_p)
    spray.append(np.array([False]))
    paint.append(end_paint)
    stroke.append(np.array([-1]))
    return Trajectory(t=np.concatenate(ts), position=np.concatenate(pos), spray=np.concatenate(spray),
                      paint=np.concatenate(paint), rate_hz=cfg.rate_hz, stroke=np.concatenate(stroke),
                      valve_on_lead_s=cfg.valve_on_lead_s, valve_off_lead_s=cfg.valve_off_lead_s)


@register_figures
def time_figures(job: Job) -> dict:
    t = job.trajectory
    if t is None or len(t.t) < 2:
        return {}
    dt = np.diff(t.t)
    spraying = float(dt[t.spray[:-1]].sum())
    changes = int(np.count_nonzero((t.paint[1:] != t.paint[:-1]) & (t.paint[:-1] >= 0)))
    out = {"paint_time_s": spraying, "travel_time_s": t.duration_s - spraying, "trajectory_paint_changes": changes}
    if job.plan is not None and any(r.name == "time" for r in job.provenance.passes):
        cfg = config_from_provenance(job, "time", TimeConfig)
        fewest = fewest_changes(job)
        bound = lower_bound_s(job, cfg, fewest)
        out["can_change_time_s"] = changes * cfg.can_change_s
        out["fewest_paint_changes"] = fewest
        out["duration_lower_bound_s"] = bound
        out["duration_over_bound"] = t.duration_s / bound if bound > 0 else None
    return out
