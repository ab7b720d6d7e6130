"""The ``obj``, ``stl`` and ``ply`` formats: the elevation mesh written through trimesh's own exporters.

These are the formats every DCC tool and mesh library reads; trimesh writes them well, so they go
through ``trimesh.exchange`` unchanged (:func:`exporters.mesh.scene.island_scene` is the scene it gets).
OBJ and PLY carry the biome colours per vertex (OBJ as the common ``v x y z r g b`` extension),
STL geometry only. Coordinates as in every 3D format: metres, +Y up, the canvas centred on the
origin. The glTF and USD writers stay direct: trimesh cannot write float ``COLOR_0``, a custom
``_CELL_ID`` attribute, node names of islandkit's choosing, ``extras`` or USD at all.
"""
from __future__ import annotations

from pathlib import Path

from islandkit.formats import ExportOptionError, Format

from .heights import HeightOptions, UnitsOptions
from .mesh.scene import island_scene
from .mesh.terrain import MeshOptions, PrintOptions
from .texture import PaletteOptions

__all__ = ["write_obj", "write_stl", "write_ply", "check_print", "OBJ_FORMAT", "STL_FORMAT", "PLY_FORMAT"]


def _export(island, folder: Path, name: str, options, file_type: str, print_base: float = 0.0) -> list[Path]:
    # One mesh: the scene's geometries concatenated (the sea surface, if asked, included).
    mesh = island_scene(island, options, print_base=print_base).to_geometry()
    path = Path(folder) / f"{name}.{file_type}"
    data = mesh.export(file_type=file_type, **({"include_texture": False} if file_type == "obj" else {}))
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return [path]


def write_obj(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.obj`` (positions, normals, vertex colours)."""
    return _export(island, folder, name, options, "obj")


def write_stl(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.stl`` (binary STL: triangles and their normals); with ``print_base`` the solid
    stands on a flat base that many metres below its lowest surface point (for 3D printing)."""
    check_print(options)
    return _export(island, folder, name, options, "stl", options.print_base)


def check_print(options) -> None:
    """A print base makes the STL one closed solid: the open sea surface cannot come with it."""
    if options.print_base > 0.0 and options.sea:
        raise ExportOptionError("print_base: the STL for printing is one closed solid; leave out sea (the open sea "
                                "surface), or set print_base 0")


def write_ply(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.ply`` (binary PLY: positions, faces, vertex colours)."""
    return _export(island, folder, name, options, "ply")


_OPTIONS = (MeshOptions, UnitsOptions, HeightOptions, PaletteOptions)
_TRIMESH = (("trimesh", "trimesh"),)
_USES = ("mesh",)  # the shared product they read (islandkit.formats.memoized)
OBJ_FORMAT = Format("obj", (".obj",), "elevation mesh as Wavefront OBJ with vertex colours (through trimesh)",
                    write_obj, options=_OPTIONS, requires=_TRIMESH, uses=_USES, order=70)
STL_FORMAT = Format("stl", (".stl",), "elevation mesh as binary STL (through trimesh); --print-base for 3D printing",
                    write_stl, options=(*_OPTIONS, PrintOptions), requires=_TRIMESH, uses=_USES, check=check_print,
                    order=80)
PLY_FORMAT = Format("ply", (".ply",), "elevation mesh as binary PLY with vertex colours (through trimesh)",
                    write_ply, options=_OPTIONS, requires=_TRIMESH, uses=_USES, order=90)
