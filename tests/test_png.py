"""The png format: biome texture, 16-bit heightmap and biome masks, read back as an engine would."""
from __future__ import annotations

import dataclasses

import json

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree

import islandkit
from exporters import export
from exporters import heightmap, png, texture
from exporters.heights import elevation_to_metres
from exporters import ExportOptions
from exporters.texture import cell_of_pixel, cell_of_pixel_bruteforce
from islandkit.biomes import FRESHWATER_COLOR, hex_to_rgb

# The biome texture alone: rivers and lakes are painted over it unless asked not to (tests below).
# texture_blend=0: these tests check the exact texture, one colour per cell (tests/test_texture_blend.py
# checks the blended one against it).
SMALL = ExportOptions(texture_size=256, heightmap_size=129, rivers=False, texture_blend=0.0)


@pytest.fixture(scope="module")
def written(small_island, tmp_path_factory):
    folder = tmp_path_factory.mktemp("png")
    return png.write(small_island, folder, "isl", SMALL)


def _read(path) -> np.ndarray:
    return np.array(Image.open(path))


def _site_pixels(island, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of the texture pixel each site lies in."""
    col, row = np.floor(island.sites / (island.canvas_size / size)).astype(int).clip(0, size - 1).T
    return row, col


def _palette(island) -> np.ndarray:
    return np.array([hex_to_rgb(c) for c in island.biome_colors], dtype=np.uint8)


# -- files ------------------------------------------------------------------------------------------


def mask_names(island, name: str = "isl") -> list[str]:
    """The splat-map files of an island: its biomes in RGBA files of 4 channels."""
    return [f"{name}.masks{k}.png" for k in range(-(-len(island.biome_names) // 4))]


def test_write_returns_texture_heightmap_the_mask_files_normal_map_and_water_mask(written, small_island):
    assert [p.name for p in written] == ["isl.png", "isl.height.png", *mask_names(small_island), "isl.normal.png",
                                         "isl.water.png"]
    assert all(p.is_absolute() and p.is_file() for p in written)
    # The default island's Whittaker biomes need more than one RGBA file.
    assert len(mask_names(small_island)) >= 2


def test_registry_exports_the_same_files(small_island, tmp_path):
    paths = export(small_island, "png", tmp_path, name="isl", texture_size=64, heightmap_size=33)
    assert sorted(p.name for p in paths) == sorted(["isl.height.png", *mask_names(small_island), "isl.normal.png",
                                                    "isl.png", "isl.water.png"])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)


def test_every_file_records_seed_config_and_version(written, small_island):
    for path in written:
        text = Image.open(path).text
        assert text["islandkit:seed"] == str(small_island.seed)
        assert text["islandkit:version"] == islandkit.__version__
        assert json.loads(text["islandkit:config"]) == small_island.config.to_dict()


def test_two_writes_are_byte_identical(small_island, written, tmp_path):
    again = png.write(islandkit.generate(small_island.config), tmp_path, "isl", SMALL)
    for a, b in zip(written, again):
        assert a.read_bytes() == b.read_bytes(), a.name


# -- which cell a pixel shows -----------------------------------------------------------------------


@pytest.mark.parametrize("size", [16, 100, 257, 512, (200, 333)])
def test_fast_cell_of_pixel_equals_the_per_pixel_query(small_island, size):
    np.testing.assert_array_equal(cell_of_pixel(small_island, size), cell_of_pixel_bruteforce(small_island, size))


def test_fast_cell_of_pixel_is_exact_for_irregular_cells_smaller_than_pixels():
    # No Lloyd: clumped random sites, many cells far smaller than a pixel at this size.
    island = islandkit.generate(seed=11, cells=3000, lloyd=0)
    np.testing.assert_array_equal(cell_of_pixel(island, 200), cell_of_pixel_bruteforce(island, 200))


@pytest.mark.parametrize("preset", ["reference", "large"])
def test_fast_cell_of_pixel_is_exact_on_the_other_site_layouts(preset):
    # Uniform random sites (reference) and a jittered hexagonal lattice (large: many near-cocircular corners).
    island = islandkit.generate(islandkit.IslandConfig().with_preset(preset), seed=5, cells=3000, lloyd=2)
    np.testing.assert_array_equal(cell_of_pixel(island, 384), cell_of_pixel_bruteforce(island, 384))


def _lattice(n: int, canvas: float):
    """An island-like object of n x n sites on a square lattice, cells exact (islandkit.cells)."""
    from types import SimpleNamespace

    from islandkit.cells import build_topology

    spacing = canvas / n
    g = (np.arange(n) + 0.5) * spacing
    sites = np.column_stack([a.ravel() for a in np.meshgrid(g, g)])
    topo = build_topology(sites, canvas)
    return SimpleNamespace(sites=topo.sites, corners=topo.corners, polygon_offsets=topo.polygon_offsets,
                           polygon_corners=topo.polygon_corners, n_cells=len(sites), canvas_size=canvas)


def test_fast_cell_of_pixel_settles_exact_ties_as_the_kd_tree_does():
    # 20 x 20 sites 15 apart on a 300 canvas, 10 px: every pixel centre (15, 45, ...) lies on a
    # cell border in x and in y, equidistant from four sites. The rule: a tie goes to the site
    # the KD-tree query returns, so the raster still equals the per-pixel query exactly.
    lattice = _lattice(20, 300.0)
    xs, _ = texture.pixel_centres(lattice, 10)
    d, _ = cKDTree(lattice.sites).query(np.column_stack([xs, xs]), k=4)
    assert np.all(d[:, 0] == d[:, 3])  # the ties are real
    np.testing.assert_array_equal(cell_of_pixel(lattice, 10), cell_of_pixel_bruteforce(lattice, 10))
    # Centres on the x borders only (two-way ties), and none at all (odd multiples of 7.5 vs 15 k).
    for size in ((10, 40), 20, 37):
        np.testing.assert_array_equal(cell_of_pixel(lattice, size), cell_of_pixel_bruteforce(lattice, size))


def test_fast_cell_of_pixel_scans_and_queries_only_pixels_on_borders(small_island, monkeypatch):
    # The scan conversion fills the rows; the KD-tree settles only centres within about 1e-6 of
    # the canvas of a border, a tiny share of the pixels (the old per-block refinement queried
    # every block).
    from exporters import raster

    asked = []

    class CountingTree(cKDTree):
        def query(self, x, *args, **kwargs):
            asked.append(len(x))
            return super().query(x, *args, **kwargs)

    monkeypatch.setattr(raster, "cKDTree", CountingTree)
    cells = cell_of_pixel(small_island, 1024)
    monkeypatch.undo()
    assert sum(asked) < 1e-3 * cells.size
    np.testing.assert_array_equal(cells, cell_of_pixel_bruteforce(small_island, 1024))


def test_cell_raster_is_computed_once_per_export(small_island, monkeypatch):
    from exporters import raster
    from islandkit.formats import shared_work

    calls = []
    real = raster.cell_of_pixel
    monkeypatch.setattr(raster, "cell_of_pixel", lambda *a: calls.append(a) or real(*a))
    with shared_work():
        first = raster.cell_raster(small_island, 128)
        assert raster.cell_raster(small_island, 128) is first and not first.flags.writeable
        assert raster.texture_cells(small_island, ExportOptions(texture_size=128)) is first
        assert raster.cell_raster(small_island, (64, 128)).shape == (64, 128)
    assert len(calls) == 2


# -- biome texture ----------------------------------------------------------------------------------


def test_texture_shows_each_cell_in_its_biome_colour_at_its_site(written, small_island):
    texture = _read(written[0])
    assert texture.shape == (256, 256, 3) and texture.dtype == np.uint8
    row, col = _site_pixels(small_island, 256)
    expected = _palette(small_island)[small_island.biome]
    wrong = np.flatnonzero(np.any(texture[row, col] != expected, axis=1))
    # Only a cell smaller than a pixel may lose its site pixel to a neighbour.
    pixel_area = (small_island.canvas_size / 256) ** 2
    assert np.all(small_island.area[wrong] < 2 * pixel_area), wrong


def test_every_texture_pixel_is_a_biome_colour(written, small_island):
    texture = _read(written[0]).reshape(-1, 3)
    palette = _palette(small_island)
    is_biome = (texture[:, None, :] == palette[None, :, :]).all(axis=2).any(axis=1)
    assert is_biome.all()
    # Each biome takes about its share of the canvas area (pixel counting error only).
    counts = np.array([(texture == c).all(axis=1).sum() for c in palette]) / len(texture)
    area = np.bincount(small_island.biome, weights=small_island.area, minlength=len(palette))
    np.testing.assert_allclose(counts, area / area.sum(), atol=0.01)


def test_outline_darkens_only_thin_cell_borders(small_island, tmp_path):
    plain = png.write(small_island, tmp_path, "plain", SMALL)[0]
    lined = png.write(small_island, tmp_path, "lined", ExportOptions(texture_size=256, heightmap_size=33, texture_blend=0.0,
                                                                      outline=True, rivers=False))[0]
    a, b = _read(plain).astype(int), _read(lined).astype(int)
    changed = np.any(a != b, axis=2)
    assert changed.any()
    assert np.all(b[changed] < a[changed] + 1) and np.all(b[changed].sum(axis=1) < a[changed].sum(axis=1))
    cells = cell_of_pixel(small_island, 256)
    # On a border: the pixel's right or lower neighbour lies in another cell (none past the image edge).
    right_differs = np.diff(cells, axis=1, append=cells[:, -1:]) != 0
    below_differs = np.diff(cells, axis=0, append=cells[-1:, :]) != 0
    np.testing.assert_array_equal(changed, right_differs | below_differs)
    # Thin: a one-pixel line per border, a small share of the image at this cell size.
    assert changed.mean() < 0.2


def test_shallow_water_lightens_only_the_sea_near_the_coast(small_island, tmp_path):
    plain = png.write(small_island, tmp_path, "plain", SMALL)[0]
    opts = ExportOptions(texture_size=256, heightmap_size=33, texture_blend=0.0, rivers=False, shallow_water=60.0)
    shallow = png.write(small_island, tmp_path, "shallow", opts)[0]
    a, b = _read(plain).astype(int), _read(shallow).astype(int)
    cells = cell_of_pixel(small_island, 256)
    changed = np.any(a != b, axis=2)
    assert changed.any()
    # Only sea cells within 60 of a land cell's site change, and they get lighter (bluer and brighter).
    land = small_island.is_land
    d, _ = cKDTree(small_island.sites[land]).query(small_island.sites)
    near_sea = ~land & (d < 60.0)
    assert np.all(near_sea[cells[changed]])
    assert np.all(b[changed].sum(axis=1) > a[changed].sum(axis=1))
    # The band fades: the cells nearest the coast are the lightest.
    ids = np.flatnonzero(near_sea)
    colour = texture.shallow_sea(small_island, 60.0, texture.cell_colors(small_island, False))
    closest, farthest = ids[np.argmin(d[ids])], ids[np.argmax(d[ids])]
    assert int(colour[closest].sum()) > int(colour[farthest].sum())
    assert Image.open(shallow).text["islandkit:shallow_water"] == "60"
    assert "islandkit:shallow_water" not in Image.open(plain).text
    with pytest.raises(Exception, match="shallow_water"):
        ExportOptions(shallow_water=-1.0)


def test_show_freshwater_paints_exactly_the_freshwater_cells(small_island, written, tmp_path):
    assert small_island.is_freshwater.any()
    fresh = png.write(small_island, tmp_path, "fresh", ExportOptions(texture_size=256, heightmap_size=33, texture_blend=0.0,
                                                                      show_freshwater=True, rivers=False))[0]
    colour = np.array(hex_to_rgb(FRESHWATER_COLOR))
    painted = np.all(_read(fresh) == colour, axis=2)
    np.testing.assert_array_equal(painted, small_island.is_freshwater[cell_of_pixel(small_island, 256)])
    assert not np.all(_read(written[0]) == colour, axis=2).any()


# -- heightmap --------------------------------------------------------------------------------------


def test_heightmap_is_16_bit_gray_of_the_asked_size_spanning_the_range(written):
    image = Image.open(written[1])
    assert image.mode == "I;16" and image.size == (129, 129)
    raw = written[1].read_bytes()
    ihdr = raw.index(b"IHDR")
    assert raw[ihdr + 12] == 16 and raw[ihdr + 13] == 0  # bit depth 16, colour type gray
    values = np.array(image)
    # 0 is the deepest cell and 65535 the highest; pixels between sites come close to both.
    assert values.min() < 0.02 * 65535 and values.max() > 0.98 * 65535


def test_heightmap_text_records_the_mapping_to_metres(written, small_island):
    text = Image.open(written[1]).text
    lo, hi = float(text["islandkit:height_min_m"]), float(text["islandkit:height_max_m"])
    metres = elevation_to_metres(heightmap.surface_elevation(small_island), SMALL)  # the carved surface
    assert lo == metres.min() < 0 < hi == metres.max()
    # Decoded with the rule the file states (value * metres_per_value + height_min_m): 65535 is the
    # highest cell, and the sea level value is the 16-bit value nearest 0 m.
    per_value = float(text["islandkit:metres_per_value"])
    sea_level = int(text["islandkit:sea_level_value"])
    assert 65535 * per_value == pytest.approx(hi - lo)
    assert abs(sea_level * per_value + lo) <= 0.5 * per_value * (1 + 1e-9)
    mapping = heightmap.heightmap_mapping(small_island, SMALL)
    assert mapping["height_min_m"] == lo and mapping["height_max_m"] == hi
    assert mapping["sea_level_value"] == int(text["islandkit:sea_level_value"])
    assert mapping["size"] == 129 and mapping["bit_depth"] == 16


def test_heightmap_mapping_depends_on_the_cells_not_on_the_map_size(small_island):
    a = heightmap.heightmap_mapping(small_island, SMALL)
    b = heightmap.heightmap_mapping(small_island, SMALL.replace(heightmap_size=1025))
    assert {k: v for k, v in a.items() if k not in ("size", "pixel_spacing")} == {
        k: v for k, v in b.items() if k not in ("size", "pixel_spacing")}


def test_heightmap_follows_elevation_at_the_sites(small_island):
    options = ExportOptions(heightmap_size=257)
    values, mapping = heightmap.heightmap(small_island, options)
    spacing = small_island.canvas_size / 256
    col, row = np.rint(small_island.sites / spacing).astype(int).T
    decoded = values[row, col] * mapping["metres_per_value"] + mapping["height_min_m"]
    metres = elevation_to_metres(small_island.elevation, options)
    # Near its site the surface is within the slope times half a pixel diagonal of the site's height.
    assert np.median(np.abs(decoded - metres)) < 0.02 * (metres.max() - metres.min())
    ranks = lambda a: np.argsort(np.argsort(a))  # noqa: E731
    assert np.corrcoef(ranks(decoded), ranks(metres))[0, 1] > 0.99
    # Land sites read above sea level, sea sites below, away from the coast.
    clear = np.abs(small_island.elevation) > 0.15
    above = values[row, col] > mapping["sea_level_value"]
    np.testing.assert_array_equal(above[clear], small_island.is_land[clear])


def test_heightmap_is_smooth_between_sites_not_stepped_per_cell(small_island):
    size = 257
    smooth = heightmap.heightmap_metres(small_island, size, SMALL)
    axis = np.arange(size) * (small_island.canvas_size / (size - 1))
    gx, gy = np.meshgrid(axis, axis)
    _, cell = cKDTree(small_island.sites).query(np.column_stack([gx.ravel(), gy.ravel()]))
    stepped = elevation_to_metres(small_island.elevation, SMALL)[cell].reshape(size, size)

    def max_jump(h):
        return max(np.abs(np.diff(h, axis=0)).max(), np.abs(np.diff(h, axis=1)).max())

    assert max_jump(smooth) < 0.35 * max_jump(stepped)
    assert len(np.unique(smooth)) > 20 * small_island.n_cells ** 0.5


def test_heightmap_corner_pixels_are_the_canvas_corners(small_island):
    # Unity style: pixel (i, j) is canvas (j, i) * S / (N - 1), so the 65 map is every other pixel of the 129 map.
    coarse = heightmap.heightmap_metres(small_island, 65, SMALL)
    fine = heightmap.heightmap_metres(small_island, 129, SMALL)
    np.testing.assert_allclose(fine[::2, ::2], coarse, rtol=0, atol=1e-9)


# -- masks ------------------------------------------------------------------------------------------


def mask_files(written) -> list:
    return [p for p in written if ".masks" in p.name]


def test_masks_are_rgba_weights_summing_to_255_at_every_pixel(written, small_island):
    masks = [np.array(Image.open(p)) for p in mask_files(written)]
    assert all(Image.open(p).mode == "RGBA" for p in mask_files(written))
    assert all(m.shape == (256, 256, 4) and m.dtype == np.uint8 for m in masks)
    total = sum(m.astype(int).sum(axis=2) for m in masks)
    assert np.all(total == 255)
    channels = np.concatenate(masks, axis=2)
    assert np.all(channels[..., len(small_island.biome_names):] == 0)  # the channels past the last biome


def test_mask_channels_are_biomes_in_id_order(written, small_island):
    names = [*small_island.biome_names, "unused", "unused", "unused"]
    for k, path in enumerate(mask_files(written)):
        expected = " ".join(f"{c}={n}" for c, n in zip("RGBA", names[4 * k : 4 * k + 4]))
        assert Image.open(path).text["islandkit:mask_channels"] == expected
    n = len(small_island.biome_names)
    weights = np.concatenate([np.array(Image.open(p)) for p in mask_files(written)], axis=2)[..., :n]
    row, col = _site_pixels(small_island, 256)
    dominant = weights[row, col].argmax(axis=1)
    wrong = np.flatnonzero(dominant != small_island.biome)
    assert len(wrong) <= 0.01 * small_island.n_cells, wrong


def test_masks_are_one_hot_inside_a_biome_and_soft_at_its_border(written, small_island):
    n = len(small_island.biome_names)
    weights = np.concatenate([np.array(Image.open(p)) for p in mask_files(written)], axis=2)[..., :n]
    biome_px = small_island.biome[cell_of_pixel(small_island, 256)]
    same = np.ones(biome_px.shape, dtype=bool)
    padded = np.pad(biome_px, 2, mode="edge")
    for dr in range(5):
        for dc in range(5):
            same &= padded[dr : dr + 256, dc : dc + 256] == biome_px
    own = np.take_along_axis(weights, biome_px[..., None].astype(int), axis=2)[..., 0]
    assert np.all(own[same] == 255)  # all of the 5 x 5 neighbourhood in one biome
    soft = (weights > 0) & (weights < 255)
    assert soft.any() and np.all(~same[soft.any(axis=2)])  # blending happens only near biome borders


# -- degenerate islands -----------------------------------------------------------------------------


def test_all_sea_island_exports_a_flat_heightmap(no_land_island, tmp_path):
    paths = png.write(no_land_island, tmp_path, "sea", ExportOptions(texture_size=64, heightmap_size=33))
    values = np.array(Image.open(paths[1]))
    text = Image.open(paths[1]).text
    assert np.all(values == 0)
    sea_floor = float(elevation_to_metres(np.array([-1.0]), SMALL)[0])  # the deepest sea floor, elevation -1
    assert float(text["islandkit:height_min_m"]) == float(text["islandkit:height_max_m"]) == sea_floor
    assert float(text["islandkit:metres_per_value"]) == 0.0
    assert text["islandkit:sea_level_value"] == "none"  # no value of a flat map below the sea is 0 m
    assert np.all(np.array(Image.open(paths[2]))[..., 0] == 255)  # all ocean


def test_all_land_island_exports_with_sea_level_below_the_map(all_land_island, tmp_path):
    paths = png.write(all_land_island, tmp_path, "land", ExportOptions(texture_size=64, heightmap_size=33))
    values = np.array(Image.open(paths[1]))
    text = Image.open(paths[1]).text
    assert values.min() < 0.05 * 65535 and values.max() > 0.9 * 65535
    assert float(text["islandkit:height_min_m"]) > 0
    assert int(text["islandkit:sea_level_value"]) < 0
    masks = sum(np.array(Image.open(p)).astype(int).sum(axis=2) for p in paths if ".masks" in p.name)
    assert np.all(masks == 255)


def test_elevation_to_metres_scales_land_and_sea_separately():
    options = ExportOptions(height_scale=200.0, depth_scale=0.5)
    np.testing.assert_array_equal(elevation_to_metres([-1.0, -0.5, 0.0, 0.5, 1.0], options),
                                  [-100.0, -50.0, 0.0, 100.0, 200.0])


# -- the water layer ------------------------------------------------------------------------------


def test_rivers_and_lakes_are_painted_over_the_cells_and_masked_in_the_water_png(tmp_path):
    from exporters.water import LAKE_COLOR, RIVER_COLOR

    island = islandkit.generate(seed=7, cells=1500, lloyd=5, weight=0.7, relief_scale=90.0)
    assert island.rivers and island.lakes
    wet = png.write(island, tmp_path, "wet", ExportOptions(texture_size=256, heightmap_size=33, texture_blend=0.0))
    dry = png.write(island, tmp_path, "dry", ExportOptions(texture_size=256, heightmap_size=33, texture_blend=0.0,
                                                           rivers=False))
    painted, plain = _read(wet[0]), _read(dry[0])
    water = _read(next(p for p in wet if p.name.endswith(".water.png")))
    assert water.dtype == np.uint8 and water.shape == (256, 256)
    cells = cell_of_pixel(island, 256)
    lake_px = island.lake[cells] >= 0
    # Lakes: exactly the pixels of lake cells are 255 in the mask, in the lake colour on the texture
    # (where no river crosses them).
    assert lake_px.any() and np.all(water[lake_px] == 255)
    river_free_lake = lake_px & np.all(painted == np.array(hex_to_rgb(LAKE_COLOR)), axis=2)
    assert river_free_lake.sum() > 0.5 * lake_px.sum()
    # Rivers: anti-aliased (intermediate values) strokes, each pixel blended towards the river colour.
    river_px = (water > 0) & ~lake_px
    assert river_px.mean() > 0.002 and ((water > 0) & (water < 255)).any()
    full = river_px & (water == 255)
    assert np.all(painted[full] == np.array(hex_to_rgb(RIVER_COLOR)))
    dry_px = water == 0
    np.testing.assert_array_equal(painted[dry_px], plain[dry_px])  # nothing else changes
    # The pixel under every river point is wet: the strokes follow the rivers' polylines.
    points = np.concatenate([r.points for r in island.rivers])
    col, row = np.floor(points / (island.canvas_size / 256)).astype(int).clip(0, 255).T
    assert np.all(water[row, col] > 0)


def test_heightmap_carves_river_beds_and_sits_lakes_at_their_level(tmp_path):
    from exporters.heightmap import surface_elevation

    island = islandkit.generate(seed=7, cells=1500, lloyd=5, weight=0.7, relief_scale=90.0)
    bed = surface_elevation(island)
    assert np.all(bed[island.river] < island.elevation[island.river])  # carved
    for lake in island.lakes:
        np.testing.assert_array_equal(bed[lake.cells], lake.level)  # flat at the spill height
        assert np.all(lake.level >= island.elevation[lake.cells])
    off = ~island.river & (island.lake < 0)
    np.testing.assert_array_equal(bed[off], island.elevation[off])
