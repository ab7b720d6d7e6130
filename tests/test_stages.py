"""Each pipeline stage against the seed report's formulas, on inputs small enough to check by hand."""
from __future__ import annotations

import numpy as np
import pytest

import islandkit

from islandkit import biomes, terrain, water
from islandkit import LandConfig, WaterConfig

#: The seed report's pipeline, whose stages these tests measure (the default island is the uplift terrain).
REFERENCE = islandkit.IslandConfig().with_preset("reference")


def test_land_without_noise_is_the_radial_falloff_disc():
    # 1 - d > 0.3 with d = distance / 750: land within 525 units of the centre.
    sites = np.array([[750.0, 750.0], [750.0 + 500, 750.0], [750.0, 750.0 - 550], [10.0, 10.0]])
    land = terrain.land_mask(sites, 1500.0, LandConfig(noise_amplitude=0.0), (0.0, 0.0, 0))
    assert land.tolist() == [True, True, False, False]


def test_land_falloff_exponent_and_threshold():
    sites = np.array([[750.0 + 600, 750.0]])  # d = 0.8
    square = LandConfig(noise_amplitude=0.0, falloff=2.0)  # 1 - 0.64 = 0.36 > 0.3
    assert terrain.land_mask(sites, 1500.0, square, (0.0, 0.0, 0)).tolist() == [True]
    linear = LandConfig(noise_amplitude=0.0)  # 1 - 0.8 = 0.2 < 0.3
    assert terrain.land_mask(sites, 1500.0, linear, (0.0, 0.0, 0)).tolist() == [False]


def test_noise_offsets_change_the_coast():
    rng = np.random.default_rng(0)
    sites = rng.uniform(0, 1500, size=(3000, 2))
    a = terrain.land_mask(sites, 1500.0, LandConfig(), (0.0, 0.0, 0))
    b = terrain.land_mask(sites, 1500.0, LandConfig(), (100.5, 37.25, 0))
    assert (a != b).mean() > 0.02


def test_elevation_is_distance_to_the_other_side_normalised():
    sites = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [7.0, 0.0], [9.0, 0.0]])
    land = np.array([False, True, True, True, False])
    elev = terrain.elevation(sites, 10.0, land)
    # land distances to nearest sea: 1, 3, 2 -> / 3
    np.testing.assert_allclose(elev[land], [1 / 3, 1.0, 2 / 3])
    # sea distances to nearest land: 1, 2 -> depth / 2
    np.testing.assert_allclose(elev[~land], [-0.5, -1.0])


def test_elevation_without_sea_uses_the_canvas_border():
    sites = np.array([[1.0, 5.0], [5.0, 5.0], [5.0, 8.0]])
    elev = terrain.elevation(sites, 10.0, np.ones(3, dtype=bool))
    np.testing.assert_allclose(elev, [0.2, 1.0, 0.4])


def test_elevation_without_land_is_a_flat_sea_floor():
    elev = terrain.elevation(np.array([[1.0, 1.0], [2.0, 2.0]]), 10.0, np.zeros(2, dtype=bool))
    np.testing.assert_array_equal(elev, [-1.0, -1.0])


def test_freshwater_takes_a_fraction_of_the_mid_band():
    elev = np.array([0.45, 0.55, 0.59, 0.61, 0.2, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    land = np.array([True] * 10 + [False])
    fresh = water.freshwater(elev, land, WaterConfig(fraction=0.2), np.random.default_rng(0))
    band = land & (np.abs(elev - 0.5) < 0.1)  # 8 candidates (0.61 is out, the sea cell is out)
    assert band.sum() == 8
    assert fresh.sum() == int(8 * 0.2) and not (fresh & ~band).any()


def test_freshwater_takes_at_least_one_candidate_and_none_at_fraction_zero():
    elev = np.array([0.5, 0.9])
    land = np.array([True, True])
    assert water.freshwater(elev, land, WaterConfig(fraction=0.2), np.random.default_rng(0)).tolist() == [True, False]
    assert not water.freshwater(elev, land, WaterConfig(fraction=0.0), np.random.default_rng(0)).any()


def test_moisture_falls_off_from_freshwater():
    sites = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [9.0, 9.0]])
    land = np.array([True, True, True, False])
    fresh = np.array([True, False, False, False])
    np.testing.assert_allclose(water.moisture(sites, land, fresh), [1.0, 0.5, 0.0, 0.0])


def test_moisture_without_freshwater_is_zero():
    sites = np.array([[0.0, 0.0], [2.0, 0.0]])
    m = water.moisture(sites, np.array([True, True]), np.array([False, False]))
    np.testing.assert_array_equal(m, [0.0, 0.0])


@pytest.mark.parametrize(
    "elevation, moisture, name",
    [
        (0.10, 0.10, "desert"), (0.10, 0.30, "desert"), (0.10, 0.31, "grassland"),
        (0.10, 0.60, "grassland"), (0.10, 0.61, "temperate forest"),
        (0.33, 0.10, "alpine"), (0.50, 0.50, "grassland"), (0.65, 0.90, "temperate forest"),
        (0.66, 0.30, "bare rock"), (0.66, 0.31, "snow"), (1.00, 1.00, "snow"),
    ],
)
def test_biome_bands_follow_the_seed_thresholds(elevation, moisture, name):
    biome = biomes.classify(np.array([True]), np.array([elevation]), np.array([moisture]))
    assert biomes.BIOMES[biome[0]].name == name


def test_sea_is_ocean_whatever_its_moisture():
    biome = biomes.classify(np.array([False]), np.array([-0.5]), np.array([0.9]))
    assert biomes.BIOMES[biome[0]].name == "ocean"


def test_biome_table_ids_and_colours():
    assert [b.id for b in biomes.BIOMES] == list(range(len(biomes.BIOMES)))
    names = [b.name for b in biomes.BIOMES]
    for required in ("ocean", "desert", "grassland", "temperate forest", "alpine", "snow", "bare rock"):
        assert required in names
    for b in biomes.BIOMES:
        assert len(b.color) == 7 and b.color.startswith("#")
        assert all(0 <= c <= 255 for c in biomes.hex_to_rgb(b.color))


def test_elevation_searches_only_the_coast_and_finds_the_same_distances():
    """With the cells' adjacency only coastal sites are searched (the nearest site across the coast
    is always a coastal one): the elevations are the very same numbers as searching every site."""
    import islandkit
    from islandkit.terrain import coastal

    island = islandkit.generate(REFERENCE, seed=11, cells=3000, lloyd=3, noise_amplitude=1.5)  # ragged coasts, islets
    sites, land = island.sites, island.is_land
    everywhere = terrain.elevation(sites, island.canvas_size, land)
    coast = terrain.elevation(sites, island.canvas_size, land, island.neighbor_offsets, island.neighbor_cells)
    assert coast.tobytes() == everywhere.tobytes() == island.elevation.tobytes()
    shore = coastal(land, island.neighbor_offsets, island.neighbor_cells)
    assert 0 < shore.sum() < 0.5 * len(land)
    # Coastal: a neighbour on the other side. Every coastal land cell touches a coastal sea cell.
    for i in np.flatnonzero(shore)[:200]:
        assert (land[island.neighbors(i)] != land[i]).any()
    assert not any((land[island.neighbors(i)] != land[i]).any() for i in np.flatnonzero(~shore)[:500])
