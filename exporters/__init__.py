"""islandkit's file formats: one module per format, each registered through the ``islandkit.formats`` entry points.

Formats (each a ``FORMAT = Format(...)`` named in ``pyproject.toml``; a format module never imports
another):

- ``png``: :mod:`exporters.png` (biome texture, heightmap, normal map, masks, water mask; tiles)
- ``preview``: :mod:`exporters.preview` (the shaded map preview, also batch thumbnails and
  ``Island._repr_png_``)
- ``json``: :mod:`exporters.regions` (the region list) and ``geojson``: :mod:`exporters.geojson`
- ``gltf``: :mod:`exporters.gltf` (document assembly; its binary encoding, GLB container, buffer
  packing and accessors, is :mod:`exporters.gltfbin`)
- ``usd`` and ``usdz``: :mod:`exporters.usd`; imported only when a USD format runs, the layers
  (:mod:`exporters._usdlayers`), the terrain's Vt arrays and look groups (:mod:`exporters._usdgeometry`,
  shared product ``"usd terrain"``) and the prim authoring (:mod:`exporters._usdauthor`); the usdz
  archive is :mod:`exporters.usdzip`
- ``obj``, ``stl`` and ``ply``: :mod:`exporters.meshfiles`
- ``html``: :mod:`exporters.html` (the offline 3D viewer page; its JavaScript in ``exporters/viewer/``,
  its mesh the ``gltf`` format's glb, reached through the registry)
- ``rivers``: :mod:`exporters.rivers` (river splines in the glTF frame, from the water mesh's centre lines)

Not a format: :mod:`exporters.blender_scene`, a script run inside Blender (or with the ``bpy``
module) that builds one ``.blend`` from an export folder; it imports nothing of islandkit's.

Shared products (neutral modules, no format; what several formats compute for each other is built
once per export through :func:`islandkit.formats.memoized` / :func:`islandkit.formats.shared`):

- rasters: :mod:`exporters.raster` (the cell raster), :mod:`exporters.texture` (the biome texture
  and its blending across cell borders), :mod:`exporters.normalmap` (the normal map and the
  ``normal_texture`` option of glTF and USD),
  :mod:`exporters.water` (rivers and lakes on the raster), :mod:`exporters.heightmap` and
  :mod:`exporters.trigrid` (the heightmap and its barycentric raster), :mod:`exporters.heightfiles`
- heights and units: :mod:`exporters.heights`; tiles: :mod:`exporters.tiles`
- the mesh family, :mod:`exporters.mesh`: the terrain solid (:mod:`exporters.mesh.terrain`, with
  :mod:`~exporters.mesh.walls` and :mod:`~exporters.mesh.assembly`), the mesh type
  (:mod:`~exporters.mesh.islandmesh`), the sea (:mod:`~exporters.mesh.sea`), the shared-vertex mesh
  (:mod:`~exporters.mesh.shared`), river and lake meshes (:mod:`~exporters.mesh.water`) and the
  collision mesh (:mod:`~exporters.mesh.collision`); ``exporters.sharedmesh``,
  ``exporters.watermesh`` and ``exporters.collision`` are kept for old import paths
- cell texts of the JSON formats: :mod:`exporters.celltext`

The export protocol itself (registry, options, staging, publishing) is islandkit's
(:mod:`islandkit.formats`); the names below are re-exported from there so that
``exporters.export(island, "gltf", "out/")`` reads naturally.
"""
from islandkit.formats import (
    ExportError, ExportOptionError, Format, UnknownFormatError, available_formats, check_target, export,
    export_many, get_format, register_format, resolve_formats, unregister_format,
)
from islandkit.options import ExportOptions

__all__ = [
    "export",
    "export_many",
    "available_formats",
    "get_format",
    "register_format",
    "unregister_format",
    "resolve_formats",
    "check_target",
    "Format",
    "ExportOptions",
    "ExportError",
    "ExportOptionError",
    "UnknownFormatError",
]
