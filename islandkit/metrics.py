"""Geomorphic measures of an island (channel network, Horton, Hack, Flint, hypsometry, slopes, peaks, lakes), with real-world ranges.

The core functions take plain numpy arrays (per-cell arrays of shape (n,), positions (n, 2),
adjacency as CSR ``neighbor_offsets`` (n + 1,) / ``neighbor_cells`` (2e,), and a flow forest
``receiver`` (n,) int64 with -1 at outlets), so they measure any terrain, however it was made.
:func:`island_metrics` reads an :class:`~islandkit.island.Island` and returns every measure of
:data:`METRICS` by name; :func:`format_table` prints them for ``islandkit metrics``.

Units: positions in metres (canvas units x ``meters_per_unit``), heights in metres, areas in m².

Conventions of :func:`island_metrics`:

- The *land network* is the downslope forest restricted to land: a land cell draining to a sea
  cell (or off the map) is an outlet. Drainage area is the sum of cell areas upstream (not the
  rain-weighted ``flow``); *channels* are cells draining at least ``min_area_share`` of the land.
- Terrain height is the ``height`` attribute (metres) where the island has one, else
  ``elevation x height_scale``. The uphill-step check uses the exported surface
  (``carved_elevation x height_scale``) where present.
- Fits are ordinary least squares in log-log space; a measure with too little data is NaN.
"""
from __future__ import annotations

import json
import math
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .flow.graph import owner_of_entries
from .flow.rivers import _strahler

__all__ = [
    "METRICS",
    "flow_forest",
    "drainage_area",
    "strahler_order",
    "upstream_length",
    "receiver_distance",
    "stream_segments",
    "horton_ratios",
    "loglog_fit",
    "hack_exponent",
    "flint_theta",
    "sinuosity",
    "hypsometric_integral",
    "cell_slope",
    "slope_fractions",
    "largest_basin_share",
    "uphill_steps",
    "coast_distance_r2",
    "topographic_prominence",
    "prominent_peaks",
    "lake_measures",
    "biome_share",
    "rasterize",
    "land_iou",
    "biome_agreement",
    "island_metrics",
    "format_table",
    "to_json",
]

_NAN = float("nan")

#: One row per measure of :func:`island_metrics`: (name, description, real-world range as text,
#: low, high); low/high are NaN where the range has no numeric bound.
METRICS: tuple[tuple[str, str, str, float, float], ...] = (
    ("strahler_max_network", "highest Strahler order of the channel network (cells draining >= 0.1 % of the land)",
     "3-6 for an island's largest basin at this threshold", 3.0, 6.0),
    ("strahler_max_rivers", "highest Strahler order of the exported rivers", "3-6", 3.0, 6.0),
    ("bifurcation_ratio", "Horton R_b: exp(-slope) of log(stream count) vs order, top order left out when >= 3 orders",
     "3-5 (Horton 1945, Strahler 1957)", 3.0, 5.0),
    ("length_ratio", "Horton R_l: exp(slope) of log(mean stream length) vs order, same orders as R_b",
     "1.5-3.5", 1.5, 3.5),
    ("area_ratio", "Horton R_a: exp(slope) of log(mean stream drainage area) vs order, same orders as R_b",
     "3-6", 3.0, 6.0),
    ("hack_exponent", "Hack's h: slope of log(longest upstream flow path) vs log(drainage area) over channel cells",
     "0.45-0.65 (Hack 1957; Rigon et al. 1996)", 0.45, 0.65),
    ("flint_theta", "Flint's concavity: -slope of log(channel slope) vs log(drainage area) over channel cells",
     "0.3-0.7 (Flint 1974; Whipple 2004)", 0.3, 0.7),
    ("flint_theta_trunks", "Flint's concavity over trunk channels only (cells draining >= 1 % of the land)",
     "0.3-0.7", 0.3, 0.7),
    ("sinuosity", "median main-stem river length / straight source-to-mouth distance (stems of >= 10 points)",
     "1.1-2 (straight < 1.05, meandering > 1.5)", 1.1, 2.0),
    ("hypsometric_integral", "(area-weighted mean - min) / (max - min) of land height",
     "0.2-0.6 (old, eroded < 0.35; young > 0.6; Strahler 1952)", 0.2, 0.6),
    ("steep_share", "share of land area steeper than 30 degrees (plane fit to a cell and its neighbours)",
     "0-0.25 (rugged volcanic islands up to ~0.3)", 0.0, 0.25),
    ("flat_share", "share of land area flatter than 2 degrees", "0.05-0.4 (coastal plains, valley floors)",
     0.05, 0.4),
    ("largest_basin_share", "land-area share of the largest drainage basin reaching the sea",
     "0.05-0.25 (Shannon 0.20, Golo 0.14, Thames 0.06)", 0.05, 0.25),
    ("uphill_river_steps", "river cells (not lakes) whose receiver's surface is > 0.05 m higher",
     "0 (water does not run uphill)", 0.0, 0.0),
    ("uphill_river_share", "uphill_river_steps / river cells", "0", 0.0, 0.0),
    ("coast_distance_r2", "R² of land height regressed on distance to the nearest coastal sea cell",
     "weak to moderate: 0-0.5", 0.0, 0.5),
    ("prominent_peaks", "peaks with topographic prominence > 10 % of the land's relief",
     "2-20 on a hilly island", 2.0, 20.0),
    ("highest_peak_m", "height of the highest peak above sea level (its prominence), metres",
     "any (Corsica 2706 m, Jamaica 2256 m)", _NAN, _NAN),
    ("lake_count", "number of lakes", "0-many (glaciated land many, young volcanic few)", 0.0, _NAN),
    ("lake_area_share", "lake area / land area",
     "0-0.04 (lakes cover ~3.7 % of ice-free land, Verpoorter et al. 2014)", 0.0, 0.04),
    ("high_lake_share", "share of lake area whose level is above half the highest land height",
     "0-0.3 (lakes gather low)", 0.0, 0.3),
    ("beach_share", "land-area share of a biome named like 'beach' (NaN without one)",
     "0.01-0.1 (a coastal strip; ~31 % of ice-free coasts are sandy, Luijendijk et al. 2018)", 0.01, 0.1),
)
_NAMES = tuple(row[0] for row in METRICS)


# -- the flow forest -------------------------------------------------------------------------------


def flow_forest(receiver: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth and terminal of every node of a flow forest, by pointer jumping (log2(depth) passes).

    Parameters
    ----------
    receiver : (n,) int64, the node each node drains to; -1 for an outlet (a root)

    Returns
    -------
    depth : (n,) int64, steps to the outlet (0 at outlets)
    terminal : (n,) int64, the outlet each node drains to (itself at outlets)

    Raises
    ------
    ValueError
        If ``receiver`` has a cycle or an index out of range.
    """
    r = np.asarray(receiver, dtype=np.int64)
    n = r.size
    if r.size and (r.min() < -1 or r.max() >= n):
        raise ValueError("receiver indices must be -1 or in 0..n-1")
    ids = np.arange(n, dtype=np.int64)
    jump = np.where(r >= 0, r, ids)
    depth = (r >= 0).astype(np.int64)
    active = np.flatnonzero(r >= 0)
    for _ in range(64):
        active = active[r[jump[active]] >= 0]  # nodes whose jump is not yet an outlet
        if active.size == 0:
            return depth, jump
        j = jump[active]
        depth[active] += depth[j]
        jump[active] = jump[j]
    raise ValueError("receiver has a cycle")


def _levels(depth: np.ndarray, cells: np.ndarray, deepest_first: bool = True) -> list[np.ndarray]:
    """``cells`` split into groups of equal depth."""
    if cells.size == 0:
        return []
    d = depth[cells]
    order = np.argsort(-d if deepest_first else d, kind="stable")
    cs, ds = cells[order], d[order]
    return np.split(cs, np.flatnonzero(ds[1:] != ds[:-1]) + 1)


def drainage_area(receiver: np.ndarray, area: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """Drainage area: each node's own area plus that of every node upstream of it.

    One ``np.add.at`` per depth level, deepest first, so O(n) work in O(max depth) numpy calls.

    Parameters
    ----------
    receiver : (n,) int64, -1 at outlets
    area : (n,) float64
    depth : (n,) int64, optional, from :func:`flow_forest`

    Returns
    -------
    (n,) float64
    """
    r = np.asarray(receiver, dtype=np.int64)
    depth = flow_forest(r)[0] if depth is None else depth
    acc = np.array(area, dtype=np.float64)
    for cs in _levels(depth, np.flatnonzero(r >= 0)):
        np.add.at(acc, r[cs], acc[cs])
    return acc


def receiver_distance(receiver: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Distance from each node to its receiver, (n,) float64 (0 at outlets); positions (n, 2)."""
    r = np.asarray(receiver, dtype=np.int64)
    p = np.asarray(positions, dtype=np.float64)
    out = np.zeros(r.size)
    has = r >= 0
    out[has] = np.hypot(*(p[has] - p[r[has]]).T)
    return out


def upstream_length(receiver: np.ndarray, distance: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """Length of the longest flow path from a divide (a node nothing drains into) down to each node.

    Parameters
    ----------
    receiver : (n,) int64, -1 at outlets
    distance : (n,) float64, each node's step length to its receiver (:func:`receiver_distance`)
    depth : (n,) int64, optional

    Returns
    -------
    (n,) float64, 0 at divides
    """
    r = np.asarray(receiver, dtype=np.int64)
    depth = flow_forest(r)[0] if depth is None else depth
    length = np.zeros(r.size)
    for cs in _levels(depth, np.flatnonzero(r >= 0)):
        np.maximum.at(length, r[cs], length[cs] + distance[cs])
    return length


def strahler_order(receiver: np.ndarray, network: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """Strahler order on the ``network`` nodes, one vectorised pass per depth level.

    A node's order is the highest order among its network children, plus one when at least two
    children share that highest order; a node without network children has order 1.

    Parameters
    ----------
    receiver : (n,) int64, -1 at outlets
    network : (n,) bool; must be closed downstream (a network node's receiver is in it or -1),
        as a drainage-area threshold is
    depth : (n,) int64, optional

    Returns
    -------
    (n,) int64, 0 off the network
    """
    r = np.asarray(receiver, dtype=np.int64)
    net = np.asarray(network, dtype=bool)
    depth = flow_forest(r)[0] if depth is None else depth
    # The hydrology stage's own rule (islandkit.flow.rivers), on this network.
    return _strahler(net, r, np.asarray(depth, dtype=np.int64))


def stream_segments(receiver: np.ndarray, order: np.ndarray, distance: np.ndarray,
                    area: np.ndarray | None = None, depth: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The streams of a Strahler-ordered network: maximal runs of connected nodes of one order.

    A stream ends at the node whose receiver is an outlet (-1), off the network, or of a higher
    order; lower-order tributaries join it along the way without ending it.

    Parameters
    ----------
    receiver : (n,) int64
    order : (n,) int64, Strahler orders (:func:`strahler_order`), 0 off the network
    distance : (n,) float64, step length to the receiver; a stream's length is the sum over its
        nodes (so it includes the step from its last node into the next stream)
    area : (n,) float64, optional drainage area; a stream's area is the one at its last node
    depth : (n,) int64, optional

    Returns
    -------
    dict with ``order``, ``length``, ``area`` (NaN without ``area``), each (k,) per stream, and
    ``stream`` (n,) int64, the stream id of every node (-1 off the network)
    """
    r = np.asarray(receiver, dtype=np.int64)
    order = np.asarray(order, dtype=np.int64)
    depth = flow_forest(r)[0] if depth is None else depth
    net = order > 0
    down_order = np.where(r >= 0, order[np.maximum(r, 0)], 0)
    bottom = net & (down_order != order)
    bottoms = np.flatnonzero(bottom)
    stream = np.full(r.size, -1, dtype=np.int64)
    stream[bottoms] = np.arange(bottoms.size)
    for cs in _levels(depth, np.flatnonzero(net & ~bottom), deepest_first=False):
        stream[cs] = stream[r[cs]]  # the receiver is shallower, so already labelled
    length = np.bincount(stream[net], weights=distance[net], minlength=bottoms.size)
    a = np.asarray(area, dtype=np.float64)[bottoms] if area is not None else np.full(bottoms.size, _NAN)
    return {"order": order[bottoms], "length": length, "area": a, "stream": stream}


# -- fits ------------------------------------------------------------------------------------------


def loglog_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares line ``log y = slope * log x + intercept`` over the pairs with x, y > 0.

    Returns
    -------
    slope, intercept : float, NaN when fewer than 2 usable pairs or x does not vary
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    return _line(np.log(x[ok]), np.log(y[ok]))


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    if x.size < 2 or np.ptp(x) == 0:
        return _NAN, _NAN
    xm, ym = x.mean(), y.mean()
    slope = float(((x - xm) * (y - ym)).sum() / ((x - xm) ** 2).sum())
    return slope, float(ym - slope * xm)


def horton_ratios(stream_order: np.ndarray, stream_length: np.ndarray | None = None,
                  stream_area: np.ndarray | None = None) -> dict[str, float]:
    """Horton's bifurcation, length and area ratios from per-stream orders, lengths and areas.

    With N_w the number of streams of order w, R_b = exp(-b) for the least-squares line
    ``log N_w = b w + c``; R_l and R_a are exp of the slopes of log mean length and log mean area
    vs w. The top order (usually a single trunk, whose count and length are set by where the
    coast cuts it) is left out of every fit when there are at least 3 orders.

    Parameters
    ----------
    stream_order : (k,) int64, >= 1
    stream_length, stream_area : (k,) float64, optional

    Returns
    -------
    dict ``bifurcation_ratio``, ``length_ratio``, ``area_ratio``, ``orders`` (NaN where undefined)
    """
    w = np.asarray(stream_order, dtype=np.int64)
    top = int(w.max()) if w.size else 0
    out = {"bifurcation_ratio": _NAN, "length_ratio": _NAN, "area_ratio": _NAN, "orders": float(top)}
    if top < 2:
        return out
    orders = np.arange(1, top if top >= 3 else top + 1)
    counts = np.bincount(w, minlength=top + 1)[orders].astype(np.float64)
    keep = counts > 0
    ws = orders[keep].astype(np.float64)
    out["bifurcation_ratio"] = math.exp(-_line(ws, np.log(counts[keep]))[0])
    for key, values in (("length_ratio", stream_length), ("area_ratio", stream_area)):
        if values is None:
            continue
        means = np.bincount(w, weights=np.asarray(values, dtype=np.float64), minlength=top + 1)[orders][keep]
        means = means / counts[keep]
        ok = means > 0
        out[key] = math.exp(_line(ws[ok], np.log(means[ok]))[0])
    return out


def hack_exponent(drainage_area: np.ndarray, upstream_length: np.ndarray, channel: np.ndarray) -> float:
    """Hack's exponent h of ``L = c A^h`` (Hack 1957), least squares in log-log space.

    Fitted over every channel cell, i.e. along the streams as Hack measured, not only at basin
    outlets (a small island has few large basins); L is the longest flow path from a divide.

    Parameters
    ----------
    drainage_area, upstream_length : (n,) float64
    channel : (n,) bool, the cells fitted

    Returns
    -------
    float, NaN with fewer than two channel cells of positive length
    """
    c = np.asarray(channel, dtype=bool)
    return loglog_fit(drainage_area[c], upstream_length[c])[0]


def flint_theta(drainage_area: np.ndarray, slope: np.ndarray, channel: np.ndarray) -> float:
    """Flint's concavity theta of ``S = k A^-theta`` (Flint 1974): minus the log-log slope.

    Parameters
    ----------
    drainage_area : (n,) float64
    slope : (n,) float64, channel slope (drop to the receiver / distance); only S > 0 is fitted
    channel : (n,) bool, the cells fitted

    Returns
    -------
    float, NaN with fewer than two usable cells
    """
    c = np.asarray(channel, dtype=bool)
    return -loglog_fit(drainage_area[c], slope[c])[0]


def sinuosity(polylines: Sequence[np.ndarray], min_points: int = 10) -> float:
    """Median sinuosity (polyline length / straight distance first to last point) of the polylines
    with at least ``min_points`` points.

    Parameters
    ----------
    polylines : sequence of (k, 2) float64

    Returns
    -------
    float, >= 1; NaN when no polyline qualifies
    """
    values = []
    for p in polylines:
        p = np.asarray(p, dtype=np.float64)
        if len(p) < min_points:
            continue
        chord = float(np.hypot(*(p[-1] - p[0])))
        if chord > 0:
            values.append(float(np.hypot(*np.diff(p, axis=0).T).sum()) / chord)
    return float(np.median(values)) if values else _NAN


# -- the height field ------------------------------------------------------------------------------


def hypsometric_integral(height: np.ndarray, weights: np.ndarray | None = None) -> float:
    """(mean - min) / (max - min) of ``height`` (n,), the mean weighted by ``weights`` (cell areas).

    Strahler (1952): the area-altitude integral; NaN when the heights do not vary.
    """
    h = np.asarray(height, dtype=np.float64)
    if h.size == 0 or np.ptp(h) == 0:
        return _NAN
    mean = np.average(h, weights=weights)
    return float((mean - h.min()) / np.ptp(h))


def cell_slope(positions: np.ndarray, height: np.ndarray, neighbor_offsets: np.ndarray,
               neighbor_cells: np.ndarray) -> np.ndarray:
    """Slope in degrees of the least-squares plane through each cell and its neighbours.

    The plane ``z = a x + b y + c`` is fitted with per-cell normal equations on centred
    coordinates (sums over CSR groups with ``np.bincount``), and each 2x2 system is solved in
    closed form; slope = atan(hypot(a, b)).

    Parameters
    ----------
    positions : (n, 2) float64, metres
    height : (n,) float64, metres
    neighbor_offsets : (n + 1,) int64, neighbor_cells : (2e,) int64

    Returns
    -------
    (n,) float64 degrees, NaN where the points are collinear (fewer than two neighbours)
    """
    p = np.asarray(positions, dtype=np.float64)
    z = np.asarray(height, dtype=np.float64)
    n = z.size
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    ids = np.arange(n, dtype=np.int64)
    row = np.concatenate([ids, np.repeat(ids, np.diff(off))])
    col = np.concatenate([ids, np.asarray(neighbor_cells, dtype=np.int64)])
    cnt = np.bincount(row, minlength=n).astype(np.float64)
    dx, dy, dz = (p[col, 0] - p[row, 0]), (p[col, 1] - p[row, 1]), (z[col] - z[row])  # relative to the cell
    mx, my, mz = (np.bincount(row, w, minlength=n) / cnt for w in (dx, dy, dz))
    dx, dy, dz = dx - mx[row], dy - my[row], dz - mz[row]
    sxx, syy, sxy, sxz, syz = (np.bincount(row, w, minlength=n) for w in (dx * dx, dy * dy, dx * dy, dx * dz, dy * dz))
    det = sxx * syy - sxy * sxy
    scale = np.maximum(sxx * syy, np.finfo(float).tiny)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = (sxz * syy - syz * sxy) / det
        b = (syz * sxx - sxz * sxy) / det
        out = np.degrees(np.arctan(np.hypot(a, b)))
    out[det <= 1e-12 * scale] = _NAN
    return out


def slope_fractions(slope_degrees: np.ndarray, area: np.ndarray, steep: float = 30.0,
                    flat: float = 2.0) -> tuple[float, float]:
    """Shares of the total ``area`` steeper than ``steep`` and flatter than ``flat`` degrees.

    Parameters
    ----------
    slope_degrees, area : (n,) float64 (NaN slopes count in neither share)

    Returns
    -------
    steep_share, flat_share : float
    """
    s = np.asarray(slope_degrees, dtype=np.float64)
    a = np.asarray(area, dtype=np.float64)
    total = a.sum()
    if total <= 0:
        return _NAN, _NAN
    return float(a[s > steep].sum() / total), float(a[s < flat].sum() / total)


def largest_basin_share(basin: np.ndarray, area: np.ndarray, counted: np.ndarray) -> float:
    """Area share of the largest basin among the ``counted`` cells.

    Parameters
    ----------
    basin : (n,) int64, a basin label per cell (the terminal outlet); cells with -1 are in none
    area : (n,) float64
    counted : (n,) bool, the cells whose area is the whole (the land); a basin's area is that of
        its counted cells

    Returns
    -------
    float in [0, 1], NaN when nothing is counted
    """
    c = np.asarray(counted, dtype=bool)
    total = area[c].sum()
    b = basin[c]
    ok = b >= 0
    if total <= 0 or not ok.any():
        return _NAN
    sums = np.bincount(b[ok], weights=area[c][ok])
    return float(sums.max() / total)


def uphill_steps(receiver: np.ndarray, surface: np.ndarray, cells: np.ndarray,
                 tolerance: float = 0.05) -> tuple[int, float]:
    """River cells whose receiver's surface is more than ``tolerance`` (metres) above their own.

    Parameters
    ----------
    receiver : (n,) int64; surface : (n,) float64 metres; cells : (n,) bool, the cells checked

    Returns
    -------
    count : int, share : float (NaN without cells)
    """
    r = np.asarray(receiver, dtype=np.int64)
    c = np.flatnonzero(np.asarray(cells, dtype=bool) & (r >= 0))
    if c.size == 0:
        return 0, _NAN
    up = int(np.count_nonzero(surface[r[c]] > surface[c] + tolerance))
    return up, up / c.size


def coast_distance_r2(positions: np.ndarray, height: np.ndarray, is_land: np.ndarray,
                      neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray,
                      weights: np.ndarray | None = None) -> float:
    """R² of the least-squares line of land height on distance to the nearest coastal sea site.

    Coastal sea cells are sea cells with a land neighbour; distances from a KD-tree of their
    sites. A terrain that is a function of distance inland gives R² near 1.

    Parameters
    ----------
    positions : (n, 2) float64; height : (n,) float64; is_land : (n,) bool; CSR adjacency
    weights : (n,) float64, optional (cell areas)

    Returns
    -------
    float in [0, 1], NaN without land, coast or height variation
    """
    land = np.asarray(is_land, dtype=bool)
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    row = owner_of_entries(off)
    nb = np.asarray(neighbor_cells, dtype=np.int64)
    coast = np.zeros(land.size, dtype=bool)
    coast[row[~land[row] & land[nb]]] = True
    if not coast.any() or land.sum() < 3:
        return _NAN
    p = np.asarray(positions, dtype=np.float64)
    d = cKDTree(p[coast]).query(p[land])[0]
    h = np.asarray(height, dtype=np.float64)[land]
    w = np.ones(h.size) if weights is None else np.asarray(weights, dtype=np.float64)[land]
    dm, hm = np.average(d, weights=w), np.average(h, weights=w)
    vd, vh = np.average((d - dm) ** 2, weights=w), np.average((h - hm) ** 2, weights=w)
    if vd == 0 or vh == 0:
        return _NAN
    cov = np.average((d - dm) * (h - hm), weights=w)
    return float(cov * cov / (vd * vh))


def topographic_prominence(height: np.ndarray, mask: np.ndarray, neighbor_offsets: np.ndarray,
                           neighbor_cells: np.ndarray, base: float = 0.0) -> np.ndarray:
    """Topographic prominence of every peak of the ``mask`` cells on the cell graph.

    A union-find sweep over the graph's edges in order of their lower end, highest first
    (equivalent to adding cells from the top down): when an edge joins two components, the one
    with the lower peak ends there, and its peak's prominence is its height minus the height of
    that lower end (the key col). Components never joined (the highest peak, and the top of any
    separate island) get their height above ``base`` (sea level). Ties are broken by index.

    Parameters
    ----------
    height : (n,) float64; mask : (n,) bool, the cells considered (land); CSR adjacency
    base : float, the level the surroundings are at

    Returns
    -------
    (n,) float64, prominence of peaks, 0 for other mask cells, NaN outside the mask
    """
    h = np.asarray(height, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    n = h.size
    order = np.lexsort((np.arange(n), -h))  # rank 0 = highest
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    u = owner_of_entries(off)
    v = np.asarray(neighbor_cells, dtype=np.int64)
    keep = m[u] & m[v] & (rank[u] > rank[v])  # each edge once, u its lower end
    u, v = u[keep], v[keep]
    by = np.argsort(rank[u], kind="stable")
    parent = list(range(n))
    peak = list(range(n))  # peak (highest cell) of each component root
    rk = rank.tolist()
    hl = h.tolist()
    prom = np.where(m, 0.0, _NAN)
    out = prom.tolist()

    def find(x: int) -> int:
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    for a, b in zip(u[by].tolist(), v[by].tolist()):
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        pa, pb = peak[ra], peak[rb]
        if rk[pa] < rk[pb]:  # ra's peak is higher: rb's ends at col a
            ra, rb, pa, pb = rb, ra, pb, pa
        out[pa] = hl[pa] - hl[a]
        parent[ra] = rb
    for c in np.flatnonzero(m).tolist():  # roots: never joined to anything higher
        if parent[c] == c:
            out[peak[c]] = hl[peak[c]] - base
    return np.asarray(out)


def prominent_peaks(prominence: np.ndarray, relief: float, share: float = 0.1) -> int:
    """Number of peaks whose prominence exceeds ``share`` x ``relief``."""
    p = np.asarray(prominence, dtype=np.float64)
    return int(np.count_nonzero(p > share * relief))


def lake_measures(lake: np.ndarray, surface: np.ndarray, area: np.ndarray, is_land: np.ndarray,
                  top: float) -> tuple[int, float, float]:
    """Lake count, lake area share of the land, and share of lake area above half of ``top``.

    Parameters
    ----------
    lake : (n,) int64, lake id or -1
    surface : (n,) float64, water surface height (metres) on lake cells; a lake's level is the
        highest surface over its cells
    area : (n,) float64; is_land : (n,) bool
    top : float, the highest land height (metres)

    Returns
    -------
    count : int, area_share : float, high_share : float (NaN without lakes)
    """
    lake = np.asarray(lake, dtype=np.int64)
    land_area = area[np.asarray(is_land, dtype=bool)].sum()
    cells = np.flatnonzero(lake >= 0)
    if cells.size == 0:
        return 0, 0.0, _NAN
    ids, inv = np.unique(lake[cells], return_inverse=True)
    level = np.full(ids.size, -np.inf)
    np.maximum.at(level, inv, surface[cells])
    lake_area = np.bincount(inv, weights=area[cells])
    total = lake_area.sum()
    return int(ids.size), float(total / land_area), float(lake_area[level > 0.5 * top].sum() / total)


def biome_share(biome: np.ndarray, names: Sequence[str], area: np.ndarray, is_land: np.ndarray,
                like: str = "beach") -> float:
    """Land-area share of the biomes whose name contains ``like`` (case-insensitive); NaN if none."""
    ids = [i for i, name in enumerate(names) if like.lower() in name.lower()]
    land = np.asarray(is_land, dtype=bool)
    if not ids or area[land].sum() <= 0:
        return _NAN
    return float(area[land & np.isin(biome, ids)].sum() / area[land].sum())


# -- comparing islands -----------------------------------------------------------------------------


def rasterize(positions: np.ndarray, values: np.ndarray, size: float, resolution: int) -> np.ndarray:
    """Nearest-site raster of per-cell ``values`` on ``resolution`` x ``resolution`` pixels over
    the square [0, size]² (pixel centres at (i + 0.5) * size / resolution; row = y).

    Returns
    -------
    (resolution, resolution) array of ``values``' dtype
    """
    if resolution < 1:
        raise ValueError("resolution must be at least 1")
    c = (np.arange(resolution) + 0.5) * (size / resolution)
    gx, gy = np.meshgrid(c, c)
    nearest = cKDTree(np.asarray(positions, dtype=np.float64)).query(np.column_stack([gx.ravel(), gy.ravel()]))[1]
    return np.asarray(values)[nearest].reshape(resolution, resolution)


def _extent(a, b) -> float:
    return float(max(a.canvas_size, b.canvas_size))


def land_iou(a, b, resolution: int = 512) -> float:
    """Intersection over union of two islands' land, rasterised on one common pixel grid.

    Parameters
    ----------
    a, b : Island (anything with ``sites``, ``is_land``, ``canvas_size``)
    resolution : int, pixels per side over the larger canvas

    Returns
    -------
    float in [0, 1]; 1.0 when neither has land
    """
    size = _extent(a, b)
    la = rasterize(a.sites, a.is_land, size, resolution)
    lb = rasterize(b.sites, b.is_land, size, resolution)
    union = np.count_nonzero(la | lb)
    return float(np.count_nonzero(la & lb) / union) if union else 1.0


def biome_agreement(a, b, resolution: int = 512) -> float:
    """Share of the pixels where either island is land on which both have the same biome (by name).

    Parameters
    ----------
    a, b : Island (``sites``, ``is_land``, ``biome``, ``biome_names``, ``canvas_size``)

    Returns
    -------
    float in [0, 1], NaN when neither has land
    """
    size = _extent(a, b)
    names = sorted(set(a.biome_names) | set(b.biome_names))
    ga = np.array([names.index(x) for x in a.biome_names])[np.asarray(a.biome, dtype=np.int64)]
    gb = np.array([names.index(x) for x in b.biome_names])[np.asarray(b.biome, dtype=np.int64)]
    either = rasterize(a.sites, a.is_land, size, resolution) | rasterize(b.sites, b.is_land, size, resolution)
    if not either.any():
        return _NAN
    same = rasterize(a.sites, ga, size, resolution) == rasterize(b.sites, gb, size, resolution)
    return float(np.count_nonzero(same & either) / np.count_nonzero(either))


# -- an island -------------------------------------------------------------------------------------


def island_metrics(island, *, height_scale: float = 150.0, meters_per_unit: float = 1.0,
                   min_area_share: float = 0.001, trunk_area_share: float = 0.01) -> dict[str, float]:
    """Every measure of :data:`METRICS` for one island, by name (NaN where undefined).

    Parameters
    ----------
    island : Island; the hydrology attributes (``downslope``, ...) are needed for the network
        measures, which are NaN without them
    height_scale : float, metres per elevation unit (used when the island has no ``height``)
    meters_per_unit : float, metres per canvas unit
    min_area_share, trunk_area_share : float, drainage-area thresholds of channels and trunks as
        shares of the land area
    """
    if not (height_scale > 0 and meters_per_unit > 0 and 0 < min_area_share <= 1 and 0 < trunk_area_share <= 1):
        raise ValueError("height_scale and meters_per_unit must be > 0, area shares in (0, 1]")
    data = island.cell_data
    land = np.asarray(island.is_land, dtype=bool)
    xy = np.asarray(island.sites, dtype=np.float64) * meters_per_unit
    area = np.asarray(island.area, dtype=np.float64) * meters_per_unit**2
    height = (np.asarray(data["height"], dtype=np.float64) if "height" in data
              else np.asarray(island.elevation, dtype=np.float64) * height_scale)
    off, nbr = island.neighbor_offsets, island.neighbor_cells
    out = dict.fromkeys(_NAMES, _NAN)
    land_area = area[land].sum()
    if not land.any():
        return out
    hl = height[land]
    relief = float(hl.max() - hl.min())

    out["hypsometric_integral"] = hypsometric_integral(hl, area[land])
    slope = cell_slope(xy, np.where(land, height, 0.0), off, nbr)  # sea neighbours at sea level
    out["steep_share"], out["flat_share"] = slope_fractions(slope[land], area[land])
    out["coast_distance_r2"] = coast_distance_r2(xy, height, land, off, nbr, area)
    prom = topographic_prominence(height, land, off, nbr)
    out["prominent_peaks"] = float(prominent_peaks(prom[land], relief))
    out["highest_peak_m"] = float(hl.max())
    if "biome" in data:
        out["beach_share"] = biome_share(data["biome"], island.biome_names, area, land)
    if "downslope" not in data:
        return out

    down = np.asarray(data["downslope"], dtype=np.int64)
    to_land = down >= 0
    to_land[to_land] = land[down[to_land]]
    recv = np.where(land & to_land, down, -1)  # the land network: cells draining to sea are outlets
    depth, _ = flow_forest(recv)
    acc = drainage_area(recv, area, depth)
    dist = receiver_distance(recv, xy)
    channel = land & (acc >= min_area_share * land_area)
    trunk = land & (acc >= trunk_area_share * land_area)
    order = strahler_order(recv, channel, depth)
    out["strahler_max_network"] = float(order.max())
    out["strahler_max_rivers"] = float(np.max(data["strahler"], initial=0)) if "strahler" in data else _NAN
    streams = stream_segments(recv, order, dist, acc, depth)
    horton = horton_ratios(streams["order"], streams["length"], streams["area"])
    for key in ("bifurcation_ratio", "length_ratio", "area_ratio"):
        out[key] = horton[key]
    out["hack_exponent"] = hack_exponent(acc, upstream_length(recv, dist, depth), channel)
    s = np.zeros(land.size)
    has = recv >= 0
    s[has] = (height[has] - height[recv[has]]) / dist[has]
    out["flint_theta"] = flint_theta(acc, s, channel & has)
    out["flint_theta_trunks"] = flint_theta(acc, s, trunk & has)
    rivers = island.products.get("rivers", ())
    out["sinuosity"] = sinuosity([r.points for r in rivers if r.joins == -1])

    _, terminal = flow_forest(np.where(land, down, -1))
    reaches_sea = ~land[terminal]
    out["largest_basin_share"] = largest_basin_share(np.where(land & reaches_sea, terminal, -1), area, land)
    if "river" in data:
        surface = (np.asarray(data["carved_elevation"], dtype=np.float64) * height_scale
                   if "carved_elevation" in data and "height" not in data else height)
        lake = np.asarray(data["lake"]) if "lake" in data else np.full(land.size, -1)
        count, share = uphill_steps(down, surface, np.asarray(data["river"], dtype=bool) & (lake < 0))
        out["uphill_river_steps"], out["uphill_river_share"] = float(count), share
    if "lake" in data:
        water = (np.asarray(data["filled_elevation"], dtype=np.float64) * height_scale
                 if "filled_elevation" in data and "height" not in data else height)
        count, share, high = lake_measures(data["lake"], water, area, land, float(hl.max()))
        out["lake_count"], out["lake_area_share"], out["high_lake_share"] = float(count), share, high
    return out


def _text(value: float) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if float(value).is_integer() and abs(value) < 1e9:
        return f"{int(value)}"
    return f"{value:.3g}" if abs(value) >= 0.001 else f"{value:.2e}"


def format_table(values: dict[str, float]) -> str:
    """One line per measure: name, value, real-world range and, after a '!', whether it is out of
    the range, then the definition."""
    width = max(len(n) for n in _NAMES)
    lines = []
    for name, description, real, low, high in METRICS:
        if name not in values:
            continue
        v = values[name]
        outside = (not math.isnan(v)) and ((not math.isnan(low) and v < low) or (not math.isnan(high) and v > high))
        lines.append(f"{name:<{width}}  {_text(v):>7} {'!' if outside else ' '} real {real}; {description}")
    return "\n".join(lines)


def to_json(values: dict[str, float]) -> str:
    """``values`` as a JSON object; NaN (undefined) becomes null."""
    clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in values.items()}
    return json.dumps(clean, indent=2, allow_nan=False)
