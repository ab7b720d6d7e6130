"""The preview format: NAME.preview.png's hillshade, rivers, legend, scale bar, determinism, and where it is used."""
from __future__ import annotations

import io
import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import islandkit
from exporters import ExportOptions, export
from exporters.preview import (LABEL_MIN_SIZE, hillshade, legend_biomes, preview_png, render_preview,
                               scale_bar_metres)
from exporters.water import RIVER_COLOR, river_paths
from islandkit.biomes import hex_to_rgb


@pytest.fixture(scope="module")
def uplift_island() -> islandkit.Island:
    """The uplift preset at 2000 cells: rivers, lakes, metres."""
    return islandkit.generate(islandkit.IslandConfig().with_preset("uplift").replace(seed=3, cells=2000))


def _image(data: bytes) -> tuple[np.ndarray, dict]:
    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB")), dict(im.text)


def _ridge(azimuth_of_crest_normal: float = 135.0, n: int = 201) -> np.ndarray:
    """A straight ridge 100 m high whose crest runs south-west to north-east through the centre:
    one flank faces north-west (upper left), the other south-east."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    across = (x + y - (n - 1)) / np.sqrt(2.0)  # metres from the crest, positive to the south-east
    return np.maximum(100.0 - 0.5 * np.abs(across), 0.0)


def test_hillshade_lights_north_west_slopes_more_than_south_east():
    h = _ridge()
    y, x = np.mgrid[0:h.shape[0], 0:h.shape[1]]
    nw = (x + y < h.shape[0] - 10) & (h > 10)
    se = (x + y > h.shape[0] + 10) & (h > 10)
    shade = hillshade(h, 1.0)  # default: light from 315 deg (north-west), 45 deg up
    assert shade[nw].mean() > 1.05 > 0.95 > shade[se].mean()
    assert np.allclose(hillshade(np.zeros((20, 20)), 1.0), 1.0)  # flat ground keeps its colour
    # The light from the south-east swaps the two flanks.
    swapped = hillshade(h, 1.0, azimuth=135.0)
    assert swapped[se].mean() > 1.05 > 0.95 > swapped[nw].mean()


def test_preview_is_brighter_on_the_lit_side_of_the_island(uplift_island):
    """The rendered map itself: the same land under light from the north-west and from the
    south-east differs, and the pixels that get brighter under one get darker under the other."""
    a, _ = render_preview(uplift_island, ExportOptions(preview_size=256, preview_labels=False))
    b, _ = render_preview(uplift_island, ExportOptions(preview_size=256, preview_labels=False,
                                                       preview_light_azimuth=135.0))
    diff = a.astype(int).sum(axis=2) - b.astype(int).sum(axis=2)
    assert (np.abs(diff) > 20).mean() > 0.05  # the relief shows


def test_river_pixels_along_every_river(uplift_island):
    """Every river's polyline is drawn: at its land points the map is much nearer the river
    colour than the same map with the rivers taken away."""
    size = 1024
    options = ExportOptions(preview_size=size, preview_labels=False)
    with_rivers, _ = render_preview(uplift_island, options)
    no_rivers = islandkit.Island(uplift_island.config, uplift_island.cells, uplift_island.cell_data,
                           uplift_island.corner_data, uplift_island.edge_data,
                           {k: v for k, v in uplift_island.products.items() if k != "rivers"})
    without, _ = render_preview(no_rivers, options)
    assert not np.array_equal(with_rivers, without)
    river = np.array(hex_to_rgb(RIVER_COLOR), dtype=float)
    paths = river_paths(uplift_island)
    assert len(paths) > 10
    scale = size / uplift_island.canvas_size
    land = np.asarray(uplift_island.is_land)
    lake = np.asarray(uplift_island.cell_data["lake"]) >= 0
    from scipy.spatial import cKDTree

    tree = cKDTree(uplift_island.sites)
    dry = land & ~lake
    inland = np.array([dry[c] and dry[uplift_island.neighbors(c)].all() for c in range(uplift_island.n_cells)])
    checked = 0
    for path in paths:
        # The points in dry land cells whose neighbours are dry too: away from the coast and lakes.
        _, cell = tree.query(path.points)
        pts = path.points[inland[cell]]
        if not len(pts):
            continue
        col = np.clip((pts[:, 0] * scale).astype(int), 0, size - 1)
        row = np.clip((pts[:, 1] * scale).astype(int), 0, size - 1)
        # The pixel under each point or one of its 8 neighbours (a line through a pixel corner
        # covers each of the pixels around it only in part).
        near_with = np.min([np.linalg.norm(with_rivers[np.clip(row + dr, 0, size - 1), np.clip(col + dc, 0, size - 1)]
                                           - river, axis=1) for dr in (-1, 0, 1) for dc in (-1, 0, 1)], axis=0)
        near_without = np.linalg.norm(without[row, col] - river, axis=1)
        assert (near_with < 0.5 * near_without).all(), (path.cells[0], near_with.max())
        checked += len(pts)
    assert checked > 100


def test_rivers_taper_from_source_to_mouth(uplift_island):
    """The river that widens most is drawn wider near its mouth than near its source."""
    from exporters.preview import _river_coverage

    size = 1024
    paths = river_paths(uplift_island)
    k = max(range(len(paths)), key=lambda i: paths[i].width[-1] - paths[i].width[0])
    widest = paths[k]
    assert widest.width[-1] > 2 * widest.width[0]
    alone = islandkit.Island(uplift_island.config, uplift_island.cells, uplift_island.cell_data,
                             uplift_island.corner_data, uplift_island.edge_data,
                             {"rivers": [uplift_island.products["rivers"][k]]})
    # Streams on a 1.5 km island are decimetres wide, under a pixel of a 1024 px map (drawn at
    # the 1.25 px minimum); at 0.01 m per pixel (this one river, zoomed in) the taper shows.
    coverage = _river_coverage(alone, size, 0.01, float(uplift_island.canvas_size))
    scale = size / uplift_island.canvas_size
    third = max(len(widest.points) // 3, 1)

    def across(points):  # mean coverage in a 61 px window around each point
        rows, cols = (points[:, 1] * scale).astype(int), (points[:, 0] * scale).astype(int)
        return np.mean([coverage[max(r - 30, 0):r + 31, max(c - 30, 0):c + 31].sum() for r, c in zip(rows, cols)])

    ratio = widest.width[-third - 1:-1].mean() / widest.width[:third].mean()
    assert across(widest.points[-third - 1:-1]) > 0.7 * ratio * across(widest.points[:third])


def test_legend_lists_exactly_the_biomes_present(uplift_island):
    rgb, text = _image(preview_png(uplift_island, ExportOptions(preview_size=1024)))
    entries = json.loads(text["islandkit:legend"])
    present = sorted(set(np.asarray(uplift_island.biome).tolist()))
    assert [e["biome"] for e in entries] == [uplift_island.biome_names[b] for b in present]
    assert legend_biomes(uplift_island) == present
    for e in entries:
        x0, y0, x1, y1 = e["swatch"]
        inner = rgb[y0 + 2:y1 - 2, x0 + 2:x1 - 2].reshape(-1, 3)
        assert (inner == hex_to_rgb(e["color"])).all(), e
    # A map without lakes or some biomes lists fewer: the legend follows the island.
    other = islandkit.generate(seed=7, cells=600, lloyd=10)
    _, text2 = _image(preview_png(other, ExportOptions(preview_size=512)))
    names2 = [e["biome"] for e in json.loads(text2["islandkit:legend"])]
    assert names2 == [other.biome_names[b] for b in sorted(set(np.asarray(other.biome).tolist()))]
    assert set(names2) != {e["biome"] for e in entries}


@pytest.mark.parametrize("size, mpu", [(1024, 1.0), (1024, 3.0), (512, 1.0)])
def test_scale_bar_length_matches_metres(uplift_island, size, mpu):
    rgb, text = _image(preview_png(uplift_island, ExportOptions(preview_size=size, meters_per_unit=mpu)))
    bar = json.loads(text["islandkit:scale_bar"])
    metres_per_px = uplift_island.canvas_size * mpu / size
    assert bar["metres"] == scale_bar_metres(uplift_island.canvas_size * mpu)
    assert abs(bar["pixels"] - bar["metres"] / metres_per_px) <= 0.5
    # The drawn bar: black pixels from x0 to x1 - 1 on its rows, white just past both ends.
    y = (bar["y0"] + bar["y1"]) // 2
    row = rgb[y]
    black = np.flatnonzero((row == 0).all(axis=1))
    assert black.min() == bar["x0"] and black.max() == bar["x1"] - 1
    assert len(black) == bar["pixels"]
    assert (row[bar["x0"] - 1] == 255).all() and (row[bar["x1"]] == 255).all()


def test_scale_bar_metres_are_round():
    assert scale_bar_metres(1500.0) == 200.0
    assert scale_bar_metres(4500.0) == 500.0
    assert scale_bar_metres(15000.0) == 2000.0


def test_small_previews_have_no_labels(small_island):
    _, text = _image(preview_png(small_island, ExportOptions(preview_size=LABEL_MIN_SIZE - 1)))
    assert "islandkit:legend" not in text and "islandkit:scale_bar" not in text
    _, text = _image(preview_png(small_island, ExportOptions(preview_size=512, preview_labels=False)))
    assert "islandkit:legend" not in text


def test_contours_add_lines_only_when_asked(uplift_island):
    plain, _ = render_preview(uplift_island, ExportOptions(preview_size=512))
    lined, text = render_preview(uplift_island, ExportOptions(preview_size=512, preview_contours=20.0))
    assert text["islandkit:contours_m"] == "20"
    changed = np.abs(plain.astype(int) - lined.astype(int)).sum(axis=2) > 30
    assert 0.002 < changed.mean() < 0.2


def test_deterministic_bytes_across_processes(small_island, tmp_path):
    a = preview_png(small_island, ExportOptions(preview_size=300))
    assert preview_png(small_island, ExportOptions(preview_size=300)) == a
    code = ("import sys, islandkit; from exporters import ExportOptions; from exporters.preview import preview_png;"
            "sys.stdout.buffer.write(preview_png(islandkit.generate(seed=7, cells=600, lloyd=10),"
            " ExportOptions(preview_size=300)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    assert out == a


def test_preview_format_writes_the_file_and_is_in_all(small_island, tmp_path):
    paths = export(small_island, "preview", tmp_path, "isle", preview_size=200)
    assert [p.name for p in paths] == ["isle.preview.png"]
    with Image.open(paths[0]) as im:
        assert im.size == (200, 200) and im.mode == "RGB"
    from islandkit.formats import resolve_formats

    assert "preview" in resolve_formats(["all"])


def test_island_repr_png_is_the_preview(small_island):
    data = small_island._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    rgb, text = _image(data)
    assert "islandkit:scale_bar" in text and rgb.shape[0] >= LABEL_MIN_SIZE


def test_preview_size_out_of_range_is_a_usage_error(tmp_path):
    run = subprocess.run([sys.executable, "-m", "islandkit", "export", "-f", "preview", "--cells", "200",
                          "--preview-size", "5", "--out", str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 2
    assert "preview" in run.stderr and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())
