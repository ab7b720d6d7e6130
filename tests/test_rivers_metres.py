"""Specification of rivers and lakes in metres (islandkit.hydrology; the default island's, off in the reference preset):

* channel heads by drainage area (``channel_area``, m2) and widths from discharge
  (``width_coefficient`` x Q^``width_exponent``, Q in m3/s) give the same rivers at any cell count;
* river polylines (``meander_amplitude`` > 0) bend finer than a cell, end on the shore edge at the
  mouth or exactly on a point of the river they join, and stay among their own cells;
* lakes by area (``min_lake_area``) and catchment (``lake_catchment_ratio``), and carved river
  beds that never climb (``monotone_beds``);
* with every metre setting at 0 (the reference preset) the output is the seed's, cell-counted.
"""
from __future__ import annotations

import dataclasses

import functools
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree

import exporters
import islandkit
from helpers import file_content
from islandkit import hydrology as hy
from islandkit.metrics import drainage_area, flow_forest, sinuosity, uphill_steps

SAMPLES = Path(__file__).resolve().parents[1] / "samples"

#: What a terrain preset in metres would switch on (the values the report suggests).
METRES = dict(channel_area=5000.0, width_coefficient=8.0, meander_amplitude=1.5, min_lake_area=1000.0,
              lake_catchment_ratio=6.0, monotone_beds=True)
HEIGHT_SCALE = 150.0  # the exporters' default metres per elevation unit
#: The reference preset: the seed's island, its rivers and lakes counted in cells (the default island's are in metres).
REFERENCE = islandkit.IslandConfig().with_preset("reference")


def cell_counted(**settings) -> "hy.HydrologyConfig":
    """The reference preset's hydrology settings with ``settings`` changed."""
    return dataclasses.replace(REFERENCE.hydrology, **settings)


@functools.lru_cache(maxsize=None)
def natural(cells: int, seed: int = 1, metres: bool = True):
    config = islandkit.IslandConfig().with_preset("natural").replace(seed=seed, cells=cells, **(METRES if metres else {}))
    return islandkit.generate(config)


@functools.lru_cache(maxsize=None)
def plain(seed: int = 3, cells: int = 2000):
    return islandkit.generate(REFERENCE, seed=seed, cells=cells, lloyd=5)


def inputs(isl):
    return dict(sites=isl.sites, area=isl.area, is_land=isl.is_land, elevation=np.array(isl.elevation),
                is_freshwater=isl.is_freshwater, neighbor_offsets=isl.neighbor_offsets,
                neighbor_cells=isl.neighbor_cells, is_border=hy.border_cells(isl.sites.shape[0], isl.edge_cells))


def run(isl, config=None, inp=None, **kw):
    inp = inp or inputs(isl)
    config = cell_counted() if config is None else config
    return hy.drain(inp["sites"], inp["area"], inp["is_land"], inp["elevation"], inp["is_freshwater"],
                    inp["neighbor_offsets"], inp["neighbor_cells"], inp["is_border"], config,
                    edge_cells=isl.edge_cells, edge_corners=isl.edge_corners, corners=isl.corners, **kw)


def edge_midpoint(isl, a: int, b: int) -> np.ndarray:
    ec = np.asarray(isl.edge_cells)
    row = np.flatnonzero(((ec[:, 0] == a) & (ec[:, 1] == b)) | ((ec[:, 0] == b) & (ec[:, 1] == a)))
    assert row.size == 1
    return np.asarray(isl.corners)[np.asarray(isl.edge_corners)[row[0]]].mean(axis=0)


def area_upstream(isl):
    down = np.asarray(isl.cell_data["downslope"])
    land = np.asarray(isl.is_land)
    recv = np.where(land & (down >= 0), down, -1)
    recv = np.where((recv >= 0) & land[np.maximum(recv, 0)], recv, -1)
    depth, _ = flow_forest(recv)
    return drainage_area(recv, np.asarray(isl.area), depth)


# -- defaults: today's output ----------------------------------------------------------------------


def test_defaults_make_the_committed_seed7_content(tmp_path):
    # The committed sample's pixels and records, whatever the recorded config lists: the default
    # settings leave every river, lake and height exactly as they were.
    config = islandkit.IslandConfig.from_toml(SAMPLES / "seed_defaults.toml").replace(cells=2000)
    island = islandkit.generate(config)
    exporters.export_many(island, ["png", "json"], tmp_path, "seed7",
                          exporters.ExportOptions(texture_size=1024, heightmap_size=513))
    for name in ("seed7.png", "seed7.height.png", "seed7.water.png", "seed7.regions.json"):
        assert file_content(tmp_path / name) == file_content(SAMPLES / "seed7" / name), name


def test_new_settings_at_their_defaults_change_nothing():
    isl = plain()
    before = run(isl)
    explicit = cell_counted(channel_area=0.0, width_coefficient=0.0, meander_amplitude=0.0,
                                  min_lake_area=0.0, lake_catchment_ratio=0.0, monotone_beds=False)
    after = run(isl, explicit, rng=np.random.default_rng(123))
    for f in ("filled", "downslope", "flow", "lake", "river", "river_width", "strahler", "carved"):
        assert np.array_equal(getattr(before, f), getattr(after, f)), f
    assert len(before.rivers) == len(after.rivers)
    for a, b in zip(before.rivers, after.rivers):
        assert np.array_equal(a.points, b.points) and np.array_equal(a.width, b.width) and a.length == b.length
        assert a.points.shape == (a.cells.size, 2)  # one point per cell, as before


# -- channel heads and widths in metres ------------------------------------------------------------


def test_channel_heads_by_drainage_area():
    isl = natural(8000)
    acc = area_upstream(isl)
    land, lake = np.asarray(isl.is_land), np.asarray(isl.cell_data["lake"])
    expect = land & (lake < 0) & (acc >= METRES["channel_area"])
    assert np.array_equal(np.asarray(isl.cell_data["river"]), expect)


def test_widths_follow_discharge():
    isl = plain()
    inp = inputs(isl)
    config = cell_counted(channel_area=4000.0, width_coefficient=5.0, width_exponent=0.4,
                                uniform_rainfall=1200.0)
    d = run(isl, config, inp)
    land = inp["is_land"]
    r = d.river
    routing = hy.route(inp["sites"], inp["area"], land, inp["elevation"], inp["is_freshwater"],
                       inp["neighbor_offsets"], inp["neighbor_cells"], inp["is_border"])
    q = hy.discharge(inp["area"], land, d.downslope, routing.depth, None, 1200.0)
    np.testing.assert_allclose(d.river_width[r], 5.0 * q[r] ** 0.4, rtol=1e-12)
    # Q is rain (m/yr) x upstream area (m2) per second of a year: the whole island's water at the outlets.
    total = 1.2 * inp["area"][land].sum() / hy.SECONDS_PER_YEAR
    assert q[d.outlets].sum() == pytest.approx(total, rel=1e-9)
    # Twice the rain: 2^b times as wide; the climate stage's rainfall (mm/yr) replaces the uniform one.
    wet = run(isl, config, inp, rainfall=np.full(land.size, 2400.0))
    np.testing.assert_allclose(wet.river_width[r], 2 ** 0.4 * d.river_width[r], rtol=1e-12)


def test_same_rivers_at_8000_and_50000_cells():
    small, big = natural(8000), natural(50000)
    w_small = max(float(r.width.max()) for r in small.rivers)
    w_big = max(float(r.width.max()) for r in big.rivers)
    assert 0.8 <= w_big / w_small <= 1.25
    mains_small = sum(r.joins < 0 for r in small.rivers)
    mains_big = sum(r.joins < 0 for r in big.rivers)
    assert 0.75 <= mains_big / mains_small <= 1.33
    # The share of the land that is river valley, too (cells are 6x smaller, rivers are not 6x longer).
    length_small = sum(r.length for r in small.rivers)
    length_big = sum(r.length for r in big.rivers)
    assert 0.7 <= length_big / length_small <= 1.4


# -- polylines -------------------------------------------------------------------------------------


def test_a_one_cell_river_is_two_points_ending_on_the_coast_edge():
    isl = plain(1, 2000)
    inp = inputs(isl)
    cell = int(np.flatnonzero(inp["is_land"] & ~inp["is_border"])[0])
    land = np.zeros_like(inp["is_land"])
    land[cell] = True
    inp.update(is_land=land, elevation=np.where(land, 0.3, -0.3))
    d = run(isl, cell_counted(meander_amplitude=2.0), inp)
    (r,) = d.rivers
    assert r.cells.tolist() == [cell] and r.mouth == "sea"
    assert r.points.shape == (2, 2) and r.width.shape == r.flow.shape == (2,)
    np.testing.assert_array_equal(r.points[0], isl.sites[cell])
    np.testing.assert_allclose(r.points[1], edge_midpoint(isl, cell, int(d.downslope[cell])), rtol=0, atol=1e-9)
    assert r.length == pytest.approx(np.hypot(*(r.points[1] - r.points[0])))


def test_main_stems_end_on_the_shore_and_tributaries_on_their_main_stem():
    isl = natural(8000)
    rivers = isl.rivers
    assert any(r.joins >= 0 for r in rivers)
    for r in rivers:
        if r.joins >= 0:
            main = rivers[r.joins].points
            assert np.any(np.all(main == r.points[-1], axis=1)), f"river {r.id} misses its confluence"
        elif r.mouth_cell >= 0:
            np.testing.assert_allclose(r.points[-1], edge_midpoint(isl, int(r.cells[-1]), r.mouth_cell), atol=1e-9)
        np.testing.assert_array_equal(r.points[0], isl.sites[r.cells[0]])  # sources start on their site
        assert r.points.shape[0] == r.width.shape[0] == r.flow.shape[0] >= 2
        assert np.all(np.diff(r.width) >= 0) and np.all(np.diff(r.flow) >= 0)
        assert r.length == pytest.approx(np.hypot(*np.diff(r.points, axis=0).T).sum())


def test_meanders_bend_the_main_stems():
    with_bends = sinuosity([r.points for r in natural(8000).rivers if r.joins < 0])
    assert with_bends >= 1.15
    config = islandkit.IslandConfig().with_preset("natural").replace(seed=1, cells=8000,
                                                                    **{**METRES, "meander_amplitude": 0.0})
    without = sinuosity([r.points for r in islandkit.generate(config).rivers if r.joins < 0])
    assert without < with_bends


def test_points_stay_among_their_cells_and_on_the_canvas():
    isl = natural(8000)
    tree = cKDTree(isl.sites)
    off, nbr = isl.neighbor_offsets, isl.neighbor_cells
    size = isl.canvas_size
    for r in isl.rivers:
        own = set(r.cells.tolist())
        if r.joins >= 0:
            own |= set(isl.rivers[r.joins].cells.tolist())
        near = set(own)
        for c in own:
            near.update(nbr[off[c]:off[c + 1]].tolist())
        _, nearest = tree.query(r.points)
        assert set(nearest.tolist()) <= near, f"river {r.id} strays from its cells"
        assert np.all((r.points >= 0) & (r.points <= size))


def test_meanders_are_seeded():
    isl = plain()
    config = cell_counted(meander_amplitude=3.0, meander_wavelength=10.0)
    a = run(isl, config, rng=np.random.default_rng(1))
    b = run(isl, config, rng=np.random.default_rng(1))
    c = run(isl, config, rng=np.random.default_rng(2))
    assert all(np.array_equal(x.points, y.points) for x, y in zip(a.rivers, b.rivers))
    assert any(x.points.shape != y.points.shape or not np.array_equal(x.points, y.points)
               for x, y in zip(a.rivers, c.rivers))
    assert [x.cells.tolist() for x in a.rivers] == [x.cells.tolist() for x in c.rivers]
    # The pipeline's island is reproducible: the stage draws its own named stream.
    again = islandkit.generate(natural(8000).config)
    assert all(np.array_equal(x.points, y.points) for x, y in zip(again.rivers, natural(8000).rivers))


# -- lakes and beds --------------------------------------------------------------------------------


def test_carved_beds_never_climb_outside_lakes():
    for metres in (False, True):
        isl = natural(8000, metres=metres)
        data = isl.cell_data
        surface = np.asarray(data["carved_elevation"]) * HEIGHT_SCALE
        checked = np.asarray(data["river"]) & (np.asarray(data["lake"]) < 0)
        count, _ = uphill_steps(np.asarray(data["downslope"]), surface, checked, tolerance=0.05)
        if metres:
            assert count == 0
            land = np.asarray(isl.is_land)
            # Beds stay on land and below the filled surface.
            assert np.all(surface[land] > 0)
            assert np.all(np.asarray(data["carved_elevation"])[land] <= np.asarray(data["filled_elevation"])[land])
        else:
            assert count > 0  # what the default carving does on this terrain


def test_lakes_by_area_and_catchment():
    isl = natural(8000)
    acc = area_upstream(isl)
    area = np.asarray(isl.area)
    lake = np.asarray(isl.cell_data["lake"])
    assert len(isl.lakes) > 0
    for lk in isl.lakes:
        assert lk.area >= METRES["min_lake_area"]
        assert acc[lk.cells].max() >= METRES["lake_catchment_ratio"] * lk.area
        assert np.array_equal(np.flatnonzero(lake == lk.id), lk.cells)
    assert area[lake >= 0].sum() == pytest.approx(sum(lk.area for lk in isl.lakes))


def test_lakes_are_stable_across_cell_counts():
    small, big = natural(8000), natural(50000)
    count = len(big.lakes) / len(small.lakes)
    area = sum(lk.area for lk in big.lakes) / sum(lk.area for lk in small.lakes)
    assert 0.5 <= count <= 2.0
    assert 0.67 <= area <= 1.5


# -- every format takes the metre rivers -----------------------------------------------------------


def test_every_format_exports_and_validates_the_metre_rivers(tmp_path):
    from helpers import assert_usd_valid, geojson_validator, gltf_validator_report, regions_validator

    config = islandkit.IslandConfig().with_preset("natural").replace(seed=2, cells=3000, **METRES)
    isl = islandkit.generate(config)
    assert isl.rivers and any(len(r.points) > 2 * len(r.cells) for r in isl.rivers)
    # The formats that carry river polylines or strokes (test_uplift exports the default island in all).
    written = exporters.export_many(isl, ["json", "geojson", "png", "gltf", "usd"], tmp_path, "m",
                                    exporters.ExportOptions(texture_size=256, heightmap_size=129))
    names = {p.name: p for p in written}
    doc = json.loads(names["m.regions.json"].read_text(encoding="utf-8"))
    assert list(regions_validator().iter_errors(doc)) == []
    assert [len(r["points"]) for r in doc["rivers"]] == [len(r.points) for r in isl.rivers]
    geo = json.loads(names["m.geojson"].read_text(encoding="utf-8"))
    assert list(geojson_validator().iter_errors(geo)) == []
    if "m.usda" in names:
        pytest.importorskip("pxr")
        assert_usd_valid(names["m.usda"])
    # The water texture shows the rivers (the strokes follow the polylines).
    water = np.asarray(Image.open(names["m.water.png"]))
    assert water.any()
    report = gltf_validator_report(names["m.glb"])  # skips without node: last
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:3]


def test_meander_points_stay_in_proportion_to_the_cells_whatever_the_settings():
    # Narrow rivers on a huge canvas asked for 1-centimetre bends: billions of points before the cap.
    config = islandkit.IslandConfig(seed=1).replace(cells=1500, lloyd=0, size=1e6, meander_amplitude=100.0,
                                                    meander_wavelength=1.0, width_coefficient=1e-3)
    isl = islandkit.generate(config)
    assert isl.rivers
    river_cells = sum(len(r.cells) for r in isl.rivers)
    # At most MAX_BENDS_PER_CELL bends of POINTS_PER_BEND points per cell, plus the ends.
    assert sum(len(r.points) for r in isl.rivers) <= 40 * river_cells + 4 * len(isl.rivers)
