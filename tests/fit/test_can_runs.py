"""Strokes kept in can layers: the budget holds, strokes stay in their depth band, the optimiser's
moments move with their strokes, and a one-run fit gives a plan that changes cans once per can."""
import numpy as np
import pytest
import torch
from conftest import EXAMPLES

import saypaint
from saypaint.compiler.fit.can_runs import layered_order, permute_, runs_per_can
from saypaint.compiler.order.metrics import paint_changes, stroke_paints


@pytest.mark.parametrize("runs", [1, 2, 3, 5])
def test_layering_holds_the_budget_and_moves_strokes_only_within_their_band(runs):
    rng = np.random.default_rng(runs)
    for _ in range(20):
        n = int(rng.integers(1, 200))
        paint = rng.integers(0, 7, n)
        perm = layered_order(paint, runs)
        assert sorted(perm.tolist()) == list(range(n))
        assert runs_per_can(paint[perm]) <= runs
        band = np.arange(n) * runs // n
        assert np.array_equal(band[perm], band)                      # nobody leaves its band
        for can in np.unique(paint):                                  # a can's strokes keep their order
            mine = perm[paint[perm] == can]
            for b in range(runs):
                kept = mine[band[mine] == b]
                assert np.all(np.diff(kept) > 0)


def test_runs_per_can_counts_returns():
    assert runs_per_can(np.array([0, 0, 1, 0, 2, 1, 1])) == 2
    assert runs_per_can(np.array([3, 3, 3])) == 1
    assert runs_per_can(np.array([], dtype=int)) == 0


def test_the_optimiser_s_moments_move_with_their_strokes():
    x = torch.arange(6.0, requires_grad=True)
    opt = torch.optim.Adam([x], lr=0.1)
    (x * torch.arange(6.0)).sum().backward()
    opt.step()
    before = opt.state[x]["exp_avg"].clone()
    perm = np.array([5, 4, 3, 2, 1, 0])
    permute_([x], opt, perm)
    assert torch.equal(opt.state[x]["exp_avg"], before[torch.as_tensor(perm)])
    assert torch.allclose(x.detach()[0], torch.tensor(5.0) - 0.1, atol=1e-6)


@pytest.fixture(scope="module")
def small_picture_job():
    job = saypaint.load_input(EXAMPLES / "astronaut.png", raster=64)
    return saypaint.run_pass("motion", job)


def test_a_one_run_fit_gives_a_plan_that_changes_cans_once_per_can(small_picture_job):
    job = saypaint.run_pass("vectorize", small_picture_job, strokes=48, iterations=30, can_runs="1")
    paints = stroke_paints(job.strokes)
    used = len(np.unique(paints))
    assert used >= 4
    assert runs_per_can(paints) == 1                                  # the fit's own order, layered
    message = job.provenance.passes[-1].messages[-1][1]
    assert f"{used} cans painted in at most 1 run(s) each ({used - 1} can changes" in message
    planned = saypaint.run_pass("order", job)
    assert paint_changes(job.strokes, planned.plan.order) == used - 1
    free = saypaint.run_pass("vectorize", small_picture_job, strokes=48, iterations=30, can_runs="free")
    assert runs_per_can(stroke_paints(free.strokes)) > 1


def test_a_bad_budget_is_one_line(small_picture_job):
    with pytest.raises(saypaint.SaypaintError, match="can_runs.*vectorize.can_runs=1"):
        saypaint.run_pass("vectorize", small_picture_job, can_runs="none")
