"""The mesh family: the island's 3D geometry, shared by the 3D formats (glTF, USD, OBJ/STL/PLY).

None of these modules is a format; each builds a shared product that the formats memoize per export
(:func:`islandkit.formats.memoized` / :func:`islandkit.formats.shared`):

- :mod:`~exporters.mesh.terrain`: the island solid, ``terraced`` or ``smooth`` (:func:`build_mesh`,
  :class:`MeshOptions`; product ``"mesh"``), built from the tops and bottom cap there and the walls
  and skirts of :mod:`~exporters.mesh.walls`, put together by :mod:`~exporters.mesh.assembly`;
- :mod:`~exporters.mesh.islandmesh`: the mesh type the formats read (:class:`IslandMesh`, the face
  kinds ``TOP``, ``WALL``, ``BASE``, :func:`weld`); :mod:`~exporters.mesh.colors`: sRGB to linear;
- :mod:`~exporters.mesh.sea`: the sea-level surface (:func:`build_sea_surface`);
- :mod:`~exporters.mesh.scene`: terrain and sea as a ``trimesh.Scene`` (:func:`island_scene`);
- :mod:`~exporters.mesh.shared`: the terraced solid with shared vertices, for compact glTF
  (product ``"shared mesh"``);
- :mod:`~exporters.mesh.water`: river ribbons and lake surfaces (product ``"water_mesh"``);
- :mod:`~exporters.mesh.collision`: the simplified collision solid (product ``"collision mesh"``).

The names below are those ``exporters.mesh`` always had (it was one module), so
``from exporters.mesh import build_mesh`` keeps working.
"""
from .colors import srgb_to_linear
from .islandmesh import BASE, TOP, WALL, IslandMesh, weld
from .assembly import BASE_COLOR
from .walls import WALL_UV_INSET
from .terrain import BASE_MARGIN, MESH_STYLES, MeshOptions, PrintOptions, build_mesh
from .sea import SEA_ALPHA, SEA_COLOR, build_sea_surface
from .scene import island_scene

__all__ = [
    "MeshOptions",
    "PrintOptions",
    "MESH_STYLES",
    "IslandMesh",
    "build_mesh",
    "build_sea_surface",
    "island_scene",
    "weld",
    "srgb_to_linear",
    "TOP",
    "WALL",
    "BASE",
    "BASE_MARGIN",
    "BASE_COLOR",
    "SEA_COLOR",
    "SEA_ALPHA",
    "WALL_UV_INSET",
]
