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

__all__ = ["TextureOptions", "pixel_centres", "cell_of_pixel", "cell_of_pixel_bruteforce", "texture_cells",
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


# Largest block the refinement in cell_of_pixel starts from; smaller cells start smaller.
_MAX_BLOCK = 32


def pixel_centres(island, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Canvas x and y of the centres of ``size`` pixels along one axis: two (size,) float64."""
    coords = (np.arange(size) + 0.5) * (island.canvas_size / size)
    return coords, coords


def cell_of_pixel_bruteforce(island, size: int) -> np.ndarray:
    """:func:`cell_of_pixel` by one KD-tree query per pixel: the reference the fast path must equal."""
    xs, ys = pixel_centres(island, size)
    gx, gy = np.meshgrid(xs, ys)
    _, idx = cKDTree(island.sites).query(np.column_stack([gx.ravel(), gy.ravel()]), workers=island_threads())
    return idx.astype(np.int32).reshape(size, size)


def cell_of_pixel(island, size: int, *, block: int | None = None) -> np.ndarray:
    """The cell every pixel of a ``size`` x ``size`` image of the canvas lies in.

    The cells are the Voronoi cells of the sites, so a pixel's cell is its nearest site. Querying
    every pixel is exact but slow (about 1 s for 2048 px), and almost every query lands deep inside
    a cell. So the image is cut into square blocks; blocks that lie inside one cell are filled at
    once, the others are split in four and tested again, and the small blocks left at the end
    compare their pixels with the few sites that can be nearest to any of them.

    Both tests rest on the triangle inequality. Let a block's pixel centres lie within ``r`` of the
    block centre ``c``, and let ``d1 <= d2 <= ...`` be the distances from ``c`` to its nearest sites
    ``s1, s2, ...``. For a pixel ``p`` of the block, ``|p - s1| <= d1 + r`` and ``|p - s| >= |c - s| - r``:

    - if ``d2 - d1 > 2r`` then ``s1`` is strictly the nearest site of every pixel (uniform block);
    - otherwise only sites with ``|c - s| <= d1 + 2r`` can be nearest to some pixel (candidates).

    A small margin keeps both strict under rounding, and the candidate distances are computed as
    the KD-tree computes them, so the result equals the per-pixel query
    (:func:`cell_of_pixel_bruteforce`; the tests compare them) except for pixel centres exactly
    equidistant from two sites, where either answer is a nearest site.

    Parameters
    ----------
    block : side of the first blocks in pixels (a power of two); default from the cell spacing

    Returns
    -------
    cell_of_pixel : (size, size) int32, row = y (down), column = x
    """
    n = island.n_cells
    if n == 1:
        return np.zeros((size, size), dtype=np.int32)
    if block is None:
        # About a third of the cell spacing: most first blocks are already uniform.
        spacing_px = size / np.sqrt(n)
        block = 1 << int(np.clip(np.floor(np.log2(max(spacing_px / 3.0, 1.0))), 0, np.log2(_MAX_BLOCK)))
    if block < 1 or block & (block - 1):
        raise ValueError(f"block = {block}: must be a power of two")
    tree = cKDTree(island.sites)
    scale = island.canvas_size / size
    margin = 1e-9 * island.canvas_size
    # Padded to whole first blocks, so every block at every level is a full b x b tile of the array.
    padded = -(-size // block) * block
    result = np.empty((padded, padded), dtype=np.int32)

    # Blocks of the current level, as the (row, column) of their top-left pixel.
    starts = np.arange(0, size, block)
    rows, cols = (a.ravel() for a in np.meshgrid(starts, starts, indexing="ij"))
    b = block
    while len(rows):
        # Centre and radius of each block's pixel centres; blocks on the last row/column may be cut short.
        r_hi = np.minimum(rows + b, size) - 1
        c_hi = np.minimum(cols + b, size) - 1
        centre = np.column_stack([((cols + c_hi) * 0.5 + 0.5) * scale, ((rows + r_hi) * 0.5 + 0.5) * scale])
        radius = 0.5 * scale * np.hypot(r_hi - rows, c_hi - cols)
        final = b <= _FINAL_BLOCK
        dist, idx = tree.query(centre, k=min(_CANDIDATES if final else 2, n), workers=island_threads())
        uniform = dist[:, 1] - dist[:, 0] > 2.0 * radius + margin
        tiles = result.reshape(padded // b, b, padded // b, b)
        tiles[rows[uniform] // b, :, cols[uniform] // b, :] = idx[uniform, 0, None, None]
        rows, cols = rows[~uniform], cols[~uniform]
        if final:
            bound = dist[~uniform, 0] + 2.0 * radius[~uniform] + margin
            _fill_from_candidates(result, rows, cols, b, size, scale, island.sites, tree,
                                  dist[~uniform], idx[~uniform], bound)
            break
        half = b // 2
        rows = np.concatenate([rows, rows, rows + half, rows + half])
        cols = np.concatenate([cols, cols + half, cols, cols + half])
        keep = (rows < size) & (cols < size)
        rows, cols, b = rows[keep], cols[keep], half
    return np.ascontiguousarray(result[:size, :size])


# Blocks this small stop splitting and compare pixels with candidate sites instead.
_FINAL_BLOCK = 4
# Nearest sites fetched per final block; a block with more candidates falls back to per-pixel queries.
_CANDIDATES = 8
# Final blocks handled per numpy batch (bounds the temporary arrays to a few tens of MB).
_BATCH = 1 << 15


def _fill_from_candidates(result, rows, cols, b, size, scale, sites, tree, dist, idx, bound) -> None:
    """Nearest site of every pixel of the final blocks at (rows, cols), among each block's candidates."""
    k = dist.shape[1]
    n_cand = (dist <= bound[:, None]).sum(axis=1)
    # With all k fetched sites inside the bound, a (k+1)-th might be too: query those pixels directly.
    complete = (n_cand < k) | (k == len(sites))
    dr, dc = (a.ravel() for a in np.meshgrid(np.arange(b), np.arange(b), indexing="ij"))
    for m in np.unique(n_cand[complete]).tolist():
        sel = np.flatnonzero(complete & (n_cand == m))
        for lo in range(0, len(sel), _BATCH):
            part = sel[lo : lo + _BATCH]
            pr = rows[part, None] + dr  # (blocks, b*b) pixel rows
            pc = cols[part, None] + dc
            cand = idx[part, :m]  # (blocks, m), nearest first
            # The same arithmetic as the KD-tree's distance (x term, then y term), so ties of
            # rounding go the same way as in the per-pixel query.
            dx = ((pc + 0.5) * scale)[:, :, None] - sites[cand, 0][:, None, :]
            dy = ((pr + 0.5) * scale)[:, :, None] - sites[cand, 1][:, None, :]
            best = np.take_along_axis(cand, (dx * dx + dy * dy).argmin(axis=2), axis=1)
            result[pr, pc] = best  # pixels past the image edge land in the padding
    rest = np.flatnonzero(~complete)
    if len(rest):
        pr = (rows[rest, None] + dr).ravel()
        pc = (cols[rest, None] + dc).ravel()
        _, near = tree.query(np.column_stack([(pc + 0.5) * scale, (pr + 0.5) * scale]), workers=island_threads())
        result[pr, pc] = near


def texture_cells(island, options) -> np.ndarray:
    """:func:`cell_of_pixel` at the texture's size, computed once per export (keyed by the frozen
    :class:`TextureOptions`): (size, size) int32, read-only."""
    texture = options.spec(TextureOptions) if not isinstance(options, TextureOptions) else options

    def compute() -> np.ndarray:
        cells = cell_of_pixel(island, texture.texture_size)
        cells.flags.writeable = False
        return cells

    return memoized(island, ("cell_of_pixel", texture), compute)
