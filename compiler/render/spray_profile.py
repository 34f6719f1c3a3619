"""The spray cross-section on torch tensors, for the differentiable renderer.

The same ĝ and along-pass share as ``saypaint.physics.spray`` (which holds the closed form and
its table), written for tensors so that the fit's gradients flow through them.
"""
from __future__ import annotations

import math

from saypaint.physics.spray import _CUT, _TABLE, CUT_SIGMAS


def cross_section_torch(dist, width):
    """ĝ at distance ``dist`` from a centreline of ``width`` (any unit, the same for both), torch,
    differentiable in both: linear interpolation of the closed form tabulated at 1024 points per σ."""
    import torch
    table = torch.as_tensor(_TABLE, dtype=dist.dtype, device=dist.device)
    x = (dist / (width * 0.25)).abs().clamp(max=CUT_SIGMAS) * ((len(_TABLE) - 1) / CUT_SIGMAS)
    i = x.detach().floor().clamp(max=len(_TABLE) - 2).long()
    frac = x - i.to(x.dtype)
    return table[i] * (1 - frac) + table[i + 1] * frac


def along_share_torch(u_sigmas, z_sigmas):
    """Of the film a pass lays at distance u from its centreline, the share deposited by the spot
    while its centre was before arc z (both in σ), torch: the cut Gaussian's along-pass CDF,
    ∫_{−c}^{z} (e^{−(u²+s²)/2} − e^{−4.5}) ds over its whole chord (c = √(9 − u²)), in closed form."""
    import torch
    u2 = (u_sigmas * u_sigmas).clamp(max=CUT_SIGMAS ** 2)
    half = (CUT_SIGMAS ** 2 - u2).clamp(min=0.0).sqrt()
    z = torch.minimum(torch.maximum(z_sigmas, -half), half)
    lead = math.sqrt(2 * math.pi) * torch.exp(-0.5 * u2)
    low = torch.special.ndtr(-half)
    num = lead * (torch.special.ndtr(z) - low) - _CUT * (z + half)
    den = lead * (torch.special.ndtr(half) - low) - _CUT * 2 * half
    return torch.where(den > 1e-9, num / den.clamp(min=1e-9), torch.full_like(num, 0.5)).clamp(0.0, 1.0)
