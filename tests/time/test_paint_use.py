"""The paint each can sprays, as inspect says it, against what the sim lays; the cans to buy."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "backends"))
from test_backends import on_machine, timed, tiny_job  # noqa: E402

from saypaint.backends.sim import SimConfig, simulate  # noqa: E402
from saypaint.compiler.time.paint_use import paint_use_figures  # noqa: E402
from saypaint.job.summary import format_summary, job_summary  # noqa: E402


@pytest.fixture(scope="module")
def job():
    return timed(tiny_job("two_cans"))


def test_the_paint_each_can_sprays_is_what_the_sim_lays(job):
    figures = paint_use_figures(job)
    assert set(figures["paint_use_ml"]) == {"red", "blue"}
    res = simulate(job, SimConfig(scale=2))
    pixel = (job.canvas.width_m / res.film.shape[1]) ** 2
    laid_ml = float(res.film.sum()) * pixel * 1e6
    assert figures["paint_use_total_ml"] == pytest.approx(laid_ml, rel=0.02)
    tr = job.trajectory
    sprayed_s = float(np.diff(tr.t)[tr.spray[:-1] & tr.spray[1:]].sum())
    assert figures["paint_use_total_ml"] == pytest.approx(job.motion.flow_m3_s * sprayed_s * 1e6, rel=0.05)


def test_the_cans_to_buy_follow_the_cans_capacity(job):
    use = paint_use_figures(job)["paint_use_ml"]
    assert paint_use_figures(job)["cans_to_buy"] == {"red": 1, "blue": 1}          # 400 mL holds it
    small = on_machine(job, can_capacity_ml=min(use.values()) / 2.5)
    cans = paint_use_figures(small)["cans_to_buy"]
    assert cans == {name: math.ceil(ml / (min(use.values()) / 2.5)) for name, ml in use.items()}
    assert min(cans.values()) == 3
    text = format_summary(job_summary(small))
    assert any(line.startswith("cans_to_buy") and ("red 3" in line or "blue 3" in line) for line in text.splitlines())
    assert any(line.startswith("paint_use_ml") and " mL" in line for line in text.splitlines())


def test_the_paint_each_can_sprays_is_the_sims_deposits_to_the_microlitre(job):
    from saypaint.backends.sim import deposits
    tr, motion = job.trajectory, job.motion
    on = np.flatnonzero(tr.spray)
    total = 0.0
    for run in np.split(on, np.flatnonzero(np.diff(on) != 1) + 1):
        ext = np.r_[run[0] - 1, run, run[-1] + 1]
        ext = ext[(ext >= 0) & (ext < len(tr.t))]
        total += deposits(tr.t[ext], tr.position[ext], tr.spray[ext], motion.spray_angle_rad, motion.flow_m3_s,
                          1 / tr.rate_hz)[3].sum()
    assert paint_use_figures(job)["paint_use_total_ml"] == pytest.approx(total * 1e6, abs=1e-6)
