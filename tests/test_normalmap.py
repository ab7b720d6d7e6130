"""NAME.normal.png: the heightmap surface's normals (16-bit, OpenGL convention), its tiles, and the glTF / USD materials that read it."""
from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from PIL import Image

import exporters
import islandkit
from exporters import ExportOptions
from exporters.normalmap import (decode_normals, encode_normals, encoded_normals_of_heights, normals_of_heights,
                                 rgb16_png_bytes)
from helpers import assert_usd_valid, blender_summary, gltf_validator_report, read_accessor, read_glb

png = pytest.importorskip("png", reason="pypng (a 16-bit PNG reader independent of the writer) is not installed")


def read16(data_or_path) -> np.ndarray:
    """A 16-bit RGB PNG through pypng: (h, w, 3) uint16."""
    reader = png.Reader(bytes=data_or_path) if isinstance(data_or_path, bytes) else png.Reader(filename=str(data_or_path))
    w, h, rows, info = reader.read()
    assert info["bitdepth"] == 16 and info["planes"] == 3 and not info.get("alpha")
    return np.array([np.asarray(r, dtype=np.uint16) for r in rows]).reshape(h, w, 3)


def test_the_fused_encoding_equals_normals_then_encode(small_island):
    # What NAME.normal.png holds is computed without the float64 (h, w, 3) normals; bit for bit the same.
    from exporters.heightmap import heightmap_metres

    rng = np.random.default_rng(2)
    for heights, spacing in ((heightmap_metres(small_island, 129, ExportOptions()), 11.7),
                             (rng.normal(size=(40, 61)) * 300.0, 0.25), (np.zeros((3, 4)), 1.0)):
        np.testing.assert_array_equal(encoded_normals_of_heights(heights, spacing),
                                      encode_normals(normals_of_heights(heights, spacing)))


@pytest.mark.parametrize("degrees, towards", [(10.0, 0.0), (30.0, 90.0), (45.0, 217.0), (60.0, 300.0), (1.0, 45.0)])
def test_a_tilted_plane_decodes_to_its_angle(degrees, towards):
    """A plane rising by ``degrees`` towards compass bearing ``towards`` (0 north = up the image,
    90 east = right), through the file and an independent PNG reader."""
    n, spacing = 65, 2.0
    rows, cols = np.mgrid[0:n, 0:n].astype(np.float64) * spacing
    east, north = cols, -rows
    b = np.radians(towards)
    h = np.tan(np.radians(degrees)) * (east * np.sin(b) + north * np.cos(b))
    values = read16(rgb16_png_bytes(encode_normals(normals_of_heights(h, spacing))))
    normals = decode_normals(values)
    tilt = np.degrees(np.arccos(normals[..., 2]))
    assert np.abs(tilt - degrees).max() < 1.0
    # The normal leans downhill: away from the bearing the plane rises to (R east, G north).
    lean = np.degrees(np.arctan2(normals[..., 0], normals[..., 1])) % 360.0
    expected = (towards + 180.0) % 360.0
    assert np.abs((lean - expected + 180.0) % 360.0 - 180.0).max() < 1.0


def test_green_is_up_the_image():
    """OpenGL convention: ground falling towards the top of the image (north) has G above one half."""
    rows = np.mgrid[0:9, 0:9][0].astype(np.float64)
    values = encode_normals(normals_of_heights(rows * 1.0, 1.0))  # rising towards the bottom row
    assert (values[..., 1] > 40000).all() and (np.abs(values[..., 0].astype(int) - 32768) <= 1).all()


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(islandkit.IslandConfig().with_preset("uplift").replace(seed=3, cells=2000))


def test_png_format_writes_the_normal_map_matching_the_heightmap(island, tmp_path):
    paths = exporters.export(island, "png", tmp_path, "n", texture_size=256, heightmap_size=129)
    assert tmp_path / "n.normal.png" in paths
    values = read16(tmp_path / "n.normal.png")
    assert values.shape == (129, 129, 3)
    with Image.open(tmp_path / "n.normal.png") as im:  # Pillow opens it too (as 8-bit RGB)
        assert im.size == (129, 129) and "OpenGL" in im.text["islandkit:image"]
    # Against the 16-bit heightmap: the tilt of every interior pixel from its central differences.
    with Image.open(tmp_path / "n.height.png") as im:
        raw = np.asarray(im, dtype=np.float64)
        metres = raw * float(im.text["islandkit:metres_per_value"]) + float(im.text["islandkit:height_min_m"])
    spacing = island.canvas_size / 128.0
    dx = (metres[1:-1, 2:] - metres[1:-1, :-2]) / (2 * spacing)
    dy = (metres[2:, 1:-1] - metres[:-2, 1:-1]) / (2 * spacing)
    tilt_height = np.degrees(np.arctan(np.hypot(dx, dy)))
    tilt_normal = np.degrees(np.arccos(decode_normals(values)[1:-1, 1:-1, 2]))
    assert tilt_height.max() > 5.0
    assert np.abs(tilt_height - tilt_normal).max() < 0.5


def test_normal_map_tiles_share_their_borders(island, tmp_path):
    exporters.export(island, "png", tmp_path, "t", texture_size=256, heightmap_size=129, tiles=2)
    whole = read16(tmp_path / "t.normal.png")
    for i, j in [(0, 0), (1, 0), (0, 1), (1, 1)]:
        tile = read16(tmp_path / f"t_x{i}_y{j}.normal.png")
        assert tile.shape == (65, 65, 3)
        assert np.array_equal(tile, whole[j * 64:j * 64 + 65, i * 64:i * 64 + 65])


@pytest.mark.parametrize("style, extra", [("smooth", {}), ("terraced", {}), ("smooth", {"gltf_quantize": True}),
                                          ("terraced", {"gltf_quantize": True}), ("smooth", {"tiles": 2})])
def test_gltf_with_normal_texture_is_validator_clean(island, tmp_path, style, extra):
    (path,) = exporters.export(island, "gltf", tmp_path, "g", texture_size=256, mesh_style=style,
                               normal_texture=True, **extra)
    issues = gltf_validator_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        [(m["code"], m.get("pointer")) for m in issues["messages"]]
    doc, blob = read_glb(path)
    material = doc["materials"][0]
    image = doc["images"][doc["textures"][material["normalTexture"]["index"]]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    data = blob[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
    assert read16(data).shape == (256, 256, 3)  # at the texture's size, read with its UVs


def test_gltf_normal_texture_frame(island, tmp_path):
    """With the normal map, the top's vertex normals point up and its tangents along +X (w = +1),
    so the map's normals are the shading normals; off by default."""
    (plain,) = exporters.export(island, "gltf", tmp_path, "plain", texture_size=64)
    assert "normalTexture" not in read_glb(plain)[0]["materials"][0]
    (path,) = exporters.export(island, "gltf", tmp_path, "g", texture_size=64, mesh_style="smooth",
                               normal_texture=True)
    doc, blob = read_glb(path)
    attributes = doc["meshes"][0]["primitives"][0]["attributes"]
    normals = read_accessor(doc, blob, attributes["NORMAL"])
    tangents = read_accessor(doc, blob, attributes["TANGENT"])
    up = normals[:, 1] > 0.999
    assert up.mean() > 0.5
    assert np.allclose(tangents[up], [1.0, 0.0, 0.0, 1.0], atol=1e-6)
    assert np.allclose(np.einsum("ij,ij->i", normals, tangents[:, :3]), 0.0, atol=1e-5)


def test_gltf_separate_writes_its_own_normal_file(island, tmp_path):
    paths = exporters.export(island, "gltf", tmp_path, "s", texture_size=64, gltf_separate=True, normal_texture=True)
    assert tmp_path / "s.normalmap.png" in paths
    doc = json.loads((tmp_path / "s.gltf").read_text())
    assert {im["uri"] for im in doc["images"]} == {"s.basecolor.png", "s.normalmap.png"}
    issues = gltf_validator_report(tmp_path / "s.gltf")["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"]) == (0, 0, 0)


@pytest.mark.parametrize("layout", ["layered", "single"])
def test_usd_with_normal_texture_is_valid_and_connected(island, tmp_path, layout):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdShade

    paths = exporters.export_many(island, ["usd", "usdz"], tmp_path, "u",
                                  ExportOptions(texture_size=64, normal_texture=True, usd_layout=layout))
    root = next(p for p in paths if p.suffix in (".usda", ".usdc"))
    for path in (root, tmp_path / "u.usdz"):
        assert_usd_valid(path)
        stage = Usd.Stage.Open(str(path))
        surface = UsdShade.Shader(stage.GetPrimAtPath("/Island/Looks/Textured/PreviewSurface"))
        source = surface.GetInput("normal").GetConnectedSources()[0][0].source
        reader = UsdShade.Shader(source.GetPrim())
        assert reader.GetIdAttr().Get() == "UsdUVTexture"
        assert reader.GetInput("sourceColorSpace").Get() == "raw"
        assert tuple(reader.GetInput("scale").Get()) == (2.0, 2.0, 2.0, 1.0)
        assert tuple(reader.GetInput("bias").Get()) == (-1.0, -1.0, -1.0, 0.0)
        asset = reader.GetInput("file").Get()
        assert asset.resolvedPath or path.suffix == ".usdz", asset
    with zipfile.ZipFile(tmp_path / "u.usdz") as z:
        assert "normal.png" in z.namelist()
        assert read16(z.read("normal.png")).shape == (64, 64, 3)


def test_usd_without_the_option_has_no_normal_input(island, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdShade

    exporters.export(island, "usd", tmp_path, "u", texture_size=32)
    stage = Usd.Stage.Open(str(tmp_path / "u.usda"))
    surface = UsdShade.Shader(stage.GetPrimAtPath("/Island/Looks/Textured/PreviewSurface"))
    assert not surface.GetInput("normal")


@pytest.mark.importer
def test_blender_imports_the_normal_texture(island, tmp_path):
    (path,) = exporters.export(island, "gltf", tmp_path, "b", texture_size=128, normal_texture=True)
    summary = blender_summary(path)
    island_material = next(m for m in summary["materials"] if m["name"] == "Island")
    assert island_material["normal_image"] is not None, island_material
    assert "ShaderNodeNormalMap" in island_material["nodes"]
    image = next(im for im in summary["images"] if im["name"] == island_material["normal_image"])
    assert image["size"] == [128, 128]
    assert image["is_float"] or image["depth"] > 32, image  # read as 16 bits a channel, not 8
