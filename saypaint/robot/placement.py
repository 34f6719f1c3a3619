"""Where the canvas goes in front of the robot: a wall pose from a centre, a yaw and a tilt, and
``canvas_centre=auto``, which searches a coarse grid of distances, heights and tilts for the pose
that reaches every probe point of the job (the canvas's corners, edges and middle at the job's
painting standoffs, and at its travel height) with the most joint-limit margin and no collision of
the arm with the wall or itself at any probe.

The search is a reachability map, not a full solve: each candidate is rejected at its first probe
that no pose reaches, so most cost a few IK solves. The arm back end then solves the whole path at
the best candidate, and at the next best ones if a sample between the probes fails.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Canvas, Trajectory
from saypaint.options import check_range, option
from saypaint.robot.collisions import CollisionModel
from saypaint.robot.ik_path import PathIK

DISTANCES, HEIGHTS, TILTS = 6, 5, 3
"""The coarse grid over placement_distance_m, placement_height_m and placement_tilt_deg; the best
cell is then refined at half the step around it."""
MARGIN_STEP = 0.05
"""Margins this close count as equal, and the placement nearer the ranges' middle wins."""
PROBES_PER_SIDE = 5


@dataclass(frozen=True)
class PlacementOptions:
    """Where the search may put the canvas, and how closely the nozzle must reach it: the arm
    back end's options, which ``stations`` measures a window's reach with too."""

    canvas_yaw_deg: float = option(0.0, "rotation of the canvas about the base's z axis (degrees)")
    placement_distance_m: tuple[float, float] = option((0.3, 0.8), "auto placement: range of the canvas's "
                                                                   "distance in front of the base (m)")
    placement_height_m: tuple[float, float] = option((-0.1, 0.7), "auto placement: range of the canvas centre's "
                                                                  "height above the base (m)")
    placement_tilt_deg: tuple[float, float] = option((0.0, 0.0), "auto placement: range of the canvas's tilt "
                                                                 "(degrees)")
    reach_tolerance_m: float = option(1e-4, "largest nozzle position error accepted (m)")

    def __post_init__(self):
        check_range("reach_tolerance_m", self.reach_tolerance_m, 0, None, lo_open=True)
        for name in ("placement_distance_m", "placement_height_m", "placement_tilt_deg"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise SaypaintError(f"option '{name}' is {lo},{hi}: its low end is above its high end",
                                    f"give LOW,HIGH, e.g. --set arm.{name}={hi},{lo}")
        check_range("placement_tilt_deg", max(abs(v) for v in self.placement_tilt_deg), 0, 60)


def wall_pose(canvas: Canvas, centre, yaw_deg: float, tilt_deg: float = 0.0) -> np.ndarray:
    """Canvas frame in the base frame: a wall facing the robot (canvas x to the robot's right, y up,
    z towards the robot), its centre at ``centre``, its top leaning ``tilt_deg`` away from the
    robot, turned by ``yaw_deg`` about the base z axis."""
    facing = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ct, st = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    lean = np.array([[1.0, 0.0, 0.0], [0.0, ct, st], [0.0, -st, ct]])
    rot = yaw @ facing @ lean
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = np.asarray(centre, dtype=float) - rot @ np.array([canvas.width_m / 2, canvas.height_m / 2, 0.0])
    return pose


@dataclass
class Placement:
    centre: tuple[float, float, float]
    tilt_deg: float
    pose: np.ndarray
    margin: float
    """Smallest distance of any probe's joints from their limits, as a fraction of the joint's range."""
    tried: int


def probe_points(canvas: Canvas, traj: Trajectory) -> np.ndarray:
    """Canvas-frame points the arm must reach: a grid over everywhere the nozzle goes (travel moves
    may leave the painted area) at the lowest and highest painting standoff, and at the highest
    travel point."""
    painted = traj.position[traj.spray] if traj.spray.any() else traj.position
    lo, hi = traj.position[:, :2].min(axis=0), traj.position[:, :2].max(axis=0)
    xs = np.linspace(lo[0], hi[0], PROBES_PER_SIDE)
    ys = np.linspace(lo[1], hi[1], PROBES_PER_SIDE)
    grid = np.array([(x, y) for i, y in enumerate(ys) for x in (xs if i % 2 == 0 else xs[::-1])])  # a snake
    heights = sorted({float(painted[:, 2].min()), float(painted[:, 2].max()), float(traj.position[:, 2].max())})
    return np.vstack([np.column_stack([grid, np.full(len(grid), z)]) for z in heights])


def limit_margin(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    span = np.where(np.isfinite(upper - lower), upper - lower, np.inf)
    room = np.minimum(q - lower, upper - q) / span
    return float(np.min(np.where(np.isfinite(span), room, 0.5)))


def grid(cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t_lo, t_hi = cfg.placement_tilt_deg
    return (np.linspace(*cfg.placement_distance_m, DISTANCES), np.linspace(*cfg.placement_height_m, HEIGHTS),
            np.linspace(t_lo, t_hi, TILTS if t_lo < t_hi else 1))


def candidates(cfg) -> list[tuple[float, float, float]]:
    """(distance, height, tilt) over the coarse grid."""
    d, h, t = grid(cfg)
    return [(float(a), float(b), float(c)) for a in d for b in h for c in t]


def refinements(cfg, best: tuple[float, float, float]) -> list[tuple[float, float, float]]:
    """The cells at half the coarse step around ``best``, inside the ranges."""
    d, h, t = grid(cfg)
    steps = [(x[1] - x[0]) / 2 if len(x) > 1 else 0.0 for x in (d, h, t)]
    ranges = (cfg.placement_distance_m, cfg.placement_height_m, cfg.placement_tilt_deg)
    out = []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            for k in ((-1, 0, 1) if steps[2] else (0,)):
                c = tuple(float(np.clip(v + n * st, *r)) for v, n, st, r in zip(best, (i, j, k), steps, ranges))
                if c != best and c not in out:
                    out.append(c)
    return out


def preference(cfg, c: tuple[float, float, float], margin: float) -> tuple:
    """Most margin first (in MARGIN_STEP steps), then nearest the middle of the ranges."""
    mid = [np.mean(r) for r in (cfg.placement_distance_m, cfg.placement_height_m, cfg.placement_tilt_deg)]
    return (-math.floor(margin / MARGIN_STEP), float(np.hypot(c[0] - mid[0], c[1] - mid[1])), abs(c[2] - mid[2]))


def score(points: np.ndarray, pose: np.ndarray, path: PathIK, robot, collisions=None) -> float | None:
    """The placement's joint-limit margin over every probe, or None at the first probe no pose
    reaches (or, given a collision model, where the arm's pose collides)."""
    targets = points @ pose[:3, :3].T + pose[:3, 3]
    axis = -pose[:3, 2]
    q, worst = None, np.inf
    for p in targets:
        if q is not None:
            q1, ep, er, _ = path.ik.solve(q, p, axis)
            if not path.ok(ep, er):
                found = path.recover(p, axis, q)
                if found is None:
                    return None
                q1 = found[0]
        else:
            q1 = path.first(p, axis)
            _, ep, er, _ = path.ik.solve(q1, p, axis)
            if not path.ok(ep, er):
                return None
        q = q1
        worst = min(worst, limit_margin(q, robot.lower, robot.upper))
        if collisions is not None and collisions.contacts(q[None], first_only=True):
            return None
    return worst


def ranked_placements(canvas: Canvas, traj: Trajectory, robot, ik, cfg, keep: int = 3) -> list[Placement]:
    """The ``keep`` best placements that reach every probe, best first (empty if none does)."""
    points = probe_points(canvas, traj)
    path = PathIK(ik, robot, cfg.reach_tolerance_m, restarts=12)
    collisions = CollisionModel(robot, np.eye(4))
    c, s = math.cos(math.radians(cfg.canvas_yaw_deg)), math.sin(math.radians(cfg.canvas_yaw_deg))
    scored: dict[tuple[float, float, float], tuple[float, Placement]] = {}

    def evaluate(cells):
        for cell in cells:
            if cell in scored:
                continue
            dist, height, tilt = cell
            centre = (dist * c, dist * s, height)
            pose = wall_pose(canvas, centre, cfg.canvas_yaw_deg, tilt)
            collisions.set_canvas(pose)
            m = score(points, pose, path, robot, collisions)
            scored[cell] = (m, Placement(centre, tilt, pose, m if m is not None else -1.0, 0))

    evaluate(candidates(cfg))
    reachable = [cell for cell, (m, _) in scored.items() if m is not None]
    if reachable:
        evaluate(refinements(cfg, min(reachable, key=lambda x: preference(cfg, x, scored[x][0]))))
    ranked = sorted((cell for cell, (m, _) in scored.items() if m is not None),
                    key=lambda x: preference(cfg, x, scored[x][0]))
    out = [scored[cell][1] for cell in ranked[:keep]]
    for p in out:
        p.tried = len(scored)
    return out
