"""generate(config) -> Island: the seed's stages chained, each with its own random stream."""
from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from . import biomes, cells, sampling, terrain, water
from .config import IslandConfig
from .island import Island

__all__ = ["generate", "STAGES", "ProgressCallback"]

#: Stage names in order, as reported to progress callbacks and in ``Island.stage_seconds``.
STAGES = ("sites", "lloyd", "cells", "land", "elevation", "freshwater", "moisture", "biomes")

#: ``progress(stage, done, total)``: ``done`` of ``total`` units of ``stage`` are finished.
ProgressCallback = Callable[[str, int, int], None]


def generate(config: IslandConfig | None = None, *, progress: ProgressCallback | None = None, **overrides: Any) -> Island:
    """Generate the island a config describes.

    Parameters
    ----------
    config : IslandConfig, optional
        Defaults to ``IslandConfig()`` (the seed report's settings).
    progress : callable(stage, done, total), optional
        Called as stages advance (Lloyd once per iteration); for progress bars.
    **overrides
        Plain field names replacing config values, e.g. ``generate(seed=7, cells=2000)``.

    Returns
    -------
    Island

    Raises
    ------
    islandkit.ConfigError
        If a config value or override is not allowed.
    """
    config = (config or IslandConfig()).replace(**overrides) if overrides else (config or IslandConfig())
    report = progress or (lambda stage, done, total: None)
    size = config.canvas.size
    # One child stream per random stage, so changing one stage never reshuffles another.
    sites_rng, land_rng, water_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(3))
    seconds: dict[str, float] = {}

    def timed(stage: str, fn: Callable[[], Any], *, reports_itself: bool = False) -> Any:
        start = time.perf_counter()
        result = fn()
        seconds[stage] = time.perf_counter() - start
        if not reports_itself:
            report(stage, 1, 1)
        return result

    n = config.sites.cells
    sampler = {"uniform": sampling.sample_uniform, "poisson": sampling.sample_poisson_disk,
               "hex": sampling.sample_jittered_hex}[config.sites.sampling]
    sites = timed("sites", lambda: sampler(n, size, sites_rng))
    iterations = config.sites.lloyd_iterations
    sites = timed(
        "lloyd",
        lambda: cells.lloyd_relax(sites, size, iterations, progress=lambda d, t: report("lloyd", d, t)),
        reports_itself=iterations > 0,  # once per iteration, the last one marking the stage done
    )
    topology = timed("cells", lambda: cells.build_topology(sites, size))
    offsets = terrain.noise_offsets(land_rng)
    is_land = timed("land", lambda: terrain.land_mask(sites, size, config.land, offsets))
    elevation = timed("elevation", lambda: terrain.elevation(sites, is_land, size))
    is_fresh = timed("freshwater", lambda: water.freshwater(elevation, is_land, config.water, water_rng))
    moisture = timed("moisture", lambda: water.moisture(sites, is_land, is_fresh))
    biome = timed("biomes", lambda: biomes.classify(is_land, elevation, moisture))

    neighbor_offsets, neighbor_cells = _adjacency(topology.edge_cells, n)
    return Island(
        config=config,
        sites=sites,
        area=topology.area,
        corners=topology.corners,
        polygon_offsets=topology.polygon_offsets,
        polygon_corners=topology.polygon_corners,
        neighbor_offsets=neighbor_offsets,
        neighbor_cells=neighbor_cells,
        edge_corners=topology.edge_corners,
        edge_cells=topology.edge_cells,
        is_land=is_land,
        elevation=elevation,
        is_freshwater=is_fresh,
        moisture=moisture,
        biome=biome,
        stage_seconds=seconds,
    )


def _adjacency(edge_cells: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists from the interior edges, each list ascending."""
    inner = edge_cells[edge_cells[:, 1] >= 0]
    src = np.concatenate([inner[:, 0], inner[:, 1]])
    dst = np.concatenate([inner[:, 1], inner[:, 0]])
    order = np.lexsort((dst, src))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))]).astype(np.int64)
    return offsets, dst[order].astype(np.int64)
