"""Voronoi cells of sites in a square canvas: exact clipping, Lloyd relaxation, topology.

Clipping without clipping: every site near a canvas edge is mirrored across that edge. The mirror
image's bisector *is* the edge, and inside the canvas a mirrored site is never closer than its
original, so the Voronoi cells of the original sites in the enlarged set are exactly their cells
clipped to the canvas. One ``scipy.spatial.Delaunay`` of the enlarged set gives everything: the
Voronoi corners are the triangles' circumcentres, and each triangle (a, b, c) with circumcentre o
hands site a the two signed triangles (a, mid(ab), o) and (a, o, mid(ac)), whose sums over all
triangles are a's exact cell area and centroid (obtuse triangles included, thanks to the signs).
A Lloyd step is then one triangulation plus a few ``np.bincount`` calls.

Lloyd steps move the sites only a little, so :func:`lloyd_relax` does not even triangulate every
step: it keeps the triangulation (:class:`_FlipMesh`), moves its points and restores the Delaunay
property with batches of edge flips, and triangulates afresh only when that cannot work.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.sparse import coo_matrix
from scipy.spatial import Delaunay, cKDTree

from .sampling import keep_inside

__all__ = [
    "cell_areas_and_centroids",
    "lloyd_relax",
    "CellTopology",
    "build_topology",
]

# Voronoi corners closer than this (relative to the canvas size) are one corner: cocircular sites,
# which every mirrored pair along an edge produces, give several triangles with one circumcentre.
_CORNER_MERGE = 1e-9
# Qhull: Qbb scales the paraboloid for precision, Qz adds a point at infinity for cocircular input
# (every canvas edge has mirrored, cocircular quads), Q12 allows wide facets, Qt triangulates.
_QHULL_OPTIONS = "Qbb Qz Q12 Qt"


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


def lloyd_relax(
    sites: np.ndarray, size: float, iterations: int, progress=None, *, reuse: bool = True
) -> np.ndarray:
    """Move every site to its clipped cell's centroid, ``iterations`` times.

    Centroids of convex cells inside the canvas are inside the canvas, so sites never leave it.

    Parameters
    ----------
    sites : (n, 2) float64
    progress : callable(done, total) or None, called after every iteration
    reuse : keep one triangulation across the iterations and repair it with edge flips (the
        default); ``False`` triangulates afresh every iteration (the reference, slower).

    Returns
    -------
    relaxed : (n, 2) float64, a new array
    """
    relaxed, _ = _lloyd(sites, size, iterations, progress, reuse)
    return relaxed


def _lloyd(sites, size, iterations, progress=None, reuse=True) -> tuple[np.ndarray, dict]:
    """:func:`lloyd_relax` plus counters: full ``rebuilds`` per step, ``flips``, flip ``rounds``."""
    relaxed = np.array(sites, dtype=float)
    stats = {"rebuilds": [], "flips": [], "rounds": []}
    mesh = None
    for step in range(iterations):
        if reuse:
            rebuilt = mesh is None or not mesh.move_to(relaxed)
            if rebuilt:
                mesh = _FlipMesh(relaxed, size)
            points, simplices, centres = mesh.points, mesh.site_simplices, mesh.site_centres
            stats["rebuilds"].append(int(rebuilt))
            stats["flips"].append(0 if rebuilt else mesh.last_flips)
            stats["rounds"].append(0 if rebuilt else mesh.last_rounds)
        else:
            points, simplices, centres = _triangulate_bounded(relaxed, size, exact=False)
            stats["rebuilds"].append(1)
        _, relaxed = _areas_centroids_from_triangles(points, simplices, centres, len(relaxed))
        relaxed = keep_inside(relaxed, size)
        if progress is not None:
            progress(step + 1, iterations)
    return relaxed, stats


# Four fixed points this many canvas sizes outside the canvas make the hull of the repaired
# triangulation a fixed square, so moving points can never make it concave.
_BOX_MARGIN = 3.0
# A flip needs the fourth point inside the circumcircle by more than this, relative to the quad's
# squared size squared: far above rounding (~1e-15), far below the ties the nudge breaks (~1e-7).
_FLIP_EPS = 1e-12
_MAX_FLIP_ROUNDS = 100


class _FlipMesh:
    """A Delaunay triangulation of sites, mirror images and fixed guards, kept Delaunay as sites move.

    The Lloyd loop moves every site a little per step. Instead of triangulating afresh, the points
    move in place (each mirror image follows its source) and Lawson's edge flips restore the
    Delaunay property: a triangulation whose every edge is locally Delaunay is the Delaunay
    triangulation. That holds only while every triangle keeps its orientation; if one inverts,
    a site needs a mirror image it lacks, the flips do not settle, or a cell leaves the canvas,
    :meth:`move_to` says so and the caller triangulates afresh.

    Attributes
    ----------
    points : (n + k + g, 2) float64, sites, then mirror images, then fixed guard points
    simplices, neighbors : (t, 3) int64, counter-clockwise; ``neighbors[i, j]`` is the triangle
        across from vertex ``j`` (``-1`` on the hull), as in ``scipy.spatial.Delaunay``
    site_simplices, site_centres : the triangles with a site and their circumcentres
    """

    def __init__(self, sites: np.ndarray, size: float):
        n = len(sites)
        self.n, self.size = n, size
        # Sites must have an image within the reference depth; images a bit further out spare
        # rebuilds when a site drifts into that band.
        self.need_depth = _mirror_depth(n, size)
        self.tol = 0.05 * size / np.sqrt(n)
        depth = self.need_depth
        while True:
            band = min(1.25 * depth, size)
            fixed = _guard_points(size, band, size / np.sqrt(n))
            x, y = sites[:, 0], sites[:, 1]
            near = [x < band, x > size - band, y < band, y > size - band]
            self.source = np.concatenate([np.flatnonzero(m) for m in near])
            self.edge = np.concatenate([np.full(int(m.sum()), e, dtype=np.int8) for e, m in enumerate(near)])
            self.has_image = np.stack(near)
            self.points = np.concatenate([sites, self._images(sites), fixed])
            self.fixed_start = n + len(self.source)
            tri = Delaunay(self.points, qhull_options=_QHULL_OPTIONS)
            simplices, neighbors = tri.simplices.astype(np.int64), tri.neighbors.astype(np.int64)
            cw = _orientation(self.points[:, 0], self.points[:, 1], simplices) < 0
            simplices[cw, 1], simplices[cw, 2] = simplices[cw, 2], simplices[cw, 1]
            neighbors[cw, 1], neighbors[cw, 2] = neighbors[cw, 2], neighbors[cw, 1]
            self.simplices, self.neighbors = simplices, neighbors
            if self._cells_inside() or depth >= size:
                return
            depth = min(2.0 * depth, size)

    def _images(self, sites: np.ndarray) -> np.ndarray:
        """Each image's position, bit for bit as :func:`_triangulate_bounded` computes it."""
        images = sites[self.source]
        s2 = 2.0 * self.size
        images[:, 0] = np.select([self.edge == 0, self.edge == 1], [-images[:, 0], s2 - images[:, 0]], images[:, 0])
        images[:, 1] = np.select([self.edge == 2, self.edge == 3], [-images[:, 1], s2 - images[:, 1]], images[:, 1])
        return images + _tie_breaking_nudge(images, self.size)

    def _cells_inside(self) -> bool:
        """Circumcentres of the site triangles; False if a cell may leave the canvas.

        Stricter than :func:`_triangulate_bounded`, whose tolerance lets a cell poke out by up to
        5 % of a spacing: a Voronoi corner beyond an edge is accepted only when its triangle holds
        a site together with its own image across that edge (so the corner lies on the edge, up
        to the nudge). Otherwise a mirror image is missing, and the deeper mirroring of a fresh
        triangulation puts it there, so the cells stay exact whichever way they were computed.
        """
        n, size, fixed_start = self.n, self.size, self.fixed_start
        mine = self.simplices.min(axis=1) < n
        self.site_simplices = self.simplices[mine]
        self.site_centres = c = _circumcentres(self.points, self.site_simplices)
        if self.site_simplices.max() >= fixed_start:
            return False  # a guard point is some site's neighbour: images are missing
        slack = 1e-9 * size
        beyond = np.column_stack([c[:, 0] < -slack, c[:, 0] > size + slack, c[:, 1] < -slack, c[:, 1] > size + slack])
        rows = np.flatnonzero(beyond.any(axis=1))
        if len(rows) == 0:
            return True
        if (np.abs(c[rows] - 0.5 * size) > 0.5 * size + self.tol).any():
            return False
        tri = self.site_simplices[rows]
        on_edge = np.zeros((len(rows), 4), dtype=bool)
        for col in range(3):
            r = np.flatnonzero((tri[:, col] >= n) & (tri[:, col] < fixed_start))
            image = tri[r, col] - n
            own = (tri[r] == self.source[image][:, None]).any(axis=1)
            on_edge[r[own], self.edge[image][own]] = True
        return not (beyond[rows] & ~on_edge).any()

    def move_to(self, sites: np.ndarray) -> bool:
        """Move the points to ``sites`` and flip back to Delaunay; False: triangulate afresh."""
        n, d, size = self.n, self.need_depth, self.size
        x, y = sites[:, 0], sites[:, 1]
        need = np.stack([x < d, x > size - d, y < d, y > size - d])
        if (need & ~self.has_image).any():
            return False
        # On False the caller discards this mesh, so everything changes in place.
        points = self.points
        points[:n] = sites
        points[n:self.fixed_start] = self._images(sites)
        if not (_orientation(points[:, 0], points[:, 1], self.simplices) > 0).all():
            return False
        flips, rounds = _lawson_flips(points, self.simplices, self.neighbors)
        if rounds < 0:
            return False
        self.last_flips, self.last_rounds = flips, rounds
        return self._cells_inside()


def _guard_points(size: float, band: float, spacing: float) -> np.ndarray:
    """Fixed points around the mirror images, and four far corners that make the hull fixed.

    Without the ring the outermost images, nearly in a line, form flat triangles that a tiny move
    inverts. The ring sits one spacing outside the deepest image, one point per spacing, shifted a
    little (deterministically) so it is not cocircular with anything.
    """
    g = band + spacing
    side = size + 2.0 * g
    count = int(np.ceil(side / spacing))
    s = np.arange(count) * (side / count)
    jitter = np.modf(np.arange(count) * 0.6180339887498949)[0] - 0.5
    along = -g + s + 0.25 * (side / count) * jitter
    out = -g - 0.1 * spacing * jitter
    ring = np.concatenate([
        np.column_stack([along, np.full(count, out)]),
        np.column_stack([size - out, along]),
        np.column_stack([size - along, size - out]),
        np.column_stack([out, size - along]),
    ])
    box = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    return np.concatenate([ring, size * (0.5 + (0.5 + _BOX_MARGIN) * box)])


def _orientation(xs: np.ndarray, ys: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    """Twice the signed area of every triangle, positive when counter-clockwise, ``(t,)``."""
    x, y = xs[simplices], ys[simplices]
    x0, y0 = x[:, 0], y[:, 0]
    return (x[:, 1] - x0) * (y[:, 2] - y0) - (y[:, 1] - y0) * (x[:, 2] - x0)


def _lawson_flips(points: np.ndarray, simplices: np.ndarray, neighbors: np.ndarray) -> tuple[int, int]:
    """Flip edges of a valid CCW triangulation, in place, until every edge is locally Delaunay.

    Each round tests the edges of the triangles the last round touched (all edges at first) and
    flips at once every violating edge that is the lowest-numbered violating edge of both its
    triangles, so no triangle takes part in two flips and the lowest violator always flips.
    A flip with the fourth point strictly inside the circumcircle lifts the triangulation's
    paraboloid surface, so there is no cycle and the flips end at the Delaunay triangulation.

    Returns
    -------
    flips : number of flips made
    rounds : number of rounds, or -1 if the flips did not settle (the caller rebuilds)
    """
    t_count = len(simplices)
    xs, ys = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    # Every interior edge once, from its lower-numbered triangle.
    t, k = np.nonzero(neighbors > np.arange(t_count)[:, None])
    t, k, u, j = _across(neighbors, t, k)
    flips = 0
    for rounds in range(_MAX_FLIP_ROUNDS):
        flat = simplices.ravel()
        p, a, b = flat[3 * t + k], flat[3 * t + _NEXT[k]], flat[3 * t + _PREV[k]]
        q = flat[3 * u + j]
        bad = _in_circle(xs, ys, p, a, b, q)
        if not bad.any():
            return flips, rounds
        t, k, u, j = t[bad], k[bad], u[bad], j[bad]
        code = t * 3 + k  # t < u: one code per edge
        lowest = np.full(t_count, np.iinfo(np.int64).max)
        np.minimum.at(lowest, t, code)
        np.minimum.at(lowest, u, code)
        go = (lowest[t] == code) & (lowest[u] == code)
        if not _flip(xs, ys, simplices, neighbors, t[go], k[go], u[go], j[go]):
            return flips, -1
        flips += int(go.sum())
        # Next round: every edge of every triangle flipped now or left violating.
        dirty = np.unique(np.concatenate([t, u]))
        t, k = np.repeat(dirty, 3), np.tile(np.arange(3), len(dirty))
        t, k, u, j = _across(neighbors, t, k)
        swap = t > u
        t, u = np.where(swap, u, t), np.where(swap, t, u)
        k, j = np.where(swap, j, k), np.where(swap, k, j)
        _, first = np.unique(t * 3 + k, return_index=True)
        t, k, u, j = t[first], k[first], u[first], j[first]
    return flips, -1


_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


def _across(neighbors: np.ndarray, t: np.ndarray, k: np.ndarray):
    """The interior edges among ``(t, k)`` as ``(t, k, u, j)``.

    Edge ``k`` of triangle ``t`` is the one across from its vertex ``k``; ``u`` is the triangle
    on the other side and ``j`` the index of its vertex across the edge.
    """
    u = neighbors[t, k]
    inner = u >= 0
    t, k, u = t[inner], k[inner], u[inner]
    row = neighbors[u]
    j = (row[:, 1] == t) + 2 * (row[:, 2] == t)
    return t, k, u, j


def _in_circle(xs: np.ndarray, ys: np.ndarray, p, a, b, q) -> np.ndarray:
    """Whether ``q`` lies clearly inside the circumcircle of the CCW triangles ``(p, a, b)``.

    Relative to ``q`` the determinant keeps its precision; the threshold scales with the quad so
    cocircular quads (mirrored pairs of sites, symmetric input) never flip back and forth.
    """
    qx, qy = xs[q], ys[q]
    px, py = xs[p] - qx, ys[p] - qy
    ax, ay = xs[a] - qx, ys[a] - qy
    bx, by = xs[b] - qx, ys[b] - qy
    pl, al, bl = px * px + py * py, ax * ax + ay * ay, bx * bx + by * by
    det = pl * (ax * by - ay * bx) + al * (bx * py - by * px) + bl * (px * ay - py * ax)
    scale = np.maximum(np.maximum(pl, al), bl)
    return det > _FLIP_EPS * scale * scale


def _flip(xs, ys, simplices, neighbors, t, k, u, j) -> bool:
    """Flip the shared edge of each pair ``(t, u)`` in place; False if a new triangle is not CCW.

    Triangle ``t = (p, a, b)`` with ``p`` across from the edge and ``u = (q, b, a)`` become
    ``t = (p, a, q)`` and ``u = (q, b, p)``; the two outer edges that change triangle, and their
    outer neighbours' pointers, move with them.
    """
    k1, k2, j1, j2 = _NEXT[k], _PREV[k], _NEXT[j], _PREV[j]
    p, a, b, q = simplices[t, k], simplices[t, k1], simplices[t, k2], simplices[u, j]
    n_pb, n_pa = neighbors[t, k1], neighbors[t, k2]
    n_qa, n_qb = neighbors[u, j1], neighbors[u, j2]
    new_t = np.column_stack([p, a, q])
    new_u = np.column_stack([q, b, p])
    quads = np.concatenate([new_t, new_u])
    if not (_orientation(xs, ys, quads) > 0).all():
        return False
    simplices[t], simplices[u] = new_t, new_u
    neighbors[t] = np.column_stack([n_qa, u, n_pa])
    neighbors[u] = np.column_stack([n_pb, t, n_qb])

    flipped = np.zeros(len(simplices), dtype=bool)
    flipped[t] = flipped[u] = True
    partner = np.full(len(simplices), -1, dtype=np.int64)
    partner[t], partner[u] = u, t
    # A new row may point at a triangle that flipped too: the edge now lies in one of its pair.
    rows = np.concatenate([t, u])
    for col in range(3):
        x = neighbors[rows, col]
        moved = x >= 0
        moved[moved] = flipped[x[moved]]
        r, x = rows[moved], x[moved]
        v1, v2 = simplices[r, (col + 1) % 3], simplices[r, (col + 2) % 3]
        sx = simplices[x]
        has_both = ((sx == v1[:, None]).any(axis=1)) & ((sx == v2[:, None]).any(axis=1))
        neighbors[r, col] = np.where(has_both, x, partner[x])
    # Unflipped outer neighbours of the edges that changed triangle point at the new owner.
    outer = np.concatenate([n_pb, n_qa])
    old = np.concatenate([t, u])
    new = np.concatenate([u, t])
    keep = outer >= 0
    keep[keep] = ~flipped[outer[keep]]
    outer, old, new = outer[keep], old[keep], new[keep]
    cols = np.argmax(neighbors[outer] == old[:, None], axis=1)
    neighbors[outer, cols] = new
    return True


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
