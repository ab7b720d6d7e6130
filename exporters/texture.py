"""The biome texture and its splat masks: which cell each pixel shows, its colour, and the per-biome weights.

Shared by the formats that write or embed the texture (png, gltf, usd, usdz): each asks for
:func:`texture_png` and the export computes it once (:func:`islandkit.formats.memoized`, keyed by
the frozen :class:`TextureOptions` and :class:`PaletteOptions`).
"""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit import provenance
from islandkit.biomes import palette
from islandkit.formats import memoized
from islandkit.options import OptionSpec, option
from islandkit.threads import island_threads

__all__ = ["TextureOptions", "PaletteOptions", "pixel_centres", "cell_of_pixel", "cell_of_pixel_bruteforce",
           "texture_cells", "cell_colors", "biome_texture", "texture_png", "png_bytes", "biome_masks",
           "mask_channel_names", "shallow_sea", "SHALLOW_COLOR", "MASK_KERNEL", "MIN_TEXTURE_SIZE", "MAX_TEXTURE_SIZE"]

MIN_TEXTURE_SIZE = 16
MAX_TEXTURE_SIZE = 16384


@dataclass(frozen=True)
class TextureOptions(OptionSpec):
    """The biome texture (and its masks)."""

    texture_size: int = option(2048, "side of the biome texture and masks in pixels",
                               low=MIN_TEXTURE_SIZE, high=MAX_TEXTURE_SIZE, metavar="PX")
    outline: bool = option(False, "draw thin cell borders on the texture")
    shallow_water: float = option(0.0, "paint sea cells within this distance of the coast (canvas units) "
                                  "in a lighter blue, fading to the ocean's; 0: off", low=0.0, high=1e7,
                                  metavar="DIST")


#: The colour of the shallowest sea (at the coast) in the ``shallow_water`` band; it fades to the
#: ocean's colour at ``shallow_water`` from the nearest land cell.
SHALLOW_COLOR = (90, 160, 200)


def shallow_sea(island, distance: float, colors: np.ndarray) -> np.ndarray:
    """``colors`` ((n, 3) uint8, one per cell) with the sea cells whose site lies within ``distance``
    of a land cell's site blended towards :data:`SHALLOW_COLOR`, linearly: all of it at distance 0,
    none at ``distance``. Land, and a map without land or sea, are left as they were."""
    land = np.asarray(island.is_land, dtype=bool)
    if distance <= 0.0 or not land.any() or land.all():
        return colors
    sites = np.asarray(island.sites, dtype=np.float64)
    sea = np.flatnonzero(~land)
    d, _ = cKDTree(sites[land]).query(sites[sea], distance_upper_bound=distance)
    near = np.isfinite(d)
    t = (1.0 - d[near] / distance)[:, None]
    out = colors.copy()
    idx = sea[near]
    blended = out[idx].astype(np.float64) * (1.0 - t) + np.array(SHALLOW_COLOR, dtype=np.float64) * t
    out[idx] = np.rint(blended).astype(np.uint8)
    return out


@dataclass(frozen=True)
class PaletteOptions(OptionSpec):
    """What colour a cell is painted in the texture and on the mesh."""

    show_freshwater: bool = option(False, "paint freshwater cells in their own colour", flag="--freshwater")


#: Blur applied to each biome's one-hot map to soften the masks: the 5 x 5 binomial kernel
#: (a Gaussian of sigma 1 px) with its centre lowered by one, so its weights sum to exactly 255 and
#: the blended weights of all biomes add up to 255 at every pixel without any rounding.
MASK_KERNEL = np.outer([1, 4, 6, 4, 1], [1, 4, 6, 4, 1])
MASK_KERNEL[2, 2] -= 1
_CHANNELS = 4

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


def cell_colors(island, show_freshwater: bool = False) -> np.ndarray:
    """The colour of every cell (:func:`islandkit.biomes.palette`): (n, 3) uint8, sRGB."""
    return palette(island.biome, island.is_freshwater, show_freshwater=show_freshwater)


def biome_texture(island, size: int, *, outline: bool = False, show_freshwater: bool = False,
                  cells: np.ndarray | None = None, shallow_water: float = 0.0) -> np.ndarray:
    """The biome texture: every pixel in its cell's colour (:func:`cell_colors`).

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
    colors = cell_colors(island, show_freshwater)
    if shallow_water > 0.0:
        colors = shallow_sea(island, shallow_water, colors)
    rgb = colors[cells]
    if outline:
        # A pixel whose right or lower neighbour is another cell is on a border: one pixel wide,
        # darkened rather than black so the borders stay quiet (the seed asks that edges not dominate).
        border = np.zeros(cells.shape, dtype=bool)
        border[:, :-1] |= cells[:, :-1] != cells[:, 1:]
        border[:-1, :] |= cells[:-1, :] != cells[1:, :]
        rgb[border] = (rgb[border].astype(np.uint16) * 3 // 4).astype(np.uint8)
    return rgb


def texture_cells(island, options) -> np.ndarray:
    """:func:`cell_of_pixel` at the texture's size, computed once per export (keyed by the frozen
    :class:`TextureOptions`): (size, size) int32, read-only."""
    texture = options.spec(TextureOptions) if not isinstance(options, TextureOptions) else options

    def compute() -> np.ndarray:
        cells = cell_of_pixel(island, texture.texture_size)
        cells.flags.writeable = False
        return cells

    return memoized(island, ("cell_of_pixel", texture), compute)


def texture_png(island, options) -> bytes:
    """The encoded biome texture, as ``NAME.png`` holds it and the glTF and USD assets embed it.

    Computed once per export (keyed by the frozen texture and palette options), with the
    provenance text chunks.
    """
    from .water import WaterOptions

    texture, colours, water = (options.spec(c) for c in (TextureOptions, PaletteOptions, WaterOptions))
    return memoized(island, ("texture_png", texture, colours, water),
                    lambda: _texture_png(island, texture, colours, options))


def _texture_png(island, texture: TextureOptions, colours: PaletteOptions, options) -> bytes:
    from .water import paint_water  # the water layer paints over the cells (it reads texture_cells)

    size = texture.texture_size
    rgb = biome_texture(island, size, outline=texture.outline, show_freshwater=colours.show_freshwater,
                        cells=texture_cells(island, texture), shallow_water=texture.shallow_water)
    painted = paint_water(rgb, island, options)  # the same array when there is no water to paint
    text = {**provenance.text_chunks(island),
            "islandkit:image": "biome texture; pixel (0, 0) = canvas (0, 0), x right, y down",
            "islandkit:outline": str(texture.outline).lower(),
            "islandkit:show_freshwater": str(colours.show_freshwater).lower(),
            **({"islandkit:shallow_water": f"{texture.shallow_water:g}"} if texture.shallow_water > 0 else {}),
            **({"islandkit:water": "rivers and lakes painted"} if painted is not rgb else {})}
    return png_bytes(painted, text)


def png_bytes(image: np.ndarray, text: dict[str, str] | None = None) -> bytes:
    """Encode an array as PNG, deterministically (no timestamps), with optional tEXt chunks.

    ``image`` is (h, w, 3|4) uint8, (h, w) uint8, or (h, w) uint16 (16-bit grayscale).
    """
    from PIL import Image, PngImagePlugin

    if image.dtype not in (np.uint8, np.uint16) or (image.dtype == np.uint16 and image.ndim != 2):
        raise ValueError(f"png_bytes: cannot encode a {image.shape} {image.dtype} array")
    # Pillow picks the mode from the dtype and shape (uint16 2-D -> "I;16", written as 16-bit gray);
    # its ``mode=`` argument is deprecated and rejects uint16 in Pillow 13.
    pil = Image.fromarray(np.ascontiguousarray(image))
    info = PngImagePlugin.PngInfo()
    for key, value in (text or {}).items():
        info.add_text(key, value)
    buf = io.BytesIO()
    pil.save(buf, format="PNG", pnginfo=info, optimize=False, compress_level=6)
    return buf.getvalue()


def mask_channel_names(island) -> list[str]:
    """Biome name of every mask channel, file by file (R, G, B, A), ``"unused"`` past the last biome."""
    names = list(island.biome_names)
    n_files = -(-len(names) // _CHANNELS)
    return names + ["unused"] * (n_files * _CHANNELS - len(names))


def biome_masks(island, size: int | None = None, *, cells: np.ndarray | None = None) -> np.ndarray:
    """Per-biome weights at every texture pixel, 4 biomes per RGBA image.

    Each biome's one-hot map (1 where the pixel's cell has that biome) is blurred with
    :data:`MASK_KERNEL` (edges replicated), which blends the weights over about two pixels on
    either side of a biome border; cell borders inside one biome leave no trace. Because the
    kernel sums to 255, the weights are integers summing to exactly 255 at every pixel.

    Parameters
    ----------
    size : side in pixels; or give ``cells``, a :func:`cell_of_pixel` grid
    cells : (size, size) int32, optional

    Returns
    -------
    masks : (n_files, size, size, 4) uint8; file k, channel c is biome ``4k + c``
    """
    if cells is None:
        cells = cell_of_pixel(island, size)
    size = cells.shape[0]
    n_biomes = len(island.biome_names)
    n_files = -(-n_biomes // _CHANNELS)
    biome_px = np.asarray(island.biome, dtype=np.uint8)[cells]
    padded = np.pad(biome_px, 2, mode="edge")
    present = np.flatnonzero(np.bincount(biome_px.ravel(), minlength=n_biomes))
    masks = np.zeros((n_files, size, size, _CHANNELS), dtype=np.uint8)
    taps = np.array([1, 4, 6, 4, 1], dtype=np.uint16)
    for b in present.tolist():
        onehot = (padded == b).astype(np.uint16)
        rows = sum(int(w) * onehot[:, k : k + size] for k, w in enumerate(taps))  # (size + 4, size)
        blurred = sum(int(w) * rows[k : k + size, :] for k, w in enumerate(taps))  # (size, size), <= 256
        blurred -= onehot[2:-2, 2:-2]  # the centre tap is 35, not 36
        masks[b // _CHANNELS, :, :, b % _CHANNELS] = blurred
    return masks
