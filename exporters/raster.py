"""Pixel grids over the canvas: which cell each pixel shows, and the biome texture built from that."""
from __future__ import annotations

import io

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

from islandkit.biomes import FRESHWATER_COLOR, hex_to_rgb

__all__ = ["pixel_centres", "cell_of_pixel", "biome_texture", "png_bytes"]


def pixel_centres(island, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Canvas x and y of the centres of ``size`` pixels along one axis: two (size,) float64."""
    coords = (np.arange(size) + 0.5) * (island.canvas_size / size)
    return coords, coords


def cell_of_pixel(island, size: int) -> np.ndarray:
    """The cell every pixel of a ``size`` x ``size`` image of the canvas lies in.

    The cells are the Voronoi cells of the sites, so a pixel's cell is simply its nearest site:
    one KD-tree query over all pixel centres, no polygon filling, no gaps at borders.

    Returns
    -------
    cell_of_pixel : (size, size) int32, row = y (down), column = x
    """
    xs, ys = pixel_centres(island, size)
    gx, gy = np.meshgrid(xs, ys)
    tree = cKDTree(island.sites)
    _, idx = tree.query(np.column_stack([gx.ravel(), gy.ravel()]), workers=-1)
    return idx.astype(np.int32).reshape(size, size)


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
