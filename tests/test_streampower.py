"""The landscape kernels (islandkit.streampower) against fastscapelib and against the physics they solve.

On one island's sites (the Delaunay triangulation of its cell sites, which on land is the cells'
own adjacency) the receivers, drainage area and one implicit stream-power step equal
fastscapelib's ``SingleFlowRouter``, ``FlowGraph.accumulate`` and ``SPLEroder.erode``; the model
run to steady state obeys ``S = (U / K) A^-m``; the diffusion conserves volume when closed and
reaches the linear steady state between two fixed levels.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import Delaunay

import islandkit
from islandkit import streampower as sp
from islandkit.uplift import TerrainConfig, run

#: The seed report's pipeline, whose stages these tests measure (the default island is the uplift terrain).
REFERENCE = islandkit.IslandConfig().with_preset("reference")


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(REFERENCE, seed=3, cells=3000, lloyd=20)


@pytest.fixture(scope="module")
def mesh(island):
    """(sites, triangles, CSR offsets, CSR neighbours) of the Delaunay triangulation of the island's sites."""
    sites = np.array(island.sites)
    tri = Delaunay(sites).simplices
    n = len(sites)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    adj.sum_duplicates()
    adj.data[:] = 1.0
    return sites, tri, adj.indptr.astype(np.int64), adj.indices.astype(np.int64), adj


def pit_free(island, adj, seed=0):
    """Land heights with no pit: hops to the sea plus noise under half a hop (sea at 0)."""
    land = np.asarray(island.is_land)
    hops = dijkstra(adj, unweighted=True, indices=np.flatnonzero(~land), min_only=True)
    rng = np.random.default_rng(seed)
    return np.where(land, 10.0 * (hops + 0.45 * rng.random(land.size)), 0.0)


def test_delaunay_neighbours_are_the_cells_adjacency_on_land(island, mesh):
    _, _, off, nbr, _ = mesh
    io, inb = island.neighbor_offsets, island.neighbor_cells
    for i in np.flatnonzero(island.is_land):
        assert set(nbr[off[i]:off[i + 1]]) == set(inb[io[i]:io[i + 1]])


@pytest.fixture(scope="module")
def oracle(island, mesh):
    fs = pytest.importorskip("fastscapelib")
    sites, tri, off, nbr, adj = mesh
    land = np.asarray(island.is_land)
    grid = fs.TriMesh(sites, tri.astype(np.uint64), np.where(land, 0, 1).astype(np.uint8))
    graph = fs.FlowGraph(grid, [fs.SingleFlowRouter()])
    z = pit_free(island, adj)
    graph.update_routes(z)
    return fs, grid, graph, z


def test_receivers_equal_fastscapelib_single_flow_router(island, mesh, oracle):
    _, grid, graph, z = oracle
    sites, _, off, nbr, _ = mesh
    rec, dist = sp.receivers(z, sp.graph(sites, off, nbr), ~np.asarray(island.is_land))
    np.testing.assert_array_equal(rec, graph.impl().receivers[:, 0].astype(np.int64))
    np.testing.assert_allclose(dist, graph.impl().receivers_distance[:, 0], rtol=1e-12, atol=0)


def test_drainage_area_equals_fastscapelib_accumulate(island, mesh, oracle):
    _, grid, graph, z = oracle
    sites, _, off, nbr, _ = mesh
    land = np.asarray(island.is_land)
    rec, _ = sp.receivers(z, sp.graph(sites, off, nbr), ~land)
    area = sp.accumulate(np.asarray(island.area), rec, sp.stack(rec))
    # fastscapelib's node areas are the Voronoi cells' areas; on the hull (sea) they are not finite cells.
    expected = graph.accumulate(1.0)
    np.testing.assert_allclose(area[land], expected[land], rtol=1e-10)
    assert area[land].max() > 50 * np.asarray(island.area)[land].max()  # real rivers, not one cell each


@pytest.mark.parametrize("k, m, dt", [(2e-4, 0.45, 1e4), (1e-5, 0.6, 1e6), (3e-3, 0.3, 50.0)])
def test_one_implicit_step_equals_fastscapelib_spl_eroder(island, mesh, oracle, k, m, dt):
    fs, grid, graph, z = oracle
    sites, _, off, nbr, _ = mesh
    land = np.asarray(island.is_land)
    # Uneven uplift, under 4 m a step: the surface stays pit-free (hops are >= 5.5 m apart).
    rate = np.where(land, 4.0 / dt * np.random.default_rng(1).random(land.size), 0.0)
    uplifted = z + dt * rate  # fastscapelib's loop: uplift, route, accumulate, erode
    graph.update_routes(uplifted)
    area = graph.accumulate(1.0)
    expected = uplifted - fs.SPLEroder(graph, k, m, 1.0, 1e-5).erode(uplifted, area, dt)
    rec, dist = sp.receivers(uplifted, sp.graph(sites, off, nbr), ~land)
    st = sp.stack(rec)
    mine = sp.stream_power_step(z, rec, dist, sp.accumulate(np.asarray(island.area), rec, st), st, k, m, dt, rate)
    assert np.abs(mine - expected).max() <= 1e-10 * np.abs(expected).max()
    assert np.abs(expected - uplifted).max() > 1e-3 * np.abs(expected).max()  # it did erode


def test_stack_levels_put_every_receiver_one_level_shallower():
    rec = np.array([0, 0, 1, 1, 3, 5, 5])
    st = sp.stack(rec)
    np.testing.assert_array_equal(st.depth, [0, 1, 2, 2, 3, 0, 1])
    for k in range(1, st.levels):
        assert np.all(st.depth[rec[st.level(k)]] == k - 1)
    np.testing.assert_array_equal(sp.accumulate(np.ones(7), rec, st), [5, 4, 1, 2, 1, 2, 1])


def test_implicit_step_never_drops_below_the_receiver_at_any_time_step():
    rec = np.array([0, 0, 1, 2])
    z = np.array([0.0, 1.0, 2.0, 10.0])
    st = sp.stack(rec)
    out = sp.stream_power_step(z, rec, np.ones(4), np.array([4.0, 3.0, 2.0, 1.0]), st, 1.0, 0.5, 1e9)
    assert out[0] == 0.0 and np.all(np.diff(out) >= 0) and out[3] < 1e-6


def test_steady_state_slope_area_law_on_channels(island):
    """Without diffusion or a critical slope, steady state is K A^m S = U: theta = m / n within 0.05."""
    settings = TerrainConfig(landscape="uplift", diffusivity=0.0, critical_slope=90.0, max_steps=2000,
                             time_step=5e4, steady_tolerance=1e-6, area_exponent=0.45)
    land = np.asarray(island.is_land)
    u = np.where(land, 1.0, 0.0)
    z, report = run(island.sites, island.area, island.cells, land, u, settings)
    assert report["steady"], report
    g = sp.graph(island.sites, island.neighbor_offsets, island.neighbor_cells)
    base = ~land | np.asarray(island.cells.is_border)
    dr = sp.route(z, g, base, island.area, land, island.cells.is_border, island.neighbor_offsets, island.neighbor_cells)
    moving = np.flatnonzero(~base & (dr.receivers != np.arange(land.size)))
    slope = (z[moving] - z[dr.receivers[moving]]) / dr.distance[moving]
    channel = moving[dr.area[moving] >= 1e-3 * np.asarray(island.area)[land].sum()]
    keep = np.isin(moving, channel)
    fit = np.polyfit(np.log(dr.area[moving][keep]), np.log(slope[keep]), 1)
    assert abs(-fit[0] - 0.45) <= 0.05, fit
    # and the law itself: S = (U / K)^(1/n) A^(-m/n) on every channel cell
    expected = (settings.uplift_rate / settings.erodibility) * dr.area[moving][keep] ** -0.45
    np.testing.assert_allclose(slope[keep], expected, rtol=0.05)


def diffusion_case(island, fixed):
    pairs, length = sp.voronoi_edges(island.cells.edge_cells, island.cells.edge_corners, island.cells.corners)
    return pairs, length


def test_diffusion_conserves_volume_with_closed_boundaries(island):
    pairs, length = diffusion_case(island, None)
    area = np.asarray(island.area)
    z = np.random.default_rng(2).random(area.size) * 100.0
    d = sp.Diffusion(island.sites, area, pairs, length, np.zeros(area.size, bool), 1.0, 1e3)
    out = d.step(z)
    assert abs((area * out).sum() - (area * z).sum()) <= 1e-10 * (area * z).sum()
    assert out.std() < 0.5 * z.std()  # and it smooths


def test_diffusion_reaches_the_linear_steady_state_between_fixed_levels(island):
    """z = 0 left of x = 300 m, z = 100 right of x = 1200 m, closed top and bottom: the steady state
    is the straight ramp, which the Voronoi two-point flux reproduces exactly."""
    pairs, length = diffusion_case(island, None)
    x = np.asarray(island.sites)[:, 0]
    fixed = (x < 300) | (x > 1200)
    ramp = 100.0 * (x - 300) / 900.0
    z = np.where(fixed, ramp, 0.0)
    d = sp.Diffusion(island.sites, island.area, pairs, length, fixed, 10.0, 1e7)
    for _ in range(5):
        z = d.step(z)
    np.testing.assert_allclose(z[~fixed], ramp[~fixed], atol=1e-6)
    np.testing.assert_array_equal(z[fixed], ramp[fixed])
