"""Landscape-evolution kernels on the cell graph: drainage, implicit stream power, hillslope diffusion, sediment fill.

Plain arrays in, plain arrays out; nothing here knows about stages or settings. The model is
the one of Braun & Willett (2013) and Cordonnier et al. (2016) on an irregular graph, with the
conventions of fastscapelib (which the tests use as the oracle):

* **Receivers** (:func:`receivers`): every node that is not a base level drains to its
  steepest strictly lower neighbour (slope = drop / site distance, lowest CSR position on ties);
  base-level nodes and pits are their own receiver, at distance 0.
* **Stack** (:func:`stack`): the nodes grouped by their number of receiver steps to a base level
  (or pit), outlets first. Every pass over the drainage below is one vectorised step per
  depth level, never one Python step per node.
* **Drainage area** (:func:`accumulate`): the sum of ``area`` over each node and every node
  upstream of it (fastscapelib's ``FlowGraph.accumulate``), in m² when ``area`` is.
* **Depressions** (:func:`route`): closed depressions are filled (Priority-Flood via a minimum
  spanning tree, :func:`islandkit.hydrology.fill_depressions`) and the receivers taken on the
  strictly descending epsilon-filled surface, so every depression drains across its spill point,
  as fastscapelib's ``MSTSinkResolver`` routes it. Filling the surface itself
  (``fill=True``) is the model's sediment deposition: what a closed basin would trap fills it
  to its sill, so pits become flats (valley floors, plains behind a coastal sill) instead of holes.
* **Stream power** (:func:`stream_power_step`): ``dz/dt = U - K A^m S`` (``n = 1``) solved
  implicitly, outlets first: uplift first, ``z_u = z + dt U``, then
  ``z_i' = z_r' + (z_u,i - z_r') / (1 + dt K A_i^m / d_ir)`` — exactly fastscapelib's
  ``SPLEroder.erode`` for ``slope_exp = 1`` (a node whose receiver's new level is not below it
  is left as it is). Stable at any ``dt``; its fixed point is ``K A^m S = U`` whatever ``dt``.
* **Hillslope diffusion** (:class:`Diffusion`): ``dz/dt = D laplacian(z)`` with the two-point
  flux of a Voronoi mesh (flux across an edge ``D x edge length / site distance x drop``),
  backward Euler with one sparse LU factorisation reused every step; fixed nodes keep their
  level; with no fixed node the volume ``sum(area x z)`` is conserved.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix
from scipy.sparse.linalg import splu

from .flow.fill import fill_depressions

__all__ = ["Graph", "Stack", "Drainage", "graph", "receivers", "stack", "accumulate", "route",
           "stream_power_step", "Diffusion", "voronoi_edges"]


class Graph(NamedTuple):
    """The directed adjacency of :func:`graph`: entry ``k`` links ``src[k]`` to ``dst[k]``, ``dist[k]`` apart.

    ``src`` is ascending (the CSR rows), so each node's entries are one run.
    """

    src: np.ndarray
    dst: np.ndarray
    dist: np.ndarray
    n: int


class Stack(NamedTuple):
    """Nodes by depth level: ``order[starts[k]:starts[k + 1]]`` are the nodes ``k`` receiver steps
    from their base level (level 0: base levels and pits); ``depth`` (n,) int64 per node."""

    order: np.ndarray
    starts: np.ndarray
    depth: np.ndarray

    @property
    def levels(self) -> int:
        return self.starts.size - 1

    def level(self, k: int) -> np.ndarray:
        return self.order[self.starts[k]:self.starts[k + 1]]


class Drainage(NamedTuple):
    """What :func:`route` returns: the (filled) surface, receivers, their distances, the stack and the drainage area."""

    surface: np.ndarray
    receivers: np.ndarray
    distance: np.ndarray
    stack: Stack
    area: np.ndarray


def graph(sites: np.ndarray, neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> Graph:
    """The adjacency of a CSR neighbour list with its site distances.

    Parameters
    ----------
    sites : (n, 2) float64
    neighbor_offsets : (n + 1,) int64
    neighbor_cells : (e,) int64, the neighbours of node ``i`` at ``[offsets[i]:offsets[i + 1]]``

    Returns
    -------
    Graph
    """
    sites = np.asarray(sites, dtype=np.float64)
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    n = off.size - 1
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(off))
    dst = np.asarray(neighbor_cells, dtype=np.int64)
    dx = sites[src, 0] - sites[dst, 0]
    dy = sites[src, 1] - sites[dst, 1]
    return Graph(src, dst, np.sqrt(dx * dx + dy * dy), n)


def receivers(z: np.ndarray, g: Graph, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steepest-descent receivers (fastscapelib's ``SingleFlowRouter``).

    Parameters
    ----------
    z : (n,) float64
    g : Graph
    base : (n,) bool, base-level nodes (they drain nowhere)

    Returns
    -------
    rec : (n,) int64, each node's steepest strictly lower neighbour; itself for base levels and pits
    dist : (n,) float64, the distance to it (0 where ``rec`` is the node itself)
    """
    n = g.n
    rec = np.arange(n, dtype=np.int64)
    dist = np.zeros(n)
    drop = z[g.src] - z[g.dst]
    keep = np.flatnonzero((drop > 0) & ~base[g.src])
    if keep.size == 0:
        return rec, dist
    src = g.src[keep]
    slope = drop[keep] / np.maximum(g.dist[keep], np.finfo(np.float64).tiny)
    starts = np.flatnonzero(np.r_[True, src[1:] != src[:-1]])
    best = np.maximum.reduceat(slope, starts)
    hit = np.flatnonzero(slope == np.repeat(best, np.diff(np.r_[starts, src.size])))
    first = hit[np.r_[True, src[hit][1:] != src[hit][:-1]]]
    rec[src[first]] = g.dst[keep[first]]
    dist[src[first]] = g.dist[keep[first]]
    return rec, dist


def stack(rec: np.ndarray) -> Stack:
    """The depth levels of the receiver forest ``rec`` ((n,) int64, a root is its own receiver).

    Depths by pointer jumping (``log2`` of the longest path vectorised passes), then one stable
    sort: within a level, nodes are in ascending id.
    """
    n = rec.size
    p = np.asarray(rec, dtype=np.int64).copy()
    d = (p != np.arange(n)).astype(np.int64)
    while True:
        pp = p[p]
        if np.array_equal(pp, p):
            break
        d += d[p]
        p = pp
    order = np.argsort(d, kind="stable")
    starts = np.zeros(int(d.max(initial=0)) + 2, dtype=np.int64)
    starts[1:] = np.cumsum(np.bincount(d, minlength=starts.size - 1))
    return Stack(order, starts, d)


def accumulate(values: np.ndarray, rec: np.ndarray, st: Stack) -> np.ndarray:
    """Each node's value plus the values of every node upstream of it ((n,) float64).

    With ``values = area`` this is the drainage area (fastscapelib's ``FlowGraph.accumulate``).
    One pass per depth level, deepest first: a level's nodes are final when their donors (one
    level deeper) have all been added.
    """
    acc = np.array(values, dtype=np.float64)
    if st.levels < 2:
        return acc
    # In stack order each level is one contiguous slice, and its receivers sit in shallower slices.
    order, starts = st.order, st.starts
    pos = np.empty_like(order)
    pos[order] = np.arange(order.size)
    rpos = pos[rec[order]]
    acc_s = acc[order]
    for k in range(st.levels - 1, 0, -1):
        a, b = starts[k], starts[k + 1]
        np.add.at(acc_s, rpos[a:b], acc_s[a:b])
    acc[order] = acc_s
    return acc


def route(z: np.ndarray, g: Graph, base: np.ndarray, area: np.ndarray, is_land: np.ndarray,
          is_border: np.ndarray, neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray,
          fill: bool = True) -> Drainage:
    """Drainage of ``z`` with its closed depressions resolved (see the module docstring).

    Parameters
    ----------
    z : (n,) float64
    g : Graph of the same adjacency as ``neighbor_offsets``/``neighbor_cells``
    base : (n,) bool, base levels (the sea, and land cells on the canvas border)
    area : (n,) float64, m²
    is_land, is_border : (n,) bool, for the depression filling (the sea and the border are outlets)
    fill : return the filled surface as ``surface`` (sediment fills every closed depression);
        False returns ``z`` itself (routing only)

    Returns
    -------
    Drainage ; ``receivers`` taken on the strictly descending epsilon-filled surface
    """
    filled, eps = fill_depressions(z, is_land, is_border, neighbor_offsets, neighbor_cells)
    rec, dist = receivers(eps, g, base)
    st = stack(rec)
    a = accumulate(area, rec, st)
    surface = np.where(is_land, filled, z) if fill else z
    return Drainage(surface, rec, dist, st, a)


def stream_power_step(z: np.ndarray, rec: np.ndarray, dist: np.ndarray, drainage_area: np.ndarray, st: Stack,
                      k: float | np.ndarray, m: float, dt: float, uplift: np.ndarray | float | None = None) -> np.ndarray:
    """One implicit stream-power step with ``n = 1`` (Braun & Willett 2013).

    Parameters
    ----------
    z : (n,) float64, m
    rec, dist : (n,) receivers and their distances (:func:`receivers`)
    drainage_area : (n,) float64, m² (:func:`accumulate`)
    st : Stack of ``rec``
    k : float or (n,) float64, erodibility K (m^(1 - 2m) / yr)
    m : float, area exponent
    dt : float, yr
    uplift : (n,) float64 or float, m / yr, added before the erosion (``z + dt U``); base levels
        (``rec == self``) are left where they are whatever it says

    Returns
    -------
    (n,) float64, the new levels: ``z_r' + (z_u - z_r') / (1 + dt K A^m / d)`` outlets first, each
    node unchanged (uplifted only) where its receiver's new level is not below it
    """
    zu = np.array(z, dtype=np.float64)
    moving = rec != np.arange(rec.size)
    if uplift is not None:
        zu = np.where(moving, zu + dt * np.broadcast_to(uplift, zu.shape), zu)
    factor = np.zeros(zu.size)
    kk = np.broadcast_to(np.asarray(k, dtype=np.float64), zu.shape)
    factor[moving] = kk[moving] * dt * drainage_area[moving] ** m / dist[moving]
    order, starts = st.order, st.starts
    pos = np.empty_like(order)
    pos[order] = np.arange(order.size)
    rpos = pos[rec[order]]
    zu_s = zu[order]
    den = 1.0 + factor[order]
    out_s = zu_s.copy()
    # Outlets first: a level's receivers are one level shallower, so already solved. A node
    # whose receiver ends at or above it keeps its level (fastscapelib's SPLEroder does the same);
    # min() is that rule, since zr + (zi - zr) / den <= zi exactly when zr <= zi.
    for lev in range(1, st.levels):
        a, b = starts[lev], starts[lev + 1]
        zr = out_s[rpos[a:b]]
        zi = zu_s[a:b]
        out_s[a:b] = np.minimum(zi, zr + (zi - zr) / den[a:b])
    out = np.empty_like(zu)
    out[order] = out_s
    return out


def voronoi_edges(edge_cells: np.ndarray, edge_corners: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cell pairs that share a Voronoi edge and that edge's length.

    Parameters
    ----------
    edge_cells : (e, 2) int64, the two cells of each edge (-1 beyond the canvas border)
    edge_corners : (e, 2) int64, its two corners
    corners : (c, 2) float64

    Returns
    -------
    pairs : (k, 2) int64, edges between two cells
    length : (k,) float64
    """
    ec = np.asarray(edge_cells, dtype=np.int64)
    inner = (ec >= 0).all(axis=1)
    ends = np.asarray(corners, dtype=np.float64)[np.asarray(edge_corners, dtype=np.int64)[inner]]
    return ec[inner], np.hypot(*(ends[:, 0] - ends[:, 1]).T)


class Diffusion:
    """Backward-Euler hillslope diffusion ``dz/dt = D laplacian(z)`` on a Voronoi mesh, one factorisation for every step.

    Per free node ``i`` the step solves
    ``area_i (z_i' - z_i) = dt D sum_j (l_ij / d_ij) (z_j' - z_i')`` over its neighbours ``j``
    (``l_ij`` the shared edge's length, ``d_ij`` the sites' distance): a symmetric positive
    definite system, factorised once (SuperLU) for the given ``dt``. Fixed nodes keep their level
    and act as Dirichlet boundaries; the canvas border is closed (no flux).

    Parameters
    ----------
    sites : (n, 2) float64, m
    area : (n,) float64, m²
    pairs : (k, 2) int64 and length : (k,) float64, from :func:`voronoi_edges`
    fixed : (n,) bool
    diffusivity : float, m² / yr (> 0)
    dt : float, yr
    """

    def __init__(self, sites, area, pairs, length, fixed, diffusivity: float, dt: float):
        sites = np.asarray(sites, dtype=np.float64)
        n = sites.shape[0]
        a, b = pairs[:, 0], pairs[:, 1]
        d = np.hypot(*(sites[a] - sites[b]).T)
        w = dt * diffusivity * length / np.maximum(d, np.finfo(np.float64).tiny)
        self.free = np.flatnonzero(~np.asarray(fixed, dtype=bool))
        local = np.full(n, -1, dtype=np.int64)
        local[self.free] = np.arange(self.free.size)
        la, lb = local[a], local[b]
        k = self.free.size
        self.area = np.asarray(area, dtype=np.float64)
        diag = self.area[self.free].copy()
        # Each edge adds w to both diagonals; an edge between two free nodes also -w off-diagonal,
        # an edge to a fixed node moves -w x z_fixed to the right-hand side.
        np.add.at(diag, la[la >= 0], w[la >= 0])
        np.add.at(diag, lb[lb >= 0], w[lb >= 0])
        both = (la >= 0) & (lb >= 0)
        rows = np.concatenate([np.arange(k), la[both], lb[both]])
        cols = np.concatenate([np.arange(k), lb[both], la[both]])
        vals = np.concatenate([diag, -w[both], -w[both]])
        self._lu = splu(csc_matrix(coo_matrix((vals, (rows, cols)), shape=(k, k)))) if k else None
        # Boundary coupling: free node la gets w x z[b] when b is fixed, and vice versa.
        fa = (la >= 0) & (lb < 0)
        fb = (lb >= 0) & (la < 0)
        self._brow = np.concatenate([la[fa], lb[fb]])
        self._bcol = np.concatenate([b[fa], a[fb]])
        self._bw = np.concatenate([w[fa], w[fb]])

    def step(self, z: np.ndarray) -> np.ndarray:
        """The levels after one step ((n,) float64); fixed nodes unchanged."""
        out = np.array(z, dtype=np.float64)
        if self._lu is None:
            return out
        rhs = self.area[self.free] * out[self.free]
        rhs += np.bincount(self._brow, weights=self._bw * out[self._bcol], minlength=self.free.size)
        out[self.free] = self._lu.solve(rhs)
        return out


def steady_slopes(drainage_area: np.ndarray, uplift: np.ndarray, k: float, m: float, channel_area: float,
                  hillslope_exponent: float) -> np.ndarray:
    """The slope of every cell at steady state: (n,) float64, m/m.

    On channels (``A >= channel_area``) detachment-limited stream power balances uplift,
    ``K A^m S = U``, so ``S = (U / K) A^-m`` (Flint's law with ``theta = m``). Above the channel
    heads the hillslope rule ``S = S_head (A / channel_area)^p`` takes over, ``S_head`` the slope
    a channel head would have: hillslopes steepen downslope from rounded divides (``p > 0``, the
    positive slope-area trend of diffusive hillslopes) instead of steepening without bound towards
    the divide as stream power alone would, and ``channel_area`` is in m², so hillslopes are the
    same at any cell count.

    Parameters
    ----------
    drainage_area : (n,) float64, m²
    uplift : (n,) float64, m/yr (0 where nothing rises: the slope is 0 there)
    k : erodibility K, m^(1 - 2m) / yr
    m : area exponent
    channel_area : m², > 0
    hillslope_exponent : p >= 0
    """
    a = np.maximum(np.asarray(drainage_area, dtype=np.float64), 1e-12)
    head = np.asarray(uplift, dtype=np.float64) / k * channel_area ** (-m)
    return np.where(a >= channel_area, head * (a / channel_area) ** (-m), head * (a / channel_area) ** hillslope_exponent)


def integrate_slopes(slope: np.ndarray, rec: np.ndarray, dist: np.ndarray, st: Stack,
                     base_level: np.ndarray | None = None) -> np.ndarray:
    """Heights that rise by ``slope x distance`` from every cell's receiver: (n,) float64.

    ``z_i = z_r + S_i d_ir``, outlets first (one vectorised step per stack level); outlets (their
    own receivers) stand at ``base_level`` (default 0).
    """
    z = np.zeros(len(rec)) if base_level is None else np.array(base_level, dtype=np.float64)
    for k in range(1, st.levels):
        idx = st.level(k)
        z[idx] = z[rec[idx]] + slope[idx] * dist[idx]
    return z
