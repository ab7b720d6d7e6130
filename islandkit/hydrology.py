"""Hydrology on the cell graph: filled depressions, drainage directions, flow, watersheds, lakes, rivers.

Everything here is a pure function of plain per-cell numpy arrays (the Island's conventions: cells
``0 .. n-1``, adjacency as CSR ``neighbor_offsets`` / ``neighbor_cells``), so it can run as a
pipeline stage without knowing the :class:`~islandkit.island.Island`. Inputs are never modified;
every array of the returned :class:`Drainage` is read-only.

The steps of :func:`drain`:

1. **Depression filling.** The filled level of a land cell is the lowest possible maximum
   elevation over cell paths to an outlet (a sea cell, or the canvas border, which drains off the
   map): exactly what Priority-Flood (Barnes, Lehman & Mulla 2014) computes. It is computed here
   as a bottleneck (minimax) path in a minimum spanning tree of the land cells plus one "outlet"
   super node, with edge weights ``max(z_u, z_v)``; :func:`priority_flood_reference` is the plain
   heapq Priority-Flood kept as the test oracle, and the two agree exactly (both pick a maximum of
   input elevations, and the minimax value is unique).
2. **Epsilon variant.** Flats and filled depressions get increments of whole ulps (units in the
   last place of float64), one per tree step towards the spill point, so every land cell has a
   neighbour with strictly lower ``filled_eps`` on a path to an outlet. The raise is at most
   (tree depth) ulps, i.e. about 1e-10 relative at a million cells.
3. **Downslope.** Each land cell drains to its steepest strictly lower neighbour on ``filled_eps``
   (drop divided by site distance); border land cells with no lower neighbour drain off the map.
4. **Flow, watersheds, lakes, rivers, Strahler orders, river polylines.**

In metres (every one off by default, so the reference output is unchanged): ``channel_area``
makes channel heads where the upstream drainage area (m2) reaches it, ``width_coefficient`` and
``width_exponent`` give hydraulic-geometry widths ``a Q^b`` from the discharge ``Q`` (m3/s, rain in
mm/yr x upstream area, :func:`discharge`), so the same seed has the same rivers at any cell count;
``meander_amplitude`` draws river polylines with Chaikin corner cutting and seeded meanders finer
than a cell, ending on the shore edge or exactly on a point of the river they join;
``min_lake_area`` and ``lake_catchment_ratio`` keep lakes that are big enough and fed by a
catchment; ``monotone_beds`` fills the small depressions in the carved surface and makes river
beds never rise downstream.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

# The algorithms live in islandkit.flow; the public ones keep their old names here.
from .flow.fill import fill_depressions, priority_flood_reference
from .flow.graph import _check_inputs, _frozen, _land_edges, _run_starts, border_cells
from .flow.rivers import Lake, River, _monotone_beds, _river_objects, _strahler
from .flow.routing import SECONDS_PER_YEAR, Routing, _accumulate, _levels, _route, discharge, route
from .attributes import Attribute
from .settings import ConfigError, Settings, setting
from .stage import Stage

__all__ = [
    "HydrologyConfig",
    "Drainage",
    "River",
    "Lake",
    "drain",
    "route",
    "Routing",
    "border_cells",
    "fill_depressions",
    "priority_flood_reference",
    "discharge",
    "island_discharge",
    "hydrology",
    "ATTRIBUTES",
    "STAGE",
]


# -- configuration ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class HydrologyConfig(Settings):
    """Settings of the hydrology stage (``[hydrology]``), validated on construction.

    ``enabled = false`` makes :func:`drain` return an empty drainage (no flow, no rivers, no
    lakes). A river's width grows as ``width_scale * sqrt(flow / mean cell input)``, or with
    ``width_coefficient > 0`` as ``width_coefficient * Q ** width_exponent`` (Q in m3/s).
    """

    group = "hydrology"
    error = ConfigError

    enabled: bool = setting(True, "rivers, lakes and watersheds (--no-hydrology: the seed report's island as it was)",
                            flag="--hydrology")
    river_threshold: float = setting(0.01, "a land cell is a river where its flow is at least this share of the "
                                     "land's total input", low=0.0, high=1.0, low_open=True)
    min_lake_cells: int = setting(3, "filled depressions with fewer cells are not lakes (they still drain through "
                                  "their surface)", low=1, high=1_000_000_000)
    spring_flow: float = setting(1.0, "extra input of each freshwater land cell, in mean land cells' rain x area",
                                 low=0.0, high=1e6)
    meander_smoothing: float = setting(0.5, "0 draws rivers through cell sites; 1 pulls each inner point to the mean "
                                       "of the edge midpoints it crosses", low=0.0, high=1.0)
    carve_depth: float = setting(0.05, "how far (elevation units) the widest river lowers its cells in the "
                                 "carved surface", low=0.0, high=1.0)
    width_scale: float = setting(2.0, "width of a river carrying the input of one mean land cell", low=0.0,
                                 high=1e6, low_open=True, unit="m")
    channel_area: float = setting(3000.0, "a land cell is a river where its upstream drainage area is at least this "
                                  "(0: river_threshold decides)", low=0.0, high=1e14, unit="m2")
    width_coefficient: float = setting(8.0, "hydraulic geometry: width = width_coefficient x discharge^"
                                       "width_exponent, discharge in m3/s (0: width_scale decides)", low=0.0,
                                       high=1e4, unit="m")
    width_exponent: float = setting(0.5, "exponent b of width = a Q^b (0.5 in most rivers, Leopold & Maddock "
                                    "1953)", low=0.0, high=1.0)
    uniform_rainfall: float = setting(1000.0, "rain for the discharge where the island has no rainfall "
                                      "(climate stage off)", low=0.0, high=1e5, unit="mm/yr")
    meander_amplitude: float = setting(1.5, "river polylines in metres: corner-cut, ending on the shore or the "
                                       "confluence, with seeded bends of this amplitude in river widths "
                                       "(0: one point per cell)", low=0.0, high=100.0)
    meander_wavelength: float = setting(11.0, "length of one meander bend, in river widths (real rivers 7-15)",
                                        low=1.0, high=1000.0)
    min_lake_area: float = setting(1000.0, "filled depressions of less area are not lakes (0: min_lake_cells "
                                   "decides)", low=0.0, high=1e14, unit="m2")
    lake_catchment_ratio: float = setting(6.0, "filled depressions draining less than this many times their own "
                                          "area are not lakes (summit ponds have no catchment to feed them; 0: off)",
                                          low=0.0, high=1e6)
    monotone_beds: bool = setting(True, "carved surface: small depressions filled, river beds never rising "
                                  "downstream and meeting lakes at their level")


@dataclass(frozen=True, eq=False)
class Drainage:
    """The result of :func:`drain`; every array is read-only and per cell, shape (n,).

    Attributes
    ----------
    filled : float64, Priority-Flood filled level (``elevation`` at sea)
    filled_eps : float64, ``filled`` plus ulp increments so every land cell has a strictly lower
        neighbour towards an outlet (``elevation`` at sea)
    downslope : int64, the cell each land cell drains to; -1 at sea and for border outlets
    inflow : float64, rainfall x area plus spring flow (0 at sea)
    flow : float64, accumulated upstream inflow (sea cells: what land delivers to them)
    watershed : int64, index into ``outlets`` of the outlet a land cell drains to; -1 at sea
    outlets : (k,) int64, the outlet cells, ascending: sea cells receiving land water and border
        land cells draining off the map
    lake : int64, lake id or -1
    river : bool, land cells (not lakes) with flow >= river_threshold * total_input
    river_width : float64, metres, 0 off rivers
    strahler : int64, Strahler order of river cells, 0 elsewhere
    carved : float64, elevation lowered along rivers by up to carve_depth (stays > 0 on land)
    total_input : float, sum of ``inflow`` over land
    rivers : tuple of River, lakes : tuple of Lake
    """

    filled: np.ndarray
    filled_eps: np.ndarray
    downslope: np.ndarray
    inflow: np.ndarray
    flow: np.ndarray
    watershed: np.ndarray
    outlets: np.ndarray
    lake: np.ndarray
    river: np.ndarray
    river_width: np.ndarray
    strahler: np.ndarray
    carved: np.ndarray
    total_input: float
    rivers: tuple = field(default_factory=tuple)
    lakes: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                # A read-only view: drain() hands over arrays it made and no longer touches, so
                # there is nothing to copy, and callers' inputs never get their flags changed.
                view = value.view()
                view.flags.writeable = False
                object.__setattr__(self, f.name, view)
        object.__setattr__(self, "rivers", tuple(self.rivers))
        object.__setattr__(self, "lakes", tuple(self.lakes))


def _empty(z: np.ndarray) -> Drainage:
    n = z.size
    z = z.copy()
    return Drainage(
        filled=z, filled_eps=z, downslope=np.full(n, -1, np.int64), inflow=np.zeros(n), flow=np.zeros(n),
        watershed=np.full(n, -1, np.int64), outlets=np.zeros(0, np.int64), lake=np.full(n, -1, np.int64),
        river=np.zeros(n, bool), river_width=np.zeros(n), strahler=np.zeros(n, np.int64), carved=z,
        total_input=0.0,
    )


def drain(
    sites: np.ndarray,
    area: np.ndarray,
    is_land: np.ndarray,
    elevation: np.ndarray,
    is_freshwater: np.ndarray,
    neighbor_offsets: np.ndarray,
    neighbor_cells: np.ndarray,
    is_border: np.ndarray,
    config: HydrologyConfig | None = None,
    rainfall: np.ndarray | None = None,
    *,
    edge_cells: np.ndarray | None = None,
    edge_corners: np.ndarray | None = None,
    corners: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> Drainage:
    """Fill depressions, route water downslope, accumulate flow, find watersheds, lakes and rivers.

    Parameters
    ----------
    sites : (n, 2) float64
    area : (n,) float64
    is_land : (n,) bool
    elevation : (n,) float64, > 0 on land, < 0 at sea (any finite values work)
    is_freshwater : (n,) bool, springs: land cells that get ``spring_flow`` extra input
    neighbor_offsets : (n + 1,) int64 and neighbor_cells : (2e,) int64, CSR adjacency
    is_border : (n,) bool, cells touching the canvas border (see :func:`border_cells`)
    config : HydrologyConfig, optional
    rainfall : (n,) float64, optional, rain per unit area (uniform 1.0 by default)
    edge_cells : (e, 2) int64, edge_corners : (e, 2) int64, corners : (m, 2) float64, optional
        The Voronoi edges; when given, river points are smoothed towards the true shared edge
        midpoints instead of the midpoints between sites.
    rng : numpy Generator, optional
        The meander bends' random stream (``meander_amplitude > 0``); a fixed one when not given.

    Returns
    -------
    Drainage
    """
    config = config or HydrologyConfig()
    sites = np.asarray(sites, dtype=np.float64)
    area = np.asarray(area, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    z = np.asarray(elevation, dtype=np.float64)
    fresh = np.asarray(is_freshwater, dtype=bool)
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    nbr = np.asarray(neighbor_cells, dtype=np.int64)
    border = np.asarray(is_border, dtype=bool)
    n = z.size
    _check_inputs(n, z, land, border, off, nbr)
    if not config.enabled or not land.any():
        return _empty(z)

    src, dst = _land_edges(land, off, nbr)
    r = _route(sites, area, land, z, fresh, border, config.spring_flow, rainfall, src, dst)
    filled, filled_eps, down, inflow, flow = r.filled, r.filled_eps, r.downslope, r.inflow, r.flow
    terminal, depth, total, mean_cell = r.terminal, r.depth, r.total_input, r.mean_cell

    outlets = np.unique(terminal[land])
    watershed = np.full(n, -1, dtype=np.int64)
    watershed[land] = np.searchsorted(outlets, terminal[land])

    drainage_area = (_accumulate(np.where(land, area, 0.0), down, depth, land)
                     if config.channel_area > 0 or config.lake_catchment_ratio > 0 else None)

    # Lakes: connected flooded cells (flooded cells next to each other share one level).
    flooded = land & (filled > z)
    fe = flooded[src] & flooded[dst]
    ncomp, label = connected_components(csr_matrix((np.ones(int(fe.sum())), (src[fe], dst[fe])), shape=(n, n)), directed=False)
    lake = np.full(n, -1, dtype=np.int64)
    lakes: list[Lake] = []
    fl_cells = np.flatnonzero(flooded)
    if fl_cells.size:
        if config.min_lake_area > 0:
            size = np.bincount(label[fl_cells], weights=area[fl_cells], minlength=ncomp)
            keep = size >= config.min_lake_area
        else:
            keep = np.bincount(label[fl_cells], minlength=ncomp) >= config.min_lake_cells
        if config.lake_catchment_ratio > 0:
            # A lake's catchment is what drains through its exit cell: the most of any of its cells.
            own = np.bincount(label[fl_cells], weights=area[fl_cells], minlength=ncomp)
            catch = np.zeros(ncomp)
            np.maximum.at(catch, label[fl_cells], drainage_area[fl_cells])
            keep &= catch >= config.lake_catchment_ratio * own
        big = fl_cells[keep[label[fl_cells]]]
        # Number lakes by their lowest cell id: labels of big cells, in order of first appearance.
        _, first = np.unique(label[big], return_index=True)
        firsts = np.sort(big[first])
        lake_of_label = np.full(ncomp, -1, dtype=np.int64)
        lake_of_label[label[firsts]] = np.arange(firsts.size)
        lake[big] = lake_of_label[label[big]]
        if big.size:
            # Per-lake facts in bulk; only building the Lake objects is a loop (one per lake).
            k = firsts.size
            lk = lake[big]
            by_cell = big[np.lexsort((big, lk))]  # grouped by lake, cells ascending
            cuts = np.flatnonzero(np.diff(lake[by_cell])) + 1
            by_eps = big[np.lexsort((big, filled_eps[big], lk))]
            lowest = by_eps[_run_starts(lake[by_eps])]  # each lake's lowest cell on filled_eps
            outlet = down[lowest].tolist()
            level = filled[firsts].tolist()
            lake_area = np.bincount(lk, weights=area[big], minlength=k).tolist()
            for i, cells in enumerate(np.split(by_cell, cuts)):
                lakes.append(Lake(id=i, cells=_frozen(cells), level=level[i], outlet=outlet[i], area=lake_area[i]))

    # Rivers. The Strahler network includes lake cells so orders carry through lakes.
    if config.channel_area > 0:
        network = land & (drainage_area >= config.channel_area)
    else:
        network = land & (flow >= config.river_threshold * total)
    river = network & (lake < 0)
    strahler = np.where(river, _strahler(network, down, depth), 0)
    if config.width_coefficient > 0:
        q = discharge(area, land, down, depth, rainfall, config.uniform_rainfall)
        width = np.where(river, config.width_coefficient * np.maximum(q, 1e-12) ** config.width_exponent, 0.0)
    else:
        width = np.where(river, config.width_scale * np.sqrt(flow / mean_cell), 0.0)
    carved = z.copy()
    base = filled if config.monotone_beds else z
    if config.monotone_beds:
        # Depressions too small for lakes are filled to their spill level, lakes stand at theirs.
        carved = np.where(land, filled, z)
    if river.any() and config.carve_depth > 0:
        cut = config.carve_depth * width[river] / width[river].max()
        # Never carve land below sea level: take at most half of the cell's height above 0.
        carved[river] = base[river] - np.minimum(cut, 0.5 * np.maximum(base[river], 0.0))
    if config.monotone_beds and river.any():
        carved = _monotone_beds(carved, river, down, depth)
    rivers = _river_objects(river, down, flow, width, strahler, lake, land, depth, sites, config, n,
                            edge_cells, edge_corners, corners, area, rng)

    return Drainage(
        filled=filled, filled_eps=filled_eps, downslope=down, inflow=inflow, flow=flow, watershed=watershed,
        outlets=outlets, lake=lake, river=river, river_width=width, strahler=strahler, carved=carved,
        total_input=total, rivers=rivers, lakes=lakes,
    )


def island_discharge(island) -> np.ndarray:
    """The mean discharge through every cell of a generated island, m^3/s: what :func:`drain` made
    its river widths from (``width_coefficient > 0``), recomputed from the island's ``downslope``,
    ``rainfall`` (where the climate stage ran) and cell areas. (n_cells,) float64, 0 at sea; an
    island without hydrology has no ``downslope`` and gets a KeyError naming it."""
    land = np.asarray(island.is_land, dtype=bool)
    down = np.asarray(island.cell_data["downslope"], dtype=np.int64)
    _, depth = _levels(down, np.flatnonzero(land))
    rain = island.cell_data["rainfall"] if "rainfall" in island.cell_data else None
    return discharge(island.area, land, down, depth, rain, island.config.hydrology.uniform_rainfall)


# -- the pipeline stage ------------------------------------------------------------------------------

#: The per-cell attributes the stage adds (the seed's own attributes are never changed).
ATTRIBUTES = (
    Attribute("downslope", "int", "the neighbour the cell drains to; -1 at sea and where land drains off the map",
              minimum=-1),
    Attribute("filled_elevation", "float", "elevation with depressions filled to their spill height "
              "(Priority-Flood); the elevation itself at sea", minimum=-1.0, maximum=1.0, decimals=6),
    Attribute("carved_elevation", "float", "the height the heightmap uses: river beds lowered by up to "
              "carve_depth, lakes at their surface level", minimum=-1.0, maximum=1.0, decimals=6),
    Attribute("flow", "float", "rainfall x area accumulated from every cell upstream, plus springs; what a "
              "sea cell receives from the land", unit="rain x canvas units^2", minimum=0.0, decimals=3),
    Attribute("watershed", "int", "index of the outlet (a sea cell, or the map border) the land cell drains "
              "to; -1 at sea", minimum=-1),
    Attribute("lake", "int", "id of the lake the cell is part of; -1 for none", minimum=-1),
    Attribute("river", "bool", "whether a river runs through the cell (flow at least river_threshold of the "
              "land's total)"),
    Attribute("river_width", "float", "river width, growing as the square root of the flow; 0 off rivers",
              unit="m", minimum=0.0, decimals=3),
    Attribute("strahler", "int", "Strahler order of the river through the cell; 0 off rivers", minimum=0),
)


def hydrology(sites, area, is_land, elevation, is_freshwater, cells, rainfall, settings: HydrologyConfig,
              rng: np.random.Generator | None = None):
    """The hydrology stage: :func:`drain` on the island's cells, with the climate stage's
    ``rainfall`` (mm per year) where the island has one (an optional read), else uniform rain;
    ``rng`` is the stage's own stream, used only by the meanders.

    Returns the :data:`ATTRIBUTES` arrays followed by the ``rivers`` and ``lakes`` products, or
    None when ``settings.enabled`` is false (the island then has none of them, as before hydrology).
    """
    if not settings.enabled:
        return None
    d = drain(sites, area, is_land, elevation, is_freshwater, cells.neighbor_offsets, cells.neighbor_cells,
              cells.is_border, settings, rainfall, edge_cells=cells.edge_cells, edge_corners=cells.edge_corners,
              corners=cells.corners, rng=rng)
    bed = np.where(d.lake >= 0, d.filled, d.carved)
    return (d.downslope, d.filled, bed, d.flow, d.watershed, d.lake, d.river, d.river_width, d.strahler,
            d.rivers, d.lakes)


STAGE = Stage("hydrology", hydrology, reads=("sites", "area", "is_land", "elevation", "is_freshwater", "cells"),
              optional_reads=("rainfall",), writes=(*ATTRIBUTES, "rivers", "lakes"), group="hydrology", settings=HydrologyConfig,
              random=True, optional=True)
