"""The report's own Stage II-A cases (its Figs. 6, 7 and 9), rendered by saypaint itself."""
import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

import saypaint
from saypaint.compiler.fit.gaussian import (
    GaussianSettings,
    initial_points,
    points_per_region,
    region_stats,
    render_regions,
    segment,
)
from saypaint.compiler.fit.regions import fit_gaussian_regions, painted_diameter
from saypaint.compiler.render.strokes import render_strokes


def _save(tmp_path, img, name):
    p = tmp_path / name
    Image.fromarray(img).save(p)
    return p


def heart_mask(size=128):
    t = np.linspace(0, 2 * np.pi, 400)
    x = 16 * np.sin(t) ** 3
    y = 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)
    pts = [(size / 2 + 3.4 * a, size / 2 - 3.4 * b - 4) for a, b in zip(x, y)]
    img = Image.new("L", (size, size), 0)
    ImageDraw.Draw(img).polygon(pts, fill=255)
    return np.asarray(img) > 127


def _painted(job, tol=0.25):
    img = render_strokes(job.strokes, job.canvas, profile="spray")
    return np.max(np.abs(img - np.array(job.canvas.background)), axis=-1) > tol, img


def test_binary_heart_is_painted_where_the_heart_is(tmp_path):
    mask = heart_mask()
    img = np.where(mask[..., None], 0, 255).astype(np.uint8).repeat(3, axis=2)
    job = saypaint.run_pass("motion", saypaint.load_input(_save(tmp_path, img, "heart.png"), raster=128))
    out = saypaint.run_pass("vectorize", job, method="gaussian")
    painted, _ = _painted(out)
    iou = (painted & mask).sum() / (painted | mask).sum()
    assert iou >= 0.8, iou
    msg = out.provenance.passes[-1].messages[0][1]
    assert "SLIC regions" in msg and "masked MSE" in msg


def test_coloured_letters_are_each_painted_in_their_colour(tmp_path):
    img = Image.new("RGB", (128, 128), "white")
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=90)
    g_col, t_col = (200, 30, 40), (30, 60, 200)
    draw.text((4, 10), "G", fill=g_col, font=font)
    draw.text((68, 10), "T", fill=t_col, font=font)
    arr = np.asarray(img)
    g_mask = np.all(arr == g_col, axis=-1)
    t_mask = np.all(arr == t_col, axis=-1)
    assert g_mask.sum() > 500 and t_mask.sum() > 500
    job = saypaint.run_pass("motion", saypaint.load_input(_save(tmp_path, arr, "gt.png"), raster=128))
    out = saypaint.run_pass("vectorize", job, method="gaussian", regions=60)
    painted, render = _painted(out)
    for mask, colour, other in ((g_mask, g_col, t_col), (t_mask, t_col, g_col)):
        hit = painted & mask
        assert hit.sum() / mask.sum() > 0.6  # most of the letter is painted…
        # …in its own colour: region means mix in some white at the letters' edges, so compare
        # chromaticity (the colour minus its grey level) with the letter's and the other letter's.
        px = render[hit] * 255
        chroma = px - px.mean(1, keepdims=True)
        own = np.array(colour) - np.mean(colour)
        alien = np.array(other) - np.mean(other)
        assert np.mean(chroma @ own > chroma @ alien) > 0.95
    blank = np.mean((1.0 - arr / 255.0) ** 2)
    assert np.mean((render - arr / 255.0) ** 2) < 0.8 * blank  # thin letters, blob-shaped regions


def test_more_points_cover_more_of_the_target(examples):
    image = np.asarray(Image.open(examples / "astronaut.png").resize((128, 128), Image.Resampling.LANCZOS)) / 255.0
    covered = {}
    for n in (8, 20):
        r = fit_gaussian_regions(image, GaussianSettings(regions=50, points=n), (1.0, 1.0, 1.0))
        out = render_regions(r.means, r.sigma, r.valid, r.regions, 128)
        covered[n] = float(((out > 0.5) & (r.regions.masks > 0)).sum() / r.regions.masks.sum())
        assert 40 <= r.regions.colors.shape[0] <= 60  # K ≈ 50
    assert covered[20] > covered[8] + 0.02, covered


def test_initialisation_follows_equation_5():
    image = np.zeros((64, 64, 3))
    image[:, 32:] = 1.0
    labels = segment(image, 2, 10.0)
    reg = region_stats(labels, image, 8, "cpu")
    s = GaussianSettings(points=8, radius_px=10, sigma_c=2)
    means, sigma, valid = initial_points(reg, points_per_region(reg, s), s, 64, 64)
    dist = torch.linalg.vector_norm(means - reg.centroid[:, None, :], dim=-1)
    assert torch.allclose(dist, torch.full_like(dist, 10.0), atol=1e-4)
    assert torch.allclose(sigma[0], 2 + torch.arange(8) / 8)


def test_adaptive_points_give_large_ragged_regions_more():
    image = np.zeros((96, 96, 3))
    image[:, 64:] = 1.0
    labels = np.zeros((96, 96), dtype=np.int64)
    labels[:, 64:] = 1
    labels[40:50, 20:30] = 2  # a small square region
    reg = region_stats(labels, image, 4, "cpu")
    n = points_per_region(reg, GaussianSettings(points=8, adaptive_points=True, min_points=3, max_points=40))
    assert n[0] > n[1] > n[2] >= 3


def test_output_strokes_follow_the_width_rule(tmp_path):
    mask = heart_mask(64)
    img = np.where(mask[..., None], 0, 255).astype(np.uint8).repeat(3, axis=2)
    job = saypaint.run_pass("motion", saypaint.load_input(_save(tmp_path, img, "h.png"), raster=64, width_m=0.5))
    out = saypaint.run_pass("vectorize", job, method="gaussian", regions=20, iterations=5, fit_resolution=64)
    for s in out.strokes:
        assert s.kind == "polyline" and len(s.points) == 8
        assert np.all(s.widths > 0) and np.all(s.widths < 0.5 * 40 / 64)  # the I_out ≥ ½ disc, in metres
    assert max(max(s.color) for s in out.strokes) < 0.9  # white regions are not painted


def test_painted_diameter_matches_equation_6():
    sigma = np.array([2.0, 3.0])
    d = painted_diameter(sigma, 128)
    density = 128 ** 2 / (2 * np.pi * sigma ** 2) * np.exp(-(d / 2) ** 2 / (2 * sigma ** 2))
    assert np.allclose(2 / (1 + np.exp(-density)) - 1, 0.5)
