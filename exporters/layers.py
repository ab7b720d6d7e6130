"""The ``layers`` format: one 8-bit greyscale weightmap per biome layer at heightmap size, per tile, with a sidecar.

Files, for ``name``:

- ``NAME.layer.<biome>.png``: 8-bit grayscale, ``heightmap_size`` square, the weight of that
  biome at every pixel, one file for every biome found on the island (``<biome>`` its name with
  spaces as underscores: ``temperate_forest``). At every pixel the weights of all layer files sum
  to exactly 255: they are the RGBA splat masks' weights (:func:`exporters.texture.biome_masks`,
  blended over about two pixels on either side of a biome border), one channel a file, on the
  cell raster (:func:`exporters.raster.cell_of_pixel`) of an image of ``heightmap_size`` pixels,
  whose pixel centres ``(k + 0.5) * S / N`` lie within half a pixel of the heightmap's samples
  ``k * S / (N - 1)``: the size engines import landscape layers at (Unreal wants the heightmap's).
- ``NAME.layers.json``: the sidecar: every layer (biome id, name, file) and, for the whole map
  and for each tile, the layers present (non-zero somewhere) and those constant over it (all of
  its pixels one value, with that value). Unreal drops a layer that is constant over a landscape
  component on import, so a constant layer is worth knowing before that happens.

With ``tiles`` K > 1 every tile (column i, row j) gets ``NAME_x{i}_y{j}.layer.<biome>.png`` for each
layer present in it, cut like the heightmap's tiles ((N - 1) / K + 1 square, neighbours sharing
their border row and column); at every pixel of a tile its files sum to 255. Layers absent from a
tile (0 everywhere in it) get no file there; the sidecar lists what each tile has.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.biomes import ALL_BIOMES
from islandkit.formats import ExportOptionError, Format, memoized
from islandkit.progress import report
from islandkit.publish import check_name

from . import heightfiles
from .heightmap import HeightmapOptions
from .raster import cell_of_pixel
from .texture import biome_masks, png_bytes
from .tiles import TileOptions, check_heightmap_tiles, heightmap_ranges, tile_indices, tile_suffix

__all__ = ["layer_slug", "layer_weights", "write", "FORMAT"]


def layer_slug(biome: str) -> str:
    """A biome name as it appears in a layer's file name: ``temperate forest`` -> ``temperate_forest``."""
    return biome.replace(" ", "_")


def layer_weights(island, size: int) -> tuple[list[int], np.ndarray]:
    """The biome layers present on the island and their weights at ``size`` pixels.

    Returns
    -------
    biomes : the biome ids with a non-zero weight somewhere, ascending
    weights : (len(biomes), size, size) uint8, summing to 255 over the first axis at every pixel
    """
    def compute():
        cells = cell_of_pixel(island, size)
        masks = biome_masks(island, cells=cells)  # (files, size, size, 4)
        flat = masks.transpose(0, 3, 1, 2).reshape(-1, size, size)[: len(island.biome_names)]
        present = [b for b in range(flat.shape[0]) if flat[b].any()]
        weights = np.ascontiguousarray(flat[present])
        weights.flags.writeable = False
        return present, weights

    return memoized(island, ("layer_weights", size), compute)


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write every layer file and ``NAME.layers.json`` into ``folder``; return their paths."""
    check_heightmap_tiles(options)
    folder = Path(folder)
    k = options.tiles
    size = options.heightmap_size
    names = island.biome_names
    biomes, weights = layer_weights(island, size)
    slugs = [layer_slug(names[b]) for b in biomes]
    if k > 1:
        try:
            check_name(name, tuple(f"{tile_suffix(k - 1, k - 1)}.layer.{s}.png" for s in slugs))
        except ValueError as exc:
            raise ExportOptionError(f"tiles = {k}: {exc}") from None
    base = provenance.text_chunks(island)
    ranges = heightmap_ranges(size, k)
    cuts = [(None, (0, size), (0, size))] + ([((i, j), ranges[j], ranges[i]) for i, j in tile_indices(k)]
                                             if k > 1 else [])
    paths: list[Path] = []
    parts = []
    for step, (tile, (r0, r1), (c0, c1)) in enumerate(cuts):
        stem = name if tile is None else f"{name}{tile_suffix(*tile)}"
        where = {} if tile is None else {
            "islandkit:tile": f"x={tile[0]} y={tile[1]} of {k} x {k}",
            "islandkit:tile_pixels": f"rows {r0}..{r1 - 1}, columns {c0}..{c1 - 1} of the untiled layer "
                                     "(neighbouring tiles share their border row and column)"}
        block = weights[:, r0:r1, c0:c1]
        present, constant, files = [], {}, {}
        for b, slug, layer in zip(biomes, slugs, block):
            lo, hi = int(layer.min()), int(layer.max())
            if hi == 0 and tile is not None:
                continue  # absent from this tile: no file
            present.append(slug)
            if lo == hi:
                constant[slug] = lo
            text = {**base, "islandkit:image": f"8-bit weight of the biome layer {names[b]!r}; the layer files "
                                               "sum to 255 at every pixel",
                    "islandkit:layer": slug, "islandkit:biome_id": str(b), **where}
            path = folder / f"{stem}.layer.{slug}.png"
            path.write_bytes(png_bytes(np.ascontiguousarray(layer), text))
            paths.append(path.resolve())
            files[slug] = path.name
        entry = {"layers": present, "constant": constant, "files": files}
        if tile is not None:
            entry = {"x": tile[0], "y": tile[1], "rows": [r0, r1 - 1], "columns": [c0, c1 - 1], **entry}
        parts.append(entry)
        report("export layers", step + 1, len(cuts))
    meta = {
        "format": "islandkit.layers",
        "format_version": 1,
        **provenance.record(island),
        "size": size,
        "pixel_to_canvas": "row i, column j is the cell of canvas ((j + 0.5) * S / N, (i + 0.5) * S / N), within "
                           "half a pixel of NAME.height.png's sample (j * S / (N - 1), i * S / (N - 1))",
        "sum": "the layer files of the map (or of one tile) sum to 255 at every pixel",
        "layers": [{"name": slug, "biome": names[b], "biome_id": b} for b, slug in zip(biomes, slugs)],
        "map": parts[0],
        "tile_count": k,
        "tiles": parts[1:],
    }
    sidecar = folder / f"{name}.layers.json"
    sidecar.write_bytes(heightfiles.sidecar_bytes(meta))
    paths.append(sidecar.resolve())
    return paths


FORMAT = Format(
    "layers", tuple(f".layer.{layer_slug(b.name)}.png" for b in ALL_BIOMES) + (".layers.json",),
    "one 8-bit weightmap per biome layer at heightmap size (summing to 255), per tile, with a sidecar of the "
    "layers present and constant in each tile",
    write, options=(HeightmapOptions, TileOptions), check=check_heightmap_tiles, uses=("layer_weights",), order=92,
)
