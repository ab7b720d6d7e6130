"""--tiles K: png tiles (seams, reassembly), glTF tile nodes (validator, faces, bounds)."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from exporters.png import write as png_write
from exporters.tiles import face_tiles, heightmap_ranges, texture_ranges, tile_indices
from islandkit.cli import main
from islandkit.formats import ExportOptions
from islandkit.options import ExportOptionError

from helpers import gltf_validator_report, read_accessor, read_glb

PNG = dict(texture_size=64, heightmap_size=65)


def _img(path):
    return np.asarray(Image.open(path))


def test_ranges():
    assert texture_ranges(64, 4) == [(0, 16), (16, 32), (32, 48), (48, 64)]
    assert heightmap_ranges(65, 4) == [(0, 17), (16, 33), (32, 49), (48, 65)]
    assert tile_indices(2) == [(0, 0), (1, 0), (0, 1), (1, 1)]


def test_tiles_option_range():
    assert ExportOptions().tiles == 1
    for bad in (0, 17, 2.0):
        with pytest.raises(ExportOptionError):
            ExportOptions(tiles=bad)


def test_default_writes_no_tiles_and_same_bytes(small_island, tmp_path):
    a = png_write(small_island, tmp_path / "a", "isl", ExportOptions(**PNG)) if (tmp_path / "a").mkdir() is None else None
    b = png_write(small_island, tmp_path / "b", "isl", ExportOptions(**PNG, tiles=1)) if (tmp_path / "b").mkdir() is None else None
    assert [p.name for p in a] == [p.name for p in b]
    assert not any("_x" in p.name for p in a)
    for p, q in zip(a, b):
        assert p.read_bytes() == q.read_bytes()


@pytest.mark.parametrize("k", [2, 4])
def test_png_tiles_partition_and_share_seams(small_island, tmp_path, k):
    paths = png_write(small_island, tmp_path, "isl", ExportOptions(**PNG, tiles=k))
    names = {p.name for p in paths}
    has_water = "isl.water.png" in names
    kinds = [".png", ".height.png", ".masks0.png", ".masks1.png"] + ([".water.png"] if has_water else [])
    for i, j in tile_indices(k):
        for s in kinds:
            assert f"isl_x{i}_y{j}{s}" in names
    t = 64 // k
    for s in [".png", ".masks0.png", ".masks1.png"] + ([".water.png"] if has_water else []):
        whole = _img(tmp_path / f"isl{s}")
        rows = [np.concatenate([_img(tmp_path / f"isl_x{i}_y{j}{s}") for i in range(k)], axis=1) for j in range(k)]
        assembled = np.concatenate(rows, axis=0)
        assert np.array_equal(assembled, whole), s
        assert _img(tmp_path / f"isl_x0_y0{s}").shape[:2] == (t, t)
    # heightmap: (N - 1) / K + 1 square, shared borders, assembled (dropping shared rows/cols) = untiled
    whole = _img(tmp_path / "isl.height.png")
    side = 64 // k + 1
    tiles = {(i, j): _img(tmp_path / f"isl_x{i}_y{j}.height.png") for i, j in tile_indices(k)}
    assert all(tile.shape == (side, side) for tile in tiles.values())
    for i, j in tile_indices(k):
        if i + 1 < k:
            assert np.array_equal(tiles[i, j][:, -1], tiles[i + 1, j][:, 0])
        if j + 1 < k:
            assert np.array_equal(tiles[i, j][-1, :], tiles[i, j + 1][0, :])
    rows = [np.concatenate([tiles[i, j][:, : (None if i == k - 1 else -1)] for i in range(k)], axis=1)
            for j in range(k)]
    assembled = np.concatenate([r[: (None if j == k - 1 else -1)] for j, r in enumerate(rows)], axis=0)
    assert np.array_equal(assembled, whole)
    info = Image.open(tmp_path / "isl_x1_y0.height.png").info
    assert info["islandkit:tile"] == f"x=1 y=0 of {k} x {k}"
    assert info["islandkit:metres_per_value"] == Image.open(tmp_path / "isl.height.png").info["islandkit:metres_per_value"]


def test_cli_refuses_sizes_tiles_do_not_divide(tmp_path, capsys):
    code = main(["export", "-f", "png", "--cells", "200", "--lloyd", "2", "--tiles", "3", "--texture-size", "48",
                 "--heightmap-size", "65", "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "heightmap_size" in err[0] and "1, 2, 4, 8, 16" in err[0]
    code = main(["export", "-f", "png", "--cells", "200", "--lloyd", "2", "--tiles", "3", "--texture-size", "64",
                 "--heightmap-size", "65", "--out", str(tmp_path / "o"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "texture_size" in err[0]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# -- glTF ---------------------------------------------------------------------------------------------

GLTF = dict(texture_size=64)


def _tile_nodes(doc):
    island = doc["nodes"][0]
    assert island["name"] == "Island" and "mesh" not in island
    return [doc["nodes"][c] for c in island["children"]]


def _face_set(vertices, faces):
    tri = np.round(np.asarray(vertices, dtype=np.float64)[np.asarray(faces)], 4)
    return sorted(map(lambda t: tuple(t.reshape(-1)), tri))


@pytest.mark.parametrize("extra", [{}, {"gltf_quantize": True, "collision": True, "sea": True}])
def test_gltf_tiles_validate(small_island, tmp_path, extra):
    import exporters

    path, = exporters.export(small_island, "gltf", tmp_path, "isl", **GLTF, tiles=3, **extra)
    report = gltf_validator_report(path)
    issues = report["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        issues["messages"][:5]
    doc, _ = read_glb(path)
    names = [n["name"] for n in _tile_nodes(doc)]
    assert names == [f"Tile_x{i}_y{j}" for i, j in tile_indices(3)]
    assert doc["scenes"][0]["nodes"][0] == 0


def test_gltf_tiles_cover_every_face_once_and_bounds(small_island, tmp_path):
    import exporters
    from exporters.mesh import build_mesh, weld

    opts = ExportOptions(**GLTF, tiles=4)
    path, = exporters.export(small_island, "gltf", tmp_path, "isl", **GLTF, tiles=4)
    doc, blob = read_glb(path)
    all_v, all_f, offset = [], [], 0
    for node in _tile_nodes(doc):
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        acc = doc["accessors"][prim["attributes"]["POSITION"]]
        v = read_accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
        f = read_accessor(doc, blob, prim["indices"]).astype(np.int64).reshape(-1, 3)
        assert acc["min"] == [float(x) for x in v.min(axis=0)] and acc["max"] == [float(x) for x in v.max(axis=0)]
        assert len(np.unique(f)) == len(v)  # no vertex a tile does not use
        all_v.append(v)
        all_f.append(f + offset)
        offset += len(v)
    terrain = build_mesh(small_island, opts)
    tiled_v, tiled_f = np.concatenate(all_v), np.concatenate(all_f)
    assert len(tiled_f) == len(terrain.faces)
    whole_v = terrain.vertices.astype(np.float32).astype(np.float64)
    assert _face_set(tiled_v, tiled_f) == _face_set(whole_v, terrain.faces)
    # welded: the same vertex set and the same faces as positions
    a = weld(terrain)
    from exporters.tiles import tile_meshes

    parts = tile_meshes(small_island, terrain, opts)
    faces = np.concatenate([p.faces_of_terrain for _, _, p in parts])
    assert np.array_equal(np.sort(faces), np.arange(len(terrain.faces)))
    v = np.concatenate([p.vertices for _, _, p in parts])
    off = np.cumsum([0] + [len(p.vertices) for _, _, p in parts])[:-1]
    f = np.concatenate([p.faces + o for (_, _, p), o in zip(parts, off)])
    unique, inverse = np.unique(v, axis=0, return_inverse=True)
    assert np.array_equal(unique, a.vertices)
    assert _face_set(unique, inverse.reshape(-1)[f]) == _face_set(a.vertices, a.faces)


def test_gltf_tiles_one_is_unchanged(small_island, tmp_path):
    import exporters

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, = exporters.export(small_island, "gltf", tmp_path / "a", "isl", **GLTF)
    b, = exporters.export(small_island, "gltf", tmp_path / "b", "isl", **GLTF, tiles=1)
    assert a.read_bytes() == b.read_bytes()


# -- USD ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("extra", [{}, {"up_axis": "Z", "usd_layout": "single", "collision": True}])
def test_usd_tiles(small_island, tmp_path, extra):
    pytest.importorskip("pxr")
    import exporters
    from exporters.mesh import build_mesh
    from helpers import assert_usd_valid, usd_material_of
    from pxr import Usd, UsdGeom

    paths = exporters.export(small_island, "usd", tmp_path, "isl", **GLTF, tiles=2, **extra)
    for p in paths:
        if p.suffix in (".usda", ".usdc"):
            assert_usd_valid(p)
    top = tmp_path / ("isl.usdc" if extra else "isl.usda")
    stage = Usd.Stage.Open(str(top))
    assert not stage.GetPrimAtPath("/Island/Geom/Terrain")
    terrain = build_mesh(small_island, ExportOptions(**GLTF))
    total, cells = 0, []
    for i, j in tile_indices(2):
        prim = stage.GetPrimAtPath(f"/Island/Geom/Tiles/Tile_x{i}_y{j}")
        mesh = UsdGeom.Mesh(prim)
        points = np.asarray(mesh.GetPointsAttr().Get())
        lo, hi = np.asarray(mesh.GetExtentAttr().Get())
        assert np.allclose(lo, points.min(axis=0)) and np.allclose(hi, points.max(axis=0))
        n = len(mesh.GetFaceVertexCountsAttr().Get())
        pv = UsdGeom.PrimvarsAPI(mesh)
        for name in ("cellId", "faceKind", "elevation", "biome"):
            assert len(pv.GetPrimvar(name).Get()) == n
        cells.extend(pv.GetPrimvar("cellId").Get())
        assert pv.GetPrimvar("st") and pv.GetPrimvar("displayColor")
        assert usd_material_of(prim) == "/Island/Looks/Textured"
        total += n
    assert total == len(terrain.faces)
    assert sorted(cells) == sorted(np.asarray(terrain.cell_of_face).tolist())


def test_tile_names_too_long_are_refused(small_island, tmp_path):
    with pytest.raises(ExportOptionError, match="255"):
        png_write(small_island, tmp_path, "n" * 240, ExportOptions(**PNG, tiles=2))
    assert not any(tmp_path.iterdir())


def test_gltf_tile_faces_lie_in_their_tile(small_island):
    from exporters.mesh import build_mesh
    from exporters.tiles import tile_meshes

    opts = ExportOptions(**GLTF, tiles=4)
    s = float(small_island.canvas_size)
    for i, j, part in tile_meshes(small_island, build_mesh(small_island, opts), opts):
        c = part.vertices[part.faces].mean(axis=1)
        x, y = c[:, 0] + s / 2, c[:, 2] + s / 2
        inner = (x > 0) & (x < s) & (y > 0) & (y < s)
        assert (np.floor(x[inner] / (s / 4)) == i).all() and (np.floor(y[inner] / (s / 4)) == j).all()


def test_tiles_the_texture_cannot_take_are_refused_before_the_island_is_generated(tmp_path, capsys):
    import time

    from islandkit.cli import main

    start = time.monotonic()
    code = main(["export", "-f", "png", "--tiles", "5", "--cells", "200000", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "tiles = 5" in err
    assert time.monotonic() - start < 5, "refused only after generating"
    assert not (tmp_path / "o").exists()
    # glTF alone has no such constraint: three tiles are fine there.
    assert main(["export", "-f", "gltf", "--tiles", "3", "--cells", "300", "--lloyd", "1", "--texture-size", "64",
                 "--out", str(tmp_path / "g"), "-q"]) == 0
