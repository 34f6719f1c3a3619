"""``cable`` back end: a planar four-cable robot (a carriage hung from four anchors on the wall).

The carriage's nozzle follows the trajectory's canvas (x, y); the standoff is fixed by the carriage
and so not commanded. Cable i's length at each sample is the distance from anchor i to the nozzle
(canvas frame, metres). Outputs: a CSV of t, L1..L4, spray, paint, and the JSON arrays such robots
take: t, x, y, spray (0/1) and colour index, plus the anchors. Standing still keeps only the ends of
the run (times are explicit).
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from saypaint.backends.programs import moving_samples
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class CableConfig:
    margin_m: float = option(0.2, "anchors sit this far outside the canvas corners (m), unless anchors is set")
    anchors: tuple[float, ...] = option((), "x1,y1,…,x4,y4 anchor positions in the canvas frame (m)")

    def __post_init__(self):
        check_range("margin_m", self.margin_m, 0, None)
        if self.anchors and len(self.anchors) != 8:
            raise SaypaintError(f"option 'anchors' needs 8 numbers (4 x,y pairs), got {len(self.anchors)}",
                                "use --set anchors=x1,y1,x2,y2,x3,y3,x4,y4")


def anchor_points(job: Job, cfg: CableConfig) -> np.ndarray:
    if cfg.anchors:
        return np.array(cfg.anchors, dtype=float).reshape(4, 2)
    w, h, m = job.canvas.width_m, job.canvas.height_m, cfg.margin_m
    return np.array([[-m, h + m], [w + m, h + m], [w + m, -m], [-m, -m]])  # TL, TR, BR, BL


def cable_lengths(job: Job, anchors: np.ndarray) -> np.ndarray:
    xy = job.trajectory.position[:, :2]
    return np.linalg.norm(xy[:, None, :] - anchors[None, :, :], axis=-1)


def cable_backend(job: Job, cfg: CableConfig, ctx: PassContext):
    """Four-cable planar robot: cable lengths over time, and x, y, spray, colour arrays."""
    anchors = anchor_points(job, cfg)
    tr = job.trajectory
    lengths = cable_lengths(job, anchors)
    keep = moving_samples(tr.position[:, :2], tr.spray, tr.paint)
    table = np.column_stack([tr.t[keep], lengths[keep], tr.spray[keep], tr.paint[keep]]).tolist()
    body = [("%.6f,%.6f,%.6f,%.6f,%.6f,%d,%d" % tuple(r)).replace("-0.000000", "0.000000") for r in table]
    lines = ["t,L1,L2,L3,L4,spray,paint"] + body
    six = lambda a: (np.round(np.asarray(a, dtype=float), 6) + 0.0).tolist()  # noqa: E731  (+0.0: no -0.0)
    arrays = {"anchors": six(anchors), "t": six(tr.t[keep]), "x": six(tr.position[keep, 0]),
              "y": six(tr.position[keep, 1]), "spray": tr.spray[keep].astype(int).tolist(),
              "color": tr.paint[keep].astype(int).tolist()}
    ctx.log(f"cable lengths {lengths.min():.3f}–{lengths.max():.3f} m for {len(tr.t)} samples")
    return job, {"cables.csv": ("\n".join(lines) + "\n").encode(),
                 "cables.json": (json.dumps(arrays, separators=(",", ":")) + "\n").encode()}
