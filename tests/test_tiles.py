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

from helpers import assert_within_half_step, gltf_validator_report, read_accessor, read_glb, read_quantized_node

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


@pytest.mark.parametrize("quantize", [False, True], ids=["float", "quantized"])
def test_gltf_tiles_cover_every_face_once_and_bounds(small_island, tmp_path, quantize):
    """Every face in exactly one tile, each tile its own bounds, and the tiles welded back the
    untiled mesh. Quantized, the terrain is the shared-vertex mesh (exporters.mesh.shared), whose
    triangles are the terraced mesh's, each tile its own quantization box."""
    import exporters
    from exporters.mesh import build_mesh, weld
    from exporters.mesh.shared import build_shared_mesh
    from exporters.tiles import tile_meshes

    style = "terraced" if quantize else "smooth"
    opts = ExportOptions(**GLTF, tiles=4, gltf_quantize=quantize, mesh_style=style)
    path, = exporters.export(small_island, "gltf", tmp_path, "isl", **GLTF, tiles=4, gltf_quantize=quantize,
                             mesh_style=style)
    doc, blob = read_glb(path)
    terrain = (build_shared_mesh if quantize else build_mesh)(small_island, opts)
    parts = tile_meshes(small_island, terrain, opts)
    nodes = _tile_nodes(doc)
    assert [n["name"] for n in nodes] == [f"Tile_x{i}_y{j}" for i, j, _ in parts]
    all_v, all_f, offset = [], [], 0
    for node, (_, _, part) in zip(nodes, parts):
        if quantize:
            got = read_quantized_node(doc, blob, node)
            v, f = got["metres"], got["faces"]
            assert_within_half_step(v, part.vertices, node)  # the tile's own box: its own bounds
            assert np.array_equal(f, part.faces)
            assert np.array_equal(got["_CELL_ID"], part.cell_of_vertex)
            assert "NORMAL" not in got
        else:
            prim, = doc["meshes"][node["mesh"]]["primitives"]
            acc = doc["accessors"][prim["attributes"]["POSITION"]]
            v = read_accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
            f = read_accessor(doc, blob, prim["indices"]).astype(np.int64).reshape(-1, 3)
            assert acc["min"] == [float(x) for x in v.min(axis=0)] and acc["max"] == [float(x) for x in v.max(axis=0)]
        assert len(np.unique(f)) == len(v)  # no vertex a tile does not use
        all_v.append(v)
        all_f.append(f + offset)
        offset += len(v)
    tiled_v, tiled_f = np.concatenate(all_v), np.concatenate(all_f)
    assert len(tiled_f) == len(terrain.faces)
    whole_v = terrain.vertices.astype(np.float32).astype(np.float64)
    if not quantize:
        assert _face_set(tiled_v, tiled_f) == _face_set(whole_v, terrain.faces)
    # welded: the same vertex set and the same faces as positions, and the same solid as the
    # untiled terraced mesh (exactly: tile vertices are copies of the mesh's)
    faces = np.concatenate([p.faces_of_terrain for _, _, p in parts])
    assert np.array_equal(np.sort(faces), np.arange(len(terrain.faces)))
    v = np.concatenate([p.vertices for _, _, p in parts])
    off = np.cumsum([0] + [len(p.vertices) for _, _, p in parts])[:-1]
    f = np.concatenate([p.faces + o for (_, _, p), o in zip(parts, off)])
    unique, inverse = np.unique(v, axis=0, return_inverse=True)
    a = weld(build_mesh(small_island, opts))
    assert np.array_equal(unique, a.vertices)
    assert _face_set(unique, inverse.reshape(-1)[f]) == _face_set(a.vertices, a.faces)


def _assert_in_squares(small_island, boxes, k, up_z=False):
    """Every tile's box ``(lo, hi)`` (mesh frame, metres) lies within its square seen from above,
    give or take one cell spacing (faces go to tiles whole, by centroid, so a face on a tile line
    may reach that far across). Before the bottom cap was cut per tile, border tiles' boxes
    reached 375 m (a whole tile) past their squares."""
    s = float(small_island.canvas_size)
    step, slack = s / k, s / np.sqrt(small_island.n_cells)
    for (i, j), (lo, hi) in boxes.items():
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        # the canvas y is +Z in glTF's frame, -Y in USD's Z-up frame
        (x0, x1), (y0, y1) = (lo[0], hi[0]), ((-hi[1], -lo[1]) if up_z else (lo[2], hi[2]))
        x0, x1, y0, y1 = x0 + s / 2, x1 + s / 2, y0 + s / 2, y1 + s / 2
        assert x0 >= i * step - slack and x1 <= (i + 1) * step + slack, ((i, j), x0, x1)
        assert y0 >= j * step - slack and y1 <= (j + 1) * step + slack, ((i, j), y0, y1)


@pytest.mark.parametrize("quantize", [False, True], ids=["float", "quantized"])
def test_gltf_tile_bounds_within_their_squares(small_island, tmp_path, quantize):
    import exporters

    path, = exporters.export(small_island, "gltf", tmp_path, "isl", **GLTF, tiles=4, gltf_quantize=quantize,
                             mesh_style="terraced" if quantize else "smooth")
    doc, _ = read_glb(path)
    boxes = {}
    for node in _tile_nodes(doc):
        prim = doc["meshes"][node["mesh"]]["primitives"]
        if quantize:  # the node's box: translation +- scale
            t, sc = np.asarray(node["translation"]), np.asarray(node["scale"])
            box = (t - sc, t + sc)
        else:
            accs = [doc["accessors"][p["attributes"]["POSITION"]] for p in prim]
            box = (np.min([a["min"] for a in accs], axis=0), np.max([a["max"] for a in accs], axis=0))
        boxes[tuple(node["extras"]["tile"])] = box
    assert len(boxes) == 16
    _assert_in_squares(small_island, boxes, 4)


def test_usd_tile_bounds_within_their_squares(small_island, tmp_path):
    pytest.importorskip("pxr")
    import exporters
    from pxr import Usd, UsdGeom

    exporters.export(small_island, "usd", tmp_path, "isl", **GLTF, tiles=4, up_axis="Z", usd_layout="single")
    stage = Usd.Stage.Open(str(tmp_path / "isl.usdc"))
    boxes = {}
    for i, j in tile_indices(4):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/Island/Geom/Tiles/Tile_x{i}_y{j}"))
        boxes[(i, j)] = tuple(np.asarray(mesh.GetExtentAttr().Get()))
    _assert_in_squares(small_island, boxes, 4, up_z=True)


def test_tiled_solid_stays_closed(small_island):
    """The cap cut per tile still closes the solid (welded: watertight, one winding)."""
    from exporters.mesh import build_mesh, weld

    for k in (2, 4, 16):
        solid = weld(build_mesh(small_island, ExportOptions(**GLTF, tiles=k)))
        assert solid.is_watertight and solid.is_winding_consistent and solid.volume > 0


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
    terrain = build_mesh(small_island, ExportOptions(**GLTF, tiles=2))  # the cap cut per tile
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


# -- r16 / EXR heightmap tiles --------------------------------------------------------------------------


def _assembled(tiles, k):
    """Tiles sharing their border row and column put back together (the shared ones once)."""
    rows = [np.concatenate([tiles[i, j][:, : (None if i == k - 1 else -1)] for i in range(k)], axis=1)
            for j in range(k)]
    return np.concatenate([r[: (None if j == k - 1 else -1)] for j, r in enumerate(rows)], axis=0)


def _assert_seams_shared(tiles, k):
    for i, j in tile_indices(k):
        if i + 1 < k:
            assert np.array_equal(tiles[i, j][:, -1], tiles[i + 1, j][:, 0])
        if j + 1 < k:
            assert np.array_equal(tiles[i, j][-1, :], tiles[i, j + 1][0, :])


@pytest.mark.parametrize("k", [2, 4])
def test_r16_tiles_share_seams_and_carry_their_own_sidecar(small_island, tmp_path, k):
    import json

    from exporters import heightfiles
    from exporters.heightmap import heightmap_mapping, heightmap_metres, heightmap_values

    options = ExportOptions(**PNG, tiles=k, heightmap_format="r16")
    mapping = heightmap_mapping(small_island, options)
    values = heightmap_values(heightmap_metres(small_island, 65, options), mapping)
    files = dict(heightfiles.raw_tiles(tmp_path, "isl", ("r16",), values, mapping, small_island.canvas_size, 1.0,
                                       {"seed": 7}, k))
    side = 64 // k + 1
    assert sorted(p.name for p in files) == sorted(f"isl_x{i}_y{j}.height.{e}" for i, j in tile_indices(k)
                                                  for e in ("r16", "json"))
    tiles = {}
    for i, j in tile_indices(k):
        raw = files[tmp_path / f"isl_x{i}_y{j}.height.r16"]
        assert len(raw) == side * side * 2
        tiles[i, j] = np.frombuffer(raw, dtype="<u2").reshape(side, side)
        meta = json.loads(files[tmp_path / f"isl_x{i}_y{j}.height.json"])
        assert meta["size"] == side and meta["files"] == {"r16": f"isl_x{i}_y{j}.height.r16"}
        assert meta["unity"]["width"] == side and meta["unreal"]["resolution"] == [side, side]
        assert meta["mapping"]["metres_per_value"] == mapping["metres_per_value"]
        assert meta["ground_size_m"] == pytest.approx(float(small_island.canvas_size) / k)
        t = 64 // k
        assert meta["tile"]["rows"] == [j * t, (j + 1) * t] and meta["tile"]["columns"] == [i * t, (i + 1) * t]
        assert meta["tile"]["origin_m"] == pytest.approx([i * small_island.canvas_size / k, j * small_island.canvas_size / k])
    _assert_seams_shared(tiles, k)
    assert np.array_equal(_assembled(tiles, k), values)
    assert heightfiles.raw_tiles(tmp_path, "isl", ("r16",), values, mapping, 1.0, 1.0, {}, 1) == []


def test_exr_tiles_share_seams_and_hold_the_metres(small_island, tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    from exporters import heightfiles
    from exporters.heightmap import heightmap_mapping, heightmap_metres

    k = 4
    options = ExportOptions(**PNG, tiles=k, heightmap_format="exr")
    metres = heightmap_metres(small_island, 65, options)
    written = heightfiles.exr_tiles(tmp_path, "isl", metres, heightmap_mapping(small_island, options), {}, k)
    assert [p.name for p, _ in written] == [f"isl_x{i}_y{j}.height.exr" for i, j in tile_indices(k)]
    tiles = {}
    for i, j in tile_indices(k):
        with OpenEXR.File(str(tmp_path / f"isl_x{i}_y{j}.height.exr")) as exr:
            header = dict(exr.header())
            tiles[i, j] = exr.channels()["Y"].pixels.copy()
        assert tiles[i, j].dtype == np.float32 and tiles[i, j].shape == (17, 17)
        assert header["islandkit:tile"] == f"x={i} y={j} of {k} x {k}"
    _assert_seams_shared(tiles, k)
    assert np.array_equal(_assembled(tiles, k), metres.astype(np.float32))


def test_png_format_writes_r16_and_exr_tiles(small_island, tmp_path):
    pytest.importorskip("OpenEXR")
    paths = png_write(small_island, tmp_path, "isl", ExportOptions(**PNG, tiles=2, heightmap_format="r16,exr"))
    names = {p.name for p in paths}
    for i, j in tile_indices(2):
        assert {f"isl_x{i}_y{j}.height.r16", f"isl_x{i}_y{j}.height.exr", f"isl_x{i}_y{j}.height.json"} <= names
    whole = np.frombuffer((tmp_path / "isl.height.r16").read_bytes(), dtype="<u2").reshape(65, 65)
    tiles = {(i, j): np.frombuffer((tmp_path / f"isl_x{i}_y{j}.height.r16").read_bytes(), dtype="<u2").reshape(33, 33)
             for i, j in tile_indices(2)}
    assert np.array_equal(_assembled(tiles, 2), whole)


# -- names: the tile files count in the 255-byte check before any work ------------------------------------


def test_tile_and_heightmap_suffixes_count_in_the_name_check():
    from exporters import get_format

    png, gltf = get_format("png"), get_format("gltf")
    longest = lambda options, fmt: max(len(s) for s in options.file_suffixes(fmt))  # noqa: E731
    assert longest(ExportOptions(), png) == len(".masks0.png")
    assert longest(ExportOptions(heightmap_format="r16"), png) == len(".height.json")
    assert longest(ExportOptions(tiles=16), png) == len("_x15_y15.masks0.png")
    assert longest(ExportOptions(tiles=16, heightmap_format="png16,exr"), png) == len("_x15_y15.height.json")
    assert longest(ExportOptions(tiles=3), png) == len("_x2_y2.masks0.png")
    assert longest(ExportOptions(tiles=16), gltf) == len(".basecolor.png")  # tiles are nodes there, not files


@pytest.mark.parametrize("extra, length", [(["--tiles", "16"], 240), (["--tiles", "16", "--heightmap-format", "r16"], 236)])
def test_a_name_too_long_for_the_tile_files_is_refused_before_generating(tmp_path, capsys, extra, length):
    import time

    name = "n" * length  # fits NAME.masks0.png (and NAME.height.json), not NAME_x15_y15.masks0.png (.height.json)
    assert length + len(".height.json") <= 255
    start = time.monotonic()
    code = main(["export", "-f", "png", "--cells", "200000", *extra, "--name", name, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "255" in err, err
    assert time.monotonic() - start < 5, "refused only after generating"
    assert not (tmp_path / "o").exists()
    # the same name without tiles is fine
    assert main(["export", "-f", "png", "--cells", "100", "--lloyd", "1", "--texture-size", "32",
                 "--heightmap-size", "33", *extra[2:], "--name", name, "--out", str(tmp_path / "p"), "-q"]) == 0
