"""The climate stages (islandkit/climate.py): wind and rain shadows, temperature, diffused moisture,
Whittaker biomes, and ``--preset natural`` through every format."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import exporters
import islandkit
from islandkit import climate, erosion, hydrology
from islandkit.biomes import ALL_BIOMES, BIOME_IDS, BIOMES, WHITTAKER_BIOMES, classify
from islandkit.cells import build_topology
from islandkit.config import ConfigError
from helpers import geojson_validator, gltf_validator_report, regions_validator

REPO = Path(__file__).resolve().parents[1]
SIZE = 1500.0
#: The rain model in elevation units (no scale heights), which the ridge tests measure; the metre model is
#: the default and has its own tests.
UNITLESS = {"moisture_scale_height": 0.0, "upslope_height": 0.0}
ON = climate.ClimateConfig(simulate=True, **UNITLESS)


# -- a mirror-symmetric island with a central north-south ridge --------------------------------------


@pytest.fixture(scope="module")
def ridge():
    """3000 sites, the right half the mirror image of the left (x -> SIZE - x); land is a disc,
    elevation a ridge along x = SIZE / 2."""
    rng = np.random.default_rng(5)
    left = np.column_stack([rng.uniform(1.0, SIZE / 2 - 1.0, 1500), rng.uniform(1.0, SIZE - 1.0, 1500)])
    sites = np.vstack([left, np.column_stack([SIZE - left[:, 0], left[:, 1]])])
    topo = build_topology(sites, SIZE)
    sites = topo.sites
    mirror = np.concatenate([np.arange(1500, 3000), np.arange(1500)])
    assert np.allclose(sites[mirror, 0], SIZE - sites[:, 0]) and np.allclose(sites[mirror, 1], sites[:, 1])
    r = np.hypot(sites[:, 0] - SIZE / 2, sites[:, 1] - SIZE / 2)
    land = r < 0.4 * SIZE
    dx = (sites[:, 0] - SIZE / 2) / 120.0
    z = np.where(land, 0.05 + 0.95 * np.exp(-dx**2) * (1 - r / (0.4 * SIZE)).clip(0, 1) ** 0.5, -0.5)
    return topo, land, z, mirror


#: The rain model's constants, which wind_rain takes as keyword arguments.
_RAIN_CONSTANTS = ("land_evaporation", "spillover_distance", "wind_spread", "upslope_rain")


def _rain(ridge, **settings):
    topo, land, z, _ = ridge
    model = {k: settings.pop(k) for k in _RAIN_CONSTANTS if k in settings}
    return climate.wind_rain(topo.sites, SIZE, land, z, topo.neighbor_offsets, topo.neighbor_cells,
                             climate.ClimateConfig(simulate=True, **{**UNITLESS, **settings}), **model)


def test_rain_shadow_leeward_gets_far_less_rain_than_windward(ridge):
    topo, land, _, _ = ridge
    rain = _rain(ridge, wind_direction=0.0)  # blowing towards +x: the west is windward
    west = land & (topo.sites[:, 0] < SIZE / 2 - 60)
    east = land & (topo.sites[:, 0] > SIZE / 2 + 60)
    ratio = rain[east].mean() / rain[west].mean()
    # Measured 0.36: windward about 3010 mm a year (orographic rain on the slope), leeward about 1080;
    # on the plains away from the ridge (|x - centre| > 200) 1930 against 680, 0.35.
    assert ratio < 0.45, ratio
    plains_w = land & (topo.sites[:, 0] < SIZE / 2 - 200)
    plains_e = land & (topo.sites[:, 0] > SIZE / 2 + 200)
    assert rain[plains_e].mean() < 0.45 * rain[plains_w].mean()
    assert np.all(rain >= 0) and np.all(np.isfinite(rain))
    # Orographic rain: the windward slope gets more than the open sea upwind.
    sea_upwind = ~land & (topo.sites[:, 0] < 0.1 * SIZE)
    assert rain[west].mean() > 1.2 * rain[sea_upwind].mean()


def test_wind_turned_180_degrees_mirrors_the_rain(ridge):
    _, _, _, mirror = ridge
    east_wind = _rain(ridge, wind_direction=0.0)
    west_wind = _rain(ridge, wind_direction=180.0)
    assert np.allclose(west_wind[mirror], east_wind, rtol=1e-6, atol=1e-6)


def _lee_profile(ridge, edges, **settings):
    """Mean land rainfall (mm a year) in bands of x from the ridge crest (x = SIZE / 2), in the
    middle rows where the ridge is high, with a steady wind towards +x."""
    topo, land, _, _ = ridge
    rain = _rain(ridge, wind_spread=0.0, **settings)
    x, y = (topo.sites - SIZE / 2).T
    middle = land & (np.abs(y) < 200)
    return np.array([rain[middle & (x >= a) & (x < b)].mean() for a, b in zip(edges[:-1], edges[1:])])


def test_the_rain_shadow_recovers_downwind_as_the_land_gives_water_back(ridge):
    edges = [150, 250, 300, 450]
    recovering = _lee_profile(ridge, edges)
    dry = _lee_profile(ridge, edges, land_evaporation=0.0)
    gain = recovering - dry
    # Measured: 620 against 560 mm just behind the crest (150-250), 370 against 220 further on
    # (300-450): the air picks up water from the ground, so the further downwind, the more it
    # rains again.
    assert np.all(gain > 0) and gain[2] > 2.0 * gain[0] and gain[2] > 0.4 * dry[2], (recovering, dry)


def test_cloud_water_spills_over_the_crest_so_the_shadow_sets_in_gradually(ridge):
    edges = [0, 50, 100, 150, 200]  # the crest band (the wettest), then three past it
    spilling = _lee_profile(ridge, edges)
    at_once = _lee_profile(ridge, edges, spillover_distance=0.0)
    # Measured: 11600, 5350, 2190, 850 mm with spillover against 14600, 2370, 460, 320 without:
    # less on the crest, more just past it.
    assert spilling[0] < at_once[0] and np.all(spilling[1:] > 2.0 * at_once[1:]), (spilling, at_once)
    # Still a rain shadow: wettest on the crest, drier with every band past it.
    assert np.all(np.diff(spilling) < 0), spilling


def test_slopes_facing_the_wind_get_more_rain_than_the_slopes_beside_them(ridge):
    topo, land, _, _ = ridge
    x = topo.sites[:, 0]
    phase = 2 * np.pi * x / 200.0
    hills = np.where(land, 0.05 + 0.05 * (1 + np.sin(phase)), -0.5)  # a washboard of low hills
    args = (topo.sites, SIZE, land, hills, topo.neighbor_offsets, topo.neighbor_cells)
    facing, away = land & (np.cos(phase) > 0.5), land & (np.cos(phase) < -0.5)  # rising, falling towards +x
    # No capacity limit (orographic_lift 0): only the lifting of the air by each slope counts.
    steady = climate.ClimateConfig(simulate=True, orographic_lift=0.0, **UNITLESS)
    lifted = climate.wind_rain(*args, steady, wind_spread=0.0)
    flat = climate.wind_rain(*args, steady, wind_spread=0.0, upslope_rain=0.0)
    # Measured 2730 against 1720 mm; without upslope rain 1250 against 1230.
    assert lifted[facing].mean() > 1.3 * lifted[away].mean()
    assert abs(flat[facing].mean() - flat[away].mean()) < 0.05 * flat[away].mean()


def test_a_veering_wind_fans_the_shadow_of_a_peak_out(ridge):
    topo, land, _, _ = ridge
    dx, dy = (topo.sites - SIZE / 2).T
    peak = np.where(land, 0.05 + 0.95 * np.exp(-(dx**2 + dy**2) / 80.0**2), -0.5)
    args = (topo.sites, SIZE, land, peak, topo.neighbor_offsets, topo.neighbor_cells)
    steady = climate.wind_rain(*args, ON, wind_spread=0.0)
    veering = climate.wind_rain(*args, ON)
    assert climate.WIND_SPREAD == 25.0
    lee = land & (dx > 150) & (dx < 450)
    behind, beside = lee & (np.abs(dy) < 50), lee & (np.abs(dy) > 100) & (np.abs(dy) < 200)
    # Straight behind the peak the shadow is shallower, beside it deeper: the same shadow, wider.
    assert veering[behind].mean() > steady[behind].mean() and veering[beside].mean() < steady[beside].mean()


def test_lakes_evaporate_and_raise_the_rain_downwind():
    # Uneroded, at 5000 cells: ten lakes.
    natural = islandkit.generate(islandkit.IslandConfig(seed=1).with_preset("natural").replace(erosion_passes=0))
    assert len(natural.lakes) > 0
    args = (natural.sites, natural.canvas_size, natural.is_land, natural.elevation, natural.neighbor_offsets,
            natural.neighbor_cells)
    dry = climate.wind_rain(*args, climate.ClimateConfig(simulate=True, lake_evaporation=0.0), natural.cells.is_border)
    wet = climate.wind_rain(*args, climate.ClimateConfig(simulate=True, lake_evaporation=1.0), natural.cells.is_border)
    land = natural.is_land
    assert np.all(wet >= dry - 1e-9) and wet[land].sum() > dry[land].sum()


def test_rain_totals_do_not_depend_much_on_the_cell_count():
    means = []
    for n in (2000, 8000):
        isl = islandkit.generate(islandkit.IslandConfig(seed=4).with_preset("natural").replace(cells=n, lloyd=5))
        means.append(float(np.average(isl.rainfall[isl.is_land], weights=isl.area[isl.is_land])))
    assert abs(means[0] - means[1]) < 0.15 * means[1], means


# -- temperature ---------------------------------------------------------------------------------------


def test_temperature_falls_with_height_at_a_fixed_latitude_and_poleward_at_a_fixed_height():
    sites = np.array([[100.0, 750.0], [200.0, 750.0], [300.0, 750.0], [300.0, 100.0], [300.0, 1400.0]])
    land = np.ones(5, dtype=bool)
    z = np.array([0.1, 0.5, 1.0, 1.0, 1.0])
    s = climate.ClimateConfig(simulate=True, maritime_moderation=0.0, latitude=40.0)
    t = climate.temperature(sites, SIZE, land, z, s)
    lapse = s.lapse_rate * s.metres_per_elevation / 1000.0  # 0.975 degrees C per elevation unit
    assert t[0] > t[1] > t[2] and np.isclose(t[0] - t[2], 0.9 * lapse)
    assert t[3] < t[2] < t[4]  # north (top, y = 0) is colder in the northern hemisphere
    assert np.isclose(t[4] - t[3], s.latitude_gradient * s.latitude_span * 1300 / 1500)
    south = climate.temperature(sites, SIZE, land, z, climate.ClimateConfig(simulate=True, maritime_moderation=0.0,
                                                                            latitude=-40.0))
    assert south[3] > south[4]  # and warmer in the southern
    # The sea moderates the coast: a coastal cell high up is warmer with moderation on.
    coast = np.array([[700.0, 750.0], [705.0, 750.0]])
    t_mod = climate.temperature(coast, SIZE, np.array([True, False]), np.array([1.0, -0.1]), ON)
    t_raw = climate.temperature(coast, SIZE, np.array([True, False]), np.array([1.0, -0.1]),
                                climate.ClimateConfig(simulate=True, maritime_moderation=0.0))
    assert t_mod[0] > t_raw[0]


def test_temperature_noise_is_smooth_bounded_and_from_the_stage_stream():
    rng = np.random.default_rng(2)
    sites = rng.uniform(0.0, SIZE, (4000, 2))
    land = np.ones(4000, dtype=bool)
    z = np.full(4000, 0.3)
    s = climate.ClimateConfig(simulate=True, maritime_moderation=0.0)
    plain = climate.temperature(sites, SIZE, land, z, s)
    noisy = climate.temperature(sites, SIZE, land, z, s, np.random.default_rng(9))
    again = climate.temperature(sites, SIZE, land, z, s, np.random.default_rng(9))
    other = climate.temperature(sites, SIZE, land, z, s, np.random.default_rng(10))
    assert np.array_equal(noisy, again) and not np.allclose(noisy, other)
    bump = noisy - plain
    # A few degrees at most, and low-frequency: sites 10 units apart differ by a small part of it.
    assert climate.TEMPERATURE_NOISE == 2.0
    assert 0.5 < bump.std() < 2.0 and np.abs(bump).max() < 3.0 * climate.TEMPERATURE_NOISE
    near, far = [], []
    for d, out in ((10.0, near), (400.0, far)):
        moved = np.clip(sites + [d, 0.0], 0.0, SIZE)
        out.append(climate.temperature(moved, SIZE, land, z, s, np.random.default_rng(9))
                   - climate.temperature(moved, SIZE, land, z, s))
    assert np.abs(near[0] - bump).mean() < 0.1 * np.abs(far[0] - bump).mean()
    # The stage declares a random stream, so the noise is the same in every process for a seed.
    assert climate.TEMPERATURE_STAGE.random


def test_cold_coasts_are_held_near_the_freezing_point_of_sea_water():
    # An arctic row of land cells at sea level, the first on the coast: the sea is never colder
    # than -1.8 degrees C, so the coast is much milder than the interior at the same latitude.
    sites = np.array([[700.0, 750.0], [720.0, 750.0], [1100.0, 750.0], [690.0, 750.0]])
    land = np.array([True, True, True, False])
    z = np.array([0.01, 0.01, 0.01, -0.1])
    s = climate.ClimateConfig(simulate=True, sea_level_temperature=-20.0, latitude=75.0)
    t = climate.temperature(sites, SIZE, land, z, s)
    assert t[0] > t[1] > t[2] and t[2] < -19.0 and t[0] > -20.0 + 0.4 * (20.0 - 1.8)
    # Where the sea is warmer than freezing it only pulls towards the air's sea-level temperature.
    mild = climate.temperature(sites, SIZE, land, z, climate.ClimateConfig(simulate=True))
    assert np.ptp(mild[land]) < 0.05


def test_rivers_and_lakes_water_the_dry_land_beside_them():
    # A dry strip (300 mm a year at 12 degrees C: temperate grassland) with a river in its first cell.
    x = np.arange(0.0, 1000.0, 20.0)
    sites = np.column_stack([x + 200.0, np.full(x.size, 750.0)])
    n = x.size
    off = np.concatenate([[0], np.cumsum([1] + [2] * (n - 2) + [1])])
    nbr = np.concatenate([[1]] + [[i - 1, i + 1] for i in range(1, n - 1)] + [[n - 2]]).astype(np.int64)
    land = np.ones(n, dtype=bool)
    river = np.zeros(n, dtype=bool)
    river[0] = True
    lake = np.full(n, -1)
    z = np.full(n, 0.5)
    s = climate.ClimateConfig(simulate=True, whittaker=True, diffuse_moisture=True)
    close = climate.water_proximity(sites, SIZE, land, river, lake)
    assert close[0] == 1.0 and np.all(np.diff(close) < 0) and close[-1] < 1e-6
    assert np.isclose(close[3], np.exp(-60.0 / (climate.WATER_DISTANCE * SIZE)))
    biome = climate.biomes(sites, SIZE, land, z, np.zeros(n), off, nbr, np.full(n, 12.0), np.full(n, 300.0),
                           river, lake, s)
    names = [ALL_BIOMES[i].name for i in biome]
    # 300 + 500 x closeness mm: shrubland (over 500 mm) within about 40 units of the river,
    # grassland beyond.
    assert names[:3] == ["shrubland"] * 3 and set(names[3:]) == {"temperate grassland"}, names
    dry = climate.biomes(sites, SIZE, land, z, np.zeros(n), off, nbr, np.full(n, 12.0), np.full(n, 300.0),
                         river, lake, s, riparian_rainfall=0.0)
    assert {ALL_BIOMES[i].name for i in dry} == {"temperate grassland"}
    # Moisture, too, reaches from the river further than cell-to-cell diffusion alone carries it
    # (measured 0.40 against 0.05 three cells away, 60 units).
    rainless = np.zeros(n)
    m = climate.diffused_moisture(sites, SIZE, land, off, nbr, rainless, river, lake, s)
    only_diffused = climate.diffused_moisture(sites, SIZE, land, off, nbr, rainless, river, lake,
                                              s, water_distance=1e-6)
    assert m[0] == 1.0 and np.all(np.diff(m) <= 0) and m[3] > 0.3 > 5 * only_diffused[3]


# -- Whittaker -----------------------------------------------------------------------------------------

HAND_CHECKED = [
    (27.0, 300.0, "tropical rainforest"), (25.0, 200.0, "tropical seasonal forest"), (24.0, 100.0, "savanna"),
    (25.0, 20.0, "subtropical desert"), (12.0, 250.0, "temperate rainforest"),
    (10.0, 150.0, "temperate seasonal forest"), (12.0, 75.0, "shrubland"), (8.0, 40.0, "temperate grassland"),
    (10.0, 10.0, "cold desert"), (0.0, 100.0, "taiga"), (-2.0, 10.0, "cold desert"), (-7.0, 50.0, "tundra"),
    (-20.0, 50.0, "glacier"),
]


@pytest.mark.parametrize("t, p, name", HAND_CHECKED)
def test_whittaker_lookup_matches_hand_checked_points(t, p, name):
    assert ALL_BIOMES[int(climate.whittaker_biome(t, p)[0])].name == name


def test_every_biome_is_reachable_and_has_one_colour():
    t, p = np.meshgrid(np.linspace(-30, 35, 131), np.linspace(0, 500, 201))
    found = set(climate.whittaker_biome(t.ravel(), p.ravel()).tolist())
    land = {b.id for b in WHITTAKER_BIOMES} - {BIOME_IDS["beach"], BIOME_IDS["marsh"], BIOME_IDS["lake"]}
    assert found == land and len(land) == 12
    # Beach, marsh and lake come from the island: a natural island has all three.
    isl = islandkit.generate(islandkit.IslandConfig(seed=1).with_preset("natural"))
    present = set(np.unique(isl.biome[isl.is_land]).tolist())
    assert {BIOME_IDS["beach"], BIOME_IDS["marsh"], BIOME_IDS["lake"]} <= present
    assert np.all(isl.biome[~isl.is_land] == 0) and np.all(isl.biome[isl.is_land] >= 7)
    assert np.all((isl.biome == BIOME_IDS["lake"]) == (isl.is_land & (isl.lake >= 0)))
    colours = [b.color for b in ALL_BIOMES]
    assert len(set(colours)) == len(colours) and [b.id for b in ALL_BIOMES] == list(range(len(ALL_BIOMES)))
    assert isl.biome_names == tuple(b.name for b in ALL_BIOMES) and isl.biome_colors == tuple(colours)


# -- the natural island ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def natural():
    return islandkit.generate(islandkit.IslandConfig(seed=7).with_preset("natural").replace(cells=1500, lloyd=10))


def test_natural_preset_settings_and_validation():
    config = islandkit.IslandConfig().with_preset("natural")
    assert config.climate.simulate and config.climate.whittaker and config.climate.diffuse_moisture
    assert config.relief.weight == 0.5 and config.relief.ridged and config.erosion.erosion_passes == 8
    assert config.erosion.talus == 0.2 and config.erosion.stream_power == 0.5
    with pytest.raises(ConfigError, match="need climate.simulate"):
        islandkit.IslandConfig().replace(simulate=False)
    with pytest.raises(ConfigError, match="climate.wind_direction"):
        islandkit.IslandConfig().replace(wind_direction=400.0)


def test_hydrology_routes_the_climate_rain(natural):
    d = hydrology.drain(natural.sites, natural.area, natural.is_land, natural.elevation, natural.is_freshwater,
                        natural.neighbor_offsets, natural.neighbor_cells, natural.cells.is_border,
                        natural.config.hydrology, rainfall=natural.rainfall)
    assert np.array_equal(d.flow, natural.flow)
    uniform = hydrology.drain(natural.sites, natural.area, natural.is_land, natural.elevation,
                              natural.is_freshwater, natural.neighbor_offsets, natural.neighbor_cells,
                              natural.cells.is_border, natural.config.hydrology)
    assert not np.allclose(uniform.flow, natural.flow)


def test_erosion_incises_the_rivers_and_keeps_land_land_and_drainage_valid():
    config = islandkit.IslandConfig(seed=7).with_preset("natural").replace(cells=1500, lloyd=10)
    before = islandkit.generate(config.replace(erosion_passes=0))
    after = islandkit.generate(config)
    land = after.is_land
    assert np.array_equal(land, before.is_land)
    assert np.all(after.elevation[land] > 0) and after.elevation[land].max() <= 1.0
    assert np.array_equal(after.elevation[~land], before.elevation[~land])
    # Rivers cut down more than the rest of the land.
    lowered = before.elevation - after.elevation
    assert lowered[land & after.river].mean() > lowered[land & ~after.river].mean()
    # The hydrology of the eroded surface: every land cell drains along strictly descending
    # filled heights to an outlet.
    d = hydrology.drain(after.sites, after.area, land, after.elevation, after.is_freshwater, after.neighbor_offsets,
                        after.neighbor_cells, after.cells.is_border, after.config.hydrology, rainfall=after.rainfall)
    assert np.all(d.watershed[land] >= 0)
    step = land & (d.downslope >= 0)
    assert np.all(d.filled_eps[d.downslope[step]] < d.filled_eps[step])
    assert np.array_equal(d.flow, after.flow)


def _erosion_inputs(seed=7, cells=1500, **settings):
    config = islandkit.IslandConfig(seed=seed).with_preset("natural").replace(cells=cells, lloyd=10, **settings)
    before = islandkit.generate(config.replace(erosion_passes=0))
    args = (before.sites, before.canvas_size, before.area, before.is_land, before.elevation, before.cells,
            before.rainfall, config.erosion)
    return before, args


@pytest.mark.parametrize("seed", [7, 3])
def test_erosion_carves_valleys_along_the_rivers(seed):
    # The natural defaults at 2000 cells; heights in metres at the exporters' default height scale.
    config = islandkit.IslandConfig(seed=seed).with_preset("natural").replace(cells=2000, lloyd=10)
    before = islandkit.generate(config.replace(erosion_passes=0))
    after = islandkit.generate(config)
    metres = exporters.ExportOptions().height_scale
    land = after.is_land
    river = land & after.river
    lowered = metres * (before.elevation - after.elevation)
    # Measured (seed 7 / 3): rivers 22 / 23 m lower, the rest of the land 5.9 / 4.9 m (with a tenth
    # of the stream power: 3.4 / 3.3 m).
    assert lowered[river].mean() > 10.0 and lowered[river].mean() > 2.5 * lowered[land & ~river].mean()
    # A valley: each river cell sinks below the mean of its land neighbours, and much more than
    # before erosion (measured 4.5 -> 13.6 m and 3.2 -> 12.5 m).
    cell = np.repeat(np.arange(land.size), np.diff(after.neighbor_offsets))
    nbr = after.neighbor_cells
    on_land = land[nbr]
    count = np.bincount(cell, weights=on_land, minlength=land.size)

    def sunk(z):
        around = np.bincount(cell, weights=np.where(on_land, z[nbr], 0.0), minlength=land.size)
        return metres * (around / np.maximum(count, 1) - z)[river]

    assert sunk(after.elevation).mean() > 8.0 and sunk(after.elevation).mean() > 2.5 * sunk(before.elevation).mean()
    assert np.mean(sunk(after.elevation) > 0) > 0.9


def test_talus_leaves_no_land_slope_steeper_than_the_angle_of_repose():
    before, args = _erosion_inputs(talus=0.04)  # 4 elevation units per canvas size
    z = erosion.erode(*args)
    land = before.is_land
    cell = np.repeat(np.arange(land.size), np.diff(before.neighbor_offsets))
    nbr = before.neighbor_cells
    both = land[cell] & land[nbr]
    run = np.hypot(*(before.sites[cell] - before.sites[nbr]).T) / before.canvas_size

    def steep(e):
        return both & ((e[cell] - e[nbr]) / run > 4.0 * (1 + 1e-9))

    # 175 land neighbour pairs were steeper than 4 elevation units per canvas size; none are now.
    assert steep(before.elevation).sum() > 50 and not steep(z).any()


def test_erosion_without_uplift_never_raises_a_cell_nor_grows_the_land_volume():
    before, args = _erosion_inputs()
    land, area = before.is_land, before.area
    z0 = before.elevation
    after = erosion.erode(*args)
    assert np.all(after <= z0) and np.array_equal(after[~land], z0[~land])
    vol0, vol1 = float(np.sum(area[land] * z0[land])), float(np.sum(area[land] * after[land]))
    assert vol1 <= vol0 and vol1 < vol0  # it erodes, and nothing piles up above the old surface
    # Pass by pass, too.
    prev = z0
    for z in erosion.erosion_passes(*args):
        assert np.all(z <= prev)
        prev = z


def test_erosion_uplift_can_grow_the_land_volume_and_is_validated():
    before, args = _erosion_inputs(uplift=0.02, erosion_passes=4)
    land, area = before.is_land, before.area
    after = erosion.erode(*args)
    assert np.all(after[land] > 0) and after[land].max() <= 1.0
    assert float(np.sum(area[land] * after[land])) > float(np.sum(area[land] * before.elevation[land]))
    assert np.array_equal(after[~land], before.elevation[~land])
    with pytest.raises(ConfigError, match=r"erosion.uplift = -0.1: must be"):
        islandkit.IslandConfig().replace(uplift=-0.1)
    assert islandkit.IslandConfig().erosion.uplift == 0.0


@pytest.mark.parametrize("uplift", [0.0, 0.02])
def test_drainage_invariants_hold_after_every_erosion_pass(uplift):
    before, args = _erosion_inputs(uplift=uplift, erosion_passes=6)
    land = before.is_land
    hyd = before.config.hydrology
    passes = 0
    for z in erosion.erosion_passes(*args):
        passes += 1
        assert np.all(z[land] > 0)
        d = hydrology.drain(before.sites, before.area, land, z, before.is_freshwater, before.neighbor_offsets,
                            before.neighbor_cells, before.cells.is_border, hyd, rainfall=before.rainfall)
        assert np.all(d.watershed[land] >= 0)
        step = land & (d.downslope >= 0)
        assert np.all(d.filled_eps[d.downslope[step]] < d.filled_eps[step])
        # Every land cell reaches an outlet (a cell whose downslope is the sea or none) by following downslope.
        cur = np.flatnonzero(land)
        for _ in range(land.sum() + 1):
            nxt = d.downslope[cur]
            moving = (nxt >= 0) & land[np.maximum(nxt, 0)]
            if not moving.any():
                break
            cur = np.where(moving, nxt, cur)
            cur = cur[moving]
        else:
            raise AssertionError("a drainage path does not end")
    assert passes == 6


def test_diffused_moisture_is_normalised_and_wettest_on_water(natural):
    m = natural.moisture
    land = natural.is_land
    assert m.min() >= 0 and np.isclose(m[land].max(), 1.0) and np.all(m[~land] == 0)
    wet = land & (natural.river | (natural.lake >= 0))
    assert m[wet].mean() > m[land & ~wet].mean()


def test_reference_preset_is_unchanged_and_climate_off_changes_nothing():
    reference = islandkit.IslandConfig().with_preset("reference")
    ref = islandkit.generate(reference, seed=3, cells=800, lloyd=5)
    assert "rainfall" not in ref.cell_data and "temperature" not in ref.cell_data
    assert ref.biome_names == tuple(b.name for b in BIOMES)
    assert np.array_equal(ref.biome, classify(ref.is_land, ref.elevation, ref.moisture))
    other = islandkit.generate(reference, seed=3, cells=800, lloyd=5, wind_direction=90.0, latitude=-10.0,
                               talus=0.5)
    assert list(other.cell_data) == list(ref.cell_data)
    for name in ref.cell_data:
        assert np.array_equal(ref.cell_data[name], other.cell_data[name]), name
    assert islandkit.pipeline.optional_attributes() >= {"rainfall", "temperature"}
    assert not islandkit.pipeline.optional_attributes() & {"moisture", "biome", "elevation"}


_DIGEST = """
import hashlib, islandkit
isl = islandkit.generate(islandkit.IslandConfig(seed=11).with_preset("natural").replace(cells=1200, lloyd=5))
h = hashlib.sha256()
for name in isl.cell_data:
    h.update(name.encode()); h.update(isl.cell_data[name].tobytes())
print(h.hexdigest())
"""


def test_natural_islands_are_identical_across_processes():
    # A fresh process (its own hash seed, nothing imported before) and this one agree.
    runs = [subprocess.run([sys.executable, "-c", _DIGEST], capture_output=True, text=True, timeout=300, cwd=REPO)]
    assert runs[0].returncode == 0, runs[0].stderr
    local = {}
    exec(compile(_DIGEST.replace("print(h.hexdigest())", "out = h.hexdigest()"), "digest", "exec"), local)
    assert local["out"] == runs[0].stdout.strip()


def test_a_natural_export_validates_everywhere(natural, tmp_path):
    written = exporters.export(natural, "all", tmp_path, "nat", texture_size=128, heightmap_size=65,
                               preview_size=128, scatter_max=500)
    names = {p.name for p in written}
    assert {"nat.regions.json", "nat.geojson", "nat.glb"} <= names
    doc = json.loads((tmp_path / "nat.regions.json").read_text(encoding="utf-8"))
    errors = list(regions_validator().iter_errors(doc))
    assert errors == [], errors[:3]
    assert [b["name"] for b in doc["biomes"]] == [b.name for b in ALL_BIOMES]
    assert {"rainfall", "temperature"} <= set(doc["regions"][0])
    geo = json.loads((tmp_path / "nat.geojson").read_text(encoding="utf-8"))
    errors = list(geojson_validator().iter_errors(geo))
    assert errors == [], errors[:3]
    issues = gltf_validator_report(tmp_path / "nat.glb")["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"][:3]
    # The texture paints the Whittaker colours.
    from PIL import Image

    rgb = {tuple(c) for c in np.asarray(Image.open(tmp_path / "nat.png").convert("RGB")).reshape(-1, 3).tolist()}
    present = [b for b in ALL_BIOMES if b.id in set(np.unique(natural.biome).tolist())]
    assert all(tuple(int(b.color[k:k + 2], 16) for k in (1, 3, 5)) in rgb for b in present[:3])
    usd = [p for p in written if p.suffix in (".usda", ".usdc", ".usd")]
    if usd:
        pytest.importorskip("pxr")
        from helpers import assert_usd_valid

        for path in usd:
            assert_usd_valid(path)


# -- importers on a natural export -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def natural_glb(natural, tmp_path_factory):
    out = tmp_path_factory.mktemp("natural_glb")
    (path,) = exporters.export(natural, "gltf", out, "nat", texture_size=256, heightmap_size=65)
    return path


def _natural_bounds(natural):
    from exporters import ExportOptions
    from exporters.mesh import build_mesh

    opts = ExportOptions(texture_size=256, heightmap_size=65)
    return build_mesh(natural, opts).bounds, natural.canvas_size * opts.meters_per_unit


@pytest.mark.importer
def test_blender_imports_a_natural_glb_at_its_size_with_the_texture(natural, natural_glb):
    from helpers import blender_summary

    summary = blender_summary(natural_glb)
    ((lo_x, lo_y, lo_z), (hi_x, hi_y, hi_z)), side = _natural_bounds(natural)
    bbox = summary["bbox"]
    # Blender is Z-up: the +Y-up glTF island lies on XY, its height along +Z.
    np.testing.assert_allclose(bbox["dimensions"], [hi_x - lo_x, hi_z - lo_z, hi_y - lo_y], rtol=1e-6)
    np.testing.assert_allclose(bbox["dimensions"][:2], [side, side], rtol=1e-6)
    island = next(m for m in summary["meshes"] if m["object"] == "Island")
    assert island["color_attributes"] and island["uv_layers"]
    (material,) = [m for m in summary["materials"] if m["name"] in island["materials"]]
    (image,) = [i for i in summary["images"] if i["name"] == material["base_color_image"]]
    assert image["size"] == [256, 256]


@pytest.mark.importer
def test_godot_imports_a_natural_glb(natural, natural_glb):
    from helpers import godot_summary

    summary = godot_summary(natural_glb)
    (lo, hi), _ = _natural_bounds(natural)
    island = {m["name"]: m for m in summary["mesh_instances"]}["Island"]
    np.testing.assert_allclose(island["aabb_position"], lo, atol=1e-2)
    np.testing.assert_allclose(island["aabb_size"], hi - lo, rtol=1e-5)
    (surface,) = island["surfaces"]
    assert surface["albedo_texture"] == [256, 256]
    assert surface["vertices"] > 0


# -- climate in metres ---------------------------------------------------------------------------------


def _windward_leeward(island) -> float:
    """Mean rain on the land's windward (west: the wind blows towards +x) half over its lee half."""
    x, land = island.sites[:, 0], island.is_land
    mid = np.median(x[land])
    return island.rainfall[land & (x < mid)].mean() / island.rainfall[land & (x >= mid)].mean()


def test_rain_shadow_in_metres_is_weak_on_a_low_island_and_strong_on_a_mountain():
    def island(height):
        config = islandkit.IslandConfig(seed=3).with_preset("natural").replace(
            cells=3000, lloyd=5, metres_per_elevation=height, moisture_scale_height=2200.0)
        return islandkit.generate(config)

    low, high = _windward_leeward(island(150.0)), _windward_leeward(island(2000.0))
    assert 1.0 < low < 1.6 and high > 2.0 and high > low + 0.8


def test_beach_width_in_metres_gives_the_same_beach_share_at_any_cell_count():
    def beach_share(cells):
        config = islandkit.IslandConfig(seed=3).with_preset("natural").replace(cells=cells, lloyd=5, beach_width=25.0)
        isl = islandkit.generate(config)
        beach = isl.biome == isl.biome_names.index("beach")
        return isl.area[beach].sum() / isl.area[isl.is_land].sum()

    coarse, fine = beach_share(8000), beach_share(32000)
    assert coarse > 0.01 and 0.8 < fine / coarse < 1.25
