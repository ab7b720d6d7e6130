"""The 3D island solid (exporters.mesh): closed, outward-facing, in metres, and textured cell-exactly."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("trimesh")

from exporters import texture  # noqa: E402
from exporters.heights import elevation_to_metres  # noqa: E402
from exporters.mesh import BASE, BASE_COLOR, BASE_MARGIN, TOP, WALL, build_mesh, build_sea_surface, weld  # noqa: E402
from islandkit.biomes import hex_to_rgb  # noqa: E402
from exporters import ExportOptions  # noqa: E402

STYLES = ("terraced", "smooth")
ISLANDS = ("small_island", "no_land_island", "all_land_island")


def _base(options: ExportOptions) -> float:
    """The base plane: BASE_MARGIN * height_scale below the deepest possible sea floor (elevation -1)."""
    deepest = float(elevation_to_metres(np.array([-1.0]), options)[0])
    return deepest - BASE_MARGIN * options.height_scale


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("fixture", ISLANDS)
def test_solid_is_closed_and_consistently_wound(request, fixture, style):
    island = request.getfixturevalue(fixture)
    mesh = build_mesh(island, ExportOptions(mesh_style=style))
    solid = weld(mesh)
    # Welded (coincident positions merged), every edge has exactly two faces traversing it in
    # opposite directions, and the enclosed volume is positive: outward normals.
    assert solid.is_watertight
    assert solid.is_winding_consistent
    assert solid.is_volume
    assert solid.volume > 0


@pytest.mark.parametrize("fixture", ISLANDS)
def test_terraced_volume_is_the_sum_of_the_cell_prisms(request, fixture):
    island = request.getfixturevalue(fixture)
    options = ExportOptions(meters_per_unit=2.0, mesh_style="terraced")
    height = elevation_to_metres(island.elevation, options)
    expected = float(np.sum(island.area * (height - _base(options)))) * options.meters_per_unit**2
    assert weld(build_mesh(island, options)).volume == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("style", STYLES)
def test_bounds_are_the_canvas_in_metres_from_base_to_highest_cell(small_island, style):
    options = ExportOptions(mesh_style=style, meters_per_unit=0.5, height_scale=200.0)
    mesh = build_mesh(small_island, options)
    half = small_island.canvas_size / 2 * 0.5
    top = elevation_to_metres(small_island.elevation, options).max()
    np.testing.assert_allclose(mesh.bounds, [[-half, _base(options), -half], [half, top, half]])


def test_terraced_counts_and_cell_ids(small_island):
    mesh = build_mesh(small_island, ExportOptions(mesh_style="terraced"))
    sizes = small_island.polygon_sizes
    tops = mesh.face_kind == TOP
    assert tops.sum() == (sizes - 2).sum()
    # Every cell's top: its own copies of its corners, its polygon fanned into k - 2 triangles.
    np.testing.assert_array_equal(np.bincount(mesh.cell_of_face[tops], minlength=small_island.n_cells), sizes - 2)
    assert (mesh.face_kind == WALL).any() and (mesh.face_kind == BASE).any()
    np.testing.assert_array_equal(mesh.cell_of_face[mesh.face_kind == BASE], -1)
    # Vertices are never shared between cells: each face's vertices carry its cell id.
    np.testing.assert_array_equal(mesh.cell_of_vertex[mesh.faces], np.repeat(mesh.cell_of_face[:, None], 3, axis=1))
    # Each top sits at its cell's height.
    height = elevation_to_metres(small_island.elevation, ExportOptions())
    top_vertices = mesh.faces[tops].ravel()
    np.testing.assert_array_equal(mesh.vertices[top_vertices, 1], height[mesh.cell_of_vertex[top_vertices]])


def test_walls_stand_exactly_on_the_border_and_where_heights_step(no_land_island):
    # With no land most cells lie at the deepest sea floor: their tops meet edge to edge, no wall.
    options = ExportOptions()
    mesh = build_mesh(no_land_island, options)
    height = elevation_to_metres(no_land_island.elevation, options)
    a, b = no_land_island.edge_cells.T
    inner = b >= 0
    h_b = height[np.maximum(b, 0)]
    stepped = inner & (height[a] != h_b)
    assert stepped.sum() < inner.sum() // 2
    higher = np.where(height[a] > h_b, a, b)
    owners = np.union1d(a[~inner], higher[stepped])
    np.testing.assert_array_equal(np.unique(mesh.cell_of_face[mesh.face_kind == WALL]), owners)


@pytest.mark.parametrize("style", STYLES)
def test_normals_are_unit_and_point_the_way_the_faces_wind(small_island, style):
    mesh = build_mesh(small_island, ExportOptions(mesh_style=style))
    tri = mesh.vertices[mesh.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    assert area2.min() > 0, "no zero-area triangles"
    np.testing.assert_allclose(np.einsum("ij,ij->i", cross / area2[:, None], mesh.face_normals), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertex_normals, axis=1), 1.0, atol=1e-12)
    tops = mesh.face_kind == TOP
    assert (mesh.face_normals[tops, 1] > 0).all()
    assert (mesh.face_normals[mesh.face_kind == BASE] == [0, -1, 0]).all()
    np.testing.assert_array_equal(mesh.face_normals[mesh.face_kind == WALL, 1], 0.0)


def test_terraces_are_flat_shaded(small_island):
    mesh = build_mesh(small_island, ExportOptions(mesh_style="terraced"))
    for corner in range(3):
        np.testing.assert_array_equal(mesh.vertex_normals[mesh.faces[:, corner]], mesh.face_normals)


@pytest.mark.parametrize("style", STYLES)
def test_texture_lands_on_its_cells(small_island, style):
    size = 256
    mesh = build_mesh(small_island, ExportOptions(mesh_style=style))
    cells = texture.cell_of_pixel(small_island, size)
    rgb = texture.biome_texture(small_island, size, cells=cells)
    tops = np.flatnonzero(mesh.face_kind == TOP)
    # Sample the texture at the area-weighted centre of each cell's top, as a renderer would.
    uv = mesh.uv[mesh.faces[tops]]
    tri = mesh.vertices[mesh.faces[tops]]
    weight = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cell = mesh.cell_of_face[tops]
    n = small_island.n_cells
    centre = np.column_stack([np.bincount(cell, weight * uv[:, :, k].mean(axis=1), n) for k in (0, 1)])
    centre /= np.bincount(cell, weight, n)[:, None]
    px = np.clip((centre * size).astype(int), 0, size - 1)
    np.testing.assert_array_equal(cells[px[:, 1], px[:, 0]], np.arange(n))
    # ... and the vertex colours are that same colour (sRGB, as in the texture).
    colour = np.zeros((n, 3))
    colour[mesh.cell_of_vertex[mesh.faces[tops, 0]]] = mesh.vertex_colors[mesh.faces[tops, 0], :3]
    np.testing.assert_array_equal(rgb[px[:, 1], px[:, 0]], np.round(colour * 255).astype(np.uint8))


def test_wall_uvs_sample_their_own_cell(small_island):
    size = 1024
    mesh = build_mesh(small_island, ExportOptions())
    cells = texture.cell_of_pixel(small_island, size)
    walls = np.unique(mesh.faces[mesh.face_kind == WALL])
    px = np.clip((mesh.uv[walls] * size).astype(int), 0, size - 1)
    assert np.mean(cells[px[:, 1], px[:, 0]] == mesh.cell_of_vertex[walls]) > 0.99


def test_uv_is_canvas_position_over_size(small_island):
    mesh = build_mesh(small_island, ExportOptions(meters_per_unit=3.0))
    tops = np.unique(mesh.faces[mesh.face_kind == TOP])
    xz = mesh.vertices[tops][:, [0, 2]] / 3.0 + small_island.canvas_size / 2
    np.testing.assert_allclose(mesh.uv[tops], xz / small_island.canvas_size, atol=1e-12)


def test_sea_surface_is_a_flat_square_at_zero(small_island):
    sea = build_sea_surface(small_island, ExportOptions(meters_per_unit=2.0))
    assert sea.vertices.shape == (4, 3) and sea.faces.shape == (2, 3)
    np.testing.assert_array_equal(sea.vertices[:, 1], 0.0)
    np.testing.assert_allclose(sea.bounds[:, [0, 2]], [[-1500, -1500], [1500, 1500]])
    tri = sea.vertices[sea.faces]
    assert (np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 1] > 0).all()
    np.testing.assert_array_equal(sea.cell_of_face, -1)


def test_to_trimesh_keeps_split_vertices_and_attributes(small_island):
    mesh = build_mesh(small_island, ExportOptions())
    tm = mesh.to_trimesh()
    assert len(tm.vertices) == len(mesh.vertices) and len(tm.faces) == len(mesh.faces)
    np.testing.assert_allclose(tm.bounds, mesh.bounds)
    # 8-bit sRGB: each cell's palette colour (texture.cell_colors, the biome texture's), the base's BASE_COLOR.
    base_rgb = np.array(hex_to_rgb(BASE_COLOR), dtype=np.uint8)
    cell = mesh.cell_of_vertex
    expected = np.where((cell >= 0)[:, None], texture.cell_colors(small_island)[np.maximum(cell, 0)], base_rgb)
    np.testing.assert_array_equal(tm.visual.vertex_colors[:, :3], expected)


def test_linear_colours_are_darker_except_black_and_white(small_island):
    mesh = build_mesh(small_island, ExportOptions())
    lin, srgb = mesh.vertex_colors_linear, mesh.vertex_colors
    inside = (srgb[:, :3] > 0.01) & (srgb[:, :3] < 0.99)
    assert (lin[:, :3][inside] < srgb[:, :3][inside]).all()
    np.testing.assert_array_equal(lin[:, 3], srgb[:, 3])


def test_building_is_fast(default_island):
    for style in STYLES:
        start = time.perf_counter()
        build_mesh(default_island, ExportOptions(mesh_style=style))
        assert time.perf_counter() - start < 0.5
