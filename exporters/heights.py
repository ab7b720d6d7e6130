"""Metres: the one rule from cell elevation to height, and from canvas units to metres, that every 3D and height format shares."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.options import OptionSpec, option

__all__ = ["HeightOptions", "UnitsOptions", "elevation_to_metres"]


@dataclass(frozen=True)
class HeightOptions(OptionSpec):
    """How elevation in [-1, 1] becomes metres."""

    height_scale: float = option(150.0, "metres of height at elevation 1", low=0.0, high=1e6, low_open=True,
                                 metavar="M")
    depth_scale: float = option(0.25, "sea depth at elevation -1 as a fraction of the height scale",
                                low=0.0, high=100.0, low_open=True, metavar="F")


@dataclass(frozen=True)
class UnitsOptions(OptionSpec):
    """How canvas units become metres."""

    meters_per_unit: float = option(1.0, "metres per canvas unit", low=0.0, high=1e6, low_open=True, metavar="M")


def elevation_to_metres(elevation: np.ndarray, heights) -> np.ndarray:
    """Metres above sea level for elevations in [-1, 1].

    Land (``e > 0``) rises to ``height_scale`` at ``e = 1``; the sea floor (``e < 0``) sinks to
    ``-depth_scale * height_scale`` at ``e = -1``, so both follow one scale and the coast is at 0 m.

    Parameters
    ----------
    elevation : (n,) float64, ``island.elevation`` or values interpolated from it
    heights : HeightOptions (or any object with ``height_scale`` and ``depth_scale``)

    Returns
    -------
    metres : (n,) float64
    """
    e = np.asarray(elevation, dtype=np.float64)
    return np.where(e > 0.0, e, e * heights.depth_scale) * heights.height_scale
