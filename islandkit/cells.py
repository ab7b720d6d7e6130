"""Voronoi cells of sites in a square canvas: sampling, exact clipping, Lloyd relaxation, topology.

Clipping without clipping: every site near a canvas edge is mirrored across that edge. The mirror
image's bisector *is* the edge, and inside the canvas a mirrored site is never closer than its
original, so the Voronoi cells of the original sites in the enlarged set are exactly their cells
clipped to the canvas. One ``scipy.spatial.Delaunay`` of the enlarged set gives everything: the
Voronoi corners are the triangles' circumcentres, and each triangle (a, b, c) with circumcentre o
hands site a the two signed triangles (a, mid(ab), o) and (a, o, mid(ac)), whose sums over all
triangles are a's exact cell area and centroid (obtuse triangles included, thanks to the signs).
That makes a Lloyd step one triangulation plus a few ``np.bincount`` calls.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.sparse import coo_matrix
from scipy.spatial import Delaunay, cKDTree

__all__ = [
    "spatially_ordered",
    "sample_uniform",
    "sample_poisson_disk",
    "cell_areas_and_centroids",
    "lloyd_relax",
    "CellTopology",
    "build_topology",
]

# Sites are kept this far (relative to the canvas size) from the edges, so no site coincides
# with its own mirror image (Qhull would drop the duplicate and the cell with it).
_EDGE_GAP = 1e-9
# Voronoi corners closer than this (relative to the canvas size) are one corner: cocircular sites,
# which every mirrored pair along an edge produces, give several triangles with one circumcentre.
_CORNER_MERGE = 1e-9
# Qhull: Qbb scales the paraboloid for precision, Qz adds a point at infinity for cocircular input
# (every canvas edge has mirrored, cocircular quads), Q12 allows wide facets, Qt triangulates.
_QHULL_OPTIONS = "Qbb Qz Q12 Qt"


def sample_uniform(n: int, size: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` sites uniformly distributed in the canvas ``[0, size]^2``.

    Returns
    -------
    sites : (n, 2) float64
    """
    sites = rng.uniform(0.0, size, size=(n, 2))
    return _keep_inside(spatially_ordered(sites, size), size)


def sample_poisson_disk(n: int, size: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` blue-noise sites: no two closer than a radius ``r`` chosen so that ``n`` fit easily.

    Parallel dart throwing on a background grid of squares ``r / sqrt(2)`` wide, so each square
    holds at most one site and a conflict can only come from the 5 x 5 squares around it. The
    squares are swept in nine phases (row and column modulo 3): squares of one phase are three
    apart, so their candidates cannot conflict with each other and a whole phase is tested at
    once. Each round throws one candidate into every empty square, phase by phase, until ``n``
    sites are accepted. Every phase spans the whole canvas, so stopping part-way through a round
    leaves no region favoured. Should the canvas saturate first, ``r`` shrinks by 5 %.

    Returns
    -------
    sites : (n, 2) float64
    """
    # Random sequential addition saturates at a disc packing density of about 0.547; aiming at 0.4
    # reaches n sites after a modest number of rounds.
    radius = float(np.sqrt(4.0 * 0.40 * size * size / (np.pi * n)))
    while True:
        sites = _dart_throwing(n, size, radius, rng)
        if sites is not None:
            return _keep_inside(spatially_ordered(sites, size), size)
        radius *= 0.95


def _dart_throwing(n: int, size: float, radius: float, rng: np.random.Generator) -> np.ndarray | None:
    square = radius / np.sqrt(2.0)
    g = int(np.ceil(size / square))
    pad = 2
    # owner[i + pad, j + pad] is the site in square (i, j) (column i along x), or -1.
    owner = np.full((g + 2 * pad, g + 2 * pad), -1, dtype=np.int64)
    xy = np.empty((n, 2))
    count = 0
    offsets = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3) if (di, dj) != (0, 0)]
    phases = [(a, b) for a in range(3) for b in range(3)]
    idle_rounds = 0
    while count < n:
        accepted_this_round = 0
        for a, b in phases:
            free = owner[pad + a : pad + g : 3, pad + b : pad + g : 3] < 0
            fi, fj = np.nonzero(free)
            if len(fi) == 0:
                continue
            i, j = fi * 3 + a, fj * 3 + b
            cand = (np.column_stack([i, j]) + rng.random((len(i), 2))) * square
            ok = (cand[:, 0] < size) & (cand[:, 1] < size)
            for di, dj in offsets:
                other = owner[i + pad + di, j + pad + dj]
                has = other >= 0
                if not has.any():
                    continue
                d2 = ((cand[has] - xy[other[has]]) ** 2).sum(axis=1)
                ok[np.flatnonzero(has)[d2 < radius * radius]] = False
            take = np.flatnonzero(ok)[: n - count]
            owner[i[take] + pad, j[take] + pad] = np.arange(count, count + len(take))
            xy[count : count + len(take)] = cand[take]
            count += len(take)
            accepted_this_round += len(take)
            if count == n:
                return xy
        idle_rounds = idle_rounds + 1 if accepted_this_round < max(1, n // 10000) else 0
        if idle_rounds >= 3:
            return None
    return xy


def spatially_ordered(sites: np.ndarray, size: float) -> np.ndarray:
    """The sites in serpentine row order over a grid of about two sites per square.

    Neighbouring cells get nearby indices: Qhull triangulates such input about 10-25 % faster
    (fewer cache misses), and so do later per-cell gathers in the exporters.
    """
    rows = max(1, int(np.sqrt(len(sites) / 2.0)))
    g = np.minimum((sites / size * rows).astype(np.int64), rows - 1)
    along = np.where(g[:, 1] % 2 == 0, sites[:, 0], -sites[:, 0])
    return sites[np.lexsort((along, g[:, 1]))]


def _keep_inside(sites: np.ndarray, size: float) -> np.ndarray:
    gap = _EDGE_GAP * size
    return np.clip(sites, gap, size - gap)


def _mirror_depth(n: int, size: float) -> float:
    """How deep along each edge sites are mirrored at first: two mean site spacings.

    Enough for relaxed sites; the early Lloyd steps from uniform points sometimes need more, and
    :func:`_triangulate_bounded` then doubles it.
    """
    return 2.0 * size / np.sqrt(n)


def _triangulate_bounded(
    sites: np.ndarray, size: float, *, exact: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Delaunay of the sites plus their mirror images across the canvas edges they are near.

    Returns the enlarged point set ``(m, 2)``, the counter-clockwise triangles ``(t, 3)`` that have
    at least one original site (index ``< n``), and their circumcentres ``(t, 2)``. The mirroring
    depth grows until every original cell is bounded and inside the canvas, which makes the cells
    exact.

    A site, its mirror image and a neighbour with its image are four cocircular points, and Qhull
    spends as long on those degenerate quads as on the whole rest of the triangulation. With
    ``exact=False`` the images are nudged along the edge by ``1e-9 * size``, which breaks the tie
    and moves cell borders by about that much: good enough for a Lloyd step, not for the final
    cells.
    """
    n = len(sites)
    depth = _mirror_depth(n, size)
    # A missing mirror image leaves a corner about a cell spacing outside; the nudge alone moves
    # corners of cells hugging an edge by far less than 5 % of a spacing.
    tol = 1e-7 * size if exact else 0.05 * size / np.sqrt(n)
    while True:
        points = _with_mirrors(sites, size, depth)
        if not exact:
            points[n:] += _tie_breaking_nudge(points[n:], size)
        tri = Delaunay(points, qhull_options=_QHULL_OPTIONS)
        simplices = tri.simplices
        touches_site = (simplices < n).any(axis=1)
        simplices = _oriented_ccw(points, simplices[touches_site])
        centres = _circumcentres(points, simplices)
        # An original site on the hull of the enlarged set has an unbounded cell; any corner
        # outside the canvas means a mirror image it needed was not there. Either way: go deeper.
        hull_has_site = (tri.convex_hull < n).any()
        outside = (centres < -tol).any() or (centres > size + tol).any()
        if not (hull_has_site or outside) or depth >= size:
            return points, simplices, centres
        depth = min(2.0 * depth, size)


def _tie_breaking_nudge(images: np.ndarray, size: float) -> np.ndarray:
    """A tiny, deterministic, position-dependent shift along the mirroring edge."""
    on_vertical_edge = (images[:, 0] < 0) | (images[:, 0] > size)
    phase = np.modf((images[:, 0] + images[:, 1]) * (7.31 / size))[0]  # pseudo-random in (-1, 1)
    shift = np.zeros_like(images)
    shift[:, 1] = np.where(on_vertical_edge, phase, 0.0)
    shift[:, 0] = np.where(on_vertical_edge, 0.0, phase)
    return shift * (1e-9 * size)


def _with_mirrors(sites: np.ndarray, size: float, depth: float) -> np.ndarray:
    x, y = sites[:, 0], sites[:, 1]
    parts = [sites]
    for near, mirrored in (
        (x < depth, np.column_stack([-x, y])),
        (x > size - depth, np.column_stack([2.0 * size - x, y])),
        (y < depth, np.column_stack([x, -y])),
        (y > size - depth, np.column_stack([x, 2.0 * size - y])),
    ):
        parts.append(mirrored[near])
    return np.concatenate(parts)


def _circumcentres(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    a = points[simplices[:, 0]]
    b = points[simplices[:, 1]] - a
    c = points[simplices[:, 2]] - a
    b2 = (b * b).sum(axis=1)
    c2 = (c * c).sum(axis=1)
    d = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    # Qhull drops zero-area triangles, so d is never 0 here.
    ux = (c[:, 1] * b2 - b[:, 1] * c2) / d
    uy = (b[:, 0] * c2 - c[:, 0] * b2) / d
    return a + np.column_stack([ux, uy])


def _areas_centroids_from_triangles(
    points: np.ndarray, simplices: np.ndarray, centres: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sum the signed kite pieces per site; ``simplices`` must be counter-clockwise.

    With ``u = (b - a) / 2``, ``v = (c - a) / 2`` and ``w = o - a`` the two pieces of site ``a`` have
    signed areas ``cross(u, w) / 2`` and ``cross(w, v) / 2`` and centroids ``a + (u + w) / 3`` and
    ``a + (w + v) / 3``; working relative to the site keeps the sums precise.
    """
    x, y = points[:, 0][simplices], points[:, 1][simplices]   # (t, 3) each: a, b, c
    ox, oy = centres[:, 0:1], centres[:, 1:2]
    nx = x[:, [1, 2, 0]]
    ny = y[:, [1, 2, 0]]
    px = x[:, [2, 0, 1]]
    py = y[:, [2, 0, 1]]
    ux, uy = 0.5 * (nx - x), 0.5 * (ny - y)
    vx, vy = 0.5 * (px - x), 0.5 * (py - y)
    wx, wy = ox - x, oy - y
    a1 = 0.5 * (ux * wy - uy * wx)
    a2 = 0.5 * (wx * vy - wy * vx)
    site = simplices.ravel()
    m = len(points)  # mirrored sites fall in bins >= n and are cut off below
    area = np.bincount(site, weights=(a1 + a2).ravel(), minlength=m)[:n]
    mx = np.bincount(site, weights=(a1 * (ux + wx) + a2 * (wx + vx)).ravel(), minlength=m)[:n]
    my = np.bincount(site, weights=(a1 * (uy + wy) + a2 * (wy + vy)).ravel(), minlength=m)[:n]
    return area, points[:n] + np.column_stack([mx, my]) / (3.0 * area[:, None])


def cell_areas_and_centroids(sites: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact area and area centroid of every site's Voronoi cell clipped to the canvas.

    Parameters
    ----------
    sites : (n, 2) float64, strictly inside ``(0, size)^2``, no two equal
    size : canvas side length

    Returns
    -------
    area : (n,) float64, summing to ``size**2``
    centroid : (n, 2) float64
    """
    points, simplices, centres = _triangulate_bounded(sites, size)
    return _areas_centroids_from_triangles(points, simplices, centres, len(sites))


def _oriented_ccw(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    a, b, c = points[simplices[:, 0]], points[simplices[:, 1]], points[simplices[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    flipped = simplices.copy()
    cw = cross < 0
    flipped[cw, 1], flipped[cw, 2] = simplices[cw, 2], simplices[cw, 1]
    return flipped


def lloyd_relax(sites: np.ndarray, size: float, iterations: int, progress=None) -> np.ndarray:
    """Move every site to its clipped cell's centroid, ``iterations`` times.

    Centroids of convex cells inside the canvas are inside the canvas, so sites never leave it.

    Parameters
    ----------
    sites : (n, 2) float64
    progress : callable(done, total) or None, called after every iteration

    Returns
    -------
    relaxed : (n, 2) float64, a new array
    """
    relaxed = np.array(sites, dtype=float)
    for step in range(iterations):
        points, simplices, centres = _triangulate_bounded(relaxed, size, exact=False)
        _, relaxed = _areas_centroids_from_triangles(points, simplices, centres, len(relaxed))
        relaxed = _keep_inside(relaxed, size)
        if progress is not None:
            progress(step + 1, iterations)
    return relaxed


@dataclass(frozen=True)
class CellTopology:
    """The clipped Voronoi diagram as flat arrays (CSR), ready to become an :class:`Island`.

    Attributes
    ----------
    corners : (m, 2) float64
        Voronoi corners, each shared corner stored once, clipped into the canvas.
    polygon_offsets : (n + 1,) int64
        Cell ``i``'s corners are ``polygon_corners[polygon_offsets[i]:polygon_offsets[i + 1]]``.
    polygon_corners : (k,) int64
        Corner indices, counter-clockwise (in x-right, y-up terms; see ``island.py``), no repeat.
    area : (n,) float64
    edge_corners : (e, 2) int64
        Every cell edge once: its two corners.
    edge_cells : (e, 2) int64
        The cells on either side of each edge; ``-1`` in column 1 for edges on the canvas border.
    """

    corners: np.ndarray
    polygon_offsets: np.ndarray
    polygon_corners: np.ndarray
    area: np.ndarray
    edge_corners: np.ndarray
    edge_cells: np.ndarray


def build_topology(sites: np.ndarray, size: float) -> CellTopology:
    """The complete clipped Voronoi diagram of ``sites`` as :class:`CellTopology`."""
    n = len(sites)
    points, simplices, centres = _triangulate_bounded(sites, size)
    area, _ = _areas_centroids_from_triangles(points, simplices, centres, n)

    # One corner per circumcentre location.
    centres = np.clip(centres, 0.0, size)
    corner_of_triangle, corners = _merge_close_points(centres, _CORNER_MERGE * size)

    # Each (site, incident triangle) pair is a corner of the site's cell; sort by angle around it.
    tri_index = np.repeat(np.arange(len(simplices)), 3)
    site_of = simplices.ravel()
    mine = site_of < n
    site_of, tri_index = site_of[mine], tri_index[mine]
    corner_id = corner_of_triangle[tri_index]
    d = corners[corner_id] - sites[site_of]
    angle = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((angle, site_of))
    site_of, corner_id = site_of[order], corner_id[order]

    # Drop repeats of one corner (merged cocircular triangles) within each cell, cyclically.
    counts = np.bincount(site_of, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    previous = np.roll(corner_id, 1)
    previous[starts] = corner_id[starts + counts - 1]
    keep = corner_id != previous
    site_of, corner_id = site_of[keep], corner_id[keep]

    # Reindex to the corners actually used by cells; corners on the border sit exactly on it.
    used, corner_id = np.unique(corner_id, return_inverse=True)
    corners = corners[used]
    on_border = _CORNER_MERGE * size
    corners[np.abs(corners) < on_border] = 0.0
    corners[np.abs(corners - size) < on_border] = size
    counts = np.bincount(site_of, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    edge_corners, edge_cells = _cell_edges(offsets, corner_id.astype(np.int64), n)
    return CellTopology(
        corners=corners,
        polygon_offsets=offsets,
        polygon_corners=corner_id.astype(np.int64),
        area=area,
        edge_corners=edge_corners,
        edge_cells=edge_cells,
    )


def _merge_close_points(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Group points within ``radius`` of each other; return each point's group and group means."""
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    m = len(points)
    if len(pairs) == 0:
        return np.arange(m), points
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    n_groups, group = connected_components(graph, directed=False)
    # Renumber groups by first appearance so the corner order follows the triangle order.
    _, first = np.unique(group, return_index=True)
    rank = np.empty(n_groups, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(n_groups)
    group = rank[group]
    weights = np.bincount(group, minlength=n_groups)
    merged = np.column_stack(
        [np.bincount(group, weights=points[:, k], minlength=n_groups) / weights for k in range(2)]
    )
    return group, merged


def _cell_edges(offsets: np.ndarray, polygon_corners: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every polygon edge once, with the one or two cells it bounds."""
    counts = np.diff(offsets)
    cell = np.repeat(np.arange(n), counts)
    nxt = np.arange(len(polygon_corners)) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]  # last corner of each cell closes back to its first
    a, b = polygon_corners, polygon_corners[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((cell, hi, lo))
    lo, hi, cell = lo[order], hi[order], cell[order]
    same_as_next = (lo[:-1] == lo[1:]) & (hi[:-1] == hi[1:])
    first = np.ones(len(lo), dtype=bool)
    first[1:] = ~same_as_next
    # An interior edge appears twice in a row (once per cell), a border edge once.
    idx = np.flatnonzero(first)
    paired = np.zeros(len(lo), dtype=bool)
    paired[:-1] = same_as_next
    other = np.full(len(idx), -1, dtype=np.int64)
    has_pair = paired[idx]
    other[has_pair] = cell[idx[has_pair] + 1]
    edge_corners = np.column_stack([lo[idx], hi[idx]]).astype(np.int64)
    edge_cells = np.column_stack([cell[idx], other]).astype(np.int64)
    return edge_corners, edge_cells
