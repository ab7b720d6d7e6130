"""A flat summary of an island: plain JSON numbers, derived from the attribute declarations.

:func:`summary` reads ``island.cell_data`` generically, so an attribute a later stage adds (rivers,
say) adds its fields here without an edit:

- ``n_cells``; ``land_fraction`` (share of the canvas area that is land) when there is ``is_land``;
- a ``bool`` attribute ``is_X`` (or ``X``) gives ``X_cells``, how many cells have it
  (``land_cells``, ``freshwater_cells``);
- a ``category`` attribute gives one count per label: for ``biome`` ``cells_<label>``
  (``cells_desert``, ``cells_temperate_forest``), for any other ``<name>_cells_<label>``;
- an ``int`` attribute whose declared minimum is -1 is an id or index (-1 for none: ``lake``,
  ``watershed``, ``downslope``): it gives ``<name>_count``, how many distinct ids >= 0 occur
  (``lake_count`` is the number of lakes);
- any other ``int`` or ``float`` attribute gives ``mean_<name>`` and ``max_<name>``.

- the geomorphic measures of ``islandkit metrics`` (:data:`islandkit.metrics.METRICS`: Strahler
  orders, Horton ratios, Hack, Flint, sinuosity, slope shares, ...) under their own names, None
  where undefined (an island without rivers has no Flint's law), so a batch can be sorted by them.

Floats are rounded to 6 decimals so the same island gives the same text in every process.
:func:`summary_fields` lists the field names from the declarations alone, before any island exists
(``islandkit batch --keep`` checks its fields against it).
"""
from __future__ import annotations

import re
from typing import Any, Iterable

import numpy as np

__all__ = ["summary", "summary_fields", "DECIMALS"]

DECIMALS = 6


def _slug(label: str) -> str:
    return re.sub(r"[^0-9a-z]+", "_", label.lower()).strip("_") or "unnamed"


def _bool_field(name: str) -> str:
    return f"{name[3:] if name.startswith('is_') else name}_cells"


def _category_fields(name: str, labels: Iterable[str]) -> list[str]:
    prefix = "cells_" if name == "biome" else f"{name}_cells_"
    return [prefix + _slug(label) for label in labels]


def _fields_of(specs) -> list[str]:
    fields = ["n_cells"]
    if any(spec.name == "is_land" for spec in specs):
        fields.append("land_fraction")
    for spec in specs:
        if spec.kind == "bool":
            fields.append(_bool_field(spec.name))
        elif spec.kind == "category":
            fields.extend(_category_fields(spec.name, spec.labels))
        elif _is_id(spec):
            fields.append(f"{spec.name}_count")
        else:
            fields.extend([f"mean_{spec.name}", f"max_{spec.name}"])
    return list(dict.fromkeys(fields))


def _is_id(spec) -> bool:
    return spec.kind == "int" and spec.minimum is not None and spec.minimum == -1


def summary_fields() -> list[str]:
    """Every field :func:`summary` gives for an island of the current pipeline, in order."""
    from .metrics import METRICS
    from .pipeline import declared_attributes

    fields = _fields_of(declared_attributes("cell"))
    return list(dict.fromkeys([*fields, *(row[0] for row in METRICS)]))


def _number(value: Any) -> float:
    return round(float(value), DECIMALS) + 0.0  # + 0.0: never -0.0


def summary(island: Any) -> dict[str, int | float | None]:
    """The flat summary of ``island`` (see the module docstring): field name -> int or float."""
    data = island.cell_data
    n = int(island.n_cells)
    result: dict[str, int | float] = {"n_cells": n}
    if "is_land" in data:
        area = np.asarray(island.area, dtype=np.float64)
        total = float(area.sum())
        result["land_fraction"] = _number(area[np.asarray(data["is_land"], bool)].sum() / total if total > 0 else 0.0)
    for spec in data.specs:
        values = data[spec.name]
        if spec.kind == "bool":
            result[_bool_field(spec.name)] = int(np.count_nonzero(values))
        elif spec.kind == "category":
            counts = np.bincount(np.asarray(values, dtype=np.int64), minlength=len(spec.labels))
            for field, count in zip(_category_fields(spec.name, spec.labels), counts):
                result[field] = int(count)
        elif _is_id(spec):
            ids = np.asarray(values, dtype=np.int64)
            result[f"{spec.name}_count"] = int(np.unique(ids[ids >= 0]).size)
        else:
            finite = np.asarray(values, dtype=np.float64)
            result[f"mean_{spec.name}"] = _number(finite.mean()) if n else 0.0
            top = finite.max() if n else 0
            result[f"max_{spec.name}"] = int(top) if spec.kind == "int" else _number(top)
    from .metrics import island_metrics

    for name, value in island_metrics(island).items():
        if name not in result:
            result[name] = None if value is None or not np.isfinite(value) else _number(value)
    return result
