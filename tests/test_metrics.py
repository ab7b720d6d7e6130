"""Geomorphic metrics: known answers on synthetic networks and surfaces, then real islands and the command."""
from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from islandkit import generate
from islandkit.attributes import Attribute, AttributeTable
from islandkit.cli import main
from islandkit.island import Island
from islandkit import metrics as m

NAMES = [row[0] for row in m.METRICS]


def grid(nx: int, ny: int, spacing: float = 1.0, diagonals: bool = False):
    """Sites (nx*ny, 2) of a square grid and its CSR adjacency (4- or 8-neighbour)."""
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    ix, iy = ix.ravel(), iy.ravel()
    sites = np.column_stack([ix, iy]).astype(float) * spacing
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if diagonals:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    src, dst = [], []
    for dx, dy in steps:
        jx, jy = ix + dx, iy + dy
        ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        src.append(np.flatnonzero(ok))
        dst.append((jy * nx + jx)[ok])
    src, dst = np.concatenate(src), np.concatenate(dst)
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    offsets = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=nx * ny))])
    return sites, offsets, dst


def binary_tree(levels: int) -> np.ndarray:
    """Receivers of a complete binary tree (heap numbering): node i drains to (i - 1) // 2."""
    n = 2**levels - 1
    return np.concatenate([[-1], (np.arange(1, n) - 1) // 2]).astype(np.int64)


# -- the flow forest -------------------------------------------------------------------------------


def test_flow_forest_gives_depth_and_outlet_of_every_node():
    #   0 <- 1 <- 2 <- 3,  1 <- 4,  5 alone,  6 <- 7
    recv = np.array([-1, 0, 1, 2, 1, -1, -1, 6])
    depth, terminal = m.flow_forest(recv)
    assert depth.tolist() == [0, 1, 2, 3, 2, 0, 0, 1]
    assert terminal.tolist() == [0, 0, 0, 0, 0, 5, 6, 6]


def test_flow_forest_refuses_a_cycle():
    with pytest.raises(ValueError, match="cycle"):
        m.flow_forest(np.array([1, 2, 0, -1]))


def test_drainage_area_is_own_area_plus_everything_upstream():
    recv = np.array([-1, 0, 1, 2, 1, -1])
    area = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    assert m.drainage_area(recv, area).tolist() == [31.0, 30.0, 12.0, 8.0, 16.0, 32.0]


def test_upstream_length_is_the_longest_path_from_a_divide():
    recv = np.array([-1, 0, 1, 2, 1])
    dist = np.array([0.0, 1.0, 1.0, 1.0, 5.0])  # 4 -> 1 is one long step
    assert m.upstream_length(recv, dist).tolist() == [6.0, 5.0, 1.0, 0.0, 0.0]


# -- Strahler and Horton ---------------------------------------------------------------------------


def test_strahler_rises_only_where_two_streams_of_the_top_order_meet():
    #  3 -> 2 -> 1 -> 0 with 4 -> 1 (order 1 + order 1 at 1 => 2), then 5 -> 0 (order 1 joins 2 => 2)
    recv = np.array([-1, 0, 1, 2, 1, 0])
    order = m.strahler_order(recv, np.ones(6, bool))
    assert order.tolist() == [2, 2, 1, 1, 1, 1]


def test_a_perfect_binary_tree_has_bifurcation_ratio_two():
    recv = binary_tree(7)
    order = m.strahler_order(recv, np.ones(recv.size, bool))
    assert order[0] == 7 and order.max() == 7
    streams = m.stream_segments(recv, order, np.ones(recv.size))
    assert np.bincount(streams["order"]).tolist() == [0, 64, 32, 16, 8, 4, 2, 1]
    ratios = m.horton_ratios(streams["order"], streams["length"])
    assert ratios["bifurcation_ratio"] == pytest.approx(2.0)
    assert ratios["length_ratio"] == pytest.approx(1.0)  # every stream is one unit step


def test_streams_run_through_lower_order_tributaries():
    # A main order-2 stream 0..4 fed by two order-1 heads at 4, plus side tributaries at 2 and 1.
    recv = np.array([-1, 0, 1, 2, 3, 4, 4, 2, 1])
    order = m.strahler_order(recv, np.ones(9, bool))
    step = (recv >= 0).astype(float)  # unit steps, none out of the outlet
    s = m.stream_segments(recv, order, step, area=m.drainage_area(recv, np.ones(9)))
    assert sorted(zip(s["order"].tolist(), s["length"].tolist())) == [(1, 1.0)] * 4 + [(2, 4.0)]
    assert s["area"][s["order"] == 2].tolist() == [9.0]
    assert len(set(s["stream"][[0, 1, 2, 3, 4]].tolist())) == 1


def test_horton_fit_leaves_the_top_order_out():
    # counts 27, 9, 3 then a top order of 1 that would pull the ratio down; it is not fitted
    orders = np.repeat([1, 2, 3, 4], [27, 9, 3, 1])
    assert m.horton_ratios(orders)["bifurcation_ratio"] == pytest.approx(3.0)
    assert math.isnan(m.horton_ratios(np.ones(5, int))["bifurcation_ratio"])


# -- power laws --------------------------------------------------------------------------------------


def test_hack_exponent_is_recovered_from_L_proportional_to_A_to_the_0_6():
    a = np.logspace(2, 8, 200)
    assert m.hack_exponent(a, 1.4 * a**0.6, np.ones(200, bool)) == pytest.approx(0.6)


def test_flint_theta_is_recovered_from_noisy_S_equal_k_A_to_the_minus_half():
    rng = np.random.default_rng(0)
    a = 10 ** rng.uniform(3, 7, 2000)
    s = 50 * a**-0.5 * np.exp(rng.normal(0, 0.3, a.size))
    s[:100] = -s[:100]  # uphill or flat steps are left out, not fitted
    assert m.flint_theta(a, s, np.ones(a.size, bool)) == pytest.approx(0.5, abs=0.02)


def test_straight_river_has_sinuosity_one_and_a_half_circle_pi_over_two():
    straight = np.column_stack([np.linspace(0, 100, 20), np.linspace(0, 50, 20)])
    t = np.linspace(0, math.pi, 400)
    half_circle = np.column_stack([np.cos(t), np.sin(t)])
    assert m.sinuosity([straight]) == pytest.approx(1.0)
    assert m.sinuosity([half_circle]) == pytest.approx(math.pi / 2, rel=1e-4)
    assert math.isnan(m.sinuosity([straight[:5]]))  # too short to count


# -- surfaces ---------------------------------------------------------------------------------------


def test_hypsometric_integral_of_uniform_heights_is_a_half_and_weights_count():
    h = np.linspace(0, 100, 101)
    assert m.hypsometric_integral(h) == pytest.approx(0.5)
    assert m.hypsometric_integral([0.0, 1.0], weights=[3.0, 1.0]) == pytest.approx(0.25)


@pytest.mark.parametrize("degrees", [1.0, 10.0, 35.0])
def test_a_tilted_plane_has_its_slope_everywhere(degrees):
    rng = np.random.default_rng(1)
    sites, off, nbr = grid(20, 15, spacing=10.0, diagonals=True)
    sites = sites + rng.uniform(-3, 3, sites.shape)  # irregular sites: the plane fit is still exact
    direction = np.array([math.cos(0.7), math.sin(0.7)])
    z = math.tan(math.radians(degrees)) * sites @ direction
    slope = m.cell_slope(sites, z, off, nbr)
    assert np.allclose(slope, degrees, atol=1e-9)
    steep, flat = m.slope_fractions(slope, np.ones(z.size))
    assert (steep, flat) == ((1.0, 0.0) if degrees > 30 else (0.0, 1.0) if degrees < 2 else (0.0, 0.0))


def test_a_cone_height_is_explained_by_distance_to_the_coast_and_noise_is_not():
    sites, off, nbr = grid(61, 61, spacing=10.0)
    r = np.hypot(*(sites - 300.0).T)
    land = r < 250
    cone = np.where(land, 250 - r, -1.0)
    assert m.coast_distance_r2(sites, cone, land, off, nbr) > 0.98
    noise = np.random.default_rng(2).uniform(0, 100, r.size)
    assert m.coast_distance_r2(sites, noise, land, off, nbr) < 0.05


def _two_hills(nx=80, ny=40):
    sites, off, nbr = grid(nx, ny, spacing=1.0, diagonals=True)
    x, y = sites.T
    h = 100 * np.exp(-((x - 20) ** 2 + (y - 20) ** 2) / 60) + 70 * np.exp(-((x - 60) ** 2 + (y - 20) ** 2) / 60)
    return sites, off, nbr, h + 1.0


def test_two_separated_gaussian_hills_are_two_prominent_peaks():
    sites, off, nbr, h = _two_hills()
    land = np.ones(h.size, bool)
    prom = m.topographic_prominence(h, land, off, nbr)
    relief = h.max() - h.min()
    assert m.prominent_peaks(prom, relief) == 2
    top, second = np.argmax(h), np.argmax(np.where(sites[:, 0] > 40, h, 0))
    assert prom[top] == pytest.approx(h[top])  # the highest peak: its height above sea level
    col = h[(sites[:, 1] == 20) & (sites[:, 0] > 20) & (sites[:, 0] < 60)].min()  # saddle on the ridge line
    assert prom[second] == pytest.approx(h[second] - col)
    # Small bumps add peaks, but none with a tenth of the relief.
    bumpy = h + np.random.default_rng(3).uniform(0, 0.5, h.size)
    assert m.prominent_peaks(m.topographic_prominence(bumpy, land, off, nbr), relief) == 2


def test_prominence_only_counts_masked_cells_and_a_separate_island_keeps_its_height():
    sites, off, nbr, h = _two_hills()
    land = np.abs(sites[:, 0] - 40) > 5  # the sea splits the hills
    prom = m.topographic_prominence(h, land, off, nbr)
    assert np.isnan(prom[~land]).all()
    assert sorted(prom[land])[-2:] == pytest.approx(sorted([h[land & (sites[:, 0] < 40)].max(),
                                                            h[land & (sites[:, 0] > 40)].max()]))


def _prominence_oracle(h, mask, off, nbr):
    """Prominence by definition: height minus the highest level at which the cell's component of
    {mask, height >= level} reaches a higher cell (sea level 0 if it never does)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = h.size
    row = np.repeat(np.arange(n), np.diff(off))
    out = np.full(n, np.nan)
    for p in np.flatnonzero(mask):
        out[p] = h[p]
        for level in np.sort(h[mask & (h <= h[p])])[::-1]:
            keep = mask & (h >= level)
            e = keep[row] & keep[nbr]
            labels = connected_components(coo_matrix((np.ones(e.sum()), (row[e], nbr[e])), shape=(n, n)))[1]
            if (keep & (labels == labels[p]) & (h > h[p])).any():
                out[p] = h[p] - level
                break
    return out


def test_prominence_matches_its_definition_on_random_terrain():
    rng = np.random.default_rng(4)
    sites, off, nbr = grid(9, 8, diagonals=False)
    h = rng.uniform(1, 100, sites.shape[0])
    mask = rng.uniform(size=h.size) < 0.85
    assert np.allclose(m.topographic_prominence(h, mask, off, nbr), _prominence_oracle(h, mask, off, nbr),
                       equal_nan=True)


def test_largest_basin_share_uses_land_area_only():
    basin = np.array([0, 0, 0, 1, 1, -1, -1])
    area = np.array([1.0, 1.0, 2.0, 3.0, 3.0, 10.0, 10.0])
    land = np.array([True] * 6 + [False])
    assert m.largest_basin_share(basin, area, land) == pytest.approx(6 / 20)


def test_uphill_steps_count_receivers_higher_than_the_tolerance():
    recv = np.array([1, 2, 3, -1])
    surface = np.array([10.0, 10.04, 11.0, 0.0])  # 0 -> 1 within tolerance; 1 -> 2 uphill
    assert m.uphill_steps(recv, surface, np.ones(4, bool)) == (1, pytest.approx(1 / 3))


def test_lake_measures():
    lake = np.array([-1, 0, 0, 1, -1, -1])
    surface = np.array([5.0, 80.0, 79.0, 10.0, 100.0, -3.0])
    area = np.array([1.0, 1.0, 1.0, 2.0, 5.0, 9.0])
    land = np.array([True] * 5 + [False])
    assert m.lake_measures(lake, surface, area, land, top=100.0) == (2, pytest.approx(0.4), pytest.approx(0.5))
    assert m.lake_measures(np.full(6, -1), surface, area, land, 100.0)[:2] == (0, 0.0)


def test_beach_share_by_biome_name():
    biome = np.array([0, 1, 2, 2])
    area = np.ones(4)
    land = np.array([False, True, True, True])
    assert m.biome_share(biome, ("ocean", "Beach", "forest"), area, land) == pytest.approx(1 / 3)
    assert math.isnan(m.biome_share(biome, ("ocean", "grass", "forest"), area, land))


# -- islands ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def island():
    return generate(seed=3, cells=4000)


def test_identical_islands_agree_fully_and_a_shifted_one_less(island):
    twin = generate(seed=3, cells=4000)
    assert m.land_iou(island, twin, resolution=256) == 1.0
    assert m.biome_agreement(island, twin, resolution=256) == 1.0
    shifted = SimpleNamespace(sites=island.sites + [60.0, 0.0], is_land=island.is_land, biome=island.biome,
                              biome_names=island.biome_names, canvas_size=island.canvas_size)
    iou = m.land_iou(island, shifted, resolution=256)
    assert 0.5 < iou < 0.95
    assert m.biome_agreement(island, shifted, resolution=256) < 1.0


def test_island_metrics_names_every_measure_and_stays_in_bounds(island):
    values = m.island_metrics(island)
    assert list(values) == NAMES
    for share in ("hypsometric_integral", "steep_share", "flat_share", "largest_basin_share",
                  "coast_distance_r2", "lake_area_share"):
        assert 0.0 <= values[share] <= 1.0, share
    assert values["strahler_max_network"] >= 2 and values["strahler_max_rivers"] == island.strahler.max()
    assert values["prominent_peaks"] >= 1 and values["highest_peak_m"] == pytest.approx(150 * island.elevation.max())
    assert 1.0 <= values["sinuosity"] < 3.0


def test_drainage_area_of_the_land_network_adds_up_to_the_land(island):
    land = island.is_land
    down = island.downslope
    recv = np.where(land & (down >= 0) & land[np.maximum(down, 0)], down, -1)
    acc = m.drainage_area(recv, island.area)
    outlets = land & (recv < 0)
    assert acc[outlets].sum() == pytest.approx(island.area[land].sum())
    assert (acc[land] >= island.area[land]).all()


def test_a_height_attribute_in_metres_is_used_instead_of_elevation(island):
    table = AttributeTable("cell", island.n_cells)
    for spec in island.cell_data.specs:
        table.add(spec, island.cell_data[spec.name])
    table.add(Attribute("height", "float", "height above sea level", unit="m"), island.elevation * 1000.0)
    tall = Island(island.config, island.cells, table, products=island.products)
    assert m.island_metrics(tall)["highest_peak_m"] == pytest.approx(1000.0 * island.elevation.max())
    assert m.island_metrics(tall, height_scale=1.0)["highest_peak_m"] == pytest.approx(1000.0 * island.elevation.max())


def test_without_hydrology_the_network_measures_are_undefined():
    values = m.island_metrics(generate(seed=3, cells=2000, enabled=False))
    assert math.isnan(values["bifurcation_ratio"]) and math.isnan(values["largest_basin_share"])
    assert 0 <= values["hypsometric_integral"] <= 1


def test_format_table_has_one_line_per_measure_with_its_range():
    values = dict.fromkeys(NAMES, 0.5)
    values["lake_count"] = float("nan")
    lines = m.format_table(values).splitlines()
    assert len(lines) == len(NAMES)
    assert lines[NAMES.index("hack_exponent")].split()[:2] == ["hack_exponent", "0.5"]
    assert "0.45-0.65" in lines[NAMES.index("hack_exponent")]
    assert "n/a" in lines[NAMES.index("lake_count")]


# -- the command ------------------------------------------------------------------------------------


def test_metrics_command_prints_json_with_every_measure(capsys):
    assert main(["metrics", "--cells", "2000", "--json", "--quiet"]) == 0
    values = json.loads(capsys.readouterr().out)
    assert list(values) == NAMES
    assert all(v is None or isinstance(v, (int, float)) for v in values.values())


def test_metrics_command_prints_a_table(capsys):
    assert main(["metrics", "--cells", "2000", "--seed", "2", "--quiet"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == NAMES


@pytest.mark.parametrize("args", [["--height-scale", "0"], ["--height-scale", "inf"], ["--cells", "3"],
                                  ["--bogus"]])
def test_metrics_command_bad_input_is_one_line_and_exit_2(args, capsys):
    assert main(["metrics", "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("islandkit: error:") and len(err.strip().splitlines()) == 1
