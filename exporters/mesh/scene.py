"""The island as a ``trimesh.Scene`` (terrain and sea), for trimesh's own exporters and for Python."""
from __future__ import annotations

from .sea import build_sea_surface
from .terrain import build_mesh

__all__ = ["island_scene"]

def island_scene(island, options, *, print_base: float = 0.0):
    """The island as a ``trimesh.Scene``: node ``Island`` (the solid, with its vertex colours and
    the biome texture's UVs; its base ``print_base`` below the surface's lowest point when that is
    above 0, :func:`~exporters.mesh.terrain.build_mesh`) and, with ``options.sea``, node ``Sea``;
    metres, +Y up.

    The object to hand to trimesh's own exporters (OBJ, STL, PLY, ...) or to inspect from Python.
    """
    import trimesh

    scene = trimesh.Scene()
    scene.add_geometry(build_mesh(island, options, print_base=print_base).to_trimesh(), node_name="Island",
                       geom_name="Island")
    if options.sea:
        scene.add_geometry(build_sea_surface(island, options).to_trimesh(), node_name="Sea", geom_name="Sea")
    return scene
