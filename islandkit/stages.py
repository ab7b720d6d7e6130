"""The stage list: every pipeline stage's declaration, in the order they run.

Adding a stage is one module (its pure function, its :class:`~islandkit.stage.Stage` and its
:class:`~islandkit.settings.Settings` group) and one entry here; the config, the CLI flags, TOML,
the schemas and every format that writes all attributes follow from the declaration.
"""
from __future__ import annotations

from . import biomes, cells, climate, erosion, hydrology, lloyd, relief, sampling, shape, terrain, uplift, water
from .stage import Stage, check_stage_list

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
    uplift.STAGE,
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

# Every read is written earlier and every rewrite declared: checked once, at import.
check_stage_list(STAGES)
