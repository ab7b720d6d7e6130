"""Clipped Voronoi cells and Lloyd relaxation: geometry invariants and the seed's centroid formula."""
from __future__ import annotations

import numpy as np
import pytest

import islandkit
from islandkit import cells


def shoelace(poly: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area and centroid of a polygon, the seed report's formula (section 5.2)."""
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    return area, np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


@pytest.fixture(scope="module", params=[("uniform", 0), ("uniform", 50), ("poisson", 3)], ids=str)
def island(request):
    sampling, lloyd = request.param
    return islandkit.generate(seed=11, cells=1500, lloyd=lloyd, sampling=sampling)


def test_every_site_has_a_closed_polygon(island):
    sizes = island.polygon_sizes
    assert len(sizes) == island.n_cells
    assert sizes.min() >= 3
    for i in range(0, island.n_cells, 7):
        poly = island.cell_polygon(i)
        assert not np.allclose(poly[0], poly[-1]), "the first corner is not repeated"


def test_areas_sum_to_the_canvas(island):
    size = island.canvas_size
    assert abs(island.area.sum() - size * size) / (size * size) < 1e-9
    assert (island.area > 0).all()


def test_polygons_are_convex_counter_clockwise_and_inside_the_canvas(island):
    size = island.canvas_size
    assert island.corners.min() >= 0.0 and island.corners.max() <= size
    shoelace_area = np.empty(island.n_cells)
    for i in range(island.n_cells):
        poly = island.cell_polygon(i)
        edges = np.roll(poly, -1, axis=0) - poly
        turn = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        assert (turn > -1e-9 * size * size).all(), f"cell {i} is not convex and counter-clockwise"
        shoelace_area[i], _ = shoelace(poly)
    np.testing.assert_allclose(shoelace_area, island.area, rtol=1e-9, atol=1e-9 * size * size)


def test_cells_are_the_nearest_site_regions(island):
    """A point lies in the polygon of its nearest site: the cells are the Voronoi cells, clipped."""
    rng = np.random.default_rng(0)
    size = island.canvas_size
    probes = rng.uniform(0, size, size=(400, 2))
    nearest = np.argmin(((probes[:, None, :] - island.sites[None, :, :]) ** 2).sum(axis=2), axis=1)
    for p, i in zip(probes, nearest):
        poly = island.cell_polygon(i)
        edges = np.roll(poly, -1, axis=0) - poly
        rel = p - poly
        assert (edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= -1e-6 * size).all()


def test_adjacency_is_symmetric_and_matches_shared_corners(island):
    for i in range(island.n_cells):
        nbrs = island.neighbors(i)
        assert i not in nbrs
        assert (np.diff(nbrs) > 0).all()
        mine = set(island.polygon_corners[island.polygon_offsets[i]:island.polygon_offsets[i + 1]])
        for j in nbrs:
            assert i in island.neighbors(j)
            theirs = set(island.polygon_corners[island.polygon_offsets[j]:island.polygon_offsets[j + 1]])
            assert len(mine & theirs) == 2, "neighbours share exactly one edge: two corners"


def test_border_edges_lie_on_the_canvas_border(island):
    size = island.canvas_size
    border = island.edge_cells[:, 1] == -1
    ends = island.corners[island.edge_corners[border]]  # (b, 2, 2)
    on_x = (ends[:, :, 0] == 0) | (ends[:, :, 0] == size)
    on_y = (ends[:, :, 1] == 0) | (ends[:, :, 1] == size)
    same_side = (on_x.all(axis=1) & (ends[:, 0, 0] == ends[:, 1, 0])) | (
        on_y.all(axis=1) & (ends[:, 0, 1] == ends[:, 1, 1]))
    assert same_side.all()
    assert np.isclose(np.linalg.norm(ends[:, 0] - ends[:, 1], axis=1).sum(), 4 * size)


def test_four_symmetric_sites_split_the_canvas_into_quarters():
    sites = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]])
    area, centroid = cells.cell_areas_and_centroids(sites, 1.0)
    np.testing.assert_allclose(area, 0.25, atol=1e-12)
    np.testing.assert_allclose(centroid, sites, atol=1e-12)


def test_two_sites_split_along_their_bisector():
    sites = np.array([[0.1, 0.5], [0.5, 0.5]])  # bisector x = 0.3
    area, centroid = cells.cell_areas_and_centroids(sites, 1.0)
    np.testing.assert_allclose(area, [0.3, 0.7], atol=1e-12)
    np.testing.assert_allclose(centroid, [[0.15, 0.5], [0.65, 0.5]], atol=1e-12)


def test_centroids_match_the_seed_polygon_formula():
    rng = np.random.default_rng(5)
    sites = cells.sample_uniform(300, 1500.0, rng)
    area, centroid = cells.cell_areas_and_centroids(sites, 1500.0)
    topo = cells.build_topology(sites, 1500.0)
    for i in range(300):
        poly = topo.corners[topo.polygon_corners[topo.polygon_offsets[i]:topo.polygon_offsets[i + 1]]]
        a, c = shoelace(poly)
        assert a == pytest.approx(area[i], rel=1e-9)
        np.testing.assert_allclose(c, centroid[i], atol=1e-7)


def test_lloyd_moves_sites_to_centroids_and_keeps_them_inside():
    rng = np.random.default_rng(2)
    sites = cells.sample_uniform(500, 100.0, rng)
    _, centroid = cells.cell_areas_and_centroids(sites, 100.0)
    one_step = cells.lloyd_relax(sites, 100.0, 1)
    # Lloyd steps nudge the mirror images by 1e-9 of the canvas to spare Qhull the cocircular
    # ties; near an edge that moves a centroid by up to ~1e-7 of the canvas.
    np.testing.assert_allclose(one_step, centroid, atol=1e-6 * 100.0)
    relaxed = cells.lloyd_relax(sites, 100.0, 30)
    assert (relaxed > 0).all() and (relaxed < 100.0).all()
    # Relaxation evens out the cells: the spread of areas drops a lot.
    before, _ = cells.cell_areas_and_centroids(sites, 100.0)
    after, _ = cells.cell_areas_and_centroids(relaxed, 100.0)
    assert after.std() / after.mean() < 0.5 * before.std() / before.mean()


def test_zero_lloyd_iterations_keeps_the_sampled_sites():
    sites = cells.sample_uniform(100, 10.0, np.random.default_rng(1))
    np.testing.assert_array_equal(cells.lloyd_relax(sites, 10.0, 0), sites)


def test_poisson_disk_sites_keep_their_distance():
    sites = cells.sample_poisson_disk(2000, 1500.0, np.random.default_rng(3))
    assert sites.shape == (2000, 2)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(sites).query(sites, k=2)
    spacing = 1500.0 / np.sqrt(2000)
    assert d[:, 1].min() > 0.5 * spacing, "blue noise: no two sites crowd each other"
    uniform = cells.sample_uniform(2000, 1500.0, np.random.default_rng(3))
    du, _ = cKDTree(uniform).query(uniform, k=2)
    assert d[:, 1].min() > 10 * du[:, 1].min()
