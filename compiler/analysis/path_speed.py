"""The fastest any motion can spray a stroke's pieces: the paint term of the duration's lower bound.

On a piece's path q(s) (the C² cubic spline the time pass flies, ``time.path_timing.NozzlePath``),
every motion has, with x = ṡ² and u = s̈, per canvas axis k
    |q'_k·u + q''_k·x| ≤ a_k,     |q'_k|·√x ≤ v_k,     |q'|·√x ≤ v_paint,
so the acceleration along the path and the acceleration the bend needs share one box (letting
each use the whole box would be ~9 % optimistic on curly strokes).
An upper bound X(s) on every real x(s) comes from a forward and a backward sweep. Each knot
interval of the spline is cut into steps; at the sample points X is capped by the velocity,
paint-speed and bend limits (the last exact: some u exists iff |q'_x·q''_y − q'_y·q''_x|·x ≤
a_x·|q'_y| + a_y·|q'_x|); over a step it follows a line X + 2·Û·σ that no real profile can cross:
Û bounds u at every point of the line — over the exact ranges of q'' (linear on a knot interval of
the spline) and q' (quadratic) on the step, and over the speeds along the line itself (one linear
equation) — so the line is a super-solution of X' = 2·U(s, X) and, by the comparison principle,
every real profile stays under it. The time is at least ∫ ds / √min(forward line, backward line,
the step's velocity limits), integrated over chords (which lie above the lines clamped at 0).
Steps are shorter where the path bends harder (``substeps``). All pieces are swept at once, padded
to the longest.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saypaint.compiler.time.path_timing import NozzlePath, path_coordinate

SUBSTEPS = 64          # most sweep steps per knot interval of the spline (where it bends hard) ...
STRAIGHT_SUBSTEPS = 4  # ... fewest (where it is nearly straight) ...
BEND_SUBSTEPS = 1.0    # ... and in between this many per 1/m of |q''| (the tighter bend of the interval's ends)
FLOOR = 1e-12         # (m/s)² below which a bound on ṡ² counts as this (it only shortens the bound)


@dataclass
class PieceSteps:
    """One piece's sample points as the sweeps see them: the ṡ² limit at each point (N); per step
    its length, a limit on ṡ² all along it (the velocity and paint-speed bounds at the least |q'|
    there), and the ranges of q' and q'' (x, y) over it ((N − 1) and (N − 1, 2)); |q'| at both ends
    (canvas speed = |q'|·ṡ)."""

    limit: np.ndarray
    length: np.ndarray
    step_limit: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    end_norms: np.ndarray
    end_tangents: np.ndarray   # (2, 2): unit direction of travel on the canvas at the first and last point
    end_rise: np.ndarray       # (2,): dz per canvas metre travelled there

    def reversed(self) -> PieceSteps:
        """The piece flown backwards (s ↦ S − s: q' changes sign, q'' does not)."""
        return PieceSteps(self.limit[::-1], self.length[::-1], self.step_limit[::-1], -self.p_hi[::-1],
                          -self.p_lo[::-1], self.c_lo[::-1], self.c_hi[::-1], self.end_norms[::-1],
                          -self.end_tangents[::-1], -self.end_rise[::-1])

    @property
    def end_speeds(self) -> np.ndarray:
        """The fastest the nozzle can be at the first and last point (canvas m/s)."""
        return np.sqrt(self.limit[[0, -1]]) * self.end_norms


def substeps(path: NozzlePath, ss: np.ndarray) -> np.ndarray:
    """Sweep steps per knot interval, more where the path bends harder: the ranges of q' and q''
    over a step, and the speeds along its line, loosen the bound in proportion to the step's
    length times the bend (on the 1024 curly strokes of the order/time benchmark, 4 steps a knot
    interval everywhere leave the bound 3.4 % under TOPPRA's time at the full bounds, this 1.1 %)."""
    bend = np.abs(path.xy(ss, 2)).max(axis=1)
    wanted = np.ceil(np.maximum(bend[:-1], bend[1:]) * BEND_SUBSTEPS).astype(np.int64)
    return np.clip(wanted, STRAIGHT_SUBSTEPS, SUBSTEPS)


def piece_steps(way: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> PieceSteps:
    """Sample points and step ranges of the piece with waypoints ``way`` (x, y, z, τ)."""
    ss = path_coordinate(way)
    path = NozzlePath(ss, way)
    m = len(ss) - 1
    knots = substeps(path, ss)
    interval = np.repeat(np.arange(m), knots)                        # the knot interval of every step
    first = np.r_[0, np.cumsum(knots)[:-1]]
    s = np.r_[ss[interval] + np.diff(ss)[interval] * (np.arange(len(interval)) - first[interval]) / knots[interval],
              ss[-1]]
    q1, q2 = path.xy(s, 1), path.xy(s, 2)
    length = np.diff(s)
    q3 = path.xy(0.5 * (s[1:] + s[:-1]), 3)                           # constant on each knot interval
    lo, hi = np.minimum(q1[:-1], q1[1:]), np.maximum(q1[:-1], q1[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = -q2[:-1] / q3                                             # where q''_k = 0: q'_k's extreme
        inside = (turn > 0) & (turn < length[:, None])
        vertex = q1[:-1] - 0.5 * q2[:-1] ** 2 / q3
    p_lo, p_hi = np.where(inside, np.minimum(lo, vertex), lo), np.where(inside, np.maximum(hi, vertex), hi)
    # Limits at the points; a knot takes the tighter of the two intervals meeting there.
    starting, ending = np.r_[interval, m - 1], np.r_[0, interval]      # intervals a point starts / ends
    chord = np.linalg.norm(np.diff(way[:, :2], axis=0), axis=1)
    pace = np.diff(way[:, 3]) / np.maximum(chord, 1e-300)              # 1 / paint speed
    dz = np.abs(np.diff(way[:, 2])) / np.maximum(np.diff(ss), 1e-300)
    pace_pt, dz_pt = np.maximum(pace[starting], pace[ending]), np.maximum(dz[starting], dz[ending])
    norm = np.linalg.norm(q1, axis=1)
    bend = np.abs(q1[:, 0] * q2[:, 1] - q1[:, 1] * q2[:, 0])
    room = amax[0] * np.abs(q1[:, 1]) + amax[1] * np.abs(q1[:, 0])
    with np.errstate(divide="ignore"):
        limit = np.min(np.column_stack([
            1 / (pace_pt * norm) ** 2, (vmax[0] / np.abs(q1[:, 0])) ** 2, (vmax[1] / np.abs(q1[:, 1])) ** 2,
            (vmax[2] / dz_pt) ** 2, room / bend]), axis=1)
    least = np.where(p_lo > 0, p_lo, np.where(p_hi < 0, -p_hi, 0.0))          # least |q'_k| on a step
    step = interval
    with np.errstate(divide="ignore"):
        step_limit = np.min(np.column_stack([
            1 / (pace[step] ** 2 * (least ** 2).sum(axis=1)), (vmax[0] / least[:, 0]) ** 2,
            (vmax[1] / least[:, 1]) ** 2, (vmax[2] / dz[step]) ** 2]), axis=1)
    ends = norm[[0, -1]]
    rise = (np.diff(way[:, 2]) / np.maximum(np.diff(ss), 1e-300))[[0, -1]] / np.maximum(ends, 1e-300)
    return PieceSteps(limit, length, step_limit, p_lo, p_hi, np.minimum(q2[:-1], q2[1:]),
                      np.maximum(q2[:-1], q2[1:]), ends, q1[[0, -1]] / np.maximum(ends, 1e-300)[:, None], rise)


@dataclass
class Stack:
    """Many pieces' steps padded to one length (padding: steps of length 0, limits +inf)."""

    limit: np.ndarray    # (P, N)
    length: np.ndarray   # (P, N − 1)
    step_limit: np.ndarray
    p_lo: np.ndarray     # (P, N − 1, 2), and alike
    p_hi: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    points: np.ndarray   # (P,) real sample points per piece


def stack(pieces: list[PieceSteps]) -> Stack:
    """Pad pieces given longest first (so the pieces still going at any step are a leading block)."""
    n = len(pieces[0].limit)
    points = np.array([len(p.limit) for p in pieces])
    if np.any(np.diff(points) > 0):
        raise ValueError("pieces must come longest first")

    def pad(name, width, fill):
        arrays = [getattr(p, name) for p in pieces]
        out = np.full((len(arrays), width) + arrays[0].shape[1:], fill, dtype=float)
        for i, a in enumerate(arrays):
            out[i, :len(a)] = a
        return out

    return Stack(pad("limit", n, np.inf), pad("length", n - 1, 0.0), pad("step_limit", n - 1, np.inf),
                 pad("p_lo", n - 1, 1.0), pad("p_hi", n - 1, 1.0), pad("c_lo", n - 1, 0.0), pad("c_hi", n - 1, 0.0),
                 points)


@dataclass
class _StepSlopes:
    """What Û (``largest_acceleration``) takes from each step's ranges alone, worked out for every
    step of every piece before a sweep walks them (the sweep's loop then does only what depends on
    the speed), step-major — (N − 1, P, ...) — so a step's pieces still going are a leading view."""

    a: np.ndarray            # the x and y acceleration bounds
    c: np.ndarray            # per axis, the numerator's slope: the least q''_k (−the largest where q'_k < 0)
    p_small: np.ndarray      # the least |q'_k| over the step
    a_small: np.ndarray      # a_k / p_small
    run: np.ndarray          # 2·ℓ, (N − 1, P, 1)
    both_small: np.ndarray   # p_small + 2·ℓ·c
    both_large: np.ndarray   # p_large + 2·ℓ·c, p_large the largest |q'_k|
    grows: np.ndarray        # both_small > 0
    bending: np.ndarray      # c ≥ 0
    moves: np.ndarray        # q'_k keeps one sign over the step (an axis that does not sets no bound)

    @classmethod
    def of(cls, st: Stack, amax: np.ndarray) -> _StepSlopes:
        p_lo, p_hi, c_lo, c_hi = (np.swapaxes(v, 0, 1) for v in (st.p_lo, st.p_hi, st.c_lo, st.c_hi))
        pos, neg = p_lo > 0, p_hi < 0
        c = np.where(pos, c_lo, -c_hi)
        p_small = np.where(pos, p_lo, np.where(neg, -p_hi, 1.0))
        p_large = np.where(pos, p_hi, np.where(neg, -p_lo, 1.0))
        run = 2 * np.swapaxes(st.length, 0, 1)[:, :, None]
        both_small = p_small + run * c
        a = np.asarray(amax[:2], dtype=float)
        return cls(a, c, p_small, a / p_small, run, both_small, p_large + run * c, both_small > 0, c >= 0,
                   pos | neg)

    def largest_acceleration(self, j: int, pieces: int, x: np.ndarray) -> np.ndarray:
        """Û: the slope of a line V = x + 2·Û·σ over step j of the first ``pieces`` pieces, one
        per ṡ² at the step's start (``x``: (pieces, K)), that no real profile starting under ``x``
        can cross — V' ≥ 2·U(s, V) all along it, so the comparison principle keeps X ≤ V (+inf
        where no axis gives such a line); (pieces, K).

        Per axis, u ≤ (a − c·y) / p with c the least q''_k and p = |q'_k| (c = −(largest q''_k)
        where q'_k < 0), maximised over the step's ranges: the numerator over c, the divisor over p
        (its least value for a positive numerator, its largest for a negative one). Along V, y runs
        from x to x + 2·ℓ·Û, so Û solves one linear equation: where c ≥ 0 the numerator peaks at
        V's lower end."""
        at = (j, slice(0, pieces), None)
        y = x[:, :, None]
        num = self.a - self.c[at] * y
        with np.errstate(divide="ignore", invalid="ignore"):
            slowing = num / self.both_large[at]                       # c ≥ 0 and a negative numerator
            falls_to_rest = y + self.run[at] * slowing < 0            # V would reach ṡ² = 0: rise instead
            bent = np.where(num >= 0, num / self.p_small[at], np.where(falls_to_rest, self.a_small[at], slowing))
            growing = np.where(self.grows[at], num / self.both_small[at], np.inf)
        bound = np.where(self.bending[at], bent, growing)
        return np.min(np.where(self.moves[at], bound, np.inf), axis=2)


def sweep(st: Stack, start: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward sweeps of every piece (longest first) from each ṡ² ≤ ``start`` ((P, K): K starts a
    piece): the bound at each sample point (P·K, N) and the slope Û of each step's line
    (P·K, N − 1), piece-major; padding keeps the last value."""
    p_count, k_count = start.shape
    n = st.limit.shape[1]
    slopes = _StepSlopes.of(st, amax)
    limit = np.swapaxes(st.limit, 0, 1)
    going = np.searchsorted(-st.points, -np.arange(1, n), side="left")   # per step j, the pieces with one
    x = np.empty((n, p_count, k_count))
    slope = np.zeros((n - 1, p_count, k_count))
    x[0] = np.minimum(start, limit[0][:, None])
    for j in range(n - 1):
        k = int(going[j])                                   # a leading block: pieces come longest first
        x[j + 1, k:] = x[j, k:]
        u = slopes.largest_acceleration(j, k, x[j, :k])
        slope[j, :k] = u
        with np.errstate(invalid="ignore"):
            grown = np.where(np.isfinite(u), np.maximum(x[j, :k] + slopes.run[j, :k] * u, 0.0), np.inf)
        x[j + 1, :k] = np.minimum(limit[j + 1, :k, None], grown)
    return (np.moveaxis(x, 0, 2).reshape(p_count * k_count, n),
            np.moveaxis(slope, 0, 2).reshape(p_count * k_count, n - 1))


def chord_time(length, g0, g1) -> np.ndarray:
    """Time over a stretch where ṡ² lies under the chord from g0 to g1 (each clamped up to FLOOR:
    the chord lies above a line clamped at 0, which is convex)."""
    return 2 * length / (np.sqrt(np.maximum(g0, FLOOR)) + np.sqrt(np.maximum(g1, FLOOR)))


def capped_line_time(length, g0, g1, cap) -> np.ndarray:
    """Time over a stretch where ṡ² is under min(the line from g0 to g1, cap): the line's part
    under the cap, and the rest at the cap."""
    with np.errstate(divide="ignore", invalid="ignore"):
        at = np.clip(np.where(g1 != g0, (cap - g0) / (g1 - g0), 0.0), 0.0, 1.0) * length   # where it meets the cap
    rises = g1 > g0
    under = np.where(rises, at, length - at)                      # length of the part under the cap
    under = np.where((g0 <= cap) & (g1 <= cap), length, np.where((g0 >= cap) & (g1 >= cap), 0.0, under))
    low_end = np.where(rises, g0, g1)
    return chord_time(under, low_end, np.minimum(np.maximum(g0, g1), cap)) + (length - under) / np.sqrt(
        np.maximum(cap, FLOOR))


def step_times(length, f0, fu, b1, bu, cap) -> np.ndarray:
    """Per step, ∫ ds / √min(F, B, cap): F = f0 + 2·fu·σ the forward line from the step's start,
    B = b1 + 2·bu·(ℓ − σ) the backward line from its end (an infinite slope: no line)."""
    big = 1e30
    cap = np.minimum(cap, big)
    f0, fu = np.where(np.isfinite(fu), f0, big), np.where(np.isfinite(fu), fu, 0.0)
    b1, bu = np.where(np.isfinite(bu), b1, big), np.where(np.isfinite(bu), bu, 0.0)
    # F − B = d0 + rate·σ changes sign at most once.
    d0, rate = f0 - b1 - 2 * bu * length, 2 * (fu + bu)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = -d0 / rate
    cross = np.clip(np.where((rate != 0) & (at >= 0), at, np.inf), 0.0, length)
    f_first = d0 <= 0                                 # F is the lower line at σ = 0
    f = lambda sig: f0 + 2 * fu * sig                 # noqa: E731
    b = lambda sig: b1 + 2 * bu * (length - sig)      # noqa: E731
    first = np.where(f_first, capped_line_time(cross, f(0.0), f(cross), cap),
                     capped_line_time(cross, b(0.0), b(cross), cap))
    rest = np.where(f_first, capped_line_time(length - cross, b(cross), b(length), cap),
                    capped_line_time(length - cross, f(cross), f(length), cap))
    return first + rest


CHUNK = 1 << 20       # (entry, exit) pairs × steps integrated at once


def pieces_time_bounds(pieces: list[PieceSteps], amax, start_speed, end_speed) -> np.ndarray:
    """Fewest seconds any motion can spray each piece (``piece_steps``), entering it no faster than
    each of ``start_speed`` and leaving no faster than each of ``end_speed`` (canvas m/s, (P,) or
    (P, K) per piece; inf: free): (P,) or (P, K_start, K_end) seconds."""
    start = np.asarray(start_speed, dtype=float)
    end = np.asarray(end_speed, dtype=float)
    single = start.ndim == 1
    if not pieces:
        return np.zeros((0,) if single else (0, start.shape[-1], end.shape[-1]))
    start, end = start.reshape(len(pieces), -1), end.reshape(len(pieces), -1)
    amax = np.asarray(amax, dtype=float)
    order = np.argsort([-len(p.limit) for p in pieces], kind="stable")
    steps = [pieces[i] for i in order]
    ahead, behind = stack(steps), stack([p.reversed() for p in steps])
    norms = np.array([p.end_norms for p in steps])
    ks, ke = start.shape[1], end.shape[1]
    fx, fu = sweep(ahead, (start[order] / norms[:, :1]) ** 2, amax)
    bx, bu = sweep(behind, (end[order] / norms[:, 1:]) ** 2, amax)
    # The backward sweeps in forward order: point j is their point n − 1 − j, step j their step n − 2 − j.
    n = np.repeat(ahead.points, ke)[:, None]
    j = np.arange(ahead.limit.shape[1])[None, :]
    bx = np.take_along_axis(bx, np.clip(n - 1 - j, 0, None), axis=1)
    bu = np.take_along_axis(bu, np.clip(n - 2 - j[:, :-1], 0, None), axis=1)
    fx, fu = fx.reshape(len(pieces), ks, -1), fu.reshape(len(pieces), ks, -1)
    bx, bu = bx.reshape(len(pieces), ke, -1), bu.reshape(len(pieces), ke, -1)
    times = _summed_step_times(ahead, fx[..., :-1], fu, bx[..., 1:], bu)
    out = np.empty_like(times)
    out[order] = times
    return out[:, 0, 0] if single else out


def _summed_step_times(st: Stack, f0, fu, b1, bu) -> np.ndarray:
    """(P, K_start, K_end): Σ over each piece's steps of ``step_times`` for every pair of forward
    line (f0, fu: (P, K_start, steps)) and backward line (b1, bu: (P, K_end, steps)). Away from a
    piece's ends its lines no longer depend on the entry (or exit) speed, so a step is integrated
    once per distinct forward line and distinct backward line there; each piece's steps are summed
    in order, whatever other pieces share the stack."""
    p_count, ks, steps = f0.shape
    ke = b1.shape[1]
    f_var = ((f0 != f0[:, :1]) | (fu != fu[:, :1])).any(axis=1)          # (P, steps): differs by entry speed
    b_var = ((b1 != b1[:, :1]) | (bu != bu[:, :1])).any(axis=1)
    real = np.arange(steps)[None, :] < (st.points - 1)[:, None]
    times = np.zeros((p_count, ks, ke))
    for f_many, b_many in ((False, False), (True, False), (False, True), (True, True)):
        p, j = np.nonzero(real & (f_var == f_many) & (b_var == b_many))
        nf, nb = (ks if f_many else 1), (ke if b_many else 1)
        part = np.zeros((p_count, nf * nb))
        size = max(1, CHUNK // (nf * nb))
        for lo in range(0, len(p), size):
            pp, jj = p[lo:lo + size], j[lo:lo + size]
            t = step_times(st.length[pp, jj][:, None, None], f0[pp, :nf, jj][:, :, None], fu[pp, :nf, jj][:, :, None],
                           b1[pp, :nb, jj][:, None, :], bu[pp, :nb, jj][:, None, :],
                           st.step_limit[pp, jj][:, None, None]).reshape(len(pp), -1)
            for c in range(nf * nb):
                part[:, c] += np.bincount(pp, weights=t[:, c], minlength=p_count)
        times += part.reshape(p_count, nf, nb)
    return times
