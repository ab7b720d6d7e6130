"""The landscape stage (islandkit.uplift): off by default, deterministic, sea untouched, land in (0, 1]."""
from __future__ import annotations

import numpy as np
import pytest

import islandkit
from islandkit import pipeline, stages, uplift
from islandkit.uplift import TerrainConfig

SEED, CELLS = 5, 2500


@pytest.fixture(scope="module")
def pair():
    base = islandkit.generate(seed=SEED, cells=CELLS, lloyd=20)
    grown = islandkit.generate(seed=SEED, cells=CELLS, lloyd=20, landscape="uplift")
    return base, grown


def test_stage_runs_after_relief_and_before_climate_and_erosion():
    names = [s.name for s in stages.STAGES]
    assert names.index("landscape") == names.index("relief") + 1
    assert names.index("landscape") < names.index("rainfall") < names.index("erosion")


def test_distance_is_the_default_and_bit_identical_to_the_pipeline_without_the_stage(monkeypatch):
    assert TerrainConfig().landscape == "distance"
    with_stage = islandkit.generate(seed=SEED, cells=CELLS, lloyd=20)
    assert "landscape_report" not in with_stage.products
    monkeypatch.setattr(stages, "STAGES", tuple(s for s in stages.STAGES if s.name != "landscape"))
    without = pipeline.generate(islandkit.IslandConfig().replace(seed=SEED, cells=CELLS, lloyd=20))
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
    again = islandkit.generate(seed=SEED, cells=CELLS, lloyd=20, landscape="uplift")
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
    a = islandkit.generate(seed=2, cells=2000, lloyd=10, landscape="uplift", critical_slope=90.0)
    b = islandkit.generate(seed=2, cells=2000, lloyd=10, landscape="uplift", critical_slope=90.0, uplift_rate=2e-3)
    ra, rb = a.products["landscape_report"], b.products["landscape_report"]
    assert rb["relief_m"] == pytest.approx(2 * ra["relief_m"], rel=1e-6)
    np.testing.assert_allclose(a.elevation, b.elevation, atol=1e-9)


def test_settings_are_validated():
    with pytest.raises(islandkit.ConfigError):
        TerrainConfig(landscape="cone")
    with pytest.raises(islandkit.ConfigError):
        TerrainConfig(erodibility=-1.0)
