"""A large target fitted as tiles: each tile with a halo around it, fitted on its own, the
strokes stitched.

The target is cut into a grid of cores of about ``tile_px`` pixels. Each tile fits its core plus
a halo (by default half a stroke's length and the widest width, so a stroke centred in the core
fits within it) with its share of the strokes, from a seed drawn from the pass's seed and the
tile's place in the grid: the same tile gives the same strokes whatever order the tiles run in and
whichever worker fits it. The halo lets the strokes near a border see what lies beyond it.

Tiles side by side would each paint their border on their own, and where their strokes overlap
the films would add up. So the tiles are fitted in two rounds, as a checkerboard: the "black"
tiles first, which touch one another only at corners, each keeping every stroke it fits; then the
"white" tiles, each over a picture of the black tiles' strokes (the renderer paints over a picture
as over a colour), keeping the strokes centred in its core or in a black tile's: they finish the
borders knowing what is already there, painting over what the black tiles laid past them. The
strokes are stitched round by round, in grid order, each tile's in its own painting order. Tile
fits run single-threaded with torch's deterministic kernels, so a tile fitted here, in a local
worker or on Ray gives the same bytes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from saypaint.compiler.fit.params import StrokeParams
from saypaint.run.executors import ExecutorConfig, run_tasks


@dataclass(frozen=True)
class Tile:
    row: int
    col: int
    core: tuple[int, int, int, int]
    """y0, y1, x0, x1 of the pixels whose strokes this tile keeps."""
    crop: tuple[int, int, int, int]
    """y0, y1, x0, x1 of the pixels it fits: the core and its halo, inside the target."""


def tile_grid(height: int, width: int, tile_px: int, halo_px: int) -> list[Tile]:
    """Cores of nearly equal size, about ``tile_px`` each way, with their halos."""
    rows, cols = max(1, round(height / tile_px)), max(1, round(width / tile_px))
    ys = np.linspace(0, height, rows + 1).round().astype(int)
    xs = np.linspace(0, width, cols + 1).round().astype(int)
    return [Tile(r, c, (int(ys[r]), int(ys[r + 1]), int(xs[c]), int(xs[c + 1])),
                 (max(0, int(ys[r]) - halo_px), min(height, int(ys[r + 1]) + halo_px),
                  max(0, int(xs[c]) - halo_px), min(width, int(xs[c + 1]) + halo_px)))
            for r in range(rows) for c in range(cols)]


def stroke_shares(tiles: list[Tile], total: int) -> list[int]:
    """Strokes each tile fits: ``total`` shared by the area of the cores, rounded by largest
    remainder (a white tile's strokes centred in its halo over another white tile are not kept)."""
    cores = np.array([(t.core[1] - t.core[0]) * (t.core[3] - t.core[2]) for t in tiles], dtype=float)
    want = total * cores / cores.sum()
    share = np.floor(want).astype(int)
    for i in np.argsort(-(want - share), kind="stable")[:total - int(share.sum())]:
        share[i] += 1
    return [max(1, int(s)) for s in share]


def tile_seed(seed: int, tile: Tile) -> int:
    return int(np.random.SeedSequence([seed, tile.row, tile.col]).generate_state(1)[0])


def default_halo_px(length_px: float, max_width_px: float) -> int:
    return int(math.ceil(0.5 * length_px + max_width_px))


def fit_tile(target: np.ndarray, background, tile: Tile, keep_in: tuple, count: int, seed: int, settings,
             init: str, segments: int, width_px: float, length_px: float, profile: str, renderer, opaque_start: bool,
             device: str) -> dict:
    """One tile's fit (single-threaded, deterministic kernels): its kept strokes as arrays in the
    whole target's pixels: those centred in one of the ``keep_in`` boxes (y0, y1, x0, x1).
    ``target`` is the tile's crop of the target; ``background`` a colour or its crop of a picture."""
    from saypaint.compiler.fit.coarse import fit_schedule
    from saypaint.compiler.fit.initial import image_strokes, random_strokes
    from saypaint.run.reproducible import deterministic
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        y0, y1, x0, x1 = tile.crop
        crop = torch.as_tensor(np.ascontiguousarray(target), device=device)
        bg = torch.as_tensor(np.asarray(background, dtype=np.float32), device=device)
        gen = torch.Generator().manual_seed(seed)
        h, w = crop.shape[:2]
        if init == "random":
            params = random_strokes(count, h, w, segments, 0.025, width_px, gen, device=device)
        else:
            params = image_strokes(crop, bg, count, segments, width_px, length_px, gen, profile)
        if opaque_start:
            params.opacity = torch.ones_like(params.opacity)
        with deterministic(str(crop.device.type)):
            params, _ = fit_schedule(params, crop, bg, settings, renderer)
    finally:
        torch.set_num_threads(threads)
    params = params.detach()
    params = StrokeParams(*(t.cpu() for t in params.tensors()), params.n_segments.cpu(),
                          None if params.paint is None else params.paint.cpu())
    points = params.points.clone()
    points[..., 0] += x0
    points[..., 1] += y0
    used = 3 * params.n_segments + 1
    mask = torch.arange(points.shape[1])[None, :] < used[:, None]
    centre = (points * mask[..., None]).sum(1) / used[:, None]
    keep = torch.zeros(len(centre), dtype=torch.bool)
    for cy0, cy1, cx0, cx1 in keep_in:
        keep |= (centre[:, 0] >= cx0) & (centre[:, 0] < cx1) & (centre[:, 1] >= cy0) & (centre[:, 1] < cy1)
    kept = {"points": points[keep], "widths": params.widths[keep], "colors": params.colors[keep],
            "opacity": params.opacity[keep], "n_segments": params.n_segments[keep],
            "paint": None if params.paint is None else params.paint[keep]}
    return {k: None if v is None else v.numpy() for k, v in kept.items()}


def fit_tiled(target: np.ndarray, background: tuple, count: int, seed: int, settings, *, init: str,
              segments: int, width_px: float, length_px: float, profile: str, renderer, tile_px: int,
              halo_px: int, opaque_start: bool, device: str,
              executor: ExecutorConfig) -> tuple[StrokeParams, list[Tile]]:
    """Every tile fitted (on ``executor``) and stitched in grid order."""
    h, w = target.shape[:2]
    tiles = tile_grid(h, w, tile_px, halo_px)
    shares = stroke_shares(tiles, count)
    parts: list = []
    below = None
    for colour in (0, 1):
        chosen = sorted((i for i, t in enumerate(tiles) if (t.row + t.col) % 2 == colour),
                        key=lambda i: -shares[i] * area(tiles[i].crop))      # longest first: workers end together
        if not chosen:
            continue

        tasks = [(crop_of(target, tiles[i]), under(below, tiles[i], background), tiles[i], kept_boxes(tiles, i),
                  shares[i], tile_seed(seed, tiles[i]), settings, init, segments, width_px, length_px, profile,
                  renderer, opaque_start, device) for i in chosen]
        results: dict = {}
        for k, result in run_tasks(fit_tile, tasks, executor):
            if isinstance(result, Exception):
                raise result
            results[chosen[k]] = result
        parts += [results[i] for i in sorted(results) if len(results[i]["points"])]     # stitched in grid order
        if colour == 0:
            below = picture(stitch(parts), h, w, background, settings, renderer)
    return stitch(parts), tiles


def kept_boxes(tiles: list[Tile], i: int) -> tuple:
    """Where tile i's kept strokes may be centred: a black tile's whole crop; a white tile's core
    and the black cores."""
    own = tiles[i]
    if (own.row + own.col) % 2 == 0:
        return (own.crop,)
    return (own.core, *(t.core for t in tiles if (t.row + t.col) % 2 == 0))


def area(box: tuple[int, int, int, int]) -> int:
    return (box[1] - box[0]) * (box[3] - box[2])


def crop_of(picture: np.ndarray, t: Tile) -> np.ndarray:
    y0, y1, x0, x1 = t.crop
    return np.ascontiguousarray(picture[y0:y1, x0:x1])


def under(below: np.ndarray | None, t: Tile, background):
    """What a tile paints over: the background colour, or its crop of the first round's picture."""
    return background if below is None else crop_of(below, t)


def stitch(parts: list[dict]) -> StrokeParams:
    """The tiles' kept strokes as one set, in the order given."""
    widest = max(p["points"].shape[1] for p in parts)

    def padded(a):                                         # strokes of fewer segment slots: repeat the end
        return np.concatenate([a, np.repeat(a[:, -1:], widest - a.shape[1], axis=1)], axis=1)

    cat = {k: None if parts[0][k] is None else np.concatenate([padded(p[k]) if k == "points" else p[k]
                                                              for p in parts]) for k in parts[0]}
    t = {k: None if v is None else torch.as_tensor(v) for k, v in cat.items()}
    return StrokeParams(t["points"], t["widths"], t["colors"], t["opacity"], t["n_segments"], t["paint"])


def picture(params: StrokeParams, height: int, width: int, background, settings, renderer) -> np.ndarray:
    """The strokes rendered over the background colour (single-threaded, as the tiles are)."""
    from saypaint.compiler.fit.raster import picture_of
    from saypaint.run.reproducible import deterministic
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with deterministic("cpu"):
            img = picture_of(params, height, width, torch.tensor(background, dtype=torch.float32), settings,
                             renderer)
    finally:
        torch.set_num_threads(threads)
    return img.numpy()


def border_band(height: int, width: int, tiles: list[Tile], band_px: int) -> np.ndarray:
    """The pixels within ``band_px`` of a border between two tiles' cores."""
    mask = np.zeros((height, width), dtype=bool)
    for t in tiles:
        y0, y1, x0, x1 = t.core
        if y0 > 0:
            mask[max(0, y0 - band_px):y0 + band_px, :] = True
        if x0 > 0:
            mask[:, max(0, x0 - band_px):x0 + band_px] = True
    return mask


def seam_figures(img: np.ndarray, target: np.ndarray, tiles: list[Tile], band_px: int) -> tuple[float, float]:
    """MSE within ``band_px`` of the tiles' borders, and everywhere else."""
    err = ((img - target) ** 2).mean(-1)
    band = border_band(*err.shape, tiles, band_px)
    return float(err[band].mean()) if band.any() else 0.0, float(err[~band].mean())
