"""The ``png`` format: biome texture, 16-bit heightmap and RGBA biome masks (splat maps) of an island.

Files, for ``name``:

- ``NAME.png``: 8-bit RGB, ``texture_size`` square. Pixel (0, 0) is canvas (0, 0), x right, y down;
  every pixel shows the colour of the cell its centre lies in (:mod:`exporters.texture`).
- ``NAME.height.png``: 16-bit grayscale, ``heightmap_size`` (2**k + 1) square, Unity style (the
  grid and its mapping are :mod:`exporters.heightmap`'s). The tEXt chunks
  ``islandkit:height_min_m``, ``islandkit:height_max_m``, ``islandkit:metres_per_value`` and
  ``islandkit:sea_level_value`` record the mapping.
- with ``heightmap_format`` r16 / exr / exr16 (a comma list; default png16 alone): ``NAME.height.r16``
  (the same values as little-endian 16-bit RAW) and ``NAME.height.exr`` (32-bit float metres, or
  with exr16 16-bit half float metres),
  described by ``NAME.height.json`` (:mod:`exporters.heightfiles`). These files depend on the
  option, so they are not among the format's declared suffixes.
- ``NAME.normal.png``: 16-bit RGB at ``heightmap_size``, the normal of the heightmap surface at
  every heightmap pixel, OpenGL convention (+Y green up the image; flip G for DirectX engines), as
  :mod:`exporters.normalmap` defines it.
- ``NAME.water.png`` (islands with hydrology): 8-bit grayscale at ``texture_size``, how much of each
  pixel is river or lake (255 wet, 0 dry), for engine water shaders and splat blending.
- ``NAME.masks0.png``, ``NAME.masks1.png``, ...: 8-bit RGBA at ``texture_size``; file k holds the
  weights of biomes 4k .. 4k + 3 of the island's biome table in its R, G, B, A channels (biome id
  order; channels past the last biome are 0): two files for the seed's 7 biomes (ocean, desert,
  grassland, temperate forest | alpine, snow, bare rock, unused), six for the 22 of the default
  island's table with the Whittaker biomes. At every pixel the weights of all files sum to exactly 255.

Every file carries tEXt chunks with the seed, the full config and the islandkit version.

With ``tiles`` K > 1 (:mod:`exporters.tiles`) every tile (column i, row j) also gets
``NAME_x{i}_y{j}.png``, ``.height.png``, ``.normal.png``, ``.masks<k>.png`` and ``.water.png``: the
texture, masks and water partitioned (``texture_size`` divisible by K), the heightmap and the normal map cut into (N - 1) / K + 1
square tiles that share their border row and column (``heightmap_size - 1`` divisible by K), each
with an ``islandkit:tile`` chunk. Only the png16 heightmap is tiled. The tile files depend on the
option, so they are not among the format's declared suffixes (their names are checked at write time).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.biomes import ALL_BIOMES
from islandkit.formats import Format
from islandkit.progress import report
from islandkit.threads import island_executor

from . import heightfiles, pngfile
from .heightmap import (
    HeightmapOptions, exr_kind, heightmap_formats, heightmap_mapping, heightmap_values, shared_heightmap_metres,
)
from .heights import HeightOptions, UnitsOptions
from .tiles import TileOptions, check_tile_names, check_tiles, heightmap_ranges, texture_ranges, tile_indices, tile_suffix
from .texture import (
    PaletteOptions, TextureOptions, biome_masks, mask_channel_names, png_bytes, texture_cells, texture_png,
)
from .normalmap import NORMAL_SUFFIX, normal_map, normal_png, normal_text, rgb16_png_bytes
from .water import WaterOptions, river_coverage, water_coverage

__all__ = ["write", "FORMAT"]

_CHANNELS = 4


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write NAME.png, NAME.height.png and NAME.masks<k>.png into ``folder``; return their paths."""
    folder = Path(folder)
    check_tiles(options)  # sizes the tiles do not divide: refused before this format writes anything
    tiles = getattr(options, "tiles", 1)
    base = provenance.text_chunks(island)

    kinds = heightmap_formats(options.heightmap_format)
    check_tile_names(name, tiles, kinds)
    tiled: dict[str, object] = {}  # what the tiles are cut from, when tiles > 1

    def height_files() -> list[tuple[Path, bytes | None]]:
        # One grid of metres for every heightmap file asked for and the normal map: the EXR takes
        # it as float32, the PNG and the RAW its 16-bit values.
        mapping = heightmap_mapping(island, options)
        grid = shared_heightmap_metres(island, options)
        out: list[tuple[Path, bytes | None]] = []
        exr = exr_kind(kinds)
        if exr is not None:
            half = exr == "exr16"
            heightfiles.write_exr(folder / f"{name}.height.exr", grid, mapping, base, half=half)
            out.append((folder / f"{name}.height.exr", None))
            out.extend(heightfiles.exr_tiles(folder, name, grid, mapping, base, tiles, half=half))
        values = heightmap_values(grid.copy(), mapping)
        if tiles > 1 and "png16" in kinds:
            tiled["height"] = (values, mapping)
        if "png16" in kinds:
            out.append((folder / f"{name}.height.png", _height_png(values, {**base, **_mapping_text(mapping)})))
        if "r16" in kinds:
            out.append((folder / f"{name}.height.r16", heightfiles.r16_bytes(values)))
        if "r16" in kinds or exr is not None:
            meta = heightfiles.sidecar(mapping, name, kinds, island.canvas_size,
                                       getattr(options, "meters_per_unit", 1.0), provenance.record(island))
            out.append((folder / f"{name}.height.json", heightfiles.sidecar_bytes(meta)))
        out.extend(heightfiles.raw_tiles(folder, name, kinds, values, mapping, island.canvas_size,
                                         getattr(options, "meters_per_unit", 1.0), provenance.record(island), tiles))
        return out

    # The heightmap and the normal map share nothing with the texture and masks: they are made and
    # encoded on a second thread while this one paints the texture, and every mask and the water
    # mask are encoded by the pool as soon as they exist. Interpolation, numpy and zlib run mostly
    # outside the GIL, so on a second core this costs little wall time.
    with island_executor(max_workers=2) as pool:
        # One task: the normal map reads the heightmap's grid of metres, made once.
        height = pool.submit(lambda: (height_files(), normal_png(island, options)))
        rivers = pool.submit(river_coverage, island, options)  # needs no cell raster: drawn meanwhile
        cells = texture_cells(island, options)
        rivers.result()
        paths = [_write(folder / f"{name}.png", texture_png(island, options))]
        masks = biome_masks(island, cells=cells)
        mask_texts = _mask_texts(island, masks)
        steps = 2 + masks.shape[0]
        report("export png", 1, steps + 1)  # the texture is done; heightmap and masks follow
        encoded = [pool.submit(png_bytes, masks[k], mask_texts[k]) for k in range(masks.shape[0])]
        water = None
        if "lake" in island.cell_data:  # an island with hydrology: its water mask too
            rivers, lakes = water_coverage(island, options)
            water = np.maximum(rivers, np.where(lakes, np.uint8(255), np.uint8(0)))
            water_text = {**base, "islandkit:image": "water coverage: 255 river or lake, 0 dry, anti-aliased river banks"}
            water_png = pool.submit(png_bytes, water, water_text)
            tiled["water"] = (water, water_text)
        height_out, normal_bytes = height.result()
        for path, data in height_out:
            paths.append(path.resolve() if data is None else _write(path, data))
        report("export png", 2, steps + 1)
        for k, e in enumerate(encoded):
            paths.append(_write(folder / f"{name}.masks{k}.png", e.result()))
            report("export png", 3 + k, steps + 1)
        paths.append(_write(folder / f"{name}{NORMAL_SUFFIX}", normal_bytes))
        if water is not None:
            paths.append(_write(folder / f"{name}.water.png", water_png.result()))
    if tiles > 1:
        tiled["normal"] = normal_map(island, options)
        paths.extend(_write_tiles(island, folder, name, options, tiles, masks, mask_texts, tiled))
    return paths


def _height_png(values: np.ndarray, text: dict[str, str]) -> bytes:
    """A 16-bit heightmap (or tile) as PNG: smooth rows deflate best at a zlib level, not as runs."""
    return png_bytes(values, text, level=pngfile.SMOOTH_LEVEL, strategy=pngfile.DEFAULT)


def _mask_texts(island, masks) -> list[dict[str, str]]:
    """The tEXt chunks of each mask file."""
    base = provenance.text_chunks(island)
    names = mask_channel_names(island)
    out = []
    for k in range(masks.shape[0]):
        channels = " ".join(f"{c}={names[k * _CHANNELS + i]}" for i, c in enumerate("RGBA"))
        out.append({**base, "islandkit:image": "biome weights, summing to 255 over all mask files",
                    "islandkit:mask_channels": channels})
    return out


def _write_tiles(island, folder: Path, name: str, options, k: int, masks, mask_texts, tiled) -> list[Path]:
    """NAME_x{i}_y{j}.png, .height.png, .masks<k>.png and .water.png of every tile (:mod:`exporters.tiles`)."""
    import io

    from PIL import Image

    texture_bytes = texture_png(island, options)
    with Image.open(io.BytesIO(texture_bytes)) as image:
        texture = np.asarray(image)
        texture_text = {key: value for key, value in image.text.items()}
    size = texture.shape[0]
    ranges = texture_ranges(size, k)
    height = tiled.get("height")
    height_ranges = heightmap_ranges(height[0].shape[0], k) if height is not None else None
    paths = []
    for i, j in tile_indices(k):
        (r0, r1), (c0, c1) = ranges[j], ranges[i]
        where = {"islandkit:tile": f"x={i} y={j} of {k} x {k}",
                 "islandkit:tile_pixels": f"rows {r0}..{r1 - 1}, columns {c0}..{c1 - 1} of the untiled image"}
        stem = f"{name}{tile_suffix(i, j)}"
        paths.append(_write(folder / f"{stem}.png", png_bytes(texture[r0:r1, c0:c1], {**texture_text, **where})))
        if height is not None:
            values, mapping = height
            (h0, h1), (g0, g1) = height_ranges[j], height_ranges[i]
            hwhere = {"islandkit:tile": where["islandkit:tile"],
                      "islandkit:tile_pixels": f"rows {h0}..{h1 - 1}, columns {g0}..{g1 - 1} of the untiled "
                                               "heightmap (neighbouring tiles share their border row and column)"}
            paths.append(_write(folder / f"{stem}.height.png",
                                _height_png(values[h0:h1, g0:g1], {**_base_text(island), **_mapping_text(mapping), **hwhere})))
        if "normal" in tiled:
            (h0, h1), (g0, g1) = heightmap_ranges(tiled["normal"].shape[0], k)[j], heightmap_ranges(tiled["normal"].shape[0], k)[i]
            nwhere = {"islandkit:tile": where["islandkit:tile"],
                      "islandkit:tile_pixels": f"rows {h0}..{h1 - 1}, columns {g0}..{g1 - 1} of the untiled normal "
                                               "map (neighbouring tiles share their border row and column)"}
            paths.append(_write(folder / f"{stem}{NORMAL_SUFFIX}",
                                rgb16_png_bytes(tiled["normal"][h0:h1, g0:g1], {**normal_text(island), **nwhere})))
        for m in range(masks.shape[0]):
            paths.append(_write(folder / f"{stem}.masks{m}.png", png_bytes(masks[m][r0:r1, c0:c1], {**mask_texts[m], **where})))
        if "water" in tiled:
            water, water_text = tiled["water"]
            paths.append(_write(folder / f"{stem}.water.png", png_bytes(water[r0:r1, c0:c1], {**water_text, **where})))
    return paths


def _base_text(island) -> dict[str, str]:
    return provenance.text_chunks(island)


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


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path.resolve()


#: One RGBA mask file per four biomes of the largest biome table (the seed's and the Whittaker biomes).
MASK_SUFFIXES = tuple(f".masks{k}.png" for k in range(-(-len(ALL_BIOMES) // 4)))

FORMAT = Format(
    "png", (".png", ".height.png", *MASK_SUFFIXES, ".water.png", NORMAL_SUFFIX),
    "biome texture, 16-bit heightmap and normal map, RGBA biome masks (splat maps) and the water mask", write,
    options=(TextureOptions, PaletteOptions, WaterOptions, HeightOptions, HeightmapOptions, UnitsOptions, TileOptions),
    check=check_tiles,  # tiles must divide the texture and the heightmap: refused before any work
    order=10,
)
