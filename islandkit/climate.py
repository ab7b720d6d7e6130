"""Climate: wind-driven rain with rain shadows, temperature, diffused moisture and Whittaker biomes.

Four small stages share one config group, ``[climate]``; all are off unless ``simulate = true``
(the ``natural`` preset), so the reference preset's islands are unchanged.

**Rainfall** (after mapgen4, Amit Patel 2018). The prevailing wind blows towards
``wind_direction`` degrees (0 = +x, right; 90 = +y, down the canvas). Cells are processed in wind
order (their sites' projection on the wind vector), in bands half a mean cell spacing wide: a band
is one vectorised step, and each cell takes the humidity of its neighbours in earlier bands,
weighted by how well each lies upwind. Along the way, humidity ``H`` (1 = saturated):

- falls by background rain, ``dH/ds = -(H - H0) / L`` (``L = rain_distance x canvas size``,
  ``H0 = rain_threshold``: drier air does not rain), which rains
  ``ocean_rainfall x (H - H0) / (1 - H0)`` (mm per year);
- over the sea (and over the sea beyond the map, where every path starts saturated) recovers
  towards 1 over ``evaporation_distance x canvas size``, and over the land's depressions (where
  hydrology puts lakes) ``lake_evaporation`` times as fast;
- can hold at most ``1 - orographic_lift x elevation`` over land: where the terrain rises the
  excess condenses and rains out (``ocean_rainfall x L x excess / step``, so totals do not depend
  on the cell count); in the lee the air is dry and only little background rain falls: a rain
  shadow.

**Temperature** (degrees C): ``sea_level_temperature`` at the canvas centre, which lies at
``latitude``; the canvas spans ``latitude_span`` degrees, north (y = 0) to south, and sea-level
temperature falls by ``latitude_gradient`` per degree away from the equator. Land cools with
height at ``lapse_rate`` degrees per 1000 m, heights being ``metres_per_elevation`` (150, the
exporters' default ``height_scale``) x elevation; near the coast the sea moderates it
(``maritime_moderation x exp(-d / maritime distance)`` of the way back to the sea's temperature).

**Moisture** (``diffuse_moisture``, seed report 9.2): rainfall over its land maximum, with river
and lake cells at 1, diffused over the land's cell adjacency (``moisture_sweeps`` Jacobi sweeps of
``m = 0.35 s + 0.65 mean(m of land neighbours)``), normalised to [0, 1]; it replaces the seed's
``moisture``.

**Biomes** (``whittaker``): :func:`whittaker_biome` of temperature and annual precipitation,
after Whittaker (1975), *Communities and Ecosystems*, as redrawn by Ricklefs (2008), *The Economy
of Nature*, fig. 5.5, simplified to rectangles; plus glacier (colder than tundra), beach (low
coastal land), marsh (low, saturated land) and lake. It replaces ``biome``; its ids follow the
seed's seven (:data:`islandkit.biomes.ALL_BIOMES`), so an id means the same biome in every file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from .attributes import Attribute
from .biomes import ALL_BIOMES, BIOME_IDS
from .config import ConfigError, check_bool, check_float, check_int
from .stage import Stage

__all__ = ["ClimateConfig", "rainfall", "temperature", "diffused_moisture", "whittaker_biome", "biomes",
           "RAINFALL", "TEMPERATURE", "MOISTURE", "BIOME", "RAIN_STAGE", "TEMPERATURE_STAGE",
           "MOISTURE_STAGE", "BIOME_STAGE", "WHITTAKER_TABLE"]


@dataclass(frozen=True)
class ClimateConfig:
    """Settings of the climate stages (``[climate]``); ``simulate = false`` switches all of them off."""

    simulate: bool = False
    wind_direction: float = 0.0
    ocean_rainfall: float = 1500.0
    rain_distance: float = 1.0
    evaporation_distance: float = 0.05
    orographic_lift: float = 0.8
    rain_threshold: float = 0.3
    rain_smoothing: int = 2
    sea_level_temperature: float = 15.0
    latitude: float = 40.0
    latitude_span: float = 10.0
    latitude_gradient: float = 0.6
    lapse_rate: float = 6.5
    metres_per_elevation: float = 150.0
    maritime_moderation: float = 0.5
    maritime_distance: float = 0.05
    diffuse_moisture: bool = False
    moisture_sweeps: int = 12
    whittaker: bool = False
    beach_elevation: float = 0.04
    marsh_elevation: float = 0.12
    marsh_moisture: float = 0.85
    lake_evaporation: float = 0.3

    def __post_init__(self) -> None:
        for f in ("simulate", "diffuse_moisture", "whittaker"):
            check_bool(f"climate.{f}", getattr(self, f))
        check_float("climate.wind_direction", self.wind_direction, 0.0, 360.0)
        check_float("climate.ocean_rainfall", self.ocean_rainfall, 0.0, 20000.0)
        check_float("climate.rain_distance", self.rain_distance, 0.0, 100.0, lo_open=True)
        check_float("climate.evaporation_distance", self.evaporation_distance, 0.0, 100.0, lo_open=True)
        check_float("climate.orographic_lift", self.orographic_lift, 0.0, 1.0)
        check_float("climate.rain_threshold", self.rain_threshold, 0.0, 0.99)
        check_int("climate.rain_smoothing", self.rain_smoothing, 0, 100)
        check_float("climate.sea_level_temperature", self.sea_level_temperature, -60.0, 60.0)
        check_float("climate.latitude", self.latitude, -90.0, 90.0)
        check_float("climate.latitude_span", self.latitude_span, 0.0, 180.0)
        check_float("climate.latitude_gradient", self.latitude_gradient, 0.0, 5.0)
        check_float("climate.lapse_rate", self.lapse_rate, 0.0, 20.0)
        check_float("climate.metres_per_elevation", self.metres_per_elevation, 0.0, 1e5, lo_open=True)
        check_float("climate.maritime_moderation", self.maritime_moderation, 0.0, 1.0)
        check_float("climate.maritime_distance", self.maritime_distance, 0.0, 100.0, lo_open=True)
        check_int("climate.moisture_sweeps", self.moisture_sweeps, 0, 1000)
        check_float("climate.beach_elevation", self.beach_elevation, 0.0, 1.0)
        check_float("climate.marsh_elevation", self.marsh_elevation, 0.0, 1.0)
        check_float("climate.marsh_moisture", self.marsh_moisture, 0.0, 1.0)
        check_float("climate.lake_evaporation", self.lake_evaporation, 0.0, 1.0)
        if (self.diffuse_moisture or self.whittaker) and not self.simulate:
            raise ConfigError("climate.diffuse_moisture and climate.whittaker need climate.simulate = true")
        for f in ("wind_direction", "ocean_rainfall", "rain_distance", "evaporation_distance", "orographic_lift",
                  "rain_threshold", "sea_level_temperature", "latitude", "latitude_span", "latitude_gradient", "lapse_rate",
                  "metres_per_elevation", "maritime_moderation", "maritime_distance", "beach_elevation",
                  "marsh_elevation", "marsh_moisture", "lake_evaporation"):
            object.__setattr__(self, f, float(getattr(self, f)))


# -- rainfall ----------------------------------------------------------------------------------------


def _directed_edges(neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    return np.repeat(np.arange(off.size - 1), np.diff(off)), np.asarray(neighbor_cells, dtype=np.int64)


def wind_rain(sites: np.ndarray, size: float, is_land: np.ndarray, elevation: np.ndarray,
              neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray, settings: ClimateConfig,
              is_border: np.ndarray | None = None) -> np.ndarray:
    """Annual rainfall per cell (mm per year, >= 0): see the module docstring. Pure numpy; one
    vectorised step per band of wind order (about 2.8 sqrt(n) bands).

    With ``is_border`` given, the land's depressions (cells below their Priority-Flood level,
    where hydrology will put lakes) evaporate like the sea, ``lake_evaporation`` times as fast.
    """
    sites = np.asarray(sites, dtype=np.float64)
    n = len(sites)
    land = np.asarray(is_land, dtype=bool)
    z = np.where(land, np.maximum(np.asarray(elevation, dtype=np.float64), 0.0), 0.0)
    theta = math.radians(settings.wind_direction)
    wind = np.array([math.cos(theta), math.sin(theta)])
    # Round the projection so the order cannot depend on the last bit of a cosine.
    proj = np.round(sites @ wind, 9)
    band_width = 0.5 * size / math.sqrt(max(n, 1))
    band = np.floor((proj - proj.min()) / band_width).astype(np.int64)
    n_bands = int(band.max()) + 1

    cell, nbr = _directed_edges(neighbor_offsets, neighbor_cells)
    keep = band[nbr] < band[cell]
    cell, nbr = cell[keep], nbr[keep]
    delta = sites[cell] - sites[nbr]
    along = delta @ wind  # > 0: the neighbour lies upwind
    weight = along / np.maximum(np.hypot(delta[:, 0], delta[:, 1]), 1e-300)
    wsum = np.bincount(cell, weights=weight, minlength=n)
    step = np.bincount(cell, weights=weight * along, minlength=n)
    has_upwind = wsum > 0
    step = np.where(has_upwind, step / np.where(has_upwind, wsum, 1.0), band_width)

    order = np.lexsort((np.arange(n), band))
    band_start = np.searchsorted(band[order], np.arange(n_bands + 1))
    position = np.empty(n, dtype=np.int64)
    position[order] = np.arange(n)
    e_order = np.lexsort((nbr, cell, band[cell]))
    cell, nbr, weight = cell[e_order], nbr[e_order], weight[e_order]
    edge_start = np.searchsorted(band[cell], np.arange(n_bands + 1))
    local = position[cell] - band_start[band[cell]]

    length = settings.rain_distance * size
    keep_rain = np.exp(-step / length)
    evaporation = np.where(land, 0.0, 1.0)
    if is_border is not None and settings.lake_evaporation > 0 and land.any():
        from .hydrology import fill_depressions

        filled, _ = fill_depressions(z, land, is_border, neighbor_offsets, neighbor_cells)
        evaporation[land & (filled > z)] = settings.lake_evaporation
    recover = np.exp(-evaporation * step / (settings.evaporation_distance * size))
    capacity = 1.0 - settings.orographic_lift * z
    floor = settings.rain_threshold
    scale = settings.ocean_rainfall / (1.0 - floor)  # saturated air rains ocean_rainfall
    humidity = np.zeros(n)
    rain = np.zeros(n)
    for b in range(n_bands):
        cs = order[band_start[b]:band_start[b + 1]]
        if cs.size == 0:
            continue
        e0, e1 = edge_start[b], edge_start[b + 1]
        gathered = np.bincount(local[e0:e1], weights=weight[e0:e1] * humidity[nbr[e0:e1]], minlength=cs.size)
        w = wsum[cs]
        h_in = np.where(w > 0, gathered / np.where(w > 0, w, 1.0), 1.0)  # upwind edge: the ocean beyond
        wet = np.maximum(h_in - floor, 0.0)  # only the humidity above the threshold rains
        h = h_in - wet * (1.0 - keep_rain[cs])
        background = wet * (1.0 - keep_rain[cs]) * length / step[cs]  # about (h_in - floor)
        h = 1.0 - (1.0 - h) * recover[cs]  # recover is 1 (no evaporation) on dry land
        excess = np.maximum(h - capacity[cs], 0.0)
        h = h - excess
        humidity[cs] = h
        rain[cs] = scale * background + settings.ocean_rainfall * length * excess / step[cs]
    if settings.rain_smoothing:
        rain = _smooth(rain, neighbor_offsets, neighbor_cells, settings.rain_smoothing)
    return rain


def _mean_operator(neighbor_offsets, neighbor_cells, mask=None) -> csr_matrix:
    cell, nbr = _directed_edges(neighbor_offsets, neighbor_cells)
    if mask is not None:
        keep = mask[cell] & mask[nbr]
        cell, nbr = cell[keep], nbr[keep]
    n = len(neighbor_offsets) - 1
    deg = np.bincount(cell, minlength=n).astype(np.float64)
    return csr_matrix((1.0 / deg[cell], (cell, nbr)), shape=(n, n)), deg


def _smooth(values, neighbor_offsets, neighbor_cells, sweeps: int) -> np.ndarray:
    """``sweeps`` passes of ``v = (v + mean of the neighbours) / 2``: removes cell-to-cell noise."""
    a, _ = _mean_operator(neighbor_offsets, neighbor_cells)
    for _ in range(sweeps):
        values = 0.5 * (values + a @ values)
    return values


def rainfall(sites, size, is_land, elevation, neighbor_offsets, neighbor_cells, is_border, settings: ClimateConfig):
    """The rainfall stage: :func:`wind_rain` (with lake evaporation), or None when ``simulate`` is off."""
    if not settings.simulate:
        return None
    return wind_rain(sites, size, is_land, elevation, neighbor_offsets, neighbor_cells, settings, is_border)


# -- temperature -------------------------------------------------------------------------------------


def sea_temperature(y: np.ndarray, size: float, settings: ClimateConfig) -> np.ndarray:
    """Sea-level temperature (degrees C) at canvas row ``y``: north (y = 0) colder in the north."""
    lat = settings.latitude + settings.latitude_span * (0.5 - np.asarray(y, dtype=np.float64) / size)
    return settings.sea_level_temperature - settings.latitude_gradient * (np.abs(lat) - abs(settings.latitude))


def temperature(sites, size, is_land, elevation, settings: ClimateConfig):
    """Mean annual temperature per cell (degrees C), or None when ``simulate`` is off."""
    if not settings.simulate:
        return None
    sites = np.asarray(sites, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    t_sea = sea_temperature(sites[:, 1], size, settings)
    height_m = np.where(land, np.maximum(elevation, 0.0), 0.0) * settings.metres_per_elevation
    t = t_sea - settings.lapse_rate * height_m / 1000.0
    if land.any() and (~land).any() and settings.maritime_moderation > 0:
        d, _ = cKDTree(sites[~land]).query(sites[land])
        pull = settings.maritime_moderation * np.exp(-d / (settings.maritime_distance * size))
        t[land] = t[land] + pull * (t_sea[land] - t[land])
    return t


# -- moisture ----------------------------------------------------------------------------------------


def diffused_moisture(is_land, neighbor_offsets, neighbor_cells, rainfall, river, lake, settings: ClimateConfig):
    """Moisture from rainfall, rivers and lakes diffused over the land (see the module docstring);
    None unless ``diffuse_moisture``. ``river`` and ``lake`` may be None (no hydrology)."""
    if not settings.diffuse_moisture or rainfall is None:
        return None
    land = np.asarray(is_land, dtype=bool)
    result = np.zeros(land.size)
    if not land.any():
        return result
    top = float(rainfall[land].max())
    source = np.where(land, rainfall / top if top > 0 else 0.0, 0.0)
    if river is not None:
        source = np.where(land & np.asarray(river, dtype=bool), 1.0, source)
    if lake is not None:
        source = np.where(land & (np.asarray(lake) >= 0), 1.0, source)
    a, deg = _mean_operator(neighbor_offsets, neighbor_cells, land)
    isolated = deg == 0
    m = source.copy()
    for _ in range(settings.moisture_sweeps):
        m = np.where(isolated, source, 0.35 * source + 0.65 * (a @ m))
    m = np.where(land, m, 0.0)
    top = float(m[land].max())
    return np.clip(m / top, 0.0, 1.0) if top > 0 else m


# -- Whittaker biomes --------------------------------------------------------------------------------

#: The Whittaker (1975) / Ricklefs (2008) diagram as rectangles: per temperature band (upper bound,
#: degrees C), the biomes by upper bound of annual precipitation (cm). Bands run cold to hot.
WHITTAKER_TABLE: tuple[tuple[float, tuple[tuple[float, str], ...]], ...] = (
    (-10.0, ((math.inf, "glacier"),)),
    (-5.0, ((math.inf, "tundra"),)),
    (5.0, ((25.0, "cold desert"), (math.inf, "taiga"))),
    (20.0, ((25.0, "cold desert"), (50.0, "temperate grassland"), (100.0, "shrubland"),
            (220.0, "temperate seasonal forest"), (math.inf, "temperate rainforest"))),
    (math.inf, ((50.0, "subtropical desert"), (150.0, "savanna"), (250.0, "tropical seasonal forest"),
                (math.inf, "tropical rainforest"))),
)


def whittaker_biome(temperature_c, precipitation_cm) -> np.ndarray:
    """Biome id (into :data:`islandkit.biomes.ALL_BIOMES`) for mean annual temperature (degrees C)
    and annual precipitation (cm), by :data:`WHITTAKER_TABLE`: (n,) uint8."""
    t = np.atleast_1d(np.asarray(temperature_c, dtype=np.float64))
    p = np.atleast_1d(np.asarray(precipitation_cm, dtype=np.float64))
    t, p = np.broadcast_arrays(t, p)
    out = np.zeros(t.shape, dtype=np.uint8)
    t_edges = np.array([hi for hi, _ in WHITTAKER_TABLE])
    t_band = np.searchsorted(t_edges, t, side="right")
    for k, (_, row) in enumerate(WHITTAKER_TABLE):
        sel = t_band == k
        if not sel.any():
            continue
        p_edges = np.array([hi for hi, _ in row])
        ids = np.array([BIOME_IDS[name] for _, name in row], dtype=np.uint8)
        out[sel] = ids[np.minimum(np.searchsorted(p_edges, p[sel], side="right"), len(row) - 1)]
    return out


def biomes(is_land, elevation, moisture, neighbor_offsets, neighbor_cells, temperature, rainfall, lake,
           settings: ClimateConfig):
    """The Whittaker biome of every cell, with beach, marsh and lake; None unless ``whittaker``."""
    if not settings.whittaker or temperature is None or rainfall is None:
        return None
    land = np.asarray(is_land, dtype=bool)
    z = np.asarray(elevation, dtype=np.float64)
    result = np.where(land, whittaker_biome(temperature, np.asarray(rainfall) / 10.0), BIOME_IDS["ocean"])
    cell, nbr = _directed_edges(neighbor_offsets, neighbor_cells)
    coastal = np.bincount(cell, weights=(~land[nbr]).astype(np.float64), minlength=land.size) > 0
    frozen = result == BIOME_IDS["glacier"]
    beach = land & coastal & (z < settings.beach_elevation) & ~frozen
    marsh = land & ~beach & ~frozen & (z < settings.marsh_elevation) & (np.asarray(moisture) >= settings.marsh_moisture)
    result = np.where(beach, BIOME_IDS["beach"], result)
    result = np.where(marsh, BIOME_IDS["marsh"], result)
    if lake is not None:
        result = np.where(land & (np.asarray(lake) >= 0), BIOME_IDS["lake"], result)
    return result.astype(np.uint8)


# -- declarations ------------------------------------------------------------------------------------

RAINFALL = Attribute("rainfall", "float", "annual rainfall from the prevailing wind: background rain, orographic "
                     "rain where the land rises, rain shadow in the lee (climate.simulate)", unit="mm/year",
                     minimum=0.0, decimals=1)
TEMPERATURE = Attribute("temperature", "float", "mean annual temperature: sea level by latitude, minus the lapse "
                        "rate with height, moderated near the coast (climate.simulate)", unit="degC", decimals=2)
MOISTURE = Attribute("moisture", "float", "on land 1 minus the distance to the nearest freshwater over its "
                     "maximum (seed 5.6), or with climate.diffuse_moisture rainfall, rivers and lakes diffused "
                     "over the cells; 0 at sea", minimum=0.0, maximum=1.0, decimals=6)
BIOME = Attribute("biome", "category", "biome: the seed's elevation and moisture bands (ids 0-6, seed 5.7), or "
                  "with climate.whittaker the Whittaker temperature x precipitation table (ids 7 and up); 0 = ocean",
                  labels=tuple(b.name for b in ALL_BIOMES))

RAIN_STAGE = Stage("rainfall", rainfall, reads=("sites", "canvas_size", "is_land", "elevation", "neighbor_offsets",
                                                 "neighbor_cells", "is_border"),
                   writes=(RAINFALL,), group="climate", settings=ClimateConfig, optional=True)
TEMPERATURE_STAGE = Stage("temperature", temperature, reads=("sites", "canvas_size", "is_land", "elevation"),
                          writes=(TEMPERATURE,), group="climate", settings=ClimateConfig, optional=True)
MOISTURE_STAGE = Stage("climate_moisture", diffused_moisture,
                       reads=("is_land", "neighbor_offsets", "neighbor_cells"),
                       optional_reads=("rainfall", "river", "lake"), writes=(MOISTURE,), group="climate",
                       settings=ClimateConfig, optional=True)
BIOME_STAGE = Stage("whittaker", biomes,
                    reads=("is_land", "elevation", "moisture", "neighbor_offsets", "neighbor_cells"),
                    optional_reads=("temperature", "rainfall", "lake"), writes=(BIOME,), group="climate", settings=ClimateConfig,
                    optional=True)
