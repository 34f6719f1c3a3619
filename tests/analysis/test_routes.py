"""The travel bound never exceeds the shortest order the precedences allow, and the precedences raise it."""
import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import saypaint
from saypaint.compiler.analysis.routes import least_travel_m, next_allowed
from saypaint.compiler.order.precedence import neighbour_lists


def _shortest_travel(first, last, edges) -> float:
    """Brute force: every order keeping the edges, every stroke in either direction."""
    n = len(first)
    best = np.inf
    for order in itertools.permutations(range(n)):
        pos = np.argsort(order)
        if any(pos[i] > pos[j] for i, j in edges):
            continue
        for flips in itertools.product((False, True), repeat=n):
            start = [last[k] if f else first[k] for k, f in zip(order, flips)]
            end = [first[k] if f else last[k] for k, f in zip(order, flips)]
            best = min(best, sum(np.hypot(*(start[k + 1] - end[k])) for k in range(n - 1)))
    return best


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6), density=st.floats(0, 0.7))
def test_bound_never_exceeds_the_shortest_allowed_order(seed, n, density):
    rng = np.random.default_rng(seed)
    first, last = rng.uniform(0, 1, (n, 2)), rng.uniform(0, 1, (n, 2))
    edges = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < density],
                     dtype=np.int64).reshape(-1, 2)
    bound = least_travel_m(first, last, neighbour_lists(edges, n, 0))
    free = least_travel_m(first, last, neighbour_lists(np.zeros((0, 2), dtype=np.int64), n, 0))
    assert free - 1e-9 <= bound <= _shortest_travel(first, last, edges.tolist()) + 1e-9


def test_a_chain_that_forces_back_and_forth_is_bounded_exactly():
    # Dots at x = 0, 1, 0, 1, each forced after the last: the only order travels 3 m. Without the
    # chain both dots at 0 could be painted together, then both at 1: 1 m, and the relaxation,
    # which does not make the hops one connected path, pairs them up for 0 m.
    dots = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    chain = np.array([[0, 1], [1, 2], [2, 3]])
    assert least_travel_m(dots, dots, neighbour_lists(chain, 4, 0)) == _shortest_travel(dots, dots, chain) == 3.0
    none = np.zeros((0, 2), dtype=np.int64)
    assert least_travel_m(dots, dots, neighbour_lists(none, 4, 0)) == 0.0 < _shortest_travel(dots, dots, none) == 1.0


def test_next_allowed_excludes_strokes_forced_apart():
    allowed = next_allowed(neighbour_lists(np.array([[0, 1], [1, 2]]), 4, 0))
    assert allowed[0, 1] and allowed[1, 2] and not allowed[1, 0]
    assert not allowed[0, 2] and not allowed[2, 0]      # 1 must come between
    assert allowed[3].sum() == 3 and allowed[:, 3].sum() == 3


def test_inspect_reports_the_bound_under_the_plans_travel():
    from conftest import random_painted_job as random_job
    job = saypaint.run_pass("order", random_job(4, 40))
    s = saypaint.job_summary(job)
    assert 0.2 * s["travel_length_m"] < s["travel_length_lower_bound_m"] <= s["travel_length_m"]
