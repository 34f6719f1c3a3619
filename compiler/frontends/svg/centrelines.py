"""Centre lines of shapes too thin to hatch: a glyph's outline, a hairline drawn as a fill.

A filled shape narrower than a hatch line would lose every line to the inset, so it is painted
along its medial axis instead: the shape sampled on a fine grid (shapely), thinned to a one-pixel skeleton
(scikit-image), the skeleton walked into polylines from end to junction, and short spurs of
the thinning left out.
"""
from __future__ import annotations

import numpy as np
import shapely
from skimage.morphology import skeletonize

MAX_PIXELS = 4_000_000
"""Largest raster one shape is thinned on; a finer pixel is coarsened to stay under it."""
_STEPS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def _raster(area, pixel: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The area on a grid of ``pixel`` (coarsened to MAX_PIXELS): a pixel is in where its centre is."""
    x0, y0, x1, y1 = area.bounds
    pixel = max(pixel, np.sqrt((x1 - x0) * (y1 - y0) / MAX_PIXELS))
    origin = np.array([x0 - 2 * pixel, y0 - 2 * pixel])
    w = int(np.ceil((x1 - x0) / pixel)) + 5
    h = int(np.ceil((y1 - y0) / pixel)) + 5
    xs = origin[0] + (np.arange(w) + 0.5) * pixel
    ys = origin[1] + (np.arange(h) + 0.5) * pixel
    gx, gy = np.meshgrid(xs, ys)
    return shapely.contains_xy(area, gx, gy), origin, pixel


def _walk(skeleton: np.ndarray) -> list[list[tuple[int, int]]]:
    """The skeleton's pixels as paths between ends and junctions (and closed loops)."""
    pix = set(zip(*np.nonzero(skeleton)))

    def neighbours(p):
        return [(p[0] + dy, p[1] + dx) for dy, dx in _STEPS if (p[0] + dy, p[1] + dx) in pix]

    degree = {p: len(neighbours(p)) for p in pix}
    nodes = {p for p, d in degree.items() if d != 2}
    used: set[frozenset] = set()
    paths = []
    for start in sorted(nodes) + sorted(pix - nodes):
        for nxt in neighbours(start):
            edge = frozenset((start, nxt))
            if edge in used:
                continue
            path, prev, cur = [start], start, nxt
            used.add(edge)
            while True:
                path.append(cur)
                if cur in nodes or cur == start:
                    break
                step = next((q for q in neighbours(cur) if q != prev and frozenset((cur, q)) not in used), None)
                if step is None:
                    break
                used.add(frozenset((cur, step)))
                prev, cur = cur, step
            paths.append(path)
    return paths


def centre_lines(area, pixel: float, spur: float) -> list[np.ndarray]:
    """Polylines (n × 2, the area's units) along the area's medial axis; paths from an end shorter
    than ``spur`` (the thinning's whiskers) are dropped, and each is simplified to ``pixel``."""
    if area.is_empty:
        return []
    grid, origin, pixel = _raster(area, pixel)
    if not grid.any():
        return []
    skeleton = skeletonize(grid)
    if skeleton.sum() <= 1:
        c = area.representative_point()
        return [np.array([[c.x, c.y]])]
    paths = _walk(skeleton)
    counts = {}
    for p in paths:
        for q in (p[0], p[-1]):
            counts[q] = counts.get(q, 0) + 1
    out, longest = [], (0.0, None)
    for path in paths:
        xy = origin + (np.array([(c, r) for r, c in path], dtype=float) + 0.5) * pixel
        length = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())
        line = shapely.LineString(xy).simplify(pixel) if len(xy) > 1 else None
        xy = np.asarray(line.coords) if line is not None and not line.is_empty else xy
        if length >= longest[0]:
            longest = (length, xy)
        dangling = counts.get(path[0], 0) == 1 or counts.get(path[-1], 0) == 1
        if dangling and length < spur:
            continue
        out.append(xy)
    return out or [longest[1]]             # a shape all whiskers (a dot, a short dash) keeps its longest
