"""Levels of detail of the terrain tiles: each tile's surface decimated by quadric error with its border vertices locked.

``lods`` N > 0 gives every tile (:mod:`exporters.tiles`) the levels LOD0 .. LODN: LOD0 is the tile
as written without the option, LOD k keeps about ``lod_ratio ** k`` of LOD0's surface triangles.

Why there are no cracks: a tile's surface (its top faces, and in the ``terraced`` style its
walls; the border skirt and the bottom cap are kept as they are) is welded by exact position and
decimated with fast-simplification's ``preserve_border``, which never collapses an edge touching
an open-border vertex. The open border of a tile's surface is its seam with the neighbouring
tiles and its top edge on the skirt, so every vertex there keeps its float64 position, the same
bits in every level and in the neighbour's levels: the seam polyline is the same on both sides at
every level, and the skirt and cap of LOD0 close every level.

Per vertex, a level has its position, a normal (smooth: the area-weighted normal of the level's
faces, LOD0's own on the locked border so neighbours shade alike; terraced: the faces are split
and flat), the texture UV of its position (``x / size``, ``y / size``, what LOD0's tops have) and
the cell under it (the nearest site: the Voronoi cell exactly) with that cell's colour.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from islandkit.options import ExportOptionError, OptionSpec, option

from .islandmesh import BASE, WALL, _Gathered, _stored

__all__ = ["LodOptions", "LodMesh", "MAX_LODS", "lod_name", "tile_lods", "weld_positions", "decimate",
           "skirt_faces"]

MAX_LODS = 6


@dataclass(frozen=True)
class LodOptions(OptionSpec):
    """Levels of detail of the tiled terrain."""

    lods: int = option(0, "glTF/USD: also write LOD1..LODN of every terrain tile (Tile_x{i}_y{j}_LOD{k}), "
                       "decimated with the tile borders locked so tiles and levels meet without cracks; "
                       "0: LOD0 only, as without the option", low=0, high=MAX_LODS, metavar="N")
    lod_ratio: float = option(0.5, "triangles of each LOD level's surface as a fraction of the level before",
                              low=0.05, high=0.95, metavar="R")


def lod_name(tile: str, level: int) -> str:
    """``Tile_x{i}_y{j}_LOD{k}``: the ``_LOD{k}`` suffix Unity's and Unreal's importers group by."""
    return f"{tile}_LOD{level}"


def check_lods(options) -> None:
    """Refuse ``lods`` with ``gltf_quantize`` (one line): each quantized tile has its own box,
    so the shared border vertices would not decode to the same bits."""
    if getattr(options, "lods", 0) and getattr(options, "gltf_quantize", False):
        raise ExportOptionError("lods needs unquantized positions so the tiles' border vertices match bit "
                                "for bit: leave out gltf_quantize, or set lods = 0")


@dataclass(frozen=True, eq=False)
class LodMesh:
    """One level of one tile: what glTF and USD write for a mesh (the attribute names of
    :class:`~exporters.mesh.islandmesh.IslandMesh`), and what the level aimed at.

    Attributes
    ----------
    vertices : (v, 3) float64, metres, the mesh frame
    faces : (f, 3) int64, counter-clockwise from outside
    vertex_normals : (v, 3) float64, unit
    vertex_colors : (v, 4) float32 sRGB
    uv : (v, 2) float64
    cell_of_vertex : (v,) int64, -1 on the bottom cap
    cell_of_face : (f,) int64, the cell under each face's centroid (-1 on the bottom cap)
    face_kind : (f,) int8
    level : int
    target_triangles : int, the surface's target plus the kept skirt and cap faces
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray
    vertex_colors: np.ndarray
    uv: np.ndarray
    cell_of_vertex: np.ndarray
    cell_of_face: np.ndarray
    face_kind: np.ndarray
    level: int
    target_triangles: int
    color_table: None = None


def weld_positions(vertices: np.ndarray, faces: np.ndarray):
    """``(points, faces, first)``: the vertices merged where their positions are equal bit for bit
    (shared corners are copies of the same numbers), ``first[p]`` one original vertex of point p."""
    points, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    return points, inverse.reshape(-1)[faces], first


def decimate(points: np.ndarray, faces: np.ndarray, target: int, *, lock_border: bool = True):
    """Quadric-error decimation (fast-simplification) of a welded mesh to about ``target`` faces;
    with ``lock_border`` no vertex on the open border moves. Returns (points, faces) with the
    unused points dropped, ``faces`` int64."""
    import fast_simplification

    if target >= len(faces) or len(faces) < 4:
        return points, faces
    out_points, out_faces = fast_simplification.simplify(np.ascontiguousarray(points, dtype=np.float64),
                                                         np.ascontiguousarray(faces, dtype=np.int64),
                                                         target_count=max(int(target), 1), preserve_border=lock_border)
    out_faces = np.asarray(out_faces, dtype=np.int64).reshape(-1, 3)
    used = np.unique(out_faces)
    renumber = np.full(len(out_points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return np.asarray(out_points, dtype=np.float64)[used], renumber[out_faces]


def skirt_faces(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray, half_width: float) -> np.ndarray:
    """(f,) bool: the border skirt, wall faces whose three corners lie on one side of the canvas
    (``|X|`` or ``|Z|`` equal to ``half_width``, the canvas half side in metres)."""
    tri = vertices[faces]
    on_side = np.zeros(len(faces), dtype=bool)
    for axis in (0, 2):
        for side in (-half_width, half_width):
            on_side |= (tri[:, :, axis] == side).all(axis=1)
    return on_side & (face_kind == WALL)


def tile_lods(island, terrain, tiles, options) -> dict:
    """``{(i, j): [LOD1, ..., LODN]}`` (:class:`LodMesh`) for the tiles ``[(i, j, TileMesh)]`` of
    ``terrain`` (:func:`exporters.tiles.tile_meshes`), built once per export: the glTF and USD
    formats share them (product ``"lod tiles"``, keyed by what the terrain and its tiles are made of;
    with ``normal_texture`` the terrain's normals point up, which LOD0's locked border keeps)."""
    n = int(options.lods)
    if n == 0:
        return {}
    from islandkit.formats import memoized

    from ..heights import HeightOptions, UnitsOptions
    from ..texture import PaletteOptions
    from ..tiles import TileOptions
    from .terrain import MeshOptions

    key = ("lod tiles", *(options.spec(c) for c in (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions,
                                                      TileOptions, LodOptions)),
           bool(getattr(options, "normal_texture", False)))
    return memoized(island, key, lambda: _tile_lods(island, terrain, tiles, n, float(options.lod_ratio),
                                                    float(options.meters_per_unit), options.mesh_style == "terraced"))


def _colour_table(terrain) -> np.ndarray:
    """(n + 1, 4) float32 sRGBA by cell, the last row the bottom cap's (the mesh's own table)."""
    stored = _stored(terrain, "vertex_colors")
    if isinstance(stored, _Gathered):
        return stored.table
    cells = np.asarray(terrain.cell_of_vertex)
    table = np.ones((int(cells.max(initial=-1)) + 2, 4), dtype=np.float32)
    table[cells] = np.asarray(terrain.vertex_colors)
    return table


def _tile_lods(island, terrain, tiles, n: int, ratio: float, mpu: float, flat: bool) -> dict:
    s = float(island.canvas_size)
    table = _colour_table(terrain)
    sites = cKDTree(island.sites)
    kinds = np.asarray(terrain.face_kind)
    out = {}
    for i, j, tile in tiles:
        kind = kinds[tile.faces_of_terrain]
        keep = (kind == BASE) | skirt_faces(tile.vertices, tile.faces, kind, s / 2 * mpu)
        fixed = np.flatnonzero(keep)
        points, faces, _ = weld_positions(tile.vertices, tile.faces[~keep])
        n_surface = len(faces)
        levels = []
        for level in range(1, n + 1):
            target = int(round(n_surface * ratio ** level))
            points, faces = decimate(points, faces, target)
            levels.append(_level(points, faces, tile, fixed, kind, level, target + len(fixed), s, mpu, table, sites,
                                 flat))
        out[(i, j)] = levels
    return out


def _level(points, faces, tile, fixed, kind, level, target, s, mpu, table, sites, flat) -> LodMesh:
    """A level's mesh: the decimated surface (``points``, ``faces``) and the tile's kept faces."""
    tri = points[faces]
    area_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if flat:  # terraced: every face its own corners and its flat normal, as LOD0's
        points = tri.reshape(-1, 3)
        faces = np.arange(len(points)).reshape(-1, 3)
        normals = np.repeat(_unit(area_normal), 3, axis=0)
    else:
        acc = np.zeros_like(points)
        for c in range(3):
            np.add.at(acc, faces[:, c], area_normal)
        normals = _unit(acc)
        # The locked border keeps LOD0's normals (whole-mesh smooth normals), so a seam shades alike
        # on both sides: find the level's points among LOD0's exact positions.
        found = _exact_lookup(tile.vertices, points)
        normals[found >= 0] = np.asarray(tile.vertex_normals)[found[found >= 0]]
    canvas_xy = np.column_stack([points[:, 0], points[:, 2]]) / mpu + s / 2
    cell = sites.query(canvas_xy)[1].astype(np.int64)
    # A face's cell: the nearest site among the cells LOD0's tile has, so a level's faces fall in
    # the look groups (biome subsets) LOD0 has (USD's variants override those subsets).
    own = np.unique(np.asarray(tile.cell_of_vertex))
    own = own[own >= 0]
    centroid = canvas_xy[faces].mean(axis=1)
    face_cell = own[cKDTree(sites.data[own]).query(centroid)[1]].astype(np.int64) if len(own) else \
        sites.query(centroid)[1].astype(np.int64)
    # The kept skirt and cap faces with their own vertices (renumbered after the surface's).
    kept = tile.faces[fixed]
    used = np.unique(kept)
    renumber = np.empty(len(tile.vertices), dtype=np.int64)
    renumber[used] = np.arange(len(used)) + len(points)
    tile_cells = np.asarray(tile.cell_of_vertex)[used]
    vertices = np.concatenate([points, tile.vertices[used]])
    all_faces = np.concatenate([faces, renumber[kept]])
    vertex_normals = np.concatenate([normals, np.asarray(tile.vertex_normals)[used]])
    cells = np.concatenate([cell, tile_cells])
    colours = table[np.where(cells >= 0, cells, len(table) - 1)]
    uv = np.concatenate([canvas_xy / s, np.asarray(tile.uv)[used]])
    kept_cell = np.asarray(tile.cell_of_vertex)[kept[:, 0]]
    surface_kind = np.where(np.abs(area_normal[:, 1]) > 1e-12, 0, WALL).astype(np.int8)
    return LodMesh(vertices, all_faces, vertex_normals, colours, uv, cells, np.concatenate([face_cell, kept_cell]),
                   np.concatenate([surface_kind, kind[fixed]]).astype(np.int8), level, int(target))


def _exact_lookup(table_points: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(len(points),) int64: the row of ``table_points`` equal bit for bit to each point, -1 if none."""
    view = lambda a: np.ascontiguousarray(a, dtype=np.float64).view([("x", "f8"), ("y", "f8"), ("z", "f8")]).ravel()  # noqa: E731
    keys = view(table_points)
    order = np.argsort(keys, kind="stable")
    probe = view(points)
    at = np.searchsorted(keys[order], probe)
    at = np.minimum(at, len(keys) - 1)
    hit = keys[order][at] == probe
    return np.where(hit, order[at], -1)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)
