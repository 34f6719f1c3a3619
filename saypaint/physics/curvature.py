"""How tightly a stroke curves: the radius that bounds the speed its axes can hold round it (v²/R).

The order pass's travel model, the time pass's paint speed, the duration's lower bound and the
fit's penalty on curls all read a Bézier chain's curvature from here.
"""
from __future__ import annotations

import math

import numpy as np


def tightest_radius(stroke) -> float:
    """The stroke's smallest radius of curvature (m), no smaller than half its narrowest width (the
    spot blurs tighter curls); polylines' straight pieces have none (their corners are the time
    pass's cusps)."""
    if stroke.kind != "bezier":
        return math.inf
    radius = float(bezier_radius(np.asarray(stroke.points)[None], np.array([(len(stroke.points) - 1) // 3]))[0])
    return max(radius, 0.5 * float(np.min(stroke.widths)))


_T = np.linspace(0.0, 1.0, 9)
_D1 = np.stack([-3 * (1 - _T) ** 2, 3 * (1 - _T) ** 2 - 6 * _T * (1 - _T), 6 * _T * (1 - _T) - 3 * _T ** 2,
                3 * _T ** 2], axis=1)
_D2 = np.stack([6 * (1 - _T), -12 + 18 * _T, 6 - 18 * _T, 6 * _T], axis=1)


def chain_derivatives(points, xp=np):
    """First and second derivatives (N, K, 9, 2) of a padded Bézier chain (N, 3K+1, 2) at 9
    parameters a segment, and the segment index (K,); ``xp``: numpy, or torch (on the points' device)."""
    k = (points.shape[1] - 1) // 3
    idx = np.arange(k)[:, None] * 3 + np.arange(4)[None]                          # (K, 4) control indices
    if xp is np:
        ctrl, d1, d2, seg = points[:, idx], _D1, _D2, np.arange(k)
    else:
        dev = points.device
        ctrl = points[:, xp.as_tensor(idx, device=dev)]
        d1, d2 = (xp.as_tensor(m, dtype=points.dtype, device=dev) for m in (_D1, _D2))
        seg = xp.arange(k, device=dev)
    return xp.einsum("tj,nkjd->nktd", d1, ctrl), xp.einsum("tj,nkjd->nktd", d2, ctrl), seg


def bezier_radius(points, n_segments, xp=np):
    """Per stroke, the smallest radius of curvature of its Bézier chain (the points' unit), from 9
    parameters a segment; ``points`` (N, 3K+1, 2) padded past each stroke's ``n_segments``;
    ``xp``: numpy, or torch for tensors (on their device)."""
    v, a, seg = chain_derivatives(points, xp)
    cross = abs(v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0])
    speed = ((v ** 2).sum(-1)) ** 0.5
    curvature = cross / xp.maximum(speed, speed * 0 + 1e-9) ** 3
    # Where the curve's own parameter speed nearly stops (a cusp: the nozzle stops at such a corner
    # anyway) the curvature is no speed limit; elsewhere it is, and the spot blurs curls far
    # smaller than itself, which the time pass does not follow either.
    moving = speed > 0.1 * speed.mean(-1, keepdims=True) if xp is np else speed > 0.1 * speed.mean(-1, keepdim=True)
    used = seg[None, :, None] < n_segments[:, None, None]
    most = (curvature * (moving & used)).reshape(curvature.shape[0], -1).max(-1)
    most = most if xp is np else most.values
    return 1.0 / xp.maximum(most, most * 0 + 1e-12)
