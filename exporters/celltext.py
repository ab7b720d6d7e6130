"""Cell records as text, shared by the JSON formats: rounding, polygon rings, neighbour lists, attribute members, streamed arrays.

Rounding, so files stay small and the same island gives the same bytes:

- coordinates (``site``, ``polygon``) to ``coordinate_decimals`` decimals, 3 on the default
  1500-unit canvas (1e-3 canvas units; in general about 1e-6 of the canvas side);
- ``area`` to ``area_decimals`` decimals: at least 6 significant digits for every cell;
- float attributes to their declared ``decimals`` (``elevation`` and ``moisture``: 6).

Rounding can merge two corners closer than the rounding step; the merged corner is written once,
so polygons never repeat a point, and every written polygon keeps a positive shoelace area
(counter-clockwise in (x, y), the Island's convention). If rounding would ever flatten a cell, the
coordinate precision is raised until none is.

Records are formatted chunk by chunk from pre-rounded Python lists and written as they are made,
so memory stays flat (one chunk of text at a time); Python's shortest float ``repr`` is what
:mod:`json` writes too, and it measured faster than numpy's float-to-string conversions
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

from islandkit.progress import report
from islandkit.publish import ExportError

__all__ = [
    "RoundedCells",
    "round_cells",
    "round_values",
    "shoelace_areas",
    "ring_texts",
    "neighbor_texts",
    "attribute_texts",
    "record_columns",
    "shared_rounded",
    "shared_columns",
    "close_rings",
    "ROUNDED",
    "COLUMNS",
    "array_chunks",
    "write_streamed",
    "json_default",
    "json_header",
    "biome_table",
    "water_records",
    "ATTRIBUTE_DECIMALS",
    "attribute_schema",
    "category_rules",
    "config_schema",
    "declared_cell_attributes",
    "schema_text",
    "CHUNK_CELLS",
]

#: Decimals of float attributes that declare none.
ATTRIBUTE_DECIMALS = 6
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
    sites : (n, 2) float64 ; area : (n,) float64, rounded
    attributes : name -> (n,) float64, every float cell attribute rounded to its ``decimals``
    """

    coordinate_decimals: int
    area_decimals: int
    attribute_decimals: int
    corners: np.ndarray
    polygon_offsets: np.ndarray
    polygon_corners: np.ndarray
    sites: np.ndarray
    area: np.ndarray
    attributes: dict

    def precision(self) -> dict:
        """The ``precision`` member the JSON formats write."""
        return {"coordinate_decimals": self.coordinate_decimals, "area_decimals": self.area_decimals,
                "attribute_decimals": self.attribute_decimals}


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
    floats = [a for a in island.cell_data.specs if a.kind == "float"]
    checked = [("corners", island.corners), ("sites", island.sites), ("area", island.area)]
    for label, values in checked + [(a.name, island.cell_data[a.name]) for a in floats]:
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
        attributes={a.name: _round(island.cell_data[a.name], ATTRIBUTE_DECIMALS if a.decimals is None else a.decimals)
                    for a in floats},
    )


def round_values(values, decimals: int) -> np.ndarray:
    """``values`` rounded to ``decimals``, without negative zeros: float64."""
    return _round(values, decimals)


def biome_table(island) -> list[dict]:
    """The ``biomes`` member: ``{"id", "name", "color"}`` per biome id."""
    return [{"id": i, "name": name, "color": color}
            for i, (name, color) in enumerate(zip(island.biome_names, island.biome_colors))]


def water_records(island, rounded: RoundedCells) -> dict[str, list[dict]]:
    """The island's ``rivers`` and ``lakes`` products as JSON-ready records, rounded like the cells
    (points to the coordinate decimals, flows and widths to 3, levels to 6); ``{}`` without hydrology."""
    if "lake" not in island.cell_data:
        return {}
    d = rounded.coordinate_decimals
    rivers = [{
        "id": int(r.id), "cells": np.asarray(r.cells).tolist(), "points": _round(r.points, d).tolist(),
        "flow_per_point": _round(r.flow, 3).tolist(), "width_per_point": _round(r.width, 3).tolist(),
        "mouth": r.mouth,
        "mouth_cell": int(r.mouth_cell), "joins": int(r.joins), "strahler": int(r.strahler),
        "length": float(_round(r.length, d)),
    } for r in island.products.get("rivers", ())]
    lakes = [{
        "id": int(lake.id), "cells": np.asarray(lake.cells).tolist(),
        "level": float(_round(lake.level, ATTRIBUTE_DECIMALS)), "outlet": int(lake.outlet),
        "area": float(_round(lake.area, rounded.area_decimals)),
    } for lake in island.products.get("lakes", ())]
    return {"rivers": rivers, "lakes": lakes}


def json_header(head: dict) -> str:
    """The indented JSON text of a file's header members (strict: no NaN, numpy values as plain ones)."""
    return json.dumps(head, indent=2, ensure_ascii=False, allow_nan=False, default=json_default)


def json_default(value):
    """``json.dumps`` hook: numpy scalars and arrays (as a mapping from another exporter may hold) as plain values."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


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


def attribute_texts(island, rounded: RoundedCells, lo: int, hi: int) -> list[str]:
    """Every cell attribute of cells ``lo .. hi - 1`` as JSON members, ``"is_land":true,...``, one string a cell.

    The attributes come from ``island.cell_data`` in record order (flags, quantities, classes; see
    :meth:`islandkit.attributes.AttributeTable.for_records`): a ``category`` attribute writes its
    label under its name and its id under ``<name>_id``; floats are written rounded as in ``rounded``.
    """
    columns = []
    for spec in island.cell_data.for_records():
        values = island.cell_data[spec.name][lo:hi]
        key = json.dumps(spec.name)
        if spec.kind == "bool":
            texts = (f"{key}:false", f"{key}:true")
            columns.append([texts[v] for v in values.tolist()])
        elif spec.kind in ("int", "float"):
            if spec.kind == "float":
                values = rounded.attributes[spec.name][lo:hi]
            columns.append(_member_texts(key, values))
        else:
            id_key = json.dumps(f"{spec.name}_id")
            labels = [f"{key}:{json.dumps(label)},{id_key}:{i}" for i, label in enumerate(spec.labels)]
            columns.append([labels[v] for v in values.tolist()])
    return [",".join(parts) for parts in zip(*columns)] if columns else [""] * (hi - lo)


def _member_texts(key: str, values: np.ndarray) -> list[str]:
    """``"key":value`` for every value, formatting each distinct value once: most hydrology
    attributes repeat (no river: width 0, order 0, lake -1), and a dict lookup is cheaper than
    a float repr."""
    unique, inverse = np.unique(values, return_inverse=True)
    if len(unique) > len(values) // 2:
        return [f"{key}:{v!r}" for v in values.tolist()]
    texts = [f"{key}:{v!r}" for v in unique.tolist()]
    return [texts[k] for k in inverse.tolist()]


def record_columns(island, rounded: RoundedCells, lo: int, hi: int, closed: bool) -> tuple[list, list, list, list]:
    """What every cell record of cells ``lo .. hi - 1`` holds, as texts and values ready to format:
    polygon rings (:func:`ring_texts`), neighbour lists, rounded areas and attribute members."""
    return (ring_texts(rounded, lo, hi, closed), neighbor_texts(island, lo, hi), rounded.area[lo:hi].tolist(),
            attribute_texts(island, rounded, lo, hi))


#: Memo products of the JSON formats (what they name in ``Format.uses``): the rounded island and,
#: chunk by chunk, the record columns both the region list and the GeoJSON write.
ROUNDED = "rounded cells"
COLUMNS = "cell texts"


def shared_rounded(island) -> RoundedCells:
    """:func:`round_cells` of ``island`` at the default precision, once per export for the
    formats that name :data:`ROUNDED` in their ``uses``."""
    from islandkit.formats import memoized

    return memoized(island, (ROUNDED,), lambda: round_cells(island), only_declared=True)


def shared_columns(island, rounded: RoundedCells, lo: int, hi: int) -> tuple[list, list, list, list]:
    """:func:`record_columns` of cells ``lo .. hi - 1`` with open rings, formatted once per export:
    kept for a format still to run that names :data:`COLUMNS` (the region list's texts are the
    GeoJSON's; :func:`close_rings` closes them), reused when an earlier one kept them, else made
    and dropped. A million cells' columns take about 0.6 GB while they wait."""
    from islandkit.formats import lookup, memoized, wanted_later

    key = (COLUMNS, rounded.coordinate_decimals, rounded.area_decimals, lo, hi)
    if wanted_later(COLUMNS):
        return memoized(island, key, lambda: record_columns(island, rounded, lo, hi, closed=False),
                        only_declared=True)
    found = lookup(island, key)
    return record_columns(island, rounded, lo, hi, closed=False) if found is None else found


def close_rings(rings: list[str]) -> list[str]:
    """Open ring texts (:func:`ring_texts`) closed: the first corner ``[x,y]`` repeated at the end."""
    return [f"{r},{r[: r.index(']') + 1]}" for r in rings]


def array_chunks(n: int, chunk: int, stage: str, lines_of: Callable[[int, int], list[str]]) -> Iterator[str]:
    """The body of a JSON array of ``n`` entries, one a line, ``chunk`` entries at a time.

    ``lines_of(lo, hi)`` formats entries ``lo .. hi - 1``; after each chunk is consumed, the
    export's progress hears ``(stage, hi, n)``.
    """
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        yield ("" if lo == 0 else ",\n") + ",\n".join(lines_of(lo, hi))
        report(stage, hi, n)


def write_streamed(path: Path, head: str, key: str, chunks: Iterator[str]) -> Path:
    """Write the JSON object ``head`` (indented text) with one more member ``key``: an array whose
    body arrives in ``chunks``, so the whole document never sits in memory."""
    with open(path, "w", encoding="utf-8", newline="\n", buffering=1 << 20) as fh:
        fh.write(head[: -len("\n}")] + f',\n  "{key}": [\n')
        for text in chunks:
            fh.write(text)
        fh.write("\n  ]\n}\n")
    return path.resolve()


# -- JSON Schema of the attributes ------------------------------------------------------------------


def attribute_schema(spec) -> dict[str, dict]:
    """The JSON Schema members one attribute adds to a record: ``{name: subschema}`` (and
    ``{name_id: ...}`` for a category). Every subschema states its ``type`` (ajv's strict mode)."""
    doc = {"description": spec.description + (f" ({spec.unit})" if spec.unit else "")}
    if spec.kind == "bool":
        return {spec.name: {**doc, "type": "boolean"}}
    if spec.kind == "category":
        return {
            spec.name: {**doc, "type": "string", "enum": list(spec.labels)},
            f"{spec.name}_id": {"description": f"id of {spec.name} in its table", "type": "integer",
                                 "minimum": 0, "maximum": len(spec.labels) - 1},
        }
    sub = {**doc, "type": "integer" if spec.kind == "int" else "number"}
    if spec.minimum is not None:
        sub["minimum"] = spec.minimum
    if spec.maximum is not None:
        sub["maximum"] = spec.maximum
    return {spec.name: sub}


def category_rules(specs) -> list[dict]:
    """For every category attribute, the rule that its label is the label of its id."""
    rules = []
    for spec in specs:
        if spec.kind != "category":
            continue
        rules.append({
            "description": f"{spec.name} is the label of {spec.name}_id.",
            "oneOf": [{"type": "object", "properties": {f"{spec.name}_id": {"const": i},
                                                         spec.name: {"const": label}}}
                      for i, label in enumerate(spec.labels)],
        })
    return rules


def provenance_schema(format_name: str, format_version: int) -> tuple[dict, dict]:
    """The schema of the members every islandkit JSON file opens with (``format``, ``format_version``,
    ``islandkit_version``, ``seed``, ``config``): ``(properties, $defs)``, the ``$defs`` holding
    ``seed`` and ``config`` (the whole island config, :func:`config_schema`)."""
    from islandkit.config import MAX_SEED, MIN_CELLS, config_groups

    config = config_schema(config_groups())
    config["properties"]["sites"]["properties"]["cells"]["minimum"] = MIN_CELLS
    properties = {
        "format": {"const": format_name},
        "format_version": {"const": format_version},
        "islandkit_version": {"type": "string", "pattern": "^[0-9]+\\.[0-9]+\\.[0-9]+([.+-][0-9A-Za-z.+-]+)?$"},
        "seed": {"$ref": "#/$defs/seed"},
        "config": {"$ref": "#/$defs/config"},
    }
    return properties, {"seed": {"type": "integer", "minimum": 0, "maximum": MAX_SEED}, "config": config}


def config_schema(groups) -> dict:
    """JSON Schema of ``IslandConfig.to_dict()`` for the config groups ``{name: settings class}``:
    each setting's type, range or choices and help from its declaration
    (:meth:`islandkit.settings.SettingInfo.json_schema`)."""
    properties: dict = {"seed": {"$ref": "#/$defs/seed"}}
    for group, cls in groups.items():
        members = {info.name: info.json_schema() for info in cls.infos()}
        properties[group] = {"type": "object", "additionalProperties": False, "required": list(members),
                             "properties": members}
    return {"type": "object", "additionalProperties": False, "required": list(properties),
            "properties": properties}


def declared_cell_attributes() -> tuple:
    """Every per-cell attribute the pipeline's stages declare, in record order."""
    from islandkit.pipeline import declared_attributes

    return declared_attributes("cell", record_order=True)


def schema_text(document: dict) -> str:
    """A schema as the shipped files hold it: indented, key order kept, final newline."""
    return json.dumps(document, indent=2, ensure_ascii=False) + "\n"
