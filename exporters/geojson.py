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

import json
from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.formats import Format
from islandkit.pipeline import optional_attributes

from .celltext import (
    biome_table, water_records, CHUNK_CELLS, COLUMNS, ROUNDED, RoundedCells, array_chunks, attribute_schema,
    category_rules, close_rings, declared_cell_attributes, json_header, schema_text, shared_columns, shared_rounded,
    write_streamed,
)
from .heights import UnitsOptions

__all__ = ["FORMAT", "FORMAT_NAME", "FORMAT_VERSION", "SCHEMA_PATH", "header", "schema", "write"]

FORMAT_NAME = "islandkit.geojson"
FORMAT_VERSION = 2
SCHEMA_PATH = Path(__file__).parent / "schemas" / "geojson.schema.json"
_REGIONS = "urn:islandkit:schema:regions:2"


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
    rings, neighbors, area, attributes = shared_columns(island, rounded, lo, hi)
    rings = close_rings(rings)
    return [
        f'{{"type":"Feature","id":{i},"geometry":{{"type":"Polygon","coordinates":[[{r}]]}},'
        f'"properties":{{"kind":"cell","id":{i},"area":{a!r},{at},"neighbors":[{nb}]}}}}'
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
    rounded = shared_rounded(island)
    head = json_header(header(island, name, options, rounded))
    path = Path(folder) / f"{name}.geojson"
    chunks = array_chunks(island.n_cells, CHUNK_CELLS, "export geojson",
                          lambda lo, hi: _feature_lines(island, rounded, lo, hi))
    water = _water_lines(island, rounded)
    return [write_streamed(path, head, "features", _then(chunks, water))]


def _then(chunks, lines: list[str]):
    yield from chunks
    if lines:
        yield ",\n" + ",\n".join(lines)


def _water_lines(island, rounded: RoundedCells) -> list[str]:
    """River LineString and lake Polygon features (ids after the cells': n + river id, then
    n + rivers + lake id), each with ``kind`` and its record's members."""
    records = water_records(island, rounded)
    if not records:
        return []
    n, lines = island.n_cells, []
    for river in records["rivers"]:
        geometry = ({"type": "LineString", "coordinates": river["points"]} if len(river["points"]) > 1
                    else {"type": "Point", "coordinates": river["points"][0]})
        props = {"kind": "river", **{k: v for k, v in river.items() if k != "points"}}
        lines.append(_feature_text(n + river["id"], geometry, props))
    base = n + len(records["rivers"])
    for lake, outline in zip(records["lakes"], _lake_outlines(island, rounded)):
        lines.append(_feature_text(base + lake["id"], outline, {"kind": "lake", **lake}))
    return lines


def _feature_text(fid: int, geometry: dict, properties: dict) -> str:
    return json.dumps({"type": "Feature", "id": fid, "geometry": geometry, "properties": properties},
                      separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def _lake_outlines(island, rounded: RoundedCells) -> list[dict]:
    """Every lake as the union of its cells (shapely): a Polygon or MultiPolygon, exterior rings
    counter-clockwise and holes clockwise in the written (x, y), as RFC 7946 asks."""
    lakes = island.products.get("lakes", ())
    if not lakes:
        return []
    import shapely

    offsets, ids, corners = rounded.polygon_offsets, rounded.polygon_corners, rounded.corners
    outlines = []
    for lake in lakes:
        cells = [shapely.Polygon(corners[ids[offsets[c]:offsets[c + 1]]]) for c in np.asarray(lake.cells).tolist()]
        union = shapely.set_precision(shapely.union_all(cells), 10.0 ** -rounded.coordinate_decimals)
        outlines.append(shapely.geometry.mapping(shapely.orient_polygons(union, exterior_cw=False)))
    return [json.loads(json.dumps(o)) for o in outlines]


def schema() -> dict:
    """The JSON Schema of NAME.geojson (shipped as ``exporters/schemas/geojson.schema.json``,
    written by ``python -m exporters.geojson``), self-contained: the definitions it shares with the
    region list are copied in from the shipped regions schema (:func:`_self_contained`)."""
    return _self_contained(_schema())


def _self_contained(document: dict) -> dict:
    """``document`` with every reference into the regions schema (``urn:islandkit:schema:regions:N#/...``)
    resolved in itself, so that a validator needs no second schema (ajv, jsonschema and jsonschema-rs
    alike): a reference to a member of a definition (``#/$defs/river/properties/mouth``) is replaced by
    a copy of that member, one to a whole definition (``seed``, ``config``) by one to a copy of it in
    this schema's ``$defs``. Reads the shipped regions schema (``python -m islandkit.dev regenerate``
    writes that one first); its ``$defs`` and these share no name."""
    regions = json.loads((SCHEMA_PATH.parent / "regions.schema.json").read_text(encoding="utf-8"))
    wanted: list[tuple[str, str]] = []

    def local(node, into_regions: bool):
        if isinstance(node, list):
            return [local(v, into_regions) for v in node]
        if not isinstance(node, dict):
            return node
        ref = node.get("$ref")
        if isinstance(ref, str) and (ref.startswith(f"{_REGIONS}#/") or (into_regions and ref.startswith("#/"))):
            path = ref.split("#/", 1)[1].split("/")
            if len(path) > 2:  # a member of a definition: copy it here
                target = regions
                for key in path:
                    target = target[key]
                rest = {k: v for k, v in node.items() if k != "$ref"}
                return {**local(target, True), **local(rest, into_regions)}
            wanted.append((path[0], path[1]))
            return {**{k: local(v, into_regions) for k, v in node.items()}, "$ref": f"#/$defs/{path[1]}"}
        return {k: local(v, into_regions) for k, v in node.items()}

    document = local(document, False)
    defs = document["$defs"]
    while wanted:  # the copied definitions' own references too (config -> seed)
        where, name = wanted.pop()
        if name not in defs:
            defs[name] = local(regions[where][name], True)
    return document


def _schema() -> dict:
    """The schema with its shared definitions still referring to the regions schema by its ``$id``."""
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
        "$id": f"urn:islandkit:schema:geojson:{FORMAT_VERSION}",
        "title": f"islandkit GeoJSON (NAME.geojson), format_version {FORMAT_VERSION}",
        "description": (
            "The RFC 7946 FeatureCollection islandkit writes: one Polygon feature per cell, a single closed exterior "
            "ring, counter-clockwise in the written coordinates. Coordinates are canvas units in a local frame "
            "(x right, y down), not WGS84; the islandkit foreign member says so. Ring closure and winding cannot be "
            "expressed in JSON Schema; a GeoJSON validator checks them. Self-contained: the definitions shared "
            f"with the region list are copies of the regions schema's ({_REGIONS}). Generated from the attribute "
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
            "ring": {"type": "array", "minItems": 4, "items": {"$ref": "#/$defs/position"}},
            "feature": {"oneOf": [{"$ref": "#/$defs/cell_feature"}, {"$ref": "#/$defs/river_feature"},
                                  {"$ref": "#/$defs/lake_feature"}]},
            "cell_feature": {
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
                                "type": "array", "minItems": 1, "maxItems": 1, "items": {"$ref": "#/$defs/ring"},
                            },
                        },
                    },
                    "properties": {"type": "object", "additionalProperties": False,
                                   "required": ["kind", *[k for k in properties if k not in optional_attributes("cell")]],
                                   "properties": {"kind": {"const": "cell"}, **properties}, "allOf": rules},
                },
            },
            "river_feature": _water_feature(
                "river", "A river polyline (hydrology), with the members of the region list's river record.",
                ["LineString", "Point"], 2,
                ("id", "cells", "flow_per_point", "width_per_point", "mouth", "mouth_cell", "joins", "strahler",
                 "length")),
            "lake_feature": _water_feature(
                "lake", "A lake (hydrology): the union of its cells, valid, holes where islands stand in it.",
                ["Polygon", "MultiPolygon"], 1, ("id", "cells", "level", "outlet", "area")),
        },
    }


def _water_feature(kind: str, description: str, geometry_types: list[str], min_coordinates: int,
                   members: tuple[str, ...]) -> dict:
    """The schema of a river or lake feature: its geometry types and its record's members (the
    region list's definitions, by reference)."""
    return {
        "description": description,
        "type": "object", "additionalProperties": False, "required": ["type", "id", "geometry", "properties"],
        "properties": {
            "type": {"const": "Feature"},
            "id": {"type": "integer", "minimum": 0},
            "geometry": {
                "type": "object", "additionalProperties": False, "required": ["type", "coordinates"],
                "properties": {"type": {"enum": geometry_types},
                               "coordinates": {"type": "array", "minItems": min_coordinates}},
            },
            "properties": {
                "type": "object", "additionalProperties": False, "required": ["kind", *members],
                "properties": {"kind": {"const": kind},
                               **{k: {"$ref": f"{_REGIONS}#/$defs/{kind}/properties/{k}"} for k in members}},
            },
        },
    }


FORMAT = Format("geojson", (".geojson",), "GeoJSON FeatureCollection, one polygon per cell (local canvas frame)",
                write, options=(UnitsOptions,), uses=(ROUNDED, COLUMNS), order=30)


if __name__ == "__main__":  # python -m exporters.geojson: rewrite the shipped schema
    SCHEMA_PATH.write_text(schema_text(schema()), encoding="utf-8")
    print(SCHEMA_PATH)
