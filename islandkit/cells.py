"""Voronoi cells of sites in a square canvas, clipped exactly: areas, centroids and the cell topology.

Clipping without clipping: every site near a canvas edge is mirrored across that edge. The mirror
image's bisector *is* the edge, and inside the canvas a mirrored site is never closer than its
original, so the Voronoi cells of the original sites in the enlarged set are exactly their cells
clipped to the canvas. One ``scipy.spatial.Delaunay`` of the enlarged set gives everything: the
Voronoi corners are the triangles' circumcentres, and each triangle (a, b, c) with circumcentre o
hands site a the two signed triangles (a, mid(ab), o) and (a, o, mid(ac)), whose sums over all
triangles are a's exact cell area and centroid (obtuse triangles included, thanks to the signs).
A Lloyd step is then one triangulation plus a few ``np.bincount`` calls.

The mirror images are made in one place, :func:`mirror_sources` and :func:`reflect`; the Lloyd
relaxation (:mod:`islandkit.lloyd`) and the heightmap's triangulation use them too.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.sparse import coo_matrix
from scipy.spatial import Delaunay, cKDTree

from .stage import Stage

__all__ = [
    "cell_areas_and_centroids",
    "triangulate_bounded",
    "areas_and_centroids",
    "mirror_sources",
    "reflect",
    "tie_breaking_nudge",
    "oriented_ccw",
    "circumcentres",
    "mirror_depth",
    "covering_band",
    "covering_points",
    "CellTopology",
    "build_topology",
    "QHULL_OPTIONS",
    "STAGE",
]

# Voronoi corners closer than this (relative to the canvas size) are one corner: cocircular sites,
# which every mirrored pair along an edge produces, give several triangles with one circumcentre.
_CORNER_MERGE = 1e-9
# Qhull: Qbb scales the paraboloid for precision, Qz adds a point at infinity for cocircular input
# (every canvas edge has mirrored, cocircular quads), Q12 allows wide facets, Qt triangulates.
QHULL_OPTIONS = "Qbb Qz Q12 Qt"


def mirror_depth(n: int, size: float) -> float:
    """How deep along each edge sites are mirrored at first: two mean site spacings.

    Enough for relaxed sites; the early Lloyd steps from uniform points sometimes need more, and
    :func:`triangulate_bounded` then doubles it.
    """
    return 2.0 * size / np.sqrt(n)


def covering_band(sites: np.ndarray, size: float) -> float:
    """The mirror band whose images (with corner images) put the whole canvas inside the hull.

    At least three cell spacings, and always reaching the site nearest each canvas corner, so the
    canvas corners (and so the canvas) lie inside the hull of sites and mirrors: what the
    heightmap interpolates over. The final cells are triangulated with this band too, so the
    heightmap reuses that triangulation (:attr:`CellTopology.triangulation_simplices`).
    """
    sites = np.asarray(sites, dtype=np.float64)
    corners = np.array([[0.0, 0.0], [size, 0.0], [0.0, size], [size, size]])
    corner_reach = np.abs(sites[None, :, :] - corners[:, None, :]).max(axis=2).min(axis=1).max()
    return max(3.0 * size / np.sqrt(len(sites)), float(corner_reach) * (1.0 + 1e-9))


def covering_points(sites: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """The sites followed by their images across the :func:`covering_band` (corner images
    included): ``(points (p, 2), source (p - n,))``, ``source`` the site of every image."""
    sites = np.asarray(sites, dtype=np.float64)
    source, across = mirror_sources(sites, size, covering_band(sites, size), corners=True)
    return np.concatenate([sites, reflect(sites, source, across, size)]), source


def _triangulate_covering(sites: np.ndarray, size: float):
    """Delaunay of :func:`covering_points` when it makes every cell exact (no site on the hull,
    no corner outside the canvas): ``(points, ccw simplices with a site, their circumcentres,
    all simplices)``, else None."""
    n = len(sites)
    if n < 2:
        return None
    points, _ = covering_points(sites, size)
    tri = Delaunay(points, qhull_options=QHULL_OPTIONS)
    every = tri.simplices
    simplices = oriented_ccw(points, every[(every < n).any(axis=1)])
    centres = circumcentres(points, simplices)
    tol = 1e-7 * size
    if (tri.convex_hull < n).any() or (centres < -tol).any() or (centres > size + tol).any():
        return None
    return points, simplices, centres, every


def triangulate_bounded(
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
    depth = mirror_depth(n, size)
    # A missing mirror image leaves a corner about a cell spacing outside; the nudge alone moves
    # corners of cells hugging an edge by far less than 5 % of a spacing.
    tol = 1e-7 * size if exact else 0.05 * size / np.sqrt(n)
    while True:
        points = _with_mirrors(sites, size, depth)
        if not exact:
            points[n:] += tie_breaking_nudge(points[n:], size)
        tri = Delaunay(points, qhull_options=QHULL_OPTIONS)
        simplices = tri.simplices
        touches_site = (simplices < n).any(axis=1)
        simplices = oriented_ccw(points, simplices[touches_site])
        centres = circumcentres(points, simplices)
        # An original site on the hull of the enlarged set has an unbounded cell; any corner
        # outside the canvas means a mirror image it needed was not there. Either way: go deeper.
        hull_has_site = (tri.convex_hull < n).any()
        outside = (centres < -tol).any() or (centres > size + tol).any()
        if not (hull_has_site or outside) or depth >= size:
            return points, simplices, centres
        depth = min(2.0 * depth, size)


def tie_breaking_nudge(images: np.ndarray, size: float) -> np.ndarray:
    """A tiny, deterministic, position-dependent shift along the mirroring edge.

    At most ``1e-9 * size``, and at most ``1e-7`` of the image's distance to the edge: the shift
    tilts the bisector between a site and its image by about shift / distance, so a site almost
    on the edge gets an almost unshifted image instead of a wildly tilted cell border.
    """
    x, y = images[:, 0], images[:, 1]
    on_vertical_edge = (x < 0) | (x > size)
    across = np.where(on_vertical_edge, np.maximum(-x, x - size), np.maximum(-y, y - size))
    phase = np.modf((x + y) * (7.31 / size))[0]  # pseudo-random in (-1, 1)
    magnitude = phase * np.minimum(1e-9 * size, 1e-7 * across)
    shift = np.zeros_like(images)
    shift[:, 1] = np.where(on_vertical_edge, magnitude, 0.0)
    shift[:, 0] = np.where(on_vertical_edge, 0.0, magnitude)
    return shift


#: Edge codes of a mirror image: across x = 0, x = size, y = 0, y = size; the corner images of
#: :func:`mirror_sources` (``corners=True``) are across an x edge and a y edge at once.
LEFT, RIGHT, TOP_EDGE, BOTTOM_EDGE = 0, 1, 2, 3


def mirror_sources(sites: np.ndarray, size: float, depth: float, *, corners: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Which sites get a mirror image, and across which canvas edges.

    Parameters
    ----------
    sites : (n, 2) float64, inside the canvas
    depth : sites closer than this to an edge are mirrored across it
    corners : also mirror sites near two edges across both (the heightmap needs the canvas
        corners inside the triangulation; the cells do not)

    Returns
    -------
    source : (k,) int64, the site of every image; single-edge images first, edge by edge
        (x = 0, x = size, y = 0, y = size), then corner images
    across : (k, 2) int8, the x edge (LEFT, RIGHT or -1) and the y edge (TOP_EDGE, BOTTOM_EDGE or -1)
    """
    x, y = sites[:, 0], sites[:, 1]
    near = (x < depth, x > size - depth, y < depth, y > size - depth)
    pairs = [(LEFT, -1), (RIGHT, -1), (-1, TOP_EDGE), (-1, BOTTOM_EDGE)]
    chosen = list(near)
    if corners:
        for ex in (LEFT, RIGHT):
            for ey in (TOP_EDGE, BOTTOM_EDGE):
                pairs.append((ex, ey))
                chosen.append(near[ex] & near[ey])
    source = np.concatenate([np.flatnonzero(m) for m in chosen]).astype(np.int64)
    across = np.repeat(np.array(pairs, dtype=np.int8), [int(m.sum()) for m in chosen], axis=0)
    return source, across


def reflect(sites: np.ndarray, source: np.ndarray, across: np.ndarray, size: float) -> np.ndarray:
    """The mirror images :func:`mirror_sources` describes, at the sites' current positions: (k, 2) float64."""
    images = sites[source]
    s2 = 2.0 * size
    ex, ey = across[:, 0], across[:, 1]
    images[:, 0] = np.select([ex == LEFT, ex == RIGHT], [-images[:, 0], s2 - images[:, 0]], images[:, 0])
    images[:, 1] = np.select([ey == TOP_EDGE, ey == BOTTOM_EDGE], [-images[:, 1], s2 - images[:, 1]], images[:, 1])
    return images


def _with_mirrors(sites: np.ndarray, size: float, depth: float) -> np.ndarray:
    source, across = mirror_sources(sites, size, depth)
    return np.concatenate([sites, reflect(sites, source, across, size)])


def circumcentres(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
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


def areas_and_centroids(
    points: np.ndarray, simplices: np.ndarray, centres: np.ndarray, n: int, *, centroids: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """Sum the signed kite pieces per site; ``simplices`` must be counter-clockwise.

    With ``u = (b - a) / 2``, ``v = (c - a) / 2`` and ``w = o - a`` the two pieces of site ``a`` have
    signed areas ``cross(u, w) / 2`` and ``cross(w, v) / 2`` and centroids ``a + (u + w) / 3`` and
    ``a + (w + v) / 3``; working relative to the site keeps the sums precise. With
    ``centroids=False`` only the areas are summed (the same numbers) and the centroid is None.
    """
    # Column by column (vertex k of every triangle as a), each value computed exactly as on whole
    # (t, 3) arrays, and summed in the same order (row-major), so the same bits, with far fewer
    # temporaries of a million triangles.
    t = len(simplices)
    xs, ys = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    ox, oy = centres[:, 0], centres[:, 1]
    corner_x = [xs[simplices[:, k]] for k in range(3)]
    corner_y = [ys[simplices[:, k]] for k in range(3)]
    w_area = np.empty((t, 3))
    if centroids:
        w_mx, w_my = np.empty((t, 3)), np.empty((t, 3))
    for k in range(3):
        x, y = corner_x[k], corner_y[k]
        nx, ny = corner_x[(k + 1) % 3], corner_y[(k + 1) % 3]
        px, py = corner_x[(k + 2) % 3], corner_y[(k + 2) % 3]
        ux, uy = 0.5 * (nx - x), 0.5 * (ny - y)
        vx, vy = 0.5 * (px - x), 0.5 * (py - y)
        wx, wy = ox - x, oy - y
        a1 = 0.5 * (ux * wy - uy * wx)
        a2 = 0.5 * (wx * vy - wy * vx)
        w_area[:, k] = a1 + a2
        if centroids:
            w_mx[:, k] = a1 * (ux + wx) + a2 * (wx + vx)
            w_my[:, k] = a1 * (uy + wy) + a2 * (wy + vy)
    site = simplices.ravel()
    m = len(points)  # mirrored sites fall in bins >= n and are cut off below
    area = np.bincount(site, weights=w_area.ravel(), minlength=m)[:n]
    if not centroids:
        return area, None
    mx = np.bincount(site, weights=w_mx.ravel(), minlength=m)[:n]
    my = np.bincount(site, weights=w_my.ravel(), minlength=m)[:n]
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
    points, simplices, centres = triangulate_bounded(sites, size)
    return areas_and_centroids(points, simplices, centres, len(sites))


def oriented_ccw(points: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    a, b, c = points[simplices[:, 0]], points[simplices[:, 1]], points[simplices[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    flipped = simplices.copy()
    cw = cross < 0
    flipped[cw, 1], flipped[cw, 2] = simplices[cw, 2], simplices[cw, 1]
    return flipped


@dataclass(frozen=True, eq=False)
class CellTopology:
    """The clipped Voronoi diagram as flat read-only arrays (CSR): what an :class:`Island` is built on.

    Attributes
    ----------
    sites : (n, 2) float64
    area : (n,) float64, summing to ``size ** 2``
    corners : (m, 2) float64
        Voronoi corners, each shared corner stored once, clipped into the canvas.
    polygon_offsets : (n + 1,) int64 and polygon_corners : (k,) int64
        Cell ``i``'s corner ids are ``polygon_corners[polygon_offsets[i]:polygon_offsets[i + 1]]``,
        counter-clockwise (positive shoelace area in (x, y); see ``island.py``), no repeat.
    neighbor_offsets : (n + 1,) int64 and neighbor_cells : (2e',) int64
        CSR: the cells sharing an edge with cell ``i``, ascending.
    edge_corners : (e, 2) int64
        Every cell edge once: its two corners.
    edge_cells : (e, 2) int64
        The cells on either side of each edge; ``-1`` in column 1 for edges on the canvas border.
    triangulation_points : (p, 2) float64 or None
        The point set the cells were triangulated from: the sites and their images across the
        :func:`covering_band` (:func:`covering_points`); None if the cells needed another one.
    triangulation_simplices : (t, 3) int32 or None
        Every triangle of that Delaunay triangulation (as Qhull gives them), which covers the
        canvas: the heightmap interpolates on it instead of triangulating again.
    """

    sites: np.ndarray
    area: np.ndarray
    corners: np.ndarray
    polygon_offsets: np.ndarray
    polygon_corners: np.ndarray
    neighbor_offsets: np.ndarray
    neighbor_cells: np.ndarray
    edge_corners: np.ndarray
    edge_cells: np.ndarray
    triangulation_points: np.ndarray | None = None
    triangulation_simplices: np.ndarray | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) is None:
                continue
            frozen = np.array(getattr(self, f.name), copy=True)
            frozen.flags.writeable = False
            object.__setattr__(self, f.name, frozen)

    @property
    def n_cells(self) -> int:
        return len(self.sites)

    @property
    def is_border(self) -> np.ndarray:
        """Whether each cell touches the canvas border: (n,) bool."""
        border = np.zeros(len(self.sites), dtype=bool)
        border[self.edge_cells[self.edge_cells[:, 1] < 0, 0]] = True
        return border


def build_topology(sites: np.ndarray, size: float, triangulation=None) -> CellTopology:
    """The complete clipped Voronoi diagram of ``sites`` as :class:`CellTopology`.

    ``triangulation`` may hand over a Delaunay triangulation of :func:`covering_points` already
    made, ``(points, ccw simplices with a site, their circumcentres, every simplex)`` as
    :func:`_triangulate_covering` returns it, or an object whose ``covering_triangulation(sites)``
    returns that or None (the Lloyd relaxation's repaired triangulation,
    :meth:`islandkit.lloyd.FlipMesh.covering_triangulation`); without one, or when it returns None,
    Qhull triangulates. The topology is the same either way: corners are numbered in the order the
    cells' rings first meet them, not in the triangulation's order.
    """
    n = len(sites)
    # The covering band (deeper than the cells need, with corner images) gives the same cells
    # (inside the canvas no image is nearer than its original) and a triangulation the heightmap
    # can reuse; if it does not bound every cell, the mirroring goes deeper as in Lloyd.
    covering = None
    if triangulation is not None:
        covering = triangulation.covering_triangulation(sites) if hasattr(triangulation, "covering_triangulation") \
            else triangulation
    if covering is None:
        covering = _triangulate_covering(sites, size)
    if covering is not None:
        points, simplices, centres, every = covering
    else:
        (points, simplices, centres), every = triangulate_bounded(sites, size), None
    area, _ = areas_and_centroids(points, simplices, centres, n, centroids=False)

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
    order = _order_by_site_and_angle(site_of, angle, corner_id, n)
    site_of, corner_id = site_of[order], corner_id[order]

    # Drop repeats of one corner (merged cocircular triangles) within each cell, cyclically.
    counts = np.bincount(site_of, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    previous = np.roll(corner_id, 1)
    previous[starts] = corner_id[starts + counts - 1]
    keep = corner_id != previous
    site_of, corner_id = site_of[keep], corner_id[keep]

    # Reindex to the corners actually used by cells, in the order the rings (cell by cell, each
    # from its smallest angle) first meet them: the same numbering whatever order the triangles
    # came in. Corners on the border sit exactly on it.
    first = np.full(len(corners), len(corner_id), dtype=np.int64)
    np.minimum.at(first, corner_id, np.arange(len(corner_id)))
    is_first = np.zeros(len(corner_id), dtype=bool)
    is_first[first[first < len(corner_id)]] = True
    used = corner_id[is_first]  # each used corner once, in order of first appearance
    renumber = np.zeros(len(corners), dtype=np.int64)
    renumber[used] = np.arange(len(used))
    corner_id = renumber[corner_id]
    corners = corners[used]
    on_border = _CORNER_MERGE * size
    corners[np.abs(corners) < on_border] = 0.0
    corners[np.abs(corners - size) < on_border] = size
    counts = np.bincount(site_of, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    edge_corners, edge_cells = _cell_edges(offsets, corner_id.astype(np.int64), n)
    neighbor_offsets, neighbor_cells = _adjacency(edge_cells, n)
    return CellTopology(
        sites=sites,
        area=area,
        corners=corners,
        polygon_offsets=offsets,
        polygon_corners=corner_id.astype(np.int64),
        neighbor_offsets=neighbor_offsets,
        neighbor_cells=neighbor_cells,
        edge_corners=edge_corners,
        edge_cells=edge_cells,
        triangulation_points=points if every is not None else None,
        triangulation_simplices=every,
    )


def _order_by_site_and_angle(site_of: np.ndarray, angle: np.ndarray, corner_id: np.ndarray, n: int) -> np.ndarray:
    """``np.lexsort((angle, site_of))``, several times faster: one argsort of integer keys, the
    site in the high bits and the angle, quantised monotonically, in the low bits.

    Distinct corners of one cell never share an angle around its site (a ray from inside a
    convex cell meets its border once) and differ by far more than the quantum (about 1e-11 rad);
    the result is checked, and any pair of equal keys with different corners falls back to lexsort.
    Equal keys of one corner (cocircular triangles) are interchangeable: the caller drops repeats.
    """
    site_bits = max(int(n - 1).bit_length(), 1)
    angle_bits = 62 - site_bits
    if len(site_of) < 2 or angle_bits < 32:
        return np.lexsort((angle, site_of))
    scale = float(2**angle_bits) / (2.0 * np.pi + 1e-9)
    q = np.floor((angle + np.pi) * scale).astype(np.int64)
    np.clip(q, 0, 2**angle_bits - 1, out=q)
    key = site_of.astype(np.int64) << angle_bits
    key |= q
    del q
    order = np.argsort(key)
    key = key[order]
    tie = np.flatnonzero(key[1:] == key[:-1])
    if len(tie) and (corner_id[order[tie]] != corner_id[order[tie + 1]]).any():
        return np.lexsort((angle, site_of))
    return order


#: Integer sort keys stay below 2**62 when their factors are below this (so no int64 overflow).
_KEY_LIMIT = 2**31


def _adjacency(edge_cells: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists from the interior edges, each list ascending."""
    inner = edge_cells[edge_cells[:, 1] >= 0]
    src = np.concatenate([inner[:, 0], inner[:, 1]])
    dst = np.concatenate([inner[:, 1], inner[:, 0]])
    offsets = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))]).astype(np.int64)
    # The (src, dst) pairs in lexicographic order: one integer key each, sorted by value (numpy's
    # sort is many times faster than lexsort or argsort), then decoded.
    if n < _KEY_LIMIT:
        key = src * n + dst
        key.sort()
        return offsets, (key % n).astype(np.int64)
    order = np.lexsort((dst, src))
    return offsets, dst[order].astype(np.int64)


def _merge_close_points(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Group points within ``radius`` of each other; return each point's group and group means."""
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    m = len(points)
    if len(pairs) == 0:
        return np.arange(m), points
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    n_groups, group = connected_components(graph, directed=False)
    # Renumber groups by first appearance so the corner order follows the triangle order.
    first = np.full(n_groups, m, dtype=np.int64)
    np.minimum.at(first, group, np.arange(m))
    # The groups in order of their (distinct) first points: an argsort of ``first``, done by marking.
    is_first = np.zeros(m, dtype=bool)
    is_first[first] = True
    rank = np.empty(n_groups, dtype=np.int64)
    rank[group[np.flatnonzero(is_first)]] = np.arange(n_groups)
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
    m = int(polygon_corners.max(initial=0)) + 1
    if m * m * max(n, 1) < _KEY_LIMIT ** 2:
        # lexsort((cell, hi, lo)) as one sort of unique integer keys, decoded afterwards.
        key = (lo * m + hi) * n + cell
        key.sort()
        cell = key % n
        key //= n
        lo, hi = key // m, key % m
        del key
    else:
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


STAGE = Stage("cells", build_topology, reads=("sites", "canvas_size"), optional_reads=("_triangulation",),
              writes=("cells",))
