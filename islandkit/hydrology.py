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
import math
from dataclasses import dataclass, field
import heapq
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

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
    "hydrology",
    "ATTRIBUTES",
    "STAGE",
]

_INT64_MIN = np.iinfo(np.int64).min
#: Sentinel "minus infinity" for path maxima of ordered keys; halved so adding a depth cannot wrap.
_KEY_NONE = _INT64_MIN // 2
_SIGN_MASK = np.int64(0x7FFFFFFFFFFFFFFF)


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
    channel_area: float = setting(0.0, "a land cell is a river where its upstream drainage area is at least this "
                                  "(0: river_threshold decides)", low=0.0, high=1e14, unit="m2")
    width_coefficient: float = setting(0.0, "hydraulic geometry: width = width_coefficient x discharge^"
                                       "width_exponent, discharge in m3/s (0: width_scale decides)", low=0.0,
                                       high=1e4, unit="m")
    width_exponent: float = setting(0.5, "exponent b of width = a Q^b (0.5 in most rivers, Leopold & Maddock "
                                    "1953)", low=0.0, high=1.0)
    uniform_rainfall: float = setting(1000.0, "rain for the discharge where the island has no rainfall "
                                      "(climate stage off)", low=0.0, high=1e5, unit="mm/yr")
    meander_amplitude: float = setting(0.0, "river polylines in metres: corner-cut, ending on the shore or the "
                                       "confluence, with seeded bends of this amplitude in river widths "
                                       "(0: one point per cell)", low=0.0, high=100.0)
    meander_wavelength: float = setting(11.0, "length of one meander bend, in river widths (real rivers 7-15)",
                                        low=1.0, high=1000.0)
    min_lake_area: float = setting(0.0, "filled depressions of less area are not lakes (0: min_lake_cells "
                                   "decides)", low=0.0, high=1e14, unit="m2")
    lake_catchment_ratio: float = setting(0.0, "filled depressions draining less than this many times their own "
                                          "area are not lakes (summit ponds have no catchment to feed them; 0: off)",
                                          low=0.0, high=1e6)
    monotone_beds: bool = setting(False, "carved surface: small depressions filled, river beds never rising "
                                  "downstream and meeting lakes at their level")


# -- results ---------------------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    """Mark an array this module just made (a fancy-indexed copy, never an input) read-only."""
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False, slots=True)  # slots: a million-cell map can hold 10^4 of them
class Lake:
    """A filled depression of at least ``min_lake_cells`` cells.

    Attributes
    ----------
    id : int
    cells : (k,) int64, ascending
    level : float, the surface (spill) height; ``filled`` equals it on every lake cell
    outlet : int, the cell outside the lake the water spills into (land rim cell or sea cell)
    area : float, total area of the lake cells
    """

    id: int
    cells: np.ndarray
    level: float
    outlet: int
    area: float


@dataclass(frozen=True, eq=False, slots=True)  # slots: a million-cell map can hold 10^4 of them
class River:
    """One river polyline from its source to its mouth or to the confluence with a bigger river.

    Attributes
    ----------
    id : int
    cells : (k,) int64, source to mouth; a tributary's last cell is the confluence cell on the
        river it ``joins``
    points : (p, 2) float64, one polyline point per cell (sites, smoothed by meander_smoothing,
        p = k); a tributary's last point is exactly the main stem's point at the confluence. With
        ``meander_amplitude > 0`` a finer polyline in metres (p >= 2): from the source site along
        the corner-cut, meandering valley to the middle of the shore edge between the last cell
        and its mouth cell (the canvas border off the map), or to one of the points of the river
        it joins
    flow, width : (p,) float64, per point (width in metres)
    mouth : str, ``"sea"`` or ``"lake"``: where its water finally goes (through the rivers it
        joins). Water leaving the canvas border counts as ``"sea"``.
    mouth_cell : int, the sea or lake cell the river network ends in, -1 for off the map
    joins : int, id of the river this one flows into, -1 for a main stem
    strahler : int, Strahler order of its last own cell
    length : float, polyline length in canvas units
    """

    id: int
    cells: np.ndarray
    points: np.ndarray
    flow: np.ndarray
    width: np.ndarray
    mouth: str
    mouth_cell: int
    joins: int
    strahler: int
    length: float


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


# -- helpers ---------------------------------------------------------------------------------------


def border_cells(n_cells: int, edge_cells: np.ndarray) -> np.ndarray:
    """Which cells touch the canvas border.

    Parameters
    ----------
    n_cells : int
    edge_cells : (e, 2) int64, ``edge_cells[:, 1] == -1`` on the canvas border

    Returns
    -------
    (n_cells,) bool
    """
    edge_cells = np.asarray(edge_cells, dtype=np.int64).reshape(-1, 2)
    out = np.zeros(n_cells, dtype=bool)
    out[edge_cells[edge_cells[:, 1] < 0, 0]] = True
    return out


def _run_starts(a: np.ndarray) -> np.ndarray:
    """(len(a),) bool: True where a sorted array starts a run of equal values."""
    out = np.ones(a.size, dtype=bool)
    out[1:] = a[1:] != a[:-1]
    return out


def _to_key(x: np.ndarray) -> np.ndarray:
    """Map float64 to int64 preserving order, so that key + 1 is the next float up (one ulp)."""
    bits = np.ascontiguousarray(x, dtype=np.float64).view(np.int64)
    return np.where(bits >= 0, bits, -(bits & _SIGN_MASK))


def _from_key(k: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_to_key` (-0.0 comes back as +0.0, which compares equal)."""
    bits = np.where(k >= 0, k, (-k) | _INT64_MIN)
    return bits.astype(np.int64).view(np.float64)


def _path_reduce(parent: np.ndarray, value: np.ndarray, root: int, op) -> tuple[np.ndarray, np.ndarray]:
    """Reduce ``value`` along every node's path to ``root`` by pointer jumping (log2 depth passes).

    Parameters
    ----------
    parent : (N,) int64, ``parent[root] == root``
    value : (N,) values; the root's must be the identity of ``op``
    op : numpy binary ufunc (np.maximum, ...)

    Returns
    -------
    reduced : (N,) op over the node and all its ancestors
    depth : (N,) int64, steps to the root
    """
    jump = parent.copy()
    val = value.copy()
    depth = (np.arange(parent.size) != root).astype(np.int64)
    # Only nodes whose jump has not reached the root still change; shrink the active set as we go
    # so deep trees with few long branches stay cheap.
    active = np.flatnonzero(jump != root)
    while active.size:
        j = jump[active]
        val[active] = op(val[active], val[j])
        depth[active] += depth[j]
        jump[active] = jump[j]
        active = active[jump[active] != root]
    return val, depth


def _land_edges(is_land: np.ndarray, neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(src, dst) of the directed adjacency entries leaving land cells, (k,) int64 each, src ascending.

    Hydrology only ever looks at land cells and their neighbours, so gathering just their CSR rows
    (about 40 % of an island) saves most of the work of expanding the whole adjacency.
    """
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    rows = np.flatnonzero(is_land)
    deg = off[rows + 1] - off[rows]
    src = np.repeat(rows, deg)
    # Entry j of the gathered rows sits at off[row] + (j - start of that row in the gathered list).
    starts = np.cumsum(deg) - deg
    idx = np.arange(src.size, dtype=np.int64) + np.repeat(off[rows] - starts, deg)
    return src, np.asarray(neighbor_cells, dtype=np.int64)[idx]


def _check_inputs(n, elevation, is_land, is_border, neighbor_offsets, neighbor_cells):
    if elevation.shape != (n,) or is_land.shape != (n,) or is_border.shape != (n,):
        raise ValueError("elevation, is_land and is_border must all have shape (n,)")
    if neighbor_offsets.shape != (n + 1,) or neighbor_offsets[0] != 0 or neighbor_offsets[-1] != neighbor_cells.size:
        raise ValueError("neighbor_offsets must be a CSR offset array of shape (n + 1,)")
    if not np.all(np.isfinite(elevation)):
        raise ValueError("elevation must be finite")


# -- depression filling ----------------------------------------------------------------------------


def priority_flood_reference(
    elevation: np.ndarray,
    is_land: np.ndarray,
    is_border: np.ndarray,
    neighbor_offsets: np.ndarray,
    neighbor_cells: np.ndarray,
) -> np.ndarray:
    """Plain heapq Priority-Flood (Barnes, Lehman & Mulla 2014), the oracle of :func:`fill_depressions`.

    Seeds are the sea cells and the land cells on the canvas border, at their own elevation; each
    popped cell floods its unvisited land neighbours to ``max(their elevation, its level)``.

    Parameters
    ----------
    elevation : (n,) float64
    is_land, is_border : (n,) bool
    neighbor_offsets : (n + 1,) int64 and neighbor_cells : (2e,) int64, CSR adjacency

    Returns
    -------
    filled : (n,) float64, ``elevation`` at sea; NaN on land cells no outlet reaches
    """
    z = np.asarray(elevation, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    border = np.asarray(is_border, dtype=bool)
    off = np.asarray(neighbor_offsets).tolist()
    nbr = np.asarray(neighbor_cells).tolist()
    zl = z.tolist()
    filled = [math.nan] * z.size
    done = [False] * z.size
    heap = []
    for c in np.flatnonzero(~land | border).tolist():
        filled[c] = zl[c]
        done[c] = True
        heap.append((zl[c], c))
    heapq.heapify(heap)
    landl = land.tolist()
    while heap:
        level, c = heapq.heappop(heap)
        for v in nbr[off[c]:off[c + 1]]:
            if not done[v] and landl[v]:
                done[v] = True
                f = zl[v] if zl[v] > level else level
                filled[v] = f
                heapq.heappush(heap, (f, v))
    return np.array(filled, dtype=np.float64)


def fill_depressions(
    elevation: np.ndarray,
    is_land: np.ndarray,
    is_border: np.ndarray,
    neighbor_offsets: np.ndarray,
    neighbor_cells: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Priority-Flood filled levels via a minimum spanning tree, and their strict-descent epsilon variant.

    The land cells plus one super node ``S`` (all outlets) form a graph: land-land edges weigh
    ``max(z_u, z_v)``; a land cell's edge to ``S`` weighs the lowest of ``z_u`` (if it touches
    the border) and ``max(z_u, z_s)`` over its sea neighbours ``s``. In any minimum spanning tree
    the path between two nodes is a minimax path, so the filled level of a cell is the largest
    weight on its tree path to ``S``: computed for all cells at once by pointer jumping.

    The epsilon variant raises cells by whole ulps: with ``key`` the order-preserving integer of a
    float, ``key_eps(v) = max(key(filled(v)), key_eps(parent(v)) + 1)`` along the tree (and one
    ulp above the lowest sea neighbour for cells the tree drains into the sea), so a flat or a
    filled depression rises by one ulp per tree step away from its spill point. Unrolled, that is
    ``depth(v) + max over ancestors a of (key(a) - depth(a))``, again one pointer-jumping pass.

    Parameters
    ----------
    elevation : (n,) float64
    is_land, is_border : (n,) bool
    neighbor_offsets : (n + 1,) int64 and neighbor_cells : (2e,) int64, CSR adjacency

    Returns
    -------
    filled : (n,) float64, equal to :func:`priority_flood_reference`; ``elevation`` at sea
    filled_eps : (n,) float64, >= filled; every land cell has a neighbour (its tree parent or a sea
        cell) with strictly lower ``filled_eps``, except border cells draining off the map

    Raises
    ------
    ValueError
        If some land cells can reach neither the sea nor the canvas border.
    """
    z = np.asarray(elevation, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    border = np.asarray(is_border, dtype=bool)
    src, dst = _land_edges(land, neighbor_offsets, neighbor_cells)
    return _fill(z, land, border, src, dst)


def _fill(z, land, border, src, dst):
    """:func:`fill_depressions` on the land adjacency entries ``src -> dst`` of :func:`_land_edges`."""
    n = z.size
    filled = z.copy()
    filled_eps = z.copy()
    land_ids = np.flatnonzero(land)
    nl = land_ids.size
    if nl == 0:
        return filled, filled_eps
    local = np.full(n, -1, dtype=np.int64)
    local[land_ids] = np.arange(nl)

    # Land-land edges once each (src < dst); weight max of the two elevations.
    to_land = land[dst]
    ll = to_land & (src < dst)
    a, b = local[src[ll]], local[dst[ll]]

    # Each land cell's cheapest way out: off the map at its own level, or over its lowest sea neighbour.
    out_w = np.full(nl, np.inf)
    out_w[local[land_ids[border[land_ids]]]] = z[land_ids[border[land_ids]]]
    ls = ~to_land
    lowest_sea = np.full(nl, np.inf)
    np.minimum.at(lowest_sea, local[src[ls]], z[dst[ls]])
    out_w = np.minimum(out_w, np.maximum(z[land_ids], lowest_sea))
    has_out = np.isfinite(out_w)
    super_node = nl

    # scipy's MST reads 0 as "no edge" and an MST depends only on the order of the weights, so
    # weigh edges by ranks 1, 2, ... Every weight is the elevation of one cell (a land cell or a
    # coastal cell's lowest sea neighbour), so ranking those values (ties broken by position) and
    # taking max/min of ranks where the weights take max/min of values refines the weight order:
    # an MST under the ranks is an MST under the weights, at the cost of one sort of ~n_land values.
    coast = np.isfinite(lowest_sea)
    vals = np.concatenate([z[land_ids], lowest_sea[coast]])
    r = np.empty(vals.size, dtype=np.int64)
    r[np.argsort(vals, kind="stable")] = np.arange(1, vals.size + 1)
    r_land = r[:nl]
    big = np.int64(vals.size + 1)
    r_sea = np.full(nl, big)
    r_sea[coast] = np.maximum(r_land[coast], r[nl:])
    r_out = np.where(border[land_ids], r_land, big)
    r_out = np.minimum(r_out, r_sea)
    rank = np.concatenate([np.maximum(r_land[a], r_land[b]), r_out[has_out]])
    a = np.concatenate([a, np.flatnonzero(has_out)])
    b = np.concatenate([b, np.full(int(has_out.sum()), super_node)])
    graph = coo_matrix((rank.astype(np.float64), (a, b)), shape=(nl + 1, nl + 1)).tocsr()
    tree = minimum_spanning_tree(graph, overwrite=True)  # graph is ours; skip the copy
    _, pred = breadth_first_order(tree, super_node, directed=False, return_predecessors=True)
    parent = pred.astype(np.int64)
    parent[super_node] = super_node
    if np.any(parent[:nl] < 0):
        raise ValueError("some land cells reach neither the sea nor the canvas border")

    # Weight of each node's tree edge to its parent, recomputed from elevations (exact values).
    zl = np.append(z[land_ids], -np.inf)
    p = parent[:nl]
    to_super = p == super_node
    w_up = np.where(to_super, out_w, np.maximum(zl[:nl], zl[p]))
    # Epsilon variant in ulps. Cells the tree drains straight into the sea (not off the border)
    # must also stand one ulp above their lowest sea neighbour, so that drop is strict; their
    # filled level is max(z, lowest sea) already, so this adds at most one ulp.
    key = _to_key(w_up)
    sea_next = to_super & ~border[land_ids]
    key = np.where(sea_next, np.maximum(key, _to_key(np.where(sea_next, lowest_sea, 0.0)) + 1), key)
    level, key_eps = _tree_levels(parent, np.append(w_up, -np.inf), np.append(key, _KEY_NONE), super_node)
    filled[land_ids] = level[:nl]
    filled_eps[land_ids] = _from_key(key_eps[:nl])
    return filled, filled_eps


def _tree_levels(parent, w_up, key_up, root):
    """Filled level and epsilon key of every tree node, in one pointer-jumping pass.

    ``level(v) = max of w_up over v's path to the root`` and
    ``key_eps(v) = max(key_up(v), key_eps(parent(v)) + 1)``, which unrolls to the max over path
    nodes ``b`` of ``key_up(b) + dist(v, b)`` (a max-plus path reduction). Since ``key_up`` is the
    order-preserving integer of ``w_up`` (raised at sea edges), ``key_eps(v) >= key(level(v))``.

    Parameters
    ----------
    parent : (N,) int64, ``parent[root] == root``
    w_up : (N,) float64, weight of the edge to the parent (``-inf`` at the root)
    key_up : (N,) int64 (``_KEY_NONE`` at the root)

    Returns
    -------
    level : (N,) float64 and key_eps : (N,) int64
    """
    jump = parent.copy()
    level = w_up.copy()
    best = key_up.copy()
    span = (np.arange(parent.size) != root).astype(np.int64)  # dist(v, jump(v))
    active = np.flatnonzero(jump != root)
    while active.size:
        j = jump[active]
        # Right-hand sides read the previous round's arrays before any assignment.
        level[active] = np.maximum(level[active], level[j])
        best[active] = np.maximum(best[active], best[j] + span[active])
        span[active] += span[j]
        jump[active] = jump[j]
        active = active[jump[active] != root]
    return level, best


# -- drainage --------------------------------------------------------------------------------------


def _steepest_lower(z_eps, sites, src, dst):
    """Each land cell's steepest strictly lower neighbour on ``z_eps`` (lowest id on ties), else -1.

    ``src -> dst`` are the land adjacency entries of :func:`_land_edges`.
    """
    n = z_eps.size
    down = np.full(n, -1, dtype=np.int64)
    drop = z_eps[src] - z_eps[dst]
    lower = drop > 0
    src, dst, drop = src[lower], dst[lower], drop[lower]
    if src.size == 0:
        return down
    # sqrt(dx^2 + dy^2) on separate coordinate gathers: np.hypot and (k, 2) gathers cost 3x more.
    x, y = sites[:, 0], sites[:, 1]
    dx, dy = x[src] - x[dst], y[src] - y[dst]
    dist = np.sqrt(dx * dx + dy * dy)
    # Coincident sites would divide by zero; any positive drop over them is "infinitely steep".
    slope = drop / np.maximum(dist, np.finfo(np.float64).tiny)
    # src is sorted, so segment maxima with reduceat over the starts of each source's run.
    starts = np.flatnonzero(_run_starts(src))
    best = np.maximum.reduceat(slope, starts)
    best_of = np.repeat(best, np.diff(np.append(starts, src.size)))
    hit = np.flatnonzero(slope == best_of)
    first = hit[_run_starts(src[hit])]
    down[src[first]] = dst[first]
    return down


def _levels(down: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Terminal cell and depth of ``nodes`` in the forest ``down`` ((n,) int64, -1 = terminal).

    Parameters
    ----------
    down : (n,) int64
    nodes : (k,) int64, ascending; every cell outside ``nodes`` that a node drains to must be
        terminal (true for land cells, which drain to land or to sea cells)

    Returns
    -------
    terminal : (n,) int64, the cell each cell's ``down`` path ends at (itself outside ``nodes``)
    depth : (n,) int64, steps to it (0 outside ``nodes``)
    """
    n = down.size
    k = nodes.size
    terminal = np.arange(n, dtype=np.int64)
    depth = np.zeros(n, dtype=np.int64)
    if k == 0:
        return terminal, depth
    local = np.full(n + 1, -1, dtype=np.int64)  # slot n answers for down == -1
    local[nodes] = np.arange(k)
    d = down[nodes]
    lp = local[d]  # d == -1 reads slot n
    root = k
    parent = np.append(np.where(lp >= 0, lp, root), root)
    # Nodes whose parent is the root carry their terminal up: the cell outside they drain to, or
    # themselves when they drain nowhere; the path maximum of those ids is every node's terminal.
    val = np.append(np.where(lp >= 0, -1, np.where(d >= 0, d, nodes)), -1)
    term, steps = _path_reduce(parent, val, root, np.maximum)
    term = term[:k]
    terminal[nodes] = term
    # The step to the root is a real step when it goes to an outside cell, not when it is "nowhere".
    depth[nodes] = steps[:k] - (local[term] >= 0)
    return terminal, depth


def _by_depth(cells: np.ndarray, depth: np.ndarray) -> list[np.ndarray]:
    """Split ``cells`` into groups of equal depth, deepest group first."""
    if cells.size == 0:
        return []
    d = depth[cells]
    order = np.argsort(-d, kind="stable")
    cs, ds = cells[order], d[order]
    cuts = np.flatnonzero(ds[1:] != ds[:-1]) + 1
    return np.split(cs, cuts)


def _strahler(network: np.ndarray, down: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Strahler order on the sub-forest of ``network`` cells (0 elsewhere), one pass per depth."""
    n = down.size
    order = np.zeros(n, dtype=np.int64)
    best = np.zeros(n, dtype=np.int64)  # highest order among network children
    count = np.zeros(n, dtype=np.int64)  # how many children reach it
    for cs in _by_depth(np.flatnonzero(network), depth):
        # Children (one level deeper) are final, so this level's orders are too.
        order[cs] = np.where(count[cs] >= 2, best[cs] + 1, np.maximum(best[cs], 1))
        d = down[cs]
        ok = d >= 0
        ok[ok] = network[d[ok]]
        c2, d2 = cs[ok], d[ok]
        np.maximum.at(best, d2, order[c2])
        hit = order[c2] == best[d2]
        np.add.at(count, d2[hit], 1)
    return order


def _midpoints(pairs_a, pairs_b, sites, n, edge_cells, edge_corners, corners):
    """Midpoint of the edge shared by cells a and b: the Voronoi edge if given, else the site midpoint.

    Parameters
    ----------
    pairs_a, pairs_b : (k,) int64, adjacent cells
    edge_cells, edge_corners : (e, 2) int64 and corners : (m, 2) float64, or None

    Returns
    -------
    (k, 2) float64
    """
    mid = 0.5 * (sites[pairs_a] + sites[pairs_b])
    if edge_cells is None or pairs_a.size == 0:
        return mid
    ec = np.asarray(edge_cells, dtype=np.int64)
    # Only edges of the queried cells matter: keep those before sorting (rivers are a few % of cells).
    wanted = np.zeros(n + 1, dtype=bool)  # slot n stands for the border's -1
    wanted[pairs_a] = True
    wanted[pairs_b] = True
    sel = np.flatnonzero(wanted[ec[:, 0]] & wanted[ec[:, 1]] & (ec[:, 1] >= 0))
    lo, hi = np.minimum(ec[sel, 0], ec[sel, 1]), np.maximum(ec[sel, 0], ec[sel, 1])
    keys = lo * n + hi
    order = np.argsort(keys)
    keys, sel = keys[order], sel[order]
    if keys.size == 0:
        return mid
    q = np.minimum(pairs_a, pairs_b) * n + np.maximum(pairs_a, pairs_b)
    pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
    found = keys[pos] == q
    ends = np.asarray(edge_corners, dtype=np.int64)[sel[pos[found]]]
    c = np.asarray(corners, dtype=np.float64)
    mid[found] = 0.5 * (c[ends[:, 0]] + c[ends[:, 1]])
    return mid


def _empty(z: np.ndarray) -> Drainage:
    n = z.size
    z = z.copy()
    return Drainage(
        filled=z, filled_eps=z, downslope=np.full(n, -1, np.int64), inflow=np.zeros(n), flow=np.zeros(n),
        watershed=np.full(n, -1, np.int64), outlets=np.zeros(0, np.int64), lake=np.full(n, -1, np.int64),
        river=np.zeros(n, bool), river_width=np.zeros(n), strahler=np.zeros(n, np.int64), carved=z,
        total_input=0.0,
    )


class Routing(NamedTuple):
    """The water routing of :func:`route`: every array (n,), per cell (see :class:`Drainage`).

    ``terminal`` is the cell each cell's downslope path ends at (a sea cell, a border outlet, or
    the cell itself outside the land); ``depth`` the number of downslope steps to it (0 off land
    and at border outlets), so a cell's downslope neighbour is always one step shallower;
    ``mean_cell`` the mean land cell's rain x area (1.0 for a rainless map).
    """

    filled: np.ndarray
    filled_eps: np.ndarray
    downslope: np.ndarray
    inflow: np.ndarray
    flow: np.ndarray
    terminal: np.ndarray
    depth: np.ndarray
    total_input: float
    mean_cell: float


def route(sites, area, is_land, elevation, is_freshwater, neighbor_offsets, neighbor_cells, is_border,
          spring_flow: float = 1.0, rainfall=None) -> Routing:
    """Fill depressions, route water downslope and accumulate flow: the first steps of :func:`drain`
    without lakes, rivers or watersheds (what erosion needs once per pass).

    Parameters are those of :func:`drain` (``spring_flow`` as in :class:`HydrologyConfig`); there
    must be land.

    Returns
    -------
    Routing
    """
    sites = np.asarray(sites, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    z = np.asarray(elevation, dtype=np.float64)
    border = np.asarray(is_border, dtype=bool)
    _check_inputs(z.size, z, land, border, np.asarray(neighbor_offsets, dtype=np.int64),
                  np.asarray(neighbor_cells, dtype=np.int64))
    src, dst = _land_edges(land, neighbor_offsets, neighbor_cells)
    return _route(sites, np.asarray(area, dtype=np.float64), land, z, np.asarray(is_freshwater, dtype=bool),
                  border, spring_flow, rainfall, src, dst)


def _route(sites, area, land, z, fresh, border, spring_flow, rainfall, src, dst) -> Routing:
    n = z.size
    filled, filled_eps = _fill(z, land, border, src, dst)
    down = _steepest_lower(filled_eps, sites, src, dst)

    # Inputs: rain x area on land, springs as multiples of the mean land cell's input.
    rain = np.ones(n) if rainfall is None else np.asarray(rainfall, dtype=np.float64)
    if rain.shape != (n,) or not np.all(np.isfinite(rain[land])) or np.any(rain[land] < 0):
        raise ValueError("rainfall must have shape (n,) and be finite and >= 0 on land")
    inflow = np.where(land, rain * area, 0.0)
    # A zero-rain map still needs a unit for spring flow and widths.
    mean_cell = float(inflow[land].mean()) or 1.0
    inflow = inflow + np.where(land & fresh, spring_flow * mean_cell, 0.0)
    total = float(inflow[land].sum())

    terminal, depth = _levels(down, np.flatnonzero(land))
    flow = inflow.copy()
    # Every upstream cell is deeper than the cell it drains to, so one pass per depth, deepest first.
    for cs in _by_depth(np.flatnonzero(depth > 0), depth):
        np.add.at(flow, down[cs], flow[cs])
    return Routing(filled, filled_eps, down, inflow, flow, terminal, depth, total, mean_cell)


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


def _river_objects(river, down, flow, width, strahler, lake, land, depth, sites, config, n,
                   edge_cells, edge_corners, corners, area=None, rng=None) -> list[River]:
    """Cut the river forest into polylines: at each confluence the biggest inflow continues."""
    rc = np.flatnonzero(river)
    if rc.size == 0:
        return []
    d = down[rc]
    into_river = d >= 0
    into_river[into_river] = river[d[into_river]]
    # Main child of each confluence: largest flow, then lowest id.
    kids, parents = rc[into_river], d[into_river]
    o = np.lexsort((kids, -flow[kids], parents))
    kids, parents = kids[o], parents[o]
    first = _run_starts(parents)
    main_child = np.full(n, -1, dtype=np.int64)
    main_child[parents[first]] = kids[first]
    # Chain links: a cell continues into its downslope cell when it is that cell's main child.
    nxt = np.full(n, -1, dtype=np.int64)
    cont = main_child[np.maximum(down[rc], 0)] == rc
    cont &= down[rc] >= 0
    nxt[rc[cont]] = down[rc[cont]]
    tail_of, _ = _levels(nxt, rc)  # reuse: terminal of the "continue" forest is each chain's tail

    # Points: inner cells pulled towards the mean of the midpoints of the edges they cross.
    s = config.meander_smoothing
    pts = sites.copy()
    up = main_child[rc]
    dn = down[rc]
    has_up, has_dn = up >= 0, dn >= 0
    m_up = _midpoints(rc[has_up], up[has_up], sites, n, edge_cells, edge_corners, corners)
    m_dn = _midpoints(rc[has_dn], dn[has_dn], sites, n, edge_cells, edge_corners, corners)
    acc = np.zeros((rc.size, 2))
    cnt = np.zeros(rc.size)
    acc[has_up] += m_up
    cnt[has_up] += 1
    acc[has_dn] += m_dn
    cnt[has_dn] += 1
    inner = has_up  # sources stay on their site
    pts[rc[inner]] = (1 - s) * sites[rc[inner]] + s * acc[inner] / cnt[inner, None]

    # Group river cells by chain tail, source first (deeper = further upstream).
    t = tail_of[rc]
    o = np.lexsort((-depth[rc], t))
    cs, ts = rc[o], t[o]
    start = _run_starts(ts)
    heads, tails = cs[start], ts[start]
    nch = tails.size
    # Deterministic ids: biggest flow at the tail first, then lowest source cell.
    by_id = np.lexsort((heads, -flow[tails]))
    new_id = np.empty(nch, dtype=np.int64)
    new_id[by_id] = np.arange(nch)
    cid = new_id[np.cumsum(start) - 1]
    chain_of_cell = np.full(n, -1, dtype=np.int64)
    chain_of_cell[cs] = cid
    o = np.argsort(cid, kind="stable")  # stable: keeps each chain source first
    cs, cid = cs[o], cid[o]
    tails = tails[by_id]

    # Where each chain's water goes next: a bigger river (a tributary), a lake, or the sea / off
    # the map across the canvas border (the sea beyond the canvas).
    dc = down[tails]
    safe = np.maximum(dc, 0)
    trib = (dc >= 0) & river[safe]
    joins = np.where(trib, chain_of_cell[safe], -1)
    into_lake = (dc >= 0) & ~trib & (lake[safe] >= 0)
    # Tributaries take their main stem's mouth: jump along joins to the chain that leaves the network.
    final = np.where(trib, joins, np.arange(nch))
    while True:
        nxt = final[final]
        if np.array_equal(nxt, final):
            break
        final = nxt
    mouth_lake = into_lake[final].tolist()
    mouth_cell = dc[final].tolist()

    # One array of all polylines: each tributary gets its confluence cell appended.
    counts = np.bincount(cid, minlength=nch)
    ext = np.insert(cs, np.cumsum(counts)[trib], dc[trib])
    ext_counts = counts + trib
    ext_id = np.repeat(np.arange(nch), ext_counts)
    p = pts[ext]
    seg = np.sqrt(((p[1:] - p[:-1]) ** 2).sum(axis=1))
    same = ext_id[1:] == ext_id[:-1]
    length = np.bincount(ext_id[1:][same], weights=seg[same], minlength=nch).tolist()
    cuts = np.cumsum(ext_counts)[:-1]
    cells_l = np.split(ext, cuts)
    pts_l = np.split(p, cuts)
    flow_l = np.split(flow[ext], cuts)
    width_l = np.split(width[ext], cuts)
    order_l = strahler[tails].tolist()
    joins_l = joins.tolist()
    if config.meander_amplitude > 0:
        pts_l, flow_l, width_l = _metre_polylines(
            cells_l, joins_l, dc.tolist(), pts, flow, width, area, sites, config, n, edge_cells, edge_corners,
            corners, rng if rng is not None else np.random.default_rng(0))
        length = [float(np.sqrt((np.diff(q, axis=0) ** 2).sum(axis=1)).sum()) for q in pts_l]
    return [
        River(id=i, cells=_frozen(cells_l[i]), points=_frozen(pts_l[i]), flow=_frozen(flow_l[i]),
              width=_frozen(width_l[i]), mouth="lake" if mouth_lake[i] else "sea", mouth_cell=mouth_cell[i],
              joins=joins_l[i], strahler=order_l[i], length=length[i])
        for i in range(nch)
    ]


# -- metre-scale river geometry (meander_amplitude > 0) --------------------------------------------

#: Seconds in a (Julian) year: rainfall in mm/yr over m^2 gives m^3/s.
SECONDS_PER_YEAR = 365.25 * 86400.0
#: Meander bends never reach further than this share of a cell's size (sqrt of its area) from the
#: valley line, so a river stays among its own cells and their neighbours.
MEANDER_REACH = 0.3
#: The smallest meander amplitude, metres.
MIN_BEND = 1.0
#: The most meander bends drawn along one cell of a river.
MAX_BENDS_PER_CELL = 4.0
#: Polyline points per meander wavelength, and at least this many per cell size.
POINTS_PER_BEND, POINTS_PER_CELL = 8, 4


def _accumulate(values: np.ndarray, down: np.ndarray, depth: np.ndarray, land: np.ndarray) -> np.ndarray:
    """``values`` summed over every land cell upstream (the cell itself included), one pass per depth."""
    acc = np.array(values, dtype=np.float64)
    for cs in _by_depth(np.flatnonzero(land & (depth > 0)), depth):
        np.add.at(acc, down[cs], acc[cs])
    return acc


def discharge(area, is_land, downslope, depth, rainfall=None, uniform_rainfall: float = 1000.0) -> np.ndarray:
    """Mean discharge in m^3/s through each cell: rainfall (mm/yr; ``uniform_rainfall`` where None)
    times area (m^2), summed upstream along ``downslope`` (``depth`` as in :class:`Routing`)."""
    land = np.asarray(is_land, dtype=bool)
    rain = (np.full(land.size, float(uniform_rainfall)) if rainfall is None
            else np.asarray(rainfall, dtype=np.float64))
    runoff = np.where(land, np.where(land, rain, 0.0) * 1e-3 * np.asarray(area, dtype=np.float64), 0.0)
    return _accumulate(runoff, downslope, depth, land) / SECONDS_PER_YEAR


def _monotone_beds(bed: np.ndarray, river: np.ndarray, down: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """River beds that never rise downstream: first each river cell is lowered to the lowest bed
    upstream of it (sources to mouths, one pass per depth), then each is raised to its receiver's
    surface (mouths to sources), so a river meets a lake at its level and the sea above its floor."""
    bed = bed.copy()
    levels = _by_depth(np.flatnonzero(river), depth)
    for cs in levels:
        d = down[cs]
        ok = d >= 0
        ok[ok] = river[d[ok]]
        np.minimum.at(bed, d[ok], bed[cs[ok]])
    for cs in reversed(levels):
        d = down[cs]
        ok = d >= 0
        bed[cs[ok]] = np.maximum(bed[cs[ok]], bed[d[ok]])
    return bed


def _chaikin(p: np.ndarray, u: np.ndarray, rounds: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Chaikin corner cutting of an open polyline, end points kept; ``u`` rides along."""
    for _ in range(rounds):
        if len(p) < 3:
            break
        a, b = p[:-1], p[1:]
        q = np.empty((2 * len(a), 2))
        q[0::2], q[1::2] = 0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b
        ua, ub = u[:-1], u[1:]
        v = np.empty(2 * len(ua))
        v[0::2], v[1::2] = 0.75 * ua + 0.25 * ub, 0.25 * ua + 0.75 * ub
        p = np.vstack([p[:1], q[1:-1], p[-1:]])
        u = np.concatenate([u[:1], v[1:-1], u[-1:]])
    return p, u


def _cumulative(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Trapezoid integral of ``x`` over ``s`` from the first point."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(s))])


def _meander(c: np.ndarray, u: np.ndarray, width: np.ndarray, size: np.ndarray, config, r: np.ndarray):
    """Resample the valley line ``c`` (parameter ``u``; ``width``, ``size`` (cell size, metres) at
    each point) and bend it sideways by a seeded meander: amplitude ``meander_amplitude`` widths
    (at most :data:`MEANDER_REACH` of a cell size), wavelength ``meander_wavelength / meander_amplitude``
    amplitudes, both wandering by up to 30 %, fading out at the two ends (which stay put)."""
    s = np.concatenate([[0.0], np.cumsum(np.sqrt((np.diff(c, axis=0) ** 2).sum(axis=1)))])
    total = s[-1]
    if total <= 0:
        return c, u
    amp = np.minimum(config.meander_amplitude * width, MEANDER_REACH * size)
    # A brook narrower than MIN_BEND / meander_amplitude still bends by MIN_BEND metres (bends
    # finer than that no map shows, and they would cost many points).
    amp = np.maximum(amp, np.minimum(MIN_BEND, MEANDER_REACH * size))
    # At most MAX_BENDS_PER_CELL bends a cell: finer ones no map shows, and the point count must
    # stay in proportion to the cells whatever the settings (a 1-width wavelength on a wide river
    # of a huge canvas would otherwise ask for millions of points).
    wave = np.maximum(config.meander_wavelength / config.meander_amplitude * amp, size / MAX_BENDS_PER_CELL)
    phase0 = _cumulative(2 * np.pi / wave, s)
    phase = phase0 + 0.8 * np.sin(phase0 / 3.1 + r[0]) + r[1]
    swing = amp * (1.0 + 0.3 * np.sin(phase0 / 4.3 + r[2]))
    count = _cumulative(np.maximum(POINTS_PER_BEND / wave, POINTS_PER_CELL / size), s)
    m = max(int(np.ceil(count[-1])), 2) + 1
    sj = np.interp(np.linspace(0.0, count[-1], m), count, s)
    sj[0], sj[-1] = 0.0, total
    x = np.column_stack([np.interp(sj, s, c[:, 0]), np.interp(sj, s, c[:, 1])])
    uj = np.interp(sj, s, u)
    t = np.clip(np.minimum(sj, total - sj) / (0.5 * np.interp(sj, s, wave)), 0.0, 1.0)
    off = np.interp(sj, s, swing) * t * t * (3 - 2 * t) * np.sin(np.interp(sj, s, phase))
    tan = np.gradient(x, axis=0)
    norm = np.sqrt((tan ** 2).sum(axis=1))
    normal = np.column_stack([-tan[:, 1], tan[:, 0]]) / np.maximum(norm, 1e-300)[:, None]
    p = x + off[:, None] * normal
    p[0], p[-1] = c[0], c[-1]
    return p, uj


def _mouth_points(tails, mouth_cells, sites, n, edge_cells, edge_corners, corners) -> list:
    """Where each main stem meets the sea, a lake or the canvas border: the middle of the Voronoi
    edge between its last cell and the mouth cell (the border edge nearest its site off the map);
    None where the edges are not known and the river leaves the map."""
    tails = np.asarray(tails, dtype=np.int64)
    mc = np.asarray(mouth_cells, dtype=np.int64)
    out = [None] * tails.size
    inside = np.flatnonzero(mc >= 0)
    mids = _midpoints(tails[inside], mc[inside], sites, n, edge_cells, edge_corners, corners)
    for k, i in enumerate(inside.tolist()):
        out[i] = mids[k]
    off = np.flatnonzero(mc < 0)
    if off.size and edge_cells is not None:
        ec = np.asarray(edge_cells, dtype=np.int64)
        rows = np.flatnonzero(ec[:, 1] < 0)
        c = np.asarray(corners, dtype=np.float64)
        ends = np.asarray(edge_corners, dtype=np.int64)[rows]
        mid = 0.5 * (c[ends[:, 0]] + c[ends[:, 1]])
        for i in off.tolist():
            mine = np.flatnonzero(ec[rows, 0] == tails[i])
            if mine.size:
                dist = ((mid[mine] - sites[tails[i]]) ** 2).sum(axis=1)
                out[i] = mid[mine[int(np.argmin(dist))]]
    return out


def _metre_polylines(cells_l, joins_l, mouth_l, pts, flow, width, area, sites, config, n, edge_cells,
                     edge_corners, corners, rng):
    """Polylines in metres with bends finer than a cell: corner-cut valley lines bent by a seeded
    meander, main stems ending on the shore (the edge to the sea or lake cell, or the canvas
    border), tributaries exactly on a point of the river they join; a river with one point of its
    own is the straight line from its site to that end. Per-point flow and width follow the cells."""
    nch = len(cells_l)
    rand = rng.random((nch, 3)) * 2 * np.pi
    size = np.sqrt(np.asarray(area, dtype=np.float64))
    if corners is not None and len(corners):
        lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    else:
        lo, hi = sites.min(axis=0), sites.max(axis=0)
    mains = [i for i in range(nch) if joins_l[i] < 0]
    mouths = _mouth_points([cells_l[i][-1] for i in mains], [mouth_l[i] for i in mains], sites, n,
                           edge_cells, edge_corners, corners)
    mouth_of = dict(zip(mains, mouths))
    # Rivers before their tributaries: by the number of joins to a main stem.
    level = [0] * nch
    for i in range(nch):
        j, k = i, 0
        while joins_l[j] >= 0:
            j, k = joins_l[j], k + 1
        level[i] = k
    pts_l, flow_l, width_l = [None] * nch, [None] * nch, [None] * nch
    u_l = [None] * nch
    for i in sorted(range(nch), key=lambda i: (level[i], i)):
        c = cells_l[i]
        if joins_l[i] >= 0:
            j = joins_l[i]
            pos = int(np.flatnonzero(cells_l[j] == c[-1])[0])
            at = int(np.argmin(np.abs(u_l[j] - pos)))
            base = np.vstack([pts[c[:-1]], pts_l[j][at:at + 1]])
            cell_of = c
        else:
            end = mouth_of[i]
            base = pts[c] if end is None else np.vstack([pts[c], end[None]])
            cell_of = c if end is None else np.append(c, c[-1])
        u = np.arange(len(base), dtype=np.float64)
        if len(base) > 2:
            dense, du = _chaikin(base, u)
            idx = np.arange(len(cell_of))
            p, u = _meander(dense, du, np.interp(du, idx, width[cell_of]), np.interp(du, idx, size[cell_of]),
                            config, rand[i])
            end_point = p[-1].copy()
            p = np.clip(p, lo, hi)
            p[-1] = end_point  # the shore or confluence point itself (on the canvas already)
        else:
            p = base.copy()
        idx = np.arange(len(cell_of))
        pts_l[i], u_l[i] = _frozen(p), u
        flow_l[i] = _frozen(np.interp(u, idx, flow[cell_of]))
        width_l[i] = _frozen(np.interp(u, idx, width[cell_of]))
    return pts_l, flow_l, width_l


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
