"""OBJ, STL and PLY: the elevation mesh streamed in chunks, byte for byte trimesh's exporters, read back by trimesh and by Blender."""
from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

import exporters  # noqa: E402
from exporters import ExportOptions  # noqa: E402
from exporters import texture  # noqa: E402
from exporters.mesh import BASE_COLOR, build_mesh, island_scene  # noqa: E402
from islandkit.biomes import hex_to_rgb  # noqa: E402
from helpers import blender_summary  # noqa: E402

FORMATS = ("obj", "stl", "ply")


@pytest.fixture(scope="module")
def written(small_island, tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshfiles")
    paths = exporters.export_many(small_island, FORMATS, folder, "isle", ExportOptions(texture_size=64))
    return {p.suffix[1:]: p for p in paths}


def test_the_scene_is_the_mesh_in_memory(small_island):
    options = ExportOptions(sea=True)
    scene = island_scene(small_island, options)
    assert set(scene.geometry) == {"Island", "Sea"}
    island = scene.geometry["Island"]
    mesh = build_mesh(small_island, options)
    np.testing.assert_array_equal(island.vertices, mesh.vertices)
    np.testing.assert_array_equal(island.faces, mesh.faces)
    np.testing.assert_array_equal(island.vertex_attributes["cell_id"], mesh.cell_of_vertex)


@pytest.mark.parametrize("fmt", FORMATS)
def test_trimesh_reads_back_the_same_solid(written, small_island, fmt):
    mesh = build_mesh(small_island, ExportOptions())
    loaded = trimesh.load(written[fmt], force="mesh", process=False)
    assert len(loaded.faces) == len(mesh.faces)
    np.testing.assert_allclose(loaded.bounds, mesh.bounds, atol=1e-3)
    # The same solid once coincident vertices are merged (STL stores triangles with their own corners).
    welded = loaded.copy()
    welded.merge_vertices()
    assert welded.is_watertight and welded.is_winding_consistent
    np.testing.assert_allclose(welded.volume, exporters_volume(mesh), rtol=1e-5)
    if fmt in ("obj", "ply"):
        colors = np.asarray(loaded.visual.vertex_colors)[:, :3]
        # 8-bit sRGB: each cell's palette colour (the biome texture's), the base's BASE_COLOR.
        cell = mesh.cell_of_vertex
        expected = np.where((cell >= 0)[:, None], texture.cell_colors(small_island)[np.maximum(cell, 0)],
                            np.array(hex_to_rgb(BASE_COLOR), dtype=np.uint8))
        assert len(colors) == len(expected) and (colors == expected).mean() > 0.99


def exporters_volume(mesh) -> float:
    from exporters.mesh import weld

    return float(weld(mesh).volume)


@pytest.mark.parametrize("sea,chunk_rows", [(False, None), (True, 997)])
def test_streamed_files_are_trimeshs_bytes(small_island, tmp_path, monkeypatch, sea, chunk_rows):
    """The reference: trimesh's own exporters on the same scene. 997 rows a chunk (a prime) puts
    chunk boundaries inside the vertices and the faces of both parts (terrain, then the sea)."""
    from exporters import meshfiles

    if chunk_rows is not None:
        monkeypatch.setattr(meshfiles, "CHUNK_ROWS", chunk_rows)
    options = ExportOptions(texture_size=64, sea=sea)
    paths = exporters.export_many(small_island, FORMATS, tmp_path, "isle", options)
    reference = island_scene(small_island, options).to_geometry()
    assert chunk_rows is None or len(reference.faces) > 3 * chunk_rows
    for path in paths:
        fmt = path.suffix[1:]
        expected = reference.export(file_type=fmt, **({"include_texture": False} if fmt == "obj" else {}))
        expected = expected if isinstance(expected, bytes) else expected.encode("utf-8")
        assert len(path.read_bytes()) == len(expected), path.name
        assert path.read_bytes() == expected, path.name


def test_every_mesh_format_is_byte_identical_on_a_second_export(written, small_island, tmp_path):
    again = exporters.export_many(small_island, FORMATS, tmp_path, "isle", ExportOptions(texture_size=64))
    for path in again:
        assert path.read_bytes() == written[path.suffix[1:]].read_bytes(), path.name


@pytest.mark.importer
@pytest.mark.parametrize("fmt", FORMATS)
def test_blender_imports_each_mesh_format_at_its_size(written, small_island, fmt):
    summary = blender_summary(written[fmt])
    mesh = build_mesh(small_island, ExportOptions())
    size = mesh.bounds[1] - mesh.bounds[0]
    (imported,) = summary["meshes"]
    assert imported["faces"] == len(mesh.faces)
    # Blender is Z up: glTF-style +Y up files arrive turned (OBJ, PLY, STL importers default to
    # forward -Z, up Y), so the canvas spans X and Y and the height Z.
    dims = sorted(summary["bbox"]["dimensions"])
    np.testing.assert_allclose(dims, sorted(size), rtol=1e-3)


def test_ply_header_uses_only_the_types_the_ply_format_defines(written):
    # PLY 1.0 names char..double and the sized aliases int8..float64; numpy's "int64" is neither,
    # and Blender's PLY importer fails on it.
    allowed = {"char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "float32", "float64"}
    header = written["ply"].read_bytes().split(b"end_header")[0].decode("ascii").splitlines()
    types = [word for line in header if line.startswith("property") for word in line.split()[1:-1]
             if word != "list"]
    assert types and set(types) <= allowed, types
