"""Erosion: stream-power incision along the drainage, with the flow recomputed between passes, and thermal relaxation.

Off unless ``erosion_passes > 0`` (the ``natural`` preset runs 4). Each pass:

1. **Drainage** of the current land surface: :func:`islandkit.hydrology.drain` (depressions filled,
   steepest downslope, flow accumulated from the climate stage's ``rainfall`` when there is one).
2. **Stream power** (Howard 1994; Braun & Willett 2013, explicit): a land cell draining to
   ``downslope`` lowers by ``stream_power x sqrt(A) x S`` elevation units, ``A`` its flow over the
   land's total input (so the same at any cell count) and ``S`` the drop to its downslope
   neighbour over their site distance, times the mean cell spacing; never below the cell it drains to (so incision makes no new pit
   on the drainage path), and never below ``0.2 x`` its height before the pass, so land stays land.
3. **Thermal relaxation**: across each land edge whose slope exceeds ``talus`` (elevation units
   per mean cell spacing), a quarter of the excess height moves from the higher cell to the lower.
4. **No cell rises** (without uplift): a pass ends with every cell at most its height at the start
   of the pass, so the land's volume (sum of area x elevation) never grows; talus that would pile
   up above a cell's old height is carried away (to the sea, with the rivers). Nothing is
   renormalised upward: the highest cell ends at or below 1.

Optional **uplift** (``uplift``, elevation units per pass, default 0): added to the land's interior
cells (land with no sea neighbour) at the start of each pass, before the drainage; then a cell may
end a pass up to ``uplift`` above its old height and the volume can grow. Should the highest land
cell pass 1, the land is scaled down so it is 1 again (never up).

:func:`erosion_passes` yields the elevation after each pass; :func:`erode` returns the last. The
hydrology stage then drains the eroded surface, so its invariants (every land cell reaches an
outlet on a strictly descending path) hold, as they do after every pass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import check_float, check_int
from .hydrology import HydrologyConfig, drain
from .stage import Stage
from .terrain import ELEVATION

__all__ = ["ErosionConfig", "erode", "erosion_passes", "STAGE"]


@dataclass(frozen=True)
class ErosionConfig:
    """Settings of the erosion stage (``[erosion]``); ``erosion_passes = 0`` switches it off."""

    erosion_passes: int = 0
    stream_power: float = 0.5
    talus: float = 0.08
    uplift: float = 0.0

    def __post_init__(self) -> None:
        check_int("erosion.erosion_passes", self.erosion_passes, 0, 1000)
        check_float("erosion.stream_power", self.stream_power, 0.0, 1.0)
        check_float("erosion.talus", self.talus, 0.0, 10.0, lo_open=True)
        check_float("erosion.uplift", self.uplift, 0.0, 0.1)
        for f in ("stream_power", "talus", "uplift"):
            object.__setattr__(self, f, float(getattr(self, f)))


def erode(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """The eroded elevation ((n,) float64, land in (0, 1]), or None when ``erosion_passes`` is 0."""
    z = None
    for z in erosion_passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings):
        pass
    return z


def erosion_passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """Yield the elevation ((n,) float64, a new array each time) after each of the ``erosion_passes`` passes.

    Yields nothing when ``erosion_passes`` is 0 or there is no land. Without ``uplift`` no cell
    ever ends a pass higher than it started it.
    """
    land = np.asarray(is_land, dtype=bool)
    if settings.erosion_passes == 0 or not land.any():
        return
    sites = np.asarray(sites, dtype=np.float64)
    z = np.array(elevation, dtype=np.float64)
    n = z.size
    spacing = canvas_size / math.sqrt(n)
    off, nbr = cells.neighbor_offsets, cells.neighbor_cells
    src = np.repeat(np.arange(n), np.diff(off))
    dst = np.asarray(nbr, dtype=np.int64)
    both = land[src] & land[dst] & (src < dst)
    eu, ev = src[both], dst[both]
    edge_len = np.hypot(*(sites[eu] - sites[ev]).T)
    interior = land.copy()
    if settings.uplift > 0.0:
        coastal = np.zeros(n, dtype=bool)
        np.logical_or.at(coastal, src, land[src] & ~land[dst])
        interior &= ~coastal
    no_springs = np.zeros(n, dtype=bool)
    config = HydrologyConfig(river_threshold=1.0, min_lake_cells=1_000_000_000, carve_depth=0.0)
    for _ in range(settings.erosion_passes):
        if settings.uplift > 0.0:
            z = np.where(interior, z + settings.uplift, z)
        ceiling = z.copy()  # no cell ends the pass above its height after the uplift
        d = drain(sites, area, land, z, no_springs, off, nbr, cells.is_border, config, rainfall)
        down = d.downslope
        cs = np.flatnonzero(land & (down >= 0))
        to = down[cs]
        drop = z[cs] - z[to]
        run = np.hypot(*(sites[cs] - sites[to]).T)
        share = d.flow[cs] / (d.total_input or 1.0)
        power = settings.stream_power * np.sqrt(share) * np.maximum(drop, 0.0) / run * spacing
        # Never below the downstream cell, never below a fifth of the height before the pass.
        cut = np.minimum(power, np.maximum(drop, 0.0))
        new = z.copy()
        new[cs] = np.maximum(z[cs] - cut, 0.2 * z[cs])
        z = new
        # Thermal relaxation over land edges steeper than the talus slope.
        dz = z[eu] - z[ev]
        limit = settings.talus * edge_len / spacing
        excess = np.abs(dz) - limit
        steep = excess > 0
        move = 0.25 * excess[steep] * np.sign(dz[steep])
        delta = np.zeros(n)
        np.add.at(delta, eu[steep], -move)
        np.add.at(delta, ev[steep], move)
        z = np.where(land, np.minimum(np.maximum(z + delta, 0.2 * z), ceiling), z)
        top = float(z[land].max())
        if top > 1.0:  # only with uplift; scale down, never up
            z[land] = z[land] / top
        yield z.copy()


STAGE = Stage("erosion", erode, reads=("sites", "canvas_size", "area", "is_land", "elevation", "cells"),
              optional_reads=("rainfall",), writes=(ELEVATION,), group="erosion", settings=ErosionConfig,
              optional=True)
