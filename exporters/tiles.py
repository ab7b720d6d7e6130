"""Tiling: the ``tiles`` option (K x K tiles) and the helpers that cut images and meshes into tiles.

Tile ``(i, j)`` is column ``i`` (canvas x) and row ``j`` (canvas y), both from 0; its files and
nodes are named with :func:`tile_suffix` (``_x{i}_y{j}``).

- Images at texture size (texture, masks, water) are partitioned: ``texture_size`` must be
  divisible by K, and tile (i, j) holds pixel rows ``j*T .. (j+1)*T - 1`` and columns
  ``i*T .. (i+1)*T - 1``, T = texture_size / K (:func:`texture_ranges`).
- The heightmap's tiles share their border row and column, as terrain tiles in engines do:
  ``heightmap_size - 1`` must be divisible by K, and tile (i, j) holds rows ``j*t .. (j+1)*t`` and
  columns ``i*t .. (i+1)*t``, t = (heightmap_size - 1) / K, so each tile is t + 1 square
  (:func:`heightmap_ranges`).
- Mesh faces go to the tile their centroid falls in, seen from above (:func:`face_tiles`), so
  every face lands in exactly one tile. With K > 1 the mesh's bottom cap is built in K x K pieces
  (:func:`exporters.mesh.terrain._tile_cap`), so every tile's geometry lies in its square give or
  take the faces crossing a tile line (at most a cell across): engines can cull and stream by the
  tiles' bounds.

With ``tiles = 1`` (the default) nothing is tiled and every file is as without the option.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.options import ExportOptionError, OptionSpec, option

__all__ = ["TileOptions", "MAX_TILES", "tile_suffix", "tile_name", "tile_indices", "texture_ranges",
           "heightmap_ranges", "check_tiles", "check_heightmap_tiles", "check_tile_names", "tile_file_suffixes", "TILED_FILES", "face_tiles", "TileMesh", "tile_meshes"]

MAX_TILES = 16


@dataclass(frozen=True)
class TileOptions(OptionSpec):
    """Splitting the outputs into K x K tiles."""

    tiles: int = option(1, "split png, masks and layers files and the glTF/USD terrain into K x K tiles (1: no tiles)",
                        low=1, high=MAX_TILES, metavar="K")

    def file_suffixes(self, options, declared: tuple[str, ...]) -> tuple[str, ...]:
        """The tile files of a format that writes the png format's images (the longest tile's:
        ``_x{K-1}_y{K-1}`` is the widest index), heightmap files of every ``heightmap_format``."""
        if self.tiles == 1:
            return ()
        kinds = [s for s in declared if s in TILED_FILES]
        if ".height.png" in kinds:
            from .heightmap import HeightmapOptions, heightmap_file_suffixes, heightmap_formats

            kinds += heightmap_file_suffixes(heightmap_formats(options.spec(HeightmapOptions).heightmap_format))
        last = tile_suffix(self.tiles - 1, self.tiles - 1)
        return tuple(last + kind for kind in kinds)


#: The files the png format cuts into tiles (``NAME_x{i}_y{j}`` + each; the heightmap's r16 / exr
#: files too, with their sidecar, when ``heightmap_format`` asks for them).
TILED_FILES = (".png", ".height.png", ".masks0.png", ".masks1.png", ".water.png", ".normal.png")


def tile_suffix(i: int, j: int) -> str:
    """``_x{i}_y{j}``: what follows NAME in tile (column i, row j)'s files."""
    return f"_x{i}_y{j}"


def tile_name(i: int, j: int) -> str:
    """``Tile_x{i}_y{j}``: the glTF node / USD prim of tile (column i, row j)."""
    return f"Tile{tile_suffix(i, j)}"


def tile_indices(k: int):
    """Every tile as ``(i, j)``, row by row: (0, 0), (1, 0), ..., (k-1, k-1)."""
    return [(i, j) for j in range(k) for i in range(k)]


def texture_ranges(size: int, k: int) -> list[tuple[int, int]]:
    """Pixel ranges ``[lo, hi)`` along either texture axis: the K parts of ``size`` pixels."""
    if size % k:
        raise ValueError(f"texture size {size} is not divisible by {k}")
    step = size // k
    return [(n * step, (n + 1) * step) for n in range(k)]


def heightmap_ranges(size: int, k: int) -> list[tuple[int, int]]:
    """Pixel ranges ``[lo, hi)`` along either heightmap axis: K parts of ``(size - 1) / K + 1``
    pixels, neighbours sharing their border pixel."""
    if (size - 1) % k:
        raise ValueError(f"heightmap size {size} - 1 is not divisible by {k}")
    step = (size - 1) // k
    return [(n * step, (n + 1) * step + 1) for n in range(k)]


def check_tiles(options) -> None:
    """Raise :class:`ExportOptionError` (one line, saying what works) unless ``options.tiles``
    divides ``texture_size`` and ``heightmap_size - 1``, as the png format's tiles need."""
    from .heightmap import HEIGHTMAP_SIZES

    k = getattr(options, "tiles", 1)
    if k == 1:
        return
    texture = options.texture_size
    if texture % k:
        works = [t for t in range(2, MAX_TILES + 1) if texture % t == 0]
        raise ExportOptionError(
            f"tiles = {k}: texture_size = {texture} is not divisible by {k}; with this texture size tiles "
            f"may be 1{''.join(', ' + str(t) for t in works)}, or make texture_size a multiple of {k}")
    size = options.heightmap_size
    if (size - 1) % k:
        works = [t for t in range(2, MAX_TILES + 1) if (size - 1) % t == 0]
        sizes = [s for s in HEIGHTMAP_SIZES if (s - 1) % k == 0]
        raise ExportOptionError(
            f"tiles = {k}: heightmap_size - 1 = {size - 1} is not divisible by {k} (tiles share their border "
            f"pixels); with heightmap_size {size} tiles may be 1{''.join(', ' + str(t) for t in works)}; "
            f"with tiles {k} heightmap_size may be " + (", ".join(map(str, sizes)) or "none"))


def check_heightmap_tiles(options) -> None:
    """Raise :class:`ExportOptionError` unless ``options.tiles`` divides ``heightmap_size - 1``: the
    check of formats that cut only images at heightmap size (masks, layers), whose tiles share
    their border pixels."""
    k = getattr(options, "tiles", 1)
    size = options.heightmap_size
    if k > 1 and (size - 1) % k:
        works = [t for t in range(2, MAX_TILES + 1) if (size - 1) % t == 0]
        raise ExportOptionError(
            f"tiles = {k}: heightmap_size - 1 = {size - 1} is not divisible by {k} (tiles share their border "
            f"pixels); with heightmap_size {size} tiles may be 1{''.join(', ' + str(t) for t in works)}")


def tile_file_suffixes(k: int, heightmap_formats: tuple[str, ...] = ("png16",)) -> tuple[str, ...]:
    """What follows NAME in the png format's tile files (the water file only on islands with water;
    the heightmap's r16 / exr files and sidecar for those ``heightmap_formats``)."""
    from .heightmap import heightmap_file_suffixes

    kinds = TILED_FILES + heightmap_file_suffixes(tuple(heightmap_formats))
    return tuple(tile_suffix(i, j) + kind for i, j in tile_indices(k) for kind in kinds)


def check_tile_names(name: str, k: int, heightmap_formats: tuple[str, ...] = ("png16",)) -> None:
    """Raise :class:`ExportOptionError` when a tile file of ``name`` would pass the 255-byte file-name
    limit (the tile files are not among the png format's declared suffixes because they depend on
    the options; the command line checks them before any work through
    :meth:`TileOptions.file_suffixes`, this is the writer's own check)."""
    from islandkit.publish import check_name

    if k == 1:
        return
    try:
        check_name(name, tile_file_suffixes(k, heightmap_formats))
    except ValueError as exc:
        raise ExportOptionError(f"tiles = {k}: {exc}") from None


def face_tiles(vertices: np.ndarray, faces: np.ndarray, canvas: float, meters_per_unit: float, k: int,
               *, z_up: bool = False) -> np.ndarray:
    """The tile of every face, ``j * k + i``: (f,) int64, by the face's centroid seen from above.

    ``vertices`` are in the mesh frame (:mod:`exporters.mesh`: X = (x - S/2) * m, Z = (y - S/2) * m,
    +Y up; with ``z_up`` the canvas y is -Y instead, as USD's ``--up-axis Z`` turns it). Centroids
    on or beyond the canvas border (the skirt) go to the border tile.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)

    def centroid(axis: int) -> np.ndarray:
        # The mean of the three corners along one axis, summed in their order as numpy's
        # mean(axis=1) sums them (the same bits), without an (f, 3, 3) copy of the triangles.
        c = vertices[faces[:, 0], axis] + vertices[faces[:, 1], axis]
        c += vertices[faces[:, 2], axis]
        c /= 3.0
        return c

    x = centroid(0) / meters_per_unit + canvas / 2.0
    y = (-centroid(1) if z_up else centroid(2)) / meters_per_unit + canvas / 2.0
    i = np.clip(np.floor(x * (k / canvas)), 0, k - 1).astype(np.int64)
    j = np.clip(np.floor(y * (k / canvas)), 0, k - 1).astype(np.int64)
    return j * k + i


@dataclass(frozen=True, eq=False)
class TileMesh:
    """The faces of one tile of an :class:`IslandMesh` (or a
    :class:`~exporters.mesh.shared.SharedMesh`), with their vertices (renumbered, in the mesh's
    order) and the vertex attributes glTF writes; ``faces_of_terrain`` are the faces' indices in
    the whole mesh (in its order), ``vertices_of_terrain`` the vertices'. ``vertex_normals`` is
    None for a mesh without normals, ``vertex_colors`` for a mesh coloured by cell (one with a
    ``color_table``, the shared one: a vertex's colour is ``color_table[cell_of_vertex]``, and the
    tile keeps that table)."""

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray | None
    vertex_colors: np.ndarray | None
    uv: np.ndarray
    cell_of_vertex: np.ndarray
    faces_of_terrain: np.ndarray
    vertices_of_terrain: np.ndarray
    color_table: np.ndarray | None = None


def tile_meshes(island, terrain, options, *, z_up: bool = False):
    """``[(i, j, TileMesh)]`` of every non-empty tile of ``terrain`` (``options.tiles`` x ``tiles``),
    faces assigned by centroid (:func:`exporters.tiles.face_tiles`)."""
    k = options.tiles
    faces = np.asarray(terrain.faces)
    n_faces, n_vertices = len(faces), len(terrain.vertices)
    which = face_tiles(terrain.vertices, faces, float(island.canvas_size), options.meters_per_unit, k, z_up=z_up)
    # The faces tile by tile, in their order within a tile (a stable argsort of ``which``), as one
    # sort of the unique keys ``tile * f + face``, decoded: far faster than argsort on millions.
    order = which * n_faces
    order += np.arange(n_faces)
    order.sort()
    order %= max(n_faces, 1)
    starts = np.searchsorted(which[order], np.arange(k * k + 1))
    del which
    table = getattr(terrain, "color_table", None)
    vertices, normals = terrain.vertices, terrain.vertex_normals
    colours = terrain.vertex_colors if table is None else None
    uv, cells = terrain.uv, terrain.cell_of_vertex
    used_mask = np.zeros(n_vertices, dtype=bool)
    renumber = np.empty(n_vertices, dtype=np.int64)
    out = []
    for i, j in tile_indices(k):
        chosen = order[starts[j * k + i]:starts[j * k + i + 1]]
        if not len(chosen):
            continue
        # The tile's vertices in the mesh's order and its faces renumbered onto them (what
        # np.unique(..., return_inverse=True) gives, by marking instead of sorting).
        tile_faces = faces[chosen]
        used_mask[tile_faces] = True
        lo, hi = int(tile_faces.min()), int(tile_faces.max()) + 1  # scan only the span the tile uses
        used = np.flatnonzero(used_mask[lo:hi])
        used += lo
        used_mask[used] = False
        renumber[used] = np.arange(len(used))
        local = renumber[tile_faces]
        out.append((i, j, TileMesh(vertices[used], local, None if normals is None else normals[used],
                                   None if colours is None else colours[used], uv[used], cells[used], chosen, used,
                                   table)))
    return out
