"""The USD layers of the ``usd`` and ``usdz`` formats, authored with pxr: interface, payload, geometry and materials.

Imported only when a USD format runs (pxr takes about a second to import).

The layout of the files is described in :mod:`exporters.usd`.

Looks: ``Looks/Textured`` is bound to the whole terrain; a ``materialBind`` partition of GeomSubsets,
one per biome present (plus ``freshwater`` when shown and ``base`` for the bottom cap), binds each
to its own material. Those read the same texture, so the island looks alike in consumers that
follow subsets (Blender: one material slot per biome) and in those that don't.

``usd_layout = "single"`` writes the same prims into one ``NAME.usdc`` with ``NAME.texture.png``
beside it; :func:`write_usdz` packs that single layer and its texture into ``NAME.usdz``.

Everything, Looks included, lives under the defaultPrim so bindings survive referencing, and every
asset path is relative, so the folder can move. Layers are authored on anonymous layers and written
with ``Sdf.Layer.Export`` (``Usd.Stage.Export`` would flatten and make asset paths absolute).

Frames: the mesh comes in glTF's frame (+Y up, X = canvas x, Z = canvas y, metres). With
``up_axis = "Z"`` points and normals are turned +90 degrees about X, ``(X, Y, Z) -> (X, -Z, Y)``:
a rotation, not a mirror, so faces stay counter-clockwise (USD ``rightHanded``) and the island seen
from +Z looks like the PNG.

Colours: UsdPreviewSurface and ``displayColor`` work in linear RGB, so the sRGB biome colours are
linearised; the texture stays sRGB (``sourceColorSpace = "sRGB"``).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Kind, Sdf, Tf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt

from islandkit import provenance
from islandkit.progress import report
from islandkit.biomes import FRESHWATER_COLOR, hex_to_rgb

from .mesh.assembly import BASE_COLOR
from .mesh.colors import srgb_to_linear
from .mesh.sea import SEA_ALPHA, SEA_COLOR, build_sea_surface
from .mesh.terrain import build_mesh
from .mesh.water import WATER_ALPHA, WATER_COLOR, build_water
from .texture import texture_png
from .tiles import tile_meshes, tile_name

__all__ = ["write", "write_usdz", "terrain_geometry", "TerrainGeometry", "ROOT", "PRODUCT"]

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


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write the USD asset in the layout ``options.usd_layout`` asks for; return every file written.

    Each layer is exported as soon as it is built and dropped before the next is made, so at most
    one layer's prims are alive at a time; the geometry's arrays are the export's shared
    :func:`terrain_geometry`, which usdz reuses.
    """
    folder = Path(folder)
    content = _Content(island, options)
    if options.usd_layout == "single":
        texture = f"{name}.texture.png"
        (folder / texture).write_bytes(content.png)
        content.single_layer(name, f"./{texture}", f"./{name}.usdc").Export(str(folder / f"{name}.usdc"))
        return [folder / f"{name}.usdc", folder / texture]

    sub = folder / name
    sub.mkdir(parents=True, exist_ok=True)
    # Progress per layer: the geometry layer of a million-cell island takes several seconds.
    report("export usd", 1, 8)
    layers = (
        (sub / "geo.usdc", content.geo_layer),
        (sub / "mtl.usda", lambda: content.mtl_layer("./texture.png")),
        (sub / "payload.usda", content.payload_layer),
        (folder / f"{name}.usda", lambda: content.interface_layer(name, f"./{name}/payload.usda")),
    )
    for k, (path, build) in enumerate(layers):
        build().Export(str(path))  # the layer is dropped here, before the next one is built
        report("export usd", 2 + k, 8)
    (sub / "texture.png").write_bytes(content.png)
    report("export usd", 7, 8)  # 8: export_many reports the last step
    return [folder / f"{name}.usda", *(sub / f for f in ("payload.usda", "geo.usdc", "mtl.usda", "texture.png"))]


def write_usdz(island, folder: Path, name: str, options) -> list[Path]:
    """Pack the single-layer asset and its texture into ``NAME.usdz`` (root layer first, as usdz requires).

    Always +Y up, whatever ``up_axis`` says: usdz is for AR viewers, and ARKit's rules (and
    usd-core's ComplianceChecker) require ``upAxis = "Y"``. The archive is written by
    :func:`exporters.usdzip.write_usdz` (the layout ``Sdf.ZipFileWriter`` writes, several times faster).
    """
    from .usdzip import write_usdz as pack

    folder = Path(folder)
    content = _Content(island, options.replace(up_axis="Y"))
    target = folder / f"{name}.usdz"
    report("export usdz", 1, 4)
    with tempfile.TemporaryDirectory(prefix=".usdz-", dir=folder) as tmp:
        root, tex = Path(tmp) / f"{name}.usdc", Path(tmp) / "texture.png"
        content.single_layer(name, "./texture.png", f"./{name}.usdz").Export(str(root))
        report("export usdz", 2, 4)
        tex.write_bytes(content.png)
        pack(target, [(root, root.name), (tex, tex.name)])
    report("export usdz", 3, 4)
    return [target]


def _linear(hex_color: str) -> Gf.Vec3f:
    return Gf.Vec3f(*(float(v) for v in srgb_to_linear(np.array(hex_to_rgb(hex_color)) / 255.0)))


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
    """

    path: str
    arrays: dict
    primvars: tuple
    subsets: tuple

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
    from .tiles import TileOptions

    return shared(island, PRODUCT, _build_geometry, options,
                  (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions, TileOptions), options.up_axis)


#: Per-face primvar value of faces that belong to no cell (the bottom cap), by kind.
_NO_CELL = {"bool": False, "int": -1, "float": 0.0}


def _build_geometry(island, options, up_axis: str) -> TerrainGeometry:
    from islandkit.formats import release

    points = lambda rows: _stage_points(rows, up_axis)  # noqa: E731
    terrain = build_mesh(island, options)
    n = island.n_cells
    lo, hi = _stage_bounds(terrain.vertices, up_axis)
    n_faces = len(terrain.faces)
    cell_of_face = np.asarray(terrain.cell_of_face)
    face_kind = np.asarray(terrain.face_kind)
    if getattr(options, "tiles", 1) > 1:
        # Faces by centroid (exporters.tiles), in place of TERRAIN.
        parts = [(f"{TILES}/{tile_name(i, j)}", _mesh_fields(part), part.faces_of_terrain)
                 for i, j, part in tile_meshes(island, terrain, options)]
    else:
        parts = [(TERRAIN, _mesh_fields(terrain), None)]
    # From here on only these arrays are read: unless a format still to run reads the mesh, drop it,
    # so that _mesh_arrays frees each of its arrays once converted (about 2 GB at a million cells).
    del terrain
    release(_MESH_PRODUCT)
    # Per face, its row in per-cell tables that have one more row, n, for faces of no cell.
    row = np.where(cell_of_face >= 0, cell_of_face, n).astype(np.int32)
    # One look per biome; freshwater cells get their own when the texture shows them (so the
    # subset materials and the texture agree), and the bottom cap (cell -1) its own.
    n_biomes = len(island.biome_names)
    group_of_cell = island.biome.astype(np.int32)
    if options.show_freshwater:
        group_of_cell = np.where(island.is_freshwater, n_biomes, group_of_cell).astype(np.int32)
    face_group = np.append(group_of_cell, np.int32(n_biomes + 1))[row]
    del group_of_cell
    # (bincount, not np.unique: numpy's hash-based unique of integers is slow on millions)
    groups = tuple(int(g) for g in np.flatnonzero(np.bincount(face_group)))
    prims = []
    while parts:
        path, fields, chosen = parts.pop(0)
        arrays = _mesh_arrays(fields, points)
        pick = (lambda a: a) if chosen is None else (lambda a: a[chosen])  # noqa: E731
        primvars = []
        for pname, values in (("cellId", cell_of_face), ("faceKind", face_kind)):
            vtype, array, dtype = _PRIMVAR_TYPES["int"]
            primvars.append((pname, vtype, array.FromNumpy(np.ascontiguousarray(pick(values), dtype=dtype))))
        rows = pick(row)
        # Every cell attribute per face: the cell's value in the primvar's type, gathered through a
        # table with one more row for faces of no cell (-1, 0 or false there).
        for spec in island.cell_data.specs:
            kind = "int" if spec.kind == "category" else spec.kind
            vtype, array, dtype = _PRIMVAR_TYPES[kind]
            table = np.empty(n + 1, dtype=dtype)
            table[:n] = island.cell_data[spec.name]
            table[n] = _NO_CELL[kind]
            primvars.append((spec.name, vtype, array.FromNumpy(table[rows])))
        del rows
        groups_here = pick(face_group)
        present = groups if chosen is None else [int(g) for g in np.flatnonzero(np.bincount(groups_here))]
        subsets = tuple((g, Vt.IntArray.FromNumpy(np.flatnonzero(groups_here == g).astype(np.int32))) for g in present)
        prims.append(TerrainPrim(path, arrays, tuple(primvars), subsets))
    sea = None
    if options.sea:
        sea_mesh = build_sea_surface(island, options)
        sea = _mesh_arrays(_mesh_fields(sea_mesh), points)
        sea_lo, sea_hi = _stage_bounds(sea_mesh.vertices, up_axis)
        lo, hi = np.minimum(lo, sea_lo), np.maximum(hi, sea_hi)
    return TerrainGeometry(tuple(prims), groups, sea, (lo, hi), n_faces)


class _Content:
    """Everything one export needs, computed once, and the layers built from it."""

    def __init__(self, island, options) -> None:
        self.island = island
        self.options = options
        # All the layers take from the mesh; building it drops the mesh unless a format still to
        # run reads it (Format.uses), and a second format of the export finds it built.
        self.geometry = terrain_geometry(island, options)
        self.png = texture_png(island, options)
        self.groups = list(self.geometry.groups)

    @property
    def provenance(self) -> dict:
        return provenance.record(self.island)

    # -- names ------------------------------------------------------------------------------------

    @property
    def _n_biomes(self) -> int:
        return len(self.island.biome_names)

    def group_name(self, g: int) -> str:
        return (*self.island.biome_names, FRESHWATER, BASE)[g]

    def group_color(self, g: int) -> str:
        return (*self.island.biome_colors, FRESHWATER_COLOR, BASE_COLOR)[g]

    def group_prim(self, g: int) -> str:
        return Tf.MakeValidIdentifier(self.group_name(g))

    # -- layers -----------------------------------------------------------------------------------

    def _stage(self) -> tuple[Sdf.Layer, Usd.Stage]:
        layer = Sdf.Layer.CreateAnonymous(".usda")
        stage = Usd.Stage.Open(layer)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if self.options.up_axis == "Z" else UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)  # the mesh is in metres whatever meters_per_unit is
        root = UsdGeom.Xform.Define(stage, ROOT)
        stage.SetDefaultPrim(root.GetPrim())
        layer.customLayerData = {"islandkit": self.provenance}
        return layer, stage

    def geo_layer(self) -> Sdf.Layer:
        layer, stage = self._stage()
        self._author_geometry(stage)
        return layer

    def mtl_layer(self, texture: str) -> Sdf.Layer:
        layer, stage = self._stage()
        self._author_looks(stage, texture)
        return layer

    def payload_layer(self) -> Sdf.Layer:
        layer, stage = self._stage()
        del stage  # composition links are authored on the bare layer: no stage tries to resolve them
        layer.subLayerPaths = ["./mtl.usda", "./geo.usdc"]
        return layer

    def interface_layer(self, name: str, payload: str) -> Sdf.Layer:
        layer, stage = self._stage()
        self._author_interface(stage.GetPrimAtPath(ROOT), name, f"./{name}.usda")
        del stage  # composition links are authored on the bare layer: no stage tries to resolve them
        layer.GetPrimAtPath(ROOT).payloadList.Prepend(Sdf.Payload(payload))
        return layer

    def single_layer(self, name: str, texture: str, identifier: str) -> Sdf.Layer:
        layer, stage = self._stage()
        self._author_interface(stage.GetPrimAtPath(ROOT), name, identifier)
        self._author_geometry(stage)
        self._author_looks(stage, texture)
        return layer

    # -- prims ------------------------------------------------------------------------------------

    def _author_interface(self, root: Usd.Prim, name: str, identifier: str) -> None:
        Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
        Usd.ModelAPI(root).SetAssetInfo({
            "name": name,
            "identifier": Sdf.AssetPath(identifier),
            "version": provenance.record(self.island)["islandkit_version"],
        })
        # Bounds a pipeline can read without loading the payload.
        lo, hi = self.geometry.bounds
        UsdGeom.ModelAPI.Apply(root).SetExtentsHint(Vt.Vec3fArray([Gf.Vec3f(*lo), Gf.Vec3f(*hi)]))
        root.SetDocumentation(f"islandkit island, seed {self.island.seed}")

    def _points(self, v: np.ndarray) -> np.ndarray:
        return _stage_points(v, self.options.up_axis)

    def _author_geometry(self, stage: Usd.Stage) -> None:
        UsdGeom.Scope.Define(stage, GEOM)
        if getattr(self.options, "tiles", 1) > 1:
            UsdGeom.Scope.Define(stage, TILES)
        for prim in self.geometry.prims:
            self._author_terrain(stage, prim)
        if self.geometry.sea is not None:
            self._author_mesh(stage, SEA, self.geometry.sea)
        self._author_water(stage)
        if getattr(self.options, "collision", False):
            self._author_collision(stage)

    def _author_terrain(self, stage: Usd.Stage, prim: TerrainPrim) -> None:
        """The terrain (or one tile of it) with its per-face primvars and biome subsets."""
        mesh = self._author_mesh(stage, prim.path, prim.arrays)
        pv = UsdGeom.PrimvarsAPI(mesh)
        # Per-face cell attributes, every one of the island's cell_data; faces of no cell (the
        # bottom cap) read -1, 0 or false.
        for pname, vtype, values in prim.primvars:
            pv.CreatePrimvar(pname, vtype, UsdGeom.Tokens.uniform).Set(values)
        for g, faces in prim.subsets:
            UsdGeom.Subset.CreateGeomSubset(
                mesh, self.group_prim(g), UsdGeom.Tokens.face, faces,
                UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition)
        UsdGeom.Subset.SetFamilyType(mesh, UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition)

    def _author_collision(self, stage: Usd.Stage) -> None:
        """The collision solid (:mod:`exporters.mesh.collision`) as a guide-purpose Mesh that UsdPhysics
        treats as a triangle-mesh collider (``MeshCollisionAPI`` approximation ``none``)."""
        from .mesh.collision import build_collision

        # The render mesh's triangle count from the geometry: the mesh itself may be gone.
        shape = build_collision(self.island, self.options, render_triangles=self.geometry.n_faces)
        mesh = UsdGeom.Mesh.Define(stage, COLLISION)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(self._points(shape.vertices).astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(shape.faces), 3, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(shape.faces.reshape(-1).astype(np.int32)))
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreatePurposeAttr(UsdGeom.Tokens.guide)
        mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
        UsdPhysics.CollisionAPI.Apply(mesh.GetPrim()).CreateCollisionEnabledAttr(True)
        UsdPhysics.MeshCollisionAPI.Apply(mesh.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.none)

    def _author_water(self, stage: Usd.Stage) -> None:
        """Rivers as linear BasisCurves (widths per point, metres) and lakes as one flat Mesh."""
        water = build_water(self.island, self.options)
        if water.is_empty:
            return
        UsdGeom.Scope.Define(stage, WATER_GEOM)
        if water.curves:
            curves = UsdGeom.BasisCurves.Define(stage, RIVERS)
            points = np.concatenate([self._points(c.points) for c in water.curves]).astype(np.float32)
            curves.CreateTypeAttr(UsdGeom.Tokens.linear)
            curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
            curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(c.points) for c in water.curves]))
            widths = np.concatenate([c.widths for c in water.curves]).astype(np.float32)
            curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths))
            curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
            curves.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default()))
        lake_faces = water.faces[water.face_kind == 0]
        if len(lake_faces):
            used, inverse = np.unique(lake_faces, return_inverse=True)
            lakes = UsdGeom.Mesh.Define(stage, LAKES)
            lakes.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(self._points(water.vertices[used]).astype(np.float32)))
            lakes.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(lake_faces), 3, dtype=np.int32)))
            lakes.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(inverse.reshape(-1).astype(np.int32)))
            lakes.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
            lakes.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            lakes.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(lakes, Usd.TimeCode.Default()))

    def _author_mesh(self, stage: Usd.Stage, path: str, arrays: dict) -> UsdGeom.Mesh:
        """A Mesh prim from the Vt arrays of :func:`_mesh_arrays` (shared, not copied)."""
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.CreatePointsAttr(arrays["points"])
        mesh.CreateFaceVertexCountsAttr(arrays["counts"])
        mesh.CreateFaceVertexIndicesAttr(arrays["indices"])
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a game mesh, not a subdivision cage
        mesh.CreateDoubleSidedAttr(False)
        mesh.CreateNormalsAttr(arrays["normals"])
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if "extent" not in arrays:
            arrays["extent"] = UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default())
        mesh.CreateExtentAttr(arrays["extent"])
        pv = UsdGeom.PrimvarsAPI(mesh)
        pv.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex).Set(arrays["colors"])
        if arrays["opacity"] is not None:
            pv.CreatePrimvar("displayOpacity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex).Set(
                arrays["opacity"])
        pv.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(arrays["st"])
        return mesh

    def _author_looks(self, stage: Usd.Stage, texture: str) -> None:
        """Materials under /Island/Looks and their bindings (overs in the layered mtl layer).

        Every look reads the texture, so the island looks the same (outlines and freshwater
        included) to consumers that follow the biome subsets and to those that ignore them; a
        biome material's own colour is its authored ``diffuseColor`` and the texture's
        ``fallback``, and its slot is where an artist plugs in a real grass or rock shader.
        """
        UsdGeom.Scope.Define(stage, LOOKS)
        textured = _textured_material(stage, TEXTURED, texture, None)
        looks = {g: _textured_material(stage, f"{LOOKS}/{self.group_prim(g)}", texture, self.group_color(g))
                 for g in self.groups}
        for prim in self.geometry.prims:
            UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(prim.path)).Bind(textured)
            for g in prim.groups:
                subset = stage.OverridePrim(f"{prim.path}/{self.group_prim(g)}")
                UsdShade.MaterialBindingAPI.Apply(subset).Bind(looks[g])
        if self.geometry.sea is not None:
            sea = UsdShade.Material.Define(stage, SEA_LOOK)
            shader = _surface(stage, sea, 0.1)
            shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(_linear(SEA_COLOR))
            shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(SEA_ALPHA))
            UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(SEA)).Bind(sea)
        water = build_water(self.island, self.options)
        if not water.is_empty:
            material = UsdShade.Material.Define(stage, WATER)
            shader = _surface(stage, material, 0.05)
            shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(_linear(WATER_COLOR))
            shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(WATER_ALPHA))
            for path, present in ((RIVERS, bool(water.curves)), (LAKES, bool((water.face_kind == 0).any()))):
                if present:
                    UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(path)).Bind(material)


#: Roughness of the terrain materials, as in the glTF (matte ground).
TERRAIN_ROUGHNESS = 1.0

_PRIMVAR_TYPES = {
    "bool": (Sdf.ValueTypeNames.BoolArray, Vt.BoolArray, np.bool_),
    "int": (Sdf.ValueTypeNames.IntArray, Vt.IntArray, np.int32),
    "float": (Sdf.ValueTypeNames.FloatArray, Vt.FloatArray, np.float32),
}


def _surface(stage: Usd.Stage, material: UsdShade.Material, roughness: float) -> UsdShade.Shader:
    shader = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("PreviewSurface"))
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return shader


def _textured_material(stage: Usd.Stage, path: str, texture: str, hex_color: str | None) -> UsdShade.Material:
    """UsdPreviewSurface whose diffuseColor reads ``texture`` through primvars:st."""
    material = UsdShade.Material.Define(stage, path)
    shader = _surface(stage, material, TERRAIN_ROUGHNESS)
    reader = UsdShade.Shader.Define(stage, f"{path}/stReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    tex = UsdShade.Shader.Define(stage, f"{path}/BiomeTexture")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    if hex_color is not None:
        color = _linear(hex_color)
        diffuse.Set(color)
        tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(color[0], color[1], color[2], 1.0))
        material.GetPrim().SetCustomDataByKey("islandkit:srgb", hex_color)
    diffuse.ConnectToSource(tex.ConnectableAPI(), "rgb")
    return material
