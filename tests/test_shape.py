"""Island shapes: templates drawn from the seed make islands of the asked land share that differ by seed,
stay the same island at any cell count, and leave the seed's radial island alone by default."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

import islandkit
from islandkit import ConfigError, IslandConfig
from islandkit.metrics import land_iou
from islandkit.shape import TEMPLATES, ShapeConfig, shape

#: The seed report's pipeline, whose stages these tests measure (the default island is the uplift terrain).
REFERENCE = islandkit.IslandConfig().with_preset("reference")

CELLS = 8000
SEEDS = range(1, 9)
_CACHE: dict = {}


def island(seed: int, island_shape: str = "auto", cells: int = CELLS, **settings):
    """A shape template on the seed's distance-to-sea elevation, with 5 Lloyd steps: the outline is a
    function of the sites' positions only, and evenly spread sites are all it needs."""
    key = (seed, island_shape, cells, tuple(sorted(settings.items())))
    if key not in _CACHE:
        config = IslandConfig(seed=seed).with_preset("reference").replace(island_shape=island_shape, cells=cells,
                                                                          lloyd_iterations=5, **settings)
        _CACHE[key] = islandkit.generate(config)
    return _CACHE[key]


def land_share(isl) -> float:
    return float(isl.area[isl.is_land].sum() / isl.area.sum())


def land_components(isl) -> int:
    """Connected pieces of land over the cells' adjacency."""
    owner = np.repeat(np.arange(isl.n_cells), np.diff(isl.neighbor_offsets))
    both = isl.is_land[owner] & isl.is_land[isl.neighbor_cells]
    graph = csr_matrix((np.ones(int(both.sum())), (owner[both], isl.neighbor_cells[both])),
                       shape=(isl.n_cells, isl.n_cells))
    count, labels = connected_components(graph, directed=False)
    return len(np.unique(labels[isl.is_land]))


def template_of(seed: int) -> str:
    """The template ``auto`` draws for ``seed``, read from the stage's own stream."""
    from islandkit.shape import STAGE, _draw
    from islandkit.stage import stage_rng
    return _draw(ShapeConfig(island_shape="auto"), stage_rng(seed, STAGE)).template


@pytest.mark.parametrize("template", TEMPLATES)
@pytest.mark.parametrize("share", [0.2, 0.35])
def test_every_template_makes_the_asked_land_share_and_no_land_on_the_canvas_border(template, share):
    for seed in (1, 2):
        isl = island(seed, template, 4000, land_share=share)
        assert abs(land_share(isl) - share) < 0.03, (seed, land_share(isl))
        assert not isl.is_land[isl.cells.is_border].any()


@pytest.mark.parametrize("template", TEMPLATES)
def test_uplift_is_zero_off_land_within_zero_and_one_and_reaches_one(template):
    isl = island(3, template, 4000)
    up = isl.uplift
    assert up.dtype == np.float64 and up.shape == (isl.n_cells,)
    assert np.isfinite(up).all() and (up >= 0).all() and (up <= 1).all()
    assert (up[~isl.is_land] == 0).all()
    assert up.max() == 1.0
    assert (up[isl.is_land] > 0).mean() > 0.99


def test_uplift_rises_inland_from_the_coast():
    # Coastal land cells (a sea neighbour) have far less uplift than the land as a whole.
    for seed in SEEDS:
        isl = island(seed)
        owner = np.repeat(np.arange(isl.n_cells), np.diff(isl.neighbor_offsets))
        coast = np.zeros(isl.n_cells, dtype=bool)
        coast[owner[isl.is_land[owner] & ~isl.is_land[isl.neighbor_cells]]] = True
        assert np.median(isl.uplift[coast]) < 0.1
        assert np.median(isl.uplift[isl.is_land & ~coast]) > 3 * np.median(isl.uplift[coast])


def test_the_same_config_makes_the_same_island_bit_for_bit():
    config = IslandConfig(seed=11).with_preset("reference").replace(island_shape="auto", cells=3000)
    a, b = islandkit.generate(config), islandkit.generate(config)
    assert np.array_equal(a.is_land, b.is_land)
    assert a.uplift.tobytes() == b.uplift.tobytes()
    assert a.elevation.tobytes() == b.elevation.tobytes()


def test_shape_is_a_pure_function_of_sites_settings_and_stream():
    sites = np.random.default_rng(0).uniform(0, 1500, size=(2000, 2))
    settings = ShapeConfig(island_shape="massif")
    one = shape(sites, 1500.0, settings, np.random.default_rng(5))
    two = shape(sites, 1500.0, settings, np.random.default_rng(5))
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])
    assert shape(sites, 1500.0, ShapeConfig(island_shape="radial"), np.random.default_rng(5)) is None


def test_auto_draws_different_templates_for_different_seeds():
    drawn = [template_of(s) for s in SEEDS]
    assert len(set(drawn)) >= 4, drawn
    assert {template_of(s) for s in range(1, 60)} == set(TEMPLATES)


def test_islands_of_different_seeds_differ():
    islands = [island(s) for s in SEEDS]
    ious = [land_iou(a, b, resolution=256) for k, a in enumerate(islands) for b in islands[k + 1:]]
    assert np.median(ious) <= 0.60, np.median(ious)


def test_the_same_seed_at_8000_and_50000_cells_is_the_same_island():
    coarse, fine = island(4, cells=8000), island(4, cells=50_000)
    assert land_iou(coarse, fine, resolution=256) >= 0.95
    assert abs(land_share(coarse) - land_share(fine)) < 0.01


@pytest.mark.parametrize("seed", SEEDS)
def test_an_archipelago_is_at_least_three_islands(seed):
    assert land_components(island(seed, "archipelago", 4000)) >= 3


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_satellites_are_a_main_island_with_islets(seed):
    isl = island(seed, "satellites", 4000)
    assert land_components(isl) >= 3


def test_an_atoll_keeps_its_lagoon_as_sea():
    for seed in (1, 2, 3):
        isl = island(seed, "atoll", 4000)
        land = isl.sites[isl.is_land]
        centre = land.mean(axis=0)
        near = np.hypot(*(isl.sites - centre).T) < 100.0
        assert not isl.is_land[near].any()


def test_radial_leaves_the_seeds_island_exactly_as_it_was():
    plain = islandkit.generate(REFERENCE, seed=5, cells=3000)
    radial = islandkit.generate(IslandConfig(seed=5).with_preset("reference").replace(island_shape="radial", cells=3000))
    assert REFERENCE.shape.island_shape == "radial" and IslandConfig().shape.island_shape == "auto"
    for name in ("is_land", "elevation", "moisture", "biome"):
        assert getattr(plain, name).tobytes() == getattr(radial, name).tobytes(), name
    assert "uplift" not in radial.cell_data


def test_a_template_leaves_the_other_stages_streams_alone():
    # The elevation stage measures the distance to the template's coast.
    isl = island(2)
    assert (isl.elevation[isl.is_land] > 0).all() and (isl.elevation[~isl.is_land] < 0).all()


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"island_shape": "blob"}, "shape.island_shape"),
        ({"land_share": 0.9}, "shape.land_share"),
        ({"land_share": 0.01}, "shape.land_share"),
        ({"coast_roughness": -0.1}, "shape.coast_roughness"),
        ({"coast_wavelength": 0.0}, "shape.coast_wavelength"),
        ({"coast_wavelength": float("nan")}, "shape.coast_wavelength"),
        ({"coast_octaves": 0}, "shape.coast_octaves"),
        ({"shape_margin": 0.5}, "shape.shape_margin"),
        ({"uplift_noise": 3.0}, "shape.uplift_noise"),
        ({"uplift_wavelength": -5.0}, "shape.uplift_wavelength"),
    ],
)
def test_bad_shape_settings_are_refused_in_one_line_naming_them(overrides, field):
    with pytest.raises(ConfigError) as err:
        IslandConfig().with_preset("reference").replace(**overrides)
    assert str(err.value).startswith(field + " = ") and "\n" not in str(err.value)


def test_shape_settings_are_in_canvas_units_and_shares():
    infos = {info.name: info for info in ShapeConfig.infos()}
    assert infos["coast_wavelength"].unit == infos["uplift_wavelength"].unit == "canvas units"
    assert (infos["land_share"].low, infos["land_share"].high) == (0.05, 0.8)
    assert infos["island_shape"].choices == ("radial", "auto", *TEMPLATES)
