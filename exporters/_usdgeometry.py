"""The USD stage's layout and the terrain it holds, as Vt arrays: what the USD layers take from the mesh.

Imported only when a USD format runs (it imports pxr). :func:`terrain_geometry` turns the island's
mesh (:func:`exporters.mesh.build_mesh`) into :class:`TerrainGeometry` once per export: the Vt
arrays of every terrain prim (the terrain, or its tiles), per-face primvars and the look groups'
face subsets, the sea surface and the bounds, after which the mesh itself can be dropped.

Face groups: every terrain face belongs to one look group, its cell's biome, ``freshwater`` (when
the texture shows freshwater) or ``base`` (the bottom cap); :class:`LookGroups` names and colours
them. Frames: the mesh's (+Y up); :func:`_stage_points` turns points to +Z up for ``up_axis = "Z"``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Tf, Vt

from islandkit.biomes import FRESHWATER_COLOR

from .mesh.assembly import BASE_COLOR
from .mesh.sea import build_sea_surface
from .mesh.terrain import build_mesh
from .mesh.lod import tile_lods
from .tiles import tile_meshes, tile_name

__all__ = ["terrain_geometry", "TerrainGeometry", "TerrainPrim", "LookGroups", "ROOT", "PRODUCT"]


#: Root prim of every layer (the defaultPrim); the asset's own name is in assetInfo.
ROOT = "/Island"
GEOM = ROOT + "/Geom"
LOOKS = ROOT + "/Looks"
TERRAIN = GEOM + "/Terrain"
#: With ``tiles`` K > 1 the terrain is written as K x K meshes ``TILES/Tile_x{i}_y{j}`` instead of TERRAIN.
TILES = GEOM + "/Tiles"
SEA = GEOM + "/Sea"
TEXTURED = LOOKS + "/Textured"
SEA_LOOK = LOOKS + "/Sea"
WATER = LOOKS + "/Water"
WATER_GEOM = GEOM + "/Water"
#: The simplified collision solid (``collision``): UsdPhysics collider, purpose guide.
COLLISION = GEOM + "/Collision"
RIVERS = WATER_GEOM + "/Rivers"
LAKES = WATER_GEOM + "/Lakes"
#: Look names beyond the biomes: freshwater cells (when the texture shows them) and the bottom cap.
FRESHWATER = "freshwater"
BASE = "base"


#: Rows converted at a time from the mesh's float64 arrays to the float32 Vt arrays.
_ROW_CHUNK = 1 << 20
#: The memo product of :func:`terrain_geometry` (the name the usd formats declare in ``uses``).
PRODUCT = "usd terrain"
#: The memo product of :func:`exporters.mesh.build_mesh`, released once the geometry is built.
_MESH_PRODUCT = "mesh"


def _float32_rows(source: np.ndarray, width: int, convert) -> np.ndarray:
    """(len(source), width) float32 filled a chunk of rows at a time with ``convert(rows)``,
    so no float64 temporary of the whole mesh is made."""
    out = np.empty((len(source), width), dtype=np.float32)
    for lo in range(0, len(source), _ROW_CHUNK):
        out[lo : lo + _ROW_CHUNK] = convert(source[lo : lo + _ROW_CHUNK])
    return out


def _mesh_fields(m) -> dict:
    """The arrays of mesh ``m`` that :func:`_mesh_arrays` reads, as stored (compact normals and
    colours are not gathered into whole arrays): ``vertices``, ``faces``, ``vertex_normals``,
    ``vertex_colors``, ``uv``."""
    from .mesh.islandmesh import _stored

    return {"vertices": np.asarray(m.vertices), "faces": np.asarray(m.faces),
            "vertex_normals": _stored(m, "vertex_normals"), "vertex_colors": _stored(m, "vertex_colors"),
            "uv": np.asarray(m.uv)}


def _mesh_arrays(fields: dict, points) -> dict:
    """The Vt arrays of one mesh prim from its :func:`_mesh_fields` (``points`` maps (v, 3)
    float64 into the stage's frame): the same values as converting each whole array at once, made
    chunk by chunk. Each field is taken out of ``fields`` as it is converted, so where the caller
    holds the only reference to the mesh's arrays, each is freed as soon as its Vt array exists."""
    from .mesh.colors import _linear_colors

    arrays = {}
    vertices = fields.pop("vertices")
    arrays["points"] = Vt.Vec3fArray.FromNumpy(_float32_rows(vertices, 3, points))
    del vertices
    faces = fields.pop("faces")
    arrays["counts"] = Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32))
    arrays["indices"] = Vt.IntArray.FromNumpy(np.ascontiguousarray(faces, dtype=np.int32).reshape(-1))
    del faces
    # Normals and colours may be stored compactly (exporters.mesh): read them a chunk at a time.
    arrays["normals"] = Vt.Vec3fArray.FromNumpy(_float32_rows(fields.pop("vertex_normals"), 3, points))
    srgb = fields.pop("vertex_colors")
    arrays["colors"] = Vt.Vec3fArray.FromNumpy(_float32_rows(srgb, 3, lambda rows: _linear_colors(rows)[:, :3]))
    alpha = _float32_rows(srgb, 1, lambda rows: rows[:, 3:4]).reshape(-1)
    del srgb
    arrays["opacity"] = Vt.FloatArray.FromNumpy(alpha) if (alpha < 1.0).any() else None
    del alpha

    def st(rows: np.ndarray) -> np.ndarray:
        rows = np.asarray(rows, dtype=np.float64)
        return np.column_stack([rows[:, 0], 1.0 - rows[:, 1]])  # glTF's top-left origin to USD's bottom-left

    arrays["st"] = Vt.Vec2fArray.FromNumpy(_float32_rows(fields.pop("uv"), 2, st))
    return arrays


def _stage_points(v: np.ndarray, up_axis: str) -> np.ndarray:
    """(v, 3) mesh-frame points (+Y up) in the stage's frame: turned to +Z up for ``up_axis = "Z"``."""
    v = np.asarray(v, dtype=np.float64)
    if up_axis == "Z":
        return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])
    return v


def _stage_bounds(v: np.ndarray, up_axis: str) -> tuple[np.ndarray, np.ndarray]:
    """The per-axis minimum and maximum of ``_stage_points(v, up_axis)``: two (3,) float64,
    without making that (v, 3) copy (negation is exact, so the values are the same)."""
    v = np.asarray(v, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    if up_axis == "Z":
        return np.array([lo[0], -hi[2], lo[1]]), np.array([hi[0], -lo[2], hi[1]])
    return lo, hi


@dataclass(frozen=True, eq=False)
class TerrainPrim:
    """One terrain mesh prim (the terrain, or one tile of it) as Vt arrays.

    Attributes
    ----------
    path : prim path (``TERRAIN`` or a tile under ``TILES``)
    arrays : name -> Vt array of the mesh (:func:`_mesh_arrays`: points, counts, indices, normals,
        colors, opacity or None, st; ``extent`` is added the first time it is authored)
    primvars : ``(name, Sdf value type, Vt array)`` per face: ``cellId``, ``faceKind`` and every
        cell attribute, in authoring order
    subsets : ``(group, Vt.IntArray of its face indices)`` per look group present on this prim
    levels : with ``lods``, ``(arrays, primvars, subsets)`` of LOD1 .. LODN (the subsets of the
        same groups, a level's faces falling in LOD0's groups), authored as variants "LOD1" ..
    """

    path: str
    arrays: dict
    primvars: tuple
    subsets: tuple
    levels: tuple = ()

    @property
    def groups(self) -> list[int]:
        return [g for g, _ in self.subsets]


@dataclass(frozen=True, eq=False)
class TerrainGeometry:
    """Everything the USD layers take from the island's mesh, as Vt arrays, so that once it is
    built the mesh itself (:func:`exporters.mesh.build_mesh`) is no longer needed.

    Attributes
    ----------
    prims : the terrain prims (one, or one per non-empty tile)
    groups : look groups present on the terrain (biome ids, then freshwater and base)
    sea : Vt arrays of the sea surface (``options.sea``), or None
    bounds : ``(lo, hi)``, (3,) float64 each: the terrain's (and sea's) bounds in the stage frame
    n_faces : triangles of the whole terrain (the collision mesh's default budget reads it)
    """

    prims: tuple
    groups: tuple
    sea: dict | None
    bounds: tuple
    n_faces: int


def terrain_geometry(island, options) -> TerrainGeometry:
    """The USD terrain of ``options`` (:class:`TerrainGeometry`), built once per export and
    shared by the usd and usdz formats (VtArrays are copy-on-write: a second layer holding them
    costs no memory)."""
    from islandkit.formats import shared

    from .heights import HeightOptions, UnitsOptions
    from .mesh.terrain import MeshOptions
    from .texture import PaletteOptions
    from .normalmap import NormalTextureOptions
    from .tiles import TileOptions
    from .mesh.lod import LodOptions

    return shared(island, PRODUCT, _build_geometry, options,
                  (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions, TileOptions, LodOptions,
                   NormalTextureOptions),
                  options.up_axis)


#: Per-face primvar value of faces that belong to no cell (the bottom cap), by kind.
_NO_CELL = {"bool": False, "int": -1, "float": 0.0}


_PRIMVAR_TYPES = {
    "bool": (Sdf.ValueTypeNames.BoolArray, Vt.BoolArray, np.bool_),
    "int": (Sdf.ValueTypeNames.IntArray, Vt.IntArray, np.int32),
    "float": (Sdf.ValueTypeNames.FloatArray, Vt.FloatArray, np.float32),
}


def _build_geometry(island, options, up_axis: str) -> TerrainGeometry:
    from islandkit.formats import release

    points = lambda rows: _stage_points(rows, up_axis)  # noqa: E731
    terrain = build_mesh(island, options)
    if getattr(options, "normal_texture", False):  # the normal map carries the top's shading
        from .normalmap import up_normals

        terrain = up_normals(terrain)
    lo, hi = _stage_bounds(terrain.vertices, up_axis)
    n_faces = len(terrain.faces)
    cell_of_face = np.asarray(terrain.cell_of_face)
    face_kind = np.asarray(terrain.face_kind)
    lods = {}
    if getattr(options, "tiles", 1) > 1 or getattr(options, "lods", 0):
        # Faces by centroid (exporters.tiles), in place of TERRAIN; with lods each tile's levels.
        tiles = tile_meshes(island, terrain, options)
        lods = {tile_name(i, j): levels for (i, j), levels in tile_lods(island, terrain, tiles, options).items()}
        parts = [(f"{TILES}/{tile_name(i, j)}", _mesh_fields(part), part.faces_of_terrain) for i, j, part in tiles]
        del tiles
    else:
        parts = [(TERRAIN, _mesh_fields(terrain), None)]
    # From here on only these arrays are read: unless a format still to run reads the mesh, drop it,
    # so that _mesh_arrays frees each of its arrays once converted (about 2 GB at a million cells).
    del terrain
    release(_MESH_PRODUCT)
    # Per face, its row in per-cell tables that have one more row, n, for faces of no cell.
    row = np.where(cell_of_face >= 0, cell_of_face, island.n_cells).astype(np.int32)
    face_group = _face_groups(island, options.show_freshwater, row)
    # (bincount, not np.unique: numpy's hash-based unique of integers is slow on millions)
    groups = tuple(int(g) for g in np.flatnonzero(np.bincount(face_group)))
    prims = []
    while parts:
        path, fields, chosen = parts.pop(0)
        arrays = _mesh_arrays(fields, points)
        pick = (lambda a: a) if chosen is None else (lambda a: a[chosen])  # noqa: E731
        primvars = _face_primvars(island, pick(cell_of_face), pick(face_kind), pick(row))
        subsets = _group_subsets(pick(face_group), groups if chosen is None else None)
        levels = []
        for level in lods.pop(path.rsplit("/", 1)[-1], ()):
            level_row = np.where(level.cell_of_face >= 0, level.cell_of_face, island.n_cells).astype(np.int32)
            present = tuple(g for g, _ in subsets)
            levels.append((_mesh_arrays(_mesh_fields(level), points),
                           _face_primvars(island, level.cell_of_face, level.face_kind, level_row),
                           _group_subsets(_face_groups(island, options.show_freshwater, level_row), present)))
        prims.append(TerrainPrim(path, arrays, primvars, subsets, tuple(levels)))
    sea = None
    if options.sea:
        sea_mesh = build_sea_surface(island, options)
        sea = _mesh_arrays(_mesh_fields(sea_mesh), points)
        sea_lo, sea_hi = _stage_bounds(sea_mesh.vertices, up_axis)
        lo, hi = np.minimum(lo, sea_lo), np.maximum(hi, sea_hi)
    return TerrainGeometry(tuple(prims), groups, sea, (lo, hi), n_faces)


def _face_groups(island, show_freshwater: bool, row: np.ndarray) -> np.ndarray:
    """(f,) int32: the look group of every face, from its row in the per-cell tables (``n`` for
    faces of no cell). One look per biome; freshwater cells get their own when the texture shows
    them (so the subset materials and the texture agree), and the bottom cap (cell -1) its own."""
    n_biomes = len(island.biome_names)
    group_of_cell = island.biome.astype(np.int32)
    if show_freshwater:
        group_of_cell = np.where(island.is_freshwater, n_biomes, group_of_cell).astype(np.int32)
    return np.append(group_of_cell, np.int32(n_biomes + 1))[row]


def _face_primvars(island, cell_of_face: np.ndarray, face_kind: np.ndarray, rows: np.ndarray) -> tuple:
    """The per-face primvars of one terrain prim: ``cellId``, ``faceKind``, then every cell
    attribute, as ``(name, Sdf value type, Vt array)``."""
    n = island.n_cells
    primvars = []
    for pname, values in (("cellId", cell_of_face), ("faceKind", face_kind)):
        vtype, array, dtype = _PRIMVAR_TYPES["int"]
        primvars.append((pname, vtype, array.FromNumpy(np.ascontiguousarray(values, dtype=dtype))))
    # Every cell attribute per face: the cell's value in the primvar's type, gathered through a
    # table with one more row for faces of no cell (-1, 0 or false there).
    for spec in island.cell_data.specs:
        kind = "int" if spec.kind == "category" else spec.kind
        vtype, array, dtype = _PRIMVAR_TYPES[kind]
        table = np.empty(n + 1, dtype=dtype)
        table[:n] = island.cell_data[spec.name]
        table[n] = _NO_CELL[kind]
        primvars.append((spec.name, vtype, array.FromNumpy(table[rows])))
    return tuple(primvars)


def _group_subsets(face_group: np.ndarray, present) -> tuple:
    """``(group, Vt.IntArray of its face indices)`` per look group among ``face_group`` (the
    groups ``present``, or when None those that occur)."""
    if present is None:
        present = [int(g) for g in np.flatnonzero(np.bincount(face_group))]
    return tuple((g, Vt.IntArray.FromNumpy(np.flatnonzero(face_group == g).astype(np.int32))) for g in present)


@dataclass(frozen=True)
class LookGroups:
    """The look groups of the terrain faces: ``g`` < number of biomes is that biome, then
    ``FRESHWATER`` and ``BASE`` (the bottom cap); ``present`` those some face belongs to."""

    names: tuple
    colors: tuple
    present: tuple

    @classmethod
    def of(cls, island, geometry: TerrainGeometry) -> "LookGroups":
        return cls((*island.biome_names, FRESHWATER, BASE), (*island.biome_colors, FRESHWATER_COLOR, BASE_COLOR),
                   tuple(geometry.groups))

    def name(self, g: int) -> str:
        return self.names[g]

    def color(self, g: int) -> str:
        """The group's sRGB hex colour (the biome's, freshwater's, the bottom cap's)."""
        return self.colors[g]

    def prim(self, g: int) -> str:
        """The group's prim name (its subset under a terrain prim, its look under ``LOOKS``)."""
        return Tf.MakeValidIdentifier(self.name(g))
