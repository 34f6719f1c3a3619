
import pytest
import torch

from saypaint.compiler.render.strokes import coverage, render

BG = (1.0, 1.0, 1.0)


def _line(y=16.0, x0=4.0, x1=28.0, width=6.0, dtype=torch.float64):
    xs = torch.linspace(x0, x1, 4, dtype=dtype)
    pts = torch.stack([xs, torch.full_like(xs, y)], -1)[None]
    return pts, torch.full((1, 4), width, dtype=dtype)


def _one(pts, w, color=(0.0, 0.0, 0.0), opacity=1.0, h=32, wdt=32, profile="brush"):
    dtype = pts.dtype
    return render(pts, w, torch.tensor([color], dtype=dtype), torch.tensor([opacity], dtype=dtype),
                  torch.tensor([(pts.shape[1] - 1) // 3]), h, wdt, BG, profile=profile)


@pytest.mark.parametrize("profile", ["brush", "spray"])
def test_straight_stroke_cross_section_matches_the_profile(profile):
    pts, w = _line(y=16.0, width=6.0)
    img = _one(pts, w, profile=profile)
    column = img[:, 16, 0]  # far from the ends, so only the perpendicular distance matters
    d = torch.abs(torch.arange(32, dtype=torch.float64) + 0.5 - 16.0)
    cov = coverage(profile, d, torch.full_like(d, 6.0))
    if profile == "brush":
        assert torch.allclose(column, 1.0 - cov, atol=1e-5)
        assert column[13:19].max() < 1e-5 and column[:12].min() == 1.0  # 6 px solid, then background
    else:
        # The swept spot's film, hiding by 1 − exp(−k·h): at opacity → 1 the centre is covered, and
        # at 0.5 px from the centre (σ = 1.5 px) the film is the closed form's ĝ(1/3).
        from saypaint.physics import spray
        assert cov[16].item() == pytest.approx(float(spray.cross_section(0.5 / 1.5)), abs=1e-5)
        assert column[16 + 5].item() == 1.0  # beyond 0.75·w no paint at all
        half = _one(pts, w, profile=profile, opacity=0.5)[:, 16, 0]
        want = (1 - 0.5) ** cov                                   # transmittance (1 − a)^ĝ on white
        assert torch.allclose(half, want, atol=1e-5)


def test_untouched_pixels_equal_the_background_exactly():
    pts, w = _line(y=5.0, x0=3, x1=10, width=2.0, dtype=torch.float32)
    bg = (0.3, 0.6, 0.9)
    img = render(pts, w, torch.tensor([[1.0, 0.0, 0.0]]), torch.tensor([0.7]), torch.tensor([1]), 40, 40, bg)
    far = img[20:, 20:]
    assert torch.equal(far, torch.tensor(bg, dtype=torch.float32).expand_as(far))
    assert img[5, 6, 1] < 0.6  # painted near the stroke


def test_later_strokes_paint_over_earlier_ones():
    p1, w1 = _line(y=16.0, width=8.0)
    pts = torch.cat([p1, p1])
    w = torch.cat([w1, w1])
    colors = torch.tensor([[1.0, 0, 0], [0, 0, 1.0]], dtype=torch.float64)
    op = torch.tensor([1.0, 0.5], dtype=torch.float64)
    img = render(pts, w, colors, op, torch.tensor([1, 1]), 32, 32, BG)
    # blue at 50 % over opaque red: 0.5·blue + 0.5·red
    assert torch.allclose(img[16, 16], torch.tensor([0.5, 0.0, 0.5], dtype=torch.float64), atol=1e-5)
    img2 = render(pts.flip(0), w, colors.flip(0), op.flip(0), torch.tensor([1, 1]), 32, 32, BG)
    # red (opaque) on top hides the blue entirely
    assert torch.allclose(img2[16, 16], torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-5)


@pytest.mark.parametrize("profile", ["brush", "spray"])
def test_gradcheck_on_a_tiny_scene(profile):
    torch.manual_seed(0)
    pts = torch.tensor([[[3.0, 4.0], [6.2, 9.1], [9.3, 3.7], [12.4, 8.2]],
                        [[10.0, 2.0], [6.0, 6.0], [4.1, 9.0], [2.3, 12.7]]], dtype=torch.float64, requires_grad=True)
    w = torch.tensor([[3.0, 3.5, 4.0, 3.2], [2.5, 3.0, 2.0, 3.5]], dtype=torch.float64, requires_grad=True)
    col = torch.tensor([[0.9, 0.1, 0.2], [0.1, 0.5, 0.8]], dtype=torch.float64, requires_grad=True)
    op = torch.tensor([0.8, 0.6], dtype=torch.float64, requires_grad=True)
    nseg = torch.tensor([1, 1])
    weights = torch.rand(16, 16, 3, dtype=torch.float64)

    def f(p, ww, c, o):
        return (render(p, ww, c, o, nseg, 16, 16, (1.0, 0.9, 0.8), profile=profile, samples=8) * weights).sum()

    assert torch.autograd.gradcheck(f, (pts, w, col, op), eps=1e-6, atol=1e-4, rtol=1e-3)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
def test_cpu_and_cuda_agree():
    g = torch.Generator().manual_seed(1)
    n = 64
    pts = torch.rand(n, 7, 2, generator=g) * 64
    w = 1 + torch.rand(n, 7, generator=g) * 4
    col = torch.rand(n, 3, generator=g)
    op = torch.rand(n, generator=g)
    nseg = torch.randint(1, 3, (n,), generator=g)
    cpu = render(pts, w, col, op, nseg, 64, 64, BG)
    gpu = render(pts.cuda(), w.cuda(), col.cuda(), op.cuda(), nseg.cuda(), 64, 64, BG).cpu()
    assert torch.allclose(cpu, gpu, atol=1e-4)


def test_strokes_off_the_image_and_empty_batches():
    pts, w = _line(y=-50.0)
    img = _one(pts, w)
    assert torch.equal(img, torch.ones(32, 32, 3, dtype=torch.float64))
    empty = render(torch.zeros(0, 4, 2), torch.zeros(0, 4), torch.zeros(0, 3), torch.zeros(0),
                   torch.zeros(0, dtype=torch.long), 8, 8, BG)
    assert torch.equal(empty, torch.ones(8, 8, 3))


@pytest.mark.parametrize("profile", ["brush", "spray"])
def test_without_gradients_the_alpha_is_the_differentiable_one_exactly(profile):
    # No gradient wanted (footprints, previews): each pixel's alpha is the max over the stroke's
    # pieces itself, not re-evaluated on the winning piece — the same numbers, bit for bit.
    from saypaint.compiler.render.strokes import alpha_rows
    g = torch.Generator().manual_seed(3)
    n, k = 40, 2
    pts = torch.rand(n, 3 * k + 1, 2, generator=g, dtype=torch.float64) * 60 - 6   # some off the image
    widths = 1 + torch.rand(n, 3 * k + 1, generator=g, dtype=torch.float64) * 9
    opacity = 0.3 + 0.7 * torch.rand(n, generator=g, dtype=torch.float64)
    segments = torch.randint(1, k + 1, (n,), generator=g)
    with torch.enable_grad():
        slow = alpha_rows(pts.requires_grad_(), widths, opacity, segments, 48, 50, profile=profile)
    with torch.no_grad():
        fast = alpha_rows(pts.detach(), widths, opacity, segments, 48, 50, profile=profile)
    assert slow.alpha.requires_grad and not fast.alpha.requires_grad
    assert torch.equal(slow.tile, fast.tile) and torch.equal(slow.stroke, fast.stroke)
    assert torch.equal(slow.alpha.detach(), fast.alpha) and fast.alpha.max() > 0.3


def test_a_stroke_after_a_wall_of_others_renders_as_alone_in_float32():
    """Arc lengths run over every piece of every stroke: a stroke after 2 000 long ones off the
    picture (over 10⁶ px of pieces before it) renders as it does alone."""
    pts, w = _line(y=16.0, x0=4.1, x1=27.7, width=6.0, dtype=torch.float32)     # lengths no float rounds exactly
    far = torch.stack([torch.linspace(1000.3, 1613.7, 4), torch.linspace(5000.0, 5100.7, 4)], -1)
    many = torch.cat([far[None].expand(2000, 4, 2), pts])
    widths = torch.full((2001, 4), 6.0)
    colors, opacity = torch.zeros(2001, 3), torch.full((2001,), 0.9)
    alone = render(pts, w, colors[:1], opacity[:1], torch.tensor([1]), 32, 32, BG, profile="spray")
    after = render(many, widths, colors, opacity, torch.ones(2001, dtype=torch.long), 32, 32, BG, profile="spray")
    assert torch.allclose(alone, after, atol=1e-6)             # a float32 running sum: 3.6e-3 off


@pytest.mark.parametrize("profile", ["brush", "spray"])
def test_render_strokes_in_chunks_paints_as_at_once(profile):
    import numpy as np

    from saypaint.compiler.render.strokes import render_strokes
    from saypaint.job.ir import Canvas, Stroke
    rng = np.random.default_rng(4)
    canvas = Canvas(width_m=0.5, height_m=0.4, raster_width=100, raster_height=80)
    strokes = [Stroke(points=rng.uniform([0, 0], [0.5, 0.4], (4, 2)), widths=np.full(4, rng.uniform(0.01, 0.03)),
                      color=tuple(rng.uniform(0, 1, 3)), kind="bezier", opacity=float(rng.uniform(0.3, 0.95)))
               for _ in range(90)]
    order = rng.permutation(90)
    whole = render_strokes(strokes, canvas, order=order, profile=profile)
    chunked = render_strokes(strokes, canvas, order=order, profile=profile, chunk=16)
    assert np.abs(whole - chunked).max() < 1e-5
    assert np.abs(whole - 1.0).max() > 0.3                    # the strokes paint something
