"""Fewest can changes: the beam search, the lower bound, and routes through one can's batch."""
import itertools

import numpy as np
import pytest

from saypaint.compiler.analysis.changes import batch_bounds, fewest_batches
from saypaint.compiler.order.batches import backwards, fewest_batches_exact, paint_sequence, undominated
from saypaint.compiler.order.routes import nearest_neighbour, two_opt
from saypaint.compiler.order.sequences import Replayer, prune, shorten


def random_dag(seed: int, n: int, paints: int, density: float):
    """Edges i → j (i < j) only between different paints, like the order pass's precedences."""
    rng = np.random.default_rng(seed)
    colour = rng.integers(0, paints, n)
    edges = [(i, j) for i in range(n) for j in range(i + 1, n) if colour[i] != colour[j] and rng.random() < density]
    edges = np.array(edges, dtype=np.int64).reshape(-1, 2)
    succ = [edges[edges[:, 0] == i, 1] for i in range(n)]
    return colour, edges, succ


def exact_batches(colour, edges) -> int:
    """Fewest runs of one paint over every topological order (brute force)."""
    n = len(colour)
    best = n
    for perm in itertools.permutations(range(n)):
        pos = np.empty(n, dtype=int)
        pos[list(perm)] = np.arange(n)
        if len(edges) and np.any(pos[edges[:, 0]] > pos[edges[:, 1]]):
            continue
        c = colour[list(perm)]
        best = min(best, 1 + int(np.count_nonzero(c[1:] != c[:-1])))
    return best


def batches_respect(batches, edges, n) -> bool:
    order = np.concatenate(batches)
    pos = np.empty(n, dtype=int)
    pos[order] = np.arange(n)
    return sorted(order.tolist()) == list(range(n)) and bool(np.all(pos[edges[:, 0]] < pos[edges[:, 1]]))


@pytest.mark.parametrize("seed", range(12))
def test_bound_and_search_bracket_the_exact_minimum(seed):
    colour, edges, succ = random_dag(seed, n=7, paints=3, density=0.5)
    exact = exact_batches(colour, edges)
    assert fewest_batches(succ, colour) == exact       # three paints: the triple's projection is the whole job
    wide = paint_sequence(succ, edges, colour, width=10_000)      # this wide, exhaustive: dominance keeps it exact
    assert batches_respect(wide, edges, len(colour)) and len(wide) == exact
    narrow = paint_sequence(succ, edges, colour, width=2)
    assert batches_respect(narrow, edges, len(colour)) and len(narrow) >= exact
    assert all(len(set(colour[b].tolist())) == 1 for b in narrow)   # each batch is one paint


def test_pair_bound_sees_interleaving_the_chains_miss():
    # c0 → d1 and d2 → c3: every path holds one stroke of each paint (Σ m_c = 2), yet any order
    # needs c d c or d c d.
    colour = np.array([0, 1, 1, 0])
    edges = np.array([[0, 1], [2, 3]])
    succ = [np.array([1]), np.array([], dtype=np.int64), np.array([3]), np.array([], dtype=np.int64)]
    assert exact_batches(colour, edges) == 3
    assert fewest_batches(succ, colour) == 3


def test_pair_bounds_combine_beyond_a_matching():
    # Every pair of three paints crosses (c → d and d → c, as above): each pair needs 3 batches,
    # so r_a + r_b ≥ 3 for all three pairs and Σ r ≥ 4.5, i.e. 5 (a b c b a), where one matched
    # pair only adds 1 to Σ m_c = 3.
    colour = np.array([0, 1, 1, 0, 1, 2, 2, 1, 0, 2, 2, 0])
    edges = np.array([[k, k + 1] for k in range(0, 12, 2)])
    succ = [edges[edges[:, 0] == i, 1] for i in range(12)]
    assert fewest_batches(succ, colour) == 5
    found = paint_sequence(succ, edges, colour, width=8)
    assert batches_respect(found, edges, 12) and len(found) == 5


def test_a_chain_of_alternating_paints_needs_a_batch_per_stroke():
    colour = np.array([0, 1, 0, 1, 0])
    edges = np.array([[i, i + 1] for i in range(4)])
    succ = [edges[edges[:, 0] == i, 1] for i in range(5)]
    assert fewest_batches(succ, colour) == 5
    assert len(paint_sequence(succ, edges, colour, width=4)) == 5


def _route_length(entry, first, last, order, reverse):
    start = np.where(reverse[:, None], last[order], first[order])
    end = np.where(reverse[:, None], first[order], last[order])
    return float(np.linalg.norm(start[0] - entry) + np.linalg.norm(start[1:] - end[:-1], axis=1).sum())


@pytest.mark.parametrize("seed", range(6))
def test_two_opt_leaves_no_improving_reversal(seed):
    rng = np.random.default_rng(seed)
    first, last = rng.uniform(0, 1, (9, 2)), rng.uniform(0, 1, (9, 2))
    entry = np.zeros(2)
    o, r = nearest_neighbour(entry, first, last)
    before = _route_length(entry, first, last, o, r)
    o, r = two_opt(entry, first, last, o, r)
    after = _route_length(entry, first, last, o, r)
    assert sorted(o.tolist()) == list(range(9)) and after <= before + 1e-12
    for i in range(9):                     # reversing any run (and flipping its strokes) gains nothing
        for j in range(i, 9):
            o2, r2 = o.copy(), r.copy()
            o2[i:j + 1], r2[i:j + 1] = o[i:j + 1][::-1], ~r[i:j + 1][::-1]
            assert _route_length(entry, first, last, o2, r2) >= after - 1e-9


def simple_replay(seq, colour, edges):
    """Batch of each stroke when the paint sequence is replayed, one stroke at a time (None: some
    stroke lands in no batch)."""
    n = len(colour)
    batch = [None] * n
    for s in range(n):                                   # edges go from lower to higher index
        after = max((batch[p] for p in edges[edges[:, 1] == s, 0]), default=-1)
        if after is None:
            return None
        batch[s] = next((q for q in range(after + 1, len(seq)) if seq[q] == colour[s]), None)
        if batch[s] is None:
            return None
    return batch


@pytest.mark.parametrize("seed", range(8))
def test_replayer_matches_a_plain_replay(seed):
    colour, edges, succ = random_dag(seed, n=30, paints=4, density=0.15)
    rng = np.random.default_rng(seed)
    seqs = rng.integers(0, 4, (40, 14))
    preds = [edges[edges[:, 1] == j, 0] for j in range(30)]
    got = Replayer(preds, colour, 4).batches(seqs)
    for row, seq in zip(got, seqs):
        want = simple_replay(seq, colour, edges)
        if want is None:
            assert row.max() == len(seq)
        else:
            assert row.tolist() == want


def random_replayer(seed: int, n: int, density: float) -> Replayer:
    """A replayer over a random DAG of n strokes in 4 paints."""
    colour, edges, _ = random_dag(seed, n=n, paints=4, density=density)
    return Replayer([edges[edges[:, 1] == j, 0] for j in range(n)], colour, 4)


@pytest.mark.parametrize("seed", range(6))
def test_replaying_from_where_candidates_change_gives_the_same_batches(seed):
    from saypaint.compiler.order.sequences import moved, without
    rep = random_replayer(seed, 80, 0.06)
    rng = np.random.default_rng(seed)
    seq = rng.integers(0, 4, 40)
    reference = rep.batches(seq[None])[0]
    src, dst = rng.integers(12, 40, 64), rng.integers(12, 40, 64)
    cands = moved(seq, src, dst)
    at = int(np.minimum(src, dst).min())
    assert np.array_equal(rep.batches(cands, at, reference), rep.batches(cands))
    at = 17
    drops = without(seq, np.arange(at, 40))
    assert np.array_equal(rep.batches(drops, at, reference), rep.batches(drops))
    assert (rep.batches(drops)[:, reference < at] == reference[reference < at]).all()


def plain_prune(rep, seq):
    """Pruning as first written: every position tried again from the start after each drop."""
    from saypaint.compiler.order.sequences import without
    while len(seq) > 1:
        cands = without(seq, np.arange(len(seq)))
        ok = np.flatnonzero(rep.feasible(cands))
        if not len(ok):
            break
        seq = cands[ok[0]]
    return seq


@pytest.mark.parametrize("seed", range(6))
def test_pruning_from_the_last_drop_on_drops_what_a_full_retry_drops(seed):
    rep = random_replayer(seed, 60, 0.05)
    rng = np.random.default_rng(seed)
    seq = np.tile(np.arange(4), 12)[rng.permutation(48)]
    assert rep.feasible(seq[None])[0]
    want = plain_prune(rep, seq)
    assert len(want) < len(seq)                                 # something to drop
    assert prune(rep, seq).tolist() == want.tolist()


@pytest.mark.parametrize("seed", range(6))
def test_local_search_keeps_the_sequence_feasible_and_never_longer(seed):
    colour, edges, succ = random_dag(seed, n=60, paints=5, density=0.08)
    preds = [edges[edges[:, 1] == j, 0] for j in range(60)]
    rep = Replayer(preds, colour, 5)
    start = np.array([colour[b[0]] for b in paint_sequence(succ, edges, colour, width=1)])
    short = shorten(rep, start, rounds=60, seed=seed)
    assert len(short) <= len(start) and simple_replay(short, colour, edges) is not None
    assert len(short) >= fewest_batches(succ, colour)
    again = shorten(rep, start, rounds=60, seed=seed)
    assert again.tolist() == short.tolist()                   # seeded: the same job, the same sequence
    batches = paint_sequence(succ, edges, colour, width=1, rounds_per_batch=6.0)
    assert batches_respect(batches, edges, 60) and len(batches) <= len(start)


def test_pruning_drops_a_batch_whose_strokes_fit_in_a_later_one():
    # 0 (paint 0) → 1 (paint 1); stroke 2 (paint 0) is free: the sequence 0 1 0 replays to batches
    # {0, 2}, {1}, {} — the last batch is empty and goes.
    colour = np.array([0, 1, 0])
    rep = Replayer([np.zeros(0, dtype=np.int64), np.array([0]), np.zeros(0, dtype=np.int64)], colour, 2)
    assert prune(rep, np.array([0, 1, 0])).tolist() == [0, 1]
    assert prune(rep, np.array([1, 0, 1, 0])).tolist() == [0, 1]


@pytest.mark.parametrize("seed", range(5))
def test_transitive_reduction_keeps_the_same_orders(seed):
    from saypaint.compiler.order.plan import Precedence
    from saypaint.compiler.order.precedence import reachability
    colour, edges, succ = random_dag(seed, n=25, paints=3, density=0.3)
    full = Precedence(25, edges)
    red = full.reduced()
    assert len(red.edges) < len(edges)
    assert {tuple(e) for e in red.edges.tolist()} <= {tuple(e) for e in edges.tolist()}
    assert np.array_equal(reachability(full.lists(0)), reachability(red.lists(0)))


def test_a_dominated_beam_state_gives_its_place_to_the_next():
    done = np.array([[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 1], [0, 1, 1, 1], [1, 1, 1, 0]], dtype=bool)
    rows = np.array([1, 0, 2, 3, 4])                 # best first
    # 1 ⊂ 0 ⊂ 4 and 2 ⊂ 3: only the maximal sets stay, in rank order
    assert undominated(done, rows).tolist() == [3, 4]
    assert undominated(done, np.array([0, 2])).tolist() == [0, 2]


@pytest.mark.parametrize("seed", range(12))
def test_exhaustive_search_finds_the_brute_force_minimum(seed):
    colour, edges, succ = random_dag(seed, n=7, paints=3, density=0.5)
    exact = exact_batches(colour, edges)
    found = len(paint_sequence(succ, edges, colour, width=1))           # a greedy order: an upper bound
    minimum, peak = fewest_batches_exact(succ, edges, colour, upper=found)
    assert minimum == exact and peak >= 1
    assert fewest_batches_exact(succ, edges, colour, upper=exact)[0] == exact   # nothing beats the minimum


def test_exhaustive_search_proves_an_order_the_bound_cannot_and_gives_up_past_its_cap():
    colour, edges, succ = random_dag(12, n=40, paints=4, density=0.08)
    greedy = len(paint_sequence(succ, edges, colour, width=1))
    beam = len(paint_sequence(succ, edges, colour, width=64))
    assert fewest_batches(succ, colour) == 9 and beam == 10       # the bound is one short here
    assert fewest_batches_exact(succ, edges, colour, upper=greedy)[0] == 10
    assert fewest_batches_exact(succ, edges, colour, upper=beam)[0] == 10   # nothing below the beam's
    assert fewest_batches_exact(succ, edges, colour, upper=greedy, max_states=2)[0] is None


def test_triples_of_paints_close_a_gap_the_pairs_leave():
    colour, edges, succ = random_dag(5, n=40, paints=4, density=0.08)
    pairs, triples = batch_bounds(succ, colour)
    beam = len(paint_sequence(succ, edges, colour, width=64))
    assert (pairs, triples, beam) == (10, 11, 11)
    assert fewest_batches_exact(succ, edges, colour, upper=beam)[0] == 11    # the minimum


@pytest.mark.parametrize("seed", range(6))
def test_a_triple_bound_never_exceeds_the_minimum_nor_falls_below_the_pairs(seed):
    colour, edges, succ = random_dag(seed, n=40, paints=5, density=0.08)
    pairs, triples = batch_bounds(succ, colour)
    beam = len(paint_sequence(succ, edges, colour, width=64))
    minimum = fewest_batches_exact(succ, edges, colour, upper=beam + 1, max_states=100_000)[0]
    assert pairs <= triples <= minimum <= beam


@pytest.mark.parametrize("seed", range(4))
def test_rows_inside_another_are_found_in_blocks(seed):
    from saypaint.compiler.order.batches import _not_inside_another
    rng = np.random.default_rng(seed)
    rows = np.unique(rng.random((300, 12)) < rng.uniform(0.2, 0.8), axis=0)
    want = np.array([not any((r <= o).all() and (r != o).any() for o in rows) for r in rows])
    assert np.array_equal(_not_inside_another(rows, block=7), want)
    assert want.sum() < len(rows)                        # the case has rows to drop
    many = np.unique(rng.random((1500, 24)) < rng.uniform(0.3, 0.7), axis=0)   # past BITS_MAX_ROWS: the product
    want = np.array([not ((r <= many).all(axis=1) & (r != many).any(axis=1)).any() for r in many])
    assert len(many) > 1024 and want.sum() < len(many)
    assert np.array_equal(_not_inside_another(many), want)


def test_inspect_counts_the_proven_minimum_of_changes_where_the_search_settles_it(monkeypatch):
    from saypaint.compiler.analysis import duration as duration_bound
    from saypaint.compiler.order.plan import Precedence
    colour, edges, succ = random_dag(12, n=40, paints=4, density=0.08)
    prec = Precedence(40, edges)
    order = np.concatenate(paint_sequence(succ, edges, colour, width=64))          # 10 batches: 9 changes
    assert duration_bound.fewest_changes_for(prec, colour, order) == (9, True)      # the bound says 8
    assert duration_bound.fewest_changes_for(prec, colour, order[::-1]) == (8, False)   # breaks precedences
    assert duration_bound.fewest_changes_for(prec, colour, None) == (8, False)
    monkeypatch.setattr(duration_bound, "EXACT_MAX_STATES", 1)
    assert duration_bound.fewest_changes_for(prec, colour, order) == (8, False)      # search gave up


def test_inspect_proves_a_count_the_triples_bound_meets_without_the_search(monkeypatch):
    from saypaint.compiler.analysis import duration as duration_bound
    from saypaint.compiler.order.plan import Precedence
    colour, edges, succ = random_dag(5, n=40, paints=4, density=0.08)
    prec = Precedence(40, edges)
    order = np.concatenate(paint_sequence(succ, edges, colour, width=64))          # 11 batches: 10 changes
    monkeypatch.setattr(duration_bound, "EXACT_MAX_STATES", 1)                     # the search gives up
    assert duration_bound.fewest_changes_for(prec, colour, order) == (10, True)     # the pairs say 9
    assert duration_bound.fewest_changes_for(prec, colour, None) == (10, False)


def test_backwards_problem_has_the_reversed_orders():
    colour, edges, succ = random_dag(3, n=30, paints=4, density=0.1)
    b_succ, b_edges, b_colour = backwards(edges, colour)
    assert np.all(b_edges[:, 0] < b_edges[:, 1])                  # still from lower to higher index
    assert all(np.array_equal(np.sort(b_succ[i]), np.sort(b_edges[b_edges[:, 0] == i, 1])) for i in range(30))
    assert np.array_equal(b_colour[::-1], colour)
    order = 29 - np.concatenate(paint_sequence(b_succ, b_edges, b_colour, width=4))[::-1]   # read backwards
    assert batches_respect([order], edges, 30)


def test_the_search_keeps_the_better_of_forwards_and_backwards():
    from saypaint.compiler.order.batches import _searched_sequence, direction_tasks
    colour, edges, succ = random_dag(21, n=40, paints=4, density=0.08)
    ahead_task, behind_task = direction_tasks(succ, edges, colour, width=1, rounds_per_batch=0.0)
    g = ahead_task[0]
    ahead = len(g.replay(_searched_sequence(ahead_task)))
    behind = len(g.replay(_searched_sequence(behind_task)[::-1]))
    assert (ahead, behind) == (12, 10)                           # a greedy beam: backwards wins here
    both = paint_sequence(succ, edges, colour, width=1)
    assert len(both) == 10 and batches_respect(both, edges, 40)


def test_the_batches_do_not_depend_on_the_worker_processes():
    colour, edges, succ = random_dag(4, n=300, paints=6, density=0.02)    # big enough to fork
    one = paint_sequence(succ, edges, colour, width=4, rounds_per_batch=1.0, workers=1)
    two = paint_sequence(succ, edges, colour, width=4, rounds_per_batch=1.0, workers=2)
    assert [b.tolist() for b in one] == [b.tolist() for b in two] and batches_respect(two, edges, 300)


@pytest.mark.parametrize("per_batch", [0.0, 0.5, 2.0])
def test_the_local_search_runs_rounds_in_proportion_to_the_beams_sequence(monkeypatch, per_batch):
    import saypaint.compiler.order.batches as can_batches
    colour, edges, succ = random_dag(5, n=80, paints=5, density=0.06)
    task, _ = can_batches.direction_tasks(succ, edges, colour, width=2, rounds_per_batch=per_batch)
    beam = can_batches._beam(task[0], 2)
    asked = []
    monkeypatch.setattr(can_batches, "shorten", lambda rep, seq, rounds: asked.append(rounds) or seq)
    assert can_batches._searched_sequence(task) == beam
    assert asked == ([] if per_batch == 0 else [int(np.ceil(per_batch * len(beam)))]) and len(beam) > 8


def test_the_local_search_moves_batches_beyond_the_near_places(monkeypatch):
    # On a long sequence the plateau moves reach up to half of it, not only MOVE_REACH_MIN places.
    import saypaint.compiler.order.sequences as paint_sequences
    colour, edges, succ = random_dag(6, n=200, paints=10, density=0.05)      # 53 batches
    preds = [edges[edges[:, 1] == j, 0] for j in range(200)]
    rep = Replayer(preds, colour, 10)
    start = np.array([colour[b[0]] for b in paint_sequence(succ, edges, colour, width=1)])
    assert len(start) > 4 * paint_sequences.MOVE_REACH_MIN
    spans = []
    real_moved = paint_sequences.moved

    def moved(seq, src, dst):
        spans.extend(np.abs(np.asarray(dst) - np.asarray(src)).tolist())
        return real_moved(seq, src, dst)

    monkeypatch.setattr(paint_sequences, "moved", moved)
    shorten(rep, start, rounds=20, seed=0)
    assert max(spans) > 2 * paint_sequences.MOVE_REACH_MIN


def test_the_exhaustive_search_is_not_tried_where_its_tables_would_not_fit(monkeypatch):
    from saypaint.compiler.order import batches
    colour, edges, succ = random_dag(5, 60, 4, 0.05)
    assert len(np.unique(colour)) == 4
    tried = []
    real = batches._exhaustive
    monkeypatch.setattr(batches, "_exhaustive", lambda *a: tried.append(a[2]) or real(*a))
    paint_sequence(succ, edges, colour, 8, 0.0, exact_states=100, workers=1)
    assert tried == [100]
    monkeypatch.setattr(batches, "EXACT_MAX_CELLS", 100 * 4 * 60 - 1)    # states × paints × strokes, one over
    paint_sequence(succ, edges, colour, 8, 0.0, exact_states=100, workers=1)
    assert tried == [100]
