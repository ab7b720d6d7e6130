"""The landscape stage (islandkit.uplift): off by default, deterministic, sea untouched, land in (0, 1]."""
from __future__ import annotations

import numpy as np
import pytest

import islandkit
from islandkit import pipeline, stages, uplift
from islandkit.uplift import TerrainConfig
from islandkit.config import PRESETS, field_groups

#: The seed report's pipeline: the transient tests grow its radial island (the default island is the
#: uplift terrain, measured at the end of this file).
REFERENCE = islandkit.IslandConfig().with_preset("reference")

SEED, CELLS = 5, 2500


@pytest.fixture(scope="module")
def pair():
    base = islandkit.generate(REFERENCE, seed=SEED, cells=CELLS, lloyd=20)
    grown = islandkit.generate(REFERENCE, seed=SEED, cells=CELLS, lloyd=20, landscape="transient")
    return base, grown


def test_stage_runs_after_relief_and_before_climate_and_erosion():
    names = [s.name for s in stages.STAGES]
    assert names.index("landscape") == names.index("relief") + 1
    assert names.index("landscape") < names.index("rainfall") < names.index("erosion")


def test_uplift_is_the_default_and_distance_is_bit_identical_to_the_pipeline_without_the_stage(monkeypatch):
    assert TerrainConfig().landscape == "uplift" and REFERENCE.terrain.landscape == "distance"
    with_stage = islandkit.generate(REFERENCE, seed=SEED, cells=CELLS, lloyd=20)
    assert "landscape_report" not in with_stage.products
    monkeypatch.setattr(stages, "STAGES", tuple(s for s in stages.STAGES if s.name != "landscape"))
    # The reference preset's values of the settings that remain without the stage's [terrain] group.
    reference = {k: v for k, v in PRESETS["reference"].items() if k in field_groups()}
    without = pipeline.generate(islandkit.IslandConfig().replace(seed=SEED, cells=CELLS, lloyd=20, **reference))
    assert list(with_stage.cell_data) == list(without.cell_data)
    for name in without.cell_data:
        np.testing.assert_array_equal(with_stage.cell_data[name], without.cell_data[name], err_msg=name)


def test_sea_keeps_its_elevation_and_land_is_in_0_1(pair):
    base, grown = pair
    land = np.asarray(base.is_land)
    np.testing.assert_array_equal(np.asarray(grown.is_land), land)
    np.testing.assert_array_equal(grown.elevation[~land], base.elevation[~land])
    assert grown.elevation[land].min() > 0.0 and grown.elevation[land].max() == 1.0
    assert not np.array_equal(grown.elevation[land], base.elevation[land])


def test_deterministic(pair):
    _, grown = pair
    again = islandkit.generate(REFERENCE, seed=SEED, cells=CELLS, lloyd=20, landscape="transient")
    np.testing.assert_array_equal(again.elevation, grown.elevation)
    assert again.products["landscape_report"] == grown.products["landscape_report"]


def test_report_says_how_close_to_steady_state(pair):
    report = pair[1].products["landscape_report"]
    assert set(report) >= {"steps", "max_change_m", "steady", "tolerance_m", "relief_m"}
    assert 1 <= report["steps"] <= TerrainConfig().max_steps
    assert report["steady"] == (report["max_change_m"] <= report["tolerance_m"])
    assert 20.0 < report["relief_m"] < 2000.0


def test_steady_state_is_reached_with_the_defaults(pair):
    assert pair[1].products["landscape_report"]["steady"]


def test_no_pits_left_on_land(pair):
    """Sediment fills closed depressions: every land cell has a neighbour at or below it."""
    grown = pair[1]
    z = np.where(grown.is_land, grown.elevation, 0.0)
    off, nbr = grown.neighbor_offsets, grown.neighbor_cells
    src = np.repeat(np.arange(z.size), np.diff(off))
    lowest = np.full(z.size, np.inf)
    np.minimum.at(lowest, src, z[nbr])
    land = np.asarray(grown.is_land) & ~np.asarray(grown.cells.is_border)
    assert np.all(lowest[land] <= z[land])


def test_a_given_uplift_field_is_used_and_the_derived_one_is_zero_at_sea_and_coast():
    land = np.array([False, True, True, True])
    e = np.array([-0.5, 0.05, 0.5, 1.0])
    given = np.array([0.3, 0.2, 0.9, 1.4])
    np.testing.assert_array_equal(uplift.relative_uplift(None, land, e, given), [0.0, 0.2, 0.9, 1.0])
    derived = uplift.relative_uplift(np.zeros((4, 2)), land, e, None, np.random.default_rng(0))
    assert derived[0] == 0.0 and derived[1] == 0.0 and np.all((derived >= 0) & (derived <= 1))
    assert derived[3] > 0.0


def test_more_uplift_means_more_relief_but_the_same_shape():
    """The model is linear in z for a given drainage: uplift_rate scales the metres, not the map."""
    a = islandkit.generate(REFERENCE, seed=2, cells=2000, lloyd=10, landscape="transient", critical_slope=90.0)
    b = islandkit.generate(REFERENCE, seed=2, cells=2000, lloyd=10, landscape="transient", critical_slope=90.0, uplift_rate=2e-3)
    ra, rb = a.products["landscape_report"], b.products["landscape_report"]
    assert rb["relief_m"] == pytest.approx(2 * ra["relief_m"], rel=1e-6)
    np.testing.assert_allclose(a.elevation, b.elevation, atol=1e-9)


def test_settings_are_validated():
    with pytest.raises(islandkit.ConfigError):
        TerrainConfig(landscape="cone")
    with pytest.raises(islandkit.ConfigError):
        TerrainConfig(erodibility=-1.0)


# -- the steady state (landscape = "uplift") -------------------------------------------------------------


def test_steady_slopes_follow_flint_on_channels_and_rise_downslope_on_hillslopes():
    from islandkit.streampower import steady_slopes

    a = np.array([10.0, 100.0, 1000.0, 10_000.0, 100_000.0])
    s = steady_slopes(a, np.full(5, 2e-3), k=1e-4, m=0.45, channel_area=1000.0, hillslope_exponent=0.5)
    head = 2e-3 / 1e-4 * 1000.0 ** -0.45
    np.testing.assert_allclose(s[2:], 2e-3 / 1e-4 * a[2:] ** -0.45)  # K A^m S = U
    np.testing.assert_allclose(s[:2], head * (a[:2] / 1000.0) ** 0.5)  # rounded divides
    assert s[1] < s[2] > s[3] and s[0] < s[1]
    assert steady_slopes(a, np.zeros(5), 1e-4, 0.45, 1000.0, 0.5).max() == 0.0  # no uplift, no slope


def test_the_steady_surface_is_a_fixed_point_of_the_implicit_stream_power_step_on_its_channels():
    """One implicit step (the one checked against fastscapelib) changes no channel cell of the steady surface."""
    from islandkit import streampower as sp

    isl = islandkit.generate(islandkit.IslandConfig(seed=SEED).replace(cells=CELLS, lloyd=20, island_shape="volcano"))
    settings = TerrainConfig(landscape="uplift", network_iterations=1)
    land, cells = np.asarray(isl.is_land), isl.cells
    base = ~land | np.asarray(cells.is_border)
    g = sp.graph(isl.sites, cells.neighbor_offsets, cells.neighbor_cells)
    rate = settings.uplift_rate * np.where(base, 0.0, np.asarray(isl.uplift))
    dr = sp.route(np.where(base, 0.0, np.asarray(isl.uplift)), g, base, isl.area, land, cells.is_border,
                  cells.neighbor_offsets, cells.neighbor_cells)
    slope = np.where(base, 0.0, sp.steady_slopes(dr.area, rate, settings.erodibility, settings.area_exponent,
                                                 settings.channel_head_area, settings.hillslope_exponent))
    z = sp.integrate_slopes(slope, dr.receivers, dr.distance, dr.stack)
    stepped = sp.stream_power_step(z, dr.receivers, dr.distance, dr.area, dr.stack, settings.erodibility,
                                   settings.area_exponent, 1e4, rate)
    channel = land & (dr.area >= settings.channel_head_area) & ~base
    assert channel.sum() > 50
    np.testing.assert_allclose(stepped[channel], z[channel], rtol=1e-9, atol=1e-9)
    hill = land & ~channel & ~base & (rate > 0)
    assert np.abs(stepped[hill] - z[hill]).max() > 1e-6  # hillslopes follow their own rule, not stream power


def test_the_uplift_landscape_reports_its_network_iterations_and_is_deterministic():
    config = islandkit.IslandConfig(seed=SEED).replace(cells=CELLS, lloyd=20, island_shape="auto", landscape="uplift")
    a, b = islandkit.generate(config), islandkit.generate(config)
    np.testing.assert_array_equal(a.elevation, b.elevation)
    report = a.products["landscape_report"]
    assert report["method"] == "steady state" and report["iterations"] == 2
    assert report["receivers_changed"] < a.is_land.sum() and np.isfinite(report["max_change_m"])
    land = np.asarray(a.is_land)
    # Scaled to 150 m of relief (critical_slope 90: nothing cut), lake basins only lowered.
    assert a.elevation[land].max() == pytest.approx(1.0) and a.elevation[land].min() > 0
    assert report["relief_m"] == pytest.approx(150.0)
    cut = islandkit.generate(config.replace(critical_slope=35.0))
    assert cut.elevation[land].max() < 1.0  # a threshold hillslope lowers what is steeper


def test_the_noise_the_drainage_first_forms_on_makes_branching_basins_not_a_comb():
    from islandkit.metrics import island_metrics

    def median_of(**extra):
        values = []
        for seed in (1, 2, 3, 4, 5):
            config = islandkit.IslandConfig(seed=seed).replace(cells=3000, lloyd=10, island_shape="auto",
                                                               land_share=0.45, landscape="uplift", **extra)
            m = island_metrics(islandkit.generate(config))
            values.append((m["largest_basin_share"], m["prominent_peaks"]))
        return np.median(np.array(values), axis=0)

    comb, branching = median_of(initial_relief=0.0), median_of()
    assert branching[0] > 1.2 * comb[0]  # the largest basin
    assert branching[1] >= comb[1]  # prominent peaks


# -- the uplift preset in every format ---------------------------------------------------------------------


def test_the_uplift_preset_exports_every_format_and_each_validates(tmp_path):
    import json

    import exporters
    from helpers import assert_usd_valid, geojson_validator, gltf_validator_report, regions_validator

    config = islandkit.IslandConfig(seed=4).with_preset("uplift").replace(cells=3000, lloyd=10)
    isl = islandkit.generate(config)
    assert isl.products["landscape_report"]["method"] == "steady state" and isl.rivers
    written = {p.name: p for p in exporters.export(isl, "all", tmp_path, "u", texture_size=256, heightmap_size=129,
                                                   preview_size=256, scatter_max=500)}
    regions = json.loads(written["u.regions.json"].read_text(encoding="utf-8"))
    assert list(regions_validator().iter_errors(regions)) == []
    assert regions["config"]["terrain"]["landscape"] == "uplift"
    geo = json.loads(written["u.geojson"].read_text(encoding="utf-8"))
    assert list(geojson_validator().iter_errors(geo)) == []
    assert {"u.obj", "u.stl", "u.ply", "u.usdz"} <= set(written)
    if "u.usda" in written:
        pytest.importorskip("pxr")
        assert_usd_valid(written["u.usda"])
    report = gltf_validator_report(written["u.glb"])  # skips without node: last
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:3]
