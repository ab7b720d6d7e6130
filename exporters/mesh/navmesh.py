"""The navigation mesh: the smooth terrain surface without water and steep ground, decimated to a triangle budget.

Engines bake navigation meshes badly from dense terrain (they time out or run out of memory on
millions of triangles), so ``navmesh`` hands them one ready to use. Built from the ``smooth``
surface (whatever ``mesh_style`` the render mesh has: terraces are no walkable ground), in the
mesh's frame (metres, +Y up):

1. faces over water go: faces of sea and lake cells, and faces a river ribbon touches (the ribbon
   as discs of its half width every half width along the river's centre line,
   :mod:`exporters.mesh.water`);
2. faces steeper than ``walkable_slope`` (the angle between the face normal and +Y) go;
3. the rest is welded and decimated by quadric error (fast-simplification) to at most
   ``navmesh_triangles``, the cut edges locked where the budget allows;
4. decimation changes slopes and may stretch a face over water, so the same two tests run again on
   the decimated faces and drop those that fail: every face the navmesh keeps passes both.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit.formats import memoized
from islandkit.options import OptionSpec, option

from ..heights import HeightOptions, UnitsOptions, elevation_to_metres
from .lod import decimate, weld_positions
from .terrain import BASE_MARGIN, _smooth_top_and_skirt

__all__ = ["NavmeshOptions", "Navmesh", "build_navmesh", "NAVMESH_NODE", "MAX_NAVMESH_TRIANGLES",
           "water_cells", "river_faces", "face_slopes"]

#: Godot's glTF importer turns a node whose name ends in "-navmesh" into a NavigationMeshInstance
#: named after the rest, NAVMESH_BODY ("Island-navmesh" gave "Island2", "Island" being the terrain's node).
NAVMESH_NODE = "IslandNavmesh-navmesh"
NAVMESH_BODY = "IslandNavmesh"
MAX_NAVMESH_TRIANGLES = 50_000


@dataclass(frozen=True)
class NavmeshOptions(OptionSpec):
    """The navigation mesh (glTF node IslandNavmesh-navmesh and NAME.walkable.png)."""

    navmesh: bool = option(False, "glTF: add a navigation mesh, node IslandNavmesh-navmesh (Godot makes "
                           "NavigationMeshInstance IslandNavmesh of it), without water and steep ground, and NAME.walkable.png")
    walkable_slope: float = option(35.0, "navmesh: steepest walkable ground", low=0.0, high=89.0, metavar="DEG",
                                   unit="deg")
    navmesh_triangles: int = option(MAX_NAVMESH_TRIANGLES, "navmesh: most triangles", low=100,
                                    high=MAX_NAVMESH_TRIANGLES, metavar="N")


@dataclass(frozen=True, eq=False)
class Navmesh:
    """vertices (v, 3) float64 metres in the mesh frame; faces (f, 3) int64, facing +Y."""

    vertices: np.ndarray
    faces: np.ndarray


def build_navmesh(island, options) -> Navmesh:
    """The navigation mesh of ``options`` (:class:`NavmeshOptions`, heights, units), once per export."""
    from ..water import WaterOptions

    specs = tuple(options.spec(c) for c in (NavmeshOptions, HeightOptions, UnitsOptions, WaterOptions))
    return memoized(island, ("navmesh", *specs), lambda: _build(island, options, *specs[:3]))


def face_slopes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f,) float64 degrees: the angle of every face's normal from +Y (90 for a face on edge or down)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    cos = np.divide(n[:, 1], length, out=np.zeros(len(n)), where=length > 0)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def water_cells(island) -> np.ndarray:
    """(n,) bool: sea and lake cells."""
    return ~np.asarray(island.is_land) | (np.asarray(island.cell_data["lake"]) >= 0)


def river_faces(vertices: np.ndarray, faces: np.ndarray, curves) -> np.ndarray:
    """(f,) bool: faces within a river ribbon's half width of a point of its centre line, the
    centre line sampled every half width (``curves``: :class:`~exporters.mesh.water.RiverCurve`,
    metres). Seen from above (X, Z)."""
    hit = np.zeros(len(faces), dtype=bool)
    if not curves or not len(faces):
        return hit
    # Every segment of every centre line (a -> b, widths wa, wb), sampled every half of its
    # narrower width, each sample with the wider half width: whole-array, no loop per segment.
    a = np.concatenate([np.asarray(c.points)[:-1, [0, 2]] for c in curves])
    b = np.concatenate([np.asarray(c.points)[1:, [0, 2]] for c in curves])
    wa = np.concatenate([np.asarray(c.widths, dtype=np.float64)[:-1] for c in curves])
    wb = np.concatenate([np.asarray(c.widths, dtype=np.float64)[1:] for c in curves])
    half = np.maximum(np.minimum(wa, wb) / 2.0, 1e-6)
    per = np.ceil(np.linalg.norm(b - a, axis=1) / half).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(a)), per)
    t = (np.arange(len(seg)) - np.repeat(np.cumsum(per) - per, per)) / np.repeat(per - 1, per).clip(1)
    samples = a[seg] + t[:, None] * (b[seg] - a[seg])
    radius = np.maximum(wa, wb)[seg] / 2.0
    tri = vertices[faces][:, :, [0, 2]]
    centroid = tri.mean(axis=1)
    reach = np.linalg.norm(tri - centroid[:, None], axis=2).max(axis=1)
    near = cKDTree(centroid).query_ball_point(samples, radius + reach.max())
    counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
    if not counts.sum():
        return hit
    s_idx = np.repeat(np.arange(len(samples)), counts)
    f_idx = np.fromiter((f for fs in near for f in fs), dtype=np.int64, count=int(counts.sum()))
    # a candidate farther than its face's own reach plus the ribbon's half width cannot touch it
    close = np.linalg.norm(samples[s_idx] - centroid[f_idx], axis=1) <= radius[s_idx] + reach[f_idx]
    s_idx, f_idx = s_idx[close], f_idx[close]
    d = _point_triangle_distance(samples[s_idx], tri[f_idx])
    hit[f_idx[d <= radius[s_idx]]] = True
    return hit


def _point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(k,) distances in the plane from points (k, 2) to triangles (k, 3, 2): 0 inside."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    s1, s2, s3 = cross(b - a, p - a), cross(c - b, p - b), cross(a - c, p - c)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))

    def segment(u, v):
        d = v - u
        t = np.clip(np.einsum("ij,ij->i", p - u, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
        return np.linalg.norm(p - (u + t[:, None] * d), axis=1)

    dist = np.minimum(np.minimum(segment(a, b), segment(b, c)), segment(c, a))
    return np.where(inside, 0.0, dist)


def _bad_faces(island, vertices, faces, slope_limit, curves, mpu) -> np.ndarray:
    """(f,) bool: faces steeper than the limit, touching a river, or with a probe point in a sea
    or lake cell (the nearest site's cell: the Voronoi cell exactly)."""
    bad = face_slopes(vertices, faces) > slope_limit
    s = float(island.canvas_size)
    xy = np.column_stack([vertices[:, 0], vertices[:, 2]]) / mpu + s / 2
    wet = water_cells(island)
    sites = cKDTree(island.sites)
    # Probes: the centroid and the corners and edge midpoints moved 1 % towards it (a corner or
    # edge on a coast lies on the land cell's border, where the nearest site is a tie).
    tri = xy[faces]
    centroid = tri.mean(axis=1, keepdims=True)
    probes = np.concatenate([tri, (tri + np.roll(tri, -1, axis=1)) / 2], axis=1)
    probes = np.concatenate([centroid + 0.99 * (probes - centroid), centroid], axis=1)
    bad |= wet[sites.query(probes.reshape(-1, 2))[1]].reshape(len(faces), -1).any(axis=1)
    bad |= river_faces(vertices, faces, curves)
    return bad


def _build(island, options, nav: NavmeshOptions, heights: HeightOptions, units: UnitsOptions) -> Navmesh:
    from .water import build_water

    height = elevation_to_metres(island.elevation, heights)
    base = -(heights.depth_scale + BASE_MARGIN) * heights.height_scale
    top, _ = _smooth_top_and_skirt(island, height, base)
    s, mpu = float(island.canvas_size), float(units.meters_per_unit)
    vertices = np.column_stack([(top.xy[:, 0] - s / 2) * mpu, top.y, (top.xy[:, 1] - s / 2) * mpu])
    faces = np.asarray(top.faces)
    curves = build_water(island, options).curves
    # 1-2: the full-resolution surface without water and steep faces (a face of the smooth
    # surface lies in its own cell, so its cell says whether it is over sea or lake).
    wet = water_cells(island)[np.asarray(top.cell_of_face)]
    keep = ~wet & (face_slopes(vertices, faces) <= nav.walkable_slope)
    keep[keep] = ~river_faces(vertices, faces[keep], curves)
    points, welded, _ = weld_positions(vertices, faces[keep])
    # 3: to the budget, the cut edges locked; where locking leaves too many, unlocked.
    budget = int(nav.navmesh_triangles)
    points, welded = decimate(points, welded, budget, lock_border=True)
    if len(welded) > budget:
        points, welded = decimate(points, welded, budget, lock_border=False)
    # 4: what decimation made steep or stretched over water goes.
    welded = welded[~_bad_faces(island, points, welded, nav.walkable_slope, curves, mpu)][:budget]
    used = np.unique(welded)
    renumber = np.full(len(points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return Navmesh(points[used], renumber[welded])


def walkable_png(island, navmesh: Navmesh, size: int, mpu: float) -> bytes:
    """NAME.walkable.png: 8-bit greyscale, ``size`` square over the canvas as the biome texture,
    255 where a pixel's centre lies on the navigation mesh (seen from above), 0 elsewhere."""
    import io

    from PIL import Image

    s = float(island.canvas_size)
    # pixel (c, r) has its centre at canvas ((c + 0.5) s / size, (r + 0.5) s / size)
    px = np.column_stack([navmesh.vertices[:, 0], navmesh.vertices[:, 2]]) / mpu + s / 2
    px = px * (size / s) - 0.5
    image = np.zeros((size, size), dtype=np.uint8)
    for a, b, c in px[navmesh.faces]:
        lo = np.maximum(np.ceil(np.minimum(np.minimum(a, b), c)), 0).astype(int)
        hi = np.minimum(np.floor(np.maximum(np.maximum(a, b), c)), size - 1).astype(int)
        if (hi < lo).any():
            continue
        gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        sides = [(v[0] - u[0]) * (gy - u[1]) - (v[1] - u[1]) * (gx - u[0]) for u, v in ((a, b), (b, c), (c, a))]
        # inside: on the same side of all three edges (either winding, so no orientation is assumed)
        inside = ((sides[0] >= 0) & (sides[1] >= 0) & (sides[2] >= 0)) | \
            ((sides[0] <= 0) & (sides[1] <= 0) & (sides[2] <= 0))
        image[gy[inside], gx[inside]] = 255
    out = io.BytesIO()
    Image.fromarray(image, mode="L").save(out, format="PNG", optimize=False)
    return out.getvalue()
