"""Freshwater cells in a mid-elevation band, and moisture from the distance to the nearest freshwater."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .attributes import Attribute
from .settings import ConfigError, Settings, setting
from .stage import Stage

__all__ = ["WaterConfig", "freshwater", "moisture", "IS_FRESHWATER", "MOISTURE", "FRESHWATER_STAGE",
           "MOISTURE_STAGE"]

@dataclass(frozen=True)
class WaterConfig(Settings):
    """Freshwater: a random ``fraction`` of the land cells whose elevation is within
    ``tolerance`` of ``target_elevation`` (strictly)."""

    group = "water"
    error = ConfigError

    target_elevation: float = setting(0.5, "centre of the elevation band freshwater sources lie in", low=0.0, high=1.0)
    tolerance: float = setting(0.1, "half width of that elevation band", low=0.0, high=1.0)
    fraction: float = setting(0.2, "share of the band's land cells that become freshwater", low=0.0, high=1.0)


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


IS_FRESHWATER = Attribute("is_freshwater", "bool", "whether the cell is a freshwater source (seed 5.5)")
MOISTURE = Attribute("moisture", "float", "on land 1 minus the distance to the nearest freshwater over its "
                     "maximum; 0 at sea", minimum=0.0, maximum=1.0, decimals=6)
# Stream 2: the third of the seed's three streams.
FRESHWATER_STAGE = Stage("freshwater", freshwater, reads=("elevation", "is_land"), writes=(IS_FRESHWATER,),
                         group="water", settings=WaterConfig, random=True, stream=2)
MOISTURE_STAGE = Stage("moisture", moisture, reads=("sites", "is_land", "is_freshwater"), writes=(MOISTURE,))
