"""A simplified collision mesh for game engines: a regular grid surface over the heightmap, a skirt and a base.

The surface samples :func:`exporters.heightmap.heightmap_metres` (heights interpolated linearly
between the cell sites, river beds carved) on an ``n x n`` grid whose corners are the canvas
corners; ``n`` is the largest that keeps the triangle count within ``collision_triangles`` (0:
about 1/8 of the render mesh's triangles). Around the border a skirt runs down to the render
mesh's base plane, closed by a fan around the base's centre, so the result is a closed, consistently
wound solid (counter-clockwise outward faces) that physics engines accept as a static trimesh.

Triangles: ``2 (n - 1)^2`` on top, ``8 (n - 1)`` in the skirt and ``4 (n - 1)`` in the base; the
smallest mesh (n = 2) has 14. Frame: the render mesh's (metres, +Y up, X = (x - S/2) * mpu,
Z = (y - S/2) * mpu). The glTF format writes it as node ``IslandCollision-colonly`` (Godot's importer makes
a StaticBody with a ConcavePolygonShape of it and no visual mesh), USD as ``/Island/Geom/Collision``
with ``UsdPhysics.CollisionAPI`` and ``MeshCollisionAPI`` (approximation none), purpose guide.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.options import OptionSpec, option

from ..heightmap import heightmap_axis, heightmap_metres
from ..heights import HeightOptions, UnitsOptions
from .terrain import BASE_MARGIN, MeshOptions, build_mesh

__all__ = ["CollisionOptions", "CollisionMesh", "build_collision", "grid_side", "triangle_count", "MAX_SIDE"]

#: The finest collision grid (about 2 million triangles on top).
MAX_SIDE = 1025


@dataclass(frozen=True)
class CollisionOptions(OptionSpec):
    """The collision mesh of the 3D formats."""

    collision: bool = option(False, "glTF/USD: add a simplified collision mesh (glTF node IslandCollision-colonly, "
                                    "USD /Island/Geom/Collision with UsdPhysics)")
    collision_triangles: int = option(0, "most triangles of the collision mesh; 0: 1/8 of the render mesh's",
                                      low=0, high=10_000_000, metavar="N")


@dataclass(frozen=True, eq=False)
class CollisionMesh:
    """vertices (v, 3) float64 in the render mesh's frame; faces (f, 3) int64, counter-clockwise outward."""

    vertices: np.ndarray
    faces: np.ndarray
    side: int


def triangle_count(n: int) -> int:
    """Triangles of the collision mesh on an ``n x n`` grid."""
    return 2 * (n - 1) ** 2 + 12 * (n - 1)


def grid_side(budget: int) -> int:
    """The largest grid side whose mesh has at most ``budget`` triangles (at least 2, at most MAX_SIDE)."""
    n = 2
    while n < MAX_SIDE and triangle_count(n + 1) <= budget:
        n += 1
    return n


def build_collision(island, options, render_triangles: int | None = None) -> CollisionMesh:
    """The collision mesh for ``options`` (memoised within one export).

    ``render_triangles`` is the render mesh's triangle count, which the default budget (1/8 of
    it) reads; when not given it is counted on :func:`exporters.mesh.build_mesh` (a caller that
    built the shared-vertex mesh, with the same triangles, passes its count and saves building
    the other).
    """
    from islandkit.formats import shared

    budget = options.collision_triangles
    if not budget:
        if render_triangles is None:
            render_triangles = len(build_mesh(island, options).faces)
        budget = max(1, render_triangles // 8)
    return shared(island, "collision mesh", _build, options, (CollisionOptions, MeshOptions, HeightOptions, UnitsOptions),
                  budget)


def _build(island, options, budget: int) -> CollisionMesh:
    n = grid_side(budget)
    s = float(island.canvas_size)
    mpu = options.meters_per_unit
    metres = heightmap_metres(island, n, options)
    base = -(options.depth_scale + BASE_MARGIN) * options.height_scale
    axis = (heightmap_axis(s, n) - s / 2) * mpu
    xs, zs = np.meshgrid(axis, axis)  # [i, j]: row i (canvas y), column j (canvas x)
    top = np.column_stack([xs.ravel(), metres.ravel(), zs.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    # X cross Z points down, so (a, c, b) runs counter-clockwise seen from +Y.
    faces = [np.column_stack([a, c, b]), np.column_stack([b, c, d])]
    # The border loop, counter-clockwise seen from +Y (Z = canvas y points towards the viewer's bottom).
    ring = np.concatenate([idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]])
    m = len(ring)
    bottom = top[ring].copy()
    bottom[:, 1] = base
    centre = np.array([[0.0, base, 0.0]])
    bottom_at = n * n
    centre_at = bottom_at + m
    r0, r1 = ring, np.roll(ring, -1)
    b0 = bottom_at + np.arange(m)
    b1 = bottom_at + np.roll(np.arange(m), -1)
    faces += [np.column_stack([r0, r1, b1]), np.column_stack([r0, b1, b0]),
              np.column_stack([np.full(m, centre_at), b0, b1])]
    vertices = np.vstack([top, bottom, centre])
    out = np.vstack(faces).astype(np.int64)
    return CollisionMesh(vertices, out, n)
