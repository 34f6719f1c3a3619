"""``order`` pass: a painting order that saves travel and can changes without changing the picture.

Paint is opaque, so stroke i must stay before stroke j when i came first in the fit's order, their
footprints share a pixel and their paints differ; strokes of the same paint commute (compositing
one colour over itself is symmetric in the two alphas). Those constraints form a DAG. The order is
built greedily — among the strokes whose predecessors are done, the nearest stroke end of the
loaded paint (a k-d tree per paint), unless another paint's nearest end (a k-d tree over all) is
cheaper even with the can change; a forced change goes to the paint on the critical path (the
available stroke with the longest chain of precedences still ahead) — then improved by moves that keep every precedence: or-opt relocation of
runs of 1–3 strokes to any valid gap, and flipping single strokes. (Plain 2-opt would reverse whole
runs and break precedence inside them.) The objective is travel time plus can-change time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from saypaint.errors import SaypaintError
from saypaint.invariants import register_invariant
from saypaint.ir import Job, Plan
from saypaint.options import check_range, option
from saypaint.passes import PassContext, config_from_provenance, register_pass

from .plan_metrics import endpoints, paint_changes, stroke_paints, travel_lengths
from .renderer import footprints, render_strokes


@dataclass(frozen=True)
class OrderConfig:
    can_change_s: float = option(15.0, "time to change the spray can (s), weighed against travel")
    travel_speed: float = option(0.5, "average travel speed between strokes (m/s) for the objective")
    improve: bool = option(True, "run the local improvement moves after the greedy order")
    max_run: int = option(3, "longest run of strokes an or-opt move relocates")
    sweeps: int = option(4, "most improvement sweeps")
    profile: str = option("spray", "stroke cross-section used for footprints (spray or brush)")
    overlap_tolerance: float = option(0.5 / 255, "strokes overlap where the product of their alphas exceeds this "
                                      "at some pixel (swapping them changes it by at most that); 0: any shared pixel")

    def __post_init__(self):
        check_range("can_change_s", self.can_change_s, 0, None)
        check_range("travel_speed", self.travel_speed, 0, None, lo_open=True)
        check_range("max_run", self.max_run, 1, 16)
        check_range("sweeps", self.sweeps, 0, 1000)
        check_range("overlap_tolerance", self.overlap_tolerance, 0, 1)
        if self.profile not in ("spray", "brush"):
            raise SaypaintError(f"option 'profile' is {self.profile!r}", "use spray or brush")


@dataclass
class Precedence:
    """Edges i → j (i must be painted before j) as CSR lists of successors and predecessors."""

    n: int
    edges: np.ndarray  # (E, 2)

    def lists(self, column: int) -> list[np.ndarray]:
        src, dst = self.edges[:, column], self.edges[:, 1 - column]
        order = np.argsort(src, kind="stable")
        bounds = np.searchsorted(src[order], np.arange(self.n + 1))
        return [dst[order[bounds[i]:bounds[i + 1]]] for i in range(self.n)]


def precedence(job: Job, profile: str = "spray", device: str = "cpu", tolerance: float = 0.5 / 255) -> Precedence:
    """Pairs of strokes of different paint that overlap: swapping strokes i and j changes a pixel
    by α_i·α_j·|c_i − c_j| ≤ α_i·α_j, so they overlap where α_i·α_j exceeds ``tolerance`` at some
    raster pixel (0 counts any shared pixel)."""
    n = len(job.strokes)
    tiles, strokes, alpha = footprints(job.strokes, job.canvas, profile=profile, device=device)
    if len(tiles) == 0:
        return Precedence(n, np.zeros((0, 2), dtype=np.int64))
    starts = np.flatnonzero(np.r_[True, tiles[1:] != tiles[:-1]])
    sizes = np.diff(np.r_[starts, len(tiles)])
    rank = np.arange(len(tiles)) - np.repeat(starts, sizes)
    partners = np.repeat(sizes, sizes) - 1 - rank           # rows after this one on the same tile
    a = np.repeat(np.arange(len(tiles)), partners)
    offs = np.arange(len(a)) - np.repeat(np.cumsum(partners) - partners, partners) + 1
    b = a + offs
    paints = stroke_paints(job.strokes)
    differ = paints[strokes[a]] != paints[strokes[b]]
    a, b = a[differ], b[differ]
    keep = np.zeros(len(a), dtype=bool)
    for lo in range(0, len(a), 1 << 16):                     # bounded memory: 65536 pairs × tile² at a time
        sl = slice(lo, lo + (1 << 16))
        keep[sl] = (alpha[a[sl]] * alpha[b[sl]]).max(axis=1) > tolerance
    i, j = strokes[a[keep]], strokes[b[keep]]                # i < j: rows are sorted by stroke index
    edges = np.unique(np.stack([i, j], 1), axis=0) if len(i) else np.zeros((0, 2), dtype=np.int64)
    return Precedence(n, edges.astype(np.int64))


class Costs:
    """Travel-plus-can-change cost between consecutive strokes, vectorised."""

    def __init__(self, job: Job, cfg: OrderConfig):
        self.first, self.last = endpoints(job.strokes)
        self.paint = stroke_paints(job.strokes)
        self.speed = cfg.travel_speed
        self.change = cfg.can_change_s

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


def greedy(job: Job, prec: Precedence, costs: "Costs") -> tuple[np.ndarray, np.ndarray]:
    """Nearest available stroke end, staying with the loaded can unless changing is cheaper; a forced
    change goes to the paint holding the available stroke with the longest chain of precedences still
    ahead of it (the critical path bounds the changes left), then to the one with most strokes."""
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
    pos = np.array([0.0, job.canvas.height_m])  # start at the canvas's top-left corner
    current = None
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


def improve(order: np.ndarray, reverse: np.ndarray, prec: Precedence, costs: Costs, max_run: int,
            sweeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Flip single strokes and relocate runs of 1..max_run strokes while that lowers the cost and
    every precedence still holds."""
    n = len(order)
    preds, succs = prec.lists(1), prec.lists(0)
    order, reverse = order.copy(), reverse.copy()
    for _ in range(sweeps):
        improved = False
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
                improved = True
        # Or-opt relocation.
        for length in range(1, max_run + 1):
            k = 0
            pos = np.empty(n, dtype=np.int64)
            pos[order] = np.arange(n)
            while k + length <= n:
                run = order[k:k + length]
                run_rev = reverse[k:k + length]
                in_run = np.zeros(n, dtype=bool)
                in_run[run] = True
                lo = max((pos[p] for s in run for p in preds[s] if not in_run[p]), default=-1)
                hi = min((pos[q] for s in run for q in succs[s] if not in_run[q]), default=n)
                rest = np.concatenate([order[:k], order[k + length:]])
                rest_rev = np.concatenate([reverse[:k], reverse[k + length:]])
                # Cost saved by taking the run out.
                saved = 0.0
                if k > 0:
                    saved += costs.link1(order[k - 1], reverse[k - 1], run[0], run_rev[0])
                if k + length < n:
                    saved += costs.link1(run[-1], run_rev[-1], order[k + length], reverse[k + length])
                if 0 < k < n - length:
                    saved -= costs.link1(order[k - 1], reverse[k - 1], order[k + length], reverse[k + length])
                # Gaps g: insert before rest[g]; valid when every predecessor sits before and every
                # successor after (positions in ``rest`` are shifted by the run's removal).
                shift = lambda p: p if p < k else p - length  # noqa: E731
                g_lo = shift(lo) + 1 if lo >= 0 else 0
                g_hi = shift(hi) if hi < n else len(rest)
                gaps = np.arange(g_lo, g_hi + 1)
                gaps = gaps[gaps != k]
                if len(gaps) == 0:
                    k += 1
                    continue
                add = np.zeros(len(gaps))
                has_prev = gaps > 0
                has_next = gaps < len(rest)
                gp = np.clip(gaps - 1, 0, len(rest) - 1)
                gn = np.clip(gaps, 0, len(rest) - 1)
                add += np.where(has_prev, costs.link(rest[gp], rest_rev[gp], run[0], run_rev[0]), 0.0)
                add += np.where(has_next, costs.link(run[-1], run_rev[-1], rest[gn], rest_rev[gn]), 0.0)
                both = has_prev & has_next
                add -= np.where(both, costs.link(rest[gp], rest_rev[gp], rest[gn], rest_rev[gn]), 0.0)
                best = int(np.argmin(add))
                if add[best] < saved - 1e-9:
                    g = int(gaps[best])
                    order = np.concatenate([rest[:g], run, rest[g:]])
                    reverse = np.concatenate([rest_rev[:g], run_rev, rest_rev[g:]])
                    pos[order] = np.arange(n)
                    improved = True
                k += 1
        if not improved:
            break
    return order, reverse


def respects(order: np.ndarray, prec: Precedence) -> bool:
    pos = np.empty(len(order), dtype=np.int64)
    pos[order] = np.arange(len(order))
    return bool(np.all(pos[prec.edges[:, 0]] < pos[prec.edges[:, 1]])) if len(prec.edges) else True


@register_pass("order", OrderConfig, requires=("strokes",), provides=("plan",))
def order_pass(job: Job, cfg: OrderConfig, ctx: PassContext) -> Job:
    """Painting order and directions minimising travel and can changes, keeping the picture identical."""
    prec = precedence(job, cfg.profile, ctx.device, cfg.overlap_tolerance)
    costs = Costs(job, cfg)
    order, reverse = greedy(job, prec, costs)
    greedy_cost = costs.total(order, reverse)
    if cfg.improve:
        order, reverse = improve(order, reverse, prec, costs, cfg.max_run, cfg.sweeps)
    if not respects(order, prec):
        raise AssertionError("the order breaks a precedence; this is a bug")
    plan = Plan(order=order, reverse=reverse)
    fit = Plan(order=np.arange(len(job.strokes)), reverse=np.zeros(len(job.strokes), dtype=bool))
    ctx.log(f"{len(prec.edges)} precedences among {len(job.strokes)} strokes; travel "
            f"{travel_lengths(job.strokes, fit).sum():.3f} m → {travel_lengths(job.strokes, plan).sum():.3f} m, "
            f"can changes {paint_changes(job.strokes, fit.order)} → {paint_changes(job.strokes, order)}; "
            f"objective {costs.total(fit.order, fit.reverse):.1f} s (fit order), {greedy_cost:.1f} s (greedy), "
            f"{costs.total(order, reverse):.1f} s (improved)")
    return job.replace(plan=plan, trajectory=None, joint_trajectory=None)


@register_invariant("order")
def order_keeps_the_picture(before: Job | None, after: Job) -> list[str]:
    """Rendering in the plan's order equals rendering in the fit's order to within 1/255."""
    if after.plan is None or not after.strokes:
        return []
    profile = config_from_provenance(after, "order", OrderConfig).profile
    a = render_strokes(after.strokes, after.canvas, profile=profile)
    b = render_strokes(after.strokes, after.canvas, order=after.plan.order, profile=profile)
    worst = float(np.abs(a - b).max())
    return [f"the new order changes the picture by {worst * 255:.2f}/255 somewhere"] if worst > 1 / 255 else []
