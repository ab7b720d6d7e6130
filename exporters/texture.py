"""The biome texture and its splat masks: which cell each pixel shows, its colour, and the per-biome weights.

Shared by the formats that write or embed the texture (png, gltf, usd, usdz): each asks for
:func:`texture_png` and the export computes it once (:func:`islandkit.formats.memoized`, keyed by
the frozen :class:`TextureOptions` and :class:`PaletteOptions`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit import provenance
from islandkit.biomes import palette
from islandkit.formats import shared
from islandkit.options import OptionSpec, option
from . import pngfile
from .heights import UnitsOptions
from .raster import (MAX_TEXTURE_SIZE, MIN_TEXTURE_SIZE, TextureOptions, cell_of_pixel, cell_of_pixel_bruteforce,
                     pixel_centres, texture_cells)
from .water import WaterOptions, lake_colors, paint_water

__all__ = ["TextureOptions", "PaletteOptions", "pixel_centres", "cell_of_pixel", "cell_of_pixel_bruteforce",
           "texture_cells", "cell_colors", "biome_texture", "texture_png", "png_bytes", "biome_masks",
           "mask_channel_names", "shallow_sea", "blend_cell_borders", "blend_width", "SHALLOW_COLOR", "MASK_KERNEL", "MIN_TEXTURE_SIZE", "MAX_TEXTURE_SIZE"]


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
        _darken_borders(rgb, cells)
    return rgb


def _darken_borders(rgb: np.ndarray, cells: np.ndarray) -> None:
    """Darken, in place, every pixel whose right or lower neighbour is another cell."""
    # One pixel wide, darkened rather than black so the borders stay quiet (the seed asks that
    # edges not dominate).
    border = np.zeros(cells.shape, dtype=bool)
    border[:, :-1] |= cells[:, :-1] != cells[:, 1:]
    border[:-1, :] |= cells[:-1, :] != cells[1:, :]
    rgb[border] = (rgb[border].astype(np.uint16) * 3 // 4).astype(np.uint8)


def texture_png(island, options) -> bytes:
    """The encoded biome texture, as ``NAME.png`` holds it and the glTF and USD assets embed it.

    Computed once per export (keyed by the frozen texture and palette options), with the
    provenance text chunks.
    """
    return shared(island, "texture_png", _texture_png, options,
                  (TextureOptions, PaletteOptions, WaterOptions, UnitsOptions))


def blend_width(texture_size: int, texture_blend: float) -> float:
    """The blend's half-width in pixels of a ``texture_size`` texture: ``texture_blend`` is given
    for a 2048 px texture, so the blend covers the same share of the canvas at every size."""
    return float(texture_blend) * texture_size / 2048.0


def blend_cell_borders(island, rgb: np.ndarray, cells: np.ndarray, colors: np.ndarray, width: float) -> np.ndarray:
    """The one-colour-per-cell texture ``rgb`` with its colours blended across cell borders.

    Every pixel mixes its cell's colour with the colours of the cell sites linear across their
    Delaunay triangles (each site carries its cell's colour, mapgen4's smooth colouring):
    ``(1 - t) * own + t * linear``, where ``t`` is 1 on a cell border and falls to 0 at ``width``
    pixels from it (the chessboard distance transform of the border pixels). The linear colours are
    continuous and ``t`` is 1 on both sides of every border, so no polygon edge is left; the
    width is capped per cell at the distance from its site to its border, so the pixel of every
    site keeps the cell's exact colour. Only borders between different colours count: inside one
    colour there is nothing to blend.

    Parameters
    ----------
    rgb : (size, size, 3) uint8, ``colors[cells]`` (outline and all)
    cells : (size, size) int32, :func:`cell_of_pixel`
    colors : (n, 3) uint8, the colour of every cell
    width : blend half-width in pixels, > 0

    Returns
    -------
    rgb : (size, size, 3) uint8, a new array
    """
    from .heightmap import surface_triangulation

    size = cells.shape[0]
    # Borders between cells of different colours: a border inside one colour has nothing to
    # blend (and blending it with a third cell's colour would draw the polygon, not hide it).
    key = _colour_key(np.asarray(colors))[cells]
    border = np.zeros(cells.shape, dtype=bool)
    across = key[:, :-1] != key[:, 1:]
    border[:, :-1] |= across
    border[:, 1:] |= across
    across = key[:-1, :] != key[1:, :]
    border[:-1, :] |= across
    border[1:, :] |= across
    if not border.any():
        return rgb.copy()
    # Chessboard distance to the nearest border pixel: like the Euclidean one it changes by at
    # most 1 between neighbouring pixels (so t by at most 1 / width). Only distances below the
    # width matter (t is 0 from there on), so they are counted up to ceil(width) only.
    limit = int(np.ceil(width))
    distance = _chessboard_distance(border, limit)
    # Cap each cell's width at its site pixel's distance to the border: t = 0 there.
    site_px = np.clip((np.asarray(island.sites, dtype=np.float64) * (size / island.canvas_size)).astype(np.int64),
                      0, size - 1)
    own = cells[site_px[:, 1], site_px[:, 0]] == np.arange(island.n_cells)
    cap = np.full(island.n_cells, float(width))
    cap[own] = np.minimum(cap[own], distance[site_px[own, 1], site_px[own, 0]])
    cap = np.maximum(cap, 1e-9)
    # t = clip(1 - distance / cap, 0, 1), computed where it can be above 0 (distance < limit, as
    # cap <= width <= limit), in ascending pixel order: only those pixels change, a few per cent.
    candidates = np.flatnonzero(distance.reshape(-1) < limit)
    t = np.clip(1.0 - distance.reshape(-1)[candidates] / cap[cells.reshape(-1)[candidates]], 0.0, 1.0)
    keep = t > 0.0
    near_flat, t = candidates[keep], t[keep]
    near = np.divmod(near_flat, size)
    out = rgb.copy()
    axis = (np.arange(size) + 0.5) * (island.canvas_size / size)
    surface = surface_triangulation(island)
    weights = surface.weights(axis, axis, only=near_flat)  # the triangle of each changing pixel
    which, l1, l2 = weights.which, weights.l1, weights.l2
    tri = weights.triangles[which]
    site_colors = np.asarray(colors, dtype=np.float64)[surface.point_cell]
    tn = t[:, None]
    linear = (site_colors[tri[:, 0]] * (1.0 - l1 - l2)[:, None] + site_colors[tri[:, 1]] * l1[:, None]
              + site_colors[tri[:, 2]] * l2[:, None])
    mixed = rgb[near].astype(np.float64) * (1.0 - tn) + linear * tn
    out[near] = np.clip(np.rint(mixed), 0, 255).astype(np.uint8)
    return out


#: Widths up to this many pixels count the chessboard distance by dilation; wider ones use scipy's transform.
_DILATE_UP_TO = 8


def _chessboard_distance(border: np.ndarray, limit: int) -> np.ndarray:
    """Chessboard distance of every pixel to the nearest ``border`` pixel, counted up to ``limit``:
    (h, w) integers, exact below ``limit`` and ``limit`` (or the true distance) from there on."""
    if limit > _DILATE_UP_TO:
        from scipy.ndimage import distance_transform_cdt

        return distance_transform_cdt(~border, metric="chessboard")
    distance = np.full(border.shape, limit, dtype=np.uint8)
    reached = border.copy()
    distance[reached] = 0
    for d in range(1, limit):
        # One 3 x 3 dilation: what lies within chessboard distance d of the border.
        grown = reached.copy()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        rows = grown.copy()
        grown[1:, :] |= rows[:-1, :]
        grown[:-1, :] |= rows[1:, :]
        distance[grown & ~reached] = d
        reached = grown
    return distance


def _colour_key(colors: np.ndarray) -> np.ndarray:
    """(n,) int64: one integer per distinct (r, g, b) of ``colors`` ((n, 3) uint8)."""
    c = colors.astype(np.int64)
    return (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]


def _texture_png(island, options) -> bytes:
    texture, colours = options.spec(TextureOptions), options.spec(PaletteOptions)
    size = texture.texture_size
    cells = texture_cells(island, texture)
    width = blend_width(size, texture.texture_blend)
    if width > 0.0:
        # Lakes are cells too: blended with their shores like any other colour, so only the
        # rivers are painted over afterwards.
        base = cell_colors(island, colours.show_freshwater)
        if texture.shallow_water > 0.0:
            base = shallow_sea(island, texture.shallow_water, base)
        colors = lake_colors(island, base, options)
        rgb = colors[cells]
        if texture.outline:
            _darken_borders(rgb, cells)
        rgb = blend_cell_borders(island, rgb, cells, colors, width)
        painted = paint_water(rgb, island, options, lakes=False)
        water = painted is not rgb or colors is not base
    else:
        rgb = biome_texture(island, size, outline=texture.outline, show_freshwater=colours.show_freshwater,
                            cells=cells, shallow_water=texture.shallow_water)
        painted = paint_water(rgb, island, options)  # the same array when there is no water to paint
        water = painted is not rgb
    text = {**provenance.text_chunks(island),
            "islandkit:image": "biome texture; pixel (0, 0) = canvas (0, 0), x right, y down",
            "islandkit:outline": str(texture.outline).lower(),
            "islandkit:show_freshwater": str(colours.show_freshwater).lower(),
            **({"islandkit:shallow_water": f"{texture.shallow_water:g}"} if texture.shallow_water > 0 else {}),
            **({"islandkit:texture_blend_px": f"{width:g}"} if width > 0 else {}),
            **({"islandkit:water": "rivers and lakes painted"} if water else {})}
    return png_bytes(painted, text)


def png_bytes(image: np.ndarray, text: dict[str, str] | None = None, *, level: int = pngfile.RUNS_LEVEL,
              strategy: int = pngfile.RUNS) -> bytes:
    """Encode an array as PNG, deterministically (no timestamps), with optional text chunks
    (:func:`exporters.pngfile.encode_png`; the default suits images of flat areas).

    ``image`` is (h, w, 3|4) uint8, (h, w) uint8, or (h, w) uint16 (16-bit grayscale).
    """
    if image.dtype not in (np.uint8, np.uint16) or (image.dtype == np.uint16 and image.ndim != 2):
        raise ValueError(f"png_bytes: cannot encode a {image.shape} {image.dtype} array")
    return pngfile.encode_png(image, text, level=level, strategy=strategy)


def _biome_boxes(island, size: int, present: np.ndarray) -> dict[int, tuple[int, int, int, int]]:
    """Pixel rows [r0, r1) and columns [c0, c1) that hold every pixel of each biome, from the
    polygons of its cells (a pixel lies in its cell's polygon; one pixel of slack for rounding)."""
    corners = np.asarray(island.corners, dtype=np.float64) * (size / island.canvas_size) - 0.5
    offsets = np.asarray(island.polygon_offsets)
    ring = corners[np.asarray(island.polygon_corners)]
    lo = np.minimum.reduceat(ring, offsets[:-1], axis=0)  # (n, 2): x, y of each cell's box
    hi = np.maximum.reduceat(ring, offsets[:-1], axis=0)
    biome = np.asarray(island.biome)
    boxes = {}
    for b in present.tolist():
        mine = biome == b
        (x0, y0), (x1, y1) = lo[mine].min(axis=0), hi[mine].max(axis=0)
        boxes[b] = (int(np.clip(np.floor(y0) - 1, 0, size)), int(np.clip(np.ceil(y1) + 2, 0, size)),
                    int(np.clip(np.floor(x0) - 1, 0, size)), int(np.clip(np.ceil(x1) + 2, 0, size)))
    return boxes


def _blur_5x5(onehot: np.ndarray) -> np.ndarray:
    """:data:`MASK_KERNEL` over ``onehot`` ((h + 4, w + 4) uint8, 0 or 1): (h, w) uint8, the valid part.

    Separable 1 4 6 4 1 taps, then the centre lowered by one; uint8 arithmetic wraps modulo 256,
    which leaves the result exact because the true result is at most 255."""
    h, w = onehot.shape[0] - 4, onehot.shape[1] - 4
    rows = onehot[:, 0:w] + onehot[:, 4 : w + 4]
    rows += (onehot[:, 1 : w + 1] + onehot[:, 3 : w + 3]) * np.uint8(4)
    rows += onehot[:, 2 : w + 2] * np.uint8(6)
    out = rows[0:h] + rows[4 : h + 4]
    out += (rows[1 : h + 1] + rows[3 : h + 3]) * np.uint8(4)
    out += rows[2 : h + 2] * np.uint8(6)
    out -= onehot[2 : h + 2, 2 : w + 2]
    return out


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
    # A biome's weight is 0 farther than 2 px from its bounding box, so each is blurred over that
    # box only; the biome whose box is largest (the sea, mostly) is 255 minus all the others, as
    # the weights sum to exactly 255. uint8 arithmetic wraps, and every true sum here is 0..255
    # (the row sums at most 16), so the wrapped results are the exact weights.
    boxes = {}
    for b, (r0, r1, c0, c1) in _biome_boxes(island, size, present).items():
        boxes[b] = (max(r0 - 2, 0), min(r1 + 2, size), max(c0 - 2, 0), min(c1 + 2, size))  # the blur's reach
    rest = max(present.tolist(), key=lambda b: ((boxes[b][1] - boxes[b][0]) * (boxes[b][3] - boxes[b][2]), -b))
    others = np.zeros((size, size), dtype=np.uint8)
    for b in present.tolist():
        if b == rest:
            continue
        r0, r1, c0, c1 = boxes[b]
        onehot = (padded[r0 : r1 + 4, c0 : c1 + 4] == b).view(np.uint8)  # padded rows r0 .. r1 + 3
        blurred = _blur_5x5(onehot)
        masks[b // _CHANNELS, r0:r1, c0:c1, b % _CHANNELS] = blurred
        others[r0:r1, c0:c1] += blurred
    masks[rest // _CHANNELS, :, :, rest % _CHANNELS] = np.uint8(255) - others
    return masks
