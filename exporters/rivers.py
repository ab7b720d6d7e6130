"""The ``rivers`` format: NAME.rivers.json, every river as a 3D spline in the glTF mesh's frame, with width, discharge, Strahler order, joins and mouth.

The points are the centre lines of the water mesh's river ribbons (:mod:`exporters.mesh.water`,
shared product ``"water_mesh"``): the same polylines USD writes as ``BasisCurves`` under
``/Island/Geom/Water/Rivers`` and the glTF ``Water`` node draws as ribbons, so every format agrees.

Frame (``frame`` in the file): the glTF mesh's, metres, right-handed, **+Y up**: ``x = (canvas x - S/2)
* meters_per_unit`` (east), ``y`` the height above sea level, ``z = (canvas y - S/2) * meters_per_unit``
(south, canvas y runs down), origin at the canvas centre at sea level. Blender (+Z up) reads the glb
as ``(x, -z, y)``; so must a script that loads these points beside it (the docs' recipes do).

Heights: every point lies :data:`~exporters.mesh.water.WATER_OFFSET` (0.05 m) above the terrain
surface of the glTF mesh under it, the *mesh* surface, not the heightmap raster: the fan of
triangles through each cell's site and corners (``mesh_style = "smooth"``) or the cell's terrace top
(``"terraced"``, where a river crossing a terrace wall has two points at the wall, one on each
terrace); never below sea level (0 m, where a river meets the sea).

File layout (``format`` ``"islandkit.rivers"``, ``format_version`` 1; the JSON Schema
``exporters/schemas/rivers.schema.json``, made by :func:`schema`, is the contract)::

    {"format": "islandkit.rivers", "format_version": 1, "islandkit_version": ..., "seed": ...,
     "config": {...}, "frame": {...}, "surface": {...},
     "rivers": [{"id": 0, "joins": -1, "join_index": -1, "mouth": "sea", "mouth_cell": 412,
                 "strahler": 3, "length": 812.5, "cells": [...],
                 "points": [[x, y, z], ...], "width": [...], "discharge": [...], "cell": [...]}, ...]}

Per river: ``points`` source first; ``width`` (m) and ``discharge`` (m³/s, mean annual) per point,
never smaller downstream; ``cell`` the cell each point lies in; ``cells`` the river's own cells (a
tributary's last is the confluence cell on the river it joins); ``joins`` the id of the river it
flows into (-1 for a main stem) and ``join_index`` the index of its last point among that river's
points (the same position); ``mouth`` where its water finally goes (``"sea"`` or ``"lake"``) and
``mouth_cell`` the sea or lake cell its network ends in (-1 off the map).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.formats import Format

from .celltext import json_default, provenance_schema, schema_text
from .heights import HeightOptions, UnitsOptions
from .mesh.terrain import MESH_STYLES, MeshOptions
from .mesh.water import WATER_OFFSET, build_water

__all__ = ["FORMAT", "FORMAT_NAME", "FORMAT_VERSION", "SCHEMA_PATH", "SCHEMA_ID", "river_splines", "schema", "write"]

FORMAT_NAME = "islandkit.rivers"
FORMAT_VERSION = 1
SCHEMA_PATH = Path(__file__).parent / "schemas" / "rivers.schema.json"
SCHEMA_ID = f"urn:islandkit:schema:rivers:{FORMAT_VERSION}"
#: Decimals written: positions and lengths to 0.1 mm, widths to 1 mm, discharges to 1e-6 m³/s.
POSITION_DECIMALS, WIDTH_DECIMALS, DISCHARGE_DECIMALS = 4, 3, 6


def river_splines(island, options) -> list[dict]:
    """Every river of the water mesh as a JSON-ready record (the ``rivers`` member), rounded.

    Discharge per point comes from the river's ``flow`` per point (what the widths follow) mapped
    through its cells' flow and discharge (:func:`islandkit.hydrology.island_discharge`), so it
    rises downstream exactly as the width does.
    """
    water = build_water(island, options)
    if not water.curves:
        return []
    from islandkit.hydrology import island_discharge

    records = {int(r.id): r for r in island.products.get("rivers", ())}
    q_cell = island_discharge(island)
    flow_cell = np.asarray(island.cell_data["flow"], dtype=np.float64)
    points = {c.river: np.round(c.points, POSITION_DECIMALS) for c in water.curves}
    out = []
    for curve in water.curves:
        river = records[curve.river]
        cells = np.asarray(river.cells, dtype=np.int64)
        order = np.argsort(flow_cell[cells], kind="stable")
        discharge = np.interp(curve.flow, flow_cell[cells][order], q_cell[cells][order])
        discharge = np.maximum.accumulate(discharge)  # flows tied at the shore point: never less downstream
        p = points[curve.river]
        join_index = -1
        if river.joins >= 0 and river.joins in points:
            join_index = int(np.argmin(((points[river.joins] - p[-1]) ** 2).sum(axis=1)))
            p[-1] = points[river.joins][join_index]  # the confluence, bit for bit the joined river's point
        out.append({
            "id": int(river.id), "joins": int(river.joins), "join_index": join_index, "mouth": river.mouth,
            "mouth_cell": int(river.mouth_cell), "strahler": int(river.strahler),
            "length": float(np.round(np.linalg.norm(np.diff(p, axis=0), axis=1).sum(), POSITION_DECIMALS)),
            "cells": cells.tolist(), "points": p.tolist(),
            "width": np.round(curve.widths, WIDTH_DECIMALS).tolist(),
            "discharge": np.round(discharge, DISCHARGE_DECIMALS).tolist(),
            "cell": np.asarray(curve.cells, dtype=np.int64).tolist(),
        })
    return out


def header(island, options) -> dict:
    """Everything in the file except ``rivers``."""
    record = provenance.record(island)
    mpu = float(options.meters_per_unit)
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "islandkit_version": record["islandkit_version"],
        "seed": record["seed"],
        "config": record["config"],
        "frame": {
            "units": "m",
            "up_axis": "+Y",
            "handedness": "right",
            "same_as": "the glTF mesh (NAME.glb): node positions as written, before any importer's axis change",
            "x_axis": "canvas x (right, east): x = (canvas_x - S/2) * meters_per_unit",
            "y_axis": "up: height above sea level",
            "z_axis": "canvas y (down, south): z = (canvas_y - S/2) * meters_per_unit",
            "canvas_size": float(island.canvas_size),
            "meters_per_unit": mpu,
            "blender": "Blender (+Z up) reads glTF (x, y, z) as (x, -z, y)",
        },
        "surface": {
            "mesh_style": options.mesh_style,
            "water_offset": WATER_OFFSET,
            "note": ("points lie water_offset metres above the glTF mesh's terrain surface under them (the smooth "
                     "fan surface, or the terrace tops), never below sea level"),
        },
    }


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``folder / f"{name}.rivers.json"`` and return its path (a one-element list)."""
    head = header(island, options)
    rivers = river_splines(island, options)
    path = Path(folder) / f"{name}.rivers.json"
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(head, indent=2, ensure_ascii=False, allow_nan=False, default=json_default)[:-2])
        fh.write(',\n  "rivers": [')
        # One river a line: a file of 10^4 rivers stays readable and diffable.
        fh.write(",".join("\n    " + json.dumps(r, separators=(",", ":"), allow_nan=False) for r in rivers))
        fh.write("\n  ]\n}\n" if rivers else "]\n}\n")
    return [path]


# -- the schema ------------------------------------------------------------------------------------


def schema() -> dict:
    """The JSON Schema of NAME.rivers.json (``exporters/schemas/rivers.schema.json``, written by
    ``python -m exporters.rivers``): self-contained, every subschema typed for ajv's strict mode."""
    head, defs = provenance_schema(FORMAT_NAME, FORMAT_VERSION)
    number_list = {"type": "array", "minItems": 2, "items": {"type": "number", "minimum": 0}}
    cell_list = {"type": "array", "items": {"type": "integer", "minimum": 0}}
    river = {
        "type": "object", "additionalProperties": False,
        "required": ["id", "joins", "join_index", "mouth", "mouth_cell", "strahler", "length", "cells", "points",
                     "width", "discharge", "cell"],
        "properties": {
            "id": {"description": "The river's id, as in NAME.regions.json's rivers.", "type": "integer", "minimum": 0},
            "joins": {"description": "The id of the river it flows into; -1 for a main stem.", "type": "integer",
                      "minimum": -1},
            "join_index": {"description": "Index of this river's last point among the points of the river it "
                           "joins (the same position); -1 for a main stem.", "type": "integer", "minimum": -1},
            "mouth": {"description": "Where its water finally goes, through the rivers it joins.", "type": "string",
                      "enum": ["sea", "lake"]},
            "mouth_cell": {"description": "The sea or lake cell its network ends in; -1 off the map.",
                           "type": "integer", "minimum": -1},
            "strahler": {"description": "Strahler order of its last own cell.", "type": "integer", "minimum": 1},
            "length": {"description": "Metres, along the points.", "type": "number", "minimum": 0},
            "cells": {**cell_list, "description": "The river's cells, source first; a tributary's last is the "
                      "confluence cell.", "minItems": 1},
            "points": {"description": "[x, y, z] in metres in the glTF mesh's frame (+Y up), source first.",
                       "type": "array", "minItems": 2,
                       "items": {"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": "number"}}},
            "width": {**number_list, "description": "Metres, per point; never narrower downstream."},
            "discharge": {**number_list, "description": "Mean annual discharge, m^3/s, per point; never less "
                          "downstream."},
            "cell": {**cell_list, "description": "The cell each point lies in.", "minItems": 2},
        },
    }
    frame_strings = ("same_as", "x_axis", "y_axis", "z_axis", "blender")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": f"islandkit river splines (NAME.rivers.json), format_version {FORMAT_VERSION}",
        "description": (
            "Every river of an islandkit island as a polyline of 3D points in the glTF mesh's frame (metres, +Y "
            "up, right-handed), with width, discharge, Strahler order, joins and mouth. Points lie surface."
            "water_offset metres above the mesh's terrain surface. Per-point arrays (points, width, discharge, "
            "cell) have one entry per point, which JSON Schema cannot check. Self-contained; generated by "
            "python -m exporters.rivers."),
        "type": "object",
        "additionalProperties": False,
        "required": ["format", "format_version", "islandkit_version", "seed", "config", "frame", "surface", "rivers"],
        "properties": {
            **head,
            "frame": {
                "type": "object", "additionalProperties": False,
                "required": ["units", "up_axis", "handedness", *frame_strings, "canvas_size", "meters_per_unit"],
                "properties": {
                    "units": {"const": "m"},
                    "up_axis": {"const": "+Y"},
                    "handedness": {"const": "right"},
                    **{k: {"type": "string"} for k in frame_strings},
                    "canvas_size": {"type": "number", "exclusiveMinimum": 0},
                    "meters_per_unit": {"type": "number", "exclusiveMinimum": 0},
                },
            },
            "surface": {
                "type": "object", "additionalProperties": False, "required": ["mesh_style", "water_offset", "note"],
                "properties": {
                    "mesh_style": {"type": "string", "enum": list(MESH_STYLES)},
                    "water_offset": {"type": "number", "minimum": 0},
                    "note": {"type": "string"},
                },
            },
            "rivers": {"type": "array", "items": {"$ref": "#/$defs/river"}},
        },
        "$defs": {"river": river, **defs},
    }


FORMAT = Format("rivers", (".rivers.json",), "river splines: 3D points in the glTF frame, width, discharge, "
                "Strahler order, joins, mouth", write, options=(MeshOptions, HeightOptions, UnitsOptions),
                uses=("water_mesh",), order=45)


if __name__ == "__main__":  # python -m exporters.rivers: rewrite the shipped schema
    SCHEMA_PATH.write_text(schema_text(schema()), encoding="utf-8")
    print(SCHEMA_PATH)
