"""NAME.geojson: the cells as a GeoJSON FeatureCollection, one Polygon feature per cell, streamed.

Coordinates are canvas units in a local planar frame, not WGS84 longitude/latitude as RFC 7946
section 4 expects: the file is for GIS tools (QGIS, GDAL, web maps in a non-geographic view),
not for placing the island on Earth. The top-level foreign member ``islandkit.coordinate_frame``
says so in the file itself. No ``crs`` member is written: RFC 7946 removed it, and none of the
names it could carry describes a local engineering frame anyway.

Positions are written ``[x, y]`` exactly as in NAME.regions.json and on the canvas (x right,
y down), so a feature can be matched to its region or pixel without any conversion. GIS tools draw
y up, so the map appears mirrored top to bottom relative to the PNG texture. The exterior rings
are counter-clockwise (positive shoelace area) in the written coordinates, as RFC 7946
section 3.1.6 asks, and closed (the first position repeated at the end).

Every feature has ``id`` (the cell id) and the properties ``id``, ``area``, ``is_land``,
``is_freshwater``, ``elevation``, ``moisture``, ``biome``, ``biome_id`` and ``neighbors``, rounded
as in :mod:`exporters.regions`.
"""
from __future__ import annotations

import json
from pathlib import Path

import islandkit

from .regions import (
    CHUNK_CELLS, RoundedCells, array_chunks, attribute_columns, neighbor_texts, ring_texts, round_cells, write_streamed,
)

__all__ = ["FORMAT", "FORMAT_VERSION", "header", "write"]

FORMAT = "islandkit.geojson"
FORMAT_VERSION = 1


def header(island, name: str, options, rounded: RoundedCells) -> dict:
    """Every top-level member except ``features``, in the order it is written."""
    size = float(island.canvas_size)
    return {
        "type": "FeatureCollection",
        # GDAL and QGIS take the layer name from this member.
        "name": name,
        "bbox": [0.0, 0.0, size, size],
        "islandkit": {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "islandkit_version": islandkit.__version__,
            "seed": int(island.seed),
            "config": island.config.to_dict(),
            "coordinate_frame": {
                "type": "local",
                "units": "canvas units",
                "meters_per_unit": float(options.meters_per_unit),
                "x_axis": "right",
                "y_axis": "down",
                "note": (
                    "Not WGS84 longitude/latitude: a local planar frame in canvas units, the same "
                    "[x, y] as the .regions.json file. GIS tools draw y up, so the map appears "
                    "mirrored top to bottom relative to the PNG texture."
                ),
            },
            "precision": {
                "coordinate_decimals": rounded.coordinate_decimals,
                "area_decimals": rounded.area_decimals,
                "attribute_decimals": rounded.attribute_decimals,
            },
            "biomes": [
                {"id": i, "name": b, "color": c}
                for i, (b, c) in enumerate(zip(island.biome_names, island.biome_colors))
            ],
        },
    }


def _feature_lines(island, rounded: RoundedCells, lo: int, hi: int) -> list[str]:
    """The ``features`` of cells ``lo .. hi - 1``, one GeoJSON Feature each."""
    rings = ring_texts(rounded, lo, hi, closed=True)
    neighbors = neighbor_texts(island, lo, hi)
    area, land, fresh, elevation, moisture, biome, biome_id = attribute_columns(island, rounded, lo, hi)
    return [
        f'{{"type":"Feature","id":{i},"geometry":{{"type":"Polygon","coordinates":[[{r}]]}},'
        f'"properties":{{"id":{i},"area":{a!r},"is_land":{la},"is_freshwater":{fw},'
        f'"elevation":{e!r},"moisture":{m!r},"biome":{b},"biome_id":{bi},"neighbors":[{nb}]}}}}'
        for i, r, nb, a, la, fw, e, m, b, bi in zip(
            range(lo, hi), rings, neighbors, area, land, fresh, elevation, moisture, biome, biome_id
        )
    ]


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``folder / f"{name}.geojson"`` and return its path (a one-element list).

    Parameters
    ----------
    island : islandkit.Island
    folder : Path, an existing folder (the registry's staging folder)
    name : file stem, also the layer name
    options : ExportOptions (reads ``meters_per_unit``)
    """
    rounded = round_cells(island)
    head = json.dumps(header(island, name, options, rounded), indent=2, ensure_ascii=False, allow_nan=False)
    path = Path(folder) / f"{name}.geojson"
    chunks = array_chunks(island.n_cells, CHUNK_CELLS, "export geojson",
                          lambda lo, hi: _feature_lines(island, rounded, lo, hi))
    return [write_streamed(path, head, "features", chunks)]
