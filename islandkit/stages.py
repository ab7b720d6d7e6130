"""The stage list: every pipeline stage's declaration, in the order they run.

Adding a stage is one module (its pure function, its :class:`~islandkit.stage.Stage` and its
:class:`~islandkit.settings.Settings` group) and one entry here; the config, the CLI flags, TOML,
the schemas and every format that writes all attributes follow from the declaration.
"""
from __future__ import annotations

from . import biomes, cells, climate, erosion, hydrology, lloyd, relief, sampling, shape, terrain, water
from .stage import Stage

__all__ = ["STAGES"]

#: The stages, in the order they run.
STAGES: tuple[Stage, ...] = (
    sampling.STAGE,
    lloyd.STAGE,
    cells.STAGE,
    terrain.LAND_STAGE,
    shape.STAGE,
    terrain.ELEVATION_STAGE,
    relief.STAGE,
    climate.RAIN_STAGE,
    erosion.STAGE,
    climate.TEMPERATURE_STAGE,
    water.FRESHWATER_STAGE,
    water.MOISTURE_STAGE,
    biomes.STAGE,
    hydrology.STAGE,
    climate.MOISTURE_STAGE,
    climate.BIOME_STAGE,
)
