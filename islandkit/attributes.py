"""Attribute tables: named, typed, read-only arrays per cell (or corner, or edge), each with its description.

A stage declares the attributes it makes (:class:`Attribute`: name, kind, unit, range, how text
formats round it); the pipeline collects them into one :class:`AttributeTable` per element kind.
Every format that writes "all attributes" (the region list, GeoJSON, USD primvars, the glTF
``extras`` description, the JSON Schema) iterates over the table, so a new attribute reaches
every file without an edit in an exporter, the way meshio carries ``point_data`` by name.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Mapping

import numpy as np

__all__ = ["Attribute", "AttributeTable", "KINDS", "ELEMENTS", "markdown_table"]

#: What an attribute holds. ``category`` is an integer id into ``labels`` (text formats write the
#: label under the attribute's name and the id under ``<name>_id``).
KINDS = ("bool", "int", "float", "category")
#: What an attribute is indexed by.
ELEMENTS = ("cell", "corner", "edge")

_DTYPES = {"bool": np.bool_, "int": np.int64, "float": np.float64, "category": np.uint8}
# Text formats order a record's members by kind: flags first, then quantities, then classes;
# within a kind, in pipeline order. Files then read the same whatever order stages run in.
_KIND_ORDER = {"bool": 0, "int": 1, "float": 1, "category": 2}


@dataclass(frozen=True)
class Attribute:
    """The declaration of one attribute.

    Attributes
    ----------
    name : str, a Python identifier (``island.<name>`` reads it)
    kind : one of :data:`KINDS`
    description : one sentence, written into schemas and file headers
    unit : ``""`` when dimensionless
    minimum, maximum : the closed range every value lies in, or None
    decimals : decimals the text formats round a ``float`` to (None: full precision)
    labels : for ``category``, the name of every id
    element : one of :data:`ELEMENTS`
    dtype : numpy dtype the array is stored as (default from ``kind``)
    """

    name: str
    kind: str
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    decimals: int | None = None
    labels: tuple[str, ...] = ()
    element: str = "cell"
    dtype: str | None = None

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"attribute name {self.name!r}: must be a Python identifier")
        if self.kind not in KINDS:
            raise ValueError(f"attribute {self.name}: kind {self.kind!r} must be one of {', '.join(KINDS)}")
        if self.element not in ELEMENTS:
            raise ValueError(f"attribute {self.name}: element {self.element!r} must be one of {', '.join(ELEMENTS)}")
        if (self.kind == "category") != bool(self.labels):
            raise ValueError(f"attribute {self.name}: labels are given exactly for kind 'category'")

    @property
    def numpy_dtype(self) -> np.dtype:
        return np.dtype(self.dtype) if self.dtype else np.dtype(_DTYPES[self.kind])

    @property
    def sort_key(self) -> int:
        return _KIND_ORDER[self.kind]

    def coerce(self, values: np.ndarray, length: int) -> np.ndarray:
        """``values`` as a read-only array of this attribute's dtype, checked against ``length``."""
        array = np.array(values, dtype=self.numpy_dtype, copy=True)
        if array.shape[:1] != (length,):
            raise ValueError(f"attribute {self.name}: expected {length} values per {self.element}, "
                             f"got shape {array.shape}")
        array.flags.writeable = False
        return array


class AttributeTable(Mapping[str, np.ndarray]):
    """An ordered, read-only mapping ``name -> array`` with one :class:`Attribute` per name.

    Iteration follows the order the stages added the attributes; :meth:`for_records` gives the
    order text formats write them in.
    """

    def __init__(self, element: str, length: int) -> None:
        self.element = element
        self.length = length
        self._arrays: dict[str, np.ndarray] = {}
        self._specs: dict[str, Attribute] = {}

    def add(self, spec: Attribute, values: np.ndarray) -> None:
        """Add (or, for a later stage refining it, replace) one attribute. Used while building."""
        if spec.element != self.element:
            raise ValueError(f"attribute {spec.name} is per {spec.element}, not per {self.element}")
        self._arrays[spec.name] = spec.coerce(values, self.length)
        self._specs[spec.name] = spec

    def __getitem__(self, name: str) -> np.ndarray:
        return self._arrays[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._arrays)

    def __len__(self) -> int:
        return len(self._arrays)

    def spec(self, name: str) -> Attribute:
        return self._specs[name]

    @property
    def specs(self) -> tuple[Attribute, ...]:
        return tuple(self._specs.values())

    def for_records(self) -> tuple[Attribute, ...]:
        """The attributes in the order a record (a JSON region, a GeoJSON feature) lists them."""
        return tuple(sorted(self._specs.values(), key=lambda a: a.sort_key))

    def __repr__(self) -> str:
        return f"AttributeTable({self.element}, {self.length}, [{', '.join(self._arrays)}])"


def markdown_table(specs) -> str:
    """The README's attribute table: one row per attribute (``islandkit attributes`` prints it)."""
    rows = ["| attribute | kind | range | unit | what it is |", "|---|---|---|---|---|"]
    for spec in specs:
        if spec.kind == "category":
            span = f"0..{len(spec.labels) - 1}"
        elif spec.minimum is not None or spec.maximum is not None:
            lo = "" if spec.minimum is None else f"{spec.minimum:g}"
            hi = "" if spec.maximum is None else f"{spec.maximum:g}"
            span = f"{lo}..{hi}"
        else:
            span = ""
        rows.append(f"| `{spec.name}` | {spec.kind} | {span} | {spec.unit} | {spec.description} |")
    return "\n".join(rows)

