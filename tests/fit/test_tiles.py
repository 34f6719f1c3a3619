"""Tiled fitting: the grid and its shares, the renderer painting over a picture, a tiled fit as
good as one fit with no seam at the tiles' borders, and the same bytes on every executor."""
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image
from skimage import data

import saypaint
from saypaint.compiler.fit import tiles
from saypaint.compiler.render.strokes import pack_strokes, render
from saypaint.job import jobjson
from saypaint.job.ir import Canvas, Job


def test_the_grid_covers_the_target_once_and_shares_add_up():
    grid = tiles.tile_grid(100, 250, 64, 10)
    assert len(grid) == 2 * 4
    cover = np.zeros((100, 250), dtype=int)
    for t in grid:
        y0, y1, x0, x1 = t.core
        cover[y0:y1, x0:x1] += 1
        cy0, cy1, cx0, cx1 = t.crop
        assert cy0 == max(0, y0 - 10) and cy1 == min(100, y1 + 10) and cx0 == max(0, x0 - 10)
    assert (cover == 1).all()
    shares = tiles.stroke_shares(grid, 1000)
    assert sum(shares) == 1000 and all(abs(s - 125) <= 1 for s in shares)          # by the cores' areas
    assert tiles.kept_boxes(grid, 0) == (grid[0].crop,)          # a black tile keeps all it fits
    assert tiles.kept_boxes(grid, 1)[0] == grid[1].core and grid[2].core in tiles.kept_boxes(grid, 1)
    seeds = {(job_seed, k): tiles.tile_seed(job_seed, grid[k]) for job_seed in (0, 1) for k in range(len(grid))}
    assert len(set(seeds.values())) == len(seeds)                   # each tile and job seed its own stream
    elsewhere = subprocess.run([sys.executable, "-c", "from saypaint.compiler.fit import tiles\n"
                                "grid = tiles.tile_grid(100, 250, 64, 10)\n"
                                "print(tiles.tile_seed(0, grid[1]))"], capture_output=True, text=True, check=True)
    assert int(elsewhere.stdout) == seeds[0, 1]                      # the same in another process


def test_strokes_paint_over_a_picture_as_over_a_colour():
    g = torch.Generator().manual_seed(0)
    n = 12
    pts = torch.rand(n, 7, 2, generator=g) * torch.tensor([40.0, 30.0])
    args = (pts, torch.full((n, 7), 3.0), torch.rand(n, 3, generator=g), torch.rand(n, generator=g),
            torch.full((n,), 2), 30, 40)
    flat = torch.tensor([0.9, 0.8, 0.7])
    assert torch.equal(render(*args, flat, profile="spray"), render(*args, flat.expand(30, 40, 3), profile="spray"))
    picture = torch.rand(30, 40, 3, generator=g)
    black, white = render(*args, torch.zeros(3), profile="spray"), render(*args, torch.ones(3), profile="spray")
    torch.testing.assert_close(render(*args, picture, profile="spray"), black + (white - black) * picture,
                               atol=1e-6, rtol=0)


@pytest.fixture(scope="module")
def astronaut_job():
    img = np.asarray(Image.fromarray(data.astronaut()).resize((128, 128), Image.Resampling.LANCZOS))
    canvas = Canvas(width_m=0.6, height_m=0.6, raster_width=128, raster_height=128)
    return saypaint.run_pass("motion", Job(canvas=canvas, target=img))


def _picture(job):
    st = pack_strokes(job.strokes, job.canvas)
    with torch.no_grad():
        return render(st.points, st.widths, st.colors, st.opacity, st.n_segments, job.canvas.raster_height,
                      job.canvas.raster_width, job.canvas.background, profile="spray").numpy()


def test_a_tiled_fit_matches_one_fit_and_leaves_no_seam(astronaut_job):
    target = astronaut_job.target.astype(np.float32) / 255
    grid = tiles.tile_grid(128, 128, 64, 0)
    one = saypaint.run_pass("vectorize", astronaut_job, strokes=96, iterations=30, seed=0)
    tiled = saypaint.run_pass("vectorize", astronaut_job, strokes=96, iterations=30, seed=0, tile_px=64)
    assert 86 <= len(tiled.strokes) <= 96
    figures = {}
    for name, job in (("one", one), ("tiled", tiled)):
        pic = _picture(job)
        figures[name] = (float(((pic - target) ** 2).mean()), *tiles.seam_figures(pic, target, grid, 3))
    mse_one, band_one, _ = figures["one"]
    mse_tiled, band_tiled, rest_tiled = figures["tiled"]
    assert mse_tiled < 1.10 * mse_one
    assert band_tiled < 1.25 * band_one                      # the borders no worse than the same lines untiled
    message = tiled.provenance.passes[-1].messages[-1][1]
    assert message.startswith(f"fitted {len(tiled.strokes)} strokes as 4 tiles")


def test_a_tiled_fit_gives_the_same_bytes_serially_on_local_workers_and_on_ray(astronaut_job):
    jobs = [saypaint.run_pass("vectorize", astronaut_job, strokes=48, iterations=8, seed=3, tile_px=64,
                              executor=executor, workers=2) for executor in ("serial", "local", "ray")]
    dumps = [jobjson.dumps(job, timings=False) for job in jobs]
    assert dumps[0] == dumps[1] == dumps[2]
    assert "executor" not in jobs[2].provenance.passes[-1].config           # where it ran is not recorded


def test_a_picture_of_many_strokes_is_painted_a_chunk_at_a_time_alike():
    from saypaint.compiler.fit.initial import image_strokes
    from saypaint.compiler.fit.raster import FitSettings, picture_of, render_params
    target = torch.rand(40, 56, 3, generator=torch.Generator().manual_seed(2))
    params = image_strokes(target, torch.ones(3), 60, 2, 4.0, 12.0, torch.Generator().manual_seed(5), "spray")
    params.opacity = torch.linspace(0.2, 0.95, 60)
    s = FitSettings(iterations=1, profile="spray")
    with torch.no_grad():
        whole = render_params(params, 40, 56, torch.ones(3), s)
    chunked = picture_of(params, 40, 56, torch.ones(3), s, chunk=7)
    assert torch.allclose(whole, chunked, atol=1e-5) and (whole - 1).abs().max() > 0.3
