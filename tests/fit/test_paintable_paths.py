"""The fit keeps its strokes' paths ones the nozzle can follow at their paint speed."""
import math

import torch
from conftest import default_motion

from saypaint.compiler.fit import bounds
from saypaint.compiler.fit.raster import smooth_joins_
from saypaint.physics import spray


def _join_turn_deg(points: torch.Tensor) -> torch.Tensor:
    a = points[:, 3] - points[:, 2]
    b = points[:, 4] - points[:, 3]
    cos = (a * b).sum(-1) / (a.norm(dim=-1) * b.norm(dim=-1))
    return torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))


def test_smoothing_makes_each_join_tangent_continuous_and_keeps_anchors_and_handle_lengths():
    gen = torch.Generator().manual_seed(3)
    points = torch.rand(20, 7, 2, generator=gen, dtype=torch.float64) * 100
    before = points.clone()
    assert _join_turn_deg(points).max() > 90                        # random chains kink
    smooth_joins_(points, torch.full((20,), 2))
    assert _join_turn_deg(points).max() < 1e-4
    assert torch.equal(points[:, [0, 1, 3, 5, 6]], before[:, [0, 1, 3, 5, 6]])
    for i in (2, 4):
        assert torch.allclose((points[:, i] - points[:, 3]).norm(dim=-1), (before[:, i] - before[:, 3]).norm(dim=-1))


def test_smoothing_leaves_unused_segment_slots_alone():
    points = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [3.0, 5.0], [9.0, 9.0], [7.0, 1.0]]])
    before = points.clone()
    smooth_joins_(points, torch.tensor([1]))                        # one segment used: no join
    assert torch.equal(points, before)


def _arc(radius_px: float, turn_rad: float) -> torch.Tensor:
    """One cubic approximating a circular arc of ``radius_px`` turning ``turn_rad``."""
    k = 4 / 3 * math.tan(turn_rad / 4)
    p0 = torch.tensor([radius_px, 0.0])
    p3 = torch.tensor([radius_px * math.cos(turn_rad), radius_px * math.sin(turn_rad)])
    p1 = p0 + k * radius_px * torch.tensor([0.0, 1.0])
    p2 = p3 + k * radius_px * torch.tensor([math.sin(turn_rad), -math.cos(turn_rad)])
    return torch.stack([p0, p1, p2, p3])[None].double()


def test_curl_penalty_is_zero_on_curves_the_axes_follow_and_grows_on_tighter_ones():
    motion = default_motion()
    ppm = 1000.0                                                    # 1 px = 1 mm
    fb = bounds.fit_bounds(motion, ppm)
    width = torch.tensor([20.0], dtype=torch.float64)
    opacity = torch.tensor([0.9], dtype=torch.float64)
    speed = float(spray.paint_speed(motion, 0.9, 0.02))
    r_min_px = speed ** 2 / (spray.CURVE_SHARE * motion.max_acceleration[0]) * ppm
    one = torch.tensor([1])
    gentle = bounds.curl_excess_torch(_arc(2 * r_min_px, 1.0), one, opacity, width, fb)
    tight = bounds.curl_excess_torch(_arc(0.25 * r_min_px, 1.0), one, opacity, width, fb)
    assert float(gentle) == 0.0
    assert float(tight) > 2.0                                        # κ·R_min − 1 ≈ 3 along it
    curl = _arc(0.25 * r_min_px, 1.0).requires_grad_(True)
    bounds.curl_excess_torch(curl, one, opacity, width, fb).sum().backward()
    with torch.no_grad():                                           # a small step down its gradient opens the curve
        opened = curl - 0.05 * curl.grad / curl.grad.norm()
    assert float(bounds.curl_excess_torch(opened, one, opacity, width, fb)) < float(tight)
