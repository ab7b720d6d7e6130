"""Land and elevation per cell: radial falloff plus Perlin noise for the coast, distance to the sea for height."""
from __future__ import annotations

from dataclasses import dataclass

import noise
import numpy as np
from scipy.spatial import cKDTree

from .attributes import Attribute
from .settings import ConfigError, Settings, setting
from .stage import Stage
from .threads import island_threads

__all__ = ["LandConfig", "noise_offsets", "land_mask", "land", "elevation", "coastal", "IS_LAND", "ELEVATION",
           "LAND_STAGE", "ELEVATION_STAGE"]

@dataclass(frozen=True)
class LandConfig(Settings):
    """Land mask: ``1 - d**falloff + noise_amplitude * perlin(x / noise_scale) > threshold``.

    ``d`` is the distance from the canvas centre divided by half the canvas size (1 at the middle of
    each edge), ``perlin`` is ``noise.pnoise2`` summed over ``octaves``.
    """

    group = "land"
    error = ConfigError

    noise_scale: float = setting(300.0, "Perlin wavelength of the coastline noise", low=1e-3, high=1e7,
                                 unit="canvas units")
    octaves: int = setting(4, "Perlin octaves of the coastline noise", low=1, high=16)
    persistence: float = setting(0.5, "amplitude kept from one Perlin octave to the next", low=0.0, high=1.0)
    lacunarity: float = setting(2.0, "frequency step from one Perlin octave to the next", low=1.0, high=8.0)
    noise_amplitude: float = setting(0.5, "weight of the Perlin noise against the radial falloff", low=0.0, high=10.0)
    threshold: float = setting(0.3, "land where falloff plus noise exceeds this (higher: less land)",
                               low=-10.0, high=10.0)
    falloff: float = setting(1.0, "exponent of the radial falloff (1: a cone)", low=0.0, high=10.0, low_open=True)


# pnoise2 repeats every 1024 noise units by default; offsets are drawn inside one period.
_NOISE_PERIOD = 1024


def noise_offsets(rng: np.random.Generator) -> tuple[float, float, int]:
    """Seed-derived shift into the Perlin field and a permutation ``base``.

    ``base`` alone has 256 values, so distinct seeds would repeat coastlines; the continuous
    offset makes every seed read a different window of the field.
    """
    ox, oy = rng.uniform(0.0, _NOISE_PERIOD, size=2)
    return float(ox), float(oy), int(rng.integers(0, 256))


def land_mask(sites: np.ndarray, size: float, land: LandConfig, offsets: tuple[float, float, int]) -> np.ndarray:
    """Which sites are land: ``1 - d**falloff + amplitude * perlin > threshold`` (seed, section 7.3).

    Parameters
    ----------
    sites : (n, 2) float64, canvas units
    offsets : from :func:`noise_offsets`

    Returns
    -------
    is_land : (n,) bool
    """
    ox, oy, base = offsets
    half = 0.5 * size
    d = np.hypot(sites[:, 0] - half, sites[:, 1] - half) / half
    shape = 1.0 - d**land.falloff
    nx = sites[:, 0] / land.noise_scale + ox
    ny = sites[:, 1] / land.noise_scale + oy
    # pnoise2 is a scalar C function (about 0.4 us a call): one call per cell is cheap enough.
    perlin = np.fromiter(
        (
            noise.pnoise2(x, y, octaves=land.octaves, persistence=land.persistence,
                          lacunarity=land.lacunarity, base=base)
            for x, y in zip(nx.tolist(), ny.tolist())
        ),
        dtype=np.float64,
        count=len(sites),
    )
    return shape + land.noise_amplitude * perlin > land.threshold


def land(sites: np.ndarray, size: float, settings: LandConfig, rng: np.random.Generator) -> np.ndarray:
    """The land stage: :func:`land_mask` with the Perlin offsets drawn from ``rng``: (n,) bool."""
    return land_mask(sites, size, settings, noise_offsets(rng))


def elevation(sites: np.ndarray, size: float, is_land: np.ndarray, neighbor_offsets: np.ndarray | None = None,
              neighbor_cells: np.ndarray | None = None) -> np.ndarray:
    """Height per cell from the distance to the other side of the coast (seed, section 5.4).

    Land cells get ``d / d_max`` with ``d`` the distance to the nearest sea site: near 0 on the coast,
    1 at the point farthest inland. Sea cells get ``-d / d_max`` with ``d`` the distance to the nearest
    land site: a sea floor in ``[-1, 0)`` that deepens away from the coast.

    With no sea at all, the canvas border stands in for the sea (the ocean beyond the map); with no
    land at all, the sea floor is flat at -1.

    Parameters
    ----------
    sites : (n, 2) float64
    is_land : (n,) bool
    neighbor_offsets, neighbor_cells : the cells' adjacency (CSR, :class:`islandkit.cells.CellTopology`),
        or None. With it only coastal sites (those with a neighbour across the coast) are searched:
        the nearest sea site of a land site always is one (see :func:`coastal`), so the distances
        are the same numbers, found in a small KD-tree instead of one holding half the island.

    Returns
    -------
    elevation : (n,) float64 in [-1, 1], > 0 on land, < 0 at sea
    """
    n = len(sites)
    result = np.zeros(n)
    land_idx = np.flatnonzero(is_land)
    sea_idx = np.flatnonzero(~is_land)
    if len(land_idx) == 0:
        result[:] = -1.0
        return result
    if len(sea_idx) == 0:
        x, y = sites[:, 0], sites[:, 1]
        d = np.minimum.reduce([x, y, size - x, size - y])
        result[:] = _normalised(d)
        return result
    sea_targets, land_targets = sea_idx, land_idx
    if neighbor_offsets is not None and neighbor_cells is not None:
        shore = coastal(is_land, neighbor_offsets, neighbor_cells)
        sea_targets, land_targets = np.flatnonzero(shore & ~is_land), np.flatnonzero(shore & is_land)
    workers = island_threads()
    d_land, _ = cKDTree(sites[sea_targets]).query(sites[land_idx], workers=workers)
    d_sea, _ = cKDTree(sites[land_targets]).query(sites[sea_idx], workers=workers)
    result[land_idx] = _normalised(d_land)
    result[sea_idx] = -_normalised(d_sea)
    return result


def coastal(is_land: np.ndarray, neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> np.ndarray:
    """Whether each cell has a neighbour on the other side of the coast: (n,) bool.

    The nearest sea site ``q`` of a land site ``p`` is always such a coastal sea site: walking from
    ``p`` to ``q``, the cell entered last before ``q``'s shares an edge with it, and its site ``r``
    lies in the disc about a point of the segment through ``q``, inside the disc about ``p`` through
    ``q``, so ``r`` is nearer to ``p`` than ``q`` and therefore land. (Where the walk crosses a
    Voronoi corner, every cell at that corner but ``q``'s is land for the same reason, and ``q``'s
    cell has an edge there.) The same holds with land and sea swapped. The cells are clipped to the
    canvas, which is convex, so the walk never leaves them.
    """
    counts = np.diff(neighbor_offsets)
    owner = np.repeat(np.arange(len(is_land)), counts)
    across = is_land[owner] != is_land[neighbor_cells]
    shore = np.zeros(len(is_land), dtype=bool)
    shore[owner[across]] = True
    return shore


def _normalised(d: np.ndarray) -> np.ndarray:
    # Distances between distinct sites are > 0, so d / d.max() is in (0, 1]; the floor guards
    # against a single site sitting on the border in the all-land case.
    return d / max(float(d.max()), 1e-12)


IS_LAND = Attribute("is_land", "bool", "whether the cell is land (falloff plus Perlin noise above the threshold, "
                    "or the shape template's outline with [shape] island_shape)")
ELEVATION = Attribute("elevation", "float", "height: on land the distance to the sea over its maximum (0..1], "
                      "at sea minus the distance to the land over its maximum [-1..0)",
                      minimum=-1.0, maximum=1.0, decimals=6)
# Stream 1: the second of the seed's three streams.
LAND_STAGE = Stage("land", land, reads=("sites", "canvas_size"), writes=(IS_LAND,),
                   group="land", settings=LandConfig, random=True, stream=1)
ELEVATION_STAGE = Stage("elevation", elevation, reads=("sites", "canvas_size", "is_land", "neighbor_offsets", "neighbor_cells"),
                        writes=(ELEVATION,))
