"""The nozzle path cut into G-code lines: as few straight moves as keep within a tolerance of the
trajectory, so a hobby controller's planner keeps up, and each move timed as the trajectory times it.

A line runs from one kept control sample to another; every sample it skips lies within
``tolerance`` of it. Lines never cross a *break*: a sample where the valve or the can changes, or
where the nozzle starts or stops standing still (standing still is a dwell, never a slow move).
"""
from __future__ import annotations

import numpy as np


def still_steps(pos: np.ndarray) -> np.ndarray:
    """Per step between samples: does the nozzle stand still?"""
    return np.linalg.norm(np.diff(pos, axis=0), axis=1) < 1e-7


def _within(pos: np.ndarray, a: int, b: int, tol: float) -> bool:
    """Do all samples a..b lie within ``tol`` of the segment from a to b?"""
    p, q = pos[a], pos[b]
    d = q - p
    pts = pos[a + 1:b]
    if len(pts) == 0:
        return True
    dd = float(d @ d)
    s = np.clip((pts - p) @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(pts))
    off = pts - (p + s[:, None] * d)
    return float(np.max(np.einsum("ij,ij->i", off, off))) <= tol * tol


def simplify(pos: np.ndarray, breaks: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the samples kept: the first and last, every break, and between breaks the
    farthest sample each line can reach with everything it skips within ``tol`` (found by doubling
    the reach, then bisecting)."""
    n = len(pos)
    stops = np.unique(np.r_[0, np.asarray(breaks, dtype=np.int64), n - 1].clip(0, n - 1))
    keep = [0]
    for lo, hi in zip(stops[:-1].tolist(), stops[1:].tolist()):
        a = lo
        while a < hi:
            good, step = a + 1, 1
            while good < hi:
                probe = min(a + 2 * step, hi)
                if not _within(pos, a, probe, tol):
                    break
                good, step = probe, 2 * step
            bad = min(a + 2 * step, hi) if good < hi else good
            while bad - good > 1:                    # the largest reach that still holds, by bisection
                mid = (good + bad) // 2
                if _within(pos, a, mid, tol):
                    good = mid
                else:
                    bad = mid
            keep.append(good)
            a = good
    return np.unique(np.asarray(keep, dtype=np.int64))


def deviation(pos: np.ndarray, keep: np.ndarray) -> float:
    """The farthest any sample lies from the line that replaces it (m)."""
    worst = 0.0
    for a, b in zip(keep[:-1].tolist(), keep[1:].tolist()):
        if b - a < 2:
            continue
        p, d = pos[a], pos[b] - pos[a]
        dd = float(d @ d)
        s = np.clip((pos[a + 1:b] - p) @ d / dd, 0, 1) if dd > 0 else np.zeros(b - a - 1)
        worst = max(worst, float(np.max(np.linalg.norm(pos[a + 1:b] - (p + s[:, None] * d), axis=1))))
    return worst


def peak_line_rate(start_times: np.ndarray, window_s: float = 1.0) -> float:
    """Most lines that start within any ``window_s`` of the robot's clock, per second."""
    t = np.sort(np.asarray(start_times, dtype=float))
    if len(t) == 0:
        return 0.0
    ends = np.searchsorted(t, t + window_s - 1e-12, side="left")
    return float(np.max(ends - np.arange(len(t)))) / window_s
