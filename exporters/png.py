"""The ``png`` format: biome texture, 16-bit heightmap and RGBA biome masks (splat maps) of an island.

Files, for ``name``:

- ``NAME.png``: 8-bit RGB, ``texture_size`` square. Pixel (0, 0) is canvas (0, 0), x right, y down;
  every pixel shows the biome colour of the cell its centre lies in.
- ``NAME.height.png``: 16-bit grayscale, ``heightmap_size`` (2**k + 1) square, Unity style: the
  corner pixels sit on the canvas corners, so pixel (row i, column j) samples canvas
  ``(j * S / (N - 1), i * S / (N - 1))`` (row 0 is canvas y = 0, as in the texture). Heights are in
  metres (:func:`exporters.heights.elevation_to_metres`), interpolated linearly across the Delaunay
  triangles of the cell sites, and mapped linearly so that the deepest cell is 0 and the highest
  65535. The tEXt chunks ``islandkit:height_min_m``, ``islandkit:height_max_m`` and
  ``islandkit:sea_level_value`` record that mapping (:func:`heightmap_mapping` gives the same dict).
- ``NAME.masks0.png``, ``NAME.masks1.png``: 8-bit RGBA at ``texture_size``; file k holds the weights
  of biomes 4k .. 4k + 3 in its R, G, B, A channels (biome id order: ocean, desert, grassland,
  temperate forest | alpine, snow, bare rock, unused = 0). At every pixel the weights of all files
  sum to exactly 255.

Every file carries tEXt chunks with the seed, the full config and the islandkit version.
"""
from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay

import islandkit

from ._memo import memoized
from .heights import elevation_to_metres
from .raster import biome_texture, cell_of_pixel, png_bytes

__all__ = [
    "write",
    "texture_png",
    "texture_cells",
    "heightmap",
    "heightmap_mapping",
    "heightmap_metres",
    "biome_masks",
    "mask_channel_names",
    "provenance_text",
    "MASK_KERNEL",
]

#: Blur applied to each biome's one-hot map to soften the masks: the 5 x 5 binomial kernel
#: (a Gaussian of sigma 1 px) with its centre lowered by one, so its weights sum to exactly 255 and
#: the blended weights of all biomes add up to 255 at every pixel without any rounding.
MASK_KERNEL = np.outer([1, 4, 6, 4, 1], [1, 4, 6, 4, 1])
MASK_KERNEL[2, 2] -= 1
_CHANNELS = 4
_MAX_VALUE = 65535
_ROWS_PER_BAND = 256



def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write NAME.png, NAME.height.png and NAME.masks<k>.png into ``folder``; return their paths."""
    folder = Path(folder)
    base = provenance_text(island)

    def height_png() -> bytes:
        values, mapping = heightmap(island, options)
        return png_bytes(values, {**base, **_mapping_text(mapping)})

    # The heightmap shares nothing with the texture and masks, and its interpolation, like zlib
    # compression, runs mostly outside the GIL: on the second core it costs little wall time.
    with ThreadPoolExecutor(max_workers=2) as pool:
        height = pool.submit(height_png)
        paths = [_write(folder / f"{name}.png", texture_png(island, options))]
        masks = biome_masks(island, cells=texture_cells(island, options.texture_size))
        names = mask_channel_names(island)
        encoded = []
        for k in range(masks.shape[0]):
            channels = " ".join(f"{c}={names[k * _CHANNELS + i]}" for i, c in enumerate("RGBA"))
            mask_text = {**base, "islandkit:image": "biome weights, summing to 255 over all mask files",
                         "islandkit:mask_channels": channels}
            encoded.append(pool.submit(png_bytes, masks[k], mask_text))
        paths.append(_write(folder / f"{name}.height.png", height.result()))
        paths += [_write(folder / f"{name}.masks{k}.png", e.result()) for k, e in enumerate(encoded)]
    return paths


def texture_cells(island, size: int) -> np.ndarray:
    """:func:`exporters.raster.cell_of_pixel` at ``size``, computed once per export: (size, size) int32."""
    def compute() -> np.ndarray:
        cells = cell_of_pixel(island, size)
        cells.flags.writeable = False
        return cells

    return memoized(island, ("cell_of_pixel", size), compute)


def _texture_key(options) -> tuple:
    return ("texture_png", options.texture_size, options.outline, options.show_freshwater)


def texture_png(island, options) -> bytes:
    """The encoded biome texture, as ``NAME.png`` holds it and the glTF and USD assets embed it.

    Computed once per export, with the provenance text chunks, the outline and freshwater options.
    """
    return memoized(island, _texture_key(options), lambda: _texture_png(island, options))


def _texture_png(island, options) -> bytes:
    size = options.texture_size
    texture = biome_texture(island, size, outline=options.outline,
                            show_freshwater=options.show_freshwater, cells=texture_cells(island, size))
    text = {**provenance_text(island),
            "islandkit:image": "biome texture; pixel (0, 0) = canvas (0, 0), x right, y down",
            "islandkit:outline": str(options.outline).lower(),
            "islandkit:show_freshwater": str(options.show_freshwater).lower()}
    return png_bytes(texture, text)


def provenance_text(island) -> dict[str, str]:
    """tEXt chunks every file carries: seed, full config (sorted-key JSON) and islandkit version."""
    return {
        "Software": f"islandkit {islandkit.__version__}",
        "islandkit:version": islandkit.__version__,
        "islandkit:seed": str(island.seed),
        "islandkit:config": json.dumps(island.config.to_dict(), sort_keys=True, separators=(",", ":")),
    }


# -- heightmap --------------------------------------------------------------------------------------


def heightmap_metres(island, size: int, options) -> np.ndarray:
    """Height in metres at every heightmap pixel, linear across the Delaunay triangles of the sites.

    Sites near the canvas border are mirrored across it (and across both edges near a corner), so
    the triangulation covers the whole canvas and the surface meets the border flat instead of
    being cut by the convex hull. The mirror band is at least three cell spacings and always reaches
    the site nearest each canvas corner, which makes the corners (and so the canvas) lie inside the
    hull of sites and mirrors.

    Returns
    -------
    metres : (size, size) float64; row i, column j is canvas (j * S / (size - 1), i * S / (size - 1))
    """
    sites = np.asarray(island.sites, dtype=np.float64)
    metres = elevation_to_metres(island.elevation, options)
    canvas = float(island.canvas_size)
    corners = np.array([[0.0, 0.0], [canvas, 0.0], [0.0, canvas], [canvas, canvas]])
    corner_reach = np.abs(sites[None, :, :] - corners[:, None, :]).max(axis=2).min(axis=1).max()
    band = max(3.0 * canvas / np.sqrt(len(sites)), float(corner_reach) * (1.0 + 1e-9))

    points, values = [sites], [metres]
    x, y = sites[:, 0], sites[:, 1]
    near = {"x0": (x > 0) & (x < band), "x1": (x < canvas) & (x > canvas - band),
            "y0": (y > 0) & (y < band), "y1": (y < canvas) & (y > canvas - band)}
    mirrored_x = {"x0": -x, "x1": 2.0 * canvas - x}
    mirrored_y = {"y0": -y, "y1": 2.0 * canvas - y}
    for kx in (None, "x0", "x1"):
        for ky in (None, "y0", "y1"):
            if kx is None and ky is None:
                continue
            sel = np.ones(len(sites), dtype=bool)
            if kx is not None:
                sel &= near[kx]
            if ky is not None:
                sel &= near[ky]
            mx = x[sel] if kx is None else mirrored_x[kx][sel]
            my = y[sel] if ky is None else mirrored_y[ky][sel]
            points.append(np.column_stack([mx, my]))
            values.append(metres[sel])
    points = np.concatenate(points)
    values = np.concatenate(values)

    axis = np.arange(size) * (canvas / (size - 1))
    axis[-1] = canvas  # exactly on the corner, not a rounding error inside or outside it
    surface = LinearNDInterpolator(Delaunay(points), values)
    grid = np.empty((size, size))
    # Row bands keep the query arrays small (a 4097 map queried at once needs ~0.7 GB).
    for lo in range(0, size, _ROWS_PER_BAND):
        gx, gy = np.meshgrid(axis, axis[lo : lo + _ROWS_PER_BAND])
        grid[lo : lo + _ROWS_PER_BAND] = surface(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    # The hull contains the canvas, so no NaN should remain; if rounding leaves one on the edge,
    # the nearest cell's height is the honest value there.
    missing = np.isnan(grid)
    if missing.any():
        from scipy.spatial import cKDTree

        rows, cols = np.nonzero(missing)
        _, idx = cKDTree(sites).query(np.column_stack([axis[cols], axis[rows]]))
        grid[missing] = metres[idx]
    # A linear interpolant stays within its data; clipping only removes rounding (-37.50000000000001).
    return np.clip(grid, metres.min(), metres.max(), out=grid)


def heightmap(island, options) -> tuple[np.ndarray, dict]:
    """The 16-bit heightmap and its mapping to metres (:func:`heightmap_mapping`).

    Returns
    -------
    values : (N, N) uint16, N = ``options.heightmap_size``
    mapping : dict, as :func:`heightmap_mapping`
    """
    mapping = heightmap_mapping(island, options)
    size = options.heightmap_size
    grid = heightmap_metres(island, size, options)
    if mapping["metres_per_value"] > 0.0:
        scaled = np.subtract(grid, mapping["height_min_m"], out=grid)  # in place: 134 MB at 4097
        scaled /= mapping["metres_per_value"]
        values = np.clip(np.rint(scaled, out=scaled), 0, _MAX_VALUE, out=scaled).astype(np.uint16)
    else:
        values = np.zeros((size, size), dtype=np.uint16)
    return values, mapping


def heightmap_mapping(island, options) -> dict:
    """How the heightmap's 16-bit values map to metres, as recorded in its tEXt chunks.

    Value 0 is the deepest sea floor and 65535 the highest peak of the island's cells (the heights
    the 3D mesh uses too); the heightmap interpolates linearly between cell sites, so its pixels
    stay within that range. The mapping depends on the cells only, not on the heightmap's size.

    Keys: ``size``, ``bit_depth``, ``height_min_m`` (value 0), ``height_max_m`` (value 65535),
    ``metres_per_value``, ``sea_level_value`` (the value of 0 m, rounded; it lies outside 0..65535
    when the island has no sea or no land, and is None for a flat map not at sea level),
    ``pixel_spacing`` (canvas units between pixel centres) and two descriptive strings.
    A flat island (an all-sea map on the flat -1 sea floor) has ``metres_per_value`` 0 and all pixels 0.
    """
    metres = elevation_to_metres(island.elevation, options)
    lo, hi = float(metres.min()), float(metres.max())
    span = hi - lo
    if span > 0.0:
        sea_level = int(round(-lo * _MAX_VALUE / span))
    else:
        sea_level = 0 if lo == 0.0 else None
    size = options.heightmap_size
    return {
        "file_suffix": ".height.png",
        "size": size,
        "bit_depth": 16,
        "height_min_m": lo,
        "height_max_m": hi,
        "metres_per_value": span / _MAX_VALUE,
        "sea_level_value": sea_level,
        "pixel_spacing": float(island.canvas_size) / (size - 1),
        "pixel_to_canvas": "row i, column j samples canvas (j * S / (N - 1), i * S / (N - 1)); "
                           "corner pixels are the canvas corners",
        "metres": "value * metres_per_value + height_min_m",
    }


def _mapping_text(mapping: dict) -> dict[str, str]:
    sea = mapping["sea_level_value"]
    return {
        "islandkit:image": "16-bit heightmap; metres = value * metres_per_value + height_min_m",
        "islandkit:height_min_m": repr(mapping["height_min_m"]),
        "islandkit:height_max_m": repr(mapping["height_max_m"]),
        "islandkit:metres_per_value": repr(mapping["metres_per_value"]),
        "islandkit:sea_level_value": "none" if sea is None else str(sea),
        "islandkit:pixel_to_canvas": mapping["pixel_to_canvas"],
    }


# -- masks ------------------------------------------------------------------------------------------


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


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path.resolve()
