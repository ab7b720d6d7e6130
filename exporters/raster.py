"""The cell raster: which cell every pixel of a canvas image lies in, exactly, and the texture options that size it.

Below the texture (:mod:`exporters.texture`) and the water layer (:mod:`exporters.water`), which
both paint over it, so neither imports the other for it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit.formats import memoized
from islandkit.options import OptionSpec, option
from islandkit.threads import island_threads

__all__ = ["TextureOptions", "pixel_centres", "cell_of_pixel", "cell_of_pixel_bruteforce", "cell_raster", "texture_cells",
           "MIN_TEXTURE_SIZE", "MAX_TEXTURE_SIZE"]

MIN_TEXTURE_SIZE = 16
MAX_TEXTURE_SIZE = 16384


@dataclass(frozen=True)
class TextureOptions(OptionSpec):
    """The biome texture (and its masks)."""

    texture_size: int = option(2048, "side of the biome texture and masks in pixels",
                               low=MIN_TEXTURE_SIZE, high=MAX_TEXTURE_SIZE, metavar="PX")
    outline: bool = option(False, "draw thin cell borders on the texture")
    texture_blend: float = option(3.0, "blend biome colours (and lakes) across cell borders over this many pixels "
                                  "of a 2048 px texture, scaled with texture_size; 0: one exact colour per cell",
                                  low=0.0, high=64.0, metavar="PX")
    shallow_water: float = option(0.0, "paint sea cells within this distance of the coast (canvas units) "
                                  "in a lighter blue, fading to the ocean's; 0: off", low=0.0, high=1e7,
                                  metavar="DIST")


def _shape(size) -> tuple[int, int]:
    """(rows, columns) of a raster given as one side or as (rows, columns)."""
    h, w = (size, size) if np.ndim(size) == 0 else size
    return int(h), int(w)


def pixel_centres(island, size) -> tuple[np.ndarray, np.ndarray]:
    """Canvas x of the pixel centres along a row and canvas y along a column of a ``size`` raster
    (one side, or (rows, columns)) of the canvas: (columns,) and (rows,) float64."""
    h, w = _shape(size)
    return (np.arange(w) + 0.5) * (island.canvas_size / w), (np.arange(h) + 0.5) * (island.canvas_size / h)


def cell_of_pixel_bruteforce(island, size) -> np.ndarray:
    """:func:`cell_of_pixel` by one KD-tree query per pixel: the reference the fast path must equal."""
    xs, ys = pixel_centres(island, size)
    gx, gy = np.meshgrid(xs, ys)
    _, idx = cKDTree(island.sites).query(np.column_stack([gx.ravel(), gy.ravel()]), workers=island_threads())
    return idx.astype(np.int32).reshape(len(ys), len(xs))


#: Pixel centres closer than this share of the canvas side (times 1 + the edge's |dx/dy|) to a
#: cell border crossing are settled by the KD-tree: a thousand times the error of a stored corner
#: (merged within 1e-9 of the side, :mod:`islandkit.cells`), a few thousandths of a pixel.
_NEAR_BORDER = 1e-6


def cell_of_pixel(island, size) -> np.ndarray:
    """The cell every pixel of a raster of the canvas lies in, by scan conversion of the cell polygons.

    The cells are the Voronoi cells of the sites, so a pixel's cell is its nearest site; the cell
    polygons (:class:`islandkit.cells.CellTopology`) are those cells, so instead of a nearest-site
    query per pixel every polygon is cut into the pixel rows it spans. On each row a cell covers
    the pixel centres from where the row crosses its left border to where it crosses its right
    border (half-open, so a centre exactly on a border belongs to the cell on its right), and the
    cells of a row follow one another without gap or overlap: a border crossing is computed from
    the edge's two corners in one fixed order, so the cells on either side of it get the same
    number. Each row is then filled with ``np.repeat``.

    Exactness: the stored corners are the Voronoi corners to about 1e-9 of the canvas side, so a
    pixel's scanned cell can differ from its nearest site only where its centre lies about that
    close to a border. Pixel centres within :data:`_NEAR_BORDER` of the side (scaled by the edge's
    slope) of a crossing or, on rows that close to a corner's y, within the x extent of its edges
    (horizontal borders, corners), and every pixel of a row whose crossings do not tile it (a
    corner rounding left a polygon not quite convex), are asked of the KD-tree instead: the same tree and
    query as :func:`cell_of_pixel_bruteforce`. So the result equals that per-pixel query
    everywhere, ties included: a pixel centre exactly equidistant from two sites lies on their
    border and goes to whichever site the KD-tree returns (the tests compare the two).

    Parameters
    ----------
    size : side of the square raster in pixels, or (rows, columns)

    Returns
    -------
    cell_of_pixel : (rows, columns) int32, row = y (down), column = x
    """
    h, w = _shape(size)
    n = island.n_cells
    if n == 1 or h == 0 or w == 0:
        return np.zeros((h, w), dtype=np.int32)
    xs, ys = pixel_centres(island, (h, w))
    corners = np.asarray(island.corners, dtype=np.float64)
    offsets = np.asarray(island.polygon_offsets)
    ring = np.asarray(island.polygon_corners)
    cell_of_edge = np.repeat(np.arange(n, dtype=np.int64), np.diff(offsets))
    following = np.arange(1, len(ring) + 1)
    following[offsets[1:] - 1] = offsets[:-1]
    a, b = ring, ring[following]  # every cell's edges, counter-clockwise
    # Counter-clockwise in (x, y): an edge going to larger y bounds its cell on the right.
    right_side = corners[b, 1] > corners[a, 1]
    lo, hi = np.minimum(a, b), np.maximum(a, b)  # each edge's corners in one order for both its cells
    px, py, qx, qy = corners[lo, 0], corners[lo, 1], corners[hi, 0], corners[hi, 1]
    # Rows whose centre y lies in [min y, max y) of the edge: each row of a convex cell meets one
    # left and one right edge (a horizontal edge none).
    r0 = np.searchsorted(ys, np.minimum(py, qy), side="left")
    n_rows = np.searchsorted(ys, np.maximum(py, qy), side="left") - r0
    edge = np.repeat(np.arange(len(ring)), n_rows)
    row = r0[edge] + _ramp(n_rows)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (qx - px) / (qy - py)  # dx / dy; only rows of non-horizontal edges are used
    x = px[edge] + (ys[row] - py[edge]) * slope[edge]

    # Centres too close to a crossing for the corners' rounding: asked of the KD-tree below.
    tol = _NEAR_BORDER * float(island.canvas_size) * (1.0 + np.abs(slope[edge]))
    c_near = np.searchsorted(xs, x - tol, side="left")
    k = np.searchsorted(xs, x + tol, side="right") - c_near
    near_pair = np.repeat(np.arange(len(k)), k)
    near = [row[near_pair] * w + c_near[near_pair] + _ramp(k)]
    # And the centres of rows passing within that of a corner, along its edges' x extent: a row on
    # (or by) a horizontal edge or a corner crosses no edge there, or one ill-conditioned there.
    delta = _NEAR_BORDER * float(island.canvas_size)
    x0, x1 = np.minimum(px, qx) - delta, np.maximum(px, qx) + delta
    for y_end in (py, qy):
        e_lo = np.searchsorted(ys, y_end - delta, side="left")
        e_n = np.searchsorted(ys, y_end + delta, side="right") - e_lo
        if not e_n.any():
            continue
        e = np.repeat(np.arange(len(ring)), e_n)
        e_row = e_lo[e] + _ramp(e_n)
        c0 = np.searchsorted(xs, x0[e], side="left")
        c_n = np.searchsorted(xs, x1[e], side="right") - c0
        pair = np.repeat(np.arange(len(e)), c_n)
        near.append(e_row[pair] * w + c0[pair] + _ramp(c_n))
    near = np.concatenate(near)

    # Pair every (cell, row)'s left crossing with its right one.
    key = cell_of_edge[edge] * h + row
    right = right_side[edge]
    lk, rk = key[~right], key[right]
    lorder, rorder = np.argsort(lk, kind="stable"), np.argsort(rk, kind="stable")
    lk, rk = lk[lorder], rk[rorder]
    xl, xr = x[~right][lorder], x[right][rorder]
    bad_rows = np.zeros(h, dtype=bool)
    if len(lk) != len(rk) or not np.array_equal(lk, rk):
        # A polygon with two crossings on one side of a row: those rows are asked of the KD-tree.
        keys, inverse = np.unique(np.concatenate([lk, rk]), return_inverse=True)
        n_left = np.bincount(inverse[: len(lk)], minlength=len(keys))
        n_right = np.bincount(inverse[len(lk):], minlength=len(keys))
        bad_rows[keys[(n_left != 1) | (n_right != 1)] % h] = True
        ok_l, ok_r = ~bad_rows[lk % h], ~bad_rows[rk % h]
        lk, xl, xr = lk[ok_l], xl[ok_l], xr[ok_r]
    run_cell, run_row = lk // h, lk % h
    c_lo = np.searchsorted(xs, xl, side="left")  # first centre at or right of the left crossing
    c_hi = np.searchsorted(xs, xr, side="left")  # first centre at or right of the right crossing
    full = c_hi > c_lo
    run_cell, run_row, c_lo, c_hi = run_cell[full], run_row[full], c_lo[full], c_hi[full]
    order = np.argsort(run_row * (w + 1) + c_lo, kind="stable")
    run_cell, run_row, c_lo, c_hi = run_cell[order], run_row[order], c_lo[order], c_hi[order]
    # Each row's runs must tile it: the first starts at 0, each where the last ended, the last ends at w.
    first = np.ones(len(run_row), dtype=bool)
    first[1:] = run_row[1:] != run_row[:-1]
    last = np.ones(len(run_row), dtype=bool)
    last[:-1] = first[1:]
    expected = np.where(first, 0, np.concatenate([[0], c_hi[:-1]]))
    bad_rows[run_row[(c_lo != expected) | (last & (c_hi != w))]] = True
    covered = np.zeros(h, dtype=bool)
    covered[run_row] = True
    bad_rows |= ~covered

    result = np.empty((h, w), dtype=np.int32)
    good = ~bad_rows[run_row]
    result[~bad_rows] = np.repeat(run_cell[good].astype(np.int32), (c_hi - c_lo)[good]).reshape(-1, w)
    ask = np.concatenate([near, (np.flatnonzero(bad_rows)[:, None] * w + np.arange(w)).ravel()])
    if len(ask):
        ask = np.unique(ask)
        _, idx = cKDTree(island.sites).query(np.column_stack([xs[ask % w], ys[ask // w]]), workers=island_threads())
        result.reshape(-1)[ask] = idx
    return result


def _ramp(counts: np.ndarray) -> np.ndarray:
    """0, 1, ..., c - 1 for every c of ``counts``, concatenated: (counts.sum(),) int64."""
    counts = np.asarray(counts, dtype=np.int64)
    return np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)


def cell_raster(island, size) -> np.ndarray:
    """:func:`cell_of_pixel` at ``size`` (one side, or (rows, columns)), computed once per export
    for every product that paints by cell (texture, masks, water mask, weight maps):
    (rows, columns) int32, read-only."""
    shape = _shape(size)

    def compute() -> np.ndarray:
        cells = cell_of_pixel(island, shape)
        cells.flags.writeable = False
        return cells

    return memoized(island, ("cell_raster", shape), compute)


def texture_cells(island, options) -> np.ndarray:
    """:func:`cell_raster` at the texture's size (``texture_size`` of the :class:`TextureOptions`
    in ``options``): (size, size) int32, read-only, computed once per export."""
    texture = options.spec(TextureOptions) if not isinstance(options, TextureOptions) else options
    return cell_raster(island, texture.texture_size)
