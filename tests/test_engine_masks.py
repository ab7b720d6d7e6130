"""Issue 21 items 2, 3 and 7: terrain and water masks, per-layer weightmaps, the half-float EXR heightmap, the STL print base."""
from __future__ import annotations

import json
import shutil
import struct
import subprocess

import numpy as np
import pytest
from PIL import Image
from scipy.interpolate import LinearNDInterpolator

from exporters.heightmap import heightmap_axis
from exporters.terrainmasks import MASKS, MIN_TAN_SLOPE
from islandkit.cells import covering_points
from islandkit.cli import main
from islandkit.formats import export, export_many, export_options

SIZE = 129  # heightmap side: 2 tiles of 65
HEIGHTS = dict(height_scale=150.0, depth_scale=0.25)


def _png(path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image).astype(np.float64), dict(image.text)


def _decoded(path) -> np.ndarray:
    values, text = _png(path)
    return values * float(text["islandkit:scale"]) + float(text["islandkit:offset"])


@pytest.fixture(scope="module")
def written(small_island, tmp_path_factory):
    """masks (PNG and float EXR), layers and the region list of the session's small island, untiled and in 2 x 2 tiles."""
    out = tmp_path_factory.mktemp("masks")
    options = export_options(["masks", "layers", "json"], heightmap_size=SIZE, tiles=2, heightmap_format="png16,exr",
                             **HEIGHTS)
    export_many(small_island, ["masks", "layers", "json"], out, "m", options)
    return out


# -- masks -------------------------------------------------------------------------------------------


def _oracle_from_regions(regions: dict) -> dict[str, np.ndarray]:
    """Drainage area and wetness from the region list alone, by walking every cell down its ``downslope``."""
    cells = regions["regions"]
    n = len(cells)
    area = np.array([c["area"] for c in cells], dtype=np.float64)
    down = np.array([c["downslope"] for c in cells], dtype=np.int64)
    sites = np.array([c["site"] for c in cells], dtype=np.float64)
    carved = np.array([c["carved_elevation"] for c in cells], dtype=np.float64)
    metres = np.where(carved > 0, carved, carved * HEIGHTS["depth_scale"]) * HEIGHTS["height_scale"]
    drainage = area.copy()
    for i in range(n):  # every cell adds its own area to each cell below it
        j = down[i]
        while j >= 0:
            drainage[j] += area[i]
            j = down[j]
    tan = np.full(n, MIN_TAN_SLOPE)
    has = down >= 0
    run = np.hypot(*(sites[has] - sites[down[has]]).T)
    tan[has] = np.maximum((metres[has] - metres[down[has]]) / run, MIN_TAN_SLOPE)
    return {"flow": np.log10(drainage), "wetness": np.log(drainage / np.sqrt(area) / tan), "sites": sites}


def test_flow_and_wetness_agree_with_the_region_list(small_island, written):
    regions = json.loads((written / "m.regions.json").read_text())
    oracle = _oracle_from_regions(regions)
    canvas = float(small_island.canvas_size)
    points, source = covering_points(oracle["sites"], canvas)
    axis = heightmap_axis(canvas, SIZE)
    gx, gy = np.meshgrid(axis, axis)
    # Away from the border the triangles are the sites' own Delaunay triangles, whatever the mirrors.
    spacing = canvas / np.sqrt(small_island.n_cells)
    inner = (np.minimum(gx, canvas - gx) > 3 * spacing) & (np.minimum(gy, canvas - gy) > 3 * spacing)
    for name, tolerance in (("flow", 1e-3), ("wetness", 2e-2)):  # the region list rounds areas and heights
        per_cell = oracle[name]
        expected = LinearNDInterpolator(points, np.concatenate([per_cell, per_cell[source]]))(gx, gy)
        png = _decoded(written / f"m.mask.{name}.png")
        assert np.abs(png - expected)[inner].max() < tolerance, name
        # At the pixel nearest each site the mask is (about) the cell's own value.
        near = np.rint(oracle["sites"] / (canvas / (SIZE - 1))).astype(int)
        at_sites = png[near[:, 1], near[:, 0]]
        assert np.corrcoef(at_sites, per_cell)[0, 1] > 0.9, name


def test_png_masks_decode_to_the_exr_quantities_within_half_a_step(written):
    OpenEXR = pytest.importorskip("OpenEXR")
    meta = json.loads((written / "m.masks.json").read_text())
    assert list(meta["masks"]) == [m.name for m in MASKS]
    for name, info in meta["masks"].items():
        with OpenEXR.File(str(written / info["files"]["exr"])) as exr:
            exact = exr.channels()["Y"].pixels.astype(np.float64)
        png = _decoded(written / info["files"]["png16"])
        step = info["png16"]["scale"]
        assert np.abs(png - exact).max() <= 0.5 * step + 1e-6 * max(1.0, abs(info["max"])), name
        assert exact.shape == (SIZE, SIZE) and info["min"] == pytest.approx(exact.min(), abs=1e-4)


def test_mask_tiles_share_their_borders_and_cut_the_untiled_mask(written):
    meta = json.loads((written / "m.masks.json").read_text())
    assert meta["tile_count"] == 2 and len(meta["tiles"]) == 4
    for name in ("flow", "slope", "river_distance"):
        whole, _ = _png(written / f"m.mask.{name}.png")
        tiles = {(t["x"], t["y"]): _png(written / t["files"][name])[0] for t in meta["tiles"]}
        for t in meta["tiles"]:
            (r0, r1), (c0, c1) = t["rows"], t["columns"]
            assert np.array_equal(tiles[t["x"], t["y"]], whole[r0 : r1 + 1, c0 : c1 + 1])
        assert np.array_equal(tiles[0, 0][:, -1], tiles[1, 0][:, 0])  # the shared column
        assert np.array_equal(tiles[0, 0][-1, :], tiles[0, 1][0, :])  # the shared row


def test_slope_of_a_plane_is_its_angle(small_island, tmp_path):
    canvas = float(small_island.canvas_size)
    x, y = np.asarray(small_island.sites).T
    plane = 0.05 + 0.3 * x / canvas + 0.2 * y / canvas  # above 0 everywhere: metres are 150 x this
    tilted = small_island.replace_data(carved_elevation=plane)
    export(tilted, "masks", tmp_path, "p", heightmap_size=SIZE, heightmap_format="png16,exr", **HEIGHTS)
    gradient = np.hypot(0.3, 0.2) * HEIGHTS["height_scale"] / canvas
    angle = np.degrees(np.arctan(gradient))
    axis = heightmap_axis(canvas, SIZE)
    band = 3 * canvas / np.sqrt(small_island.n_cells)  # the mirrored sites flatten the border band
    inner = (np.minimum(axis, canvas - axis) > band)
    inner = inner[:, None] & inner[None, :]
    png = _decoded(tmp_path / "p.mask.slope.png")
    assert np.abs(png[inner] - angle).max() <= 0.5 * 90.0 / 65535 + 1e-9
    OpenEXR = pytest.importorskip("OpenEXR")
    with OpenEXR.File(str(tmp_path / "p.mask.slope.exr")) as exr:
        exact = exr.channels()["Y"].pixels.astype(np.float64)
    assert np.abs(exact[inner] - angle).max() < 1e-4
    assert angle > 1.0 and exact.max() <= 90.0  # a real angle, not a flat map


def test_erosion_and_deposition_are_the_model_s_depths(small_island):
    from exporters.terrainmasks import cell_deposition, cell_erosion
    from exporters.heights import HeightOptions

    heights = HeightOptions(**HEIGHTS)
    erosion, deposition = cell_erosion(small_island, heights), cell_deposition(small_island, heights)
    river, lake = np.asarray(small_island.river), np.asarray(small_island.lake) >= 0
    assert erosion[river].max() > 0 and np.all(erosion[~river] == 0)  # carved beds only (no erosion passes)
    assert np.all(erosion[lake] == 0) and np.all(deposition[lake] == 0) and np.all(deposition >= 0)
    change = (small_island.carved_elevation - small_island.elevation) * heights.height_scale
    dry = np.asarray(small_island.is_land) & ~lake
    assert np.allclose(deposition[dry] - erosion[dry], change[dry])


def test_the_erosion_stage_records_what_it_removed():
    import islandkit
    from exporters.heights import HeightOptions
    from exporters.terrainmasks import cell_erosion

    config = islandkit.IslandConfig().with_preset("natural")
    before = islandkit.generate(config, seed=3, cells=400, lloyd=2, erosion_passes=0)
    after = islandkit.generate(config, seed=3, cells=400, lloyd=2, erosion_passes=4)
    depth = after.products["erosion_depth"]
    assert "erosion_depth" not in before.products
    assert np.allclose(depth, before.elevation - after.elevation, atol=1e-12) and depth.max() > 0.01
    heights = HeightOptions(**HEIGHTS)
    assert np.all(cell_erosion(after, heights) >= depth * heights.height_scale - 1e-12)


# -- layers ------------------------------------------------------------------------------------------


def test_layers_sum_to_255_and_report_constant_layers_per_tile(small_island, written):
    meta = json.loads((written / "m.layers.json").read_text())
    whole = {layer["name"]: _png(written / f"m.layer.{layer['name']}.png")[0] for layer in meta["layers"]}
    assert set(whole) == set(meta["map"]["layers"]) and len(whole) >= 3
    assert np.all(sum(whole.values()) == 255)
    assert {small_island.biome_names[layer["biome_id"]] for layer in meta["layers"]} == \
           {small_island.biome_names[b] for b in np.unique(small_island.biome)}
    constant_seen = 0
    for tile in meta["tiles"]:
        (r0, r1), (c0, c1) = tile["rows"], tile["columns"]
        files = {name: _png(written / path)[0] for name, path in tile["files"].items()}
        assert set(files) == set(tile["layers"])
        assert np.all(sum(files.values()) == 255)
        for name, layer in whole.items():
            part = layer[r0 : r1 + 1, c0 : c1 + 1]
            if name in files:
                assert np.array_equal(files[name], part)
            else:
                assert not part.any()  # a layer with no file is absent from the tile
        for name, image in files.items():
            if image.min() == image.max():
                assert tile["constant"][name] == int(image.min())
                constant_seen += 1
            else:
                assert name not in tile["constant"]
    assert constant_seen == sum(len(t["constant"]) for t in meta["tiles"])


def test_a_one_biome_tile_reports_its_layer_constant(small_island, tmp_path):
    export(small_island, "layers", tmp_path, "c", heightmap_size=SIZE, tiles=8)
    meta = json.loads((tmp_path / "c.layers.json").read_text())
    corner = next(t for t in meta["tiles"] if (t["x"], t["y"]) == (0, 0))  # open sea at the canvas corner
    assert corner["layers"] == ["ocean"] and corner["constant"] == {"ocean": 255}


# -- heights and print -------------------------------------------------------------------------------


def _exr_channel_types(path) -> dict[str, int]:
    """The EXR header's ``channels`` attribute, parsed from the bytes (OpenEXR 2.0 file layout):
    channel name -> pixel type (0 UINT, 1 HALF, 2 FLOAT)."""
    data = path.read_bytes()
    assert data[:4] == b"\x76\x2f\x31\x01"
    pos = 8
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end]
        kind_end = data.index(b"\0", end + 1)
        size = struct.unpack("<i", data[kind_end + 1 : kind_end + 5])[0]
        value = data[kind_end + 5 : kind_end + 5 + size]
        if name == b"channels":
            out, at = {}, 0
            while value[at] != 0:
                stop = value.index(b"\0", at)
                out[value[at:stop].decode()] = struct.unpack("<i", value[stop + 1 : stop + 5])[0]
                at = stop + 1 + 16
            return out
        pos = kind_end + 5 + size
    raise AssertionError("no channels attribute")


def test_exr16_heightmap_is_one_half_float_channel_of_metres(small_island, tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    export(small_island, "png", tmp_path / "h", "h", heightmap_format="exr16", heightmap_size=65, texture_size=32)
    export(small_island, "png", tmp_path / "f", "f", heightmap_format="exr", heightmap_size=65, texture_size=32)
    half, full = tmp_path / "h" / "h.height.exr", tmp_path / "f" / "f.height.exr"
    assert _exr_channel_types(half) == {"Y": 1} and _exr_channel_types(full) == {"Y": 2}
    with OpenEXR.File(str(half)) as exr:
        values = exr.channels()["Y"].pixels.copy()
    with OpenEXR.File(str(full)) as exr:
        metres = exr.channels()["Y"].pixels.copy()
    assert values.dtype == np.float16 and values.shape == (65, 65)
    assert np.array_equal(values, metres.astype(np.float16))
    assert json.loads((tmp_path / "h" / "h.height.json").read_text())["files"] == {"exr16": "h.height.exr"}
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("blender is not on PATH: the second reader of the half-float EXR")
    script = tmp_path / "read.py"
    script.write_text("import bpy, sys\nimg = bpy.data.images.load(sys.argv[-1])\n"
                      "print('PIXELS', img.size[0], img.size[1], ' '.join(repr(v) for v in list(img.pixels)[0::4]))\n")
    run = subprocess.run([blender, "-b", "--factory-startup", "--python", str(script), "--", str(half)],
                         capture_output=True, text=True, timeout=300)
    assert "PIXELS" in run.stdout, run.stderr[-2000:]
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("PIXELS"))
    _, w, h, *pixels = line.split()
    read = np.array(pixels, dtype=np.float64).reshape(int(h), int(w))[::-1]  # Blender's rows go bottom-up
    assert np.array_equal(read, values.astype(np.float64))


def test_exr_and_exr16_together_are_refused(tmp_path, capsys):
    code = main(["export", "-f", "png", "--cells", "100", "--lloyd", "1", "--heightmap-format", "exr,exr16",
                 "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "choose one" in err and not any(tmp_path.iterdir())


@pytest.mark.parametrize("style", ["smooth", "terraced"])
def test_print_base_makes_a_watertight_solid_on_a_flat_base(small_island, tmp_path, style):
    trimesh = pytest.importorskip("trimesh")
    export(small_island, "stl", tmp_path, "p", print_base=4.0, mesh_style=style, **HEIGHTS)
    mesh = trimesh.load(tmp_path / "p.stl")
    assert mesh.is_watertight and mesh.is_volume and mesh.volume > 0
    y = mesh.vertices[:, 1]
    bottom = y.min()
    on_base = np.isclose(y, bottom, rtol=0, atol=1e-4)
    # The base is flat: every face touching it lies in it or is a vertical skirt; the bottom faces look down.
    flat = on_base[mesh.faces].all(axis=1)
    assert flat.sum() >= 3 and np.allclose(mesh.face_normals[flat], [0, -1, 0], atol=1e-6)
    lowest_surface = np.unique(y[~on_base]).min()
    metres = np.where(small_island.elevation > 0, small_island.elevation,
                      small_island.elevation * HEIGHTS["depth_scale"]) * HEIGHTS["height_scale"]
    assert lowest_surface == pytest.approx(metres.min(), abs=1e-4)
    assert lowest_surface - bottom == pytest.approx(4.0, abs=1e-4)


def test_print_base_with_the_sea_surface_is_refused(tmp_path, capsys):
    code = main(["export", "-f", "stl", "--cells", "100", "--lloyd", "1", "--print-base", "3", "--sea",
                 "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "print_base" in err and not any(tmp_path.iterdir())


# -- every door: the command, batch, the formats list ------------------------------------------------


def test_export_and_batch_write_masks_layers_and_the_print_stl(tmp_path, capsys):
    common = ["-f", "masks", "-f", "layers", "-f", "stl", "--cells", "200", "--lloyd", "1", "--heightmap-size", "33",
              "--heightmap-format", "exr16", "--tiles", "2", "--print-base", "2"]
    assert main(["export", *common, "--out", str(tmp_path / "e"), "--name", "i"]) == 0
    names = {p.name for p in (tmp_path / "e").iterdir()}
    assert {"i.mask.flow.exr", "i.mask.lake.exr", "i_x1_y1.mask.wetness.exr", "i.masks.json", "i.layers.json",
            "i.layer.ocean.png", "i_x0_y0.layer.ocean.png", "i.stl"} <= names
    assert not any(n.endswith(".mask.flow.png") for n in names)  # exr16 alone: EXR masks only
    assert main(["batch", "--seeds", "1", *common, "--out", str(tmp_path / "b"), "-q"]) == 0
    written = {p.name for p in (tmp_path / "b").rglob("*") if p.is_file()}
    assert sum(n.endswith(".masks.json") for n in written) == 1 and sum(n.endswith(".layers.json") for n in written) == 1
    capsys.readouterr()
    assert main(["formats"]) == 0
    listing = capsys.readouterr().out
    assert "masks:" in listing and "layers:" in listing and "--print-base" in listing
