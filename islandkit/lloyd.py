"""Lloyd relaxation: sites moved to their clipped cells' centroids, with one triangulation repaired by edge flips.

Lloyd steps move the sites only a little, so :func:`relax` does not triangulate every step: it
keeps the triangulation (:class:`FlipMesh`), moves its points (each mirror image follows its
site) and restores the Delaunay property with batches of Lawson edge flips, and triangulates
afresh only when that cannot work (a triangle inverts, a site needs a mirror image it lacks, a
cell would leave the canvas). ``reuse=False`` triangulates every step: the reference.

The triangulation carries the images the final cells need too (the covering band of
:func:`islandkit.cells.covering_band`, corners included), so the stage hands its last one to the
cell stage, which moves it to the final sites (:meth:`FlipMesh.covering_triangulation`) instead of
triangulating again.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from .cells import (
    QHULL_OPTIONS, areas_and_centroids, circumcentres, covering_band, covering_points, mirror_depth, mirror_sources,
    reflect, tie_breaking_nudge, triangulate_bounded,
)
from .sampling import SitesConfig, keep_inside
from .stage import Stage

__all__ = ["relax", "lloyd_relax", "LloydStats", "FlipMesh", "orientation", "in_circle", "MAX_FLIP_ROUNDS",
           "STAGE"]


@dataclass(frozen=True)
class LloydStats:
    """What a relaxation did, step by step (for benchmarks and tests).

    Attributes
    ----------
    rebuilds : per step, 1 if the triangulation was built afresh, else 0
    flips : per step, edge flips that repaired it (0 on a rebuild)
    rounds : per step, rounds of parallel flips (0 on a rebuild)
    """

    rebuilds: tuple[int, ...]
    flips: tuple[int, ...]
    rounds: tuple[int, ...]

    def __getitem__(self, key: str) -> tuple[int, ...]:
        return getattr(self, key)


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
    relaxed, _ = relax(sites, size, iterations, progress, reuse=reuse)
    return relaxed


def relax(sites: np.ndarray, size: float, iterations: int, progress=None, *, reuse: bool = True
          ) -> tuple[np.ndarray, LloydStats]:
    """:func:`lloyd_relax` plus what it did (:class:`LloydStats`)."""
    relaxed, stats, _ = _relax(sites, size, iterations, progress, reuse=reuse)
    return relaxed, stats


def _relax(sites: np.ndarray, size: float, iterations: int, progress=None, *, reuse: bool = True):
    """``(relaxed, stats, mesh)``: :func:`relax` and its last :class:`FlipMesh` (None without reuse
    or iterations), whose :meth:`FlipMesh.covering_triangulation` gives the cells of ``relaxed``."""
    relaxed = np.array(sites, dtype=float)
    stats = {"rebuilds": [], "flips": [], "rounds": []}
    mesh = None
    for step in range(iterations):
        if reuse:
            rebuilt = mesh is None or not mesh.move_to(relaxed)
            if rebuilt:
                mesh = FlipMesh(relaxed, size)
            points, simplices, centres = mesh.points, mesh.site_simplices, mesh.site_centres
            stats["rebuilds"].append(int(rebuilt))
            stats["flips"].append(0 if rebuilt else mesh.last_flips)
            stats["rounds"].append(0 if rebuilt else mesh.last_rounds)
        else:
            points, simplices, centres = triangulate_bounded(relaxed, size, exact=False)
            stats["rebuilds"].append(1)
        _, relaxed = areas_and_centroids(points, simplices, centres, len(relaxed))
        relaxed = keep_inside(relaxed, size)
        if progress is not None:
            progress(step + 1, iterations)
    return relaxed, LloydStats(*(tuple(stats[k]) for k in ("rebuilds", "flips", "rounds"))), mesh


# Four fixed points this many canvas sizes outside the canvas make the hull of the repaired
# triangulation a fixed square, so moving points can never make it concave.
_BOX_MARGIN = 3.0
# A flip needs the fourth point inside the circumcircle by more than this, relative to the quad's
# squared size squared: far above rounding (~1e-15), far below the ties the nudge breaks (~1e-7).
_FLIP_EPS = 1e-12
MAX_FLIP_ROUNDS = 100


class FlipMesh:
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
        self.need_depth = mirror_depth(n, size)
        self.tol = 0.05 * size / np.sqrt(n)
        depth = self.need_depth
        # Images as deep as the final cells' covering band (islandkit.cells.covering_band) and across
        # the corners too, so that after the last step the same triangulation, its images moved to
        # their exact places, is that of the final cells (covering_triangulation).
        cover = 1.25 * covering_band(sites, size)
        while True:
            band = min(max(1.25 * depth, cover), size)
            fixed = _guard_points(size, band, size / np.sqrt(n))
            self.source, self.across = mirror_sources(sites, size, band, corners=True)
            # has_image[e, i]: site i has an image across edge e
            self.has_image = np.zeros((4, n), dtype=bool)
            self.has_image[self.across.max(axis=1), self.source] = True
            self.points = np.concatenate([sites, self._images(sites), fixed])
            self.fixed_start = n + len(self.source)
            tri = Delaunay(self.points, qhull_options=QHULL_OPTIONS)
            simplices, neighbors = tri.simplices.astype(np.int64), tri.neighbors.astype(np.int64)
            cw = orientation(self.points[:, 0], self.points[:, 1], simplices) < 0
            simplices[cw, 1], simplices[cw, 2] = simplices[cw, 2], simplices[cw, 1]
            neighbors[cw, 1], neighbors[cw, 2] = neighbors[cw, 2], neighbors[cw, 1]
            self.simplices, self.neighbors = simplices, neighbors
            if self._cells_inside() or depth >= size:
                return
            depth = min(2.0 * depth, size)

    def _images(self, sites: np.ndarray) -> np.ndarray:
        """Each image's position, bit for bit as :func:`_triangulate_bounded` computes it."""
        images = reflect(sites, self.source, self.across, self.size)
        return images + tie_breaking_nudge(images, self.size)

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
        self.site_centres = c = circumcentres(self.points, self.site_simplices)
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
            on_edge[r[own], self.across[image].max(axis=1)[own]] = True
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
        if not (orientation(points[:, 0], points[:, 1], self.simplices) > 0).all():
            return False
        flips, rounds = _lawson_flips(points, self.simplices, self.neighbors)
        if rounds < 0:
            return False
        self.last_flips, self.last_rounds = flips, rounds
        return self._cells_inside()

    def covering_triangulation(self, sites: np.ndarray):
        """The Delaunay triangulation of ``covering_points(sites)`` (:mod:`islandkit.cells`) made
        from this one: ``(points, ccw simplices with a site, their circumcentres, every simplex of
        those points)``, as the cell stage's Qhull call returns it, or None where that cannot be
        vouched for (then the caller triangulates afresh). Moves this mesh's points: use it last.

        The sites move to ``sites`` and the images to their exact mirror positions (no nudge), and
        edge flips make the triangulation Delaunay again. It is then the Delaunay triangulation of
        the covering points plus images beyond the covering band and the guards, and its triangles
        with only covering points are Delaunay triangles of the covering points alone (their empty
        circles hold no point of the larger set). They are *the* triangles the cells and the
        heightmap read (up to ties of cocircular points) when every triangle with a site has only
        covering points (so each cell is exact and bounded) and no triangle with another point
        meets the canvas (so the covering triangles alone cover it). Both are checked.
        """
        n, size = self.n, self.size
        if len(sites) != n or n < 2:
            return None  # (one site: the cell stage's own fallback, as for a fresh triangulation)
        points_c, source_c = covering_points(sites, size)
        _, across_c = mirror_sources(sites, size, covering_band(sites, size), corners=True)
        # Every image the covering points need must be one of this mesh's: (source, edges) as one key.
        def key(source, across):
            return (source.astype(np.int64) * 3 + (across[:, 0] + 1)) * 5 + (across[:, 1] + 1)
        have = key(self.source, self.across)
        order = np.argsort(have, kind="stable")
        need = key(source_c, across_c)
        at = np.minimum(np.searchsorted(have, need, sorter=order), len(have) - 1) if len(have) else None
        if at is None and len(need):
            return None
        if len(need) and not np.array_equal(have[order[at]], need):
            return None
        image_of = order[at] if len(need) else np.empty(0, dtype=np.int64)
        points = self.points
        points[:n] = sites
        points[n:self.fixed_start] = reflect(sites, self.source, self.across, size)
        if not (orientation(points[:, 0], points[:, 1], self.simplices) > 0).all():
            return None
        _, rounds = _lawson_flips(points, self.simplices, self.neighbors)
        if rounds < 0:
            return None
        # Renumber: sites, the covering images in their order, then the other images and guards.
        m, k = len(points), len(need)
        new = np.full(m, -1, dtype=np.int64)
        new[:n] = np.arange(n)
        new[n + image_of] = n + np.arange(k)
        rest = np.flatnonzero(new < 0)
        new[rest] = n + k + np.arange(len(rest))
        moved = np.empty_like(points)
        moved[new] = points
        if not np.array_equal(moved[: n + k], points_c):
            return None
        tris = new[self.simplices]
        covering = (tris < n + k).all(axis=1)
        with_site = (tris < n).any(axis=1)
        if (with_site & ~covering).any():
            return None  # a cell would reach a point beyond the covering band
        if _meets_square(moved, tris[~covering], size).any():
            return None  # the covering triangles alone might not cover the canvas
        simplices = tris[with_site]
        centres = circumcentres(points_c, simplices)
        tol = 1e-7 * size
        if (centres < -tol).any() or (centres > size + tol).any():
            return None
        return points_c, simplices, centres, tris[covering].astype(np.int32)


def _meets_square(points: np.ndarray, triangles: np.ndarray, size: float) -> np.ndarray:
    """Whether each CCW triangle meets the closed square ``[0, size]^2``: (t,) bool.

    Separating axes: the square's two axes (the bounding boxes) and the triangle's three edge
    normals (all four square corners strictly outside one edge). Touching counts as meeting.
    """
    x, y = points[:, 0][triangles], points[:, 1][triangles]
    meets = (x.min(axis=1) <= size) & (x.max(axis=1) >= 0.0) & (y.min(axis=1) <= size) & (y.max(axis=1) >= 0.0)
    corners = np.array([[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]])
    for i in range(3):
        j = (i + 1) % 3
        ex, ey = x[:, j] - x[:, i], y[:, j] - y[:, i]
        # CCW: the inside is to the left of every edge; outside when the cross product is negative.
        outside = np.ones(len(triangles), dtype=bool)
        for cx, cy in corners:
            outside &= ex * (cy - y[:, i]) - ey * (cx - x[:, i]) < 0.0
        meets &= ~outside
    return meets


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


def orientation(xs: np.ndarray, ys: np.ndarray, simplices: np.ndarray) -> np.ndarray:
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
    for rounds in range(MAX_FLIP_ROUNDS):
        flat = simplices.ravel()
        p, a, b = flat[3 * t + k], flat[3 * t + _NEXT[k]], flat[3 * t + _PREV[k]]
        q = flat[3 * u + j]
        bad = in_circle(xs, ys, p, a, b, q)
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


def in_circle(xs: np.ndarray, ys: np.ndarray, p, a, b, q) -> np.ndarray:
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
    if not (orientation(xs, ys, quads) > 0).all():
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


def _relax_stage(sites: np.ndarray, canvas_size: float, settings: SitesConfig, *, progress=None):
    relaxed, _, mesh = _relax(sites, canvas_size, settings.lloyd_iterations, progress)
    return relaxed, mesh


#: The stage hands its last repaired triangulation to the cell stage (``_triangulation``, a value
#: for later stages only, not kept in the island), which makes the final cells from it instead of
#: triangulating afresh (:meth:`FlipMesh.covering_triangulation`).
STAGE = Stage("lloyd", _relax_stage, reads=("sites", "canvas_size"), writes=("sites", "_triangulation"), updates=("sites",),
              group="sites", settings=SitesConfig, progress=True)
