"""exporters.trigrid: grid sampling of a piecewise-linear surface, checked against LinearNDInterpolator."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay
from threadpoolctl import threadpool_limits

import islandkit
from exporters import ExportOptions, heightmap, trigrid
from exporters.trigrid import linear_on_delaunay, linear_on_triangles


def _reference(tri: Delaunay, values: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """LinearNDInterpolator on the grid, with one BLAS thread (so it stays fast on a busy machine)."""
    gx, gy = np.meshgrid(xs, ys)
    with threadpool_limits(limits=1):
        return LinearNDInterpolator(tri, values)(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)


def _assert_agrees(grid: np.ndarray, ref: np.ndarray, rtol: float = 1e-9) -> float:
    assert grid.shape == ref.shape and grid.dtype == np.float64
    np.testing.assert_array_equal(np.isnan(grid), np.isnan(ref))
    inside = ~np.isnan(ref)
    diff = float(np.abs(grid[inside] - ref[inside]).max(initial=0.0))
    scale = float(np.abs(ref[inside]).max(initial=0.0))
    assert diff <= rtol * max(scale, 1.0), (diff, scale)
    return diff


# -- random point sets ------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [3, 4, 30, 500, 5000])
@pytest.mark.parametrize("shape", [(33, 33), (129, 65), (50, 301)])
def test_agrees_with_linear_nd_interpolator_on_random_points(n, shape):
    rng = np.random.default_rng(n * 1000 + shape[0])
    points = rng.uniform(-3.0, 7.0, size=(n, 2)) * [1.0, 0.5]
    values = rng.normal(scale=100.0, size=n)
    tri = Delaunay(points)
    # A grid reaching beyond the hull on every side, with different x and y spacings.
    xs = np.linspace(-4.0, 8.0, shape[1])
    ys = np.linspace(-2.0, 4.0, shape[0])
    grid = linear_on_delaunay(tri, values, xs, ys)
    _assert_agrees(grid, _reference(tri, values, xs, ys))
    assert np.isnan(grid).any() and not np.isnan(grid).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_points_exactly_on_vertices_and_edges(seed):
    # Integer sites and a half-integer grid: every site is a grid point, and the grid points on
    # axis-parallel and diagonal edges lie exactly on them.
    rng = np.random.default_rng(seed)
    points = np.unique(rng.integers(0, 21, size=(80, 2)), axis=0).astype(np.float64)
    values = rng.normal(size=len(points))
    tri = Delaunay(points)
    xs = np.arange(-1.0, 22.0, 0.5)
    ys = np.arange(-1.0, 22.0, 0.25)
    grid = linear_on_delaunay(tri, values, xs, ys)
    _assert_agrees(grid, _reference(tri, values, xs, ys))
    # Every vertex takes its own value exactly.
    used = np.unique(tri.simplices)
    cols = np.searchsorted(xs, points[used, 0])
    rows = np.searchsorted(ys, points[used, 1])
    np.testing.assert_allclose(grid[rows, cols], values[used], rtol=0, atol=1e-12)


def test_regular_lattice_with_every_grid_point_on_an_edge_or_vertex():
    gx, gy = np.meshgrid(np.arange(11.0), np.arange(7.0))
    points = np.column_stack([gx.ravel(), gy.ravel()])
    values = np.sin(points[:, 0]) + np.cos(2.0 * points[:, 1])
    tri = Delaunay(points)
    xs, ys = np.arange(0.0, 10.01, 0.5), np.arange(0.0, 6.01, 1.0)
    grid = linear_on_delaunay(tri, values, xs, ys)
    assert not np.isnan(grid).any()  # the hull is the lattice's rectangle, grid on its border included
    _assert_agrees(grid, _reference(tri, values, xs, ys))


def test_nan_exactly_outside_the_hull():
    rng = np.random.default_rng(5)
    points = rng.normal(size=(300, 2))
    tri = Delaunay(points)
    xs = np.linspace(-4.0, 4.0, 201)
    ys = np.linspace(-3.0, 3.0, 151)
    grid = linear_on_delaunay(tri, rng.normal(size=300), xs, ys)
    gx, gy = np.meshgrid(xs, ys)
    outside = tri.find_simplex(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape) < 0
    np.testing.assert_array_equal(np.isnan(grid), outside)
    assert outside.any() and not outside.all()


def test_reproduces_a_linear_function_exactly_everywhere_inside():
    rng = np.random.default_rng(11)
    points = rng.uniform(0.0, 1000.0, size=(2000, 2))
    a, b, c = 0.37, -1.25, 42.0
    values = a * points[:, 0] + b * points[:, 1] + c
    xs = np.linspace(0.0, 1000.0, 257)
    ys = np.linspace(0.0, 1000.0, 129)
    grid = linear_on_triangles(points, values, Delaunay(points).simplices, xs, ys)
    gx, gy = np.meshgrid(xs, ys)
    inside = ~np.isnan(grid)
    assert inside.mean() > 0.9
    np.testing.assert_allclose(grid[inside], (a * gx + b * gy + c)[inside], rtol=1e-12, atol=1e-9)


def test_inputs_are_never_modified():
    rng = np.random.default_rng(3)
    points = rng.random((100, 2))
    values = rng.random(100)
    tri = Delaunay(points).simplices.copy()
    xs, ys = np.linspace(0, 1, 40), np.linspace(0, 1, 30)
    copies = [arr.copy() for arr in (points, values, tri, xs, ys)]
    for arr in (points, values, tri, xs, ys):
        arr.flags.writeable = False  # any write raises
    linear_on_triangles(points, values, tri, xs, ys)
    for arr, copy in zip((points, values, tri, xs, ys), copies):
        np.testing.assert_array_equal(arr, copy)


def test_small_chunks_give_the_same_grid(monkeypatch):
    rng = np.random.default_rng(8)
    points = np.vstack([rng.random((400, 2)), [[-1, -1], [2, -1], [-1, 2], [2, 2]]])
    values = rng.normal(size=len(points))
    tri = Delaunay(points)
    xs, ys = np.linspace(-1, 2, 97), np.linspace(-1, 2, 113)
    whole = linear_on_delaunay(tri, values, xs, ys)
    monkeypatch.setattr(trigrid, "_PIXEL_CHUNK", 37)
    monkeypatch.setattr(trigrid, "_PAIR_CHUNK", 5)
    monkeypatch.setattr(trigrid, "_TRIANGLE_CHUNK", 17)
    chunked = linear_on_delaunay(tri, values, xs, ys)
    np.testing.assert_array_equal(chunked, whole)
    _assert_agrees(whole, _reference(tri, values, xs, ys))


def test_one_triangle_larger_than_a_chunk(monkeypatch):
    monkeypatch.setattr(trigrid, "_PIXEL_CHUNK", 1000)
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    values = np.array([1.0, 2.0, 3.0])
    xs = ys = np.linspace(0.0, 1.0, 301)
    grid = linear_on_triangles(points, values, np.array([[0, 1, 2]]), xs, ys)
    gx, gy = np.meshgrid(xs, ys)
    expected = np.where(gx + gy <= 1.0 + 1e-12, 1.0 + gx + 2.0 * gy, np.nan)
    np.testing.assert_allclose(grid, expected, rtol=0, atol=1e-12)


def test_degenerate_and_empty_inputs():
    points = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 1.0]])
    values = np.arange(4.0)
    xs = ys = np.linspace(0, 2, 9)
    flat = linear_on_triangles(points, values, np.array([[0, 1, 2]]), xs, ys)  # zero area: ignored
    assert np.isnan(flat).all()
    empty = linear_on_triangles(points, values, np.zeros((0, 3), dtype=int), xs, ys)
    assert empty.shape == (9, 9) and np.isnan(empty).all()
    assert linear_on_triangles(points, values, np.array([[0, 1, 3]]), xs[:0], ys).shape == (9, 0)
    with pytest.raises(ValueError):
        linear_on_triangles(points, values, np.array([[0, 1, 2]]), xs[::-1], ys)
    with pytest.raises(ValueError):
        linear_on_triangles(points, values, np.array([[0, 1, 4]]), xs, ys)


# -- the real heightmap -----------------------------------------------------------------------------


@pytest.fixture(scope="module", params=[7, 21])
def island(request):
    return islandkit.generate(seed=request.param, cells=2000, lloyd=5)


@pytest.mark.parametrize("size", [33, 129, 513, 1025])
def test_agrees_with_linear_nd_interpolator_on_the_island_point_set(island, size):
    points, values, _, canvas = heightmap.heightmap_points(island, ExportOptions())
    tri = Delaunay(points)
    axis = heightmap.heightmap_axis(canvas, size)
    grid = linear_on_delaunay(tri, values, axis, axis)
    assert not np.isnan(grid).any()  # the mirrored sites' hull holds the whole canvas
    _assert_agrees(grid, _reference(tri, values, axis, axis))
    # Non-square spacing over the same surface, reaching past the hull.
    xs = np.linspace(-0.5 * canvas, 1.5 * canvas, size)
    ys = np.linspace(0.1 * canvas, 0.6 * canvas, max(size // 3, 2))
    _assert_agrees(linear_on_delaunay(tri, values, xs, ys), _reference(tri, values, xs, ys))


@pytest.mark.parametrize("size", [129, 1025, 4097])
def test_the_heightmap_is_the_one_linear_nd_interpolator_gives(island, size, monkeypatch, capsys):
    """The heightmap through trigrid equals the one scipy's LinearNDInterpolator gives over the same
    triangulation: metres to 1e-9, and every uint16 value (the scaling is heightmap's own)."""
    options = ExportOptions(heightmap_size=size)
    new_m = heightmap.heightmap_metres(island, size, options)
    new_values, new_mapping = heightmap.heightmap(island, options)

    def linear_nd(tri, values, xs, ys):
        return _reference(tri, values, xs, ys)

    monkeypatch.setattr(heightmap, "linear_on_delaunay", linear_nd)
    old_m = heightmap.heightmap_metres(island, size, options)
    old_values, old_mapping = heightmap.heightmap(island, options)
    diff = float(np.abs(new_m - old_m).max())
    assert diff <= 1e-9
    assert new_mapping == old_mapping
    assert new_values.dtype == old_values.dtype == np.uint16
    differing = int(np.count_nonzero(new_values != old_values))
    with capsys.disabled():
        print(f"\n  seed {island.seed} size {size}: max |new - old| = {diff:.3g} m, "
              f"{differing} of {new_values.size} uint16 pixels differ")
    assert differing == 0