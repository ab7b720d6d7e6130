"""Water routing on the cell graph: steepest strictly lower neighbours, downslope depth levels, flow and discharge accumulated."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .fill import _fill
from .graph import _check_inputs, _land_edges, _path_reduce, _run_starts

__all__ = ["Routing", "route", "discharge"]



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


# -- metre-scale river geometry (meander_amplitude > 0) --------------------------------------------

#: Seconds in a (Julian) year: rainfall in mm/yr over m^2 gives m^3/s.
SECONDS_PER_YEAR = 365.25 * 86400.0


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
