"""Putting a mesh together: the pieces (:class:`_Part`) a mesh is built from, and :func:`_assemble`,
which concatenates them into one :class:`~exporters.mesh.islandmesh.IslandMesh` in the output frame.

Each piece is given in canvas ``(x, y)`` plus height in metres; :func:`_assemble` moves it into
the frame ``X = (x - size / 2) * meters_per_unit``, ``Y`` = height, ``Z = (y - size / 2) *
meters_per_unit``, divides UVs by the canvas size and colours every vertex from its cell's row
of the colour table (the last row, ``BASE_COLOR``, for vertices of no cell).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.biomes import hex_to_rgb

from .islandmesh import IslandMesh, _Gathered

__all__ = ["BASE_COLOR"]

#: sRGB colour of the bottom cap (never seen from above; neutral dark soil).
BASE_COLOR = "#4a4036"

@dataclass
class _Part:
    """One piece of the mesh in canvas (x, y) plus height, before the pieces are concatenated.

    Normals may be given compactly: a (3,) row shared by every element, or ``(table, index)``
    meaning ``table[index]`` (one row per wall, gathered straight into the assembled mesh), so
    no part holds a (v, 3) copy of what is one vector per wall.
    """

    xy: np.ndarray  # (v, 2) canvas units
    y: np.ndarray  # (v,) metres
    faces: np.ndarray  # (f, 3) local vertex indices
    face_normals: object  # (f, 3) in the output frame (X, Y, Z), a (3,) row, or (table, index)
    vertex_normals: object  # (v, 3), a (3,) row, or (table, index)
    cell_of_vertex: np.ndarray  # (v,)
    cell_of_face: np.ndarray  # (f,)
    kind: int
    uv_xy: np.ndarray | None = None  # (v, 2) canvas point whose texture colour the vertex shows; None: xy


def _put(out: np.ndarray, value) -> None:
    """Write a compact :class:`_Part` normal (array, (3,) row or (table, index)) into ``out``."""
    if isinstance(value, tuple):
        table, index = value
        np.take(table, index, axis=0, out=out, mode="clip")
    else:
        out[...] = value

def _compact_normals(values: list, rows: list[slice], total: int):
    """The normals of all parts as one :class:`_Gathered` (when every part gives them compactly:
    a (3,) row or ``(table, index)``), else as one (total, 3) float64 array."""
    if total >= 2**31 or any(isinstance(v, np.ndarray) and v.ndim == 2 for v in values):
        out = np.empty((total, 3))
        for value, r in zip(values, rows):
            _put(out[r], value)
        return out
    tables, index = [], np.empty(total, dtype=np.int32)
    at = 0
    for value, r in zip(values, rows):
        if isinstance(value, tuple):
            table, local = value
            np.add(local, at, out=index[r], casting="unsafe")
        else:
            table = np.asarray(value, dtype=np.float64).reshape(1, 3)
            index[r] = at
        tables.append(np.asarray(table, dtype=np.float64))
        at += len(table)
    return _Gathered(np.concatenate(tables), index)


def _color_table(cell_colors: np.ndarray) -> np.ndarray:
    """(n + 1, 4) float32 sRGBA: every cell's colour, then the bottom cap's (``BASE_COLOR``) in
    the last row, so ``table[cell]`` colours a vertex and ``table[-1]`` one of no cell."""
    base_rgb = np.array(hex_to_rgb(BASE_COLOR)) / 255.0
    table = np.ones((len(cell_colors) + 1, 4), dtype=np.float32)
    table[:-1, :3] = np.asarray(cell_colors, dtype=np.float64).reshape(-1, 3)
    table[-1, :3] = base_rgb
    return table


def _assemble(island, mpu: float, parts: list[_Part], cell_colors: np.ndarray) -> IslandMesh:
    """Concatenate the parts, move them into the output frame and attach colours and UVs.

    Each output array is allocated once and filled part by part, and each part's arrays are
    dropped as soon as they are copied, so the build never holds two copies of the mesh.
    """
    s = island.canvas_size
    counts = [len(p.y) for p in parts]
    face_counts = [len(p.faces) for p in parts]
    nv, nf = sum(counts), sum(face_counts)
    v_at = np.cumsum([0, *counts])
    f_at = np.cumsum([0, *face_counts])
    rows = [slice(int(v_at[i]), int(v_at[i + 1])) for i in range(len(parts))]
    face_rows = [slice(int(f_at[i]), int(f_at[i + 1])) for i in range(len(parts))]

    vertices = np.empty((nv, 3))
    uv = np.empty((nv, 2))
    for p, r in zip(parts, rows):
        for out_col, in_col in ((0, 0), (2, 1)):
            np.subtract(p.xy[:, in_col], s / 2, out=vertices[r, out_col])
            vertices[r, out_col] *= mpu
        vertices[r, 1] = p.y
        np.divide(p.xy if p.uv_xy is None else p.uv_xy, s, out=uv[r])
        p.xy = p.y = p.uv_xy = None
    faces = np.empty((nf, 3), dtype=np.int64)
    for p, r, fr in zip(parts, rows, face_rows):
        np.add(p.faces, r.start, out=faces[fr])
        p.faces = None
    face_normals = _compact_normals([p.face_normals for p in parts], face_rows, nf)
    vertex_normals = _compact_normals([p.vertex_normals for p in parts], rows, nv)
    for p in parts:
        p.face_normals = p.vertex_normals = None
    cell_of_face = np.empty(nf, dtype=np.int64)
    face_kind = np.empty(nf, dtype=np.int8)
    for p, fr in zip(parts, face_rows):
        cell_of_face[fr] = p.cell_of_face
        face_kind[fr] = p.kind
        p.cell_of_face = None
    cell_of_vertex = np.empty(nv, dtype=np.int64)
    for p, r in zip(parts, rows):
        cell_of_vertex[r] = p.cell_of_vertex
        p.cell_of_vertex = None
    table = _color_table(cell_colors)
    if len(cell_colors) and nv < 2**31:
        index = cell_of_vertex.astype(np.int32)
        index[index < 0] = len(table) - 1
        colors = _Gathered(table, index)
    else:
        colors = np.ones((nv, 4), dtype=np.float32)
        if len(cell_colors):
            np.take(table, np.where(cell_of_vertex >= 0, cell_of_vertex, len(table) - 1), axis=0, out=colors,
                    mode="clip")
    return IslandMesh(
        vertices=vertices,
        faces=faces,
        face_normals=face_normals,
        vertex_normals=vertex_normals,
        vertex_colors=colors,
        uv=uv,
        cell_of_face=cell_of_face,
        cell_of_vertex=cell_of_vertex,
        face_kind=face_kind,
    )
