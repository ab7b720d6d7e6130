"""The sea-level surface: a flat translucent square at 0 m over the whole canvas (``options.sea``)."""
from __future__ import annotations

import numpy as np

from islandkit.biomes import hex_to_rgb

from .assembly import _assemble, _Part
from .islandmesh import TOP, IslandMesh

__all__ = ["build_sea_surface", "SEA_COLOR", "SEA_ALPHA"]

#: sRGB colour of the sea-level surface (its alpha is ``SEA_ALPHA``).
SEA_COLOR = "#3d7fb5"
SEA_ALPHA = 0.6

def build_sea_surface(island, options) -> IslandMesh:
    """A flat square at sea level (0 m) over the whole canvas: 4 vertices, 2 triangles, facing up.

    Its ``vertex_colors`` are ``SEA_COLOR`` with alpha ``SEA_ALPHA``; its faces belong to no cell.
    """
    s = island.canvas_size
    xy = np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]])
    part = _Part(
        xy=xy,
        y=np.zeros(4),
        # Corners 0-1-2-3 run counter-clockwise in (x, y); reversed they face +Y (see _terraced_tops).
        faces=np.array([[0, 2, 1], [0, 3, 2]], dtype=np.int64),
        face_normals=np.array([0.0, 1.0, 0.0]),
        vertex_normals=np.array([0.0, 1.0, 0.0]),
        cell_of_vertex=np.full(4, -1, dtype=np.int64),
        cell_of_face=np.full(2, -1, dtype=np.int64),
        kind=TOP,
    )
    sea = np.array([*hex_to_rgb(SEA_COLOR)], dtype=np.float64) / 255.0
    mesh = _assemble(island, options.meters_per_unit, [part], np.empty((0, 3)))
    colors = np.tile(np.append(sea, SEA_ALPHA), (4, 1)).astype(np.float32)
    return IslandMesh(**{**mesh.__dict__, "vertex_colors": colors})
