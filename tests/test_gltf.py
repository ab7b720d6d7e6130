"""glTF export: a valid, self-describing, deterministic glTF 2.0 asset that loads back as the mesh in memory."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

import islandkit  # noqa: E402
from exporters import gltf  # noqa: E402
from exporters.mesh import build_mesh, build_sea_surface  # noqa: E402
from exporters import ExportOptions  # noqa: E402
from helpers import blender_summary, godot_summary, gltf_validator_report, read_accessor, read_glb  # noqa: E402

SMALL = dict(texture_size=256)


@pytest.fixture(scope="module")
def exported(small_island, tmp_path_factory) -> dict[str, list[Path]]:
    """The small island as glb (terraced), glb (smooth, with sea) and separate .gltf (with sea)."""
    out = tmp_path_factory.mktemp("gltf")
    variants = {
        "terraced": ExportOptions(**SMALL),
        "smooth_sea": ExportOptions(**SMALL, mesh_style="smooth", sea=True),
        "separate": ExportOptions(**SMALL, sea=True, gltf_separate=True),
        "texture_only": ExportOptions(**SMALL, vertex_colors=False),
    }
    return {key: gltf.write(small_island, out, key, opts) for key, opts in variants.items()}


# -- the validator ----------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["terraced", "smooth_sea", "separate", "texture_only"])
def test_khronos_validator_reports_nothing(exported, variant):
    report = gltf_validator_report(exported[variant][0])
    issues = report["issues"]
    found = [(m["code"], m.get("pointer")) for m in issues["messages"]]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), found
    assert report["info"]["hasTextures"] is True
    # The validator read every resource (for the separate variant: the .bin and the PNG beside it).
    resources = {r["pointer"]: r for r in report["info"]["resources"]}
    assert resources["/buffers/0"]["byteLength"] > 0
    assert resources["/images/0"]["image"]["width"] == 256


# -- content ----------------------------------------------------------------------------------------


def test_glb_layout_names_and_provenance(exported, small_island):
    doc, blob = read_glb(exported["smooth_sea"][0])
    assert doc["asset"]["version"] == "2.0"
    assert doc["asset"]["generator"] == f"islandkit {islandkit.__version__}"
    extras = doc["asset"]["extras"]
    assert extras["seed"] == small_island.seed
    assert extras["config"] == small_island.config.to_dict()
    assert extras["islandkit_version"] == islandkit.__version__
    assert [n["name"] for n in doc["nodes"]] == ["Island", "Sea", "Water"]
    assert doc["scenes"][doc["scene"]]["nodes"] == [0, 1, 2]
    island_prim = doc["meshes"][doc["nodes"][0]["mesh"]]["primitives"][0]
    material = doc["materials"][island_prim["material"]]
    assert material["pbrMetallicRoughness"]["baseColorTexture"]["index"] == 0
    image = doc["images"][doc["textures"][0]["source"]]
    png = blob[doc["bufferViews"][image["bufferView"]]["byteOffset"]:][: doc["bufferViews"][image["bufferView"]]["byteLength"]]
    assert image["mimeType"] == "image/png" and png.startswith(b"\x89PNG\r\n\x1a\n")
    # COLOR_0 as FLOAT VEC4 (8-bit colours come out white in Godot 3.2), cell ids as FLOAT.
    color = doc["accessors"][island_prim["attributes"]["COLOR_0"]]
    assert (color["componentType"], color["type"]) == (5126, "VEC4")
    cell = doc["accessors"][island_prim["attributes"]["_CELL_ID"]]
    assert (cell["componentType"], cell["type"]) == (5126, "SCALAR")
    assert all("target" in v for v in doc["bufferViews"] if v is not doc["bufferViews"][image["bufferView"]])


def test_attributes_are_the_mesh_in_memory(exported, small_island):
    doc, blob = read_glb(exported["terraced"][0])
    mesh = build_mesh(small_island, ExportOptions(**SMALL))
    prim = doc["meshes"][0]["primitives"][0]
    attr = prim["attributes"]
    np.testing.assert_array_equal(read_accessor(doc, blob, attr["POSITION"]), mesh.vertices.astype(np.float32))
    np.testing.assert_array_equal(read_accessor(doc, blob, prim["indices"]).reshape(-1, 3), mesh.faces)
    np.testing.assert_array_equal(read_accessor(doc, blob, attr["_CELL_ID"]), mesh.cell_of_vertex)
    np.testing.assert_array_equal(read_accessor(doc, blob, attr["TEXCOORD_0"]), mesh.uv.astype(np.float32))
    # COLOR_0 is linear: the sRGB biome colour decoded.
    np.testing.assert_allclose(read_accessor(doc, blob, attr["COLOR_0"]), mesh.vertex_colors_linear, atol=1e-7)
    ocean = np.flatnonzero(mesh.cell_of_vertex == int(np.flatnonzero(small_island.biome == 0)[0]))[0]
    # Ocean #2b5f8a: green 0x5F = 95 is 0.1144354 in linear light (IEC 61966-2-1, worked out to 30 digits).
    assert read_accessor(doc, blob, attr["COLOR_0"])[ocean, 1] == pytest.approx(0.1144354, abs=1e-6)
    pos = doc["accessors"][attr["POSITION"]]
    np.testing.assert_array_equal(pos["min"], mesh.vertices.min(axis=0).astype(np.float32))
    np.testing.assert_array_equal(pos["max"], mesh.vertices.max(axis=0).astype(np.float32))


@pytest.mark.parametrize("variant", ["terraced", "smooth_sea", "separate"])
def test_trimesh_loads_back_the_same_geometry(exported, small_island, variant):
    opts = {"terraced": {}, "smooth_sea": {"mesh_style": "smooth"}, "separate": {}}[variant]
    mesh = build_mesh(small_island, ExportOptions(**SMALL, **opts))
    scene = trimesh.load(exported[variant][0], process=False)
    island = scene.geometry["Island"]
    assert len(island.vertices) == len(mesh.vertices) and len(island.faces) == len(mesh.faces)
    np.testing.assert_allclose(island.bounds, mesh.bounds, rtol=1e-6)
    # Standing on +Y, 1500 m square, from the base to the summit.
    np.testing.assert_allclose(island.extents[[0, 2]], [1500.0, 1500.0])
    if variant != "terraced":
        sea = scene.geometry["Sea"]
        np.testing.assert_allclose(sea.bounds, build_sea_surface(small_island, ExportOptions()).bounds)


def test_separate_files_use_relative_uris(exported):
    gltf_path, bin_path, png_path = exported["separate"]
    assert (gltf_path.suffix, bin_path.suffix, png_path.name.endswith(".basecolor.png")) == (".gltf", ".bin", True)
    doc = json.loads(gltf_path.read_text())
    assert doc["buffers"] == [{"byteLength": bin_path.stat().st_size, "uri": bin_path.name}]
    assert doc["images"][0]["uri"] == png_path.name
    assert str(gltf_path.parent) not in gltf_path.read_text()


def test_same_config_gives_identical_bytes(small_island, tmp_path):
    again = islandkit.generate(seed=7, cells=600, lloyd=10)  # the small_island fixture, regenerated
    a = gltf.write(small_island, tmp_path, "a", ExportOptions(**SMALL, sea=True))[0].read_bytes()
    b = gltf.write(again, tmp_path, "b", ExportOptions(**SMALL, sea=True))[0].read_bytes()
    assert a == b


@pytest.mark.parametrize("fixture", ["no_land_island", "all_land_island"])
def test_degenerate_islands_export_cleanly(request, fixture, tmp_path):
    island = request.getfixturevalue(fixture)
    path = gltf.write(island, tmp_path, fixture, ExportOptions(**SMALL, sea=True))[0]
    issues = gltf_validator_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0)
    assert len(trimesh.load(path, process=False).geometry["Island"].vertices) == len(
        build_mesh(island, ExportOptions()).vertices
    )


# -- real importers (optional) ----------------------------------------------------------------------

IMPORTED = {"terraced": {}, "smooth_sea": {"mesh_style": "smooth", "sea": True}}


def _expected_bounds(island, variant: str) -> np.ndarray:
    """(2, 3) glTF-frame bounds (+Y up) an importer must reproduce: a canvas_size x meters_per_unit
    square footprint, from the base to the summit of the mesh in memory."""
    opts = ExportOptions(**SMALL, **IMPORTED[variant])
    bounds = build_mesh(island, opts).bounds
    side = island.canvas_size * opts.meters_per_unit
    np.testing.assert_allclose(bounds[1, [0, 2]] - bounds[0, [0, 2]], [side, side])
    return bounds


@pytest.mark.importer
@pytest.mark.parametrize("variant", list(IMPORTED))
def test_blender_imports_it_flat_and_textured(exported, small_island, variant):
    summary = blender_summary(exported[variant][0])
    terrain = _expected_bounds(small_island, variant)
    # The scene's box holds the water too: river ribbons lie a few centimetres above their beds,
    # and on the default island's 600 coarse cells a river runs from the summit.
    doc, _ = read_glb(exported[variant][0])
    boxes = [doc["accessors"][p["attributes"]["POSITION"]] for m in doc["meshes"] for p in m["primitives"]]
    assert all(not node.get("translation") and not node.get("scale") for node in doc["nodes"])
    (lo_x, lo_y, lo_z), (hi_x, hi_y, hi_z) = np.min([b["min"] for b in boxes], axis=0), np.max([b["max"] for b in boxes], axis=0)
    np.testing.assert_allclose([lo_x, lo_z, hi_x, hi_z], terrain[:, [0, 2]].ravel(), rtol=1e-6)
    assert lo_y == pytest.approx(terrain[0, 1]) and terrain[1, 1] <= hi_y <= terrain[1, 1] + 0.5
    # Blender is Z-up: a +Y-up glTF island arrives flat on XY, base below and summit above along +Z.
    bbox = summary["bbox"]
    np.testing.assert_allclose(bbox["dimensions"], [hi_x - lo_x, hi_z - lo_z, hi_y - lo_y], rtol=1e-6)
    np.testing.assert_allclose([bbox["min"][2], bbox["max"][2]], [lo_y, hi_y], atol=1e-3)
    island = next(m for m in summary["meshes"] if m["object"] == "Island")
    assert island["color_attributes"] and island["uv_layers"]
    (material,) = [m for m in summary["materials"] if m["name"] in island["materials"]]
    (image,) = [i for i in summary["images"] if i["name"] == material["base_color_image"]]
    assert image["size"] == [256, 256]
    assert [m["object"] for m in summary["meshes"]] == (["Island", "Sea", "Water"] if variant == "smooth_sea"
                                                        else ["Island", "Water"])


@pytest.mark.importer
@pytest.mark.parametrize("variant", list(IMPORTED))
def test_godot_imports_it_upright_and_textured(exported, small_island, variant):
    summary = godot_summary(exported[variant][0])
    lo, hi = _expected_bounds(small_island, variant)
    instances = {m["name"]: m for m in summary["mesh_instances"]}
    assert sorted(instances) == (["Island", "Sea", "Water"] if variant == "smooth_sea" else ["Island", "Water"])
    island = instances["Island"]
    # Godot is +Y up like glTF: the same box, not turned.
    np.testing.assert_allclose(island["aabb_position"], lo, atol=1e-2)
    np.testing.assert_allclose(island["aabb_size"], hi - lo, rtol=1e-5)
    (surface,) = island["surfaces"]
    assert surface["albedo_texture"] == [256, 256]
    assert surface["colors"] == surface["uv"] == surface["vertices"] > 0
    assert max(surface["mean_color"]) < 0.9  # FLOAT COLOR_0 arrives as the biome colours, not white


def test_vertex_colors_can_be_left_out_so_the_texture_shows_unchanged(exported):
    with_colors, _ = read_glb(exported["terraced"][0])
    texture_only, _ = read_glb(exported["texture_only"][0])
    assert "COLOR_0" in with_colors["meshes"][0]["primitives"][0]["attributes"]
    attributes = texture_only["meshes"][0]["primitives"][0]["attributes"]
    assert "COLOR_0" not in attributes and "TEXCOORD_0" in attributes
    assert texture_only["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"] == 0


def test_gltf_document_is_one_type_for_glb_and_separate_files(small_island, tmp_path):
    opts = ExportOptions(texture_size=32)
    glb = gltf.gltf_document(small_island, opts)
    separate = gltf.gltf_document(small_island, opts, buffer_uri="a.bin", image_uri="a.png")
    assert isinstance(glb, gltf.GltfDocument) and isinstance(separate, gltf.GltfDocument)
    assert glb.embedded and not separate.embedded
    assert glb.png == separate.png and glb.png.startswith(b"\x89PNG")
    # Embedded, the texture is one more bufferView at the end of the buffer (after up to 3 bytes of padding).
    assert 0 <= len(glb.buffer) - len(separate.buffer) - len(glb.png) < 4
    assert glb.json["images"][0]["bufferView"] == len(glb.json["bufferViews"]) - 1
    assert separate.json["buffers"] == [{"byteLength": len(separate.buffer), "uri": "a.bin"}]
    path = gltf.write(small_island, tmp_path, "isle", opts)[0]
    assert path.read_bytes() == glb.glb_bytes()
