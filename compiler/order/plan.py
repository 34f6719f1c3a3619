"""``order`` pass: a painting order that saves travel and can changes without changing the picture.

Paint is opaque, so stroke i must stay before stroke j when i came first in the fit's order, their
footprints share a pixel and their paints differ; strokes of the same paint commute (compositing
one colour over itself is symmetric in the two alphas). Fainter overlaps are ordered too where
they could add up past a per-pixel budget (``order.occlusion``), so every order the constraints allow
keeps the picture. Those constraints form a DAG. Two starting orders are built and the cheaper kept:
* fewest can changes first (``order.batches``: a beam search over the sequence of paints, each
  painting every stroke of that paint whose predecessors are done, run forwards and backwards in
  two processes, the shorter kept), each batch then routed by
  nearest stroke end and 2-opt (``order.routes``) — the winner whenever a can change costs more
  than a little travel;
* greedy nearest stroke end among the strokes whose predecessors are done — of the loaded paint
  (a k-d tree per paint) unless another paint's nearest end (a k-d tree over all) is cheaper even
  with the can change; a forced change goes to the paint on the critical path (the available
  stroke with the longest chain of precedences still ahead) — best when changes are cheap.
Then moves that keep every precedence improve it: or-opt relocation of runs of 1–3 strokes to any
valid gap, and flipping single strokes, sweep after sweep, later sweeps only around what the last
one moved. (Plain 2-opt would reverse whole runs and break precedence inside them.) The objective
is travel time plus can-change time, travel time here length / speed.
Last (``travel_model="time"``), each run of one paint is reordered and flipped by the travel time
the time pass will fly (``order.travel_times``, ``order.timed_routes``): a hop that turns round or waits for z
costs more than its length says, and inside a run every order keeps the picture.
With a tool of several slots, which slot each can is sprayed from, and so which changes are
swaps from the rack and which are slot switches, follows the order found (``order.slots``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from saypaint.compiler.order.batches import paint_sequence
from saypaint.compiler.order.metrics import endpoints, paint_changes, stroke_paints, travel_lengths
from saypaint.compiler.order.precedence import REACHABILITY_MAX_STROKES, neighbour_lists, reachability
from saypaint.compiler.order.routes import nearest_neighbour, two_opt
from saypaint.compiler.order.slots import fewer_swaps, fewest_swaps, page_slots
from saypaint.compiler.order.timed_routes import polish, route_cost
from saypaint.compiler.order.travel_times import EndStates, braking_times, end_states, from_rest_times, hop_times
from saypaint.errors import SaypaintError
from saypaint.job.ir import Job, Motion, Plan
from saypaint.job.ir import respects as respects_edges
from saypaint.options import check_range, option
from saypaint.passes import PassContext


@dataclass(frozen=True)
class OrderConfig:
    travel_model: Literal["time", "distance"] = option(
        "time", "time: last, reorder each run of one paint by the travel time the time pass flies (the job's "
        "motion model); distance: skip that (travel length only)")
    travel_speed: float = option(0.5, "average travel speed between strokes (m/s) for the objective")
    beam_width: int = option(32, "paint sequences the fewest-can-changes beam search keeps (0: greedy order only)")
    sequence_rounds: float = option(1.0, "rounds of local search that shorten the beam's paint sequence, per "
                                    "run of one can in it (0: none)")
    exact_states: int = option(1000, "then an exhaustive search for fewer can changes, kept if it settles within "
                               "this many states a level (0: none; 256-stroke jobs often do, 1024 rarely; not tried "
                               "where its level tables would pass 1.6 GiB)")
    workers: int = option(0, "processes for the can-change search's two directions (0: two when the CPU has two "
                          "cores; 1: one after the other); the order does not depend on it", where=True)
    improve: bool = option(True, "run the local improvement moves after the starting order")
    max_run: int = option(3, "longest run of strokes an or-opt move relocates")
    sweeps: int = option(1, "most improvement sweeps (after the first, only around what the last one moved)")
    profile: str = option("spray", "stroke cross-section used for footprints (spray or brush)")
    overlap_tolerance: float = option(0.5 / 255, "strokes of different paint stay ordered where the product of "
                                      "their alphas exceeds this at a pixel, fainter overlaps where they add up: no "
                                      "order allowed changes a pixel channel by more (0: any shared pixel)")
    max_strokes: int = option(10_000, "most strokes ordered; a larger job is refused at once rather than searched "
                              "for minutes")

    def __post_init__(self):
        check_range("travel_speed", self.travel_speed, 0, None, lo_open=True)
        check_range("beam_width", self.beam_width, 0, 4096)
        check_range("sequence_rounds", self.sequence_rounds, 0, 1000)
        check_range("exact_states", self.exact_states, 0, 1_000_000)
        check_range("workers", self.workers, 0, 256)
        check_range("max_run", self.max_run, 1, 16)
        check_range("sweeps", self.sweeps, 0, 1000)
        check_range("overlap_tolerance", self.overlap_tolerance, 0, 1)
        check_range("max_strokes", self.max_strokes, 1, 10_000_000)
        if self.profile not in ("spray", "brush"):
            raise SaypaintError(f"option 'profile' is {self.profile!r}", "use spray or brush")


@dataclass
class Precedence:
    """Edges i → j (i must be painted before j) as CSR lists of successors and predecessors."""

    n: int
    edges: np.ndarray  # (E, 2)

    def lists(self, column: int) -> list[np.ndarray]:
        return neighbour_lists(self.edges, self.n, column)

    def reduced(self) -> Precedence:
        """The transitive reduction: the same orders are valid (an edge implied by a longer path is
        dropped), and every search over it is cheaper. Skipped above REACHABILITY_MAX_STROKES (it needs the
        n × n reachability table)."""
        if self.n > REACHABILITY_MAX_STROKES or len(self.edges) == 0:
            return self
        succ = self.lists(0)
        reach = reachability(succ)
        kept = []
        for i, s in enumerate(succ):
            if len(s):
                direct = s[~reach[np.ix_(s, s)].any(axis=0)]     # no other successor of i reaches it
                kept.append(np.stack([np.full(len(direct), i), direct], 1))
        return Precedence(self.n, np.concatenate(kept).astype(np.int64))


def precedence(job: Job, profile: str = OrderConfig.profile, device: str = "cpu",
               overlap_tolerance: float = OrderConfig.overlap_tolerance) -> Precedence:
    """The precedences that keep every order they allow within ``overlap_tolerance`` of the fit's
    picture at every pixel channel (``order.occlusion``: faint overlaps that add up at a pixel are ordered
    too)."""
    from saypaint.compiler.order.occlusion import occlusion_edges
    return Precedence(len(job.strokes), occlusion_edges(job.strokes, job.canvas, profile, device, overlap_tolerance))


class Costs:
    """Travel-plus-can-change cost between consecutive strokes, vectorised."""

    def __init__(self, job: Job, cfg: OrderConfig):
        self.first, self.last = endpoints(job.strokes)
        self.paint = stroke_paints(job.strokes)
        self.speed = cfg.travel_speed
        self.change = job.motion.can_change_s

    def ends(self, stroke, reverse):
        start = np.where(np.asarray(reverse)[..., None], self.last[stroke], self.first[stroke])
        end = np.where(np.asarray(reverse)[..., None], self.first[stroke], self.last[stroke])
        return start, end

    def link(self, a, ra, b, rb) -> np.ndarray:
        """Cost of going from the end of stroke a (direction ra) to the start of b (direction rb)."""
        _, end = self.ends(a, ra)
        start, _ = self.ends(b, rb)
        return np.linalg.norm(start - end, axis=-1) / self.speed + self.change * (self.paint[a] != self.paint[b])

    def link1(self, a: int, ra: bool, b: int, rb: bool) -> float:
        """``link`` for one pair of strokes, without array overhead."""
        ex, ey = self.first[a] if ra else self.last[a]
        sx, sy = self.last[b] if rb else self.first[b]
        return math.hypot(sx - ex, sy - ey) / self.speed + (self.change if self.paint[a] != self.paint[b] else 0.0)

    def total(self, order, reverse) -> float:
        if len(order) < 2:
            return 0.0
        return float(self.link(order[:-1], reverse[:-1], order[1:], reverse[1:]).sum())


def heights(prec: Precedence) -> np.ndarray:
    """Longest chain of precedences from each stroke to the end (edges go from lower to higher index)."""
    h = np.zeros(prec.n, dtype=np.int64)
    succ = prec.lists(0)
    for i in range(prec.n - 1, -1, -1):
        if len(succ[i]):
            h[i] = 1 + h[succ[i]].max()
    return h


def _nearest(tree: cKDTree, idx: np.ndarray, available: np.ndarray, pos: np.ndarray):
    """Nearest end (distance, stroke, reversed?) among available strokes of one tree, or None."""
    m = len(idx)
    k = min(16, 2 * m)
    while True:
        dist, hit = tree.query(pos, k=k)
        dist, hit = np.atleast_1d(dist), np.atleast_1d(hit)
        ok = available[idx[hit % m]]
        if ok.any():
            j = int(np.argmax(ok))
            return float(dist[j]), int(idx[hit[j] % m]), bool(hit[j] >= m)
        if k >= 2 * m:
            return None
        k = min(4 * k, 2 * m)


def greedy(job: Job, prec: Precedence, costs: Costs,
           give_up_above: float = math.inf) -> tuple[np.ndarray, np.ndarray] | None:
    """Nearest available stroke end, staying with the loaded can unless changing is cheaper; a forced
    change goes to the paint holding the available stroke with the longest chain of precedences still
    ahead of it (the critical path bounds the changes left), then to the one with most strokes.
    None as soon as its objective passes ``give_up_above`` (another start is already cheaper)."""
    n = len(job.strokes)
    first, last = endpoints(job.strokes)
    paints = costs.paint
    succ = prec.lists(0)
    height = heights(prec)
    indeg = np.bincount(prec.edges[:, 1], minlength=n) if len(prec.edges) else np.zeros(n, dtype=np.int64)
    available = indeg == 0
    trees, members = {}, {}
    for p in np.unique(paints):
        idx = np.flatnonzero(paints == p)
        members[p] = idx
        trees[p] = cKDTree(np.concatenate([first[idx], last[idx]]))
    everything = np.arange(n)
    all_tree = cKDTree(np.concatenate([first, last]))
    order, reverse = [], []
    pos = start_point(job)
    current = None
    spent = 0.0
    for _ in range(n):
        same = _nearest(trees[current], members[current], available, pos) if current is not None else None
        other = _nearest(all_tree, everything, available, pos)
        pick = same
        if same is None or (other is not None and paints[other[1]] != current
                            and other[0] / costs.speed + costs.change < same[0] / costs.speed):
            if same is None and costs.change > 0:
                avail = np.flatnonzero(available)
                crit = {}
                for s_ in avail:
                    p = paints[s_]
                    crit[p] = max(crit.get(p, (-1, 0))[0], height[s_]), crit.get(p, (-1, 0))[1] + 1
                current = max(crit, key=lambda p: (crit[p][0], crit[p][1], -p))
                pick = _nearest(trees[current], members[current], available, pos)
            else:
                pick = other
                current = paints[other[1]]
        _, s, rev = pick
        if order:
            spent += costs.link1(order[-1], reverse[-1], s, rev)
            if spent > give_up_above:
                return None
        current = paints[s]
        order.append(s)
        reverse.append(rev)
        available[s] = False
        pos = first[s] if rev else last[s]
        for t in succ[s]:
            indeg[t] -= 1
            if indeg[t] == 0:
                available[t] = True
    return np.array(order, dtype=np.int64), np.array(reverse, dtype=bool)


def batched(job: Job, prec: Precedence, costs: Costs, cfg: OrderConfig) -> tuple[np.ndarray, np.ndarray]:
    """Fewest can changes first (a beam search over paint sequences, a local search shortening it,
    an exhaustive search for fewer where it stays small), then a short route through each batch:
    nearest stroke end from where the last batch ended, improved by 2-opt."""
    first, last = endpoints(job.strokes)
    pos = start_point(job)
    order, reverse = [], []
    for batch in paint_sequence(prec.lists(0), prec.edges, costs.paint, cfg.beam_width, cfg.sequence_rounds,
                                cfg.exact_states, cfg.workers):
        o, r = nearest_neighbour(pos, first[batch], last[batch])
        o, r = two_opt(pos, first[batch], last[batch], o, r)
        order.append(batch[o])
        reverse.append(r)
        pos = first[batch[o[-1]]] if r[-1] else last[batch[o[-1]]]
    return np.concatenate(order), np.concatenate(reverse)


def start_point(job: Job) -> np.ndarray:
    """Where the nozzle waits before the first stroke: the canvas's top-left corner."""
    return np.array([0.0, job.canvas.height_m])


def improve(order: np.ndarray, reverse: np.ndarray, prec: Precedence, costs: Costs, max_run: int,
            sweeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Flip single strokes and relocate runs of 1..max_run strokes while that lowers the cost and
    every precedence still holds. After the first sweep only runs holding a stroke that a move
    touched (moved, or a new or lost neighbour) are tried again ("don't look" bits): elsewhere
    nothing changed that a move of them depends on but far gaps, so later sweeps cost a fraction."""
    n = len(order)
    preds, succs = prec.lists(1), prec.lists(0)
    order, reverse = order.copy(), reverse.copy()
    look = np.ones(n, dtype=bool)                   # per stroke: try runs holding it this sweep
    for _ in range(sweeps):
        touched = np.zeros(n, dtype=bool)
        # Flips: only the two links around a stroke change, so strokes two apart flip independently;
        # evaluate every even position at once, then every odd one.
        for parity in (0, 1):
            k = np.arange(parity, n, 2)
            gain = np.zeros(len(k))
            for flip in (False, True):
                r = reverse[k] ^ flip
                c = np.zeros(len(k))
                has_prev, has_next = k > 0, k < n - 1
                kp, kn = np.maximum(k - 1, 0), np.minimum(k + 1, n - 1)
                c += np.where(has_prev, costs.link(order[kp], reverse[kp], order[k], r), 0.0)
                c += np.where(has_next, costs.link(order[k], r, order[kn], reverse[kn]), 0.0)
                gain += c if not flip else -c
            flip_here = gain > 1e-12
            if flip_here.any():
                reverse[k[flip_here]] = ~reverse[k[flip_here]]
                at = k[flip_here]
                touched[order[np.unique(np.clip(np.r_[at - 1, at, at + 1], 0, n - 1))]] = True
        for length in range(1, max_run + 1):
            order, reverse = relocate_runs(order, reverse, preds, succs, costs, length, look, touched)
        if not touched.any():
            break
        look = touched
    return order, reverse


def relocate_runs(order: np.ndarray, reverse: np.ndarray, preds: list[np.ndarray], succs: list[np.ndarray],
                  costs: Costs, length: int, look: np.ndarray,
                  touched: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One or-opt sweep: each run of ``length`` consecutive strokes holding a stroke ``look``
    marks moves to the cheapest gap between its last predecessor and first successor, when that
    lowers the cost; ``touched`` (updated in place) marks the strokes each move moves or gives new
    neighbours."""
    n = len(order)
    window = np.ones(length, dtype=np.int64)

    def state(order, reverse):
        pos = np.empty(n, dtype=np.int64)
        pos[order] = np.arange(n)
        start, end = costs.ends(order, reverse)
        paint = costs.paint[order]
        links = np.hypot(*(start[1:] - end[:-1]).T) / costs.speed + costs.change * (paint[1:] != paint[:-1])
        return pos, start, end, paint, np.r_[links, 0.0]

    def link1(i: int, j: int) -> float:
        return math.hypot(*(start[j] - end[i])) / costs.speed + (costs.change if paint[i] != paint[j] else 0.0)

    pos, start, end, paint, links = state(order, reverse)
    looked = np.convolve(look[order].astype(np.int64), window, mode="valid") > 0   # per run start k
    for k in range(n - length + 1):
        if not looked[k]:
            continue
        last = k + length - 1
        if length == 1:
            before, after = pos[preds[order[k]]], pos[succs[order[k]]]
        else:                                  # precedences inside the run do not bound where it goes
            before = pos[np.concatenate([preds[s] for s in order[k:last + 1]])]
            after = pos[np.concatenate([succs[s] for s in order[k:last + 1]])]
            before, after = before[before < k], after[after > last]
        lo, hi = int(before.max(initial=-1)), int(after.min(initial=n))
        # Insert after sequence position g (−1: at the front), g in [lo, hi − 1] outside k−1..last.
        gaps = np.concatenate((np.arange(lo, k - 1), np.arange(last + 1, hi)))
        if len(gaps) == 0:
            continue
        saved = (links[k - 1] if k > 0 else 0.0) + links[last]        # links[n − 1] is 0
        if 0 < k and last + 1 < n:
            saved -= link1(k - 1, last + 1)
        gp, gn = np.maximum(gaps, 0), np.minimum(gaps + 1, n - 1)
        into = np.hypot(start[k, 0] - end[gp, 0], start[k, 1] - end[gp, 1]) / costs.speed \
            + costs.change * (paint[gp] != paint[k])
        out = np.hypot(start[gn, 0] - end[last, 0], start[gn, 1] - end[last, 1]) / costs.speed \
            + costs.change * (paint[gn] != paint[last])
        add = into + out - links[gp]
        if gaps[0] < 0:                                   # at the front: no link in, none broken
            add[0] = out[0]
        if gaps[-1] + 1 >= n:                             # at the end: no link out, none broken
            add[-1] = into[-1]
        best = int(np.argmin(add))
        if add[best] < saved - 1e-9:
            g = int(gaps[best])
            idx = np.arange(n)
            rest = np.r_[idx[:k], idx[last + 1:]]
            at = g + 1 if g < k else g + 1 - length          # insertion index within ``rest``
            seq = np.r_[rest[:at], idx[k:last + 1], rest[at:]]
            near = np.r_[k - 1, k, last, last + 1, g, g + 1]                  # old neighbours, the gap's ends
            touched[order[np.clip(near, 0, n - 1)]] = True
            touched[order[k:last + 1]] = True
            order, reverse = order[seq], reverse[seq]
            pos, start, end, paint, links = state(order, reverse)
            looked = np.convolve(look[order].astype(np.int64), window, mode="valid") > 0
    return order, reverse


WINDOW = 256   # strokes polished together by travel time (the hop table is (2·WINDOW)² seconds)


def _run_costs(ends: EndStates, strokes: np.ndarray, before: tuple[int, bool] | None, change_before: bool,
               after: tuple[int, bool] | None, change_after: bool, model: Motion):
    """Hop table, way in and way out (``order.timed_routes``) for one window of strokes of one paint.
    ``before``/``after``: the (stroke, reversed?) painted just before and after it, None at the
    job's ends; after a can change the way in starts from rest, and before one the way out brakes
    to rest."""
    k = len(strokes)
    s = np.repeat(strokes, 2)
    r = np.tile([False, True], k)
    table = hop_times(ends, s[:, None], r[:, None], s[None, :], r[None, :], model)
    if before is None:                                    # the job starts at rest a run-up behind
        entry = from_rest_times(ends, ends.position[s, np.where(r, 1, 0)], s, r, model)
    elif change_before:                                   # from rest where the last stroke ended
        entry = from_rest_times(ends, ends.position[before[0], 0 if before[1] else 1], s, r, model)
    else:
        entry = hop_times(ends, np.full(2 * k, before[0]), np.full(2 * k, before[1]), s, r, model)
    stop = braking_times(ends, s, r, model)
    if after is None:
        exit_ = stop
    elif change_after:
        exit_ = stop + from_rest_times(ends, ends.position[s, np.where(r, 0, 1)], after[0], after[1], model)
    else:
        exit_ = hop_times(ends, s, r, np.full(2 * k, after[0]), np.full(2 * k, after[1]), model)
    return table, entry, exit_


def timed_polish(job: Job, order: np.ndarray, reverse: np.ndarray, paints: np.ndarray,
                 model: Motion) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Reorder and flip strokes inside each run of one paint (windows of at most WINDOW strokes)
    to save travel time (``order.timed_routes.polish``); precedences only join different paints, so every
    such order keeps the picture. Returns the order, the directions, and the seconds of travel the
    model gives before and after."""
    ends = end_states(job.strokes, model)
    order, reverse = order.copy(), reverse.copy()
    n = len(order)
    cuts = np.flatnonzero(np.r_[True, paints[order[1:]] != paints[order[:-1]], True])
    windows = [(a, min(a + WINDOW, b)) for a, b in zip(cuts[:-1], cuts[1:]) for a in range(a, b, WINDOW)]
    seconds_before = seconds_after = 0.0
    for a, b in windows:
        before = None if a == 0 else (int(order[a - 1]), bool(reverse[a - 1]))
        after = None if b == n else (int(order[b]), bool(reverse[b]))
        change_before = a > 0 and paints[order[a - 1]] != paints[order[a]]
        change_after = b < n and paints[order[b]] != paints[order[a]]
        table, entry, exit_ = _run_costs(ends, order[a:b], before, change_before, after, change_after, model)
        nodes = 2 * np.arange(b - a) + reverse[a:b]
        seconds_before += route_cost(nodes, table, entry, exit_)
        nodes = polish(nodes, table, entry, exit_)
        seconds_after += route_cost(nodes, table, entry, exit_)
        order[a:b], reverse[a:b] = order[a:b][nodes // 2], nodes % 2 == 1
    return order, reverse, seconds_before, seconds_after


def respects(order: np.ndarray, prec: Precedence) -> bool:
    return respects_edges(order, prec.edges)


def ordered(job: Job, full: Precedence, cfg: OrderConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """The order and directions for ``job``'s strokes under the precedences ``full``, the
    precedences transitively reduced, and what the search did, for the log."""
    prec = full.reduced()
    costs = Costs(job, cfg)
    starts = {}
    if cfg.beam_width > 0 and job.motion.can_change_s > 0 and len(job.strokes):
        starts["fewest changes"] = batched(job, prec, costs, cfg)
    to_beat = costs.total(*starts["fewest changes"]) if starts else math.inf
    nearest = greedy(job, prec, costs, give_up_above=to_beat)
    if nearest is not None:
        starts["greedy"] = nearest
    start_costs = {name: costs.total(*c) for name, c in starts.items()}
    order, reverse = starts[min(start_costs, key=start_costs.get)]
    if cfg.improve:
        order, reverse = improve(order, reverse, prec, costs, cfg.max_run, cfg.sweeps)
    improved = costs.total(order, reverse)      # the travel-time stage then weighs travel differently
    timed = ""
    if cfg.travel_model == "time" and len(order):
        order, reverse, before_s, after_s = timed_polish(job, order, reverse, costs.paint, job.motion)
        timed = f"; travel by the motion model {before_s:.1f} s → {after_s:.1f} s (reordered inside runs)"
    said = (", ".join(f"{c:.1f} s ({name})" for name, c in start_costs.items())
            + ("" if nearest is not None else f", greedy given up above {to_beat:.1f} s")
            + f", {improved:.1f} s ({'improved' if cfg.improve else 'not improved'}){timed}")
    return order, reverse, prec.edges, said


def restricted(full: Precedence, strokes: np.ndarray) -> Precedence:
    """The precedences among ``strokes`` (sorted), renumbered 0.. in that order."""
    rank = np.full(full.n, -1, dtype=np.int64)
    rank[strokes] = np.arange(len(strokes))
    e = rank[full.edges] if len(full.edges) else np.zeros((0, 2), dtype=np.int64)
    return Precedence(len(strokes), e[(e >= 0).all(axis=1)])


def ordered_by_visits(job: Job, full: Precedence, cfg: OrderConfig) -> tuple[Plan, str]:
    """With stations: the visits (``order.visits``), then each visit's strokes ordered as a job of
    their own; the visits' order keeps every precedence between them."""
    from saypaint.compiler.order.visits import moves_s, plan_visits
    from saypaint.compiler.stations.windows import inside, stroke_extents
    st = job.stations
    lo, hi = stroke_extents(job.strokes, st.margin_m)
    visit_of, visits = plan_visits(inside(lo, hi, st.offsets, st.window_m), full.lists(1), full.lists(0),
                                   full.edges, st, stroke_paints(job.strokes))
    order, reverse, visit, said = [], [], [], []
    for v in range(len(visits)):
        mine = np.flatnonzero(visit_of == v)
        part = job.replace(strokes=tuple(job.strokes[i] for i in mine), plan=None, stations=None,
                           trajectory=None, joint_trajectory=None, target=None)
        o, r, _, text = ordered(part, restricted(full, mine), cfg)
        order.append(mine[o])
        reverse.append(r)
        visit.append(np.full(len(o), v))
        said.append(f"visit {v + 1} (station {int(visits[v]) + 1}, {len(mine)} strokes): {text}")
    plan = Plan(order=np.concatenate(order), reverse=np.concatenate(reverse), precedence=full.reduced().edges,
                visit=np.concatenate(visit), visits=visits)
    head = (f"{len(visits)} visits to {len(st.offsets)} stations, base moves {moves_s(st, visits):.1f} s; "
            if len(visits) else "")
    return plan, head + "; ".join(said)


def order_pass(job: Job, cfg: OrderConfig, ctx: PassContext) -> Job:
    """Painting order and directions minimising travel and can changes, keeping the picture identical."""
    if len(job.strokes) > cfg.max_strokes:
        raise SaypaintError(f"the job has {len(job.strokes)} strokes, more than the {cfg.max_strokes} 'order' takes",
                            "fit fewer strokes, or raise the limit with --set order.max_strokes=N")
    full = precedence(job, cfg.profile, ctx.device, cfg.overlap_tolerance)
    if job.stations is not None and len(job.strokes):
        plan, said = ordered_by_visits(job, full, cfg)
    else:
        order, reverse, reduced, said = ordered(job, full, cfg)
        plan = Plan(order=order, reverse=reverse, precedence=reduced)
    if not respects(plan.order, full):
        raise AssertionError("the order breaks a precedence; this is a bug")
    plan = dataclasses.replace(plan, profile=cfg.profile, overlap_tolerance=cfg.overlap_tolerance)
    slots = ""
    if job.motion.slots > 1 and len(job.strokes) and all(s.paint is not None for s in job.strokes):
        if plan.visit is None:
            plan = runs_for_slots(plan, full, stroke_paints(job.strokes), job.motion)
            if not respects(plan.order, full):
                raise AssertionError("moving can runs broke a precedence; this is a bug")
        cans = stroke_paints(job.strokes)[plan.order]
        schedule = page_slots(cans, job.motion.slots)
        plan = dataclasses.replace(plan, slot=schedule.slot)
        slots = (f"; {job.motion.slots} slots: {schedule.swaps} swaps from the rack (at least "
                 f"{fewest_swaps(cans, job.motion.slots)}), {schedule.switches} slot switches")
    costs = Costs(job, cfg)
    n = len(job.strokes)
    fit = Plan(order=np.arange(n), reverse=np.zeros(n, dtype=bool))
    ctx.log(f"{len(full.edges)} precedences ({len(plan.precedence)} after transitive reduction) among "
            f"{n} strokes; travel "
            f"{travel_lengths(job.strokes, fit).sum():.3f} m → {travel_lengths(job.strokes, plan).sum():.3f} m, "
            f"can changes {paint_changes(job.strokes, fit.order)} → {paint_changes(job.strokes, plan.order)}; "
            f"objective {costs.total(fit.order, fit.reverse):.1f} s (fit order), {said}{slots}")
    return job.replace(plan=plan, trajectory=None, joint_trajectory=None)


def runs_for_slots(plan: Plan, full: Precedence, paints: np.ndarray, motion: Motion) -> Plan:
    """The plan's runs of one can reordered, where the precedences let them pass each other, for
    the fewest seconds changing cans on the motion model's tool of several slots (``order.slots``);
    each run keeps its own order and directions."""
    cans = paints[plan.order]
    starts = np.flatnonzero(np.r_[True, cans[1:] != cans[:-1]])
    run_of_place = np.cumsum(np.r_[True, cans[1:] != cans[:-1]]) - 1
    run_of = np.empty(len(plan.order), dtype=np.int64)
    run_of[plan.order] = run_of_place
    before = np.zeros((len(starts), len(starts)), dtype=bool)
    if len(full.edges):
        a, b = run_of[full.edges[:, 0]], run_of[full.edges[:, 1]]
        before[a[a != b], b[a != b]] = True
    runs = fewer_swaps(cans[starts].tolist(), before, motion.slots, motion.can_change_s, motion.slot_switch_s)
    if runs == list(range(len(starts))):
        return plan
    ends = np.r_[starts[1:], len(cans)]
    places = np.concatenate([np.arange(starts[r], ends[r]) for r in runs])
    return dataclasses.replace(plan, order=plan.order[places], reverse=plan.reverse[places])


def order_keeps_the_picture(before: Job | None, after: Job) -> list[str]:
    """Rendering in the plan's order equals rendering in the fit's order to within 1/255."""
    if after.plan is None or not after.strokes:
        return []
    profile = after.plan.profile or OrderConfig.profile
    from saypaint.compiler.render.strokes import render_strokes
    a = render_strokes(after.strokes, after.canvas, profile=profile)
    b = render_strokes(after.strokes, after.canvas, order=after.plan.order, profile=profile)
    worst = float(np.abs(a - b).max())
    return [f"the new order changes the picture by {worst * 255:.2f}/255 somewhere"] if worst > 1 / 255 else []
