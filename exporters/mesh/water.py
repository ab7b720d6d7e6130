"""The water layer in 3D: flat lake surfaces at their level and river ribbons lying on the terrain, in the mesh's frame.

Shared by the 3D formats (the glTF ``Water`` node, USD's ``Geom/Water`` prims). Coordinates are
those of :mod:`exporters.mesh`: metres, +Y up, ``X = (x - S/2) * meters_per_unit``,
``Z = (y - S/2) * meters_per_unit``.

- Lakes: every lake cell's polygon, fan-triangulated, at the lake's level (its spill height, in
  the mesh's metres) plus :data:`WATER_OFFSET`: above the lake cells' terrain, never below it.
- Rivers: each river path (:func:`exporters.water.river_paths`, carried on to its shore) is cut
  into pieces no longer than a third of the cell spacing, and every cross-section sits
  :data:`WATER_OFFSET` above the terrain under its centre: the cell's terrace top in the
  ``terraced`` style, the surface through the cell's fan in the ``smooth`` style (and never below
  sea level, where a river meets the sea). Where the path
  crosses from one terrace to another, two cross-sections stand at the crossing (on the bisector
  of the two sites, the cells' shared wall), one at each terrace's height: the ribbon steps down
  the wall instead of cutting through it. Each piece is its own quad, so the ribbon cannot fold
  on the inside of a bend (:func:`_ribbon`).
- Every triangle has area (at least :data:`MIN_TRIANGLE_AREA`) and is wound counter-clockwise
  about its vertex normals, as glTF's front faces are: +Y, horizontal and downstream on a step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit.formats import memoized

from ..heights import HeightOptions, UnitsOptions, elevation_to_metres
from ..water import river_paths
from .terrain import MeshOptions

__all__ = ["WaterMesh", "RiverCurve", "build_water", "WATER_OFFSET", "WATER_COLOR", "WATER_ALPHA"]

#: How far water floats above the terrain it lies on, in metres (enough to win the depth test).
WATER_OFFSET = 0.05
#: sRGB colour and opacity of rivers and lakes in the 3D formats.
WATER_COLOR = "#3a8fd1"
WATER_ALPHA = 0.85


@dataclass(frozen=True, eq=False)
class RiverCurve:
    """One river as a polyline on the terrain, in the mesh frame.

    Attributes
    ----------
    points : (k, 3) float64, metres, +Y up, :data:`WATER_OFFSET` above the terrain under each point
    widths : (k,) float64, metres
    flow : (k,) float64, the river's ``flow`` per point, spread along the points as ``widths`` is
    cells : (k,) int64, the cell each point lies in (its nearest site)
    river : int, the id of the island's ``rivers`` record
    """

    points: np.ndarray
    widths: np.ndarray
    flow: np.ndarray | None = None
    cells: np.ndarray | None = None
    river: int = -1


@dataclass(frozen=True, eq=False)
class WaterMesh:
    """Lakes and rivers, ready for the 3D writers.

    Attributes
    ----------
    vertices : (v, 3) float64 and faces : (f, 3) int64, lakes then river ribbons, counter-clockwise
        seen from their front (+Y for lakes and ribbons, downstream for the steps down terrace walls);
        no triangle without area
    normals : (v, 3) float64, unit vertex normals agreeing with that winding (+Y, horizontal on a step)
    face_kind : (f,) int8, 0 lake, 1 river
    curves : list of RiverCurve, the rivers' centre lines (USD writes them as BasisCurves, usdz the ribbons)
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    face_kind: np.ndarray
    curves: list

    @property
    def is_empty(self) -> bool:
        return len(self.faces) == 0


def build_water(island, options) -> WaterMesh:
    """The island's water in 3D (empty without hydrology), built once per export."""
    specs = tuple(options.spec(c) for c in (MeshOptions, HeightOptions, UnitsOptions))
    return memoized(island, ("water_mesh", *specs), lambda: _build(island, *specs))


def _build(island, mesh: MeshOptions, heights: HeightOptions, units: UnitsOptions) -> WaterMesh:
    terrain = _Terrain(island, mesh.mesh_style, heights)
    verts, normals, faces, kinds = [], [], [], []
    lake_v, lake_f = _lakes(island, heights)
    if len(lake_f):
        verts.append(lake_v)
        normals.append(np.tile([0.0, 0.0, 1.0], (len(lake_v), 1)))  # canvas x, y, height: up
        faces.append(lake_f)
        kinds.append(np.zeros(len(lake_f), dtype=np.int8))
    curves = []
    offset = sum(len(v) for v in verts)
    for path in river_paths(island):
        xy, y = terrain.drape(path.points)
        y = np.maximum(y, 0.0)  # a river reaching the sea meets it at sea level, not on the sea floor
        width = _spread(path.width, len(xy))
        if len(xy) < 2:
            continue
        ribbon_v, ribbon_n, ribbon_f = _ribbon(xy, y + WATER_OFFSET, width / units.meters_per_unit)
        verts.append(ribbon_v)
        normals.append(ribbon_n)
        faces.append(ribbon_f + offset)
        kinds.append(np.ones(len(ribbon_f), dtype=np.int8))
        offset += len(ribbon_v)
        flow = _spread(path.flow, len(xy)) if path.flow is not None else None
        curves.append(RiverCurve(_frame(np.column_stack([xy, y + WATER_OFFSET]), island, units), width, flow,
                                 terrain.tree.query(xy)[1].astype(np.int64), path.river))
    if not verts:
        return WaterMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)),
                         np.zeros(0, dtype=np.int8), [])
    return _tidy(_frame(np.concatenate(verts), island, units), np.concatenate(normals)[:, [0, 2, 1]],
                 np.concatenate(faces).astype(np.int64), np.concatenate(kinds), curves)


def _spread(values: np.ndarray, m: int) -> np.ndarray:
    """Per-point ``values`` (k,) of a river path stretched evenly over the ``m`` points of its draped
    polyline: (m,) float64 (the ribbon's widths and the curves' widths and flows alike)."""
    if len(values) > 1:
        return np.interp(np.arange(m), np.linspace(0, m - 1, len(values)), values)
    return np.full(m, float(values[0]))


#: Triangles below this area (m²) are dropped: slivers of a polygon's repeated or collinear
#: corners, which cover nothing and have no normal.
MIN_TRIANGLE_AREA = 1e-6


def _tidy(vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, kinds: np.ndarray, curves: list) -> WaterMesh:
    """Drop the triangles without area and wind the rest counter-clockwise about their vertex normals.

    ``normals`` (v, 3) are in the mesh frame; ``faces`` (f, 3) index ``vertices`` (v, 3), metres."""
    v = vertices[faces]
    geometric = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    keep = 0.5 * np.linalg.norm(geometric, axis=1) >= MIN_TRIANGLE_AREA
    # glTF's front faces are counter-clockwise: turn every triangle to face the way its normals do.
    flip = np.einsum("fk,fck->f", geometric, normals[faces]) < 0
    faces = np.where(flip[:, None], faces[:, [0, 2, 1]], faces)[keep]
    used, faces = np.unique(faces, return_inverse=True)
    return WaterMesh(vertices[used], faces.reshape(-1, 3).astype(np.int64), normals[used], kinds[keep], curves)


def _frame(xyh: np.ndarray, island, units: UnitsOptions) -> np.ndarray:
    """Canvas (x, y) plus height -> the mesh frame (X, Y up, Z), metres."""
    s, mpu = island.canvas_size, units.meters_per_unit
    return np.column_stack([(xyh[:, 0] - s / 2) * mpu, xyh[:, 2], (xyh[:, 1] - s / 2) * mpu])


def _lakes(island, heights: HeightOptions) -> tuple[np.ndarray, np.ndarray]:
    lakes = island.products.get("lakes", ())
    if not lakes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    cells = np.concatenate([np.asarray(lake.cells) for lake in lakes])
    level = np.concatenate([np.full(len(lake.cells), lake.level) for lake in lakes])
    metres = elevation_to_metres(level, heights) + WATER_OFFSET
    offsets, ids, corners = island.polygon_offsets, island.polygon_corners, island.corners
    sizes = offsets[cells + 1] - offsets[cells]
    slots = np.concatenate([np.arange(offsets[c], offsets[c + 1]) for c in cells.tolist()])
    xy = corners[ids[slots]]
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    n_tri = sizes - 2
    tri_first = np.repeat(first, n_tri)
    j = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    # Corners run counter-clockwise in (x, y); (0, j + 1, j) faces +Y in the mesh frame (see mesh.py).
    faces = np.column_stack([tri_first, tri_first + j + 1, tri_first + j])
    return np.column_stack([xy, np.repeat(metres, sizes)]), faces


def _ribbon(xy: np.ndarray, y: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A river ribbon along the polyline ``xy`` (canvas units), ``width`` wide (canvas units), at heights ``y``.

    A quad across each piece of the path. Where the path bends gently, neighbouring pieces share a
    cross-section on the bend's bisector; where that would fold a quad over itself (a bend sharper
    than the river is wide), the pieces end square on their own cross-sections and a wedge closes
    the gap on the outside of the bend. A step down a terrace wall (points at one (x, y), see
    :meth:`_Terrain._steps`) is an upright quad facing downstream, with its own vertices.

    Returns
    -------
    vertices : (v, 3) canvas x, canvas y, height; normals : (v, 3) in the same axes; faces : (f, 3),
    wound by :func:`_tidy`.
    """
    half = 0.5 * width
    k = len(xy)
    step = xy[1:] - xy[:-1]
    length = np.linalg.norm(step, axis=1)
    moving = length > 0
    direction = np.zeros_like(step)
    direction[moving] = step[moving] / length[moving, None]
    across = np.column_stack([-direction[:, 1], direction[:, 0]])  # (k - 1, 2), left of each piece
    # A point between two pieces may share one cross-section, on the bisector of their normals.
    bisector = np.zeros((k, 2))
    shared = np.zeros(k, dtype=bool)
    shared[1:-1] = moving[:-1] & moving[1:]
    total = across[:-1] + across[1:]
    norm = np.linalg.norm(total, axis=1)
    shared[1:-1] &= norm > 1e-6  # not a U-turn
    bisector[1:-1][shared[1:-1]] = total[shared[1:-1]] / norm[shared[1:-1], None]
    pieces = np.flatnonzero(moving)
    n = across[pieces]
    while True:  # unshare the cross-sections of every piece whose quad would fold (at most k rounds)
        a = np.where(shared[pieces, None], bisector[pieces], n)
        b = np.where(shared[pieces + 1, None], bisector[pieces + 1], n)
        l0, r0 = xy[pieces] + a * half[pieces, None], xy[pieces] - a * half[pieces, None]
        l1, r1 = xy[pieces + 1] + b * half[pieces + 1, None], xy[pieces + 1] - b * half[pieces + 1, None]
        floor = 0.02 * length[pieces] * np.minimum(half[pieces], half[pieces + 1])
        bad = (_cross2(r0 - l0, l1 - l0) <= floor) | (_cross2(r1 - r0, l1 - r0) <= floor)
        bad &= shared[pieces] | shared[pieces + 1]
        if not bad.any():
            break
        shared[pieces[bad]] = False
        shared[pieces[bad] + 1] = False
    verts: list = []
    normals: list = []
    faces: list = []
    up = (0.0, 0.0, 1.0)

    def add(points: list, normal) -> list[int]:
        verts.extend(points)
        normals.extend([normal] * len(points))
        return list(range(len(verts) - len(points), len(verts)))

    section = {j: add([(*(xy[j] + bisector[j] * half[j]), y[j]), (*(xy[j] - bisector[j] * half[j]), y[j])], up)
               for j in np.flatnonzero(shared).tolist()}
    for i, (la, ra, lb, rb) in zip(pieces.tolist(), zip(l0, r0, l1, r1)):
        start = section.get(i) or add([(*la, y[i]), (*ra, y[i])], up)
        stop = section.get(i + 1) or add([(*lb, y[i + 1]), (*rb, y[i + 1])], up)
        faces += [(start[0], start[1], stop[0]), (start[1], stop[1], stop[0])]
    # Runs of points at one place: a plain point (length 1) or the cross-sections of a wall step.
    starts = np.flatnonzero(np.concatenate([[True], moving]))
    for first, last in zip(starts.tolist(), np.concatenate([starts[1:] - 1, [k - 1]]).tolist()):
        d_in = direction[first - 1] if first > 0 else None
        d_out = direction[last] if last < k - 1 else None
        if first == last:
            if d_in is not None and d_out is not None and not shared[first]:
                faces += _wedge(add, xy[first], y[first], half[first], d_in, d_out)
            continue
        if d_in is None and d_out is None:
            continue
        both = (d_in if d_in is not None else 0) + (d_out if d_out is not None else 0)
        size = np.linalg.norm(both)
        d_step = both / size if size > 0 else (d_in if d_in is not None else d_out)
        side = np.array([-d_step[1], d_step[0]])
        for j in range(first, last):  # upright quads, facing downstream
            q = add([(*(xy[j] + side * half[j]), y[j]), (*(xy[j] - side * half[j]), y[j]),
                     (*(xy[j] + side * half[j + 1]), y[j + 1]), (*(xy[j] - side * half[j + 1]), y[j + 1])],
                    (d_step[0], d_step[1], 0.0))
            faces += [(q[0], q[1], q[2]), (q[1], q[3], q[2])]
        if d_in is not None:
            faces += _wedge(add, xy[first], y[first], half[first], d_in, d_step)
        if d_out is not None:
            faces += _wedge(add, xy[last], y[last], half[last], d_step, d_out)
    return (np.array(verts, dtype=np.float64).reshape(-1, 3), np.array(normals, dtype=np.float64).reshape(-1, 3),
            np.array(faces, dtype=np.int64).reshape(-1, 3))


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of the cross product of (n, 2) vectors."""
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _wedge(add, centre: np.ndarray, height: float, half: float, a: np.ndarray, b: np.ndarray) -> list[tuple]:
    """The triangle closing the outside of a bend from direction ``a`` to ``b`` at ``centre``: [] or one face."""
    turn = a[0] * b[1] - a[1] * b[0]
    if turn == 0:
        return []
    side = -half if turn > 0 else half  # the outside of the bend: right of a left turn
    na, nb = np.array([-a[1], a[0]]), np.array([-b[1], b[0]])
    v = add([(*centre, height), (*(centre + side * na), height), (*(centre + side * nb), height)], (0.0, 0.0, 1.0))
    return [tuple(v)]


class _Terrain:
    """The height of the terrain under canvas points, as the mesh builds it."""

    def __init__(self, island, style: str, heights: HeightOptions) -> None:
        self.island = island
        self.style = style
        self.metres = elevation_to_metres(island.elevation, heights)
        self.tree = cKDTree(island.sites)
        self.step = island.canvas_size / np.sqrt(island.n_cells) / 3.0
        if style == "smooth":
            # Each corner at the mean height of the cells around it, as exporters.mesh does.
            cell_of_slot = np.repeat(np.arange(island.n_cells), np.diff(island.polygon_offsets))
            total = np.bincount(island.polygon_corners, weights=self.metres[cell_of_slot], minlength=len(island.corners))
            count = np.bincount(island.polygon_corners, minlength=len(island.corners))
            self.corner_metres = total / np.maximum(count, 1)

    def drape(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The path cut into short pieces, with the terrain height under each: ((m, 2), (m,))."""
        pieces = [points[:1]]
        for a, b in zip(points[:-1], points[1:]):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / self.step)))
            pieces.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
        xy = np.concatenate(pieces)
        _, cell = self.tree.query(xy)
        if self.style == "terraced":
            return self._steps(xy, cell)
        return xy, self._fan_height(xy, cell)

    def _steps(self, xy: np.ndarray, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Terrace tops, with a doubled cross-section on the wall wherever the cell changes."""
        out_xy, out_y = [xy[0]], [self.metres[cell[0]]]
        for k in range(1, len(xy)):
            self._cross(xy[k - 1], int(cell[k - 1]), xy[k], int(cell[k]), out_xy, out_y, depth=0)
            out_xy.append(xy[k])
            out_y.append(self.metres[cell[k]])
        return np.array(out_xy), np.array(out_y)

    def _cross(self, p, a: int, q, b: int, out_xy: list, out_y: list, depth: int) -> None:
        """The wall crossings between p (in cell a) and q (in cell b), in order along the segment.

        The crossing of cells a and b is where the segment meets their sites' bisector; if that
        point lies in a third cell c (the segment cuts a corner where three cells meet), the two
        halves are crossed on their own, a to c and c to b.
        """
        if a == b:
            return
        sites = self.island.sites
        sa, sb = sites[a], sites[b]
        fa = np.dot(p - sa, p - sa) - np.dot(p - sb, p - sb)
        fb = np.dot(q - sa, q - sa) - np.dot(q - sb, q - sb)
        t = fa / (fa - fb) if fa != fb else 0.5
        x = p + (q - p) * min(max(t, 0.0), 1.0)
        c = int(self.tree.query(x)[1])
        if c not in (a, b) and depth < 8:
            self._cross(p, a, x, c, out_xy, out_y, depth + 1)
            self._cross(x, c, q, b, out_xy, out_y, depth + 1)
            return
        out_xy += [x, x]
        out_y += [self.metres[a], self.metres[b]]

    def _fan_height(self, xy: np.ndarray, cell: np.ndarray) -> np.ndarray:
        """Height on the smooth surface: the fan triangle (site, corner k, corner k+1) under each point."""
        isl = self.island
        out = np.empty(len(xy))
        for i, (p, c) in enumerate(zip(xy, cell.tolist())):
            ids = isl.polygon_corners[isl.polygon_offsets[c]:isl.polygon_offsets[c + 1]]
            s = isl.sites[c]
            pts = isl.corners[ids]
            out[i] = self.metres[c]
            for k in range(len(ids)):
                a, b = pts[k] - s, pts[(k + 1) % len(ids)] - s
                det = a[0] * b[1] - a[1] * b[0]
                if det == 0:
                    continue
                d = p - s
                u = (d[0] * b[1] - d[1] * b[0]) / det
                v = (a[0] * d[1] - a[1] * d[0]) / det
                if u >= -1e-9 and v >= -1e-9 and u + v <= 1 + 1e-9:
                    ha, hb = self.corner_metres[ids[k]], self.corner_metres[ids[(k + 1) % len(ids)]]
                    out[i] = self.metres[c] + u * (ha - self.metres[c]) + v * (hb - self.metres[c])
                    break
        return out
