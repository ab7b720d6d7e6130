"""islandkit: seeded, Lloyd-relaxed Voronoi islands for game assets.

>>> import islandkit
>>> island = islandkit.generate(seed=7, cells=2000)
>>> island.n_cells
2000
"""
from ._version import __version__
from .attributes import Attribute, AttributeTable
from .biomes import BIOMES
from .config import CanvasConfig, ConfigError, IslandConfig
from . import formats as _formats  # the registry: ExportOptions() defaults to its formats' groups
from .island import Island
from .pipeline import STAGE_NAMES, STAGES, generate
from .sampling import SitesConfig
from .stage import Stage
from .terrain import LandConfig
from .water import WaterConfig

__all__ = [
    "__version__",
    "generate",
    "Island",
    "IslandConfig",
    "CanvasConfig",
    "SitesConfig",
    "LandConfig",
    "WaterConfig",
    "ConfigError",
    "BIOMES",
    "STAGES",
    "STAGE_NAMES",
    "Stage",
    "Attribute",
    "AttributeTable",
]
