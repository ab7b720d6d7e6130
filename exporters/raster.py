"""Pixel grids over the canvas: which cell each pixel shows, and the biome texture built from that."""
from __future__ import annotations

import io

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

from islandkit.biomes import FRESHWATER_COLOR, hex_to_rgb

__all__ = ["pixel_centres", "cell_of_pixel", "cell_of_pixel_bruteforce", "biome_texture", "png_bytes"]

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
    _, idx = cKDTree(island.sites).query(np.column_stack([gx.ravel(), gy.ravel()]), workers=-1)
    return idx.astype(np.int32).reshape(size, size)


def cell_of_pixel(island, size: int, *, block: int | None = None) -> np.ndarray:
    """The cell every pixel of a ``size`` x ``size`` image of the canvas lies in.

    The cells are the Voronoi cells of the sites, so a pixel's cell is its nearest site. Querying
    every pixel is exact but slow (about 1 s for 2048 px), and almost all of those queries land deep
    inside a cell. So the image is cut into square blocks, and only blocks that may straddle a cell
    border are split in four and tested again, down to single pixels.

    A block whose pixel centres lie within ``r`` of its centre ``c`` is uniform if ``d2 - d1 > 2r``,
    where ``d1`` and ``d2`` are the distances from ``c`` to its nearest and second-nearest sites:
    for every pixel ``p`` of the block, ``|p - s1| <= d1 + r < d2 - r <= |p - s|`` for every other
    site ``s`` (triangle inequality), so ``s1`` is the strictly nearest site of every pixel. A small
    margin keeps that strict under floating-point rounding, so the result equals the per-pixel
    query exactly (:func:`cell_of_pixel_bruteforce`; the tests compare them).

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
        # About a quarter of the cell spacing: big enough to skip most pixels, small enough that
        # most first blocks are already uniform.
        spacing_px = size / np.sqrt(n)
        block = 1 << int(np.clip(np.floor(np.log2(max(spacing_px / 4.0, 1.0))), 0, np.log2(_MAX_BLOCK)))
    if block < 1 or block & (block - 1):
        raise ValueError(f"block = {block}: must be a power of two")
    tree = cKDTree(island.sites)
    scale = island.canvas_size / size
    margin = 1e-9 * island.canvas_size
    # Padded to whole first blocks, so every block at every level is a full b x b view.
    padded = -(-size // block) * block
    result = np.empty((padded, padded), dtype=np.int32)

    # Blocks of the current level as the (row, column) of their top-left pixel.
    starts = np.arange(0, size, block)
    rows, cols = (a.ravel() for a in np.meshgrid(starts, starts, indexing="ij"))
    b = block
    while b > 1:
        # Pixel-centre extent of each block; blocks on the last row/column may be cut short.
        r_hi = np.minimum(rows + b, size) - 1
        c_hi = np.minimum(cols + b, size) - 1
        cy = ((rows + r_hi) * 0.5 + 0.5) * scale
        cx = ((cols + c_hi) * 0.5 + 0.5) * scale
        radius = 0.5 * scale * np.hypot(r_hi - rows, c_hi - cols)
        dist, idx = tree.query(np.column_stack([cx, cy]), k=2, workers=-1)
        uniform = dist[:, 1] - dist[:, 0] > 2.0 * radius + margin
        tiles = result.reshape(padded // b, b, padded // b, b)
        tiles[rows[uniform] // b, :, cols[uniform] // b, :] = idx[uniform, 0, None, None]
        rows, cols = rows[~uniform], cols[~uniform]
        half = b // 2
        rows = np.concatenate([rows, rows, rows + half, rows + half])
        cols = np.concatenate([cols, cols + half, cols, cols + half])
        keep = (rows < size) & (cols < size)
        rows, cols, b = rows[keep], cols[keep], half
    if len(rows):
        _, idx = tree.query(np.column_stack([(cols + 0.5) * scale, (rows + 0.5) * scale]), workers=-1)
        result[rows, cols] = idx
    return np.ascontiguousarray(result[:size, :size])


def biome_texture(island, size: int, *, outline: bool = False, show_freshwater: bool = False,
                  cells: np.ndarray | None = None) -> np.ndarray:
    """The biome texture: every pixel in its cell's biome colour.

    Parameters
    ----------
    cells : (size, size) int32, optional
        A :func:`cell_of_pixel` grid already computed for this size.

    Returns
    -------
    rgb : (size, size, 3) uint8
    """
    if cells is None:
        cells = cell_of_pixel(island, size)
    palette = np.array([hex_to_rgb(c) for c in island.biome_colors], dtype=np.uint8)
    cell_rgb = palette[island.biome]
    if show_freshwater:
        cell_rgb = cell_rgb.copy()
        cell_rgb[island.is_freshwater] = hex_to_rgb(FRESHWATER_COLOR)
    rgb = cell_rgb[cells]
    if outline:
        # A pixel whose right or lower neighbour is another cell is on a border: one pixel wide,
        # darkened rather than black so the borders stay quiet (the seed asks that edges not dominate).
        border = np.zeros(cells.shape, dtype=bool)
        border[:, :-1] |= cells[:, :-1] != cells[:, 1:]
        border[:-1, :] |= cells[:-1, :] != cells[1:, :]
        rgb = rgb.copy()
        rgb[border] = (rgb[border].astype(np.uint16) * 3 // 4).astype(np.uint8)
    return rgb


def png_bytes(image: np.ndarray, text: dict[str, str] | None = None) -> bytes:
    """Encode an array as PNG, deterministically (no timestamps), with optional tEXt chunks.

    ``image`` is (h, w, 3|4) uint8, (h, w) uint8, or (h, w) uint16 (16-bit grayscale).
    """
    from PIL import PngImagePlugin

    if image.dtype == np.uint16:
        pil = Image.fromarray(image, mode="I;16")
    else:
        pil = Image.fromarray(image)
    info = PngImagePlugin.PngInfo()
    for key, value in (text or {}).items():
        info.add_text(key, value)
    buf = io.BytesIO()
    pil.save(buf, format="PNG", pnginfo=info, optimize=False, compress_level=6)
    return buf.getvalue()
