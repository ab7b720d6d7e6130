"""The biome table (names, colours, elevation/moisture bands) and the per-cell classifier of the seed (5.7)."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .attributes import Attribute
from .stage import Stage

__all__ = ["Biome", "BIOMES", "WHITTAKER_BIOMES", "ALL_BIOMES", "BIOME_IDS", "BIOME_COLORS",
           "FRESHWATER_COLOR", "ELEVATION_BANDS", "MOISTURE_BANDS", "classify", "hex_to_rgb",
           "palette", "BIOME", "STAGE"]


class Biome(NamedTuple):
    id: int
    name: str
    color: str  # "#rrggbb", sRGB


#: Every biome, indexed by id. Colours are the seed's (its ``biome_color``).
BIOMES: tuple[Biome, ...] = (
    Biome(0, "ocean", "#2b5f8a"),
    Biome(1, "desert", "#e0c68a"),
    Biome(2, "grassland", "#9ccc65"),
    Biome(3, "temperate forest", "#2e7d32"),
    Biome(4, "alpine", "#a1887f"),
    Biome(5, "snow", "#fafafa"),
    Biome(6, "bare rock", "#757575"),
)

#: The climate stages' biomes (``climate.whittaker``, :mod:`islandkit.climate`): the land biomes of
#: Whittaker's (1975) temperature x precipitation diagram as Ricklefs (2008, fig. 5.5) draws it,
#: plus glacier, beach, marsh and lake. Their ids follow the seed's, so one id is one biome in
#: every file; colours after the Ricklefs figure (as digitised by the plotbiomes R package).
WHITTAKER_BIOMES: tuple[Biome, ...] = (
    Biome(7, "glacier", "#e4f0f6"),
    Biome(8, "tundra", "#c1e1dd"),
    Biome(9, "taiga", "#a5c790"),
    Biome(10, "cold desert", "#d9cfa3"),
    Biome(11, "temperate grassland", "#fcd57a"),
    Biome(12, "shrubland", "#d16e3f"),
    Biome(13, "temperate seasonal forest", "#97b669"),
    Biome(14, "temperate rainforest", "#75a95e"),
    Biome(15, "subtropical desert", "#dcbb50"),
    Biome(16, "savanna", "#a09700"),
    Biome(17, "tropical seasonal forest", "#6b8e23"),
    Biome(18, "tropical rainforest", "#317a22"),
    Biome(19, "beach", "#f0e0b0"),
    Biome(20, "marsh", "#5e8f7c"),
    Biome(21, "lake", "#3f7fbf"),
)
#: Every biome of every table, indexed by id: the seed's seven, then the Whittaker table's.
ALL_BIOMES: tuple[Biome, ...] = BIOMES + WHITTAKER_BIOMES
#: Biome name -> id, over :data:`ALL_BIOMES`.
BIOME_IDS: dict[str, int] = {b.name: b.id for b in ALL_BIOMES}
#: Biome name -> colour, over :data:`ALL_BIOMES`.
BIOME_COLORS: dict[str, str] = {b.name: b.color for b in ALL_BIOMES}

#: Colour the texture uses for freshwater cells when asked to show them.
FRESHWATER_COLOR = "#4fa3d9"

#: Elevation bands: low is ``e < 0.33``, mid ``0.33 <= e < 0.66``, high ``e >= 0.66``.
ELEVATION_BANDS = (0.33, 0.66)
#: Moisture bands: dry is ``m <= 0.3``, moist ``0.3 < m <= 0.6``, wet ``m > 0.6``.
MOISTURE_BANDS = (0.3, 0.6)

# _BAND_TO_BIOME[elevation band][moisture band]: the seed's rules, one row per elevation band,
# columns dry / moist / wet. The seed shades mid-elevation forest and grassland a little darker;
# here they are the same biome as below them.
_BAND_TO_BIOME = np.array(
    [
        [1, 2, 3],  # low:  desert, grassland, temperate forest
        [4, 2, 3],  # mid:  alpine, grassland, temperate forest
        [6, 5, 5],  # high: bare rock, snow, snow
    ],
    dtype=np.uint8,
)


def classify(is_land: np.ndarray, elevation: np.ndarray, moisture: np.ndarray) -> np.ndarray:
    """Biome id of every cell: ocean at sea, the band table on land.

    Parameters
    ----------
    is_land : (n,) bool
    elevation, moisture : (n,) float64

    Returns
    -------
    biome : (n,) uint8, ids into :data:`BIOMES`
    """
    e_band = np.digitize(elevation, ELEVATION_BANDS, right=False)
    m_band = np.digitize(moisture, MOISTURE_BANDS, right=True)
    return np.where(is_land, _BAND_TO_BIOME[e_band, m_band], np.uint8(0)).astype(np.uint8)


def hex_to_rgb(color: str) -> tuple[int, int, int]:
    """``"#2b5f8a"`` -> ``(43, 95, 138)``."""
    return tuple(int(color[k : k + 2], 16) for k in (1, 3, 5))  # type: ignore[return-value]


def palette(biome: np.ndarray, is_freshwater: np.ndarray | None = None, *, show_freshwater: bool = False
            ) -> np.ndarray:
    """The colour of every cell, as every format paints it: its biome's, or with ``show_freshwater``
    :data:`FRESHWATER_COLOR` on freshwater cells.

    Parameters
    ----------
    biome : (n,) uint8 ids into :data:`ALL_BIOMES` (the seed's :data:`BIOMES` come first)
    is_freshwater : (n,) bool, needed with ``show_freshwater``

    Returns
    -------
    rgb : (n, 3) uint8, sRGB
    """
    table = np.array([hex_to_rgb(b.color) for b in ALL_BIOMES], dtype=np.uint8)
    rgb = table[np.asarray(biome)]
    if show_freshwater:
        rgb[np.asarray(is_freshwater, dtype=bool)] = hex_to_rgb(FRESHWATER_COLOR)
    return rgb


BIOME = Attribute("biome", "category", "biome from the elevation and moisture bands (seed 5.7); 0 = ocean",
                  labels=tuple(b.name for b in BIOMES))
STAGE = Stage("biomes", classify, reads=("is_land", "elevation", "moisture"), writes=(BIOME,))
