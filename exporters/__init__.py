"""islandkit's file formats: one module per format, each registered through the ``islandkit.formats`` entry points.

``png``, ``json`` (:mod:`exporters.regions`), ``geojson``, ``gltf``, ``usd`` and ``usdz``
(:mod:`exporters.usd`), ``obj``, ``stl`` and ``ply`` (:mod:`exporters.meshfiles`). A format module
never imports another; what several share lives in the neutral modules :mod:`exporters.texture`,
:mod:`exporters.heightmap`, :mod:`exporters.heights`, :mod:`exporters.mesh` and
:mod:`exporters.celltext`. The export protocol itself (registry, options, staging, publishing)
is islandkit's (:mod:`islandkit.formats`); the names below are re-exported from there so that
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
