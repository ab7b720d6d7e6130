"""The shared-vertex terraced mesh: the same solid as the terraced mesh, one vertex per cell, corner and height."""
from __future__ import annotations

import numpy as np
import pytest

from exporters import ExportOptions
from exporters.mesh import TOP, WALL, build_mesh, weld
from exporters.mesh.shared import build_shared_mesh


def _by_position(mesh):
    """The faces as (f, 9) corner coordinates and the order that sorts them (same corner order)."""
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].reshape(len(mesh.faces), 9)
    return corners, np.lexsort(corners.T[::-1])


@pytest.fixture(scope="module", params=[{}, {"height_scale": 300.0, "meters_per_unit": 0.5, "show_freshwater": True}],
                ids=["default", "scaled"])
def pair(request, small_island):
    options = ExportOptions(mesh_style="terraced", **request.param)
    return build_mesh(small_island, options), build_shared_mesh(small_island, options)


def test_same_triangles_facing_the_same_way(pair):
    full, shared = pair
    a, ia = _by_position(full)
    b, ib = _by_position(shared)
    assert np.array_equal(a[ia], b[ib])  # exact: the same numbers, corner order (winding) kept
    assert np.array_equal(np.asarray(full.cell_of_face)[ia], np.asarray(shared.cell_of_face)[ib])
    assert np.array_equal(np.asarray(full.face_kind)[ia], np.asarray(shared.face_kind)[ib])
    solid = weld(shared)
    assert solid.is_watertight and solid.is_winding_consistent and solid.volume > 0
    assert np.array_equal(solid.vertices, weld(full).vertices)


def test_one_vertex_per_cell_corner_and_height(pair, small_island):
    full, shared = pair
    rows = np.column_stack([shared.cell_of_vertex, shared.vertices])
    assert len(np.unique(rows, axis=0)) == len(rows)  # no two vertices a reader could merge
    # every face lies on vertices of its own cell, so colours and cell ids are exact per face
    assert (shared.cell_of_vertex[shared.faces] == shared.cell_of_face[:, None]).all()
    # the tops and walls of a cell share them: 12 a cell instead of 20 on the reference island
    assert len(shared.vertices) <= 0.62 * len(full.vertices)
    assert len(shared.faces) == len(full.faces)


def test_vertices_and_faces_come_cell_by_cell_with_the_cap_last(pair, small_island):
    _, shared = pair
    n = small_island.n_cells
    group = np.where(shared.cell_of_vertex < 0, n, shared.cell_of_vertex)
    assert (np.diff(group) >= 0).all() and group[-1] == n
    face_group = np.where(shared.cell_of_face < 0, n, shared.cell_of_face)
    assert (np.diff(face_group) >= 0).all()


def test_attributes_per_face_corner(pair):
    """Colours and cell ids as the unshared mesh has them; UVs too, except where a wall now uses
    its cell's top corner: there it has the top's UV (the corner itself), not the inset one."""
    full, shared = pair
    _, ia = _by_position(full)
    _, ib = _by_position(shared)
    fa, fb = np.asarray(full.faces)[ia], np.asarray(shared.faces)[ib]
    assert np.array_equal(full.vertex_colors[fa], shared.vertex_colors[fb])
    assert np.array_equal(full.cell_of_vertex[fa], shared.cell_of_vertex[fb])
    kind = np.asarray(shared.face_kind)[ib]
    same = np.all(full.uv[fa] == shared.uv[fb], axis=-1)
    assert same[kind == TOP].all()
    changed = ~same
    assert changed.any() and (kind[changed.any(axis=1)] == WALL).all()
    # The top UV of the same cell at the same point of the unshared mesh (its tops' vertices).
    top_faces = np.asarray(full.faces)[np.asarray(full.face_kind) == TOP].ravel()
    top_uv = {(int(c), *map(float, p)): tuple(map(float, u))
              for c, p, u in zip(full.cell_of_vertex[top_faces], full.vertices[top_faces], full.uv[top_faces])}
    for vertex in np.unique(fb[changed]):
        key = (int(shared.cell_of_vertex[vertex]), *map(float, shared.vertices[vertex]))
        assert top_uv[key] == tuple(map(float, shared.uv[vertex]))


def test_only_the_terraced_style_shares(small_island):
    with pytest.raises(ValueError, match="terraced"):
        build_shared_mesh(small_island, ExportOptions(mesh_style="smooth"))
