"""The Island: the clipped Voronoi topology plus attribute tables by name, all read-only.

Conventions, written down once:

- Canvas coordinates: x to the right, y down (PNG pixel (0, 0) is canvas (0, 0)), in canvas units.
- "Counter-clockwise" means a positive shoelace area in (x, y); on a y-down image that looks
  clockwise. GeoJSON (RFC 7946) uses the same rule, and so does a mesh built in (x, -y).
- Arrays are named for what they hold; an array that is not per cell says per what in its name.
  Per-cell arrays have no suffix (``sites``, ``area``, ``is_land``, ``elevation``); ``corners`` is
  per Voronoi corner and ``edge_*`` per cell edge. An array that maps one kind of element to
  another is named ``<target>_of_<source>``: ``cell_of_vertex`` (mesh vertex -> cell),
  ``cell_of_face``, ``cell_of_pixel``, ``corner_of_triangle``; a value sampled per other element
  is ``<value>_per_<element>`` (``height_per_corner``). Counts are ``n_<things>``.
- ``elevation`` is in [-1, 1]: 0 < e <= 1 on land (distance inland), -1 <= e < 0 at sea (depth).
- Attributes live in tables (:class:`islandkit.attributes.AttributeTable`): ``cell_data`` per cell,
  ``corner_data`` per corner, ``edge_data`` per edge. Each entry is also an attribute of the Island
  (``island.elevation is island.cell_data["elevation"]``), so a stage that adds one needs no edit here.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from .attributes import AttributeTable
from .biomes import BIOME_COLORS, BIOMES
from .cells import CellTopology
from .config import IslandConfig

__all__ = ["Island"]

_TOPOLOGY = ("sites", "area", "corners", "polygon_offsets", "polygon_corners", "neighbor_offsets",
             "neighbor_cells", "edge_corners", "edge_cells")


class Island:
    """A generated island. Build it with :func:`islandkit.generate`; every array is read-only.

    Attributes
    ----------
    config : IslandConfig
    cells : CellTopology
        ``sites (n, 2)``, ``area (n,)``, ``corners (m, 2)``, the polygon and neighbour CSR arrays
        and ``edge_corners`` / ``edge_cells (e, 2)``; each is also an attribute of the Island.
    cell_data, corner_data, edge_data : AttributeTable
        Per-cell attributes (``is_land``, ``elevation``, ``is_freshwater``, ``moisture``,
        ``biome``, and whatever later stages add), and likewise per corner and per edge.
    products : mapping of name to anything else a stage made (river polylines, lake records)
    stage_seconds : mapping of stage name to wall time (informative; never exported)
    """

    __slots__ = ("config", "cells", "cell_data", "corner_data", "edge_data", "products", "stage_seconds")

    def __init__(self, config: IslandConfig, cells: CellTopology, cell_data: AttributeTable,
                 corner_data: AttributeTable | None = None, edge_data: AttributeTable | None = None,
                 products: Mapping[str, Any] | None = None, stage_seconds: Mapping[str, float] | None = None) -> None:
        n = cells.n_cells
        if cell_data.length != n:
            raise ValueError(f"cell_data has {cell_data.length} rows for {n} cells")
        values = {
            "config": config,
            "cells": cells,
            "cell_data": cell_data,
            "corner_data": corner_data or AttributeTable("corner", len(cells.corners)),
            "edge_data": edge_data or AttributeTable("edge", len(cells.edge_cells)),
            "products": MappingProxyType(dict(products or {})),
            "stage_seconds": MappingProxyType(dict(stage_seconds or {})),
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Island is immutable: cannot set {name!r}")

    def __getattr__(self, name: str) -> Any:
        # Only reached when normal lookup fails: topology arrays, then attributes, then products.
        if name in _TOPOLOGY:
            return getattr(object.__getattribute__(self, "cells"), name)
        for table in ("cell_data", "corner_data", "edge_data", "products"):
            try:
                mapping = object.__getattribute__(self, table)
            except AttributeError:
                break
            if name in mapping:
                return mapping[name]
        raise AttributeError(f"Island has no attribute {name!r}")

    def __dir__(self):
        return sorted({*super().__dir__(), *_TOPOLOGY, *self.cell_data, *self.corner_data, *self.edge_data,
                       *self.products})

    def replace_data(self, **arrays: np.ndarray) -> "Island":
        """A copy with some cell attributes replaced (same declarations, new values): for tools
        that post-process an island, and for tests of what the formats do with odd values."""
        table = AttributeTable("cell", self.n_cells)
        unknown = [k for k in arrays if k not in self.cell_data]
        if unknown:
            raise KeyError(f"no cell attribute {unknown[0]!r}; the island has {', '.join(self.cell_data)}")
        for spec in self.cell_data.specs:
            table.add(spec, arrays.get(spec.name, self.cell_data[spec.name]))
        return Island(self.config, self.cells, table, self.corner_data, self.edge_data, self.products,
                      self.stage_seconds)

    # -- identity ---------------------------------------------------------------------------------

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def n_cells(self) -> int:
        return self.cells.n_cells

    @property
    def canvas_size(self) -> float:
        return self.config.canvas.size

    # -- geometry ---------------------------------------------------------------------------------

    def cell_polygon(self, i: int) -> np.ndarray:
        """Corners of cell ``i``, counter-clockwise, first corner not repeated: (k, 2) float64."""
        lo, hi = self.polygon_offsets[i], self.polygon_offsets[i + 1]
        return self.corners[self.polygon_corners[lo:hi]]

    def neighbors(self, i: int) -> np.ndarray:
        """Ids of the cells sharing an edge with cell ``i``, ascending: (d,) int64."""
        return self.neighbor_cells[self.neighbor_offsets[i] : self.neighbor_offsets[i + 1]]

    @property
    def polygon_sizes(self) -> np.ndarray:
        """Number of corners of every cell: (n,) int64."""
        return np.diff(self.polygon_offsets)

    # -- biomes -----------------------------------------------------------------------------------

    @property
    def biome_names(self) -> tuple[str, ...]:
        return self.cell_data.spec("biome").labels if "biome" in self.cell_data else tuple(b.name for b in BIOMES)

    @property
    def biome_colors(self) -> tuple[str, ...]:
        """``"#rrggbb"`` per biome id (of the island's own biome table, :attr:`biome_names`)."""
        return tuple(BIOME_COLORS[name] for name in self.biome_names)

    @property
    def land_fraction(self) -> float:
        """Share of the canvas area that is land."""
        return float(self.area[self.is_land].sum() / self.area.sum())

    def _repr_png_(self) -> bytes:
        """The island's shaded map (the ``preview`` format at 512 px), for notebooks (IPython
        shows an object's ``_repr_png_``).

        The format is looked up in the registry and written into a temporary folder, as
        ``islandkit export -f preview`` would write it: islandkit itself does not import the
        exporters (they are plug-ins behind the ``islandkit.formats`` entry points), and the
        lookup happens only when a notebook asks for the picture.
        """
        import tempfile
        from pathlib import Path

        from .formats import export

        with tempfile.TemporaryDirectory(prefix="islandkit-repr-") as tmp:
            (path,) = export(self, "preview", tmp, "island", preview_size=512)
            return Path(path).read_bytes()

    def __repr__(self) -> str:
        return f"Island(seed={self.seed}, n_cells={self.n_cells}, land_fraction={self.land_fraction:.3f})"
