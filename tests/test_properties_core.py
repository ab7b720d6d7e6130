"""Property-based: over seeds and every config field's range, the island's invariants hold."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import islandkit

from islandkit.config import MAX_SEED, MIN_CELLS, setting_infos

#: Ranges narrowed from the declared ones only to bound the work of one example (cells, steps and
#: sweeps cost time, not correctness); every other setting is drawn from its declared range.
BOUNDED = {
    "cells": st.integers(MIN_CELLS, 1500),
    "lloyd_iterations": st.integers(0, 60),
    "size": st.floats(1.0, 1e6),
    "erosion_passes": st.integers(0, 3),
    "moisture_sweeps": st.integers(0, 20),
    "rain_smoothing": st.integers(0, 5),
    "octaves": st.integers(1, 8),
    "relief_octaves": st.integers(1, 8),
    "max_steps": st.integers(1, 20),
    "network_iterations": st.integers(1, 5),
    "coast_octaves": st.integers(1, 6),
}


def every_setting() -> dict:
    """A strategy per island setting, from its declaration (``SettingInfo.strategy``)."""
    drawn = {info.name: BOUNDED[info.name] if info.name in BOUNDED else info.strategy() for info in setting_infos()}
    return {"seed": st.integers(0, MAX_SEED), **drawn}


configs = st.fixed_dictionaries(every_setting())


def test_the_property_tests_draw_every_declared_setting():
    assert set(every_setting()) == {"seed", *(info.name for info in setting_infos())}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configs)
def test_island_invariants_hold_for_any_allowed_config(overrides):
    size = overrides["size"]
    # Keep the work per example bounded: many cells with many Lloyd steps cost seconds.
    overrides["lloyd_iterations"] = min(overrides["lloyd_iterations"], 60_000 // overrides["cells"])
    if not overrides["simulate"]:  # the climate group's one rule between its settings
        overrides["diffuse_moisture"] = overrides["whittaker"] = False
    isl = islandkit.generate(**overrides)
    n = isl.n_cells
    assert n == overrides["cells"]
    # geometry
    assert abs(isl.area.sum() / size**2 - 1) < 1e-9
    assert (isl.area > 0).all()
    assert isl.polygon_sizes.min() >= 3
    assert isl.corners.min() >= 0 and isl.corners.max() <= size
    assert ((isl.sites > 0) & (isl.sites < size)).all()
    deg = np.diff(isl.neighbor_offsets)
    assert deg.min() >= 1
    pairs = {(i, j) for i in range(0, n, max(1, n // 50)) for j in isl.neighbors(i)}
    assert all(i in isl.neighbors(j) for i, j in pairs)
    # attributes
    for arr in (isl.elevation, isl.moisture):
        assert np.isfinite(arr).all()
    assert (isl.elevation >= -1).all() and (isl.elevation <= 1).all()
    assert (isl.elevation[isl.is_land] > 0).all() and (isl.elevation[~isl.is_land] < 0).all()
    assert (isl.moisture >= 0).all() and (isl.moisture <= 1).all()
    assert not (isl.is_freshwater & ~isl.is_land).any()
    assert isl.biome.max() < len(isl.biome_names)
    assert ((isl.biome == 0) == ~isl.is_land).all()
    for name in ("rainfall", "temperature", "uplift"):  # the optional stages' values, where they ran
        if name in isl.cell_data:
            assert np.isfinite(isl.cell_data[name]).all(), name
    if "rainfall" in isl.cell_data:
        assert (isl.rainfall >= 0).all()
