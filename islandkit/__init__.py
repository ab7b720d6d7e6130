"""islandkit: seeded, Lloyd-relaxed Voronoi islands for game assets.

>>> import islandkit
>>> island = islandkit.generate(seed=7, cells=2000)
>>> island.n_cells
2000
"""
from ._version import __version__
from .biomes import BIOMES
from .config import CanvasConfig, ConfigError, IslandConfig, LandConfig, SitesConfig, WaterConfig
from .island import Island
from .pipeline import STAGES, generate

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
]
