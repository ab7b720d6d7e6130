"""The region list NAME.regions.json: every cell with its polygon, neighbours and attributes, streamed.

File layout (``format`` ``"islandkit.regions"``, ``format_version`` 1; the JSON Schema
``exporters/schemas/regions.schema.json`` is the contract)::

    {
      "format": "islandkit.regions", "format_version": 1, "islandkit_version": ..., "seed": ...,
      "config": {...}, "canvas": {...}, "precision": {...}, "biomes": [...], "summary": {...},
      "heightmap": {...},
      "regions": [
    {"id":0,"site":[x,y],"polygon":[[x,y],...],"neighbors":[...],"area":...,"is_land":...,...},
    ...
      ]
    }

Rounding, so files stay small and the same island gives the same bytes:

- coordinates (``site``, ``polygon``) to ``precision.coordinate_decimals`` decimals, 3 on the
  default 1500-unit canvas (1e-3 canvas units; in general about 1e-6 of the canvas side);
- ``area`` to ``precision.area_decimals`` decimals: at least 6 significant digits for every cell;
- ``elevation`` and ``moisture`` to ``precision.attribute_decimals`` = 6 decimals.

Rounding can merge two corners closer than the rounding step; the merged corner is written once,
so polygons never repeat a point, and every written polygon keeps a positive shoelace area
(counter-clockwise in (x, y), the Island's convention). If rounding would ever flatten a cell, the
coordinate precision is raised until none is (recorded in ``precision``).

The regions are formatted chunk by chunk from pre-rounded Python lists and written as they are
made, so memory stays flat (one chunk of text at a time) and a million cells take about 7 s; only
the small header goes through :mod:`json` (``allow_nan=False``). Python's shortest float ``repr``
is what :mod:`json` writes too, and it measured faster than numpy's float-to-string conversions
(``astype(str)`` 3x slower, ``StringDType`` about the same). Non-finite values are refused before
anything is written.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

import islandkit

from ._files import ExportError
from ._report import report

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "ATTRIBUTE_DECIMALS",
    "SCHEMA_PATH",
    "RoundedCells",
    "round_cells",
    "shoelace_areas",
    "header",
    "json_default",
    "ring_texts",
    "neighbor_texts",
    "attribute_columns",
    "write",
]

FORMAT = "islandkit.regions"
FORMAT_VERSION = 1
#: Decimals of ``elevation`` and ``moisture`` (both within [-1, 1]).
ATTRIBUTE_DECIMALS = 6
#: The JSON Schema (draft 2020-12) every regions file validates against.
SCHEMA_PATH = Path(__file__).parent / "schemas" / "regions.schema.json"
#: Cells formatted per write; large enough to amortise the per-chunk numpy calls, small enough
#: that a chunk's text (about 300 bytes a cell) stays a few MB.
CHUNK_CELLS = 16_384
_MAX_COORDINATE_DECIMALS = 15


@dataclass(frozen=True)
class RoundedCells:
    """The island's geometry and attributes as they are written, shared by regions.json and GeoJSON.

    Attributes
    ----------
    coordinate_decimals, area_decimals, attribute_decimals : int
    corners : (m, 2) float64, rounded Voronoi corners (shared by the cells around them)
    polygon_offsets : (n + 1,) int64 and polygon_corners : (k,) int64
        CSR like the Island's, counter-clockwise, with corners that rounding merged written once
    sites : (n, 2) float64 ; area, elevation, moisture : (n,) float64, rounded
    """

    coordinate_decimals: int
    area_decimals: int
    attribute_decimals: int
    corners: np.ndarray
    polygon_offsets: np.ndarray
    polygon_corners: np.ndarray
    sites: np.ndarray
    area: np.ndarray
    elevation: np.ndarray
    moisture: np.ndarray


def _round(values: np.ndarray, decimals: int) -> np.ndarray:
    # + 0.0 turns the -0.0 that rounding tiny negatives gives into 0.0, so no "-0.0" is written.
    return np.round(np.asarray(values, dtype=np.float64), decimals) + 0.0


def _default_coordinate_decimals(canvas_size: float) -> int:
    """Decimals giving a step of about 1e-6 of the canvas side: 3 for the default 1500 units."""
    return int(min(_MAX_COORDINATE_DECIMALS, max(0, 6 - math.floor(math.log10(canvas_size)))))


def _ring_next(offsets: np.ndarray) -> np.ndarray:
    """For every CSR entry, the index of the next entry of the same ring (the last wraps to the first)."""
    nxt = np.arange(1, offsets[-1] + 1, dtype=np.int64)
    nxt[offsets[1:] - 1] = offsets[:-1]
    return nxt


def shoelace_areas(corners: np.ndarray, offsets: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Signed area of every CSR polygon, positive when counter-clockwise in (x, y): (n,) float64.

    Every polygon must have at least one corner. Coordinates are taken relative to each polygon's
    first corner, so the cross products stay as small as the cell rather than the canvas.
    """
    counts = np.diff(offsets)
    first = np.repeat(corners[ids[offsets[:-1]]], counts, axis=0)
    p = corners[ids] - first
    q = p[_ring_next(offsets)]
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    return 0.5 * np.add.reduceat(cross, offsets[:-1])


def _merge_repeats(corners: np.ndarray, offsets: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop each corner whose (rounded) position equals the next corner's in its ring."""
    here = corners[ids]
    keep = np.any(here != here[_ring_next(offsets)], axis=1)
    cell = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    kept = np.bincount(cell[keep], minlength=len(offsets) - 1)
    new_offsets = np.concatenate([[0], np.cumsum(kept)]).astype(np.int64)
    return new_offsets, ids[keep].astype(np.int64)


def round_cells(island, coordinate_decimals: int | None = None) -> RoundedCells:
    """Round the island for writing, raising the coordinate precision until no cell degenerates.

    Raises
    ------
    ExportError
        If any exported value is NaN or infinite (nothing is written then).
    """
    for label, values in (("corners", island.corners), ("sites", island.sites), ("area", island.area),
                          ("elevation", island.elevation), ("moisture", island.moisture)):
        if not np.all(np.isfinite(values)):
            raise ExportError(f"island {label} contain NaN or infinite values; refusing to write them")
    if island.area.min() <= 0.0:
        raise ExportError("island has a cell of zero area; refusing to write it")
    decimals = _default_coordinate_decimals(island.canvas_size) if coordinate_decimals is None else coordinate_decimals
    while True:
        corners = _round(island.corners, decimals)
        offsets, ids = _merge_repeats(corners, island.polygon_offsets, island.polygon_corners)
        counts = np.diff(offsets)
        if counts.min() >= 3 and shoelace_areas(corners, offsets, ids).min() > 0.0:
            break
        if decimals >= _MAX_COORDINATE_DECIMALS:
            raise ExportError("cell polygons degenerate even at full precision; the island is broken")
        decimals += 1
    # At least 6 significant digits for the smallest cell, hence for every cell.
    area_decimals = int(max(0, 5 - math.floor(math.log10(float(island.area.min())))))
    return RoundedCells(
        coordinate_decimals=decimals,
        area_decimals=area_decimals,
        attribute_decimals=ATTRIBUTE_DECIMALS,
        corners=corners,
        polygon_offsets=offsets,
        polygon_corners=ids,
        sites=_round(island.sites, decimals),
        area=_round(island.area, area_decimals),
        elevation=_round(island.elevation, ATTRIBUTE_DECIMALS),
        moisture=_round(island.moisture, ATTRIBUTE_DECIMALS),
    )


# -- header ---------------------------------------------------------------------------------------


def _heightmap_mapping(island, options) -> dict:
    """How NAME.height.png's 16-bit values map to metres, exactly as the PNG exporter records it.

    Imported on use so that reading this module does not load the raster code.
    """
    from .png import heightmap_mapping

    return heightmap_mapping(island, options)


def _summary(island, rounded: RoundedCells) -> dict:
    n_biomes = len(island.biome_names)
    biome = island.biome.astype(np.int64)
    biome_area = np.bincount(biome, weights=island.area, minlength=n_biomes)
    land_area = float(island.area[island.is_land].sum())
    return {
        "n_cells": int(island.n_cells),
        "land_cells": int(island.is_land.sum()),
        "sea_cells": int((~island.is_land).sum()),
        "freshwater_cells": int(island.is_freshwater.sum()),
        "total_area": float(_round(island.area.sum(), rounded.area_decimals)),
        "land_area": float(_round(land_area, rounded.area_decimals)),
        "land_fraction": float(_round(island.land_fraction, ATTRIBUTE_DECIMALS)),
        "biome_cells": np.bincount(biome, minlength=n_biomes).tolist(),
        "biome_area": _round(biome_area, rounded.area_decimals).tolist(),
    }


def json_default(value):
    """``json.dumps`` hook: numpy scalars and arrays (as a mapping from another exporter may hold) as plain values."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def header(island, options, rounded: RoundedCells) -> dict:
    """Everything in the file except ``regions``, in the order it is written."""
    size = float(island.canvas_size)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "islandkit_version": islandkit.__version__,
        "seed": int(island.seed),
        "config": island.config.to_dict(),
        "canvas": {
            "width": size,
            "height": size,
            "units": "canvas units",
            "meters_per_unit": float(options.meters_per_unit),
            "x_axis": "right",
            "y_axis": "down",
            "winding": "counter-clockwise in (x, y): positive shoelace area",
        },
        "precision": {
            "coordinate_decimals": rounded.coordinate_decimals,
            "area_decimals": rounded.area_decimals,
            "attribute_decimals": rounded.attribute_decimals,
        },
        "biomes": [
            {"id": i, "name": name, "color": color}
            for i, (name, color) in enumerate(zip(island.biome_names, island.biome_colors))
        ],
        "summary": _summary(island, rounded),
        "heightmap": _heightmap_mapping(island, options),
    }


# -- streamed body ----------------------------------------------------------------------------------

_BOOL = ("false", "true")


def ring_texts(rounded: RoundedCells, lo: int, hi: int, closed: bool) -> list[str]:
    """``"[x,y],[x,y],..."`` for cells ``lo .. hi - 1``; ``closed`` repeats the first corner at the end."""
    offsets = rounded.polygon_offsets
    ids = rounded.polygon_corners[offsets[lo] : offsets[hi]]
    # Cells are numbered in serpentine rows (sampling.spatially_ordered), so most corners of a chunk
    # belong to three of its cells: formatting each distinct corner once is about 3x less work.
    unique, inverse = np.unique(ids, return_inverse=True)
    xs = rounded.corners[unique, 0].tolist()
    ys = rounded.corners[unique, 1].tolist()
    texts = [f"[{x!r},{y!r}]" for x, y in zip(xs, ys)]
    points = [texts[k] for k in inverse.tolist()]
    starts = (offsets[lo:hi] - offsets[lo]).tolist()
    ends = (offsets[lo + 1 : hi + 1] - offsets[lo]).tolist()
    if closed:
        return [",".join(points[a:b]) + "," + points[a] for a, b in zip(starts, ends)]
    return [",".join(points[a:b]) for a, b in zip(starts, ends)]


def neighbor_texts(island, lo: int, hi: int) -> list[str]:
    """``"3,17,42"`` for cells ``lo .. hi - 1``."""
    offsets = island.neighbor_offsets
    ids = list(map(str, island.neighbor_cells[offsets[lo] : offsets[hi]].tolist()))
    starts = (offsets[lo:hi] - offsets[lo]).tolist()
    ends = (offsets[lo + 1 : hi + 1] - offsets[lo]).tolist()
    return [",".join(ids[a:b]) for a, b in zip(starts, ends)]


def attribute_columns(island, rounded: RoundedCells, lo: int, hi: int) -> tuple[list, ...]:
    """Per-cell Python values of cells ``lo .. hi - 1``, already in their JSON spelling where it differs."""
    names = [json.dumps(name) for name in island.biome_names]
    biome = island.biome[lo:hi].tolist()
    return (
        rounded.area[lo:hi].tolist(),
        [_BOOL[v] for v in island.is_land[lo:hi].tolist()],
        [_BOOL[v] for v in island.is_freshwater[lo:hi].tolist()],
        rounded.elevation[lo:hi].tolist(),
        rounded.moisture[lo:hi].tolist(),
        [names[b] for b in biome],
        biome,
    )


def _region_lines(island, rounded: RoundedCells, lo: int, hi: int) -> list[str]:
    """The ``regions`` entries of cells ``lo .. hi - 1``, one JSON object each."""
    site_x, site_y = rounded.sites[lo:hi, 0].tolist(), rounded.sites[lo:hi, 1].tolist()
    rings = ring_texts(rounded, lo, hi, closed=False)
    neighbors = neighbor_texts(island, lo, hi)
    area, land, fresh, elevation, moisture, biome, biome_id = attribute_columns(island, rounded, lo, hi)
    return [
        f'{{"id":{i},"site":[{x!r},{y!r}],"polygon":[{r}],"neighbors":[{nb}],"area":{a!r},'
        f'"is_land":{la},"is_freshwater":{fw},"elevation":{e!r},"moisture":{m!r},'
        f'"biome":{b},"biome_id":{bi}}}'
        for i, x, y, r, nb, a, la, fw, e, m, b, bi in zip(
            range(lo, hi), site_x, site_y, rings, neighbors, area, land, fresh, elevation, moisture, biome, biome_id
        )
    ]


def array_chunks(n: int, chunk: int, stage: str, lines_of: Callable[[int, int], list[str]]) -> Iterator[str]:
    """The body of a JSON array of ``n`` entries, one a line, ``chunk`` entries at a time.

    ``lines_of(lo, hi)`` formats entries ``lo .. hi - 1``; after each chunk is consumed, the
    export's progress hears ``(stage, hi, n)``.
    """
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        yield ("" if lo == 0 else ",\n") + ",\n".join(lines_of(lo, hi))
        report(stage, hi, n)


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``folder / f"{name}.regions.json"`` and return its path (a one-element list).

    Parameters
    ----------
    island : islandkit.Island
    folder : Path, an existing folder (the registry's staging folder)
    name : file stem
    options : ExportOptions (reads ``meters_per_unit`` and the heightmap settings)
    """
    rounded = round_cells(island)
    head = json.dumps(header(island, options, rounded), indent=2, ensure_ascii=False, allow_nan=False,
                      default=json_default)
    path = Path(folder) / f"{name}.regions.json"
    chunks = array_chunks(island.n_cells, CHUNK_CELLS, "export json",
                          lambda lo, hi: _region_lines(island, rounded, lo, hi))
    return [write_streamed(path, head, "regions", chunks)]


def write_streamed(path: Path, head: str, key: str, chunks: Iterator[str]) -> Path:
    """Write the JSON object ``head`` (indented text) with one more member ``key``: an array whose
    body arrives in ``chunks``, so the whole document never sits in memory."""
    with open(path, "w", encoding="utf-8", newline="\n", buffering=1 << 20) as fh:
        fh.write(head[: -len("\n}")] + f',\n  "{key}": [\n')
        for text in chunks:
            fh.write(text)
        fh.write("\n  ]\n}\n")
    return path.resolve()
