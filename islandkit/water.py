"""Freshwater cells in a mid-elevation band, and moisture from the distance to the nearest freshwater."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .config import WaterConfig

__all__ = ["freshwater", "moisture"]


def freshwater(elevation: np.ndarray, is_land: np.ndarray, water: WaterConfig, rng: np.random.Generator) -> np.ndarray:
    """A random ``fraction`` of the land cells with ``|elevation - target| < tolerance`` (seed, 5.5).

    As in the seed, at least one candidate is taken whenever there are candidates and the fraction is
    above zero, so a small island still gets a spring.

    Returns
    -------
    is_freshwater : (n,) bool
    """
    candidates = np.flatnonzero(is_land & (np.abs(elevation - water.target_elevation) < water.tolerance))
    result = np.zeros(len(elevation), dtype=bool)
    if len(candidates) == 0 or water.fraction == 0.0:
        return result
    k = max(1, int(len(candidates) * water.fraction))
    result[rng.choice(candidates, size=k, replace=False)] = True
    return result


def moisture(sites: np.ndarray, is_land: np.ndarray, is_freshwater: np.ndarray) -> np.ndarray:
    """``1 - d / d_max`` on land, ``d`` the distance to the nearest freshwater cell (seed, 5.6).

    ``d_max`` is the largest such distance over the land; where it is 0 (every land cell is
    freshwater) all land is fully moist. Without freshwater, and at sea, moisture is 0.

    Returns
    -------
    moisture : (n,) float64 in [0, 1]
    """
    result = np.zeros(len(sites))
    land_idx = np.flatnonzero(is_land)
    if len(land_idx) == 0 or not is_freshwater.any():
        return result
    d, _ = cKDTree(sites[is_freshwater]).query(sites[land_idx])
    result[land_idx] = 1.0 - d / max(float(d.max()), 1e-12)
    return result
