"""The USD asset: layered layout, single layer and usdz; valid for every registered USD validator,
intact when referenced into another stage, relative paths only, deterministic, right way up."""
from __future__ import annotations

import os
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install usd-core)")
from pxr import Sdf, Tf, Usd, UsdGeom, UsdShade  # noqa: E402

from islandkit.biomes import BIOME_COLORS  # noqa: E402

import exporters  # noqa: E402
from exporters import ExportError  # noqa: E402
from exporters.mesh import build_mesh, build_sea_surface  # noqa: E402
from exporters import ExportOptions  # noqa: E402
from helpers import assert_usd_valid, bpy_summary, usd_asset_paths, usd_material_of, usd_referenced  # noqa: E402

NAME = "isle"
OPTS = dict(texture_size=256, sea=True, show_freshwater=True)
LAYERED = [f"{NAME}.usda", f"{NAME}/payload.usda", f"{NAME}/geo.usdc", f"{NAME}/mtl.usda", f"{NAME}/texture.png"]


# -- helpers ------------------------------------------------------------------------------------------


def export(island, folder: Path, **options) -> list[Path]:
    return exporters.export(island, options.pop("fmt", "usd"), folder, NAME, **options)


@pytest.fixture(scope="module")
def layered(small_island, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("usd_layered")
    export(small_island, folder, **OPTS)
    return folder


@pytest.fixture(scope="module")
def single(small_island, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("usd_single")
    export(small_island, folder, usd_layout="single", **OPTS)
    return folder


@pytest.fixture(scope="module")
def usdz(small_island, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("usdz")
    export(small_island, folder, fmt="usdz", **OPTS)
    return folder / f"{NAME}.usdz"


@pytest.fixture(scope="module")
def mesh(small_island):
    return build_mesh(small_island, ExportOptions(**OPTS))


# -- layout -------------------------------------------------------------------------------------------


def test_layered_asset_is_an_interface_layer_and_a_folder_of_domain_layers(layered):
    files = sorted(str(p.relative_to(layered)) for p in layered.rglob("*") if p.is_file())
    assert files == sorted(LAYERED)
    interface = Sdf.Layer.FindOrOpen(str(layered / f"{NAME}.usda"))
    assert interface.defaultPrim == "Island"
    root = interface.GetPrimAtPath("/Island")
    assert [p.assetPath for p in root.payloadList.prependedItems] == [f"./{NAME}/payload.usda"]
    assert list(root.nameChildren) == [], "the interface holds no content, only the payload"
    payload = Sdf.Layer.FindOrOpen(str(layered / NAME / "payload.usda"))
    assert list(payload.subLayerPaths) == ["./mtl.usda", "./geo.usdc"]
    assert Sdf.Layer.FindOrOpen(str(layered / NAME / "geo.usdc")).GetFileFormat().formatId == "usdc"
    mtl = Sdf.Layer.FindOrOpen(str(layered / NAME / "mtl.usda"))
    assert mtl.GetPrimAtPath("/Island/Looks/Textured") and not mtl.GetPrimAtPath("/Island/Geom/Terrain").typeName


def test_interface_records_the_asset_and_how_it_was_made(layered, small_island):
    import islandkit

    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"), Usd.Stage.LoadNone)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.HasAuthoredMetadata("upAxis") and stage.HasAuthoredMetadata("metersPerUnit")
    root = stage.GetDefaultPrim()
    assert root.GetPath() == "/Island" and root.GetTypeName() == "Xform"
    assert Usd.ModelAPI(root).GetKind() == "component"
    info = Usd.ModelAPI(root).GetAssetInfo()
    assert info["name"] == NAME and info["identifier"].path == f"./{NAME}.usda"
    assert info["version"] == islandkit.__version__
    made = stage.GetRootLayer().customLayerData["islandkit"]
    assert made["seed"] == small_island.seed and made["islandkit_version"] == islandkit.__version__
    assert made["config"] == small_island.config.to_dict()
    # bounds a pipeline can read without loading the payload
    hint = UsdGeom.ModelAPI(root).GetExtentsHint()
    assert len(hint) == 2 and hint[1][1] > 0 > hint[0][1]


def test_payload_loads_on_demand(layered, mesh):
    unloaded = Usd.Stage.Open(str(layered / f"{NAME}.usda"), Usd.Stage.LoadNone)
    assert not unloaded.GetPrimAtPath("/Island/Geom/Terrain")
    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"))
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain"))
    assert len(terrain.GetPointsAttr().Get()) == len(mesh.vertices)


@pytest.mark.parametrize("rel", [f for f in LAYERED if not f.endswith(".png")])
def test_every_layer_passes_every_registered_validator(layered, rel):
    assert_usd_valid(layered / rel)


def test_only_relative_asset_paths_that_resolve(layered, single, tmp_path):
    moved = tmp_path / "moved"
    shutil.copytree(layered, moved)  # the folder can move
    shutil.copytree(single, moved / "single")
    layers = [moved / f for f in LAYERED if not f.endswith(".png")] + [moved / "single" / f"{NAME}.usdc"]
    counts = {}
    for path in layers:
        assets = usd_asset_paths(Sdf.Layer.FindOrOpen(str(path)))
        counts[path.name] = len(assets)
        for asset in assets:
            assert asset.startswith("./"), f"{path.name}: {asset!r} is not relative"
            assert (path.parent / asset).is_file(), f"{path.name}: {asset!r} does not resolve"
        raw = path.read_bytes()
        assert str(layered).encode() not in raw and str(single).encode() not in raw
    # interface: payload + identifier; payload: 2 sublayers; mtl: one texture per material
    assert counts[f"{NAME}.usda"] == 2 and counts["payload.usda"] == 2 and counts["mtl.usda"] >= 2
    stage = Usd.Stage.Open(str(moved / f"{NAME}.usda"))
    tex = stage.GetPrimAtPath("/Island/Looks/Textured/BiomeTexture").GetAttribute("inputs:file").Get()
    assert Path(tex.resolvedPath) == (moved / NAME / "texture.png").resolve()


# -- geometry -----------------------------------------------------------------------------------------


def test_terrain_matches_the_mesh_in_memory(layered, mesh, small_island):
    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"))
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain"))
    points = np.array(terrain.GetPointsAttr().Get())
    assert points.shape == mesh.vertices.shape
    np.testing.assert_allclose(points, mesh.vertices, atol=1e-3)
    assert np.array(terrain.GetFaceVertexIndicesAttr().Get()).tolist() == mesh.faces.ravel().tolist()
    assert set(terrain.GetFaceVertexCountsAttr().Get()) == {3}
    extent = np.array(terrain.GetExtentAttr().Get())
    np.testing.assert_allclose(extent, mesh.bounds, atol=1e-3)
    bounds = UsdGeom.BBoxCache(Usd.TimeCode.Default(), ["default"]).ComputeWorldBound(terrain.GetPrim()).GetRange()
    np.testing.assert_allclose([bounds.GetMin(), bounds.GetMax()], mesh.bounds, atol=1e-3)
    assert terrain.GetSubdivisionSchemeAttr().Get() == "none"
    assert terrain.GetOrientationAttr().Get() == "rightHanded"
    pv = UsdGeom.PrimvarsAPI(terrain)
    st = pv.GetPrimvar("st")
    assert st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray and st.GetInterpolation() == "vertex"
    np.testing.assert_allclose(np.array(st.Get()), np.column_stack([mesh.uv[:, 0], 1 - mesh.uv[:, 1]]), atol=1e-6)
    color = pv.GetPrimvar("displayColor")
    assert color.GetTypeName() == Sdf.ValueTypeNames.Color3fArray and color.GetInterpolation() == "vertex"
    np.testing.assert_allclose(np.array(color.Get()), mesh.vertex_colors_linear[:, :3], atol=1e-6)
    cell = pv.GetPrimvar("cellId")
    assert cell.GetInterpolation() == "uniform" and cell.GetTypeName() == Sdf.ValueTypeNames.IntArray
    assert np.array(cell.Get()).tolist() == mesh.cell_of_face.tolist()
    on = mesh.cell_of_face >= 0
    for name, values in (("elevation", small_island.elevation), ("moisture", small_island.moisture)):
        primvar = pv.GetPrimvar(name)
        assert primvar.GetInterpolation() == "uniform" and primvar.GetTypeName() == Sdf.ValueTypeNames.FloatArray
        np.testing.assert_allclose(np.array(primvar.Get())[on], values[mesh.cell_of_face[on]], atol=1e-6)


def test_every_cell_attribute_is_a_face_primvar_and_reads_minus_one_zero_or_false_off_the_cells(layered, mesh,
                                                                                                 small_island):
    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"))
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Island/Geom/Terrain"))
    on = mesh.cell_of_face >= 0
    assert not on.all(), "the bottom cap belongs to no cell"
    cells = mesh.cell_of_face[on]
    for spec in small_island.cell_data.specs:
        values = np.array(pv.GetPrimvar(spec.name).Get())
        assert len(values) == len(mesh.faces), spec.name
        expected = small_island.cell_data[spec.name][cells]
        if spec.kind == "float":
            np.testing.assert_array_equal(values[on], expected.astype(np.float32), err_msg=spec.name)
        else:
            assert values[on].tolist() == expected.tolist(), spec.name
        # A category (biome: uint8 in memory) must not wrap to 255 on the cap: int primvars read -1.
        off = {"bool": False, "float": 0.0}.get(spec.kind, -1)
        assert set(values[~on].tolist()) == {off}, spec.name


def test_faces_are_counter_clockwise_seen_from_outside(layered, mesh):
    """USD's rightHanded orientation makes counter-clockwise faces front faces: the normal the
    winding implies must agree with the authored normals and point up on the terraces."""
    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"))
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain"))
    p = np.array(terrain.GetPointsAttr().Get(), dtype=np.float64)
    f = np.array(terrain.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    winding = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    winding /= np.linalg.norm(winding, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", winding, mesh.face_normals) > 0.99).all()
    normals = np.array(terrain.GetNormalsAttr().Get())
    assert (np.einsum("ij,ij->i", winding, normals[f[:, 0]]) > 0).mean() > 0.99
    tops = mesh.face_kind == 0
    assert (winding[tops, 1] > 0.99).all()


def test_sea_is_its_own_mesh_beside_the_terrain(layered, small_island):
    stage = Usd.Stage.Open(str(layered / f"{NAME}.usda"))
    sea = stage.GetPrimAtPath("/Island/Geom/Sea")
    assert sea.GetTypeName() == "Mesh" and sea.GetParent().GetPath() == "/Island/Geom"
    assert len(UsdGeom.Mesh(sea).GetPointsAttr().Get()) == len(build_sea_surface(small_island, ExportOptions()).vertices)
    assert usd_material_of(sea) == "/Island/Looks/Sea"
    gprims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Gprim)]
    assert all(not p.GetParent().IsA(UsdGeom.Gprim) for p in gprims)


# -- looks --------------------------------------------------------------------------------------------


def test_biome_subsets_partition_the_faces_and_carry_the_biome_materials(layered, mesh, small_island):
    stage, ref = usd_referenced(layered / f"{NAME}.usda")
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath(ref.GetPath().AppendPath("Geom/Terrain")))
    assert usd_material_of(terrain.GetPrim()).endswith("/Isle/Looks/Textured")
    subsets = UsdShade.MaterialBindingAPI(terrain).GetMaterialBindSubsets()
    assert UsdGeom.Subset.GetFamilyType(terrain, "materialBind") == "partition"
    assert UsdGeom.Subset.ValidateFamily(terrain, "face", "materialBind")[0]
    biome_names = [n.replace(" ", "_") for n in small_island.biome_names]
    seen = np.zeros(len(mesh.faces), dtype=int)
    for subset in subsets:
        faces = np.array(subset.GetIndicesAttr().Get())
        seen[faces] += 1
        name = subset.GetPrim().GetName()
        assert usd_material_of(subset.GetPrim()).endswith(f"/Isle/Looks/{name}")
        cells = mesh.cell_of_face[faces]
        if name == "base":
            assert (cells == -1).all()
        elif name == "freshwater":
            assert small_island.is_freshwater[cells].all()
        else:
            assert (small_island.biome[cells] == biome_names.index(name)).all()
    assert (seen == 1).all()
    present = set(small_island.biome[mesh.cell_of_face[mesh.cell_of_face >= 0]].tolist())
    assert len(subsets) >= len(present) - 1  # freshwater may take every cell of one biome


def test_materials_use_preview_surface_with_sdr_types_and_the_relative_texture(layered, small_island):
    stage, ref = usd_referenced(layered / f"{NAME}.usda")
    looks = stage.GetPrimAtPath(ref.GetPath().AppendChild("Looks"))
    # The land biome with the most cells: its material's colour is that biome's, linearised.
    land = small_island.biome[small_island.is_land]
    biome = small_island.biome_names[int(np.bincount(land).argmax())]
    grass = UsdShade.Shader(looks.GetChild(Tf.MakeValidIdentifier(biome)).GetChild("PreviewSurface"))
    assert grass.GetIdAttr().Get() == "UsdPreviewSurface"
    diffuse = grass.GetInput("diffuseColor")
    assert diffuse.GetTypeName() == Sdf.ValueTypeNames.Color3f
    # The authored colour is the linearised biome colour (the sRGB transfer function, IEC 61966-2-1);
    # the connection reads the texture.
    srgb = np.array([int(BIOME_COLORS[biome][k : k + 2], 16) for k in (1, 3, 5)]) / 255.0
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(diffuse.Get(), linear, atol=1e-3)
    assert grass.GetInput("roughness").GetTypeName() == Sdf.ValueTypeNames.Float
    assert grass.GetInput("metallic").GetTypeName() == Sdf.ValueTypeNames.Float
    tex = UsdShade.Shader(looks.GetChild("Textured").GetChild("BiomeTexture"))
    file = tex.GetInput("file")
    assert file.GetTypeName() == Sdf.ValueTypeNames.Asset and file.Get().path == "./texture.png"
    assert Path(file.Get().resolvedPath) == (layered / NAME / "texture.png").resolve()
    assert tex.GetInput("sourceColorSpace").Get() == "sRGB"
    (source,), _ = tex.GetInput("st").GetConnectedSources()
    assert source.sourceName == "result"
    reader = UsdShade.Shader(source.source.GetPrim())
    assert reader.GetIdAttr().Get() == "UsdPrimvarReader_float2" and reader.GetInput("varname").Get() == "st"


def test_referenced_asset_still_validates(layered, tmp_path):
    """An assembly that references the asset inherits no errors from it."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(world)
    isle = stage.DefinePrim("/World/Isle")
    isle.GetReferences().AddReference(os.path.relpath(layered / f"{NAME}.usda", tmp_path))
    stage.Save()
    assert_usd_valid(tmp_path / "shot.usda")


# -- options and other layouts ------------------------------------------------------------------------


def test_same_config_gives_the_same_bytes(small_island, layered, tmp_path):
    export(small_island, tmp_path, **OPTS)
    for rel in LAYERED:
        assert (tmp_path / rel).read_bytes() == (layered / rel).read_bytes(), rel


def test_up_axis_z_turns_the_island_without_mirroring_it(small_island, mesh, tmp_path):
    export(small_island, tmp_path, up_axis="Z", **OPTS)
    assert_usd_valid(tmp_path / f"{NAME}.usda")
    stage = Usd.Stage.Open(str(tmp_path / f"{NAME}.usda"))
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    points = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain")).GetPointsAttr().Get())
    # X follows canvas x, Y runs against canvas y (+Y is the top of the PNG), Z is the height
    canvas_y = mesh.vertices[:, 2] + small_island.canvas_size / 2
    np.testing.assert_allclose(points[:, 0], mesh.vertices[:, 0], atol=1e-3)
    np.testing.assert_allclose(points[:, 1], small_island.canvas_size / 2 - canvas_y, atol=1e-3)
    np.testing.assert_allclose(points[:, 2], mesh.vertices[:, 1], atol=1e-3)
    f = mesh.faces[mesh.face_kind == 0]
    up = np.cross(points[f[:, 1]] - points[f[:, 0]], points[f[:, 2]] - points[f[:, 0]])[:, 2]
    assert (up > 0).all(), "terrace tops must face +Z with their winding kept"
    normals = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain")).GetNormalsAttr().Get())
    assert normals[f[:, 0], 2].min() > 0.99


def test_single_layout_is_one_self_contained_layer(single, mesh):
    assert sorted(p.name for p in single.iterdir()) == [f"{NAME}.texture.png", f"{NAME}.usdc"]
    layer = Sdf.Layer.FindOrOpen(str(single / f"{NAME}.usdc"))
    assert layer.GetFileFormat().formatId == "usdc" and not layer.subLayerPaths
    assert_usd_valid(single / f"{NAME}.usdc")
    stage, ref = usd_referenced(single / f"{NAME}.usdc")
    terrain = stage.GetPrimAtPath(ref.GetPath().AppendPath("Geom/Terrain"))
    assert len(UsdGeom.Mesh(terrain).GetPointsAttr().Get()) == len(mesh.vertices)
    assert usd_material_of(terrain).endswith("/Looks/Textured")
    assert Usd.ModelAPI(stage.GetPrimAtPath(ref.GetPath())).GetKind() == "component"


def test_usdz_packs_the_asset_validly_and_repeatably(usdz, small_island, tmp_path, mesh):
    with zipfile.ZipFile(usdz) as z:
        assert z.namelist() == [f"{NAME}.usdc", "texture.png"]
        assert all(i.compress_type == zipfile.ZIP_STORED for i in z.infolist())
    assert_usd_valid(usdz)  # includes the usdz package rules (alignment, no compression, file types)
    stage, ref = usd_referenced(usdz)
    terrain = stage.GetPrimAtPath(ref.GetPath().AppendPath("Geom/Terrain"))
    assert len(UsdGeom.Mesh(terrain).GetPointsAttr().Get()) == len(mesh.vertices)
    tex = stage.GetPrimAtPath(ref.GetPath().AppendPath("Looks/Textured/BiomeTexture"))
    assert tex.GetAttribute("inputs:file").Get().resolvedPath.endswith("[texture.png]")
    export(small_island, tmp_path, fmt="usdz", **OPTS)
    assert (tmp_path / f"{NAME}.usdz").read_bytes() == usdz.read_bytes()


def test_missing_usd_core_gives_a_clear_message(monkeypatch, small_island, tmp_path):
    monkeypatch.setitem(sys.modules, "pxr", None)  # import pxr now raises ImportError
    monkeypatch.delitem(sys.modules, "exporters._usdlayers", raising=False)
    for fmt in ("usd", "usdz"):
        with pytest.raises(ExportError, match="usd-core"):
            exporters.export(small_island, fmt, tmp_path)


# -- a real importer ----------------------------------------------------------------------------------


@pytest.mark.importer
def test_blender_imports_the_island_upright_with_its_texture(small_island, tmp_path):
    export(small_island, tmp_path, texture_size=256)
    got = bpy_summary(tmp_path / f"{NAME}.usda")
    # The lakes are one flat mesh; Blender's USD importer leaves the rivers' BasisCurves out of its meshes.
    assert small_island.products.get("lakes")
    assert sorted(m["object"] for m in got["meshes"]) == ["Lakes", "Terrain"]
    lo, hi = build_mesh(small_island, ExportOptions(texture_size=256)).bounds  # +Y up
    side = small_island.canvas_size * ExportOptions().meters_per_unit
    # Blender is Z-up: the Y-up stage arrives as a square footprint on XY, height along +Z.
    np.testing.assert_allclose(got["bbox"]["dimensions"], [side, side, hi[1] - lo[1]], atol=0.01)
    np.testing.assert_allclose([got["bbox"]["min"][2], got["bbox"]["max"][2]], [lo[1], hi[1]], atol=0.01)
    (terrain,) = [m for m in got["meshes"] if m["object"] == "Terrain"]
    assert "displayColor" in terrain["color_attributes"] and terrain["uv_layers"] == ["st"]
    assert [i["size"] for i in got["images"] if i["name"] == "texture.png"] == [[256, 256]]
    materials = {m["name"]: m for m in got["materials"]}
    land = small_island.biome[small_island.is_land]
    assert Tf.MakeValidIdentifier(small_island.biome_names[int(np.bincount(land).argmax())]) in terrain["materials"]
    assert {materials[name]["base_color_image"] for name in terrain["materials"]} == {"texture.png"}


def test_smooth_style_validates_too(small_island, tmp_path):
    export(small_island, tmp_path, mesh_style="smooth", up_axis="Z", texture_size=64)
    for rel in (f"{NAME}.usda", f"{NAME}/geo.usdc", f"{NAME}/mtl.usda"):
        assert_usd_valid(tmp_path / rel)


# Name lengths give every kind of padding: 34 none (30 + 34 = 64), 32 too little for the extra
# field's header (2 bytes, so 66), 6 the common case.
@pytest.mark.parametrize("names", [("a.usdc", "texture.png"), ("n" * 29 + ".usdc", "t.png"),
                                   ("m" * 27 + ".usdc", "tex.png"), ("long_name_" * 5 + ".usdc", "texture.png")])
def test_usdz_archive_is_the_one_sdf_zip_file_writer_writes(tmp_path, names):
    """exporters.usdzip writes, byte for byte, what Sdf.ZipFileWriter writes from files dated at
    the zip epoch: stored entries, data 64-byte aligned (padding of every size, 0 and >= 4 bytes)."""
    from exporters.usdzip import write_usdz

    rng = np.random.default_rng(len(names[0]))
    files = []
    for k, name in enumerate(names):
        path = tmp_path / name
        path.write_bytes(rng.integers(0, 256, size=1000 + 997 * k, dtype=np.uint8).tobytes())
        os.utime(path, (315532800, 315532800))  # 1980-01-01 00:00 UTC
        files.append((path, name))
    ours = write_usdz(tmp_path / "ours.usdz", files)
    writer = Sdf.ZipFileWriter.CreateNew(str(tmp_path / "sdf.usdz"))
    for path, name in files:
        writer.AddFile(str(path), name)
    assert writer.Save()
    if _epoch_is_local_midnight():  # Sdf dates entries in local time; ours always 1980-01-01 00:00
        assert ours.read_bytes() == (tmp_path / "sdf.usdz").read_bytes()
    with zipfile.ZipFile(ours) as z:
        assert z.testzip() is None and [i.filename for i in z.infolist()] == list(names)
        for info, (path, _) in zip(z.infolist(), files):
            assert info.compress_type == zipfile.ZIP_STORED and z.read(info) == path.read_bytes()
            data_at = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
            assert data_at % 64 == 0
    package = Sdf.ZipFile.Open(str(ours))
    assert [package.GetFileInfo(n).dataOffset % 64 for n in names] == [0] * len(names)


def _epoch_is_local_midnight() -> bool:
    import time

    t = time.localtime(315532800)
    return (t.tm_year, t.tm_mon, t.tm_mday, t.tm_hour, t.tm_min, t.tm_sec) == (1980, 1, 1, 0, 0, 0)
