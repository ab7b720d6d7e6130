"""Clipped Voronoi cells and Lloyd relaxation: geometry invariants and the seed's centroid formula."""
from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay
import pytest

import islandkit
from islandkit import cells, lloyd, sampling
from helpers import shoelace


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
    sites = sampling.sample_uniform(300, 1500.0, rng)
    area, centroid = cells.cell_areas_and_centroids(sites, 1500.0)
    topo = cells.build_topology(sites, 1500.0)
    for i in range(300):
        poly = topo.corners[topo.polygon_corners[topo.polygon_offsets[i]:topo.polygon_offsets[i + 1]]]
        a, c = shoelace(poly)
        assert a == pytest.approx(area[i], rel=1e-9)
        np.testing.assert_allclose(c, centroid[i], atol=1e-7)


def test_lloyd_moves_sites_to_centroids_and_keeps_them_inside():
    rng = np.random.default_rng(2)
    sites = sampling.sample_uniform(500, 100.0, rng)
    _, centroid = cells.cell_areas_and_centroids(sites, 100.0)
    one_step = lloyd.lloyd_relax(sites, 100.0, 1)
    # Lloyd steps nudge the mirror images by 1e-9 of the canvas to spare Qhull the cocircular
    # ties; near an edge that moves a centroid by up to ~1e-7 of the canvas.
    np.testing.assert_allclose(one_step, centroid, atol=1e-6 * 100.0)
    relaxed = lloyd.lloyd_relax(sites, 100.0, 30)
    assert (relaxed > 0).all() and (relaxed < 100.0).all()
    # Relaxation evens out the cells: the spread of areas drops a lot.
    before, _ = cells.cell_areas_and_centroids(sites, 100.0)
    after, _ = cells.cell_areas_and_centroids(relaxed, 100.0)
    assert after.std() / after.mean() < 0.5 * before.std() / before.mean()


def test_zero_lloyd_iterations_keeps_the_sampled_sites():
    sites = sampling.sample_uniform(100, 10.0, np.random.default_rng(1))
    np.testing.assert_array_equal(lloyd.lloyd_relax(sites, 10.0, 0), sites)


def test_poisson_disk_sites_keep_their_distance():
    sites = sampling.sample_poisson_disk(2000, 1500.0, np.random.default_rng(3))
    assert sites.shape == (2000, 2)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(sites).query(sites, k=2)
    spacing = 1500.0 / np.sqrt(2000)
    assert d[:, 1].min() > 0.5 * spacing, "blue noise: no two sites crowd each other"
    uniform = sampling.sample_uniform(2000, 1500.0, np.random.default_rng(3))
    du, _ = cKDTree(uniform).query(uniform, k=2)
    assert d[:, 1].min() > 10 * du[:, 1].min()


# Lloyd with a reused triangulation: the points move, Lawson flips restore Delaunay, and a fresh
# triangulation is the fallback. ``reuse=False`` is the reference: a fresh Delaunay every step.

def _start(method: str, n: int, size: float, seed: int = 4) -> np.ndarray:
    sampler = sampling.sample_uniform if method == "uniform" else sampling.sample_poisson_disk
    return sampler(n, size, np.random.default_rng(seed))


@pytest.mark.parametrize("size", [1.0, 1500.0, 1e6])
@pytest.mark.parametrize("sampling", ["uniform", "poisson"])
def test_repaired_lloyd_matches_a_fresh_delaunay_every_step(sampling, size):
    sites = _start(sampling, 1200, size)
    for steps in (1, 4, 15):
        repaired, stats = lloyd.relax(sites, size, steps, reuse=True)
        reference, _ = lloyd.relax(sites, size, steps, reuse=False)
        np.testing.assert_allclose(repaired, reference, rtol=0, atol=1e-6 * size)
    assert sum(stats["rebuilds"]) < steps / 2, "most steps were repaired, not rebuilt"


def _assert_valid_delaunay(mesh) -> None:
    """CCW triangles, neighbour pointers that agree both ways, every edge locally Delaunay."""
    s, nb, pts = mesh.simplices, mesh.neighbors, mesh.points
    xs, ys = pts[:, 0].copy(), pts[:, 1].copy()
    assert (lloyd.orientation(xs, ys, s) > 0).all()
    t, k = np.nonzero(nb >= 0)
    u = nb[t, k]
    back = nb[u] == t[:, None]
    assert (back.sum(axis=1) == 1).all(), "each neighbour points back exactly once"
    j = np.argmax(back, axis=1)
    edge_t = np.sort(np.column_stack([s[t, (k + 1) % 3], s[t, (k + 2) % 3]]), axis=1)
    edge_u = np.sort(np.column_stack([s[u, (j + 1) % 3], s[u, (j + 2) % 3]]), axis=1)
    np.testing.assert_array_equal(edge_t, edge_u)
    assert not lloyd.in_circle(xs, ys, s[t, k], s[t, (k + 1) % 3], s[t, (k + 2) % 3], s[u, j]).any()


def test_repaired_triangulation_is_the_delaunay_triangulation():
    size = 1500.0
    sites = _start("uniform", 3000, size, seed=9)
    relaxed = lloyd.lloyd_relax(sites, size, 8, reuse=False)
    mesh = lloyd.FlipMesh(relaxed, size)
    moved = lloyd.lloyd_relax(relaxed, size, 1, reuse=False)
    assert mesh.move_to(moved), "a Lloyd step from relaxed sites needs no rebuild"
    assert mesh.last_flips > 0
    _assert_valid_delaunay(mesh)
    # Same point set triangulated afresh: the same triangles with a site, but for ties (a site,
    # a neighbour and their mirror images are cocircular up to the nudge: either diagonal will do).
    fresh = Delaunay(mesh.points, qhull_options=cells.QHULL_OPTIONS).simplices
    fresh = fresh[fresh.min(axis=1) < len(moved)]
    as_set = lambda tris: set(map(tuple, np.sort(tris, axis=1).tolist()))
    assert len(as_set(mesh.site_simplices) ^ as_set(fresh)) <= 0.002 * len(fresh)
    # And the cells are the exact clipped Voronoi cells.
    area, centroid = cells.areas_and_centroids(
        mesh.points, mesh.site_simplices, mesh.site_centres, len(moved))
    exact_area, exact_centroid = cells.cell_areas_and_centroids(moved, size)
    np.testing.assert_allclose(area, exact_area, rtol=0, atol=1e-6 * size * size / len(moved))
    np.testing.assert_allclose(centroid, exact_centroid, rtol=0, atol=1e-6 * size)


def test_later_steps_flip_and_rarely_rebuild():
    _, stats = lloyd.relax(_start("uniform", 4000, 1500.0), 1500.0, 40)
    rebuilds, flips = np.array(stats["rebuilds"]), np.array(stats["flips"])
    assert rebuilds[0] == 1, "the first step triangulates"
    assert rebuilds[10:].sum() <= 2
    repaired = rebuilds == 0
    assert (flips[repaired][:10] > 0).all(), "sites moving a lot change the triangulation"
    assert flips[repaired][-5:].mean() < flips[repaired][:5].mean(), "fewer flips as Lloyd settles"
    assert max(stats["rounds"]) < lloyd.MAX_FLIP_ROUNDS


def test_a_sliver_that_inverts_falls_back_to_a_rebuild():
    size = 100.0
    sites = lloyd.lloyd_relax(_start("uniform", 400, size), size, 10)
    mesh = lloyd.FlipMesh(sites, size)
    # Push one site across the far side of its neighbourhood: its triangles invert.
    moved = sites.copy()
    moved[200] += 3.0 * size / np.sqrt(len(sites))
    assert not mesh.move_to(moved)


def test_repaired_lloyd_is_deterministic_and_reports_progress():
    sites = _start("uniform", 2000, 1500.0, seed=1)
    calls = []
    a = lloyd.lloyd_relax(sites, 1500.0, 12, progress=lambda d, t: calls.append((d, t)))
    b = lloyd.lloyd_relax(sites, 1500.0, 12)
    assert a.tobytes() == b.tobytes()
    assert calls == [(i, 12) for i in range(1, 13)]


@pytest.mark.parametrize("case", ["16 sites", "hugging the edges", "square grid", "four quarters"])
def test_degenerate_starts_relax_like_the_reference(case):
    size = 1.0
    rng = np.random.default_rng(3)
    if case == "16 sites":
        sites = sampling.sample_uniform(16, size, rng)
    elif case == "hugging the edges":
        # Half the sites within a millionth of the canvas of an edge, ten crowding a corner.
        sites = sampling.sample_uniform(300, size, rng)
        near = sites[:150]
        near[:50, 0] = 1e-6 * rng.random(50)
        near[50:100, 1] = size - 1e-6 * rng.random(50)
        near[100:110] = 1e-4 * (1 + rng.random((10, 2)))
        sites = sampling.keep_inside(sites, size)
    elif case == "square grid":
        # Every quad cocircular; a Lloyd fixed point.
        g = (np.arange(10) + 0.5) / 10
        sites = np.column_stack([np.repeat(g, 10), np.tile(g, 10)]) * size
    else:
        sites = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]) * size
    repaired, stats = lloyd.relax(sites, size, 10)
    reference, _ = lloyd.relax(sites, size, 10, reuse=False)
    assert np.isfinite(repaired).all()
    assert (repaired > 0).all() and (repaired < size).all()
    np.testing.assert_allclose(repaired, reference, rtol=0, atol=1e-6 * size)
    if case in ("square grid", "four quarters"):
        np.testing.assert_allclose(repaired, sites, rtol=0, atol=1e-6 * size)
        assert sum(stats["rebuilds"]) == 1, "ties never flip back and forth"


def test_repaired_step_stays_exact_where_the_reference_lets_a_cell_poke_out():
    # The reference accepts Voronoi corners up to 5 % of a spacing outside the canvas; here one
    # is 0.0016 out. The repaired mesh accepts a corner beyond an edge only on that edge.
    size = 1.0
    sites = sampling.sample_uniform(300, size, np.random.default_rng(0))
    _, _, centres = cells.triangulate_bounded(sites, size, exact=False)
    assert max(-centres.min(), centres.max() - size) > 1e-3
    _, exact = cells.cell_areas_and_centroids(sites, size)
    repaired = lloyd.lloyd_relax(sites, size, 1)
    reference = lloyd.lloyd_relax(sites, size, 1, reuse=False)
    np.testing.assert_allclose(repaired, exact, rtol=0, atol=1e-6 * size)
    assert np.abs(reference - exact).max() > 1e-5


# -- the final cells from the Lloyd stage's repaired triangulation --------------------------------------


def _hex_start(n: int, size: float, seed: int) -> np.ndarray:
    return sampling.sample_jittered_hex(n, size, np.random.default_rng(seed))


_TOPOLOGY_INTEGERS = ("polygon_offsets", "polygon_corners", "neighbor_offsets", "neighbor_cells", "edge_corners",
                      "edge_cells")


def _assert_same_cells(a, b, size):
    for name in _TOPOLOGY_INTEGERS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # The same corners and areas; only summation order can differ (cocircular ties split otherwise).
    np.testing.assert_allclose(a.corners, b.corners, rtol=0, atol=1e-12 * size)
    np.testing.assert_allclose(a.area, b.area, rtol=1e-10)


@pytest.mark.parametrize("n, size, seed", [(3000, 1500.0, 1), (20000, 1500.0, 5), (4000, 1.0, 2), (2500, 1e6, 3)])
def test_final_cells_from_the_repaired_triangulation_are_the_fresh_ones(n, size, seed):
    sites = _hex_start(n, size, seed)
    relaxed, _, mesh = lloyd._relax(sites, size, 2)
    ours = mesh.covering_triangulation(relaxed)
    assert ours is not None, "from jittered hexagonal sites the repaired triangulation serves"
    points, simplices, centres, every = ours
    fresh_points, _ = cells.covering_points(relaxed, size)
    assert points.tobytes() == fresh_points.tobytes(), "the heightmap reuses it: the very covering points"
    fresh = cells.build_topology(relaxed, size)
    repaired = cells.build_topology(relaxed, size, (points, simplices, centres, every))
    _assert_same_cells(repaired, fresh, size)
    # The same Delaunay triangles as Qhull's among the sites; across the border the cocircular
    # quads of a site, a neighbour and their mirror images may be split either way.
    as_set = lambda tris: set(map(tuple, np.sort(tris[(tris < n).all(axis=1)], axis=1).tolist()))  # noqa: E731
    qhull = Delaunay(fresh_points, qhull_options=cells.QHULL_OPTIONS).simplices
    assert as_set(every) == as_set(qhull)


def test_the_heightmap_on_the_repaired_triangulation_is_the_one_on_a_fresh_delaunay():
    from exporters import ExportOptions
    from exporters.heightmap import heightmap_metres, heightmap_points

    island = islandkit.generate(islandkit.IslandConfig().with_preset("large").replace(cells=3000, seed=4))
    topo = island.cells
    points = heightmap_points(island, ExportOptions())[0]
    assert topo.triangulation_points is not None and np.array_equal(topo.triangulation_points, points)
    grid = heightmap_metres(island, 129, ExportOptions())
    # The same island without the triangulation: the heightmap triangulates the points with Qhull.
    kept = ("sites", "area", "corners", "polygon_offsets", "polygon_corners", "neighbor_offsets", "neighbor_cells",
            "edge_corners", "edge_cells")
    bare = islandkit.Island(island.config, cells.CellTopology(**{f: getattr(topo, f) for f in kept}),
                            island.cell_data, island.corner_data, island.edge_data, island.products)
    fresh = heightmap_metres(bare, 129, ExportOptions())
    assert not np.isnan(grid).any()
    np.testing.assert_allclose(grid, fresh, rtol=0, atol=1e-9)


def test_the_cell_stage_uses_the_lloyd_triangulation_and_the_island_does_not_keep_it(monkeypatch):
    used = []
    original = lloyd.FlipMesh.covering_triangulation

    def spy(self, sites):
        result = original(self, sites)
        used.append(result is not None)
        return result

    monkeypatch.setattr(lloyd.FlipMesh, "covering_triangulation", spy)
    island = islandkit.generate(islandkit.IslandConfig().with_preset("large").replace(cells=4000, seed=2))
    assert used == [True]
    assert "_triangulation" not in island.products and not any(k.startswith("_") for k in island.products)
    fresh = cells.build_topology(island.sites, island.canvas_size)
    _assert_same_cells(island.cells, fresh, island.canvas_size)


def test_corners_are_numbered_by_the_rings_whatever_order_the_triangles_come_in():
    size = 1500.0
    sites = lloyd.lloyd_relax(_start("uniform", 2000, size, seed=8), size, 5)
    points, simplices, centres, every = cells._triangulate_covering(sites, size)
    rng = np.random.default_rng(0)
    order = rng.permutation(len(simplices))
    rolled = np.roll(simplices[order], 1, axis=1)  # same triangles, other first vertex, same winding
    a = cells.build_topology(sites, size, (points, simplices, centres, every))
    b = cells.build_topology(sites, size, (points, rolled, cells.circumcentres(points, rolled), every))
    _assert_same_cells(a, b, size)
    # First appearance along the rings: ring by ring, corner ids only ever grow by one.
    seen = np.maximum.accumulate(a.polygon_corners)
    assert (np.diff(np.concatenate([[-1], seen])) <= 1).all()


def test_the_repaired_triangulation_is_refused_where_it_cannot_vouch_for_the_cells():
    size = 1500.0
    # From uniform sites the first steps rebuild; the last mesh lacks images the covering band
    # of the final sites needs (or not): either way the cells equal the fresh ones.
    sites = _start("uniform", 2000, size, seed=7)
    relaxed, _, mesh = lloyd._relax(sites, size, 50)
    got = mesh.covering_triangulation(relaxed)
    fresh = cells.build_topology(relaxed, size)
    if got is not None:
        _assert_same_cells(cells.build_topology(relaxed, size, got), fresh, size)
    # Sites moved far: triangles invert, and the mesh says so rather than flipping garbage.
    sites = _hex_start(3000, size, 1)
    relaxed, _, mesh = lloyd._relax(sites, size, 1)
    pushed = relaxed.copy()
    pushed[1500] += 3.0 * size / np.sqrt(len(sites))
    assert mesh.covering_triangulation(pushed) is None
    assert lloyd._relax(sites, size, 0)[2] is None, "no steps, no triangulation"


def test_meets_square_tells_triangles_that_reach_into_the_square_from_those_beside_it():
    def meets(*corners):
        pts = np.array(corners, dtype=float)
        tri = np.array([[0, 1, 2]])
        if lloyd.orientation(pts[:, 0], pts[:, 1], tri)[0] < 0:
            tri = tri[:, [0, 2, 1]]
        return bool(lloyd._meets_square(pts, tri, 1.0)[0])

    assert not meets((-2, -2), (-1, -2), (-2, -1)), "bounding boxes apart"
    # Bounding boxes overlap the square; the long edge (x + y = -0.5) keeps the corner (0, 0) outside.
    assert not meets((-1, 0.5), (0.5, -1), (-1, -1))
    assert meets((-1, 1.5), (1.5, -1), (-1, -1)), "this long edge (x + y = 0.5) cuts the corner off"
    assert meets((-1, 0), (0, 0), (-1, -1)), "touching the corner counts"
    assert meets((0.2, 0.2), (0.4, 0.2), (0.2, 0.4)), "inside"
    assert meets((-5, -5), (5, -5), (0, 5)), "around the square"
