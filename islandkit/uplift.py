"""Landscape: elevation grown from tectonic uplift and worn down by rivers and hillslopes, run to steady state.

Off by default (``landscape = "distance"``): the seed's distance-to-sea elevation (and the relief
stage's noise on it) is kept, bit for bit. With ``landscape = "uplift"`` the land's height is
replaced by the steady state of the stream-power landscape model of Cordonnier et al. (2016)
(Braun & Willett 2013's implicit scheme), on the cell graph, in metres and years:

    dz/dt = U(x) - K A^m S + D laplacian(z),     z = 0 at sea,

``U = uplift_rate x u`` with ``u`` the relative uplift in [0, 1] (the ``uplift`` attribute of the
shape stage when there is one; else the seed's distance-to-coast elevation, so the radial
islands get it too), ``A`` the drainage area in m², ``S`` the slope to the cell's steepest
downhill neighbour, ``m = area_exponent`` (``n = 1``), ``K = erodibility``, ``D = diffusivity``.
Each step (:mod:`islandkit.streampower`):

1. sediment fills every closed depression to its sill and the drainage is routed afresh over
   that surface (steepest descent, drainage area accumulated outlets last);
2. uplift and stream-power incision, implicit, outlets first;
3. hillslope diffusion, implicit (one sparse factorisation per island), the sea fixed.

Steps of ``time_step`` years run until the largest change of a land cell in one step is at most
``steady_tolerance x uplift_rate x time_step`` (steady state: erosion balances uplift) or
``max_steps`` have run. The land's heights are then divided by their maximum so the highest land
cell is 1 (land stays above 0); the sea keeps its elevation. Because the model is linear in
``z`` for a given drainage, ``uplift_rate`` only sets the relief in metres (reported), not the
shape: the shape comes from ``erodibility``, ``diffusivity`` and ``area_exponent``.

The stage also writes the product ``landscape_report`` (``Island.products``): steps run, the
last step's largest change (m), whether it reached steady state, and the relief in metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import noise
import numpy as np

from . import streampower as sp
from .erosion import _TalusGraph
from .flow.fill import fill_depressions
from .flow.graph import owner_of_entries
from .settings import ConfigError, Settings, setting
from .stage import Stage
from .terrain import ELEVATION, noise_offsets

__all__ = ["TerrainConfig", "landscape", "STAGE"]


@dataclass(frozen=True)
class TerrainConfig(Settings):
    """Settings of the landscape stage (``[terrain]``); ``landscape = "distance"`` switches it off."""

    group = "terrain"
    error = ConfigError

    landscape: str = setting("uplift", "how land height is made: distance to the sea (the seed's); uplift: the "
                             "steady state of uplift and stream power on the drainage network; transient: the same "
                             "model stepped through time with diffusion", choices=("distance", "uplift", "transient"))
    uplift_rate: float = setting(1e-3, "rock uplift rate where the relative uplift is 1", low=1e-6, high=0.1,
                                 low_open=False, unit="m/yr")
    erodibility: float = setting(3e-5, "stream-power erodibility K of dz/dt = U - K A^m S", low=1e-9, high=1.0,
                                 unit="m^(1-2m)/yr")
    area_exponent: float = setting(0.45, "drainage-area exponent m of the stream-power law (slope exponent n = 1)",
                                   low=0.1, high=1.0)
    diffusivity: float = setting(0.002, "transient: hillslope diffusivity D of dz/dt = D laplacian(z) (0: none)",
                                 low=0.0, high=100.0, unit="m2/yr")
    critical_slope: float = setting(90.0, "threshold hillslope angle: steeper land collapses to it (transient: every "
                                    "step; uplift: once, at 150 m of relief) "
                                    "(90: never)", low=1.0, high=90.0, unit="deg")
    channel_head_area: float = setting(1000.0, "uplift: drainage area where hillslopes end and channels begin",
                                  low=1.0, high=1e12, unit="m2")
    hillslope_exponent: float = setting(0.5, "uplift: hillslopes steepen downslope as (area / channel_head_area) to "
                                        "this power, so divides are rounded (0: planar hillslopes)", low=0.0, high=2.0)
    uplift_contrast: float = setting(5.0, "uplift: the shape's relative uplift is raised to this power (above 1: "
                                     "uplift gathers in the highlands and coastal plains widen)", low=0.1, high=10.0)
    initial_relief: float = setting(4.0, "uplift: amplitude of the noise on the initial surface the drainage first "
                                    "forms on, relative to the uplift's (0: it follows the uplift alone)",
                                    low=0.0, high=100.0)
    initial_wavelength: float = setting(200.0, "uplift: Perlin wavelength of that noise", low=1.0, high=1e7,
                                        unit="m")
    network_iterations: int = setting(2, "uplift: times the drainage is routed afresh over the steady surface it "
                                      "made (fewer keep more of the initial network)", low=1, high=1000)
    divide_smoothing: float = setting(0.0, "uplift: length over which hillslope diffusion rounds the steady surface "
                                      "(where basins integrated apart meet at their divides with a step; 0: none)",
                                      low=0.0, high=1e5, unit="m")
    lake_basin_depth: float = setting(3.0, "uplift: depth the closed depressions of the initial surface keep in "
                                      "the lowlands (below half the relief), where lakes then form (0: none)",
                                      low=0.0, high=1e4, unit="m")
    lake_basin_area: float = setting(3000.0, "uplift: the smallest of those depressions kept", low=0.0, high=1e12,
                                     unit="m2")
    time_step: float = setting(2e4, "transient: model time step", low=1.0, high=1e7, unit="yr")
    max_steps: int = setting(200, "transient: most model steps before stopping short of steady state", low=1,
                             high=100000)
    steady_tolerance: float = setting(1e-3, "transient: steady when no land cell moves more than this share of the "
                                      "uplift in one step", low=0.0, high=1.0, low_open=True)


def relative_uplift(sites, is_land, elevation, uplift, rng: np.random.Generator | None = None) -> np.ndarray:
    """The relative uplift ((n,) float64 in [0, 1], 0 at sea).

    The shape stage's ``uplift`` when there is one. Else one derived from the seed's
    distance-to-coast ``elevation`` ``e``: ``clip((e - COAST) / RAMP, 0, 1)`` (no uplift on a
    coastal strip, where plains form; full uplift inland of the ramp, so the interior is not one
    cone) times ``1 - VARIATION + VARIATION x p``, ``p`` in [0, 1] Perlin noise of wavelength
    :data:`UPLIFT_WAVELENGTH` metres read at a seed-drawn offset, so the uplift has several highs.
    """
    land = np.asarray(is_land, dtype=bool)
    if uplift is not None:
        return np.where(land, np.clip(np.asarray(uplift, dtype=np.float64), 0.0, 1.0), 0.0)
    e = np.asarray(elevation, dtype=np.float64)
    ramp = np.clip((e - COAST) / RAMP, 0.0, 1.0)
    if rng is not None and VARIATION > 0.0:
        ox, oy, base = noise_offsets(rng)
        ids = np.flatnonzero(land)
        xy = np.asarray(sites, dtype=np.float64)[ids] / UPLIFT_WAVELENGTH
        p = np.fromiter((noise.pnoise2(x + ox, y + oy, octaves=2, base=base) for x, y in xy.tolist()),
                        dtype=np.float64, count=ids.size)
        factor = np.ones(e.size)
        factor[ids] = 1.0 - VARIATION + VARIATION * np.clip(0.5 + p / 0.8, 0.0, 1.0)
        ramp = ramp * factor
    return np.where(land, ramp, 0.0)


#: The derived uplift (no shape stage): none below this distance-to-coast elevation (a coastal
#: strip), full uplift from COAST + RAMP inland, and a Perlin modulation of this depth.
COAST = 0.08
RAMP = 0.3
VARIATION = 0.6
UPLIFT_WAVELENGTH = 500.0


def _model_graph(sites, area, cells, is_land):
    """What both solvers work on: the land mask, sites and areas as float arrays, the adjacency,
    the border, the base levels (sea and border cells) and the :class:`~islandkit.streampower.Graph`."""
    land = np.asarray(is_land, dtype=bool)
    sites = np.asarray(sites, dtype=np.float64)
    border = np.asarray(cells.is_border, dtype=bool)
    off, nbr = cells.neighbor_offsets, cells.neighbor_cells
    return (land, sites, np.asarray(area, dtype=np.float64), off, nbr, border, ~land | border,
            sp.graph(sites, off, nbr))


def run(sites, area, cells, is_land, u, settings: TerrainConfig, z0=None):
    """Run the model; returns ``(z, report)``: z (n,) float64 in metres (0 at sea) and the report dict."""
    land, sites, area, off, nbr, border, base, g = _model_graph(sites, area, cells, is_land)
    rate = settings.uplift_rate * np.where(base, 0.0, u)
    dt = settings.time_step
    diffusion = None
    if settings.diffusivity > 0.0:
        pairs, length = sp.voronoi_edges(cells.edge_cells, cells.edge_corners, cells.corners)
        diffusion = sp.Diffusion(sites, area, pairs, length, base, settings.diffusivity, dt)
    talus = None
    if settings.critical_slope < 90.0:
        talus = _TalusGraph(sites, land, g.src, g.dst, float(np.tan(np.radians(settings.critical_slope))))
    z = np.zeros(len(area)) if z0 is None else np.where(base, 0.0, z0)
    limit = settings.steady_tolerance * settings.uplift_rate * dt
    change = np.inf
    steps = 0
    for steps in range(1, settings.max_steps + 1):
        dr = sp.route(z, g, base, area, land, border, off, nbr, fill=True)
        new = sp.stream_power_step(dr.surface, dr.receivers, dr.distance, dr.area, dr.stack,
                                   settings.erodibility, settings.area_exponent, dt, rate)
        if diffusion is not None:
            new = diffusion.step(new)
        if talus is not None:
            new = talus.limit(new, new)
        change = float(np.abs(new - z)[land].max())
        z = new
        if change <= limit:
            break
    # The surface handed on has its depressions filled too, as every step saw it.
    z = sp.route(z, g, base, area, land, border, off, nbr, fill=True).surface
    report = {"steps": steps, "max_change_m": change, "steady": bool(change <= limit),
              "tolerance_m": limit, "relief_m": float(z[land].max())}
    return z, report


def steady_state(sites, area, cells, is_land, u, settings: TerrainConfig, rng: np.random.Generator | None = None):
    """The steady state of uplift and stream power on the drainage network; ``(z, report)``.

    The drainage first forms on an initial surface, the uplift plus ``initial_relief`` x Perlin
    noise of ``initial_wavelength`` metres (the land before erosion organised it: without the
    noise every river would run straight down the uplift's slope, a comb of parallel spokes).
    Then ``network_iterations`` times: route the surface (depressions filled, steepest descent,
    drainage area in m²), and give every cell the height that balances erosion and uplift on
    that network (:func:`islandkit.streampower.steady_slopes`, integrated from the sea up),
    stopping early when the receivers no longer change. The report gives the iterations run,
    the receivers the last one changed and the largest height change it made (m).

    Parameters
    ----------
    u : (n,) float64 in [0, 1], the relative uplift (0 at sea)
    rng : the stage's random stream (the noise offsets); None: no noise

    Returns
    -------
    z : (n,) float64, m, 0 at sea
    report : dict
    """
    land, sites, area, off, nbr, border, base, g = _model_graph(sites, area, cells, is_land)
    # Land the shape does not raise still rises a little (PLAIN_UPLIFT of the full rate), so
    # coastal plains slope gently to the sea instead of lying flat at its level.
    rate = settings.uplift_rate * np.where(base, 0.0, PLAIN_UPLIFT + (1.0 - PLAIN_UPLIFT) * u ** settings.uplift_contrast)
    z = np.where(base, 0.0, u)
    if rng is not None and settings.initial_relief > 0.0:
        z = z + settings.initial_relief * np.where(base, 0.0, _perlin01(sites, land, settings.initial_wavelength, rng))
    basins = _closed_depressions(z, land, border, off, nbr, area, settings.lake_basin_area)
    previous = None
    changed, change, iterations = int(land.sum()), float("inf"), 0
    for iterations in range(1, settings.network_iterations + 1):
        dr = sp.route(z, g, base, area, land, border, off, nbr, fill=True)
        slope = np.where(base, 0.0, sp.steady_slopes(dr.area, rate, settings.erodibility, settings.area_exponent,
                                                     settings.channel_head_area, settings.hillslope_exponent))
        new = sp.integrate_slopes(slope, dr.receivers, dr.distance, dr.stack)
        if previous is not None:
            changed = int(np.count_nonzero(dr.receivers != previous))
            change = float(np.abs(new - z)[land].max())
        z, previous = new, dr.receivers
        if changed == 0:
            break
    z = sp.route(z, g, base, area, land, border, off, nbr, fill=True).surface
    report = {"method": "steady state", "iterations": iterations, "receivers_changed": changed,
              "max_change_m": change, "steady": changed == 0, "relief_m": float(z[land].max())}
    return z, report, basins


#: The relief (m) at which the steady surface's slopes are limited to ``critical_slope``: the
#: exporters' default height_scale, the height the highest land cell is given in metres.
HILLSLOPE_RELIEF = 150.0


def _smooth_divides(sites, area, land, cells, z, length: float):
    """``z`` after one implicit step of linear hillslope diffusion with ``D t = length²`` (sea
    fixed, canvas border closed): rounds the steps at divides over about ``length`` metres, the
    same at any cell count. 0: ``z`` unchanged."""
    if length <= 0.0:
        return z
    pairs, edge = sp.voronoi_edges(cells.edge_cells, cells.edge_corners, cells.corners)
    diffusion = sp.Diffusion(np.asarray(sites, dtype=np.float64), np.asarray(area, dtype=np.float64), pairs, edge,
                             ~land | np.asarray(cells.is_border, dtype=bool), length * length, 1.0)
    return diffusion.step(z)


def _threshold_hillslopes(sites, land, cells, z, critical_slope: float):
    """``z`` scaled to :data:`HILLSLOPE_RELIEF` and lowered wherever it is steeper than
    ``critical_slope`` degrees towards a neighbour (90: unchanged). Basins integrated apart meet
    at their divides with a step; real hillslopes fail there, at the angle of repose."""
    if critical_slope >= 90.0 or not land.any():
        return z
    g = sp.graph(np.asarray(sites, dtype=np.float64), cells.neighbor_offsets, cells.neighbor_cells)
    metres = z * (HILLSLOPE_RELIEF / max(float(z[land].max()), 1e-300))
    talus = _TalusGraph(np.asarray(sites, dtype=np.float64), land, g.src, g.dst,
                        float(np.tan(np.radians(critical_slope))))
    return talus.limit(metres, metres)


#: The uplift of land whose relative uplift is 0, as a share of ``uplift_rate``.
PLAIN_UPLIFT = 0.03


def _closed_depressions(z, land, border, off, nbr, area, min_area: float) -> np.ndarray:
    """The closed depressions of surface ``z`` of at least ``min_area`` m²: (n,) float64, each
    cell's depth below its depression's spill level as a share of that depression's deepest
    (0 outside them). Depressions are the connected land cells the Priority-Flood raises."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    filled, _ = fill_depressions(z, land, border, off, nbr)
    depth = np.where(land, filled - z, 0.0)
    wet = depth > 0
    out = np.zeros(len(z))
    if not wet.any():
        return out
    owner = owner_of_entries(off)
    keep = wet[owner] & wet[nbr]
    n = len(z)
    graph = coo_matrix((np.ones(int(keep.sum())), (owner[keep], nbr[keep])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    label = np.where(wet, label, -1)
    ids = label[wet]
    basin_area = np.bincount(ids, weights=area[wet])
    deepest = np.zeros(basin_area.size)
    np.maximum.at(deepest, ids, depth[wet])
    big = basin_area[ids] >= max(min_area, 1e-300)
    cells = np.flatnonzero(wet)[big]
    out[cells] = depth[cells] / deepest[label[cells]]
    return out


def _sink_basins(z, land, basins, depth_m: float, relief_m: float) -> np.ndarray:
    """``z`` (m) lowered by ``depth_m x basins`` in the lowlands (below half ``relief_m``): the
    closed depressions of the land before erosion that sediment had not yet filled, where the
    hydrology stage then finds lakes. Never below a millimetre above the sea."""
    if depth_m <= 0.0 or not basins.any():
        return z
    low = land & (basins > 0) & (z < 0.5 * relief_m)
    out = z.copy()
    out[low] = np.maximum(z[low] - depth_m * basins[low], 1e-3)
    return out


def _perlin01(sites, land, wavelength: float, rng: np.random.Generator) -> np.ndarray:
    """Four-octave Perlin noise in [0, 1] at the land's sites (0 elsewhere), read at offsets drawn from ``rng``."""
    ox, oy, base = noise_offsets(rng)
    ids = np.flatnonzero(land)
    xy = sites[ids] / wavelength
    p = np.fromiter((noise.pnoise2(x + ox, y + oy, octaves=4, base=base) for x, y in xy.tolist()),
                    dtype=np.float64, count=ids.size)
    out = np.zeros(len(land))
    out[ids] = np.clip(0.5 + 0.5 * p, 0.0, 1.0)
    return out


def landscape(sites, area, cells, is_land, elevation, uplift, settings: TerrainConfig, rng: np.random.Generator):
    """The steady-state elevation ((n,) float64, land in (0, 1], sea unchanged) and the report,
    or None when ``landscape`` is ``"distance"`` or there is no land.

    Parameters
    ----------
    sites : (n, 2) float64, m
    area : (n,) float64, m²
    cells : CellTopology
    is_land : (n,) bool
    elevation : (n,) float64, land (0, 1], sea [-1, 0)
    uplift : (n,) float64 in [0, 1] or None (no shape stage): the relative uplift
    settings : TerrainConfig
    rng : the stage's random stream (the derived uplift's noise offsets)
    """
    land = np.asarray(is_land, dtype=bool)
    if settings.landscape == "distance" or not land.any():
        return None
    u = relative_uplift(sites, land, elevation, uplift, rng)
    if settings.landscape == "uplift":
        z, report, basins = steady_state(sites, area, cells, land, u, settings, rng)
        z = _smooth_divides(sites, area, land, cells, z, settings.divide_smoothing)
        z = z * (HILLSLOPE_RELIEF / max(float(z[land].max()), 1e-300))
        if settings.critical_slope < 90.0:
            # In metres at HILLSLOPE_RELIEF, and kept so: renormalising would steepen every
            # slope again. The highest land cell ends at or a little below 1.
            z = _threshold_hillslopes(sites, land, cells, z, settings.critical_slope)
        z = _sink_basins(z, land, basins, settings.lake_basin_depth, HILLSLOPE_RELIEF)
        report["relief_m"] = float(z[land].max())
        z = z / HILLSLOPE_RELIEF
    else:
        z, report = run(sites, area, cells, land, u, settings)
        report = {"method": "transient", **report}
    out = np.array(elevation, dtype=np.float64)
    top = 1.0 if settings.landscape == "uplift" else float(z[land].max())
    heights = z[land] / top if top > 0 else np.zeros(int(land.sum()))
    # Cells the uplift never raised (a zero-uplift coast) still stand above the sea.
    out[land] = np.maximum(heights, _FLOOR)
    return out, report


#: The lowest land height handed on (elevation units): land stays above the sea level 0.
_FLOOR = 1e-6

STAGE = Stage("landscape", landscape, reads=("sites", "area", "cells", "is_land", "elevation"),
              optional_reads=("uplift",), writes=(ELEVATION, "landscape_report"), updates=("elevation",), group="terrain",
              settings=TerrainConfig, random=True, optional=True)
