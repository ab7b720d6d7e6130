"""Cell-graph hydrology shared by the stages that need drainage: depression filling, routing, river networks.

:mod:`islandkit.hydrology` (the stage), :mod:`islandkit.erosion`, :mod:`islandkit.climate` and
:mod:`islandkit.streampower` import these; :mod:`islandkit.hydrology` re-exports them under their
old names.
"""
from .fill import fill_depressions, priority_flood_reference
from .graph import border_cells, owner_of_entries
from .rivers import Lake, River
from .routing import Routing, discharge, route

__all__ = ["fill_depressions", "priority_flood_reference", "border_cells", "owner_of_entries", "Lake", "River",
           "Routing", "discharge", "route"]
