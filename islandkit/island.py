"""The Island model: read-only per-cell arrays and the clipped Voronoi diagram they live on.

Conventions, written down once:

- Canvas coordinates: x to the right, y down (PNG pixel (0, 0) is canvas (0, 0)), in canvas units.
- "Counter-clockwise" means a positive shoelace area in (x, y); on a y-down image that looks
  clockwise. GeoJSON (RFC 7946) uses the same rule, and so does a mesh built in (x, -y).
- Arrays named without a suffix are per cell, indexed by cell id ``0 .. n_cells - 1``:
  ``sites``, ``area``, ``is_land``, ``elevation``, ``moisture``, ``is_freshwater``, ``biome``.
  ``corners`` is per Voronoi corner and ``edge_*`` per cell edge; exporters that make arrays per
  mesh vertex or per pixel say so in their names (``elevation_vertex``, ``cell_of_pixel``).
- ``elevation`` is in [-1, 1]: 0 < e <= 1 on land (distance inland), -1 <= e < 0 at sea (depth).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .biomes import BIOMES
from .config import IslandConfig

__all__ = ["Island"]


@dataclass(frozen=True, eq=False)
class Island:
    """A generated island. Build it with :func:`islandkit.generate`; every array is read-only.

    Attributes
    ----------
    config : IslandConfig
    sites : (n, 2) float64
    area : (n,) float64, the clipped cell areas, summing to ``canvas_size ** 2``
    corners : (m, 2) float64, Voronoi corners shared by the cells around them
    polygon_offsets : (n + 1,) int64 and polygon_corners : (k,) int64
        CSR: cell ``i``'s counter-clockwise corner ids are
        ``polygon_corners[polygon_offsets[i]:polygon_offsets[i + 1]]``.
    neighbor_offsets : (n + 1,) int64 and neighbor_cells : (2e,) int64
        CSR: the cells sharing an edge with cell ``i``, ascending.
    edge_corners : (e, 2) int64 and edge_cells : (e, 2) int64
        Each cell edge once; ``edge_cells[:, 1] == -1`` on the canvas border.
    is_land, is_freshwater : (n,) bool
    elevation, moisture : (n,) float64
    biome : (n,) uint8, ids into ``biome_names`` / ``biome_colors``
    stage_seconds : mapping of stage name to wall time (informative; never exported)
    """

    config: IslandConfig
    sites: np.ndarray
    area: np.ndarray
    corners: np.ndarray
    polygon_offsets: np.ndarray
    polygon_corners: np.ndarray
    neighbor_offsets: np.ndarray
    neighbor_cells: np.ndarray
    edge_corners: np.ndarray
    edge_cells: np.ndarray
    is_land: np.ndarray
    elevation: np.ndarray
    is_freshwater: np.ndarray
    moisture: np.ndarray
    biome: np.ndarray
    stage_seconds: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                frozen = np.array(value, copy=True)
                frozen.flags.writeable = False
                object.__setattr__(self, f.name, frozen)
        object.__setattr__(self, "stage_seconds", MappingProxyType(dict(self.stage_seconds)))

    # -- identity ---------------------------------------------------------------------------------

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def n_cells(self) -> int:
        return len(self.sites)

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
        return tuple(b.name for b in BIOMES)

    @property
    def biome_colors(self) -> tuple[str, ...]:
        """``"#rrggbb"`` per biome id."""
        return tuple(b.color for b in BIOMES)

    @property
    def land_fraction(self) -> float:
        """Share of the canvas area that is land."""
        return float(self.area[self.is_land].sum() / self.area.sum())

    def __repr__(self) -> str:
        return f"Island(seed={self.seed}, n_cells={self.n_cells}, land_fraction={self.land_fraction:.3f})"
