"""generate(): the public Island surface, immutability, degenerate islands and determinism."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import islandkit

ARRAYS = ("sites", "area", "corners", "polygon_offsets", "polygon_corners", "neighbor_offsets", "neighbor_cells",
          "edge_corners", "edge_cells", "is_land", "elevation", "is_freshwater", "moisture", "biome")


def test_public_surface(small_island):
    isl = small_island
    n = isl.n_cells
    assert n == 600 and isl.seed == 7
    assert isl.sites.shape == (n, 2) and isl.area.shape == (n,)
    for name in ("is_land", "is_freshwater"):
        assert getattr(isl, name).dtype == bool and getattr(isl, name).shape == (n,)
    for name in ("elevation", "moisture"):
        assert getattr(isl, name).dtype == np.float64 and getattr(isl, name).shape == (n,)
    assert isl.biome.shape == (n,) and isl.biome.max() < len(isl.biome_names) == len(isl.biome_colors)
    assert isl.cell_polygon(0).shape[1] == 2 and isl.neighbors(0).ndim == 1
    assert isl.config.sites.cells == 600


def test_island_is_immutable(small_island):
    for name in ARRAYS:
        with pytest.raises(ValueError):
            getattr(small_island, name)[0] = 0
    with pytest.raises(AttributeError):
        small_island.elevation = None  # type: ignore[misc]


def test_attributes_are_in_range_and_consistent(default_island):
    isl = default_island
    assert np.isfinite(isl.elevation).all() and np.isfinite(isl.moisture).all()
    assert (isl.elevation[isl.is_land] > 0).all() and (isl.elevation[isl.is_land] <= 1).all()
    assert (isl.elevation[~isl.is_land] < 0).all() and (isl.elevation[~isl.is_land] >= -1).all()
    assert isl.elevation.max() == 1.0 and isl.elevation.min() == -1.0
    assert (isl.moisture >= 0).all() and (isl.moisture <= 1).all() and (isl.moisture[~isl.is_land] == 0).all()
    assert not (isl.is_freshwater & ~isl.is_land).any()
    assert (isl.biome[~isl.is_land] == 0).all() and (isl.biome[isl.is_land] > 0).all()


def test_the_seeds_moisture_is_one_on_freshwater():
    # The seed's moisture falls off with distance to freshwater; the default island's is rain diffused
    # over the land, where a lake is as wet as its shore.
    isl = islandkit.generate(islandkit.IslandConfig().with_preset("reference"), seed=7, cells=2000)
    assert isl.is_freshwater.any() and (isl.moisture[isl.is_freshwater] == 1.0).all()


def test_default_island_has_one_dominant_landmass(default_island):
    isl = default_island
    assert 0.15 < isl.land_fraction < 0.7
    # Flood-fill land over the adjacency: the largest component holds most of the land.
    land = isl.is_land
    label = -np.ones(isl.n_cells, dtype=int)
    sizes = []
    for start in np.flatnonzero(land):
        if label[start] >= 0:
            continue
        stack, count = [start], 0
        label[start] = len(sizes)
        while stack:
            c = stack.pop()
            count += 1
            for j in isl.neighbors(c):
                if land[j] and label[j] < 0:
                    label[j] = len(sizes)
                    stack.append(j)
        sizes.append(count)
    assert max(sizes) > 0.8 * land.sum()


@pytest.mark.parametrize(
    "overrides",
    [
        dict(threshold=5.0),          # no land at all
        dict(threshold=-5.0),         # all land
        dict(target_elevation=1.0, tolerance=0.0),  # no freshwater candidate
        dict(fraction=1.0),
        dict(cells=16, lloyd=0),
        dict(sampling="poisson", lloyd=0),
    ],
    ids=str,
)
def test_degenerate_configs_give_valid_islands(overrides):
    isl = islandkit.generate(seed=5, **{"cells": 300, "lloyd": 5, **overrides})
    assert np.isfinite(isl.elevation).all() and np.isfinite(isl.moisture).all()
    assert abs(isl.area.sum() / isl.canvas_size**2 - 1) < 1e-9
    assert isl.polygon_sizes.min() >= 3
    assert (isl.elevation >= -1).all() and (isl.elevation <= 1).all()


def test_one_land_cell():
    # Land stages do not change the sites, so pick a threshold between the two sites nearest the centre.
    reference = islandkit.IslandConfig().with_preset("reference")
    sites = islandkit.generate(reference, seed=5, cells=400, lloyd=5).sites
    d = np.sort(np.hypot(*(sites - 750.0).T)) / 750.0
    threshold = 1.0 - 0.5 * (d[0] + d[1])
    isl = islandkit.generate(reference, seed=5, cells=400, lloyd=5, threshold=threshold, noise_amplitude=0.0)
    assert isl.is_land.sum() == 1
    assert isl.elevation[isl.is_land].tolist() == [1.0]


def test_no_land_and_all_land(no_land_island, all_land_island):
    assert not no_land_island.is_land.any() and (no_land_island.elevation == -1).all()
    assert all_land_island.is_land.all() and all_land_island.elevation.max() == 1.0
    assert (all_land_island.elevation > 0).all()


def test_same_config_same_arrays_and_different_seeds_differ():
    a = islandkit.generate(seed=3, cells=400, lloyd=5)
    b = islandkit.generate(seed=3, cells=400, lloyd=5)
    c = islandkit.generate(seed=4, cells=400, lloyd=5)
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.sites, c.sites) and not np.array_equal(a.is_land, c.is_land)


def test_seeds_that_share_a_perlin_base_still_differ():
    """pnoise2's base has 256 values, so among a few hundred seeds two draw the same one; the
    seed-drawn offset into the field still gives them different coasts."""
    from islandkit.stage import stage_rng
    from islandkit.terrain import LAND_STAGE, LandConfig, land_mask, noise_offsets

    first_of_base: dict[int, int] = {}
    for seed in range(2000):
        offsets = noise_offsets(stage_rng(seed, LAND_STAGE))
        if offsets[2] in first_of_base:
            a, b = first_of_base[offsets[2]], seed
            break
        first_of_base[offsets[2]] = seed
    oa, ob = noise_offsets(stage_rng(a, LAND_STAGE)), noise_offsets(stage_rng(b, LAND_STAGE))
    assert oa[2] == ob[2] and a != b  # the same permutation base
    sites = np.random.default_rng(0).uniform(0, 1500, (3000, 2))  # the same sites for both
    settings = LandConfig()
    assert not np.array_equal(land_mask(sites, 1500.0, settings, oa), land_mask(sites, 1500.0, settings, ob))
    # Without the offsets the base alone would make them the same island:
    assert np.array_equal(land_mask(sites, 1500.0, settings, (0.0, 0.0, oa[2])),
                          land_mask(sites, 1500.0, settings, (0.0, 0.0, ob[2])))


def _digest_script(seed: int) -> str:
    return textwrap.dedent(f"""
        import hashlib, islandkit
        isl = islandkit.generate(seed={seed}, cells=500, lloyd=8)
        h = hashlib.sha256()
        for name in {ARRAYS!r}:
            h.update(getattr(isl, name).tobytes())
        print(h.hexdigest())
    """)


def _digest_here(seed: int) -> str:
    local: dict = {}
    exec(compile(_digest_script(seed).replace("print(h.hexdigest())", "out = h.hexdigest()"), "digest", "exec"), local)
    return local["out"] + "\n"


def test_determinism_across_processes():
    # A fresh process (its own hash seed, nothing imported before) and this one agree.
    fresh = subprocess.run([sys.executable, "-c", _digest_script(21)], capture_output=True, text=True, check=True).stdout
    assert fresh == _digest_here(21) != _digest_here(22)
