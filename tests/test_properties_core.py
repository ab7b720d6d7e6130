"""Property-based: over seeds and every config field's range, the island's invariants hold."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import islandkit

configs = st.fixed_dictionaries(
    {
        "seed": st.integers(0, islandkit.config.MAX_SEED),
        "cells": st.integers(islandkit.config.MIN_CELLS, 1500),
        "lloyd": st.integers(0, 60),
        "sampling": st.sampled_from(["uniform", "poisson"]),
        "size": st.floats(1.0, 1e6),
        "noise_scale": st.floats(1.0, 5000.0),
        "octaves": st.integers(1, 8),
        "persistence": st.floats(0.0, 1.0),
        "lacunarity": st.floats(1.0, 4.0),
        "noise_amplitude": st.floats(0.0, 3.0),
        "threshold": st.floats(-2.0, 2.0),  # from "all land" to "no land"
        "falloff": st.floats(0.1, 5.0),
        "target_elevation": st.floats(0.0, 1.0),
        "tolerance": st.floats(0.0, 1.0),
        "fraction": st.floats(0.0, 1.0),
    }
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configs)
def test_island_invariants_hold_for_any_allowed_config(overrides):
    size = overrides["size"]
    # Keep the work per example bounded: many cells with many Lloyd steps cost seconds.
    overrides["lloyd"] = min(overrides["lloyd"], 60_000 // overrides["cells"])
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
