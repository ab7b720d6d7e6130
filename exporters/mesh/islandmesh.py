"""The mesh the 3D formats read: :class:`IslandMesh`, its face kinds, and :func:`weld`.

An :class:`IslandMesh` is a triangle mesh in metres (+Y up, the frame of
:mod:`exporters.mesh.terrain`) with per-vertex normals, colours, UVs and cell ids and per-face
cell ids and kinds. Normals and colours may be held compactly (:class:`_Gathered`: a small table
and an index per element) and are gathered when read; :func:`_stored` hands a format the stored
form, to convert a chunk of rows at a time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .colors import _linear_colors

__all__ = ["IslandMesh", "weld", "TOP", "WALL", "BASE"]

#: ``face_kind`` values.
TOP, WALL, BASE = 0, 1, 2

@dataclass(frozen=True, eq=False)
class IslandMesh:
    """A triangle mesh with per-vertex attributes and per-face cell ids.

    Attributes
    ----------
    vertices : (v, 3) float64, metres, +Y up (see the module docstring for the frame)
    faces : (f, 3) int64, counter-clockwise seen from outside (normals point out of the solid)
    face_normals : (f, 3) float64, unit
    vertex_normals : (v, 3) float64, unit; flat (the face normal) on terraces, walls and the base,
        smoothed across cells on the ``smooth`` surface
    vertex_colors : (v, 4) float32, **sRGB** in [0, 1] (the biome colours as written in the
        biome table); use :attr:`vertex_colors_linear` where a format wants linear colour
        (glTF ``COLOR_0``, USD ``displayColor``)
    uv : (v, 2) float64, ``u = x / size``, ``v = y / size``: texture space with the origin at the
        top-left of the biome PNG (glTF convention; USD wants ``1 - v``)
    cell_of_face : (f,) int64, the cell a face belongs to: tops and walls belong to the cell whose
        prism they bound (a wall to the higher cell, a border skirt to its border cell);
        ``-1`` for the bottom cap and the sea surface
    cell_of_vertex : (v,) int64, the same per vertex (vertices are never shared between cells)
    face_kind : (f,) int8, ``TOP``, ``WALL`` or ``BASE``

    The normals and colours of a :func:`build_mesh` mesh are kept compactly (an index into a
    table of the distinct normals, the colour table of the cells) and handed out as full arrays
    each time they are read, so a million-cell island's mesh holds about 1.4 GB, not 2.4 GB.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    vertex_normals: np.ndarray
    vertex_colors: np.ndarray
    uv: np.ndarray
    cell_of_face: np.ndarray
    cell_of_vertex: np.ndarray
    face_kind: np.ndarray

    def __post_init__(self) -> None:
        # One mesh serves several formats in an export (see build_mesh): nobody may change it.
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    def __getattribute__(self, name: str):
        value = object.__getattribute__(self, name)
        if value.__class__ is _Gathered:
            return value.array()
        return value

    @property
    def vertex_colors_linear(self) -> np.ndarray:
        """(v, 4) float32: RGB converted from sRGB to linear, alpha unchanged."""
        return _linear_colors(self.vertex_colors)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner of the axis-aligned box around the vertices."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def to_trimesh(self):
        """The mesh as a ``trimesh.Trimesh`` (``process=False``: vertices stay split per cell),
        with the normals, 8-bit sRGB vertex colours, the texture UVs and the cell of every vertex
        (``vertex_attributes["cell_id"]``) attached."""
        import trimesh

        colors = np.round(self.vertex_colors * 255.0).astype(np.uint8)
        mesh = trimesh.Trimesh(
            vertices=self.vertices,
            faces=self.faces,
            face_normals=self.face_normals,
            vertex_normals=self.vertex_normals,
            vertex_colors=colors,
            process=False,
            validate=False,
        )
        # int32: PLY's "int" (trimesh would write numpy's int64 as "int64", which no PLY reader knows).
        mesh.vertex_attributes["cell_id"] = self.cell_of_vertex.astype(np.int32)
        mesh.metadata["uv"] = self.uv
        return mesh

class _Gathered:
    """A mesh array kept as ``table[index]`` (a few distinct rows, an int32 index per element)
    and gathered each time it is read: read-only, the same values as the stored array."""

    __slots__ = ("table", "index")

    def __init__(self, table: np.ndarray, index: np.ndarray) -> None:
        self.table, self.index = table, index

    def __len__(self) -> int:
        return len(self.index)

    @property
    def shape(self) -> tuple:
        return (len(self.index), *self.table.shape[1:])

    @property
    def dtype(self) -> np.dtype:
        return self.table.dtype

    def __getitem__(self, rows: slice) -> np.ndarray:
        """Some rows, gathered (what a format converting a chunk at a time reads)."""
        return np.take(self.table, self.index[rows], axis=0, mode="clip")

    def array(self) -> np.ndarray:
        out = np.take(self.table, self.index, axis=0, mode="clip")
        out.flags.writeable = False
        return out


def _stored(mesh, name: str):
    """``mesh.<name>`` as it is stored: an array, or for a compact field an object with ``len``,
    ``shape``, ``dtype`` and row slicing (``stored[lo:hi]``) that never builds the whole array."""
    if isinstance(mesh, IslandMesh):
        return object.__getattribute__(mesh, name)
    return getattr(mesh, name)

def weld(mesh: IslandMesh):
    """The mesh with exactly coincident vertices merged, as a ``trimesh.Trimesh``.

    Split vertices are what make per-cell colours and flat shading exact, but they hide the
    topology; welding them (exact equality: shared corners are copies of the same numbers) gives
    the solid whose ``is_watertight``, ``is_winding_consistent`` and ``is_volume`` can be asked.
    """
    import trimesh

    unique, inverse = np.unique(mesh.vertices, axis=0, return_inverse=True)
    return trimesh.Trimesh(unique, inverse.reshape(-1)[mesh.faces], process=False, validate=False)
