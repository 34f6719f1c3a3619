"""Colour maths for the palette pass: CIELAB ΔE, can assignment, can selection, paint design.

Perceptual error is CIEDE2000 between sRGB colours (via scikit-image), and every stroke weighs in
by its visible area, so a can that only tiny or buried strokes want loses to one big areas need.
"""
from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass

import numpy as np
from skimage.color import deltaE_ciede2000, rgb2lab

MILP_SOLVERS = ("HIGHS", "SCIP", "GLPK_MI", "CBC", "GUROBI", "CPLEX", "XPRESS")
LP_SOLVERS = ("HIGHS", "CLARABEL", "ECOS", "SCS")


def lab(rgb: np.ndarray) -> np.ndarray:
    return rgb2lab(np.clip(np.asarray(rgb, dtype=np.float64), 0, 1).reshape(-1, 1, 3)).reshape(-1, 3)


def delta_e(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    """(N, K) CIEDE2000 differences between two sets of Lab colours."""
    a = np.broadcast_to(lab_a[:, None, :], (len(lab_a), len(lab_b), 3))
    b = np.broadcast_to(lab_b[None, :, :], (len(lab_a), len(lab_b), 3))
    return deltaE_ciede2000(a, b, channel_axis=-1)


def assign(cost: np.ndarray) -> np.ndarray:
    """Each stroke to its cheapest can (ties: the lower index)."""
    return np.argmin(cost, axis=1)


@dataclass
class Selection:
    chosen: np.ndarray     # catalogue indices of the chosen cans, sorted
    assignment: np.ndarray  # per stroke, an index into ``chosen``
    objective: float       # Σ weight · ΔE of the assignment
    bound: float           # a lower bound on the best possible objective
    method: str


def _objective(cost_w: np.ndarray, chosen: np.ndarray) -> float:
    return float(cost_w[:, chosen].min(axis=1).sum())


def _cvxpy():
    """cvxpy, imported when a selection or a design is solved: its half a second of importing would
    otherwise fall on every command, most of which never solve one."""
    import cvxpy
    return cvxpy


def _installed(names) -> list[str]:
    have = set(_cvxpy().installed_solvers())
    return [n for n in names if n in have]


def _model(cost_w: np.ndarray, k: int, integer: bool):
    cp = _cvxpy()
    n, m = cost_w.shape
    y = cp.Variable(m, boolean=integer)
    x = cp.Variable((n, m), nonneg=True)
    cons = [cp.sum(x, axis=1) == 1, cp.sum(y) <= k, x <= np.ones((n, 1)) @ cp.reshape(y, (1, m), order="C")]
    if not integer:
        cons += [y >= 0, y <= 1]
    return cp.Problem(cp.Minimize(cp.sum(cp.multiply(cost_w, x))), cons), y


def local_improve(cost_w: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """Swap one chosen can for an unchosen one while that lowers the objective (vectorised)."""
    chosen = np.array(sorted(chosen))
    m = cost_w.shape[1]
    best = _objective(cost_w, chosen)
    while True:
        improved = False
        others = np.setdiff1d(np.arange(m), chosen)
        for pos in range(len(chosen)):
            keep = np.delete(chosen, pos)
            base = cost_w[:, keep].min(axis=1) if len(keep) else np.full(len(cost_w), np.inf)
            totals = np.minimum(base[:, None], cost_w[:, others]).sum(axis=0)
            j = int(np.argmin(totals))
            if totals[j] < best - 1e-9:
                chosen = np.array(sorted(np.append(keep, others[j])))
                best = float(totals[j])
                improved = True
                break
        if not improved:
            return chosen


def lagrangian_bound(cost_w: np.ndarray, k: int, upper: float, iterations: int = 300) -> float:
    """A lower bound on the facility-location optimum, valid for the full problem: relax each
    stroke's "assigned exactly once" constraint with a multiplier λ_i; for any λ,
    L(λ) = Σ λ_i + Σ_{k most negative} ρ_j, ρ_j = Σ_i min(0, c_ij − λ_i). Subgradient ascent
    with Polyak steps towards ``upper`` (a known objective)."""
    lam = cost_w.min(axis=1).copy()
    best, theta, stall = float(lam.sum()), 1.0, 0
    for _ in range(iterations):
        reduced = np.minimum(0.0, cost_w - lam[:, None])
        rho = reduced.sum(axis=0)
        open_ = np.argsort(rho, kind="stable")[:k]
        open_ = open_[rho[open_] < 0]
        value = float(lam.sum() + rho[open_].sum())
        if value > best + 1e-12:
            best, stall = value, 0
        else:
            stall += 1
            if stall >= 15:
                theta, stall = theta / 2, 0
        g = 1.0 - (cost_w[:, open_] < lam[:, None]).sum(axis=1)
        norm = float(g @ g)
        if norm == 0 or theta < 1e-6 or upper - best <= 1e-9 * max(1.0, upper):
            break
        lam = lam + theta * (upper - value) / norm * g
    return min(best, upper)


def cluster(points: np.ndarray, weights: np.ndarray, k: int, rng: np.random.Generator, iterations: int = 15):
    """Weighted k-means (k-means++ start) labels; used to shrink a large selection problem."""
    n = len(points)
    w = weights / weights.sum()
    centres = [points[rng.choice(n, p=w)]]
    for _ in range(1, k):
        d = ((points[:, None, :] - np.array(centres)[None]) ** 2).sum(-1).min(1) * w
        centres.append(points[rng.choice(n, p=d / d.sum())] if d.sum() > 0 else points[rng.integers(n)])
    centres = np.array(centres)
    for _ in range(iterations):
        labels = ((points[:, None, :] - centres[None]) ** 2).sum(-1).argmin(1)
        for j in range(k):
            m = labels == j
            if m.any():
                centres[j] = np.average(points[m], axis=0, weights=weights[m])
    return ((points[:, None, :] - centres[None]) ** 2).sum(-1).argmin(1)


@contextlib.contextmanager
def native_stdout_silenced():
    """HiGHS prints a banner from C++ when it is constructed, before any option applies; keep it
    off our stdout (which carries JSON for ``--json`` commands) by pointing fd 1 at /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _solve_selection(cost_w: np.ndarray, k: int, solver: str) -> tuple[np.ndarray, str]:
    """Chosen columns for one (possibly aggregated) problem: MILP, or LP relaxation + rounding."""
    scale = max(float(cost_w.max()), 1e-12)
    milp = _installed(MILP_SOLVERS)
    if solver in ("auto", "milp") and milp:
        prob, y = _model(cost_w / scale, k, integer=True)
        with native_stdout_silenced():
            prob.solve(solver=milp[0], verbose=False)
        return np.flatnonzero(np.asarray(y.value) > 0.5), f"MILP ({milp[0]})"
    if solver == "milp":
        raise RuntimeError("no mixed-integer solver is installed")
    lp = _installed(LP_SOLVERS)
    prob, y = _model(cost_w / scale, k, integer=False)
    with native_stdout_silenced():
        prob.solve(solver=lp[0] if lp else None, verbose=False)
    return np.argsort(-np.asarray(y.value), kind="stable")[:k], "LP relaxation + rounding"


def select(cost_w: np.ndarray, k: int, solver: str = "auto", points: np.ndarray | None = None,
           rng: np.random.Generator | None = None, max_exact: int = 256) -> Selection:
    """Choose at most ``k`` cans (columns) minimising Σ_i min_{j chosen} cost_w[i, j]: facility
    location. Up to ``max_exact`` strokes the MILP (or, with ``solver='lp'`` or no mixed-integer
    solver, the LP relaxation + rounding) is solved on the strokes themselves; beyond that on
    weighted Lab clusters of strokes (``points``), exact for "a cluster shares one can". Either way
    local improvement by swaps follows on the full problem, and a Lagrangian bound valid for the full
    problem is reported."""
    n, m = cost_w.shape
    k = min(k, m)
    reduced, note = cost_w, ""
    if n > max_exact:
        labels = cluster(points if points is not None else cost_w, cost_w.mean(axis=1) + 1e-9,
                         max_exact, rng or np.random.default_rng(0))
        reduced = np.zeros((int(labels.max()) + 1, m))
        np.add.at(reduced, labels, cost_w)
        note = f" on {len(reduced)} colour clusters"
    chosen, method = _solve_selection(reduced, k, solver)
    if len(chosen) == 0:
        chosen = np.array([int(np.argmin(cost_w.sum(axis=0)))])
    chosen = np.array(sorted(local_improve(cost_w, chosen)))
    objective = _objective(cost_w, chosen)
    bound = lagrangian_bound(cost_w, k, objective)
    return Selection(chosen, assign(cost_w[:, chosen]), objective, bound,
                     method + note + " + local improvement")


def _lab_jacobian(rgb: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """(K, 3, 3) d Lab / d sRGB by central differences."""
    jac = np.empty((len(rgb), 3, 3))
    for c in range(3):
        d = np.zeros(3)
        d[c] = h
        jac[:, :, c] = (lab(np.clip(rgb + d, 0, 1)) - lab(np.clip(rgb - d, 0, 1))) / (
            np.clip(rgb + d, 0, 1)[:, c] - np.clip(rgb - d, 0, 1)[:, c])[:, None]
    return jac


def qp_centres(rgb0: np.ndarray, target_lab: np.ndarray, weights: np.ndarray, assignment: np.ndarray) -> np.ndarray:
    """One Gauss–Newton step of the centre update, as a QP with gamut box constraints: each centre c
    minimises Σ w_i ‖Lab(c₀) + J(c₀)(c − c₀) − Lab_i‖² over its strokes, 0 ≤ c ≤ 1 (OSQP)."""
    cp = _cvxpy()
    k = len(rgb0)
    jac = _lab_jacobian(rgb0)
    lab0 = lab(rgb0)
    c = cp.Variable((k, 3))
    terms = []
    for j in range(k):
        members = assignment == j
        if not members.any():
            continue
        w = weights[members]
        resid = (lab0[j] - jac[j] @ rgb0[j])[None, :] - target_lab[members]  # (m, 3)
        # Σ w ‖J c + r_i‖² = W‖J c‖² + 2 (Σ w r_i)·J c + const
        wsum = float(w.sum())
        lin = (w[:, None] * resid).sum(0)
        terms.append(wsum * cp.sum_squares(jac[j] @ c[j]) + 2 * lin @ (jac[j] @ c[j]))
    if not terms:
        return rgb0
    prob = cp.Problem(cp.Minimize(sum(terms) / max(float(weights.sum()), 1e-12)), [c >= 0, c <= 1])
    prob.solve(solver="OSQP", eps_abs=1e-7, eps_rel=1e-7, max_iter=20000)
    out = np.asarray(c.value) if c.value is not None else rgb0
    unused = np.setdiff1d(np.arange(k), np.unique(assignment))
    out[unused] = rgb0[unused]
    return np.clip(out, 0, 1)


def design(rgb: np.ndarray, weights: np.ndarray, k: int, rng: np.random.Generator, iterations: int = 20):
    """K free colours: weighted k-means++ start in Lab, then alternate ΔE assignment and the QP update."""
    target_lab = lab(rgb)
    n = len(rgb)
    k = min(k, n)
    w = weights / max(weights.sum(), 1e-12)
    first = rng.choice(n, p=w) if w.sum() > 0 else 0
    centres = [rgb[first]]
    for _ in range(1, k):
        d = delta_e(target_lab, lab(np.array(centres))).min(axis=1) ** 2 * w
        centres.append(rgb[rng.choice(n, p=d / d.sum())] if d.sum() > 0 else rgb[rng.integers(n)])
    centres = np.array(centres)
    history = []
    for _ in range(iterations):
        cost = delta_e(target_lab, lab(centres))
        assignment = assign(cost)
        history.append(float((cost[np.arange(n), assignment] * weights).sum()))
        new = qp_centres(centres, target_lab, weights, assignment)
        if np.allclose(new, centres, atol=1e-6):
            break
        centres = new
    cost = delta_e(target_lab, lab(centres))
    assignment = assign(cost)
    history.append(float((cost[np.arange(n), assignment] * weights).sum()))
    return centres, assignment, history
