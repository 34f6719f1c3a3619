"""The cap's cone, its hiding power and the cans' colours fitted to a rectified photo of the sheet.

The painting is linear in the cans' colours once the cone and the hiding power are set
(``DepositModel.weights``), so the colours are solved by least squares inside every evaluation
and only three numbers are searched (variable projection): the cone's tan(θ/2) and the product
s = k·Q of the paint's hiding power and the cap's flow, both as multiples of the job's, and the
photo's blur, which widens every spot by the same σ while the cone widens each in proportion to
its standoff (the sheet's three standoffs tell the two apart). A coarse grid over the ranges a
mis-set cap and paint can have picks the start; L-BFGS through the differentiable deposit model
finishes, first on a coarse raster and then on the fine one, where a narrow pass is several
pixels wide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from saypaint.compiler.calibrate.deposit_model import MOST_BLUR_M, WIDEST, DepositModel

CONE_GRID = np.linspace(math.log(0.62), math.log(1.45), 7)
POWER_GRID = np.linspace(math.log(0.25), math.log(2.6), 9)
START_BLUR_M = 0.0003
RIDGE = 1e-9
LOSS_SCALE = 1e4
"""The mean square is small; L-BFGS's tolerances are absolute."""


@dataclass(frozen=True)
class SheetFit:
    cone_scale: float
    """tan(θ/2) as a multiple of the job's."""
    power_scale: float
    """k·Q as a multiple of the job's."""
    blur_m: float
    colours: np.ndarray
    """(cans, 3) each can's colour as painted (rows of cans not on the sheet: NaN)."""
    mse: float
    painting: np.ndarray
    """(H, W, 3) the fitted sim of the sheet, unblurred."""


def _colours(model: DepositModel, bare, w, photo, mask):
    """The colours (cans, 3) that best explain ``photo`` (P, 3) on ``mask`` given the weights,
    and the residual's mean square."""
    bg = torch.as_tensor(model.background, dtype=bare.dtype)
    a = w[:, mask].T
    rhs = photo[mask] - bare[mask, None] * bg[None]
    gram = a.T @ a + RIDGE * torch.eye(a.shape[1], dtype=a.dtype)
    colours = torch.linalg.solve(gram, a.T @ rhs)
    resid = a @ colours - rhs
    return colours, (resid * resid).mean()


def _unpack(x: torch.Tensor, power0: float):
    cone = torch.exp(x[0].clamp(max=math.log(WIDEST)))
    return cone, torch.exp(x[1] + math.log(power0)), torch.exp(x[2].clamp(max=math.log(MOST_BLUR_M)))


def _loss(model, photo, mask, x, power0):
    return _colours(model, *model.weights(*_unpack(x, power0)), photo, mask)


def _refine(model, photo, mask, x0, power0: float, iterations: int) -> torch.Tensor:
    """L-BFGS from ``x0`` on one raster."""
    x = x0.clone().requires_grad_()
    opt = torch.optim.LBFGS([x], lr=1.0, max_iter=iterations, line_search_fn="strong_wolfe",
                            tolerance_grad=1e-10, tolerance_change=1e-12)

    def closure():
        opt.zero_grad()
        loss = _loss(model, photo, mask, x, power0)[1] * LOSS_SCALE
        loss.backward()
        return loss
    opt.step(closure)
    return x.detach()


def fit_sheet(levels: list[tuple[DepositModel, np.ndarray, np.ndarray]], power0: float,
              iterations: int = 30) -> SheetFit:
    """Fit on each (model, photo (H, W, 3), mask (H, W)) in turn, coarse to fine; ``power0`` is
    the job's k·Q, the unit of the second parameter."""
    x = torch.tensor([0.0, 0.0, math.log(START_BLUR_M)], dtype=torch.float64)
    for level, (model, photo, mask) in enumerate(levels):
        p = torch.as_tensor(photo.reshape(-1, 3), dtype=torch.float64)
        m = torch.as_tensor(mask.ravel())
        if level == 0:
            with torch.no_grad():
                _, c, s = min((float(_loss(model, p, m, torch.tensor([c, s, x[2]], dtype=torch.float64), power0)[1]),
                               c, s) for c in CONE_GRID for s in POWER_GRID)
            x = torch.tensor([c, s, float(x[2])], dtype=torch.float64)
        x = _refine(model, p, m, x, power0, iterations)
    model, photo, mask = levels[-1]
    with torch.no_grad():
        cone, power, blur = _unpack(x, power0)
        colours, mse = _colours(model, *model.weights(cone, power, blur),
                                torch.as_tensor(photo.reshape(-1, 3), dtype=torch.float64),
                                torch.as_tensor(mask.ravel()))
        colours = colours.clamp(0.0, 1.0)
        painting = model.painting(cone, power, colours)
    out = np.full((len(colours), 3), np.nan)
    on_sheet = np.unique(model.can_of_key.numpy())
    out[on_sheet] = colours.numpy()[on_sheet]
    return SheetFit(float(cone), float(power) / power0, float(blur), out, float(mse),
                    painting.reshape(model.height, model.width, 3).numpy())
