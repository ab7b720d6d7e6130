"""Shared fixtures: a few small islands, generated once per test session; no batch fault hook leaks into a test."""
from __future__ import annotations

import pytest

import islandkit
from helpers import BATCH_TEST_HOOKS
from islandkit.publish import _HOOK_PUBLISH_STALL, _HOOK_STAGE_STALL


@pytest.fixture(scope="session")
def small_island() -> islandkit.Island:
    """Seed 7, 600 cells, 10 Lloyd iterations, the default (uplift) island: quick, with land, sea,
    rivers, lakes and the climate's biomes."""
    return islandkit.generate(seed=7, cells=600, lloyd=10)


@pytest.fixture(scope="session")
def default_island() -> islandkit.Island:
    """Seed 7 at 2000 cells with the default 50 Lloyd iterations and the default (uplift) terrain."""
    return islandkit.generate(seed=7, cells=2000)


@pytest.fixture(scope="session")
def no_land_island() -> islandkit.Island:
    # Only the seed's threshold on falloff + noise can leave no land (a shape template keeps its land share).
    return islandkit.generate(islandkit.IslandConfig().with_preset("reference"), seed=3, cells=200, lloyd=5,
                              threshold=5.0)


@pytest.fixture(scope="session")
def all_land_island() -> islandkit.Island:
    return islandkit.generate(islandkit.IslandConfig().with_preset("reference"), seed=3, cells=200, lloyd=5,
                              threshold=-5.0)


@pytest.fixture(autouse=True)
def _no_batch_hooks(monkeypatch):
    """The worker's and the publish's fault-injection variables are set only by the tests that set them."""
    for var in (*BATCH_TEST_HOOKS, _HOOK_PUBLISH_STALL, _HOOK_STAGE_STALL):
        monkeypatch.delenv(var, raising=False)
