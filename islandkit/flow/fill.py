"""Depression filling on the cell graph: Priority-Flood levels by a minimum spanning tree, their strict-descent epsilon variant, and the heapq oracle."""
from __future__ import annotations

import heapq
import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree

from .graph import _land_edges

__all__ = ["fill_depressions", "priority_flood_reference"]


_INT64_MIN = np.iinfo(np.int64).min
#: Sentinel "minus infinity" for path maxima of ordered keys; halved so adding a depth cannot wrap.
_KEY_NONE = _INT64_MIN // 2
_SIGN_MASK = np.int64(0x7FFFFFFFFFFFFFFF)


def _to_key(x: np.ndarray) -> np.ndarray:
    """Map float64 to int64 preserving order, so that key + 1 is the next float up (one ulp)."""
    bits = np.ascontiguousarray(x, dtype=np.float64).view(np.int64)
    return np.where(bits >= 0, bits, -(bits & _SIGN_MASK))


def _from_key(k: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_to_key` (-0.0 comes back as +0.0, which compares equal)."""
    bits = np.where(k >= 0, k, (-k) | _INT64_MIN)
    return bits.astype(np.int64).view(np.float64)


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
