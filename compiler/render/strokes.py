"""Differentiable stroke renderer (torch, CPU and CUDA).

Strokes are chains of cubic Bézier segments with a width per control point, an RGB colour and an
opacity, composited "over" in painting order onto the background. Gradients flow to points, widths,
colours and opacity.

Why it is fast: cost grows with painted area, not strokes × pixels. Each Bézier segment is sampled
into short line pieces; every piece is paired only with the 8×8-pixel tiles its footprint can touch
(index work done without gradients); coverage is evaluated on those tile pixels alone, reduced to one
value per (stroke, tile pixel) by a max (the union of the stroke's pieces), and composited per pixel
with a cumulative sum of log-transmittance over the strokes on that tile, in painting order.
No Python loop runs over strokes.

Cross-section profiles (d = distance from the centreline, w = the stroke's width there):

* ``brush``: hard edge with a one-pixel box-filter anti-alias, coverage = clamp(w/2 − d + ½, 0, 1),
  the same footprint diffvg draws for a stroked path.
* ``spray``: the film a spray cone lays as it sweeps along the path (``spray``): the cap's deposit,
  a Gaussian spot of σ = w/4 cut off at 3σ, integrated along the pass, ĝ(d) relative to the
  centre's; the stroke hides by that film, alpha = 1 − (1 − opacity)^ĝ(d), so its opacity is the
  peak alpha its film (its speed) gives.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from saypaint.compiler.render import spray_profile

PROFILES = ("brush", "spray")
ALPHA_MAX = 1.0 - 1e-6  # keeps log(1 - alpha) finite where a stroke is fully opaque


def profile_extent(profile: str, width: torch.Tensor) -> torch.Tensor:
    """Distance from the centreline beyond which a profile deposits nothing (pixels)."""
    if profile == "brush":
        return width * 0.5 + 0.5
    if profile == "spray":
        return width * 0.75
    raise ValueError(f"unknown profile {profile!r}; choose one of {PROFILES}")


def coverage(profile: str, dist: torch.Tensor, width: torch.Tensor) -> torch.Tensor:
    """Coverage in [0, 1] at distance ``dist`` from a centreline of width ``width`` (pixels)."""
    if profile == "brush":
        return (width * 0.5 - dist + 0.5).clamp(0.0, 1.0)
    if profile == "spray":
        return spray_profile.cross_section_torch(dist, width)
    raise ValueError(f"unknown profile {profile!r}; choose one of {PROFILES}")


def stroke_alpha(profile: str, opacity: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """A stroke's alpha where its coverage is ``cov``: ``brush`` scales the opacity; ``spray`` hides
    by the film the pass lays there, 1 − (1 − opacity)^ĝ, opacity being its peak alpha (``spray``)."""
    if profile == "spray":
        return -torch.expm1(cov * torch.log1p(-opacity.clamp(max=ALPHA_MAX)))
    return opacity * cov


_BASIS: dict = {}


def bernstein(samples: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """(samples+1, 4) cubic Bernstein weights at evenly spaced parameters, cached."""
    key = (samples, dtype, str(device))
    if key not in _BASIS:
        t = torch.linspace(0.0, 1.0, samples + 1, dtype=torch.float64)
        b = torch.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3], dim=1)
        _BASIS[key] = b.to(dtype=dtype, device=device)
    return _BASIS[key]


@dataclass
class Pieces:
    """Line pieces of all strokes: end points, end widths and the stroke each belongs to."""

    a: torch.Tensor
    b: torch.Tensor
    wa: torch.Tensor
    wb: torch.Tensor
    stroke: torch.Tensor

    def arc(self, n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per piece: its length, the arc length where it starts and its stroke's whole length
        (differentiable), and whether it is its stroke's first or last piece (pieces are stroke-major)."""
        length = (self.b - self.a).pow(2).sum(-1).clamp(min=1e-12).sqrt()
        # In float64: a running sum over every stroke's pieces (a wall's run to 10⁶ px) would, in
        # float32, put a late stroke's ends off by a hundredth of a pixel.
        wide = length.double()
        before = torch.cumsum(wide, 0) - wide
        index = torch.arange(len(length), device=length.device)
        first_index = torch.full((n,), len(length), dtype=torch.long, device=length.device).scatter_reduce(
            0, self.stroke, index, reduce="amin")
        last_index = torch.full((n,), -1, dtype=torch.long, device=length.device).scatter_reduce(
            0, self.stroke, index, reduce="amax")
        total = torch.zeros(n, dtype=length.dtype, device=length.device).index_add(0, self.stroke, length)
        start = (before - before[first_index.clamp(max=len(length) - 1)][self.stroke]).to(length.dtype)
        first, last = index == first_index[self.stroke], index == last_index[self.stroke]
        ends = first.to(torch.int8) + 2 * last.to(torch.int8)
        return length, start, total[self.stroke], ends


def sample_pieces(points: torch.Tensor, widths: torch.Tensor, n_segments: torch.Tensor,
                  samples: int) -> Pieces:
    """Cut each stroke's Bézier segments into ``samples`` straight pieces (differentiable)."""
    n, p, _ = points.shape
    k = (p - 1) // 3
    idx = (3 * torch.arange(k, device=points.device)[:, None] + torch.arange(4, device=points.device)).reshape(-1)
    ctrl = points[:, idx].reshape(n, k, 4, 2)
    cw = widths[:, idx].reshape(n, k, 4)
    basis = bernstein(samples, points.dtype, points.device)
    pts = torch.einsum("sj,nkjd->nksd", basis, ctrl)
    w = torch.einsum("sj,nkj->nks", basis, cw)
    valid = torch.arange(k, device=points.device)[None, :] < n_segments[:, None]
    sel = valid[:, :, None].expand(n, k, samples).reshape(-1)
    stroke = torch.arange(n, device=points.device)[:, None].expand(n, k * samples).reshape(-1)[sel]
    a = pts[:, :, :-1].reshape(-1, 2)[sel]
    b = pts[:, :, 1:].reshape(-1, 2)[sel]
    wa = w[:, :, :-1].reshape(-1)[sel]
    wb = w[:, :, 1:].reshape(-1)[sel]
    return Pieces(a, b, wa, wb, stroke)


def _spray_coverage(pieces: Pieces, arc, best, px, py) -> torch.Tensor:
    """ĝ across the pass times the share of the spot that passed within it: a pass from arc 0 to L
    lays, at arc s and distance u, the film Q·g(u)/v·[F_u(s) − F_u(s − L)], F_u the spot's CDF
    along the pass (``spray_profile.along_share_torch``), so a stroke fades over about a spot's radius at
    its ends, where the valve opens and shuts at speed. Past an end, u is the distance from the
    end's tangent line."""
    length, start, total, ends = (x[best] for x in arc)
    a, b = pieces.a[best], pieces.b[best]
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = px - a[..., 0], py - a[..., 1]
    raw = (apx * abx + apy * aby) / (abx * abx + aby * aby + 1e-12)
    t = raw.clamp(0.0, 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    dist2 = dx * dx + dy * dy
    before = torch.where((ends & 1) > 0, (-raw).clamp(min=0.0), torch.zeros_like(raw)) * length
    after = torch.where((ends & 2) > 0, (raw - 1.0).clamp(min=0.0), torch.zeros_like(raw)) * length
    past = before + after
    u = (dist2 - past * past).clamp(min=1e-12).sqrt()
    w = pieces.wa[best] + t * (pieces.wb[best] - pieces.wa[best])
    s = start + t * length - before + after
    sig = w * 0.25
    share = spray_profile.along_share_torch
    window = share(u / sig, s / sig) - share(u / sig, (s - total) / sig)
    window = torch.where(total > 1e-3, window, torch.ones_like(window))      # a dot: a dwell on its spot
    return spray_profile.cross_section_torch(u, w) * window


def _distance_xy(px, py, ax, ay, bx, by):
    """Distance from pixels (px, py) to segments a→b, all broadcastable; and the clamped parameter."""
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    t = ((apx * abx + apy * aby) / (abx * abx + aby * aby + 1e-12)).clamp(0.0, 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return (dx * dx + dy * dy).clamp(min=1e-12).sqrt(), t


_DENSE_KEYS = 1 << 24


@torch.no_grad()
def _rows(tile_id: torch.Tensor, stroke: torch.Tensor, n: int, n_tiles: int):
    """Unique (tile, stroke) pairs sorted tile-major then by painting order, and each pair's row."""
    key = tile_id * n + stroke
    if n * n_tiles <= _DENSE_KEYS:  # a mark-and-count pass beats sorting when the key range is small
        mark = torch.zeros(n * n_tiles, dtype=torch.bool, device=key.device)
        mark[key] = True
        rank = torch.cumsum(mark, 0) - 1
        return torch.nonzero(mark).squeeze(1), rank[key]
    return torch.unique(key, sorted=True, return_inverse=True)


@torch.no_grad()
def _best_pieces(pieces: Pieces, piece, tx, ty, inverse, n_rows, local_x, local_y, tile, profile,
                 with_index: bool = True):
    """For each (row, tile pixel), the most any of the stroke's pieces covers it, and (``with_index``)
    the index of the piece that does, else None."""
    a, b = pieces.a[piece], pieces.b[piece]
    px = (tx * tile).to(local_x.dtype)[:, None] + local_x[None, :]
    py = (ty * tile).to(local_y.dtype)[:, None] + local_y[None, :]
    dist, t = _distance_xy(px, py, a[:, :1], a[:, 1:], b[:, :1], b[:, 1:])
    wa, wb = pieces.wa[piece][:, None], pieces.wb[piece][:, None]
    cov = coverage(profile, dist, t.mul_(wb - wa).add_(wa))
    tt = cov.shape[1]
    index = inverse[:, None].expand(-1, tt)
    row_max = torch.zeros(n_rows, tt, dtype=cov.dtype, device=cov.device).scatter_reduce_(
        0, index, cov, reduce="amax", include_self=True)
    if not with_index:
        return row_max, None
    cand = torch.where(cov >= row_max[inverse], piece[:, None], torch.full_like(piece[:, None], -1))
    best = torch.full((n_rows, tt), -1, dtype=torch.long, device=cov.device).scatter_reduce_(
        0, index, cand, reduce="amax", include_self=True)
    return row_max, best


@torch.no_grad()
def _piece_tiles(pieces: Pieces, radius: torch.Tensor, height: int, width: int, tile: int):
    """(piece index, tile x, tile y) for every tile a piece's footprint can touch."""
    ntx, nty = -(-width // tile), -(-height // tile)
    a, b = pieces.a.detach(), pieces.b.detach()
    lo = torch.minimum(a, b) - radius[:, None]
    hi = torch.maximum(a, b) + radius[:, None]
    inside = (hi[:, 0] >= 0) & (hi[:, 1] >= 0) & (lo[:, 0] <= width) & (lo[:, 1] <= height)
    tx0 = torch.floor(lo[:, 0] / tile).clamp(0, ntx - 1).long()
    tx1 = torch.floor(hi[:, 0] / tile).clamp(0, ntx - 1).long()
    ty0 = torch.floor(lo[:, 1] / tile).clamp(0, nty - 1).long()
    ty1 = torch.floor(hi[:, 1] / tile).clamp(0, nty - 1).long()
    nx = tx1 - tx0 + 1
    counts = torch.where(inside, nx * (ty1 - ty0 + 1), torch.zeros_like(nx))
    piece = torch.repeat_interleave(torch.arange(len(counts), device=a.device), counts)
    start = torch.cumsum(counts, 0) - counts
    off = torch.arange(len(piece), device=a.device) - start[piece]
    tx = tx0[piece] + off % nx[piece]
    ty = ty0[piece] + off // nx[piece]
    # Drop tiles whose centre is farther from the piece than its reach plus half the tile diagonal.
    centre = torch.stack([(tx.to(a.dtype) + 0.5) * tile, (ty.to(a.dtype) + 0.5) * tile], -1)
    ap, bp = a[piece], b[piece]
    d, _ = _distance_xy(centre[:, 0], centre[:, 1], ap[:, 0], ap[:, 1], bp[:, 0], bp[:, 1])
    keep = d <= radius[piece] + tile * 0.7072
    return piece[keep], tx[keep], ty[keep], ntx, nty


@dataclass
class AlphaRows:
    """Per (tile, stroke) row, the stroke's alpha on that tile's pixels; rows sorted tile-major,
    then by painting order."""

    tile: torch.Tensor
    stroke: torch.Tensor
    alpha: torch.Tensor
    tiles_x: int
    tiles_y: int


def alpha_rows(points, widths, opacity, n_segments, height: int, width: int, profile: str = "brush",
               samples: int = 16, tile: int = 8) -> AlphaRows | None:
    """Differentiable alpha of every stroke on every tile pixel it can touch (None: touches none)."""
    dtype, device = points.dtype, points.device
    n = points.shape[0]
    ntx, nty = -(-width // tile), -(-height // tile)
    if n == 0:
        return None
    pieces = sample_pieces(points, widths, n_segments.to(device), samples)
    reach = profile_extent(profile, torch.maximum(pieces.wa, pieces.wb).detach())
    piece, tx, ty, ntx, nty = _piece_tiles(pieces, reach, height, width, tile)
    if len(piece) == 0:
        return None
    rows, inverse = _rows(ty * ntx + tx, pieces.stroke[piece], n, ntx * nty)
    row_tile, row_stroke = rows // n, rows % n
    ly, lx = torch.meshgrid(torch.arange(tile, device=device), torch.arange(tile, device=device), indexing="ij")
    local_x = lx.reshape(-1).to(dtype) + 0.5
    local_y = ly.reshape(-1).to(dtype) + 0.5
    grad = torch.is_grad_enabled()
    along = profile == "spray"
    row_max, best = _best_pieces(pieces, piece, tx, ty, inverse, len(rows), local_x, local_y, tile, profile,
                                 grad or along)
    px = (row_tile % ntx).to(dtype)[:, None] * tile + local_x[None, :]
    py = (row_tile // ntx).to(dtype)[:, None] * tile + local_y[None, :]
    if along:
        row_cov = _spray_coverage(pieces, pieces.arc(n), best.clamp(min=0), px, py) * (best >= 0)
    elif grad:
        # Differentiable coverage, evaluated once per (stroke, tile pixel) with the piece that covers
        # that pixel most: the union of a stroke's pieces is their max, whose gradient is the winner's.
        a, b = pieces.a[best], pieces.b[best]
        dist, t = _distance_xy(px, py, a[..., 0], a[..., 1], b[..., 0], b[..., 1])
        wa, wb = pieces.wa[best], pieces.wb[best]
        row_cov = coverage(profile, dist, wa + t * (wb - wa))
    else:                       # no gradient wanted: the max itself (the same numbers, one pass fewer)
        row_cov = row_max
    # Pixels past the image's right or bottom edge (partial tiles) take no paint.
    inside = (px < width) & (py < height)
    alpha = stroke_alpha(profile, opacity[row_stroke][:, None], row_cov) * inside
    return AlphaRows(row_tile, row_stroke, alpha, ntx, nty)


def render(points: torch.Tensor, widths: torch.Tensor, colors: torch.Tensor, opacity: torch.Tensor,
           n_segments: torch.Tensor, height: int, width: int, background: Sequence[float] | torch.Tensor,
           profile: str = "brush", samples: int = 16, tile: int = 8,
           visibility: bool = False) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Render strokes to an (height, width, 3) image.

    points (N, 3K+1, 2) pixel coordinates (x right, y down; pixel centres at +0.5), widths (N, 3K+1)
    pixels, colors (N, 3), opacity (N,), n_segments (N,) — how many of the K segment slots each
    stroke uses (shorter strokes are padded). Strokes are painted in index order.
    With ``visibility=True`` also returns, per stroke, Σ_p w_p and Σ_p w_p² (N,) where w_p is its
    alpha times the transmittance of everything painted after it: its visible area in pixels, and
    the curvature of the image in its colour (the image is linear in each colour with weights w_p).
    ``background`` is one colour, or an (height, width, 3) picture the strokes are painted over.
    """
    dtype, device = points.dtype, points.device
    bg = torch.as_tensor(background, dtype=dtype, device=device)
    bg = bg.reshape(3) if bg.numel() == 3 else bg.reshape(height, width, 3)
    n = points.shape[0]
    blank = bg.expand(height, width, 3).clone()
    nothing = torch.zeros(n, dtype=dtype, device=device)
    rows = alpha_rows(points, widths, opacity, n_segments, height, width, profile, samples, tile)
    if rows is None:
        return (blank, nothing, nothing) if visibility else blank
    row_tile, row_stroke, alpha, ntx, nty = rows.tile, rows.stroke, rows.alpha, rows.tiles_x, rows.tiles_y
    tt = tile * tile

    # Over-compositing per pixel: each row is dimmed by the transmittance of the rows after it on
    # the same tile; float64 keeps the cumulative sums exact enough.
    log_t = torch.log1p(-alpha.clamp(max=ALPHA_MAX)).double()
    n_tiles = ntx * nty
    total = torch.zeros(n_tiles, tt, dtype=torch.float64, device=device).index_add(0, row_tile, log_t)
    csum = torch.cumsum(log_t, 0)
    counts = torch.bincount(row_tile, minlength=n_tiles)
    starts = torch.cumsum(counts, 0) - counts
    zero_row = torch.zeros(1, tt, dtype=torch.float64, device=device)
    before_tile = torch.cat([zero_row, csum], 0)[starts]  # sum of rows of earlier tiles
    after = total[row_tile] - (csum - before_tile[row_tile])
    weight = alpha * torch.exp(after).to(dtype)
    contrib = weight[:, :, None] * colors[row_stroke][:, None, :]
    painted = torch.zeros(n_tiles, tt, 3, dtype=dtype, device=device).index_add(0, row_tile, contrib)
    if bg.dim() == 3:                                      # a picture: cut into the same tiles
        padded = F.pad(bg.permute(2, 0, 1), (0, ntx * tile - width, 0, nty * tile - height)).permute(1, 2, 0)
        bg = padded.reshape(nty, tile, ntx, tile, 3).permute(0, 2, 1, 3, 4).reshape(n_tiles, tt, 3)
    out = painted + torch.exp(total).to(dtype)[:, :, None] * bg
    img = out.reshape(nty, ntx, tile, tile, 3).permute(0, 2, 1, 3, 4).reshape(nty * tile, ntx * tile, 3)
    img = img[:height, :width]
    if visibility:
        w = weight.detach()
        return img, nothing.index_add(0, row_stroke, w.sum(1)), nothing.index_add(0, row_stroke, (w * w).sum(1))
    return img


@dataclass
class StrokeTensors:
    """Strokes packed for :func:`render`, in raster pixels."""

    points: torch.Tensor
    widths: torch.Tensor
    colors: torch.Tensor
    opacity: torch.Tensor
    n_segments: torch.Tensor


def pack_strokes(strokes, canvas, order: Sequence[int] | None = None, device: str | torch.device = "cpu",
                 dtype: torch.dtype = torch.float32) -> StrokeTensors:
    """IR strokes (metres, canvas frame) → padded pixel tensors; ``order`` picks the painting order."""
    seq = [strokes[i] for i in order] if order is not None else list(strokes)
    beziers = [s.bezier_points() for s in seq]
    k_max = max(((len(p) - 1) // 3 for p, _ in beziers), default=1)
    n = len(seq)
    pts = np.zeros((n, 3 * k_max + 1, 2))
    wid = np.ones((n, 3 * k_max + 1))
    for i, (p, w) in enumerate(beziers):
        pts[i, :len(p)] = canvas.to_pixels(p)
        wid[i, :len(w)] = w * canvas.pixels_per_m
    nseg = np.array([(len(p) - 1) // 3 for p, _ in beziers], dtype=np.int64)
    colors = np.array([s.color for s in seq], dtype=np.float64).reshape(n, 3)
    opac = np.array([s.opacity for s in seq], dtype=np.float64)
    t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
    return StrokeTensors(t(pts), t(wid), t(colors), t(opac), torch.as_tensor(nseg, device=device))


RENDER_CHUNK = 1024
"""Strokes ``render_strokes`` composites at once: a wall's thousands are painted a chunk at a
time, each over the picture of those before it (painting over is associative), so memory grows
with a chunk's footprints, not with every stroke's at once."""


def render_strokes(strokes, canvas, *, order: Sequence[int] | None = None, profile: str = "brush",
                   scale: float = 1.0, device: str = "cpu", samples: int = 16,
                   chunk: int = RENDER_CHUNK) -> np.ndarray:
    """Render IR strokes at the canvas raster resolution × ``scale``; returns float64 H×W×3 in [0, 1]."""
    st = pack_strokes(strokes, canvas, order, device=device)
    h = max(1, round(canvas.raster_height * scale))
    w = max(1, round(canvas.raster_width * scale))
    img = canvas.background
    with torch.no_grad():
        for lo in range(0, max(len(st.colors), 1), chunk):
            part = slice(lo, lo + chunk)
            img = render(st.points[part] * scale, st.widths[part] * scale, st.colors[part], st.opacity[part],
                         st.n_segments[part], h, w, img, profile=profile, samples=samples)
    return img.clamp(0, 1).cpu().double().numpy()


def visible_areas(strokes, canvas, order: Sequence[int] | None = None, profile: str = "spray",
                  device: str = "cpu") -> np.ndarray:
    """Each stroke's visible area (pixels at the canvas raster) when painted in ``order``
    (default: index order); returned in the strokes' own index order."""
    st = pack_strokes(strokes, canvas, order, device=device)
    with torch.no_grad():
        _, vis, _ = render(st.points, st.widths, st.colors, st.opacity, st.n_segments, canvas.raster_height,
                        canvas.raster_width, canvas.background, profile=profile, visibility=True)
    vis = vis.double().cpu().numpy()
    if order is None:
        return vis
    out = np.empty_like(vis)
    out[np.asarray(order)] = vis
    return out


FOOTPRINT_CHUNK = 512   # strokes whose footprints are worked out at once (the pieces × tile pixels tables)


@torch.no_grad()
def footprints(strokes, canvas, profile: str = "spray", device: str = "cpu", tile: int = 8,
               chunk: int = FOOTPRINT_CHUNK):
    """Each stroke's alpha on the tile pixels it can touch at the canvas raster: (tile, stroke,
    alpha (R, tile²)) rows as numpy arrays, sorted tile-major then by stroke index. Worked out
    ``chunk`` strokes at a time, so that memory grows with the rows kept, not with every piece's
    distance table at once; a stroke's rows do not depend on the others."""
    st = pack_strokes(strokes, canvas, device=device)     # one padding for all: rows as if worked out at once
    tiles, stroke_ids, alphas = [], [], []
    for lo in range(0, len(strokes), chunk):
        part = slice(lo, lo + chunk)
        rows = alpha_rows(st.points[part], st.widths[part], st.opacity[part], st.n_segments[part],
                          canvas.raster_height, canvas.raster_width, profile=profile, tile=tile)
        if rows is not None:
            tiles.append(rows.tile.cpu().numpy())
            stroke_ids.append(rows.stroke.cpu().numpy() + lo)
            alphas.append(rows.alpha.float().cpu().numpy())
    if not tiles:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros((0, tile * tile), dtype=np.float32)
    tile_id, stroke_id = np.concatenate(tiles), np.concatenate(stroke_ids)
    by = np.lexsort((stroke_id, tile_id))
    return tile_id[by], stroke_id[by], np.concatenate(alphas)[by]
