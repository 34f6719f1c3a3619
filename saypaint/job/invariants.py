"""IR invariants checked between passes with ``--check``.

Construction already validates each field on its own; these checks relate fields to each other
and a job to the one it came from. ``saypaint.catalog.INVARIANTS`` names them and the step each
runs after.
"""
from __future__ import annotations

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Job


def strokes_on_canvas(before: Job | None, after: Job) -> list[str]:
    c = after.canvas
    problems = []
    for i, s in enumerate(after.strokes):
        x, y = s.points[:, 0], s.points[:, 1]
        tol = 1e-9
        if x.min() < -tol or y.min() < -tol or x.max() > c.width_m + tol or y.max() > c.height_m + tol:
            problems.append(f"stroke {i} leaves the {c.width_m}×{c.height_m} m canvas")
    return problems


def paints_match_palette(before: Job | None, after: Job) -> list[str]:
    if after.palette is None:
        return []
    rgb = after.palette.rgb_array()
    return [f"stroke {i} has paint {s.paint} but colour {s.color} differs from that can's {tuple(rgb[s.paint])}"
            for i, s in enumerate(after.strokes)
            if s.paint is not None and not np.allclose(s.color, rgb[s.paint], atol=1e-9)]


def trajectory_spray_matches_paint(before: Job | None, after: Job) -> list[str]:
    t = after.trajectory
    if t is None:
        return []
    bad = np.flatnonzero(t.spray & (t.paint < 0))
    return [f"trajectory sprays with no can loaded at t = {t.t[bad[0]]:.3f} s"] if len(bad) else []


def passes_do_not_drop_facets(before: Job | None, after: Job) -> list[str]:
    if before is None:
        return []
    lost = {"target", "prompt"} & (before.facets() - after.facets())
    return [f"the pass dropped the job's {name}" for name in sorted(lost)]


def check_invariants(pass_name: str, before: Job | None, after: Job) -> None:
    from saypaint.catalog import INVARIANTS, load
    problems = []
    for scope, ref in INVARIANTS.values():
        if scope is None or scope == pass_name:
            problems += load(ref)(before, after)
    if problems:
        more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
        raise SaypaintError(f"invariant check failed after '{pass_name}': {'; '.join(problems[:3])}{more}",
                            "this is a bug in that pass; rerun with --debug and report it")
