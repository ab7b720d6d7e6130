"""islandkit: seeded, Lloyd-relaxed Voronoi islands for game assets.

>>> import islandkit
>>> island = islandkit.generate(seed=7, cells=2000)
>>> island.n_cells
2000
"""
from importlib import import_module
from typing import TYPE_CHECKING

from ._version import __version__
from .settings import ConfigError
from . import formats as _formats  # the registry: ExportOptions() defaults to its formats' groups

# The rest is imported on first use (PEP 562), so ``islandkit --version`` and ``islandkit --help``
# never import numpy, scipy or a stage: name -> the submodule that defines it.
_LAZY = {
    "Attribute": "attributes", "AttributeTable": "attributes", "BIOMES": "biomes",
    "CanvasConfig": "config", "IslandConfig": "config", "Island": "island",
    "STAGE_NAMES": "pipeline", "STAGES": "pipeline", "generate": "pipeline",
    "SitesConfig": "sampling", "Stage": "stage", "LandConfig": "terrain", "WaterConfig": "water",
}


if TYPE_CHECKING:  # the same names, seen by type checkers and the API pages (mkdocstrings)
    from .attributes import Attribute, AttributeTable
    from .biomes import BIOMES
    from .config import CanvasConfig, IslandConfig
    from .island import Island
    from .pipeline import STAGE_NAMES, STAGES, generate
    from .sampling import SitesConfig
    from .stage import Stage
    from .terrain import LandConfig
    from .water import WaterConfig


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
