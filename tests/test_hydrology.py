"""Specification of islandkit.hydrology: MST filling equals the heapq Priority-Flood, and the drainage invariants."""
from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay

import islandkit
from islandkit import hydrology as hy
from islandkit.flow.fill import _to_key
from islandkit.config import ConfigError

#: The seed report's pipeline, whose stages these tests measure (the default island is the uplift terrain).
REFERENCE = islandkit.IslandConfig().with_preset("reference")


def seed_hydrology(**settings) -> "hy.HydrologyConfig":
    """The reference preset's hydrology settings (rivers and lakes counted in cells) with ``settings`` changed."""
    return dataclasses.replace(REFERENCE.hydrology, **settings)


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- inputs ----------------------------------------------------------------------------------------


def random_graph(seed: int, n: int, sea_fraction: float, levels: int):
    """Random points with Delaunay adjacency; elevations quantised to ``levels`` steps (0 = continuous)
    so flats and ties occur; the convex hull is the "canvas border"."""
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2)) * 100.0
    tri = Delaunay(pts)
    indptr, indices = tri.vertex_neighbor_vertices
    src = np.repeat(np.arange(n), np.diff(indptr))
    order = np.lexsort((indices, src))
    nbr = indices[order].astype(np.int64)
    off = indptr.astype(np.int64)
    z = rng.random(n)
    if levels:
        z = np.round(z * levels) / levels
    land = rng.random(n) >= sea_fraction
    border = np.zeros(n, dtype=bool)
    border[tri.convex_hull.ravel()] = True
    return dict(sites=pts, area=rng.random(n) + 0.5, is_land=land, elevation=z,
                is_freshwater=rng.random(n) < 0.1, neighbor_offsets=off, neighbor_cells=nbr, is_border=border)


@functools.lru_cache(maxsize=None)
def island(seed: int, cells: int = 800):
    return islandkit.generate(REFERENCE, seed=seed, cells=cells, lloyd=5)


def island_inputs(seed: int, cells: int = 800, noise: float = 0.0, noise_seed: int = 0):
    """A real island's arrays; ``noise`` perturbs land elevation (kept > 0) to create depressions."""
    isl = island(seed, cells)
    z = np.array(isl.elevation)
    if noise:
        rng = np.random.default_rng(noise_seed)
        z = np.where(isl.is_land, np.maximum(z + rng.normal(0.0, noise, z.size), 1e-3), z)
    return dict(sites=isl.sites, area=isl.area, is_land=isl.is_land, elevation=z, is_freshwater=isl.is_freshwater,
                neighbor_offsets=isl.neighbor_offsets, neighbor_cells=isl.neighbor_cells,
                is_border=hy.border_cells(isl.sites.shape[0], isl.edge_cells))


def fill_args(inp):
    return (inp["elevation"], inp["is_land"], inp["is_border"], inp["neighbor_offsets"], inp["neighbor_cells"])


def run(inp, config=None, **kw):
    return hy.drain(inp["sites"], inp["area"], inp["is_land"], inp["elevation"], inp["is_freshwater"],
                    inp["neighbor_offsets"], inp["neighbor_cells"], inp["is_border"], config, **kw)


# -- the invariants, checked on every drainage -----------------------------------------------------


def check_drainage(d: hy.Drainage, inp, config: hy.HydrologyConfig) -> None:
    z, land, border = inp["elevation"], inp["is_land"], inp["is_border"]
    off, nbr = inp["neighbor_offsets"], inp["neighbor_cells"]
    n = z.size
    src = np.repeat(np.arange(n), np.diff(off))
    down = d.downslope

    # Filled levels: exact oracle, and the epsilon variant is at or above them by a few ulps at most.
    assert np.array_equal(d.filled, hy.priority_flood_reference(*fill_args(inp)))
    assert np.all(d.filled_eps >= d.filled)
    assert np.all(_to_key(d.filled_eps) - _to_key(d.filled) <= n + 1)
    assert np.array_equal(d.filled[~land], z[~land]) and np.array_equal(d.filled_eps[~land], z[~land])

    # Downslope: sea cells -1; a land cell drains to a neighbour, strictly down on filled_eps.
    assert np.all(down[~land] == -1)
    has = down >= 0
    is_nbr = np.zeros(n, dtype=bool)
    is_nbr[src[nbr == down[src]]] = True
    assert np.all(is_nbr[has])
    assert np.all(d.filled_eps[down[has]] < d.filled_eps[has])
    # Only border land cells with no strictly lower neighbour drain off the map.
    off_map = land & ~has
    assert np.all(border[off_map])
    lower_nbr = np.zeros(n, dtype=bool)
    lower_nbr[src[d.filled_eps[nbr] < d.filled_eps[src]]] = True
    assert not np.any(lower_nbr[off_map])
    # Following downslope ends at a sea cell or a border outlet in fewer than n steps.
    cur = np.flatnonzero(land)
    for _ in range(n):
        nxt = down[cur]
        if np.all(nxt < 0):
            break
        cur = np.where(nxt >= 0, nxt, cur)
    assert np.all(down[cur] < 0)
    term = cur
    assert np.all(~land[term] | border[term])

    # Watersheds partition the land by outlet; flow is conserved per watershed and in total.
    assert np.all(d.watershed[~land] == -1)
    assert np.array_equal(d.outlets, np.unique(term))
    assert np.array_equal(d.outlets[d.watershed[land]], term)
    assert np.all(d.inflow[~land] == 0) and np.all(d.inflow[land] > 0)
    per_shed = np.bincount(d.watershed[land], weights=d.inflow[land], minlength=d.outlets.size)
    np.testing.assert_allclose(d.flow[d.outlets], per_shed, rtol=1e-9)
    assert d.flow[d.outlets].sum() == pytest.approx(d.total_input, rel=1e-9)
    assert d.total_input == pytest.approx(d.inflow[land].sum(), rel=1e-12)
    # Flow at a cell is its inflow plus everything draining into it.
    into = np.bincount(down[has], weights=d.flow[has], minlength=n)
    np.testing.assert_allclose(d.flow, d.inflow + into, rtol=1e-9)

    # Lakes: connected, flat at their level, flooded, big enough; small depressions are no lake.
    flooded = land & (d.filled > z)
    assert np.all(flooded[d.lake >= 0])
    assert len(d.lakes) == (d.lake.max() + 1 if d.lake.size else 0)
    for lk in d.lakes:
        cells = lk.cells
        assert np.array_equal(np.flatnonzero(d.lake == lk.id), cells)
        assert cells.size >= config.min_lake_cells
        assert np.all(d.filled[cells] == lk.level) and np.all(z[cells] < lk.level)
        inside = np.zeros(n, dtype=bool)
        inside[cells] = True
        e = inside[src] & inside[nbr]
        k, _ = connected_components(csr_matrix((np.ones(e.sum()), (src[e], nbr[e])), shape=(n, n)), directed=False)
        assert k - (n - cells.size) == 1
        # The outlet is outside the lake, next to it, at most at the surface; it drains to an outlet.
        assert not inside[lk.outlet]
        assert np.any(inside[nbr[off[lk.outlet]:off[lk.outlet + 1]]])
        assert d.filled[lk.outlet] <= lk.level
        assert not land[lk.outlet] or d.watershed[lk.outlet] >= 0
        assert d.filled_eps[lk.outlet] < d.filled_eps[cells].min()
    # Every flooded component of min_lake_cells or more is a lake.
    e = flooded[src] & flooded[nbr]
    _, lab = connected_components(csr_matrix((np.ones(e.sum()), (src[e], nbr[e])), shape=(n, n)), directed=False)
    sizes = np.bincount(lab[flooded], minlength=n)
    assert np.array_equal(d.lake[flooded] >= 0, sizes[lab[flooded]] >= config.min_lake_cells)

    # Rivers: the threshold, widths growing downstream, Strahler orders.
    expect = land & (d.lake < 0) & (d.flow >= config.river_threshold * d.total_input)
    assert np.array_equal(d.river, expect)
    assert np.all(d.river_width[~d.river] == 0) and np.all(d.river_width[d.river] > 0)
    assert np.all((d.strahler >= 1) == d.river)
    rr = np.flatnonzero(d.river & has)
    rr = rr[d.river[down[rr]]]
    assert np.all(d.river_width[down[rr]] >= d.river_width[rr])
    assert np.all(d.strahler[down[rr]] >= d.strahler[rr])
    # Each river cell belongs to exactly one polyline (a tributary's confluence cell is its main stem's).
    own = np.concatenate([r.cells[:-1] if r.joins >= 0 else r.cells for r in d.rivers] or [np.zeros(0, np.int64)])
    assert np.array_equal(np.sort(own), np.flatnonzero(d.river))
    for r in d.rivers:
        c = r.cells
        assert np.all(down[c[:-1]] == c[1:])
        assert np.all(np.diff(r.flow) >= 0) and np.all(np.diff(r.width) >= 0)
        assert r.points.shape == (c.size, 2) and r.flow.shape == r.width.shape == (c.size,)
        assert r.length == pytest.approx(np.hypot(*np.diff(r.points, axis=0).T).sum())
        assert r.mouth in ("sea", "lake")
        if r.joins >= 0:
            main = d.rivers[r.joins]
            pos = np.flatnonzero(main.cells == c[-1])
            assert pos.size == 1
            np.testing.assert_array_equal(r.points[-1], main.points[pos[0]])
            assert r.mouth == main.mouth
        else:
            last = down[c[-1]]
            if r.mouth == "lake":
                assert last >= 0 and d.lake[last] >= 0
            else:
                assert last < 0 or not land[last]
            assert r.mouth_cell == last
    # Strahler orders equal a plain per-cell reference over the network (rivers and lake cells
    # above the threshold, so orders carry through lakes); at confluences the main stem carries
    # at least as much water as any tributary.
    assert np.array_equal(d.strahler, strahler_reference(d, land, config))
    for r in d.rivers:
        if r.joins >= 0:
            main = d.rivers[r.joins]
            pos = int(np.flatnonzero(main.cells == r.cells[-1])[0])
            if pos > 0:
                assert main.flow[pos - 1] >= r.flow[-2]
    # Following joins always ends at a main stem.
    for r in d.rivers:
        seen = 0
        while r.joins >= 0:
            r = d.rivers[r.joins]
            seen += 1
            assert seen <= len(d.rivers)

    # Carving only lowers river cells, and never takes land to sea level.
    assert np.array_equal(d.carved[~d.river], z[~d.river])
    assert np.all(d.carved[d.river] <= z[d.river])
    assert np.all(d.carved[land & (z > 0)] > 0)

    # Results are read-only.
    for f in ("filled", "downslope", "flow", "watershed", "lake", "river", "river_width", "strahler"):
        assert not getattr(d, f).flags.writeable


def strahler_reference(d: hy.Drainage, land, config) -> np.ndarray:
    """Strahler order by the textbook rule, one cell at a time from the highest cell down."""
    network = land & (d.flow >= config.river_threshold * d.total_input)
    children: dict[int, list[int]] = {}
    for c in np.flatnonzero(network):
        if d.downslope[c] >= 0 and network[d.downslope[c]]:
            children.setdefault(int(d.downslope[c]), []).append(int(c))
    order = np.zeros(land.size, dtype=np.int64)
    for c in sorted(np.flatnonzero(network).tolist(), key=lambda c: -d.filled_eps[c]):
        kids = [order[k] for k in children.get(c, [])]
        top = max(kids, default=0)
        order[c] = 1 if not kids else (top + 1 if kids.count(top) >= 2 else top)
    return np.where(d.river, order, 0)


# -- filling: MST == heapq oracle ------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 300), sea=st.floats(0.0, 0.9), levels=st.sampled_from([0, 2, 5, 20]))
def test_mst_fill_equals_priority_flood_on_random_graphs(seed, n, sea, levels):
    inp = random_graph(seed, n, sea, levels)
    filled, filled_eps = hy.fill_depressions(*fill_args(inp))
    ref = hy.priority_flood_reference(*fill_args(inp))
    assert np.array_equal(filled, ref)
    assert np.all(filled_eps >= filled)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_mst_fill_equals_priority_flood_on_real_islands(seed, noise):
    inp = island_inputs(seed, 800 if seed % 2 else 2000, noise=noise, noise_seed=seed)
    filled, _ = hy.fill_depressions(*fill_args(inp))
    assert np.array_equal(filled, hy.priority_flood_reference(*fill_args(inp)))
    if noise:
        assert np.any(filled > inp["elevation"])  # the noise made depressions to fill


def test_epsilon_gives_strict_descent_in_flats():
    inp = island_inputs(5)
    z = np.where(inp["is_land"], 0.5, -0.5)
    _, fe = hy.fill_depressions(z, inp["is_land"], inp["is_border"], inp["neighbor_offsets"], inp["neighbor_cells"])
    land = inp["is_land"]
    src = np.repeat(np.arange(z.size), np.diff(inp["neighbor_offsets"]))
    lower = np.zeros(z.size, dtype=bool)
    lower[src[fe[inp["neighbor_cells"]] < fe[src]]] = True
    assert np.all(lower[land & ~inp["is_border"]])
    assert np.all(fe[land] >= 0.5) and np.all(fe[land] < 0.5 + 1e-12)
    assert np.unique(fe[land]).size > 1


def test_unreachable_land_is_an_error():
    inp = random_graph(0, 20, 0.0, 0)
    with pytest.raises(ValueError, match="neither the sea nor the canvas border"):
        hy.fill_depressions(inp["elevation"], inp["is_land"], np.zeros(20, bool), inp["neighbor_offsets"], inp["neighbor_cells"])


# -- drainage invariants ---------------------------------------------------------------------------

configs = st.builds(
    seed_hydrology,
    river_threshold=st.sampled_from([0.002, 0.01, 0.05, 1.0]),
    min_lake_cells=st.integers(1, 6),
    spring_flow=st.sampled_from([0.0, 1.0, 5.0]),
    meander_smoothing=st.floats(0.0, 1.0),
    carve_depth=st.sampled_from([0.0, 0.05, 0.5]),
)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 250), sea=st.floats(0.0, 0.8),
       levels=st.sampled_from([0, 3, 10]), config=configs)
def test_drainage_invariants_on_random_graphs(seed, n, sea, levels, config):
    inp = random_graph(seed, n, sea, levels)
    d = run(inp, config)
    if inp["is_land"].any():
        check_drainage(d, inp, config)


@SETTINGS
@given(seed=st.sampled_from([1, 2, 3]), noise=st.sampled_from([0.0, 0.03, 0.1]), noise_seed=st.integers(0, 10**6), config=configs)
def test_drainage_invariants_on_real_islands(seed, noise, noise_seed, config):
    inp = island_inputs(seed, noise=noise, noise_seed=noise_seed)
    check_drainage(run(inp, config), inp, config)


def test_real_island_has_rivers_lakes_and_confluences():
    inp = island_inputs(2, 2000, noise=0.05, noise_seed=1)
    isl = island(2, 2000)
    config = seed_hydrology(river_threshold=0.005, min_lake_cells=2)
    d = run(inp, config, edge_cells=isl.edge_cells, edge_corners=isl.edge_corners, corners=isl.corners)
    check_drainage(d, inp, config)
    assert len(d.rivers) > 3 and len(d.lakes) > 0
    assert any(r.joins >= 0 for r in d.rivers) and d.strahler.max() >= 2
    assert {"sea"} <= {r.mouth for r in d.rivers}


def test_smoothing_moves_inner_points_only():
    inp = island_inputs(3, 2000)
    straight = run(inp, seed_hydrology(meander_smoothing=0.0))
    smooth = run(inp, seed_hydrology(meander_smoothing=1.0))
    sites = inp["sites"]
    for r in straight.rivers:
        np.testing.assert_array_equal(r.points, sites[r.cells])
    moved = 0
    for r in smooth.rivers:
        np.testing.assert_array_equal(r.points[0], sites[r.cells[0]])  # sources stay on their site
        moved += int(np.any(r.points[1:] != sites[r.cells[1:]]))
    assert moved > 0
    # Smoothing shortens the zig-zag polylines.
    assert sum(r.length for r in smooth.rivers) < sum(r.length for r in straight.rivers)


def test_rainfall_and_springs_feed_flow():
    inp = island_inputs(1)
    land = inp["is_land"]
    base = run(inp, seed_hydrology(spring_flow=0.0))
    wet = run(inp, seed_hydrology(spring_flow=0.0), rainfall=np.full(land.size, 3.0))
    np.testing.assert_allclose(wet.flow, 3.0 * base.flow, rtol=1e-12)
    springs = run(inp, seed_hydrology(spring_flow=2.0))
    mean_cell = inp["area"][land].mean()
    extra = springs.inflow - base.inflow
    np.testing.assert_allclose(extra[land & inp["is_freshwater"]], 2.0 * mean_cell)
    assert np.all(extra[~(land & inp["is_freshwater"])] == 0)
    assert (land & inp["is_freshwater"]).any()


def test_route_gives_the_first_steps_of_drain():
    # What erosion calls once per pass: the same filling, directions and flow as drain, and a
    # depth by which every cell's downslope neighbour is one step nearer its outlet.
    inp = island_inputs(2, noise=0.05)
    rain = np.linspace(0.5, 2.0, inp["is_land"].size)
    full = run(inp, seed_hydrology(spring_flow=1.5), rainfall=rain)
    r = hy.route(inp["sites"], inp["area"], inp["is_land"], inp["elevation"], inp["is_freshwater"],
                 inp["neighbor_offsets"], inp["neighbor_cells"], inp["is_border"], 1.5, rain)
    for name in ("filled", "filled_eps", "downslope", "inflow", "flow"):
        np.testing.assert_array_equal(getattr(r, name), getattr(full, name), err_msg=name)
    assert r.total_input == full.total_input
    step = inp["is_land"] & (r.downslope >= 0) & inp["is_land"][np.maximum(r.downslope, 0)]
    assert np.all(r.depth[r.downslope[step]] == r.depth[step] - 1)
    assert np.array_equal(full.outlets, np.unique(r.terminal[inp["is_land"]]))


def test_inputs_are_not_modified():
    inp = island_inputs(1, noise=0.05)
    before = {k: np.array(v, copy=True) for k, v in inp.items()}
    run(inp)
    for k, v in inp.items():
        np.testing.assert_array_equal(v, before[k])


def test_deterministic():
    inp = island_inputs(4, 2000, noise=0.05, noise_seed=3)
    a, b = run(inp), run(inp)
    for f in ("filled_eps", "downslope", "flow", "watershed", "lake", "strahler"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert [r.cells.tolist() for r in a.rivers] == [r.cells.tolist() for r in b.rivers]


# -- degenerate cases ------------------------------------------------------------------------------


def test_no_land():
    inp = island_inputs(1)
    inp["is_land"] = np.zeros_like(inp["is_land"])
    inp["elevation"] = -np.abs(inp["elevation"]) - 0.1
    d = run(inp)
    assert np.all(d.downslope == -1) and np.all(d.watershed == -1) and np.all(d.flow == 0)
    assert d.rivers == () and d.lakes == () and d.outlets.size == 0
    np.testing.assert_array_equal(d.filled, inp["elevation"])


@pytest.mark.parametrize("flat", [False, True])
def test_all_land_drains_off_the_border(flat):
    isl = islandkit.generate(REFERENCE, seed=3, cells=300, lloyd=5, threshold=-5.0)
    inp = island_inputs(1)
    inp.update(sites=isl.sites, area=isl.area, is_land=np.array(isl.is_land), elevation=np.array(isl.elevation),
               is_freshwater=isl.is_freshwater, neighbor_offsets=isl.neighbor_offsets,
               neighbor_cells=isl.neighbor_cells, is_border=hy.border_cells(isl.sites.shape[0], isl.edge_cells))
    assert inp["is_land"].all()
    if flat:
        inp["elevation"] = np.full(inp["elevation"].size, 0.25)
    config = seed_hydrology()
    d = run(inp, config)
    check_drainage(d, inp, config)
    assert np.all(inp["is_border"][d.outlets])
    assert d.flow[d.outlets].sum() == pytest.approx(inp["area"].sum() * (1 + config.spring_flow * inp["is_freshwater"].mean()))


def test_one_land_cell():
    inp = island_inputs(1)
    interior = np.flatnonzero(inp["is_land"] & ~inp["is_border"])[0]
    land = np.zeros_like(inp["is_land"])
    land[interior] = True
    inp["is_land"] = land
    inp["elevation"] = np.where(land, 0.3, -0.3)
    config = seed_hydrology()
    d = run(inp, config)
    check_drainage(d, inp, config)
    assert d.downslope[interior] >= 0 and not land[d.downslope[interior]]
    assert d.flow[d.downslope[interior]] == pytest.approx(d.total_input)
    assert d.river[interior] and len(d.rivers) == 1 and d.rivers[0].mouth == "sea"
    # All the water passes the one cell, so it is a river even at threshold 1 (flow >= threshold).
    assert run(inp, seed_hydrology(river_threshold=1.0)).river[interior]


def test_flat_island():
    inp = island_inputs(2)
    inp["elevation"] = np.where(inp["is_land"], 0.5, -0.5)
    config = seed_hydrology()
    d = run(inp, config)
    check_drainage(d, inp, config)
    assert np.all(d.lake == -1)  # a flat is not a depression


def test_no_river_above_threshold():
    inp = island_inputs(1)
    config = seed_hydrology(river_threshold=1.0)
    d = run(inp, config)
    assert d.outlets.size > 1  # so no single cell can carry all the water
    check_drainage(d, inp, config)
    assert not d.river.any() and d.rivers == () and np.all(d.strahler == 0)


def test_disabled():
    inp = island_inputs(1)
    d = run(inp, seed_hydrology(enabled=False))
    assert not d.river.any() and np.all(d.downslope == -1) and d.rivers == ()


# -- configuration ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, message", [
    ({"river_threshold": -1}, "hydrology.river_threshold = -1: must be a finite number in (0, 1]"),
    ({"river_threshold": 0}, "hydrology.river_threshold = 0: must be a finite number in (0, 1]"),
    ({"river_threshold": float("nan")}, "hydrology.river_threshold = nan: must be a finite number in (0, 1]"),
    ({"min_lake_cells": 0}, "hydrology.min_lake_cells = 0: must be an integer from 1 to 1000000000"),
    ({"min_lake_cells": 2.5}, "hydrology.min_lake_cells = 2.5: must be an integer from 1 to 1000000000"),
    ({"spring_flow": -0.5}, "hydrology.spring_flow = -0.5: must be a finite number in [0, 1e+06]"),
    ({"meander_smoothing": 1.5}, "hydrology.meander_smoothing = 1.5: must be a finite number in [0, 1]"),
    ({"carve_depth": "deep"}, "hydrology.carve_depth = 'deep': must be a finite number in [0, 1]"),
    ({"width_scale": 0}, "hydrology.width_scale = 0: must be a finite number in (0, 1e+06]"),
    ({"enabled": 1}, "hydrology.enabled = 1: must be true or false"),
])
def test_config_errors(kwargs, message):
    with pytest.raises(ConfigError) as info:
        seed_hydrology(**kwargs)
    assert str(info.value) == message
    assert "\n" not in str(info.value)


def test_config_defaults():
    c = seed_hydrology()
    assert (c.enabled, c.river_threshold, c.min_lake_cells, c.spring_flow, c.meander_smoothing, c.carve_depth) == (
        True, 0.01, 3, 1.0, 0.5, 0.05)
    with pytest.raises(Exception):
        c.river_threshold = 0.5


def test_bad_rainfall_is_rejected():
    inp = island_inputs(1)
    with pytest.raises(ValueError, match="rainfall"):
        run(inp, rainfall=np.full(inp["is_land"].size, -1.0))
    with pytest.raises(ValueError, match="rainfall"):
        run(inp, rainfall=np.ones(3))


def test_carving_lowers_the_widest_river_most():
    inp = island_inputs(2, 2000)
    d = run(inp, seed_hydrology(carve_depth=0.05))
    z = inp["elevation"]
    cut = z - d.carved
    widest = np.argmax(d.river_width)
    assert cut[widest] == pytest.approx(min(0.05, 0.5 * z[widest]))
    assert np.all(cut[~d.river] == 0) and np.all(cut[d.river] > 0)
