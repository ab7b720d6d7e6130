"""The vertical walls of the terraced solid, and the border skirts of both styles.

A wall stands on every Voronoi edge whose two cells differ in height (facing the lower cell) and
on every border edge (down to the base). Where three cells meet at different heights, the wall
between the highest and the lowest gets a vertex at the middle height on that corner's vertical
line, so walls meet edge to edge (no T-junctions). The heights met at each corner are found as
exact integer keys (:func:`_corner_levels`), each wall's two sides as runs of those levels
(:func:`_wall_chains`), and the walls triangulated as two fans without slivers
(:func:`_wall_triangles`), all with whole-array numpy operations.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import _Part
from .islandmesh import WALL

__all__ = ["WALL_UV_INSET"]

#: Wall UVs are the wall's corners moved this fraction of the way towards the owning cell's site,
#: so a wall samples its own cell's colour from the texture and never the neighbour's across the edge.
WALL_UV_INSET = 0.25

def _sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)`` for a 1-D array, by sorting: numpy 2.3+'s hash-based ``unique`` of
    integers is over 100 times slower than a sort on millions of values."""
    s = np.sort(values, kind="stable")
    if len(s) < 2:
        return s
    keep = np.empty(len(s), dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]

def _corner_levels(island, height: np.ndarray, base: float):
    """The distinct heights met at each corner's vertical line, as a sorted searchable list.

    Heights are replaced by their rank among all distinct heights, so ``(corner, height)`` pairs
    become exact integer keys that ``np.searchsorted`` can find.

    Returns
    -------
    keys : (L,) int64, ascending ``corner * n_ranks + rank``
    levels : (L,) float64, the height of each key
    n_ranks : int
    cell_rank : (n,) int64, the rank of every cell's height
    base_rank : int, the rank of the base height (0: it is the lowest)
    """
    border = _sorted_unique(island.edge_corners[island.edge_cells[:, 1] < 0].ravel())
    values, inverse = np.unique(np.append(height, base), return_inverse=True)
    cell_rank, base_rank = inverse[:-1], inverse[-1]
    n_ranks = len(values)
    keys = np.empty(len(island.polygon_corners) + len(border), dtype=np.int64)
    k = len(island.polygon_corners)
    np.multiply(island.polygon_corners, n_ranks, out=keys[:k])
    keys[:k] += np.repeat(cell_rank, island.polygon_sizes)
    np.multiply(border, n_ranks, out=keys[k:])
    keys[k:] += base_rank
    keys = _sorted_unique(keys)
    return keys, values[keys % n_ranks], n_ranks, cell_rank, base_rank


def _terraced_walls(island, height: np.ndarray, base: float) -> _Part:
    """Walls on every edge between cells of different height, and skirts on the canvas border."""
    corner_levels = _corner_levels(island, height, base)
    ec, owner, chains = _wall_chains(island, height, base, corner_levels)
    levels = corner_levels[1]
    del corner_levels
    return _walls(island, ec, owner, chains, levels)


def _wall_chains(island, height: np.ndarray, base: float, corner_levels):
    """The terraced walls: every edge between cells of different height, and the canvas border.

    Parameters
    ----------
    corner_levels : what :func:`_corner_levels` returns for these heights

    Returns
    -------
    ec : (w, 2) int64, the corners of each wall's edge
    owner : (w,) int64, the higher cell (on the border, the border cell: the base is lowest)
    chains : ``[(start0, stop0), (start1, stop1)]``, each (w,) int64: the levels (indices into
        ``corner_levels``'s ``levels``, bottom to top) on the wall's side at corner ``ec[:, 0]`` and
        at ``ec[:, 1]``; every chain ends at the owner's own height at that corner
    """
    a, b = island.edge_cells[:, 0], island.edge_cells[:, 1]
    on_border = b < 0
    hb = np.where(on_border, base, height[np.maximum(b, 0)])
    ha = height[a]
    keep = np.flatnonzero(ha != hb)
    ec, a, b, ha, hb = island.edge_corners[keep], a[keep], b[keep], ha[keep], hb[keep]
    del keep, on_border
    owner = np.where(ha > hb, a, b)  # the higher cell; on the border always a (base is lowest)
    del ha, hb

    keys, _, n_ranks, cell_rank, base_rank = corner_levels
    rank_a = cell_rank[a]
    rank_b = np.where(b < 0, base_rank, cell_rank[np.maximum(b, 0)])
    rank_lo, rank_hi = np.minimum(rank_a, rank_b), np.maximum(rank_a, rank_b)
    del rank_a, rank_b, a, b
    # Both cells of an edge touch both its corners, so both heights are levels of both corners.
    chains = []
    for c in (ec[:, 0], ec[:, 1]):
        at = c * n_ranks
        start = np.searchsorted(keys, at + rank_lo)
        stop = np.searchsorted(keys, at + rank_hi)
        stop += 1
        chains.append((start, stop))
    return ec, owner, chains


def _walls(island, ec: np.ndarray, owner: np.ndarray, chains, levels: np.ndarray) -> _Part:
    """Vertical walls, one per edge ``ec[w] = (c0, c1)``, owned by cell ``owner[w]``, with their
    own vertices (:func:`_wall_triangles`), outward normals and UVs inset towards the owner's site."""
    walls = _wall_triangles(island, ec, owner, chains)
    vwall = walls.vertex_wall
    y = levels[walls.level]
    walls.level = None  # dropped as soon as used: 112 MB each at a million cells
    xy = island.corners[walls.corner]
    walls.corner = None
    owner_v = owner[vwall]
    uv_xy = island.sites[owner_v]
    uv_xy -= xy
    uv_xy *= WALL_UV_INSET
    uv_xy += xy
    return _Part(
        xy=xy,
        y=y,
        faces=walls.faces,
        face_normals=(walls.outward, walls.face_wall),
        vertex_normals=(walls.outward, vwall),
        cell_of_vertex=owner_v,
        cell_of_face=owner[walls.face_wall],
        kind=WALL,
        uv_xy=uv_xy,
    )


@dataclass(eq=False)
class _WallTriangles:
    """The vertices and triangles of the walls, before any geometry is attached (fields may be
    set to None once used, to free them early).

    Attributes
    ----------
    vertex_wall : (v,) int64, the wall of every wall vertex (vertices wall by wall)
    level : (v,) int64, its level (index into the corner levels: a corner and a height)
    corner : (v,) int64, its Voronoi corner
    faces : (f, 3) int64, triangles over the wall vertices, facing out of the owner's prism
    face_wall : (f,) int64, the wall of every triangle
    outward : (w, 3) float64, every wall's unit outward normal in the output frame
    """

    vertex_wall: np.ndarray
    level: np.ndarray
    corner: np.ndarray
    faces: np.ndarray
    face_wall: np.ndarray
    outward: np.ndarray


def _wall_triangles(island, ec: np.ndarray, owner: np.ndarray, chains) -> _WallTriangles:
    """The vertices and triangles of vertical walls, one per edge ``ec[w] = (c0, c1)``, owned by
    cell ``owner[w]``.

    Each wall's side at corner ``c0`` carries the levels ``start0 .. stop0 - 1`` (ascending,
    bottom to top), its side at ``c1`` the levels ``start1 .. stop1 - 1``. The wall is the convex
    polygon of both sides; it is triangulated without slivers of zero area as two fans: every
    segment of side 0 to the bottom vertex of side 1, every segment of side 1 to the top of side 0
    (the diagonal bottom-1 / top-0 splits the rectangle into those two triangles).

    The wall's vertices are side 0 bottom to top, then side 1 bottom to top. Seen along the
    wall's horizontal direction ``d = c1 - c0`` (abscissa) and up (ordinate), every side-0 triangle
    runs clockwise and every side-1 triangle counter-clockwise, so which of them must be reversed
    to face outward follows from the wall alone, with no per-triangle cross product.
    """
    (s0, e0), (s1, e1) = chains
    n0, n1 = e0 - s0, e1 - s1
    del e0, e1
    per_wall = n0 + n1
    w_first = np.cumsum(per_wall) - per_wall
    n_walls = len(ec)
    n_v = int(per_wall.sum())

    # Per vertex: its wall, its place j in the wall, whether it is on side 0, its level and corner.
    vwall = np.repeat(np.arange(n_walls), per_wall)
    j = np.arange(n_v)
    j -= w_first[vwall]
    n0_v = n0[vwall]
    side0 = j < n0_v
    level = np.where(side0, s0[vwall] + j, s1[vwall] + (j - n0_v))
    corner = np.where(side0, ec[vwall, 0], ec[vwall, 1])
    # Lower vertex of each segment: side 0 below its top, side 1 below its top (the wall's last).
    seg0 = np.flatnonzero(side0 & (j < n0_v - 1))
    seg1 = np.flatnonzero(~side0 & (j < per_wall[vwall] - 1))
    del j, n0_v, side0
    wall_of_seg0, wall_of_seg1 = vwall[seg0], vwall[seg1]

    # Outward = horizontal, perpendicular to the edge, away from the owner's site. In the output
    # frame (X, Y, Z) = (x, h, y) the perpendicular of d = (dx, dy) is (dy, 0, -dx).
    p0, p1 = island.corners[ec[:, 0]], island.corners[ec[:, 1]]
    d = p1 - p0
    perp = np.column_stack([d[:, 1], -d[:, 0]])
    towards_site = np.einsum("ij,ij->i", perp, island.sites[owner] - p0)
    flip = towards_site > 0
    perp *= np.where(flip, -1.0, 1.0)[:, None] / np.linalg.norm(d, axis=1)[:, None]
    outward = np.column_stack([perp[:, 0], np.zeros(n_walls), perp[:, 1]])
    del p0, p1, d, perp, towards_site

    # Side-0 triangle (seg, seg + 1, bottom of side 1): its normal is +(dy, 0, -dx) * rise, so it
    # faces outward unless the outward normal was flipped; side-1 triangles (seg, seg + 1, top of
    # side 0) the other way round. A reversed triangle is (c, b, a).
    n_f0 = len(seg0)
    faces = np.empty((n_f0 + len(seg1), 3), dtype=np.int64)
    for rows, seg, wall, tip_shift, backwards in (
        (slice(0, n_f0), seg0, wall_of_seg0, 0, flip[wall_of_seg0]),
        (slice(n_f0, None), seg1, wall_of_seg1, -1, ~flip[wall_of_seg1]),
    ):
        tip = w_first[wall] + n0[wall]
        if tip_shift:
            tip += tip_shift
        out = faces[rows]
        out[:, 0] = np.where(backwards, tip, seg)
        np.add(seg, 1, out=out[:, 1])
        out[:, 2] = np.where(backwards, seg, tip)
        del tip, backwards
    face_wall = np.concatenate([wall_of_seg0, wall_of_seg1])
    return _WallTriangles(vwall, level, corner, faces, face_wall, outward)
