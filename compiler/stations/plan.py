"""``stations`` pass: where an arm's base stands to paint a canvas larger than its reach.

Off by default (``poses=none``: one base pose, as the arm back end places it). Otherwise each
stroke must lie wholly inside the reach window of some station (``stations.windows``):
* ``rail``: one row along the canvas's x, the fewest that cover every stroke;
* ``grid``: rows and columns in the canvas plane (a mobile base with a lift, or a floor canvas);
* ``auto``: a rail where the canvas's strokes fit one window's height (and its width holds the
  widest stroke), else a grid;
* explicit offsets ``x,y;x,y;…`` (m): the base moved by that much along the canvas's x and y.
The window is the arm's reach from one base pose (``saypaint.robot.reach_window``, measured for
the job's machine), or given. The order pass then chooses the visits (a station may be visited again where
precedences cross between stations) and the order within each; the time pass moves the base.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.compiler.stations.windows import grid_offsets, inside, rail_offsets, stroke_extents
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Stations
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class StationsConfig:
    poses: str = option("none", "base poses: none (one), auto (a rail if the strokes fit one window's height, else "
                                "a grid), rail, grid, or explicit offsets 'x,y;x,y;...' along the canvas (m)")
    window_m: tuple[float, float] = option((0.0, 0.0), "the part of the canvas the arm paints from one station, "
                                                       "W,H (m; 0,0: measured for the robot)")
    margin_m: float = option(0.06, "room kept inside a window round each stroke for its run-ups and travel (m)")
    speed_m_s: float = option(0.1, "base speed between stations (m/s)")
    settle_s: float = option(10.0, "time a base move takes besides the travel: starting, stopping, settling (s)")

    def __post_init__(self):
        check_range("margin_m", self.margin_m, 0, 1)
        check_range("speed_m_s", self.speed_m_s, 0, 10, lo_open=True)
        check_range("settle_s", self.settle_s, 0, 3600)
        for v in self.window_m:
            check_range("window_m", v, 0, 10)
        if (self.window_m[0] > 0) != (self.window_m[1] > 0):
            raise SaypaintError(f"option 'window_m' is {self.window_m[0]},{self.window_m[1]}",
                                "give both sides, or 0,0 to measure the window for the robot")
        explicit_offsets(self.poses)


def explicit_offsets(poses: str) -> np.ndarray | None:
    """The offsets of ``x,y;x,y;…``, or None for a named layout."""
    if poses in ("none", "auto", "rail", "grid"):
        return None
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in poses.split(";") if p.strip()]
        if not pts or any(len(p) != 2 or not np.all(np.isfinite(p)) for p in pts):
            raise ValueError
    except ValueError:
        raise SaypaintError(f"option 'poses' is {poses!r}",
                            "use none, auto, rail, grid, or offsets like 0,0;0.5,0 (metres along the canvas)") from None
    return np.array(pts, dtype=np.float64)


def measured_window(job: Job, height_m: float | None) -> tuple[float, float]:
    """The window the job's machine reaches from one base pose, placed as the arm back end places
    a canvas by default."""
    from saypaint.robot.machine import job_machine
    from saypaint.robot.placement import PlacementOptions
    from saypaint.robot.reach_window import reach_window
    return reach_window(job_machine(job), PlacementOptions(), job.motion, height_m)


def stations_pass(job: Job, cfg: StationsConfig, ctx: PassContext) -> Job:
    """Base poses that put every stroke wholly inside one station's reach (none by default)."""
    later = {"plan": None, "trajectory": None, "joint_trajectory": None}    # planned for other stations
    if cfg.poses == "none" or not job.strokes:
        return job.replace(stations=None, **(later if job.stations is not None else {}))
    lo, hi = stroke_extents(job.strokes, cfg.margin_m)
    span = hi.max(axis=0) - lo.min(axis=0)
    given = explicit_offsets(cfg.poses)
    layout = "explicit" if given is not None else cfg.poses
    window = cfg.window_m if cfg.window_m[0] > 0 else None
    widest = float((hi - lo)[:, 0].max())
    if layout == "auto":
        if window is None:
            try:                                         # a rail, unless it cannot hold the widest stroke
                window = measured_window(job, float(span[1]))
                layout = "rail" if window[0] >= widest else "grid"
            except SaypaintError:
                layout = "grid"
            if layout == "grid":
                window = measured_window(job, None)
        else:
            layout = "rail" if span[1] <= window[1] else "grid"
    elif window is None:
        window = measured_window(job, float(span[1]) if layout == "rail" else None)
    biggest = hi - lo
    wide = np.flatnonzero(np.any(biggest > np.asarray(window) + 1e-9, axis=1))
    if len(wide):
        raise SaypaintError(f"{len(wide)} stroke(s) with their {cfg.margin_m * 1000:.0f} mm margin are larger than "
                            f"the {window[0]:.2f} × {window[1]:.2f} m window one station reaches (first: "
                            f"{wide[:5].tolist()})",
                            "fit shorter strokes, lower stations.margin_m, or use a robot with a longer reach")
    if layout == "rail" and span[1] > window[1] + 1e-9:
        raise SaypaintError(f"the strokes span {span[1]:.2f} m in height and a station reaches {window[1]:.2f} m",
                            "use stations.poses=grid (rows as well as columns) or auto")
    offsets = given if given is not None else (rail_offsets if layout == "rail" else grid_offsets)(lo, hi, window)
    cover = inside(lo, hi, offsets, window)
    missed = np.flatnonzero(~cover.any(axis=1))
    if len(missed):
        raise SaypaintError(f"{len(missed)} stroke(s) lie wholly inside no station's window (first: "
                            f"{missed[:5].tolist()})", "add stations, or move them (stations.poses=x,y;x,y;...)")
    stations = Stations(offsets=offsets, window_m=tuple(window), layout=layout, speed_m_s=cfg.speed_m_s,
                        settle_s=cfg.settle_s, margin_m=cfg.margin_m)
    ctx.log(f"{len(offsets)} stations ({layout}) for a {window[0]:.2f} × {window[1]:.2f} m window; each stroke fits "
            f"{cover.sum(axis=1).min()}–{cover.sum(axis=1).max()} of them")
    return job.replace(stations=stations, **later)
