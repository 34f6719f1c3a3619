"""Shared fixtures: example inputs, a CLI runner that separates stdout and stderr, golden-file flag."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke

PLAIN_TIMING = {"valve_on_lead_s": 0.0, "valve_off_lead_s": 0.0, "path_grid_m": 0.004, "cusp_turns": False,
                "bend_tolerance": 0.0}
"""A hand-built trajectory's timing: no valve leads, the default path grid, no cusp turns or bends."""

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite tests/backends/golden/ from the current output instead of comparing")


@pytest.fixture
def update_golden(request) -> bool:
    return request.config.getoption("--update-golden")


@pytest.fixture
def examples() -> Path:
    return EXAMPLES


@pytest.fixture
def cli():
    """Run the saypaint CLI in-process; returns click's Result (exit_code, stdout, stderr)."""
    from saypaint.cli import main
    runner = CliRunner()

    def run(*args: str):
        return runner.invoke(main, [str(a) for a in args], catch_exceptions=True)
    return run


@pytest.fixture
def simple_svg(tmp_path) -> Path:
    p = tmp_path / "simple.svg"
    p.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="100" viewBox="0 0 200 100">'
        '<path d="M 10 50 L 190 50" stroke="#ff0000" stroke-width="4" fill="none"/>'
        '<path d="M 10 10 Q 100 90 190 10" stroke="blue" stroke-width="2" fill="none"/>'
        '</svg>')
    return p


def default_motion():
    """The motion model a compile gives a job when no option changes it."""
    from saypaint.compiler.time.motion import MotionConfig
    return MotionConfig().motion()


def fast_motion():
    """A fatter cap (0.57 mL/s): opaque strokes flown about as fast as the scenarios of the timing
    tests were drawn for (a 50 mm stroke at 0.25 m/s, a 20 mm one at the axes' 0.6 m/s)."""
    from saypaint.compiler.time.motion import MotionConfig
    return MotionConfig(flow_ml_s=0.57).motion()


def random_job(seed: int = 0, n: int = 5):
    """A job with awkward floats in every kind of field, for round-trip tests."""
    from saypaint.job.ir import Canvas, Job, JointTrajectory, Paint, Palette, Plan, Provenance, Stroke, Trajectory
    rng = np.random.default_rng(seed)
    canvas = Canvas(width_m=1.0 / 3, height_m=0.1 + 1e-17, background=(0.1, 0.2, 1 / 7),
                    raster_width=32, raster_height=10)
    strokes = tuple(Stroke(points=rng.uniform(0, 0.1, (4, 2)), widths=rng.uniform(1e-3, 1e-2, 4),
                           color=tuple(rng.uniform(0, 1, 3)), opacity=float(rng.uniform(0.1, 1)),
                           paint=int(i % 2)) for i in range(n))
    palette = Palette(paints=(Paint("a", strokes[0].color), Paint("b", (0.0, 0.5, 1.0))))
    strokes = tuple(s.__class__(points=s.points, widths=s.widths, color=palette.paints[s.paint].rgb,
                                opacity=s.opacity, paint=s.paint) for s in strokes)
    m = 7
    traj = Trajectory(t=np.cumsum(rng.uniform(0.001, 0.01, m)), position=rng.normal(size=(m, 3)),
                      spray=rng.uniform(size=m) > 0.5, paint=np.zeros(m, dtype=int), rate_hz=125.0,
                      **PLAIN_TIMING)
    jt = JointTrajectory(robot="ur5", joint_names=("a", "b"), t=traj.t, q=rng.normal(size=(m, 2)),
                         qd=rng.normal(size=(m, 2)), qdd=rng.normal(size=(m, 2)))
    target = rng.integers(0, 256, (10, 32, 3), dtype=np.uint8)
    return Job(canvas=canvas, strokes=strokes, palette=palette, plan=Plan(order=rng.permutation(n),
               reverse=rng.uniform(size=n) > 0.5), trajectory=traj, joint_trajectory=jt, target=target,
               prompt="ünïcode prompt", provenance=Provenance(seed=seed))


THREE_CANS = Palette(paints=(Paint("red", (0.9, 0.1, 0.1)), Paint("blue", (0.1, 0.2, 0.9)),
                          Paint("green", (0.1, 0.7, 0.2))))


def random_painted_job(seed: int, n: int, kinds=("bezier",)) -> Job:
    """Short random strokes in three cans on a 1 m canvas, flown with ``fast_motion``."""
    rng = np.random.default_rng(seed)
    strokes = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        start = rng.uniform(0.1, 0.9, 2)
        k = 4 if kind == "bezier" else int(rng.integers(2, 5))
        pts = np.clip(start + np.cumsum(rng.uniform(-0.06, 0.06, (k, 2)), 0), 0.0, 1.0)
        paint = int(rng.integers(0, 3))
        strokes.append(Stroke(points=pts, widths=np.full(k, rng.uniform(0.01, 0.04)), kind=kind,
                              color=THREE_CANS.paints[paint].rgb, paint=paint))
    return Job(canvas=Canvas(width_m=1, height_m=1, raster_width=96, raster_height=96), strokes=tuple(strokes),
               palette=THREE_CANS, motion=fast_motion())
