"""Erosion: stream-power incision along the drainage (implicit, routed afresh every pass) and talus collapse of oversteepened slopes.

Off unless ``erosion_passes > 0`` (the ``natural`` preset runs 8, with ``talus = 0.2``). Each pass:

1. **Routing** of the current land surface (:func:`islandkit.hydrology.route`): depressions filled
   (Priority-Flood), steepest downslope, flow accumulated from the climate stage's ``rainfall``
   when there is one.
2. **Stream power** (Howard 1994), solved implicitly (Braun & Willett 2013): every land cell with
   a downslope neighbour ``d`` goes to ``(z + F z_d') / (1 + F)``, ``z_d'`` the neighbour's new
   level (0 at sea, the surface over a lake), ``F = stream_power x A^m x size / run``, ``A`` the
   cell's flow over the land's total input, ``m`` = :data:`FLOW_EXPONENT` (1) and ``run`` the
   distance between their sites. Cells are solved outlets first, one vectorised step per drainage depth, so the
   step is stable at any rate and never leaves a cell below the one it drains to. With ``m = 1``
   a river carrying a hundred times a hillside's water cuts a hundred times as fast: the main
   rivers dig valleys, the slopes between them barely change. In canvas terms a knickpoint moves
   ``stream_power x A^m`` canvas sizes upstream per pass, the same at any cell count. A lake's
   outlet (the land cell a lake drains through) is not incised: it is the dam, and cutting it
   would drain every lake within a few passes. No cell goes below a fifth of its height before
   the pass, so land stays land.
3. **Talus**: the land is lowered to the highest surface at or below it with no slope steeper
   than ``talus`` elevation units per 1 % of the canvas (the default 0.08 is 12 m over 15 m at the
   exporters' default scales, about 39 degrees; the natural preset's 0.2 is 30 m over 15 m): one
   multi-source Dijkstra over the land's adjacency, each cell a source at its own height (a
   lake's cells at its surface, so shores are not cut back). Valley walls that incision
   oversteepens collapse to that slope, so valleys widen into Vs as they deepen, the same width
   in canvas units at any cell count; the debris is carried away with the rivers.
4. **No cell rises** (without uplift): both steps only lower cells, so the land's volume (sum of
   area x elevation) never grows. Nothing is renormalised upward: the highest cell ends at or
   below 1.

Optional **uplift** (``uplift``, elevation units per pass, default 0): added to the land's interior
cells (land with no sea neighbour) at the start of each pass, before the routing; then a cell may
end a pass up to ``uplift`` above its old height and the volume can grow. Should the highest land
cell pass 1, the land is scaled down so it is 1 again (never up).

:func:`erosion_passes` yields the elevation after each pass; :func:`erode` returns the last. The
hydrology stage then drains the eroded surface, so its invariants (every land cell reaches an
outlet on a strictly descending path) hold, as they do after every pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .settings import ConfigError, Settings, setting
from .flow.routing import route
from .stage import Stage
from .terrain import ELEVATION
from .flow.graph import owner_of_entries

__all__ = ["ErosionConfig", "FLOW_EXPONENT", "erode", "erode_with_depth", "erosion_passes", "STAGE"]


@dataclass(frozen=True)
class ErosionConfig(Settings):
    """Settings of the erosion stage (``[erosion]``); ``erosion_passes = 0`` switches it off."""

    group = "erosion"
    error = ConfigError

    erosion_passes: int = setting(0, "passes of stream-power incision and talus collapse (0: off)", low=0, high=1000)
    stream_power: float = setting(0.5, "incision rate: canvas sizes a knickpoint moves upstream per pass per "
                                  "unit flow share", low=0.0, high=100.0)
    talus: float = setting(0.08, "steepest slope left standing, elevation units per 1 % of the canvas",
                           low=0.0, high=10.0, low_open=True)
    uplift: float = setting(0.0, "uplift of the land's interior per pass, elevation units", low=0.0, high=0.1)


#: Exponent ``m`` of the flow share in the stream-power law. 1 makes incision proportional to
#: the water a cell carries, so rivers cut valleys while the hillsides between them stay; it is a
#: constant, not a setting, because every setting is recorded in every file an island writes.
FLOW_EXPONENT = 1.0


def erode(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """The eroded elevation ((n,) float64, land in (0, 1]), or None when ``erosion_passes`` is 0."""
    out = erode_with_depth(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings)
    return None if out is None else out[0]


def erode_with_depth(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """The stage: :func:`erode`'s elevation and the depth every cell lost, or None when
    ``erosion_passes`` is 0 (or there is no land).

    The depth ((n,) float64, elevation units, >= 0; the product ``erosion_depth``) is what the
    passes' incision and talus took off, summed over the passes; with ``uplift`` the rock the
    uplift added first counts as removed too, and a rescale of the land (its highest cell past 1)
    scales the depth with it, so it stays in the units of the final elevation. The terrain masks
    (:mod:`exporters.terrainmasks`) write it in metres.
    """
    out = None
    for out in _passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings):
        pass
    return out


def erosion_passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """Yield the elevation ((n,) float64, a new array each time) after each of the ``erosion_passes`` passes.

    Parameters
    ----------
    sites : (n, 2) float64
    canvas_size : float
    area : (n,) float64
    is_land : (n,) bool
    elevation : (n,) float64, > 0 on land
    cells : CellTopology (its adjacency and ``is_border``)
    rainfall : (n,) float64 or None, rain per unit area (uniform when None)
    settings : ErosionConfig

    Yields nothing when ``erosion_passes`` is 0 or there is no land. Without ``uplift`` no cell
    ever ends a pass higher than it started it.
    """
    for z, _ in _passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings):
        yield z


def _passes(sites, canvas_size, area, is_land, elevation, cells, rainfall, settings: ErosionConfig):
    """:func:`erosion_passes`, each elevation with the depth removed so far ((n,) float64, a new
    array each time, in the units of that elevation)."""
    land = np.asarray(is_land, dtype=bool)
    if settings.erosion_passes == 0 or not land.any():
        return
    sites = np.asarray(sites, dtype=np.float64)
    z = np.array(elevation, dtype=np.float64)
    n = z.size
    off, nbr = cells.neighbor_offsets, cells.neighbor_cells
    src = owner_of_entries(off)
    dst = np.asarray(nbr, dtype=np.int64)
    interior = land.copy()
    if settings.uplift > 0.0:
        coastal = np.zeros(n, dtype=bool)
        np.logical_or.at(coastal, src, land[src] & ~land[dst])
        interior &= ~coastal
    # talus is elevation units per 1 % of the canvas: the slope in elevation per canvas unit.
    talus = _TalusGraph(sites, land, src, dst, 100.0 * settings.talus / canvas_size)
    no_springs = np.zeros(n, dtype=bool)
    removed = np.zeros(n)
    for _ in range(settings.erosion_passes):
        if settings.uplift > 0.0:
            z = np.where(interior, z + settings.uplift, z)
        before = z
        r = route(sites, area, land, z, no_springs, off, nbr, cells.is_border, 0.0, rainfall)
        # A lake's outlet is its dam: incising it would drain the lake within a few passes.
        flooded = land & (r.filled > z)
        sill = np.zeros(n, dtype=bool)
        sill[r.downslope[flooded & (r.downslope >= 0)]] = True
        sill &= ~flooded
        z = _incise(z, land, sites, canvas_size, r, sill, settings)
        # Talus on the new surface with the lakes still full, so their shores are not cut back
        # as if the water were gone.
        z = talus.limit(z, np.where(flooded, np.maximum(r.filled, z), z))
        removed = removed + (before - z)  # both steps only lower cells
        top = float(z[land].max())
        if top > 1.0:  # only with uplift; scale down, never up
            z[land] = z[land] / top
            removed = removed / top
        yield z.copy(), removed.copy()


def _incise(z, land, sites, size, r, sill, settings):
    """One implicit stream-power step ((n,) float64): every land cell with a downslope neighbour
    lowered towards that neighbour's new level, outlets first (see the module docstring).

    ``r`` is the :class:`~islandkit.hydrology.Routing` of ``z``; ``sill`` ((n,) bool) marks cells
    that are not incised.
    """
    down = r.downslope
    cs = np.flatnonzero(land & (down >= 0))
    to = down[cs]
    run = np.hypot(*(sites[cs] - sites[to]).T)
    share = r.flow[cs] / (r.total_input or 1.0)
    factor = np.zeros(z.size)
    factor[cs] = settings.stream_power * share ** FLOW_EXPONENT * size / np.maximum(run, 1e-12)
    factor[sill] = 0.0
    # The level water leaves each cell at: sea level at sea, the lake surface on a lake.
    level = np.where(land, r.filled, 0.0)
    new = z.copy()
    depth = r.depth[cs]
    order = np.argsort(depth, kind="stable")
    cs = cs[order]
    # Each cell's downslope neighbour is one step nearer its outlet, so solving depth by depth
    # from the outlets finds every neighbour's new level already there.
    for group in np.split(cs, np.flatnonzero(np.diff(depth[order])) + 1):
        base = level[down[group]]
        zg = z[group]
        f = factor[group]
        # Implicit in the new levels (Braun & Willett 2013), so stable at any rate: never below
        # the neighbour's new level, never raised (a cell below its outlet's level is in a lake).
        lowered = np.maximum(np.minimum(zg, (zg + f * base) / (1.0 + f)), 0.2 * zg)
        new[group] = lowered
        level[group] = np.maximum(lowered, np.minimum(level[group], base))
    return new


class _TalusGraph:
    """The land cells' adjacency as a Dijkstra graph with edge costs ``slope x site distance`` and
    one extra source node linked to every land cell, built once per erosion run."""

    def __init__(self, sites, land, src, dst, slope):
        ids = np.flatnonzero(land)
        k = ids.size
        local = np.full(land.size, -1, dtype=np.int64)
        local[ids] = np.arange(k)
        keep = land[src] & land[dst]
        a, b = local[src[keep]], local[dst[keep]]
        cost = slope * np.hypot(*(sites[src[keep]] - sites[dst[keep]]).T)
        rows = np.concatenate([a, np.full(k, k)])
        cols = np.concatenate([b, np.arange(k)])
        # Explicit zeros would read as "no edge"; the source costs are overwritten before use.
        data = np.concatenate([np.maximum(cost, np.finfo(np.float64).tiny), np.ones(k)])
        self.graph = csr_matrix((data, (rows, cols)), shape=(k + 1, k + 1))
        lo, hi = self.graph.indptr[k], self.graph.indptr[k + 1]
        self.source = slice(lo, hi)
        self.source_cells = ids[self.graph.indices[lo:hi]]
        self.ids, self.k = ids, k

    def limit(self, z, top):
        """``z`` ((n,)) lowered to the highest surface no steeper than the slope anywhere, each land
        cell at most its ``top`` ((n,), >= z) plus the slope's rise from any other cell: the
        cheapest path from the source node, whose link to cell j costs ``top[j]``."""
        self.graph.data[self.source] = np.maximum(top[self.source_cells], np.finfo(np.float64).tiny)
        reach = dijkstra(self.graph, directed=True, indices=self.k)
        out = z.copy()
        out[self.ids] = np.minimum(z[self.ids], reach[:self.k])
        return out


STAGE = Stage("erosion", erode_with_depth, reads=("sites", "canvas_size", "area", "is_land", "elevation", "cells"),
              optional_reads=("rainfall",), writes=(ELEVATION, "erosion_depth"), updates=("elevation",), group="erosion",
              settings=ErosionConfig,
              optional=True)
