"""The precedences bound what every order they allow can change, pixel by pixel."""
import numpy as np
from conftest import default_motion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import saypaint
from saypaint.compiler.analysis.overlap import overlap_edges
from saypaint.compiler.order.occlusion import occlusion_edges
from saypaint.compiler.order.plan import precedence, respects
from saypaint.compiler.order.precedence import neighbour_lists
from saypaint.compiler.render.strokes import render_strokes
from saypaint.job.invariants import check_invariants
from saypaint.job.ir import Canvas, Job, Paint, Palette, Stroke

LINE = np.array([[0.2, 0.5], [0.4, 0.5], [0.6, 0.5], [0.8, 0.5]])
CANVAS = Canvas(width_m=1, height_m=1, raster_width=64, raster_height=64)
TOLERANCE = 0.5 / 255


def _job(strokes, colours) -> Job:
    palette = Palette(paints=tuple(Paint(f"can {k}", c) for k, c in enumerate(colours)))
    return Job(canvas=CANVAS, strokes=tuple(strokes), palette=palette, motion=default_motion())


def _change(job: Job, order) -> float:
    fit = render_strokes(job.strokes, job.canvas, profile="spray")
    return float(np.abs(render_strokes(job.strokes, job.canvas, order=order, profile="spray") - fit).max())


def _topological(n: int, edges: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """The order the precedences allow that always paints the ready stroke of least priority."""
    succ = neighbour_lists(edges, n, 0)
    waiting = np.bincount(edges[:, 1], minlength=n) if len(edges) else np.zeros(n, dtype=np.int64)
    order, done = [], np.zeros(n, dtype=bool)
    for _ in range(n):
        ready = np.flatnonzero((waiting == 0) & ~done)
        k = ready[np.argmin(priority[ready])]
        order.append(k)
        done[k] = True
        waiting[succ[k]] -= 1
    return np.array(order)


def test_faint_overlaps_that_add_up_at_a_pixel_stay_ordered():
    # Twenty-four faint strokes on one spot, black and white in turn: any two swap by 0.4 of a
    # level (α² = 0.0016), yet painted black first they lighten the spot by 16 levels. A pairwise
    # test lets every pair swap; the per-pixel budget orders enough of them (here, on so dense a
    # stack, nearly every black-white pair).
    colours = [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]
    job = _job(_faint_stack(colours), colours)
    black_first = np.r_[np.arange(0, 24, 2), np.arange(1, 24, 2)]
    assert _change(job, black_first) > 4 / 255
    prec = precedence(job, overlap_tolerance=TOLERANCE)
    assert 12 * 12 // 2 < len(prec.edges) <= 12 * 12
    assert not respects(black_first, prec)
    for seed in range(4):                         # the orders that sort by colour as far as the edges allow
        paint_first = _topological(24, prec.edges, np.arange(24) % 2 * 100 + np.random.default_rng(seed).random(24))
        assert _change(job, paint_first) <= TOLERANCE + 1e-6
    check_invariants("order", job, saypaint.run_pass("order", job))


def _faint_stack(colours) -> list[Stroke]:
    return [Stroke(points=LINE, widths=np.full(4, 0.1), color=colours[k % 2], paint=k % 2, opacity=0.04)
            for k in range(24)]


def test_faint_overlaps_are_weighed_by_how_far_apart_their_cans_are():
    # The same faint stack from two greys 0.002 apart: all 144 swaps together stay under the
    # budget, so none is ordered; from black and white nearly all are. Overlapping footprints are
    # ordered whatever the cans, as the plain rule says: opaque strokes of near greys keep their order.
    greys = [(0.5, 0.5, 0.5), (0.502, 0.5, 0.5)]
    assert len(occlusion_edges(_faint_stack(greys), CANVAS, overlap_tolerance=TOLERANCE)) == 0
    black_white = _faint_stack([(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)])
    assert len(occlusion_edges(black_white, CANVAS, overlap_tolerance=TOLERANCE)) > 100
    opaque = [Stroke(points=LINE + [0, 0.01 * k], widths=np.full(4, 0.06), color=greys[k % 2], paint=k % 2)
              for k in range(3)]
    # 0 and 2 share a can
    assert occlusion_edges(opaque, CANVAS, overlap_tolerance=TOLERANCE).tolist() == [[0, 1], [1, 2]]


def test_the_issues_rule_alone_orders_every_overlap_and_nothing_that_adds_up():
    # overlap_edges is the pair test without the per-pixel budget: on the black-and-white stack
    # every pair of different cans overlaps (the spray profile's peak α is 0.038, α² = 0.00145),
    # none by more than the budget, so the rule at the budget orders nothing (occlusion_edges:
    # over 100 pairs, above).
    stack = _faint_stack([(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)])
    assert len(overlap_edges(stack, CANVAS)) == 12 * 12
    assert len(overlap_edges(stack, CANVAS, overlap_tolerance=TOLERANCE)) == 0
    assert len(overlap_edges(stack, CANVAS, overlap_tolerance=0.0014)) == 12 * 12
    assert len(overlap_edges(stack, CANVAS, overlap_tolerance=0.0015)) == 0
    for seed in (1, 2):                           # in general: a subset of the budget's edges at the same test
        job = _faint_job(seed, 30)
        pairs = {tuple(e) for e in overlap_edges(job.strokes, CANVAS, overlap_tolerance=TOLERANCE).tolist()}
        budget = {tuple(e) for e in occlusion_edges(job.strokes, CANVAS, overlap_tolerance=TOLERANCE).tolist()}
        touching = {tuple(e) for e in overlap_edges(job.strokes, CANVAS).tolist()}
        assert pairs <= budget and pairs <= touching and len(pairs) > 0


def _faint_job(seed: int, n: int) -> Job:
    rng = np.random.default_rng(seed)
    colours = [tuple(rng.uniform(0, 1, 3)) for _ in range(4)]
    strokes = []
    for _ in range(n):
        start = rng.uniform(0.4, 0.6, 2)
        pts = start + np.cumsum(rng.uniform(-0.05, 0.05, (4, 2)), 0)
        k = int(rng.integers(0, 4))
        strokes.append(Stroke(points=pts, widths=np.full(4, rng.uniform(0.03, 0.12)), color=colours[k], paint=k,
                              opacity=float(rng.choice([0.04, 0.04, 0.3, 1.0]))))
    return _job(strokes, colours)


@settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40))
def test_no_order_the_precedences_allow_changes_a_pixel_by_more_than_the_tolerance(seed, n):
    job = _faint_job(seed, n)
    prec = precedence(job, overlap_tolerance=TOLERANCE)
    rng = np.random.default_rng(seed)
    paints = np.array([s.paint for s in job.strokes])
    priorities = [rng.random(n), -np.arange(n), paints + rng.random(n) / 2, -paints + rng.random(n) / 2]
    for priority in priorities:                   # random, reversed, and sorted by paint either way
        order = _topological(n, prec.edges, priority)
        assert respects(order, prec)
        assert _change(job, order) <= TOLERANCE + 1e-6


def test_footprints_worked_out_in_chunks_are_the_rows_of_one_pass():
    import torch
    from conftest import random_painted_job

    from saypaint.compiler.render.strokes import alpha_rows, footprints, pack_strokes
    job = random_painted_job(4, 60)
    tiles, strokes, alpha = footprints(job.strokes, job.canvas, chunk=7)
    whole = footprints(job.strokes, job.canvas, chunk=10 ** 6)
    assert np.array_equal(tiles, whole[0]) and np.array_equal(strokes, whole[1])
    assert np.all(np.diff(tiles) >= 0)                               # still tile-major, then by stroke
    st = pack_strokes(job.strokes, job.canvas, dtype=torch.float64)  # both agree with double precision
    exact = alpha_rows(st.points, st.widths, st.opacity, st.n_segments, job.canvas.raster_height,
                       job.canvas.raster_width, profile="spray").alpha.numpy()
    assert np.abs(alpha - exact).max() < 5e-3 and np.abs(whole[2] - exact).max() < 5e-3
