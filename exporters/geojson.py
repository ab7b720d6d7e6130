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

Every feature has ``id`` (the cell id) and the properties ``id``, ``area``, every cell attribute
(``is_land``, ``is_freshwater``, ``elevation``, ``moisture``, ``biome``, ``biome_id``, ...: the
island's ``cell_data``) and ``neighbors``, rounded as in :mod:`exporters.celltext`.
"""
from __future__ import annotations

from pathlib import Path

from islandkit import provenance
from islandkit.formats import Format

from .celltext import (
    biome_table, CHUNK_CELLS, RoundedCells, array_chunks, attribute_schema, category_rules,
    declared_cell_attributes, json_header, record_columns, round_cells, schema_text, write_streamed,
)
from .heights import UnitsOptions

__all__ = ["FORMAT", "FORMAT_NAME", "FORMAT_VERSION", "SCHEMA_PATH", "header", "schema", "write"]

FORMAT_NAME = "islandkit.geojson"
FORMAT_VERSION = 1
SCHEMA_PATH = Path(__file__).parent / "schemas" / "geojson.schema.json"
_REGIONS = "urn:islandkit:schema:regions:1"


def header(island, name: str, options, rounded: RoundedCells) -> dict:
    """Every top-level member except ``features``, in the order it is written."""
    size = float(island.canvas_size)
    return {
        "type": "FeatureCollection",
        # GDAL and QGIS take the layer name from this member.
        "name": name,
        "bbox": [0.0, 0.0, size, size],
        "islandkit": {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            **provenance.record(island),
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
            "precision": rounded.precision(),
            "biomes": biome_table(island),
        },
    }


def _feature_lines(island, rounded: RoundedCells, lo: int, hi: int) -> list[str]:
    """The ``features`` of cells ``lo .. hi - 1``, one GeoJSON Feature each."""
    rings, neighbors, area, attributes = record_columns(island, rounded, lo, hi, closed=True)
    return [
        f'{{"type":"Feature","id":{i},"geometry":{{"type":"Polygon","coordinates":[[{r}]]}},'
        f'"properties":{{"id":{i},"area":{a!r},{at},"neighbors":[{nb}]}}}}'
        for i, r, nb, a, at in zip(range(lo, hi), rings, neighbors, area, attributes)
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
    head = json_header(header(island, name, options, rounded))
    path = Path(folder) / f"{name}.geojson"
    chunks = array_chunks(island.n_cells, CHUNK_CELLS, "export geojson",
                          lambda lo, hi: _feature_lines(island, rounded, lo, hi))
    return [write_streamed(path, head, "features", chunks)]


def schema() -> dict:
    """The JSON Schema of NAME.geojson (shipped as ``exporters/schemas/geojson.schema.json``,
    written by ``python -m exporters.geojson``); shared definitions come from the regions schema."""
    specs = declared_cell_attributes()
    attributes: dict = {}
    for spec in specs:
        attributes.update(attribute_schema(spec))
    ref = f"{_REGIONS}#/$defs"
    properties = {"id": {"type": "integer", "minimum": 0}, "area": {"$ref": f"{ref}/region/properties/area"},
                  **attributes, "neighbors": {"$ref": f"{ref}/region/properties/neighbors"}}
    names = {s.name for s in specs}
    rules = [{"$ref": f"{ref}/land_sea_rules"}] if {"is_land", "elevation", "is_freshwater", "biome"} <= names else []
    rules += [{"$ref": f"{ref}/rule_{i}"} for i in range(len(category_rules(specs)))]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "urn:islandkit:schema:geojson:1",
        "title": f"islandkit GeoJSON (NAME.geojson), format_version {FORMAT_VERSION}",
        "description": (
            "The RFC 7946 FeatureCollection islandkit writes: one Polygon feature per cell, a single closed exterior "
            "ring, counter-clockwise in the written coordinates. Coordinates are canvas units in a local frame "
            "(x right, y down), not WGS84; the islandkit foreign member says so. Ring closure and winding cannot be "
            "expressed in JSON Schema; a GeoJSON validator checks them. Shared definitions come from the regions "
            f"schema ({_REGIONS}), which must be registered beside this one. Generated from the attribute "
            "declarations (python -m exporters.geojson)."),
        "type": "object",
        "additionalProperties": False,
        "required": ["type", "name", "bbox", "islandkit", "features"],
        "properties": {
            "type": {"const": "FeatureCollection"},
            "name": {"type": "string", "minLength": 1},
            "bbox": {"type": "array", "minItems": 4, "maxItems": 4, "items": {"type": "number"}},
            "islandkit": {
                "type": "object", "additionalProperties": False,
                "required": ["format", "format_version", "islandkit_version", "seed", "config", "coordinate_frame",
                             "precision", "biomes"],
                "properties": {
                    "format": {"const": FORMAT_NAME},
                    "format_version": {"const": FORMAT_VERSION},
                    "islandkit_version": {"$ref": f"{_REGIONS}#/properties/islandkit_version"},
                    "seed": {"$ref": f"{ref}/seed"},
                    "config": {"$ref": f"{ref}/config"},
                    "coordinate_frame": {
                        "type": "object", "additionalProperties": False,
                        "required": ["type", "units", "meters_per_unit", "x_axis", "y_axis", "note"],
                        "properties": {
                            "type": {"const": "local"},
                            "units": {"const": "canvas units"},
                            "meters_per_unit": {"type": "number", "exclusiveMinimum": 0},
                            "x_axis": {"const": "right"},
                            "y_axis": {"const": "down"},
                            "note": {"type": "string"},
                        },
                    },
                    "precision": {"$ref": f"{_REGIONS}#/properties/precision"},
                    "biomes": {"$ref": f"{_REGIONS}#/properties/biomes"},
                },
            },
            "features": {"type": "array", "minItems": 16, "items": {"$ref": "#/$defs/feature"}},
        },
        "$defs": {
            "position": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number", "minimum": 0}},
            "feature": {
                "type": "object", "additionalProperties": False,
                "required": ["type", "id", "geometry", "properties"],
                "properties": {
                    "type": {"const": "Feature"},
                    "id": {"type": "integer", "minimum": 0},
                    "geometry": {
                        "type": "object", "additionalProperties": False, "required": ["type", "coordinates"],
                        "properties": {
                            "type": {"const": "Polygon"},
                            "coordinates": {
                                "description": "Exactly one ring: the cell's exterior, closed (first position repeated last).",
                                "type": "array", "minItems": 1, "maxItems": 1,
                                "items": {"type": "array", "minItems": 4, "items": {"$ref": "#/$defs/position"}},
                            },
                        },
                    },
                    "properties": {"type": "object", "additionalProperties": False, "required": list(properties),
                                   "properties": properties, "allOf": rules},
                },
            },
        },
    }


FORMAT = Format("geojson", (".geojson",), "GeoJSON FeatureCollection, one polygon per cell (local canvas frame)",
                write, options=(UnitsOptions,))


if __name__ == "__main__":  # python -m exporters.geojson: rewrite the shipped schema
    SCHEMA_PATH.write_text(schema_text(schema()), encoding="utf-8")
    print(SCHEMA_PATH)
