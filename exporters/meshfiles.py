"""The ``obj``, ``stl`` and ``ply`` formats: the elevation mesh streamed to disk in chunks of rows.

These are the formats every DCC tool and mesh library reads. They are written straight from the
:class:`~exporters.mesh.islandmesh.IslandMesh` arrays, ``CHUNK_ROWS`` vertices or faces at a time,
so a million-cell island never holds its whole file in memory (trimesh's exporters build the
whole file as one string or buffer: 1.7 GB of OBJ text, several copies of the mesh). The bytes
are trimesh's: the files are exactly what ``island_scene(island, options).to_geometry().export()``
writes (:func:`exporters.mesh.scene.island_scene`), which the tests check byte for byte, so
trimesh stays the reference and any reader of trimesh's files reads these.

OBJ and PLY carry the biome colours per vertex (OBJ as the common ``v x y z r g b`` extension, PLY
as ``uchar`` RGBA and the cell of each vertex as ``int cell_id``), STL geometry only. Coordinates as
in every 3D format: metres, +Y up, the canvas centred on the origin; with ``--sea`` the sea surface
follows the terrain as one more part of the same mesh. The glTF and USD writers stay direct:
trimesh cannot write float ``COLOR_0``, a custom ``_CELL_ID`` attribute, node names of islandkit's
choosing, ``extras`` or USD at all.

numpy and the mesh builders are imported when a file is written, not when the format is declared.
"""
from __future__ import annotations

from pathlib import Path

from islandkit.formats import ExportOptionError, Format

from .heights import HeightOptions, UnitsOptions
from .mesh.terrain import MeshOptions, PrintOptions
from .texture import PaletteOptions

__all__ = ["write_obj", "write_stl", "write_ply", "check_print", "OBJ_FORMAT", "STL_FORMAT", "PLY_FORMAT",
           "CHUNK_ROWS"]

#: Vertices (or faces) converted and written at a time: a few MB of text or binary per chunk.
CHUNK_ROWS = 1 << 16

#: The comment trimesh's exporters put at the top of every file (kept: the files are trimesh's bytes).
_HEADER = "https://github.com/mikedh/trimesh"


def _parts(island, options, print_base: float = 0.0) -> list:
    """The meshes written as one: the terrain solid (on a flat base ``print_base`` metres below its
    lowest point, if > 0), then the sea surface if asked."""
    from .mesh.sea import build_sea_surface
    from .mesh.terrain import build_mesh

    parts = [build_mesh(island, options, print_base=print_base)]
    if options.sea:
        parts.append(build_sea_surface(island, options))
    return parts


def _colors8(mesh, lo: int, hi: int):
    """(hi - lo, 4) uint8: rows ``lo:hi`` of the vertex colours as 8-bit sRGB (what trimesh stores)."""
    import numpy as np

    from .mesh.islandmesh import _stored

    return np.round(np.asarray(_stored(mesh, "vertex_colors")[lo:hi]) * 255.0).astype(np.uint8)


def _chunks(n: int):
    for lo in range(0, n, CHUNK_ROWS):
        yield lo, min(n, lo + CHUNK_ROWS)


def _report(name: str, done: int, total: int) -> None:
    from islandkit.progress import report

    report(f"export {name}", done, total)


def write_obj(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.obj``: ``v x y z r g b`` lines (colours as floats in [0, 1]), then ``f`` lines.

    Numbers as trimesh writes them: coordinates and colours with 8 decimals, 1-based indices.
    """
    import numpy as np

    parts = _parts(island, options)
    path = Path(folder) / f"{name}.obj"
    total = sum(len(m.vertices) + len(m.faces) for m in parts)
    done = 0
    with open(path, "w", encoding="ascii", newline="\n") as out:
        # trimesh names the concatenated mesh after its last part: "Island", or "Sea" with the sea.
        out.write(f"# {_HEADER}\n\no {'Sea' if len(parts) > 1 else 'Island'}\n")
        for mesh in parts:
            vertices = mesh.vertices
            for lo, hi in _chunks(len(vertices)):
                blob = np.column_stack((vertices[lo:hi], _colors8(mesh, lo, hi)[:, :3].astype(np.float64) / 255.0))
                # "%.8f" is the same correctly rounded conversion as trimesh's "{:.8f}".
                out.write(("v %.8f %.8f %.8f %.8f %.8f %.8f\n" * (hi - lo)) % tuple(blob.ravel().tolist()))
                done += hi - lo
                _report("obj", done, total)
        offset = 1
        for mesh in parts:
            faces = mesh.faces
            for lo, hi in _chunks(len(faces)):
                out.write(("f %d %d %d\n" * (hi - lo)) % tuple((faces[lo:hi] + offset).ravel().tolist()))
                done += hi - lo
                _report("obj", done, total)
            offset += len(mesh.vertices)
        out.write("\n")
    return [path]


def write_stl(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.stl``: binary STL (an 80-byte header of zeros, the triangle count, then per
    triangle its face normal and three corners as float32 and a zero attribute word); with
    ``print_base`` the solid stands on a flat base that many metres below its lowest surface point
    (for 3D printing)."""
    check_print(options)
    import numpy as np
    from trimesh.triangles import normals as triangle_normals

    record = np.dtype([("normals", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attributes", "<u2")])
    parts = _parts(island, options, options.print_base)
    path = Path(folder) / f"{name}.stl"
    total = sum(len(m.faces) for m in parts)
    done = 0
    with open(path, "wb") as out:
        out.write(bytes(80) + np.uint32(total).astype("<u4").tobytes())
        for mesh in parts:
            vertices, faces = mesh.vertices, mesh.faces
            for lo, hi in _chunks(len(faces)):
                corners = vertices[faces[lo:hi]]
                # trimesh writes the normals it computes from the corners (not the mesh's own: they
                # differ in the sign of some zeros), a degenerate triangle's as zeros.
                unit, valid = triangle_normals(corners)
                packed = np.zeros(hi - lo, dtype=record)
                packed["normals"][valid] = unit
                packed["vertices"] = corners
                out.write(packed.tobytes())
                done += hi - lo
                _report("stl", done, total)
    return [path]


def check_print(options) -> None:
    """A print base makes the STL one closed solid: the open sea surface cannot come with it."""
    if options.print_base > 0.0 and options.sea:
        raise ExportOptionError("print_base: the STL for printing is one closed solid; leave out sea (the open sea "
                                "surface), or set print_base 0")


def write_ply(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.ply``: binary little-endian PLY, vertices (float32 position, uchar RGBA, int
    ``cell_id``: -1 off the cells) then triangles (a uchar count and three int indices)."""
    import numpy as np

    parts = _parts(island, options)
    path = Path(folder) / f"{name}.ply"
    n_vertices = sum(len(m.vertices) for m in parts)
    n_faces = sum(len(m.faces) for m in parts)
    vertex = np.dtype([("vertex", "<f4", (3,)), ("rgba", "<u1", (4,)), ("cell_id", "<i4")])
    face = np.dtype([("count", "<u1"), ("index", "<i4", (3,))])
    header = "".join([
        "ply\nformat binary_little_endian 1.0\n", f"comment {_HEADER}\n",
        f"element vertex {n_vertices}\n", "property float x\nproperty float y\nproperty float z\n",
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n",
        "property int cell_id\n", f"element face {n_faces}\n", "property list uchar int vertex_indices\n",
        "end_header\n",
    ])
    total, done = n_vertices + n_faces, 0
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        for mesh in parts:
            cells = mesh.cell_of_vertex
            for lo, hi in _chunks(len(mesh.vertices)):
                packed = np.zeros(hi - lo, dtype=vertex)
                packed["vertex"] = mesh.vertices[lo:hi]
                packed["rgba"] = _colors8(mesh, lo, hi)
                packed["cell_id"] = cells[lo:hi]
                out.write(packed.tobytes())
                done += hi - lo
                _report("ply", done, total)
        offset = 0
        for mesh in parts:
            faces = mesh.faces
            for lo, hi in _chunks(len(faces)):
                packed = np.zeros(hi - lo, dtype=face)
                packed["count"] = 3
                packed["index"] = faces[lo:hi] + offset
                out.write(packed.tobytes())
                done += hi - lo
                _report("ply", done, total)
            offset += len(mesh.vertices)
    return [path]


_OPTIONS = (MeshOptions, UnitsOptions, HeightOptions, PaletteOptions)
_USES = ("mesh",)  # the shared product they read (islandkit.formats.memoized)
_TRIMESH = (("trimesh", "trimesh"),)  # stl: trimesh's face normals
OBJ_FORMAT = Format("obj", (".obj",), "elevation mesh as Wavefront OBJ with vertex colours (trimesh's layout)",
                    write_obj, options=_OPTIONS, uses=_USES, order=70)
STL_FORMAT = Format("stl", (".stl",), "elevation mesh as binary STL (trimesh's layout); --print-base for 3D printing",
                    write_stl, options=(*_OPTIONS, PrintOptions), requires=_TRIMESH, uses=_USES, check=check_print,
                    order=80)
PLY_FORMAT = Format("ply", (".ply",), "elevation mesh as binary PLY with vertex colours (trimesh's layout)",
                    write_ply, options=_OPTIONS, uses=_USES, order=90)
