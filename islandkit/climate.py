"""Climate: wind-driven rain with rain shadows, temperature, diffused moisture and Whittaker biomes.

Four small stages share one config group, ``[climate]``; all are off unless ``simulate = true``
(the ``natural`` preset), so the reference preset's islands are unchanged.

**Rainfall** (after mapgen4, Amit Patel 2018). The prevailing wind blows towards
``wind_direction`` degrees (0 = +x, right; 90 = +y, down the canvas). Cells are processed in wind
order (their sites' projection on the wind vector), in bands half a mean cell spacing wide: a band
is one vectorised step, and each cell takes the humidity (and cloud water) of its neighbours in
earlier bands, weighted by how well each lies upwind. Along the way, humidity ``H`` (1 = saturated):

- falls by background rain, ``dH/ds = -(H - H0) / L`` (``L = rain_distance x canvas size``,
  ``H0 = rain_threshold``: drier air does not rain), which rains
  ``ocean_rainfall x (H - H0) / (1 - H0)`` (mm per year);
- over the sea (and over the sea beyond the map, where every path starts saturated) recovers
  towards 1 over ``evaporation_distance x canvas size``; over the land's depressions (where
  hydrology puts lakes) ``lake_evaporation`` times as fast, over the rest of the land
  :data:`LAND_EVAPORATION` times (plants and soil give back part of the rain), so a rain shadow
  slowly recovers downwind instead of staying bone dry to the far coast;
- can hold at most ``1 - orographic_lift x elevation`` over land: where the terrain rises the
  excess condenses (orographic rain), and in the lee the air is dry: a rain shadow;
- loses, on every slope facing the wind, ``1 - exp(-UPSLOPE_RAIN x rise)`` of its humidity above
  ``H0`` (``rise`` the climb from the upwind neighbours, in elevation units): lifted air rains
  even below saturation, so windward slopes are wetter than the lee slopes beside them and
  biome borders follow the terrain;
- condensed water does not fall at once: it is carried on as cloud and falls over
  :data:`SPILLOVER_DISTANCE` x canvas size (e-folding), so rain spills over the crest and the rain
  shadow sets in over a distance, not at one ridge cell. Cloud and background rain fall as
  ``ocean_rainfall x L x (humidity lost) / step``, so totals do not depend on the cell count.

A prevailing wind is a mean, and real winds veer: the rainfall is the mean of sweeps with the
wind turned by -1, -1/2, 0, 1/2 and 1 times :data:`WIND_SPREAD` degrees (weights 1, 2, 3, 2, 1), so
rain shadows fan out instead of running in straight strips along one direction; then
``rain_smoothing`` neighbour-averaging sweeps remove cell-to-cell noise.

**Temperature** (degrees C): ``sea_level_temperature`` at the canvas centre, which lies at
``latitude``; the canvas spans ``latitude_span`` degrees, north (y = 0) to south, and sea-level
temperature falls by ``latitude_gradient`` per degree away from the equator. Land cools with
height at ``lapse_rate`` degrees per 1000 m, heights being ``metres_per_elevation`` (150, the
exporters' default ``height_scale``) x elevation, and gets :data:`TEMPERATURE_NOISE` degrees of
smooth low-frequency noise (lattice :data:`TEMPERATURE_NOISE_SCALE` canvas sizes, from the stage's
own random stream): local climates that bend biome borders away from straight lines of latitude. Near the
coast the sea moderates it (``maritime_moderation x exp(-d / maritime distance)`` of the way back
to the sea's temperature, which is never below -1.8 degrees C, where sea water freezes: cold
coasts are milder than the interior).

**Moisture** (``diffuse_moisture``, seed report 9.2): the larger of rainfall over its land maximum
and the closeness to a river or lake (``exp(-d / (WATER_DISTANCE x canvas size))``, 1 on the
water), diffused over the land's cell adjacency (``moisture_sweeps`` Jacobi sweeps of
``m = 0.35 s + 0.65 mean(m of land neighbours)``), normalised to [0, 1]; it replaces the seed's
``moisture``.

**Biomes** (``whittaker``): :func:`whittaker_biome` of temperature and annual precipitation,
after Whittaker (1975), *Communities and Ecosystems*, as redrawn by Ricklefs (2008), *The Economy
of Nature*, fig. 5.5, simplified to rectangles; the precipitation is the rainfall plus
:data:`RIPARIAN_RAINFALL` x the closeness to a river or lake (ground water: gallery forest follows a
river through dry land). Plus glacier (colder than tundra), beach (low coastal land), marsh (low,
saturated land) and lake. It replaces ``biome``; its ids follow the seed's seven
(:data:`islandkit.biomes.ALL_BIOMES`), so an id means the same biome in every file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from .attributes import Attribute
from .biomes import ALL_BIOMES, BIOME_IDS
from .settings import ConfigError, Settings, setting
from .stage import Stage
from .flow.graph import owner_of_entries

__all__ = ["ClimateConfig", "rainfall", "wind_rain", "temperature", "smooth_noise", "water_proximity",
           "diffused_moisture", "whittaker_biome", "biomes", "SEAWATER_FREEZING", "LAND_EVAPORATION",
           "SPILLOVER_DISTANCE", "WIND_SPREAD", "UPSLOPE_RAIN", "TEMPERATURE_NOISE", "TEMPERATURE_NOISE_SCALE",
           "WATER_DISTANCE", "RIPARIAN_RAINFALL",
           "RAINFALL", "TEMPERATURE", "MOISTURE", "BIOME", "RAIN_STAGE", "TEMPERATURE_STAGE",
           "MOISTURE_STAGE", "BIOME_STAGE", "WHITTAKER_TABLE"]


@dataclass(frozen=True)
class ClimateConfig(Settings):
    """Settings of the climate stages (``[climate]``); ``simulate = false`` switches all of them off."""

    group = "climate"
    error = ConfigError

    simulate: bool = setting(True, "run the climate stages: wind, rain and rain shadows, temperature")
    wind_direction: float = setting(0.0, "direction the prevailing wind blows towards (0 = +x, 90 = +y)",
                                    low=0.0, high=360.0, unit="deg")
    ocean_rainfall: float = setting(1500.0, "rainfall of saturated air over the open sea", low=0.0, high=20000.0,
                                    unit="mm/yr")
    rain_distance: float = setting(1.0, "e-folding distance of background rain, in canvas sizes", low=1e-3,
                                   high=100.0)
    evaporation_distance: float = setting(0.05, "distance over which sea air recovers its humidity, in canvas "
                                          "sizes", low=1e-3, high=100.0)
    orographic_lift: float = setting(0.8, "how much less water air holds at elevation 1 (when "
                                     "moisture_scale_height is 0)", low=0.0, high=1.0)
    moisture_scale_height: float = setting(2200.0, "climb over which the water air can hold falls by e, in metres of "
                                           "height (about 2200 at 6.5 degC/km); 0: orographic_lift per "
                                           "elevation unit and upslope rain, as before", low=0.0, high=1e5,
                                           unit="m")
    rain_threshold: float = setting(0.3, "humidity below which air does not rain", low=0.0, high=0.99)
    rain_smoothing: int = setting(2, "neighbour-averaging sweeps over the rainfall", low=0, high=100)
    sea_level_temperature: float = setting(15.0, "sea-level temperature at the canvas centre", low=-60.0,
                                           high=60.0, unit="degC")
    latitude: float = setting(40.0, "latitude of the canvas centre", low=-90.0, high=90.0, unit="deg")
    latitude_span: float = setting(10.0, "degrees of latitude the canvas spans, north to south", low=0.0,
                                   high=180.0, unit="deg")
    latitude_gradient: float = setting(0.6, "sea-level cooling per degree away from the equator", low=0.0,
                                       high=5.0, unit="degC/deg")
    lapse_rate: float = setting(6.5, "cooling with height", low=0.0, high=20.0, unit="degC/km")
    metres_per_elevation: float = setting(150.0, "metres of height at elevation 1 (the exporters' height_scale)",
                                          low=0.0, high=1e5, low_open=True, unit="m")
    maritime_moderation: float = setting(0.5, "how far the sea pulls coastal temperature back to its own",
                                         low=0.0, high=1.0)
    maritime_distance: float = setting(0.05, "e-folding distance of the sea's moderation, in canvas sizes",
                                       low=1e-3, high=100.0)
    diffuse_moisture: bool = setting(True, "moisture from rain and water proximity, diffused over the land")
    moisture_sweeps: int = setting(12, "diffusion sweeps of the moisture", low=0, high=1000)
    whittaker: bool = setting(True, "Whittaker biomes from temperature and precipitation")
    upslope_height: float = setting(1000.0, "with moisture_scale_height: metres of climb over which lifted air rains "
                                    "1 - 1/e of its water above the rain threshold, so windward slopes are wetter "
                                    "than the shore (0: only what the air can no longer hold)", low=0.0, high=1e6,
                                    unit="m")
    beach_elevation: float = setting(0.04, "coastal land below this elevation is beach", low=0.0, high=1.0)
    beach_width: float = setting(25.0, "land below beach_elevation within this distance of the coastline is beach "
                                 "(the same width at any cell count); 0: the land cells on the coast", low=0.0,
                                 high=1e5, unit="m")
    marsh_elevation: float = setting(0.12, "saturated land below this elevation is marsh", low=0.0, high=1.0)
    marsh_moisture: float = setting(0.95, "moisture above which low land is marsh", low=0.0, high=1.0)
    lake_evaporation: float = setting(0.3, "evaporation over depressions relative to the open sea", low=0.0,
                                      high=1.0)

    def check(self) -> None:
        if (self.diffuse_moisture or self.whittaker) and not self.simulate:
            raise ConfigError("climate.diffuse_moisture and climate.whittaker need climate.simulate = true")


# -- model constants ---------------------------------------------------------------------------------
# Constants rather than [climate] settings: every setting is recorded in every file an island
# writes, the reference preset's too, so a new setting would change files whose islands did not
# change. The functions take each as a keyword argument for experiments and tests.

#: Evaporation over land that is not a depression, relative to the open sea's: soil and plants
#: give back part of the rain, so a rain shadow recovers slowly downwind.
LAND_EVAPORATION = 0.03
#: Distance (canvas sizes, e-folding) condensed water drifts on with the wind before it falls.
SPILLOVER_DISTANCE = 0.03
#: Degrees the wind veers either way of ``wind_direction``; the rain is the mean of five sweeps.
WIND_SPREAD = 25.0
#: Share of the humidity above ``rain_threshold`` a slope facing the wind lifts out, per unit of
#: rise, as ``1 - exp(-UPSLOPE_RAIN x rise)``.
UPSLOPE_RAIN = 3.0
#: Degrees C of smooth noise on land temperatures (standard deviation about half of it), and the
#: spacing of its lattice in canvas sizes.
TEMPERATURE_NOISE = 2.0
TEMPERATURE_NOISE_SCALE = 0.15
#: E-folding distance (canvas sizes) of a river's or lake's reach into moisture and biomes.
WATER_DISTANCE = 0.03
#: mm a year a river or lake adds to the precipitation its banks' biome is looked up with.
RIPARIAN_RAINFALL = 500.0


# -- rainfall ----------------------------------------------------------------------------------------


def _directed_edges(neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    return owner_of_entries(off), np.asarray(neighbor_cells, dtype=np.int64)


def wind_rain(sites: np.ndarray, size: float, is_land: np.ndarray, elevation: np.ndarray,
              neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray, settings: ClimateConfig,
              is_border: np.ndarray | None = None, *, land_evaporation: float = LAND_EVAPORATION,
              spillover_distance: float = SPILLOVER_DISTANCE, wind_spread: float = WIND_SPREAD,
              upslope_rain: float = UPSLOPE_RAIN) -> np.ndarray:
    """Annual rainfall per cell ((n,) float64, mm per year, >= 0): see the module docstring.

    The mean of :func:`_sweep` over the wind rose (``wind_direction`` and, with ``wind_spread``,
    that direction turned by -spread, -spread/2, +spread/2 and +spread, weighted 1, 2, 3, 2, 1),
    then ``rain_smoothing`` neighbour-averaging sweeps. With ``is_border`` given, the land's
    depressions (cells below their Priority-Flood level, where hydrology will put lakes)
    evaporate like the sea, ``lake_evaporation`` times as fast. The keyword arguments default to
    the module's constants (:data:`LAND_EVAPORATION`, ...).
    """
    sites = np.asarray(sites, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    z = np.where(land, np.maximum(np.asarray(elevation, dtype=np.float64), 0.0), 0.0)
    evaporation = np.where(land, land_evaporation, 1.0)
    if is_border is not None and settings.lake_evaporation > 0 and land.any():
        from .flow.fill import fill_depressions

        filled, _ = fill_depressions(z, land, is_border, neighbor_offsets, neighbor_cells)
        lakes = land & (filled > z)
        evaporation[lakes] = np.maximum(evaporation[lakes], settings.lake_evaporation)
    # A prevailing wind is a mean: real winds veer from day to day, so rain shadows fan out
    # instead of running in straight strips along the one mean direction.
    if wind_spread > 0:
        turns, weights = (-1.0, -0.5, 0.0, 0.5, 1.0), (1.0, 2.0, 3.0, 2.0, 1.0)
    else:
        turns, weights = (0.0,), (1.0,)
    rain = np.zeros(len(sites))
    for turn, weight in zip(turns, weights):
        direction = (settings.wind_direction + turn * wind_spread) % 360.0
        rain += weight * _sweep(sites, size, land, z, evaporation, neighbor_offsets, neighbor_cells, direction,
                                settings, spillover_distance, upslope_rain)
    rain /= sum(weights)
    if settings.rain_smoothing:
        rain = _smooth(rain, neighbor_offsets, neighbor_cells, settings.rain_smoothing)
    return rain


def _sweep(sites, size, land, z, evaporation, neighbor_offsets, neighbor_cells, direction: float,
           settings: ClimateConfig, spillover_distance: float, upslope_rain: float) -> np.ndarray:
    """Rainfall ((n,) mm per year) of one wind blowing towards ``direction`` degrees: one
    vectorised step per band of wind order (about 2.8 sqrt(n) bands). ``evaporation`` ((n,)) is
    each cell's evaporation relative to the open sea's."""
    n = len(sites)
    theta = math.radians(direction)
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
    # How far the air climbs into each cell from its upwind neighbours: any slope facing the
    # wind lifts it, so rain follows the terrain even where the air is far from saturated.
    z_up = np.bincount(cell, weights=weight * z[nbr], minlength=n)
    rise = np.where(has_upwind & land, np.maximum(z - z_up / np.where(has_upwind, wsum, 1.0), 0.0), 0.0)
    if settings.moisture_scale_height > 0:
        # Heights in metres: air rains what it can no longer hold as it climbs, and lifted air
        # rains a share of its water per upslope_height metres of climb (0: none).
        lift_loss = np.zeros(n)
        if settings.upslope_height > 0:
            with np.errstate(over="ignore", invalid="ignore"):  # a micrometre height: all of it rains
                per_metre = settings.metres_per_elevation / settings.upslope_height
                lift_loss = 1.0 - np.exp(-np.where(rise > 0, rise * per_metre, 0.0))
    else:
        lift_loss = 1.0 - np.exp(-upslope_rain * rise)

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
    recover = np.exp(-evaporation * step / (settings.evaporation_distance * size))
    # Cloud water condensed on a slope drifts on with the wind before it falls (spillover).
    if spillover_distance > 0:
        keep_cloud = np.exp(-step / (spillover_distance * size))
    else:
        keep_cloud = np.zeros(n)  # all of it falls where it condenses
    if settings.moisture_scale_height > 0:
        # Saturation humidity falls by e over moisture_scale_height metres of climb (Clausius-
        # Clapeyron at the lapse rate: about 7 % per degree, 2.2 km at 6.5 degrees per km), so a
        # 150 m island casts a weak rain shadow and a 2,000 m one a strong one.
        with np.errstate(over="ignore", invalid="ignore"):  # micrometres: the air holds nothing
            per_unit = settings.metres_per_elevation / settings.moisture_scale_height
            capacity = np.exp(-np.where(z > 0, z * per_unit, 0.0))
    else:
        capacity = 1.0 - settings.orographic_lift * z
    floor = settings.rain_threshold
    scale = settings.ocean_rainfall / (1.0 - floor)  # saturated air rains ocean_rainfall
    humidity = np.zeros(n)
    cloud = np.zeros(n)  # condensed water still aloft, in humidity units
    rain = np.zeros(n)
    for b in range(n_bands):
        cs = order[band_start[b]:band_start[b + 1]]
        if cs.size == 0:
            continue
        e0, e1 = edge_start[b], edge_start[b + 1]
        le, we, ne = local[e0:e1], weight[e0:e1], nbr[e0:e1]
        w = wsum[cs]
        has = w > 0
        inv = np.where(has, 1.0 / np.where(has, w, 1.0), 0.0)
        # Upwind edge: saturated air from the ocean beyond, no cloud.
        h_in = np.where(has, np.bincount(le, weights=we * humidity[ne], minlength=cs.size) * inv, 1.0)
        c_in = np.bincount(le, weights=we * cloud[ne], minlength=cs.size) * inv
        wet = np.maximum(h_in - floor, 0.0)  # only the humidity above the threshold rains
        h = h_in - wet * (1.0 - keep_rain[cs])
        background = wet * (1.0 - keep_rain[cs]) * length / step[cs]  # about (h_in - floor)
        h = 1.0 - (1.0 - h) * recover[cs]  # recover is 1 where nothing evaporates
        excess = np.maximum(h - capacity[cs], 0.0)
        h = h - excess
        lifted = lift_loss[cs] * np.maximum(h - floor, 0.0)  # never below the threshold
        h = h - lifted
        c = c_in + excess + lifted
        fall = c * (1.0 - keep_cloud[cs])
        humidity[cs] = h
        cloud[cs] = c - fall
        rain[cs] = scale * background + settings.ocean_rainfall * length * fall / step[cs]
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


#: Sea water freezes at about -1.8 degrees C: open water is never colder, so cold coasts are milder.
SEAWATER_FREEZING = -1.8


def smooth_noise(sites: np.ndarray, size: float, scale: float, rng: np.random.Generator) -> np.ndarray:
    """Low-frequency noise at every site ((n,) float64, standard deviation about 0.5, within about
    -1.5..1.5): uniform random values in [-1, 1] on a square lattice ``scale x size`` apart,
    interpolated by a cubic spline (which may overshoot them a little between lattice points).
    Vectorised, and a function of position and stream only, whatever the cell count."""
    from scipy.ndimage import map_coordinates

    k = int(math.ceil(1.0 / scale)) + 4
    lattice = rng.uniform(-1.0, 1.0, size=(k, k))
    coords = np.asarray(sites, dtype=np.float64).T / (scale * size) + 1.5  # margin for the spline
    # The interpolating spline passes through the lattice values, so the noise keeps their amplitude.
    return map_coordinates(lattice, coords, order=3, mode="nearest")


def temperature(sites, size, is_land, elevation, settings: ClimateConfig, rng: np.random.Generator | None = None,
                *, noise: float = TEMPERATURE_NOISE, noise_scale: float = TEMPERATURE_NOISE_SCALE):
    """Mean annual temperature per cell ((n,) float64, degrees C), or None when ``simulate`` is off.

    With ``rng`` (the stage's stream) the land gets ``noise`` degrees of :func:`smooth_noise` at
    ``noise_scale`` canvas sizes: local climates (cold hollows, sunny slopes) that bend biome
    borders away from straight lines of latitude.
    """
    if not settings.simulate:
        return None
    sites = np.asarray(sites, dtype=np.float64)
    land = np.asarray(is_land, dtype=bool)
    t_sea = sea_temperature(sites[:, 1], size, settings)
    height_m = np.where(land, np.maximum(elevation, 0.0), 0.0) * settings.metres_per_elevation
    t = t_sea - settings.lapse_rate * height_m / 1000.0
    if rng is not None and noise > 0 and land.any():
        t[land] = t[land] + noise * smooth_noise(sites[land], size, noise_scale, rng)
    if land.any() and (~land).any() and settings.maritime_moderation > 0:
        d, _ = cKDTree(sites[~land]).query(sites[land])
        pull = settings.maritime_moderation * np.exp(-d / (settings.maritime_distance * size))
        water = np.maximum(t_sea[land], SEAWATER_FREEZING)
        t[land] = t[land] + pull * (water - t[land])
    return t


# -- moisture ----------------------------------------------------------------------------------------


def water_proximity(sites, size, is_land, river, lake, distance: float = WATER_DISTANCE) -> np.ndarray:
    """How close each land cell is to a river or lake: ``exp(-d / (distance x size))``, ``d`` the
    distance from its site to the nearest river or lake cell's site ((n,) float64; 1 on the water,
    0 at sea and everywhere when there is no river or lake; ``river`` and ``lake`` may be None)."""
    land = np.asarray(is_land, dtype=bool)
    wet = np.zeros(land.size, dtype=bool)
    if river is not None:
        wet |= np.asarray(river, dtype=bool)
    if lake is not None:
        wet |= np.asarray(lake) >= 0
    wet &= land
    result = np.zeros(land.size)
    if not wet.any():
        return result
    sites = np.asarray(sites, dtype=np.float64)
    d, _ = cKDTree(sites[wet]).query(sites[land])
    result[land] = np.exp(-d / (distance * size))
    return result


def diffused_moisture(sites, size, is_land, neighbor_offsets, neighbor_cells, rainfall, river, lake,
                      settings: ClimateConfig, *, water_distance: float = WATER_DISTANCE):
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
    # Rivers and lakes wet the ground around them (1 on the water), further than cell to cell.
    source = np.maximum(source, water_proximity(sites, size, land, river, lake, water_distance))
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


def _coast_distance(sites: np.ndarray, land: np.ndarray, shore: np.ndarray) -> np.ndarray:
    """Distance from each land site to the coastline: half the distance to the nearest sea site
    (the Voronoi edge between two cells lies halfway between their sites); (n,) float64, inf at sea.
    The nearest sea site is a coastal one (:func:`islandkit.terrain.coastal`), so only those are searched."""
    from scipy.spatial import cKDTree

    sea = np.flatnonzero(shore & ~land)
    result = np.full(len(land), np.inf)
    d, _ = cKDTree(sites[sea]).query(sites[land])
    result[land] = 0.5 * d
    return result


def biomes(sites, size, is_land, elevation, moisture, neighbor_offsets, neighbor_cells, temperature, rainfall,
           river, lake, settings: ClimateConfig, *, riparian_rainfall: float = RIPARIAN_RAINFALL,
           water_distance: float = WATER_DISTANCE):
    """The Whittaker biome of every cell ((n,) uint8), with beach, marsh and lake; None unless ``whittaker``.

    The precipitation looked up is the rainfall plus ``riparian_rainfall`` x
    :func:`water_proximity`: rivers and lakes water the ground beside them, so gallery forest
    follows a river through dry land.
    """
    if not settings.whittaker or temperature is None or rainfall is None:
        return None
    land = np.asarray(is_land, dtype=bool)
    z = np.asarray(elevation, dtype=np.float64)
    water = np.asarray(rainfall) + riparian_rainfall * water_proximity(sites, size, land, river, lake, water_distance)
    result = np.where(land, whittaker_biome(temperature, water / 10.0), BIOME_IDS["ocean"])
    cell, nbr = _directed_edges(neighbor_offsets, neighbor_cells)
    coastal = np.bincount(cell, weights=(~land[nbr]).astype(np.float64), minlength=land.size) > 0
    frozen = result == BIOME_IDS["glacier"]
    if settings.beach_width > 0 and land.any() and not land.all():
        shore = _coast_distance(sites, land, coastal | (~land & (np.bincount(
            cell, weights=land[nbr].astype(np.float64), minlength=land.size) > 0)))
        beach = land & (shore < settings.beach_width) & (z < settings.beach_elevation) & ~frozen
    else:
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
                        "rate with height, plus smooth local noise, moderated near the coast (climate.simulate)",
                        unit="degC", decimals=2)
MOISTURE = Attribute("moisture", "float", "on land 1 minus the distance to the nearest freshwater over its "
                     "maximum (seed 5.6), or with climate.diffuse_moisture rainfall, rivers and lakes diffused "
                     "over the cells; 0 at sea", minimum=0.0, maximum=1.0, decimals=6)
BIOME = Attribute("biome", "category", "biome: the seed's elevation and moisture bands (ids 0-6, seed 5.7), or "
                  "with climate.whittaker the Whittaker temperature x precipitation table (ids 7 and up); 0 = ocean",
                  labels=tuple(b.name for b in ALL_BIOMES))

RAIN_STAGE = Stage("rainfall", rainfall, reads=("sites", "canvas_size", "is_land", "elevation", "neighbor_offsets",
                                                 "neighbor_cells", "is_border"),
                   writes=(RAINFALL,), group="climate", settings=ClimateConfig, optional=True)
# Its stream is derived from its name, so the noise reshuffles no other stage's numbers.
TEMPERATURE_STAGE = Stage("temperature", temperature, reads=("sites", "canvas_size", "is_land", "elevation"),
                          writes=(TEMPERATURE,), group="climate", settings=ClimateConfig, random=True,
                          optional=True)
MOISTURE_STAGE = Stage("climate_moisture", diffused_moisture,
                       reads=("sites", "canvas_size", "is_land", "neighbor_offsets", "neighbor_cells"),
                       optional_reads=("rainfall", "river", "lake"), writes=(MOISTURE,), updates=("moisture",), group="climate",
                       settings=ClimateConfig, optional=True)
BIOME_STAGE = Stage("whittaker", biomes,
                    reads=("sites", "canvas_size", "is_land", "elevation", "moisture", "neighbor_offsets",
                           "neighbor_cells"),
                    optional_reads=("temperature", "rainfall", "river", "lake"), writes=(BIOME,), updates=("biome",), group="climate", settings=ClimateConfig,
                    optional=True)
