"""The terraced solid with shared vertices: one vertex per cell, Voronoi corner and height, for compact glTF.

:func:`exporters.mesh.build_mesh` gives every cell's top and every wall vertices of their own
(about 20 a cell), so that each vertex carries the exact flat normal of the one face it belongs
to. A file that leaves the normals out can share them instead: glTF 2.0 says (Meshes, Overview,
section 3.7.2.1) "When normals are not specified, client implementations **MUST** calculate flat
normals". :func:`build_shared_mesh` is that mesh: the same triangles, facing the same way, with
the same per-cell colour and cell id, but one vertex per (cell, corner, height):

- a wall's top edge is its (higher) cell's top corners: those vertices keep the top's UV, the
  corner itself (``x / S``), so the wall's upper edge samples the texture on the cell border
  instead of ``WALL_UV_INSET`` inside it (what tops show is unchanged);
- a wall's middle vertex (where a third cell's height meets the corner) is the bottom of the
  neighbouring wall of the same cell, and walls of one cell meeting at a corner share their
  vertices there; those keep the wall UV (inset towards the cell's site, the same for all of them).

Vertices of different cells are never shared, so colours and cell ids stay exact per vertex,
and every face uses only vertices of its own cell (the bottom cap only its own). Vertices and
faces come grouped by cell, in cell order, the bottom cap last, which lets a writer cut the mesh
into pieces of whole cells (16-bit index primitives) without duplicating a vertex.

Built straight from the corner levels of :mod:`exporters.mesh.walls` (every (corner, height) pair at
which a top or wall vertex stands, as one integer): the key ``cell * levels + level`` of every
vertex the unshared mesh would have, sorted once; the distinct keys are the shared vertices.
About 12 vertices a cell instead of 20, with the triangles unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.formats import memoized
from islandkit.progress import report

from ..heights import HeightOptions, UnitsOptions, elevation_to_metres
from ..texture import PaletteOptions
from .assembly import _color_table
from .colors import _linear_colors
from .islandmesh import BASE, TOP, WALL
from .terrain import BASE_MARGIN, MeshOptions, _bottom_cap, _cell_colors, _terraced_tops
from .walls import WALL_UV_INSET, _corner_levels, _sorted_unique, _wall_chains, _wall_triangles

__all__ = ["SharedMesh", "build_shared_mesh"]


@dataclass(frozen=True, eq=False)
class SharedMesh:
    """The terraced solid with shared vertices (see the module docstring); no normals.

    Attributes
    ----------
    vertices : (v, 3) float64, metres, the frame of :mod:`exporters.mesh`; the cells' vertices in
        cell order, then the bottom cap's
    faces : (f, 3) int64, counter-clockwise seen from outside; grouped like the vertices (each
        cell's tops, then its walls; the bottom cap last)
    uv : (v, 2) float64, texture coordinates (``u = x / size``; walls below a top inset)
    cell_of_vertex : (v,) int64, ``-1`` on the bottom cap
    cell_of_face : (f,) int64, ``-1`` on the bottom cap; equal to the cell of each of its vertices
    face_kind : (f,) int8, ``TOP``, ``WALL`` or ``BASE``
    color_table : (n + 1, 4) float32, sRGBA per cell and (last row) the bottom cap's
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    cell_of_vertex: np.ndarray
    cell_of_face: np.ndarray
    face_kind: np.ndarray
    color_table: np.ndarray

    #: No normals: the reader computes flat ones (glTF's rule for a primitive without NORMAL).
    vertex_normals = None

    def __post_init__(self) -> None:
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    @property
    def vertex_colors(self) -> np.ndarray:
        """(v, 4) float32 sRGBA, the colour of every vertex's cell (``-1``: the last row)."""
        return np.take(self.color_table, self.cell_of_vertex, axis=0)

    @property
    def vertex_colors_linear(self) -> np.ndarray:
        """(v, 4) float32: :attr:`vertex_colors` with RGB made linear (glTF's COLOR_0)."""
        return np.take(_linear_colors(self.color_table), self.cell_of_vertex, axis=0)


def build_shared_mesh(island, options) -> SharedMesh:
    """The ``terraced`` solid of :func:`exporters.mesh.build_mesh` with shared vertices.

    Parameters
    ----------
    island : islandkit.Island
    options : ExportOptions (reads :class:`~exporters.mesh.MeshOptions`, whose ``mesh_style`` must
        be ``terraced``, the heights, units and palette groups, like ``build_mesh``)

    Built once per export and options, like ``build_mesh``.
    """
    specs = tuple(options.spec(cls) for cls in (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions))
    if specs[0].mesh_style != "terraced":
        raise ValueError(f"shared vertices are for the terraced mesh, not {specs[0].mesh_style!r}")
    tiles = int(getattr(options, "tiles", 1))  # the bottom cap's pieces, as build_mesh's
    return memoized(island, ("shared mesh", *specs, tiles), lambda: _build(island, *specs[1:], tiles=tiles))


def _build(island, heights: HeightOptions, units: UnitsOptions, colours: PaletteOptions,
           tiles: int = 1) -> SharedMesh:
    height = elevation_to_metres(island.elevation, heights)
    base = -(heights.depth_scale + BASE_MARGIN) * heights.height_scale
    report("mesh", 0, 4)
    corner_levels = _corner_levels(island, height, base)
    keys, levels, n_ranks, cell_rank, _ = corner_levels
    n_levels = len(levels)
    tops = _terraced_tops(island, height)  # its vertices are the polygon slots, cell by cell
    slot_cell = tops.cell_of_vertex
    top_key = np.searchsorted(keys, island.polygon_corners * n_ranks + cell_rank[slot_cell])
    top_key += slot_cell * n_levels
    tops.xy = tops.y = None
    ec, owner, chains = _wall_chains(island, height, base, corner_levels)
    walls = _wall_triangles(island, ec, owner, chains)
    del ec
    report("mesh", 1, 4)
    vwall = walls.vertex_wall
    wall_key = owner[vwall]
    wall_key *= n_levels
    wall_key += walls.level
    walls.vertex_wall = walls.level = walls.corner = None
    # The distinct (cell, level) keys are the shared vertices, cell by cell.
    shared = _sorted_unique(np.concatenate([top_key, wall_key]))
    del wall_key
    top_id = np.searchsorted(shared, top_key)
    del top_key
    # A wall side's levels run consecutively up to its cell's top there, and so do that cell's
    # shared vertices at that corner: the side's first vertex is found, the rest follow it.
    (s0, e0), (s1, e1) = chains
    owner_key = owner * n_levels
    first0 = np.searchsorted(shared, owner_key + s0)
    first1 = np.searchsorted(shared, owner_key + s1)
    first1 -= e0 - s0  # the side-1 vertices come after the wall's side-0 ones
    per_wall = (e0 - s0) + (e1 - s1)
    del owner_key, s1, e1
    j = np.arange(len(vwall))
    j -= np.repeat(np.cumsum(per_wall) - per_wall, per_wall)  # place in the wall
    side0 = j < np.repeat(e0 - s0, per_wall)
    wall_id = np.where(side0, first0[vwall], first1[vwall])
    wall_id += j
    del j, side0, vwall, first0, first1, per_wall, s0, e0, chains

    cell = shared // n_levels
    level = shared - cell * n_levels
    del shared
    level_key = keys[level]
    corner = level_key // n_ranks
    # At its own height a cell's vertex is its top's corner (and the top of its walls there).
    is_top = level_key - corner * n_ranks == cell_rank[cell]
    del level_key
    xy = island.corners[corner]
    del corner
    uv_xy = island.sites[cell]  # below the top: the walls' UV, inset as exporters.mesh insets it
    uv_xy -= xy
    uv_xy *= WALL_UV_INSET
    uv_xy += xy
    uv_xy[is_top] = xy[is_top]
    del is_top
    cap = _bottom_cap(island, base, tiles)
    report("mesh", 2, 4)

    n_shared, n_cap = len(cell), len(cap.y)
    s, mpu = island.canvas_size, units.meters_per_unit
    vertices = np.empty((n_shared + n_cap, 3))
    uv = np.empty((n_shared + n_cap, 2))
    for rows, pxy, y, pu in ((slice(0, n_shared), xy, levels[level], uv_xy),
                             (slice(n_shared, None), cap.xy, cap.y, cap.uv_xy)):
        for out_col, in_col in ((0, 0), (2, 1)):
            np.subtract(pxy[:, in_col], s / 2, out=vertices[rows, out_col])
            vertices[rows, out_col] *= mpu
        vertices[rows, 1] = y
        np.divide(pu, s, out=uv[rows])
    del xy, uv_xy, level
    cell_of_vertex = np.concatenate([cell, np.full(n_cap, -1, dtype=np.int64)])
    del cell

    n_top, n_wall, n_base = len(tops.faces), len(walls.faces), len(cap.faces)
    faces = np.concatenate([top_id[tops.faces], wall_id[walls.faces], cap.faces + n_shared])
    del top_id, wall_id
    cell_of_face = np.concatenate([tops.cell_of_face, owner[walls.face_wall], np.full(n_base, -1, dtype=np.int64)])
    face_kind = np.repeat(np.array([TOP, WALL, BASE], dtype=np.int8), [n_top, n_wall, n_base])
    tops = walls = None
    # Faces grouped by cell (the bottom cap last), keeping their order within a cell: one sort of
    # unique integer keys ``group * f + face``, decoded (a stable argsort of millions is far slower).
    n_faces = len(faces)
    order = np.where(cell_of_face < 0, island.n_cells, cell_of_face)
    order *= n_faces
    order += np.arange(n_faces)
    order.sort()
    order %= max(n_faces, 1)
    faces, cell_of_face, face_kind = faces[order], cell_of_face[order], face_kind[order]
    del order
    report("mesh", 3, 4)
    mesh = SharedMesh(vertices=vertices, faces=faces, uv=uv, cell_of_vertex=cell_of_vertex,
                      cell_of_face=cell_of_face, face_kind=face_kind,
                      color_table=_color_table(_cell_colors(island, colours.show_freshwater)))
    report("mesh", 4, 4)
    return mesh
