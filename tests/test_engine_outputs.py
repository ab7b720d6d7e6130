"""Issue 13, engine-ready outputs: heightmap RAW/EXR files and sizes, the collision mesh, compact glTF."""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

import exporters
from exporters import heightmap as hm
from exporters.png import write as png_write
from islandkit.cli import main
from islandkit.options import ExportOptionError
from islandkit.formats import ExportOptions

from helpers import REPO, assert_within_half_step, gltf_validator_report, read_accessor, read_glb, read_quantized_node

HM = dict(texture_size=32, heightmap_size=65)


# -- 1. heightmap formats and sizes ----------------------------------------------------------------


def test_r16_holds_the_png_values_little_endian(small_island, tmp_path):
    paths = png_write(small_island, tmp_path, "isl", ExportOptions(**HM, heightmap_format="png16,r16"))
    names = {p.name for p in paths}
    assert {"isl.height.png", "isl.height.r16", "isl.height.json"} <= names
    raw = (tmp_path / "isl.height.r16").read_bytes()
    assert len(raw) == 65 * 65 * 2
    png = np.asarray(Image.open(tmp_path / "isl.height.png")).astype(np.uint16)
    assert np.array_equal(np.frombuffer(raw, dtype="<u2").reshape(65, 65), png)
    meta = json.loads((tmp_path / "isl.height.json").read_text())
    mapping = hm.heightmap_mapping(small_island, ExportOptions(**HM))
    assert meta["size"] == 65 and meta["files"]["r16"] == "isl.height.r16"
    for key in ("height_min_m", "height_max_m", "metres_per_value", "sea_level_value"):
        assert meta["mapping"][key] == mapping[key]
    span = mapping["height_max_m"] - mapping["height_min_m"]
    unity = meta["unity"]
    assert (unity["depth"], unity["byte_order"], unity["width"], unity["height"]) == ("Bit 16", "Windows", 65, 65)
    assert unity["terrain_height"] == pytest.approx(span)
    assert unity["terrain_position_y"] == mapping["height_min_m"]
    assert unity["terrain_size"][0] == pytest.approx(float(small_island.canvas_size))
    # Unreal: value v lands at location_z + (v - 32768) * scale_z / 128 cm, which must be the metres.
    unreal = meta["unreal"]
    for v in (0, 32768, 65535):
        z_cm = unreal["location_z_cm"] + (v - 32768) * unreal["scale_cm"][2] / 128.0
        assert z_cm / 100.0 == pytest.approx(v * mapping["metres_per_value"] + mapping["height_min_m"], abs=1e-9)


def test_r16_alone_writes_no_png_heightmap(small_island, tmp_path):
    names = {p.name for p in png_write(small_island, tmp_path, "a", ExportOptions(**HM, heightmap_format="r16"))}
    assert "a.height.png" not in names and {"a.height.r16", "a.height.json"} <= names


def test_exr_holds_the_metres_in_float32(small_island, tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    options = ExportOptions(**HM, heightmap_format="exr")
    png_write(small_island, tmp_path, "e", options)
    with OpenEXR.File(str(tmp_path / "e.height.exr")) as exr:
        header = dict(exr.header())  # a copy: the live one empties when the file closes
        pixels = exr.channels()["Y"].pixels.copy()
    assert pixels.dtype == np.float32 and pixels.shape == (65, 65)
    expected = hm.heightmap_metres(small_island, 65, options)
    assert np.array_equal(pixels, expected.astype(np.float32))
    np.testing.assert_allclose(pixels, expected, rtol=2**-23, atol=1e-6)
    mapping = hm.heightmap_mapping(small_island, options)
    assert float(header["islandkit:height_min_m"]) == mapping["height_min_m"], sorted(header)
    assert float(header["islandkit:height_max_m"]) == mapping["height_max_m"]
    assert float(header["islandkit:metres_per_value"]) == mapping["metres_per_value"]
    assert header["islandkit:units"] == "metres above sea level"


def test_heightmap_files_are_deterministic(small_island, tmp_path):
    options = ExportOptions(**HM, heightmap_format="r16,exr,png16")
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    a = {p.name: p.read_bytes() for p in png_write(small_island, tmp_path / "a", "x", options)}
    b = {p.name: p.read_bytes() for p in png_write(small_island, tmp_path / "b", "x", options)}
    assert a == b


@pytest.mark.parametrize("size", [33, 505, 513, 1009, 4097, 8129])
def test_engine_sizes_are_accepted(size):
    assert ExportOptions(heightmap_size=size).heightmap_size == size


def test_unreal_size_grid(small_island, tmp_path):
    paths = png_write(small_island, tmp_path, "u", ExportOptions(texture_size=32, heightmap_size=505,
                                                                 heightmap_format="r16"))
    assert (tmp_path / "u.height.r16").stat().st_size == 505 * 505 * 2
    assert json.loads((tmp_path / "u.height.json").read_text())["unreal"]["resolution"] == [505, 505]
    assert len(paths) >= 3


@pytest.mark.parametrize("size", [32, 500, 1000, 1025 + 2, 8193, 16385])
def test_sizes_no_engine_takes_are_refused(size, tmp_path, capsys):
    with pytest.raises(ExportOptionError, match="505, 1009, 2017, 4033, 8129"):
        ExportOptions(heightmap_size=size)
    code = main(["export", "-f", "png", "--cells", "64", "--lloyd", "1", "--heightmap-size", str(size),
                 "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and f"heightmap_size = {size}" in err and "4097" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", ["tiff", "", "r16,", "png16,raw"])
def test_unknown_heightmap_formats_are_refused(value, tmp_path, capsys):
    code = main(["export", "-f", "png", "--cells", "64", "--lloyd", "1", "--heightmap-format", value,
                 "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "heightmap_format" in err and "png16, r16, exr" in err


def test_heightmap_format_list_is_normalised():
    assert ExportOptions(heightmap_format="R16, exr,r16").heightmap_format == "r16,exr"


def test_cli_writes_the_chosen_heightmap_files(tmp_path, capsys):
    assert main(["export", "-f", "png", "--cells", "200", "--lloyd", "1", "--texture-size", "32",
                 "--heightmap-size", "33", "--heightmap-format", "r16,png16", "--out", str(tmp_path),
                 "--name", "c", "-q"]) == 0
    printed = capsys.readouterr().out.split()
    assert {"c.height.r16", "c.height.json", "c.height.png"} <= {p.rsplit("/", 1)[-1] for p in printed}


def test_heightmap_format_is_repeatable(tmp_path, capsys):
    """--heightmap-format may be given once per format (or as a comma list, or both)."""
    assert main(["export", "-f", "png", "--cells", "200", "--lloyd", "1", "--texture-size", "32",
                 "--heightmap-size", "33", "--heightmap-format", "r16", "--heightmap-format", "exr",
                 "--out", str(tmp_path / "a"), "--name", "r", "-q"]) == 0
    written = {p.rsplit("/", 1)[-1] for p in capsys.readouterr().out.split()}
    assert {"r.height.r16", "r.height.exr", "r.height.json"} <= written and "r.height.png" not in written
    assert json.loads((tmp_path / "a" / "r.height.json").read_text())["files"] == {
        "r16": "r.height.r16", "exr": "r.height.exr"}
    assert main(["export", "-f", "png", "--cells", "200", "--lloyd", "1", "--texture-size", "32",
                 "--heightmap-size", "33", "--heightmap-format", "png16,r16", "--heightmap-format", "exr",
                 "--out", str(tmp_path / "b"), "--name", "r", "-q"]) == 0
    written = {p.rsplit("/", 1)[-1] for p in capsys.readouterr().out.split()}
    assert {"r.height.png", "r.height.r16", "r.height.exr", "r.height.json"} <= written


def test_a_bad_repeated_heightmap_format_is_refused_before_any_work(tmp_path, capsys):
    code = main(["export", "-f", "png", "--cells", "200000", "--heightmap-format", "r16", "--heightmap-format",
                 "tiff", "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "'r16,tiff'" in err and "png16, r16, exr" in err
    assert not (tmp_path / "o").exists()


# -- 2. collision mesh -----------------------------------------------------------------------------

COLLIDE = dict(texture_size=32, collision=True)


def test_collision_mesh_is_a_closed_solid_within_budget(small_island):
    import trimesh

    from exporters.mesh.collision import build_collision, triangle_count
    from exporters.mesh import build_mesh

    render = len(build_mesh(small_island, ExportOptions()).faces)
    for budget, options in ((render // 8, ExportOptions()), (500, ExportOptions(collision_triangles=500)),
                            (14, ExportOptions(collision_triangles=1))):
        shape = build_collision(small_island, options)
        assert len(shape.faces) == triangle_count(shape.side) <= max(budget, 14)
        assert triangle_count(shape.side + 1) > budget or shape.side == 2
        solid = trimesh.Trimesh(shape.vertices, shape.faces, process=False)
        assert solid.is_watertight and solid.is_winding_consistent and solid.volume > 0
    # the surface follows the heightmap: its highest point is the heightmap's at that grid
    top = shape.vertices[: shape.side**2, 1]
    assert top.max() == hm.heightmap_metres(small_island, shape.side, ExportOptions()).max()


def test_collision_gltf_is_valid_and_has_the_colonly_node(small_island, tmp_path):
    from exporters.mesh.collision import build_collision

    path = exporters.export(small_island, "gltf", tmp_path, "c", **COLLIDE)[0]
    report = gltf_validator_report(path)["issues"]
    assert (report["numErrors"], report["numWarnings"], report["numInfos"], report["numHints"]) == (0, 0, 0, 0), report
    doc, _ = read_glb(path)
    node = next(n for n in doc["nodes"] if n["name"] == "IslandCollision-colonly")
    assert doc["nodes"].index(node) in doc["scenes"][0]["nodes"]
    prim = doc["meshes"][node["mesh"]]["primitives"][0]
    assert set(prim["attributes"]) == {"POSITION"} and "material" not in prim
    shape = build_collision(small_island, ExportOptions(**COLLIDE))
    assert doc["accessors"][prim["indices"]]["count"] == 3 * len(shape.faces)


def test_without_collision_the_gltf_is_unchanged(small_island, tmp_path):
    plain = exporters.export(small_island, "gltf", tmp_path / "a", "p", texture_size=32)[0].read_bytes()
    off = exporters.export(small_island, "gltf", tmp_path / "b", "p", texture_size=32, collision=False)[0].read_bytes()
    assert plain == off and b"colonly" not in plain


@pytest.mark.parametrize("extra", [{}, {"usd_layout": "single", "up_axis": "Z"}])
def test_collision_usd_prim_is_a_guide_physics_collider(small_island, tmp_path, extra):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdPhysics

    from helpers import usd_validate

    paths = exporters.export(small_island, "usd", tmp_path, "u", **COLLIDE, **extra)
    root = paths[0]
    for p in paths:
        if p.suffix in (".usda", ".usdc"):
            assert usd_validate(p) == ([], []), p
    stage = Usd.Stage.Open(str(root))
    prim = stage.GetPrimAtPath("/Island/Geom/Collision")
    assert prim.IsA(UsdGeom.Mesh)
    assert prim.HasAPI(UsdPhysics.CollisionAPI) and prim.HasAPI(UsdPhysics.MeshCollisionAPI)
    assert UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() == UsdPhysics.Tokens.none
    assert UsdGeom.Imageable(prim).ComputePurpose() == UsdGeom.Tokens.guide
    up = 2 if extra.get("up_axis") == "Z" else 1
    extent = UsdGeom.Mesh(prim).GetExtentAttr().Get()
    terrain = UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Terrain")).GetExtentAttr().Get()
    for k in range(3):
        if k != up:  # the same ground, the same base
            assert extent[0][k] == pytest.approx(terrain[0][k]) and extent[1][k] == pytest.approx(terrain[1][k])
    assert extent[0][up] == pytest.approx(terrain[0][up])


def test_collision_usdz_is_valid(small_island, tmp_path):
    pytest.importorskip("pxr")
    from helpers import usd_validate

    path = exporters.export(small_island, "usdz", tmp_path, "z", **COLLIDE)[0]
    assert usd_validate(path) == ([], [])


@pytest.mark.importer
def test_godot_makes_a_static_body_with_a_collision_shape(small_island, tmp_path):
    from exporters.mesh.collision import build_collision
    from helpers import godot_summary

    path = exporters.export(small_island, "gltf", tmp_path, "g", **COLLIDE)[0]
    summary = godot_summary(path)
    assert summary["import_errors"] == []
    bodies = summary["static_bodies"]
    assert len(bodies) == 1 and len(bodies[0]["collision_shapes"]) == 1
    # the importer strips "-colonly" and names the body after the rest: a stable, documented name,
    # not "Island2" (what "IslandCollision-colonly" became, "Island" being the render mesh's node)
    assert bodies[0]["name"] == "IslandCollision"
    shape = bodies[0]["collision_shapes"][0]
    assert shape["shape"] == "ConcavePolygonShape"
    assert shape["faces"] == len(build_collision(small_island, ExportOptions(**COLLIDE)).faces)
    # the collider replaces the node's visual mesh: only the island (and water) are drawn
    assert "IslandCollision-colonly" not in {m["name"] for m in summary["mesh_instances"]}
    assert "Island" in {m["name"] for m in summary["mesh_instances"]}


# -- 3. compact glTF (KHR_mesh_quantization) -------------------------------------------------------


@pytest.mark.parametrize("extra", [{"mesh_style": "terraced"}, {"sea": True, "mesh_style": "smooth", "collision": True}],
                         ids=["terraced", "smooth_sea_collision"])
def test_quantized_gltf_is_valid_and_decodes_to_the_mesh(small_island, tmp_path, extra):
    from exporters.mesh import build_mesh
    from exporters.mesh.shared import build_shared_mesh

    path = exporters.export(small_island, "gltf", tmp_path, "q", texture_size=32, gltf_quantize=True, **extra)[0]
    report = gltf_validator_report(path)["issues"]
    assert (report["numErrors"], report["numWarnings"], report["numInfos"], report["numHints"]) == (0, 0, 0, 0), report
    doc, blob = read_glb(path)
    assert doc["extensionsUsed"] == doc["extensionsRequired"] == ["KHR_mesh_quantization"]
    island = doc["nodes"][0]
    terraced = extra["mesh_style"] == "terraced"
    # Terraced: the shared-vertex mesh (exporters.mesh.shared), whose triangles are the terraced
    # mesh's (tests/test_sharedmesh.py); smooth: the mesh as it is.
    mesh = (build_shared_mesh if terraced else build_mesh)(small_island, ExportOptions(**extra))
    got = read_quantized_node(doc, blob, island)
    assert_within_half_step(got["metres"], mesh.vertices, island)
    assert np.array_equal(got["faces"], mesh.faces)
    assert [kind for _, kind in got["pieces"]] == [5123]  # under 65535 vertices: 16-bit indices
    assert np.array_equal(got["_CELL_ID"], mesh.cell_of_vertex)
    np.testing.assert_allclose(got["COLOR_0"], mesh.vertex_colors_linear, atol=0.5 / 65535 + 1e-7)
    np.testing.assert_allclose(got["TEXCOORD_0"], mesh.uv, atol=0.5 / 65535 + 1e-12)
    attrs = {k: doc["accessors"][v] for k, v in doc["meshes"][0]["primitives"][0]["attributes"].items()}
    if terraced:
        # No NORMAL: glTF readers MUST compute flat normals then (Meshes, Overview), exactly the
        # terraced mesh's, and without it tops and walls can share their vertices.
        assert "NORMAL" not in attrs
    else:
        assert (attrs["NORMAL"]["componentType"], attrs["NORMAL"]["normalized"]) == (5120, True)
        assert doc["bufferViews"][attrs["NORMAL"]["bufferView"]]["byteStride"] == 4
    assert (attrs["TEXCOORD_0"]["componentType"], attrs["TEXCOORD_0"]["normalized"]) == (5123, True)
    assert (attrs["COLOR_0"]["componentType"], attrs["COLOR_0"]["normalized"]) == (5123, True)
    assert attrs["_CELL_ID"]["componentType"] == 5126


@pytest.fixture(scope="module", params=["reference", "uplift"])
def island_for_size(request):
    """The reference island at 600 cells and the default one at 3000: at 600 cells every coarse land
    cell of the default island is a river (cells of 23,000 m² against a 3,000 m² channel head), and
    uncompressed river ribbons would dominate a file that is about the terrain's encoding."""
    import islandkit

    cells = 600 if request.param == "reference" else 3000
    return islandkit.generate(islandkit.IslandConfig().with_preset(request.param), seed=7, cells=cells, lloyd=10)


def test_quantized_gltf_meets_the_size_target_and_is_deterministic(island_for_size, tmp_path):
    """The issue's target, at the test island's scale: with tiles and collision at most 40 % of the
    plain file (README: 32.7 % at 1,000,000 cells)."""
    small_island = island_for_size
    terraced = {"mesh_style": "terraced"}  # the target is the terraced solid's (shared vertices)
    plain = exporters.export(small_island, "gltf", tmp_path / "p", "x", texture_size=32, **terraced)[0].stat().st_size
    a = exporters.export(small_island, "gltf", tmp_path / "a", "x", texture_size=32, gltf_quantize=True, **terraced)[0]
    b = exporters.export(small_island, "gltf", tmp_path / "b", "x", texture_size=32, gltf_quantize=True, **terraced)[0]
    assert a.read_bytes() == b.read_bytes()
    assert a.stat().st_size < 0.35 * plain  # 24 bytes a shared vertex (12 a cell) against 52 (20 a cell)
    tiled = exporters.export(small_island, "gltf", tmp_path / "t", "x", texture_size=32, gltf_quantize=True, tiles=4,
                             collision=True, **terraced)[0]
    assert tiled.stat().st_size <= 0.40 * plain


@pytest.fixture(scope="module")
def medium_island():
    """20,000 cells: a quantized terrain of about 240,000 shared vertices, more than 16-bit indices reach."""
    import islandkit

    return islandkit.generate(islandkit.IslandConfig().with_preset("large").replace(cells=20000, seed=3))


def test_a_big_quantized_mesh_is_cut_into_16_bit_primitives_of_whole_cells(medium_island, tmp_path):
    from exporters.gltf import INDEX16_VERTICES
    from exporters.mesh.shared import build_shared_mesh

    path = exporters.export(medium_island, "gltf", tmp_path, "m", texture_size=64, gltf_quantize=True,
                            mesh_style="terraced")[0]
    report = gltf_validator_report(path)["issues"]
    assert (report["numErrors"], report["numWarnings"], report["numInfos"], report["numHints"]) == (0, 0, 0, 0), report
    doc, blob = read_glb(path)
    mesh = build_shared_mesh(medium_island, ExportOptions(mesh_style="terraced"))
    assert len(mesh.vertices) > 3 * INDEX16_VERTICES
    prims = doc["meshes"][0]["primitives"]
    assert len(prims) == len(mesh.vertices) // INDEX16_VERTICES + 1  # pieces of whole cells, nearly full
    cells_seen = set()
    for prim in prims:
        index = read_accessor(doc, blob, prim["indices"])
        count = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
        assert doc["accessors"][prim["indices"]]["componentType"] == 5123
        assert count <= INDEX16_VERTICES and index.max() == count - 1 and len(np.unique(index)) == count
        cells = set(np.unique(read_accessor(doc, blob, prim["attributes"]["_CELL_ID"])).tolist())
        assert not cells & cells_seen  # no cell split between primitives: no vertex written twice
        cells_seen |= cells
    got = read_quantized_node(doc, blob, doc["nodes"][0])
    assert np.array_equal(got["faces"], mesh.faces)
    assert_within_half_step(got["metres"], mesh.vertices, doc["nodes"][0])


def test_quantized_separate_gltf_is_valid(small_island, tmp_path):
    path = exporters.export(small_island, "gltf", tmp_path, "s", texture_size=32, gltf_quantize=True,
                            gltf_separate=True)[0]
    report = gltf_validator_report(path)["issues"]
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), report


@pytest.mark.importer
def test_blender_imports_the_quantized_gltf_at_the_right_size(small_island, tmp_path):
    """Blender 3.4 reads KHR_mesh_quantization: the same box, the same triangles, textured, with
    the shared vertices kept (one Blender vertex each) and, with no NORMAL in the file, every face
    shaded flat, as glTF asks of readers; tiled, the tiles are the island's triangles (with the
    bottom cap cut per tile: exporters.mesh.terrain._tile_cap)."""
    from exporters.mesh.shared import build_shared_mesh
    from helpers import blender_summaries

    terraced = {"mesh_style": "terraced"}
    plain = exporters.export(small_island, "gltf", tmp_path / "p", "x", texture_size=32, **terraced)[0]
    quant = exporters.export(small_island, "gltf", tmp_path / "q", "x", texture_size=32, gltf_quantize=True,
                             **terraced)[0]
    tiled = exporters.export(small_island, "gltf", tmp_path / "t", "x", texture_size=32, gltf_quantize=True,
                             tiles=2, collision=True, **terraced)[0]
    a, b, t = blender_summaries(plain, quant, tiled)
    for summary in (b, t):
        np.testing.assert_allclose(summary["bbox"]["dimensions"], a["bbox"]["dimensions"], rtol=1e-3)
        np.testing.assert_allclose(summary["bbox"]["min"], a["bbox"]["min"], atol=1e-3 * 1500)
    assert [m["object"] for m in b["meshes"]] == [m["object"] for m in a["meshes"]]
    island = next(m for m in b["meshes"] if m["object"] == "Island")
    plain_island = next(m for m in a["meshes"] if m["object"] == "Island")
    assert island["uv_layers"] and island["color_attributes"]
    assert island["faces"] == plain_island["faces"]
    assert (island["vertices"] == len(build_shared_mesh(small_island, ExportOptions(**terraced)).vertices)
            < plain_island["vertices"])
    assert island["smooth_faces"] == 0
    (material,) = [m for m in b["materials"] if m["name"] in island["materials"]]
    assert material["base_color_image"] is not None
    tiles = [m for m in t["meshes"] if m["object"].startswith("Tile_")]
    tiled_faces = len(build_shared_mesh(small_island, ExportOptions(**terraced, tiles=2)).faces)
    assert len(tiles) == 4 and sum(m["faces"] for m in tiles) == tiled_faces
    # the cap: each of the 4 pieces fans over its border edges plus the two to the inner grid point
    assert tiled_faces - plain_island["faces"] == 8
    assert all(m["smooth_faces"] == 0 and m["uv_layers"] for m in tiles)


# -- 4. --target profiles --------------------------------------------------------------------------


def _cli_export(tmp_path, *extra):
    return main(["export", "-f", "png", "-f", "gltf", "--cells", "200", "--lloyd", "1", "--texture-size", "32",
                 "--out", str(tmp_path), "--name", "t", *extra])


def test_target_unity_sets_its_defaults_and_says_so(tmp_path, capsys):
    assert _cli_export(tmp_path, "--target", "unity", "--heightmap-size", "65") == 0
    err = capsys.readouterr().err
    assert "--target unity:" in err and "heightmap_format=r16" in err and "collision=True" in err
    assert "heightmap_size" not in err.split("--target unity:")[1].splitlines()[0]  # given explicitly
    assert (tmp_path / "t.height.r16").stat().st_size == 65 * 65 * 2
    assert not (tmp_path / "t.height.png").exists()
    doc, _ = read_glb(tmp_path / "t.glb")
    # Plain, normal-carrying glTF: glTFast may smooth a primitive without normals (README, Unity).
    assert "extensionsRequired" not in doc
    assert "NORMAL" in doc["meshes"][0]["primitives"][0]["attributes"]
    assert "COLOR_0" not in doc["meshes"][0]["primitives"][0]["attributes"]
    assert any(n["name"] == "IslandCollision-colonly" for n in doc["nodes"])


def test_explicit_flags_override_the_target(tmp_path, capsys):
    assert _cli_export(tmp_path, "--target", "unreal", "--heightmap-format", "exr", "--heightmap-size", "33") == 0
    assert (tmp_path / "t.height.exr").exists() and not (tmp_path / "t.height.r16").exists()
    assert "heightmap_format" not in capsys.readouterr().err


def test_target_godot_writes_what_godot_3_reads(tmp_path, capsys):
    assert _cli_export(tmp_path, "--target", "godot", "--heightmap-size", "33", "-q") == 0
    assert capsys.readouterr().err == ""
    doc, _ = read_glb(tmp_path / "t.glb")
    assert "extensionsRequired" not in doc  # Godot 3.2 reads no KHR_mesh_quantization
    assert any(n["name"] == "IslandCollision-colonly" for n in doc["nodes"])
    assert (tmp_path / "t.height.png").exists() and (tmp_path / "t.height.r16").exists()


def test_unknown_target_is_refused(tmp_path, capsys):
    assert _cli_export(tmp_path, "--target", "xbox") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "xbox" in err and "unity" in err


@pytest.mark.importer
def test_godot_3_misreads_quantized_positions_so_its_target_leaves_them_off(small_island, tmp_path):
    """What the README says of Godot 3.2 and KHR_mesh_quantization: it ignores ``normalized`` on
    positions, so the island comes in 32767 times too large (if a fixed Godot passes, update both)."""
    from helpers import godot_summary

    path = exporters.export(small_island, "gltf", tmp_path, "q", texture_size=32, gltf_quantize=True)[0]
    island = next(m for m in godot_summary(path)["mesh_instances"] if m["name"] == "Island")
    assert island["aabb_size"][0] == pytest.approx(float(small_island.canvas_size) * 32767, rel=1e-3)
