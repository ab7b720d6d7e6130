"""Authoring the USD prims: the asset interface, the terrain meshes, sea, water, collision, and the looks.

Imported only when a USD format runs (it imports pxr). Every function authors onto a stage that
:mod:`exporters._usdlayers` made, from :class:`~exporters._usdgeometry.TerrainGeometry` (the
terrain's Vt arrays, shared, not copied) and the island; the prim paths are those of
:mod:`exporters._usdgeometry`.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Kind, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt

from islandkit import provenance
from islandkit.biomes import hex_to_rgb

from ._usdgeometry import (
    COLLISION, GEOM, LAKES, LOOKS, RIVERS, SEA, SEA_LOOK, TEXTURED, TILES, WATER, WATER_GEOM, LookGroups, TerrainGeometry,
    TerrainPrim, _stage_points,
)
from .mesh.colors import srgb_to_linear
from .mesh.sea import SEA_ALPHA, SEA_COLOR
from .mesh.water import WATER_ALPHA, WATER_COLOR, build_water

__all__ = ["author_interface", "author_geometry", "author_looks", "TERRAIN_ROUGHNESS"]


def _linear(hex_color: str) -> Gf.Vec3f:
    return Gf.Vec3f(*(float(v) for v in srgb_to_linear(np.array(hex_to_rgb(hex_color)) / 255.0)))


def author_interface(root: Usd.Prim, island, name: str, identifier: str, bounds: tuple) -> None:
    """The asset's interface on the root prim: component kind, assetInfo, extents hint (``bounds``)."""
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    Usd.ModelAPI(root).SetAssetInfo({
        "name": name,
        "identifier": Sdf.AssetPath(identifier),
        "version": provenance.record(island)["islandkit_version"],
    })
    # Bounds a pipeline can read without loading the payload.
    lo, hi = bounds
    UsdGeom.ModelAPI.Apply(root).SetExtentsHint(Vt.Vec3fArray([Gf.Vec3f(*lo), Gf.Vec3f(*hi)]))
    root.SetDocumentation(f"islandkit island, seed {island.seed}")


def author_geometry(stage: Usd.Stage, island, options, geometry: TerrainGeometry, groups: LookGroups,
                    river_ribbons: bool = False) -> None:
    """Everything under ``GEOM``: the terrain prims, the sea, the water and the collision solid.

    ``river_ribbons``: rivers as a Mesh of ribbons (usdz; ARKit has no BasisCurves), not curves."""
    UsdGeom.Scope.Define(stage, GEOM)
    if getattr(options, "tiles", 1) > 1 or getattr(options, "lods", 0):
        UsdGeom.Scope.Define(stage, TILES)
    for prim in geometry.prims:
        author_terrain(stage, prim, groups)
    if geometry.sea is not None:
        author_mesh(stage, SEA, geometry.sea)
    author_water(stage, island, options, river_ribbons)
    if getattr(options, "collision", False):
        author_collision(stage, island, options, geometry.n_faces)


def author_terrain(stage: Usd.Stage, prim: TerrainPrim, groups: LookGroups) -> None:
    """The terrain (or one tile of it) with its per-face primvars and biome subsets; with LOD
    levels, the same inside each variant of the tile's variantSet "LOD" (:func:`_author_levels`)."""
    if prim.levels:
        _author_levels(stage, prim, groups)
        return
    _author_terrain_mesh(stage, prim.path, prim.arrays, prim.primvars, prim.subsets, groups)


def _author_terrain_mesh(stage: Usd.Stage, path: str, arrays: dict, primvars: tuple, subsets: tuple,
                         groups: LookGroups) -> None:
    mesh = author_mesh(stage, path, arrays)
    pv = UsdGeom.PrimvarsAPI(mesh)
    # Per-face cell attributes, every one of the island's cell_data; faces of no cell (the
    # bottom cap) read -1, 0 or false.
    for pname, vtype, values in primvars:
        pv.CreatePrimvar(pname, vtype, UsdGeom.Tokens.uniform).Set(values)
    for g, faces in subsets:
        UsdGeom.Subset.CreateGeomSubset(
            mesh, groups.prim(g), UsdGeom.Tokens.face, faces,
            UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition)
    UsdGeom.Subset.SetFamilyType(mesh, UsdShade.Tokens.materialBind, UsdGeom.Tokens.partition)


def _author_levels(stage: Usd.Stage, prim: TerrainPrim, groups: LookGroups) -> None:
    """A tile as a Mesh whose variantSet "LOD" holds every level, "LOD0" selected: each variant
    authors the whole mesh (points, faces, normals, primvars, the biome subsets), since opinions
    on the prim itself would be stronger than any variant's. Every level has the subsets of
    LOD0's groups (a level's faces fall in those groups), so the looks bind the same paths."""
    mesh = UsdGeom.Mesh.Define(stage, prim.path)
    vset = mesh.GetPrim().GetVariantSets().AddVariantSet("LOD")
    levels = ((prim.arrays, prim.primvars, prim.subsets), *prim.levels)
    for level in range(len(levels)):
        vset.AddVariant(f"LOD{level}")
    for level, (arrays, primvars, subsets) in enumerate(levels):
        vset.SetVariantSelection(f"LOD{level}")
        with vset.GetVariantEditContext():
            _author_terrain_mesh(stage, prim.path, arrays, primvars, subsets, groups)
    vset.SetVariantSelection("LOD0")


def author_collision(stage: Usd.Stage, island, options, render_triangles: int) -> None:
    """The collision solid (:mod:`exporters.mesh.collision`) as a guide-purpose Mesh that UsdPhysics
    treats as a triangle-mesh collider (``MeshCollisionAPI`` approximation ``none``)."""
    from .mesh.collision import build_collision

    # The render mesh's triangle count from the geometry: the mesh itself may be gone.
    shape = build_collision(island, options, render_triangles=render_triangles)
    mesh = UsdGeom.Mesh.Define(stage, COLLISION)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(_stage_points(shape.vertices, options.up_axis).astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(shape.faces), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(shape.faces.reshape(-1).astype(np.int32)))
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreatePurposeAttr(UsdGeom.Tokens.guide)
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim()).CreateCollisionEnabledAttr(True)
    UsdPhysics.MeshCollisionAPI.Apply(mesh.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.none)


def author_water(stage: Usd.Stage, island, options, river_ribbons: bool = False) -> None:
    """Rivers as linear BasisCurves (widths per point, metres), or with ``river_ribbons`` as one Mesh
    of the glTF's ribbons, and lakes as one flat Mesh."""
    water = build_water(island, options)
    if water.is_empty:
        return
    points = lambda v: _stage_points(v, options.up_axis)  # noqa: E731
    UsdGeom.Scope.Define(stage, WATER_GEOM)
    if water.curves and river_ribbons:
        _water_mesh(stage, RIVERS, water, water.face_kind == 1, options.up_axis)
    elif water.curves:
        curves = UsdGeom.BasisCurves.Define(stage, RIVERS)
        vertices = np.concatenate([points(c.points) for c in water.curves]).astype(np.float32)
        curves.CreateTypeAttr(UsdGeom.Tokens.linear)
        curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(vertices))
        curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(c.points) for c in water.curves]))
        widths = np.concatenate([c.widths for c in water.curves]).astype(np.float32)
        curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths))
        curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        curves.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default()))
    if (water.face_kind == 0).any():
        _water_mesh(stage, LAKES, water, water.face_kind == 0, options.up_axis)


def _water_mesh(stage: Usd.Stage, path: str, water, which: np.ndarray, up_axis: str) -> None:
    """The ``which`` (f,) bool faces of the water mesh as a Mesh prim at ``path`` (river ribbons with their normals)."""
    used, inverse = np.unique(water.faces[which], return_inverse=True)
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(_stage_points(water.vertices[used], up_axis).astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(int(which.sum()), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(inverse.reshape(-1).astype(np.int32)))
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # counter-clockwise front faces, as the glTF
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if path == RIVERS:  # lakes are flat: their normal is the faces' own; a ribbon's steps stand upright
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(_stage_points(water.normals[used], up_axis).astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))


def author_mesh(stage: Usd.Stage, path: str, arrays: dict) -> UsdGeom.Mesh:
    """A Mesh prim from the Vt arrays of :func:`~exporters._usdgeometry._mesh_arrays` (shared, not copied)."""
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


def author_looks(stage: Usd.Stage, island, options, geometry: TerrainGeometry, groups: LookGroups,
                 texture: str, normal: str | None = None) -> None:
    """Materials under /Island/Looks and their bindings (overs in the layered mtl layer).

    Every look reads the texture, so the island looks the same (outlines and freshwater
    included) to consumers that follow the biome subsets and to those that ignore them; a
    biome material's own colour is its authored ``diffuseColor`` and the texture's
    ``fallback``, and its slot is where an artist plugs in a real grass or rock shader.
    """
    UsdGeom.Scope.Define(stage, LOOKS)
    textured = _textured_material(stage, TEXTURED, texture, None, normal)
    looks = {g: _textured_material(stage, f"{LOOKS}/{groups.prim(g)}", texture, groups.color(g), normal)
             for g in groups.present}
    for prim in geometry.prims:
        UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(prim.path)).Bind(textured)
        for g in prim.groups:
            subset = stage.OverridePrim(f"{prim.path}/{groups.prim(g)}")
            UsdShade.MaterialBindingAPI.Apply(subset).Bind(looks[g])
    if geometry.sea is not None:
        sea = UsdShade.Material.Define(stage, SEA_LOOK)
        shader = _surface(stage, sea, 0.1)
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(_linear(SEA_COLOR))
        shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(SEA_ALPHA))
        UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(SEA)).Bind(sea)
    water = build_water(island, options)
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


def _surface(stage: Usd.Stage, material: UsdShade.Material, roughness: float) -> UsdShade.Shader:
    shader = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("PreviewSurface"))
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return shader


def _uv_texture(stage: Usd.Stage, path: str, file: str, colour_space: str, reader: UsdShade.Shader) -> UsdShade.Shader:
    """A UsdUVTexture at ``path`` reading ``file`` (clamped) at the ``reader``'s st, with an rgb output."""
    tex = UsdShade.Shader.Define(stage, path)
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(file))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(colour_space)
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    return tex


def _textured_material(stage: Usd.Stage, path: str, texture: str, hex_color: str | None,
                       normal: str | None = None) -> UsdShade.Material:
    """UsdPreviewSurface whose diffuseColor reads ``texture`` through primvars:st (and, with
    ``normal``, whose ``normal`` reads that normal map: raw values scaled by 2 and biased by -1
    into tangent space, as the UsdPreviewSurface spec asks)."""
    material = UsdShade.Material.Define(stage, path)
    shader = _surface(stage, material, TERRAIN_ROUGHNESS)
    reader = UsdShade.Shader.Define(stage, f"{path}/stReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    tex = _uv_texture(stage, f"{path}/BiomeTexture", texture, "sRGB", reader)
    diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
    if hex_color is not None:
        color = _linear(hex_color)
        diffuse.Set(color)
        tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(color[0], color[1], color[2], 1.0))
        material.GetPrim().SetCustomDataByKey("islandkit:srgb", hex_color)
    diffuse.ConnectToSource(tex.ConnectableAPI(), "rgb")
    if normal is not None:
        ntex = _uv_texture(stage, f"{path}/NormalTexture", normal, "raw", reader)
        ntex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2.0, 2.0, 2.0, 1.0))
        ntex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1.0, -1.0, -1.0, 0.0))
        shader.CreateInput("normal", Sdf.ValueTypeNames.Normal3f).ConnectToSource(ntex.ConnectableAPI(), "rgb")
    return material
