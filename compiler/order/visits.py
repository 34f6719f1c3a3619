"""Which station visit paints each stroke, keeping every precedence.

Stations are visited back and forth along their sequence (a rail left to right, a grid's snake):
0, 1, …, S−1, S−2, …, 0, 1, … . Taking the strokes in the fit's order (every precedence runs from a
lower index to a higher), each goes to the earliest visit, no earlier than its predecessors' visits,
whose station reaches it. That is the earliest any order keeping the precedences can paint it, by
induction over the strokes, so the last visit used is the fewest this sweep allows: a station is
visited again only where precedences cross between stations both ways. Visits left empty drop
out, and two visits of one station that then meet merge. Both directions of the sweep are tried.

On a grid, strokes whose precedences wander far make a sweep return many times. So visits are
also chosen greedily (``greedy_visits``): from where the base stands, each next visit goes to the
station that paints the most strokes — every stroke it reaches whose predecessors are done,
again and again while that frees more — the nearer station on a tie. Of the sweeps and the greedy
choice, the plan with the fewest visits wins, then the one with the shorter base moves. Last, a
visit goes wherever each of its strokes fits into another visit of a station reaching it, between
its predecessors' visits and its successors' (``merge_visits``, smallest visits first).

Each visit loads every paint it uses at least once, so the plan then thins out the paints per
visit (``consolidate_paints``): a visit's strokes of one paint move, each on its own, into other
visits that already use that paint and whose station reaches the stroke, between its
predecessors' visits and its successors', so that visit loads one paint fewer.
"""
from __future__ import annotations

import numpy as np

from saypaint.errors import SaypaintError
from saypaint.job.ir import Stations


def sweep(n: int, length: int, backwards: bool) -> np.ndarray:
    """The first ``length`` stations of the back-and-forth sweep over n stations."""
    there = np.arange(n) if not backwards else np.arange(n)[::-1]
    cycle = np.r_[there, there[-2:0:-1]] if n > 1 else there
    return np.resize(cycle, length)


def earliest_visits(cover: np.ndarray, preds: list[np.ndarray], sequence: np.ndarray) -> np.ndarray:
    """Per stroke, the earliest visit (an index into ``sequence``) no earlier than its
    predecessors' whose station reaches it (``cover`` (n, S): stroke i fits station k)."""
    n = len(cover)
    visit = np.zeros(n, dtype=np.int64)
    # The next visit of each station at or after each place in the sequence.
    nxt = np.full((len(sequence) + 1, cover.shape[1]), len(sequence), dtype=np.int64)
    for v in range(len(sequence) - 1, -1, -1):
        nxt[v] = nxt[v + 1]
        nxt[v, sequence[v]] = v
    for i in range(n):
        v0 = int(visit[preds[i]].max(initial=0))
        visit[i] = nxt[v0, cover[i]].min()
    return visit


def compact(visit: np.ndarray, sequence: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Visits renumbered over those used, with consecutive visits of one station merged: (visit
    per stroke, station per visit)."""
    used = np.unique(visit)
    stations = sequence[used]
    keep = np.r_[True, stations[1:] != stations[:-1]]
    number = np.cumsum(keep) - 1
    return number[np.searchsorted(used, visit)], stations[keep]


def moves_s(stations: Stations, visits: np.ndarray) -> float:
    return float(sum(stations.move_s(int(a), int(b)) for a, b in zip(visits[:-1], visits[1:])))


def greedy_visits(cover: np.ndarray, edges: np.ndarray, stations: Stations) -> tuple[np.ndarray, np.ndarray]:
    """(visit per stroke, station per visit): each visit to the station that paints the most
    strokes from where the base stands (every stroke it reaches whose predecessors are done, until
    none is left), the nearer on a tie; all stations' closures worked out at once."""
    import scipy.sparse as sp
    n, s = cover.shape
    adj = sp.csr_matrix((np.ones(len(edges), dtype=np.int32), (edges[:, 0], edges[:, 1])), shape=(n, n)) \
        if len(edges) else sp.csr_matrix((n, n), dtype=np.int32)
    indeg = np.asarray(adj.sum(axis=0)).ravel().astype(np.int64)
    met = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    visit = np.full(n, -1, dtype=np.int64)
    visits: list[int] = []
    reach = cover.T                                     # (S, n)
    while not done.all():
        got = np.zeros((s, n), dtype=bool)
        seen = np.broadcast_to(met, (s, n)).copy()
        while True:
            new = reach & ~got & ~done & (seen == indeg)
            if not new.any():
                break
            got |= new
            seen += (sp.csr_matrix(new.astype(np.int32)) @ adj).toarray()
        counts = got.sum(axis=1)
        here = visits[-1] if visits else None
        moves = np.array([0.0 if here is None else stations.move_s(here, k) for k in range(s)])
        if here is not None:
            counts[here] = -1                           # a visit to where it stands would be the last one's
        best = int(np.lexsort((moves, -counts))[0])
        if counts[best] <= 0:
            raise AssertionError("no station can paint a stroke whose predecessors are done; a bug")
        visit[got[best]] = len(visits)
        done |= got[best]
        met += np.asarray(adj[np.flatnonzero(got[best])].sum(axis=0)).ravel().astype(np.int64)
        visits.append(best)
    return visit, np.array(visits, dtype=np.int64)


def _moved(visit: np.ndarray, visits: np.ndarray, cover: np.ndarray, preds, succs, v: int,
           earlier: bool) -> np.ndarray | None:
    """``visit`` with every stroke of visit v moved into other visits that paint strokes, all
    earlier (each to the first after its predecessors' whose station reaches it; strokes in the
    fit's order) or all later (each to the last before its successors'; in reverse), or None
    where one finds none."""
    trial = visit.copy()
    mine = np.flatnonzero(visit == v)
    reaches = cover[:, visits] & (np.bincount(visit, minlength=len(visits)) > 0)[None, :]
    reaches[:, v] = False
    for i in (mine if earlier else mine[::-1]):
        if earlier:
            lo = int(trial[preds[i]].max(initial=0))
            fits = np.flatnonzero(reaches[i, lo:v])
            if not len(fits):
                return None
            trial[i] = lo + fits[0]
        else:
            hi = int(trial[succs[i]].min(initial=len(visits) - 1))
            fits = np.flatnonzero(reaches[i, v + 1:hi + 1])
            if not len(fits):
                return None
            trial[i] = v + 1 + fits[-1]
    return trial


def merge_visits(visit: np.ndarray, visits: np.ndarray, cover: np.ndarray, preds, succs):
    """Visits emptied into others while that keeps every precedence and each stroke within a
    station's reach, smallest first, until none can go (each success empties one visit for good,
    so it ends); then renumbered (``compact``)."""
    while True:
        sizes = np.bincount(visit, minlength=len(visits))
        for v in np.argsort(sizes, kind="stable"):
            if sizes[v] == 0:
                continue
            trial = _moved(visit, visits, cover, preds, succs, int(v), True)
            if trial is None:
                trial = _moved(visit, visits, cover, preds, succs, int(v), False)
            if trial is not None:
                visit = trial
                break
        else:
            return compact(visit, visits)


def consolidate_paints(visit: np.ndarray, visits: np.ndarray, cover: np.ndarray, paints: np.ndarray, preds,
                       succs) -> np.ndarray:
    """``visit`` with paints taken out of visits where that keeps every precedence and reach: of
    each visit's paints, fewest strokes first, all its strokes of one paint moved into other visits
    already using it, each to the nearest one it may go to (earlier: no earlier than its
    predecessors'; later: no later than its successors'). A stroke's predecessors and successors
    have other paints, and whatever links two strokes of one visit runs through strokes of that
    visit, which stay: so each stroke's bounds stand while the others move. Every success loads
    one paint fewer in all, so the passes end."""
    visit = visit.copy()
    n_paints = int(paints.max(initial=-1)) + 1
    v_count = len(visits)
    uses = np.zeros((v_count, n_paints), dtype=np.int64)
    np.add.at(uses, (visit, paints), 1)
    reach = cover[:, visits]                                   # (n, V): stroke fits visit's station
    changed = True
    while changed:
        changed = False
        groups = np.argwhere(uses > 0)
        for v, c in groups[np.argsort(uses[groups[:, 0], groups[:, 1]], kind="stable")].tolist():
            if uses[v, c] == 0 or (uses[:, c] > 0).sum() < 2:
                continue
            mine = np.flatnonzero((visit == v) & (paints == c))
            homes = uses[:, c] > 0
            homes[v] = False
            target = np.empty(len(mine), dtype=np.int64)
            for k, i in enumerate(mine.tolist()):
                lo = int(visit[preds[i]].max(initial=0))
                hi = int(visit[succs[i]].min(initial=v_count - 1))
                ok = np.flatnonzero(homes[lo:hi + 1] & reach[i, lo:hi + 1]) + lo
                if not len(ok):
                    break
                target[k] = ok[np.argmin(np.abs(ok - v))]
            else:
                visit[mine] = target
                uses[v, c] = 0
                np.add.at(uses[:, c], target, 1)
                changed = True
    return visit


def plan_visits(cover: np.ndarray, preds: list[np.ndarray], succs: list[np.ndarray], edges: np.ndarray,
                stations: Stations, paints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(visit per stroke, station per visit): of the two sweep directions and the greedy choice,
    the fewest visits, then the shorter moves; then merged (``merge_visits``), the paints per
    visit thinned out (``consolidate_paints``, from the strokes' ``paints``) and merged again."""
    s = cover.shape[1]
    if not cover.any(axis=1).all():
        raise SaypaintError(f"stroke {int(np.flatnonzero(~cover.any(axis=1))[0])} lies inside no station's window",
                            "run the stations pass again on this job")
    best = None
    for backwards in (False, True):
        # Each stroke finds its station within one cycle of the sweep after its predecessors'.
        sequence = sweep(s, 2 * s * (longest_chain(preds) + 1), backwards)
        visit, visits = compact(earliest_visits(cover, preds, sequence), sequence)
        cost = (len(visits), moves_s(stations, visits))
        if best is None or cost < best[0]:
            best = (cost, visit, visits)
    if s > 1:
        visit, visits = greedy_visits(cover, edges, stations)
        cost = (len(visits), moves_s(stations, visits))
        if cost < best[0]:
            best = (cost, visit, visits)
    visit, visits = merge_visits(best[1], best[2], cover, preds, succs)
    visit = consolidate_paints(visit, visits, cover, paints, preds, succs)
    return merge_visits(*compact(visit, visits), cover, preds, succs)


def longest_chain(preds: list[np.ndarray]) -> int:
    """Strokes on the longest path of precedences (each can cost at most one cycle of the sweep)."""
    depth = np.zeros(len(preds), dtype=np.int64)
    for i, p in enumerate(preds):
        if len(p):
            depth[i] = depth[p].max() + 1
    return int(depth.max(initial=0)) + 1
