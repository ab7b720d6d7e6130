"""Issue 20, the viewer: NAME.html and the batch's index.html in a real headless chromium, and islandkit view.

The browser is Debian's ``chromium`` driven over the DevTools protocol (:mod:`chromium`, no
chromedriver), with SwiftShader for WebGL2. One browser serves the whole module: a few page loads,
not a launch per check. Without chromium the browser tests skip, saying so; the checks of the page's
text, the server and the index's rows run everywhere.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest

import exporters
import islandkit
import islandkit.cli
from islandkit.options import ExportOptions
from chromium import Browser, chromium_path
from helpers import REPO

CHROMIUM = chromium_path()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does): "
                             "the viewer's browser tests need a real browser")

#: The page's background (the viewer's clearColor 0.93, 0.95, 0.97).
BACKGROUND = np.array([237, 242, 247])
WIDTH, HEIGHT = 1000, 750
READY = "window.islandViewer && (window.islandViewer.ready || window.islandViewer.error) && window.islandViewer.frames > 0"


@pytest.fixture(scope="module")
def island() -> islandkit.Island:
    """An uplift island (rainfall, temperature, watershed, flow, rivers and lakes), small and quick."""
    return islandkit.generate(islandkit.IslandConfig().with_preset("uplift").replace(seed=4, cells=1500))


@pytest.fixture(scope="module")
def pages(island, tmp_path_factory) -> dict[str, Path]:
    """The island's page embedded (the default) and with its mesh beside it (html_embed_limit 0)."""
    embedded = tmp_path_factory.mktemp("embedded")
    beside = tmp_path_factory.mktemp("beside")
    # Terraced here (every cell a flat prism, so the test can trace which cell a ray hits), the
    # default style beside.
    exporters.export(island, "html", embedded, "isle", texture_size=512, mesh_style="terraced")
    exporters.export(island, "html", beside, "big isle", texture_size=512, html_embed_limit=0)
    return {"embedded": embedded / "isle.html", "beside": beside / "big isle.html"}


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed")
    pytest.importorskip("websocket", reason="websocket-client (the test extras) drives chromium")
    with Browser(CHROMIUM, WIDTH, HEIGHT) as b:
        yield b


@pytest.fixture
def page(browser):
    p = browser.page()
    yield p
    p.close()


# -- the page's text ---------------------------------------------------------------------------------------


def test_the_page_is_one_offline_file_and_the_same_bytes_every_time(island, pages, tmp_path):
    text = pages["embedded"].read_text(encoding="utf-8")
    assert [p.name for p in pages["embedded"].parent.iterdir()] == ["isle.html"]
    # Nothing from the network: no external script, style, image or link (the icon is an empty
    # data: URI, so a browser does not ask a server for /favicon.ico), no URL at all.
    assert not re.search(r"<script[^>]*\bsrc=|<link\b(?![^>]*href=\"data:)|<img\b|@import|url\(", text)
    assert "http://" not in text and "https://" not in text
    meta = json.loads(re.search(r'<script id="island-meta" type="application/json">(.*?)</script>', text, re.S)[1])
    assert meta["source"] == {"embedded": True} and meta["n_cells"] == island.n_cells
    assert [layer["key"] for layer in meta["layers"]] == ["biome", "height", "rainfall", "temperature", "moisture",
                                                         "watershed", "flow"]
    again = exporters.export(island, "html", tmp_path, "isle", texture_size=512, mesh_style="terraced")
    assert [p.read_bytes() for p in again] == [pages["embedded"].read_bytes()]


def test_above_the_embed_limit_the_mesh_and_values_lie_beside_the_page(island, pages):
    folder = pages["beside"].parent
    assert sorted(p.name for p in folder.iterdir()) == ["big isle.html", "big isle.viewer.bin", "big isle.viewer.glb"]
    meta = json.loads(re.search(r'id="island-meta" type="application/json">(.*?)</script>',
                                pages["beside"].read_text(encoding="utf-8"), re.S)[1])
    assert meta["source"] == {"embedded": False, "glb": "big%20isle.viewer.glb", "cells": "big%20isle.viewer.bin"}
    assert (folder / "big isle.viewer.bin").stat().st_size == 4 * island.n_cells * len(meta["columns"])
    assert (folder / "big isle.viewer.glb").read_bytes()[:4] == b"glTF"


def test_the_embed_limit_is_an_option_with_a_range(tmp_path, capsys):
    code = islandkit.cli.main(["export", "-f", "html", "--html-embed-limit", "-1", "--out", str(tmp_path / "o")])
    assert code == 2 and not (tmp_path / "o").exists()
    assert "html_embed_limit = -1: must be an integer from 0 to 4096" in capsys.readouterr().err


# -- islandkit view ---------------------------------------------------------------------------------------


def test_view_picks_the_page_of_a_folder(tmp_path):
    from islandkit.view import ViewError, page_of

    (tmp_path / "a.html").write_text("a")
    assert page_of(tmp_path) == (tmp_path.resolve(), "a.html")
    (tmp_path / "b.html").write_text("b")
    assert page_of(tmp_path) == (tmp_path.resolve(), ""), "two pages and no index: the listing"
    (tmp_path / "index.html").write_text("i")
    assert page_of(tmp_path) == (tmp_path.resolve(), "index.html")
    assert page_of(tmp_path / "b.html") == (tmp_path.resolve(), "b.html")
    with pytest.raises(ViewError, match="no such file or folder"):
        page_of(tmp_path / "missing")


def test_view_of_a_missing_path_is_one_line_and_exit_2(tmp_path, capsys):
    assert islandkit.cli.main(["view", str(tmp_path / "missing"), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file or folder" in err


def test_view_prints_the_url_and_opens_it_in_the_browser(tmp_path, monkeypatch, capsys):
    import islandkit.view as view

    opened = []
    monkeypatch.setattr(view.webbrowser, "open", opened.append)

    class Once(view.ThreadingHTTPServer):
        def serve_forever(self, poll_interval=0.5):  # Ctrl-C at once: the command's normal end
            raise KeyboardInterrupt

    monkeypatch.setattr(view, "make_server", lambda folder, port=0: Once((view.HOST, port), view._Handler))
    (tmp_path / "my isle.html").write_text("<p>isle</p>")
    assert islandkit.cli.main(["view", str(tmp_path)]) == 0
    url = capsys.readouterr().out.strip()
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/my%20isle\.html", url) and opened == [url]


class _Server:
    """``islandkit view FOLDER --no-open`` in a subprocess: its URL, stopped by its own pid at the end."""

    def __init__(self, path: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "islandkit", "view", str(path), "--no-open"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
        self.url = self.proc.stdout.readline().strip()
        if not self.url.startswith("http://127.0.0.1:"):
            self.stop()
            raise AssertionError(f"islandkit view printed {self.url!r}; stderr: {self.proc.stderr.read()}")

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.proc.stdout.close()
        self.proc.stderr.close()

    def __enter__(self) -> "_Server":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def test_view_serves_the_folder_on_the_loopback_address(pages):
    with _Server(pages["beside"].parent) as server:
        assert server.url.endswith("/big%20isle.html"), "the folder's only page"
        with urllib.request.urlopen(server.url.replace("big%20isle.html", "big%20isle.viewer.glb"), timeout=10) as r:
            assert r.headers["Content-Type"] == "model/gltf-binary" and r.read(4) == b"glTF"


# -- in the browser ---------------------------------------------------------------------------------------


def _island_drawn(shot: np.ndarray) -> float:
    """Share of the central half of the screenshot that is land: not the page's background and
    not the blue of sea and lakes (the biome layer's greens and sands are redder than blue)."""
    h, w, _ = shot.shape
    centre = shot[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4].astype(int)
    drawn = np.abs(centre - BACKGROUND).max(axis=2) > 24
    blue = centre[..., 2] > centre[..., 0] + 20
    assert drawn.mean() > 0.75, f"only {drawn.mean():.0%} of the middle of the view is drawn"
    return float((drawn & ~blue).mean())


def _cell_under_the_centre(page, island) -> tuple[int, np.ndarray]:
    """The cell the ray through the screen's centre meets first on the terraced solid, and where.

    Traced here from the page's camera alone: the solid is every cell's Voronoi polygon raised to
    its height in metres (elevation_to_metres, the default scales), so the ray is marched in
    steps of a few centimetres and the first point below its cell's top is the hit.
    """
    from scipy.spatial import cKDTree

    from exporters.heights import HeightOptions, elevation_to_metres

    view = page.evaluate("window.islandViewer.view()")
    eye, target = np.array(view["eye"]), np.array(view["target"])
    length = np.linalg.norm(target - eye)
    points = eye + np.linspace(0.0, 1.5, 60_000)[:, None] * (target - eye)
    xy = points[:, [0, 2]] + island.canvas_size / 2  # metres per unit 1: canvas units
    inside = (xy >= 0).all(axis=1) & (xy <= island.canvas_size).all(axis=1)
    cells = cKDTree(island.sites).query(xy)[1]
    tops = elevation_to_metres(island.elevation, HeightOptions())[cells]
    hit = np.flatnonzero(inside & (points[:, 1] <= tops))
    assert hit.size, f"the centre ray ({length:.0f} m long) misses the island"
    return int(cells[hit[0]]), xy[hit[0]]


def _check_pick(page, island, traced: bool) -> int:
    """Click the canvas centre like a user; the panel names the cell there (``traced``: the one
    :func:`_cell_under_the_centre` finds, or one it touches; else one near the canvas centre)."""
    page.evaluate("window.islandViewer.picked = null")
    page.click(WIDTH / 2, HEIGHT / 2)
    cell = page.wait_for("window.islandViewer.picked !== null && document.getElementById('cell').dataset.cell", 20)
    cid = int(cell)
    assert 0 <= cid < island.n_cells
    assert f"Cell {cid}" in page.evaluate("document.getElementById('cell').innerText")
    values = page.evaluate(f"window.islandViewer.cellValues({cid})")
    assert values["elevation"] == pytest.approx(float(island.elevation[cid]), abs=1e-6)
    assert values["biome"] == int(island.biome[cid]) and values["watershed"] == int(island.watershed[cid])
    if traced:
        expected, point = _cell_under_the_centre(page, island)
        # The click lands on a pixel's corner, a metre or two from the exact ray: at a border
        # between two cells either is right (their sites lie equally far from the point).
        gap = np.hypot(*(island.sites[cid] - point)) - np.hypot(*(island.sites[expected] - point))
        assert cid == expected or gap < 5.0, f"picked cell {cid}, the ray meets cell {expected} at {point}"
    # The camera looks at the canvas centre, so the cell picked lies near it.
    offset = np.hypot(*(island.sites[cid] - island.canvas_size / 2)) / island.canvas_size
    assert offset < 0.25, f"cell {cid} at {island.sites[cid]} is far from the canvas centre"
    return cid


@needs_chromium
def test_the_page_from_a_file_draws_the_island_switches_layers_and_shows_a_clicked_cell(page, pages, island):
    page.navigate(pages["embedded"].as_uri())
    page.wait_for(READY)
    assert page.evaluate("window.islandViewer.error") is None and page.errors == []
    biome = page.screenshot()
    assert biome.shape[:2] == (HEIGHT, WIDTH)
    assert _island_drawn(biome) > 0.25, "land fills a good part of the middle of the view"

    frames = page.evaluate("window.islandViewer.frames")
    page.evaluate("document.querySelector('#layers button[data-layer=\"height\"]').click()")
    page.wait_for(f"window.islandViewer.frames > {frames}")
    height = page.screenshot()
    assert page.evaluate("window.islandViewer.layer") == "height"
    changed = (np.abs(height.astype(int) - biome.astype(int)).max(axis=2) > 30).mean()
    assert changed > 0.1, f"switching to the height layer changed only {changed:.1%} of the pixels"

    _check_pick(page, island, traced=True)
    assert page.errors == []


@needs_chromium
def test_a_page_with_its_mesh_beside_it_loads_through_islandkit_view_and_explains_itself_from_a_file(
        page, pages, island):
    page.navigate(pages["beside"].as_uri())
    message = page.wait_for("window.islandViewer && window.islandViewer.error")
    assert "islandkit view" in message and "big isle.viewer.glb" in message
    assert page.errors == [], "the page does not even try to fetch from file:// (no error logged)"

    with _Server(pages["beside"].parent) as server:
        page.navigate(server.url)
        page.wait_for(READY)
        assert page.evaluate("window.islandViewer.error") is None
        assert _island_drawn(page.screenshot()) > 0.25
        _check_pick(page, island, traced=False)
    assert page.errors == []


@needs_chromium
def test_the_batch_index_loads_sorts_and_links_to_every_page(page, tmp_path):
    from islandkit.batch import INDEX_NAME, run

    config = islandkit.IslandConfig().with_preset("uplift").replace(cells=500)
    rows = run("1-3", ["html"], tmp_path, config=config, options=ExportOptions(texture_size=256),
               workers=1)
    assert [r["status"] for r in rows] == ["ok"] * 3
    page.navigate((tmp_path / INDEX_NAME).as_uri())
    page.wait_for("window.islandIndex && window.islandIndex.ready")
    seeds = "Array.from(document.querySelectorAll('#islands tbody tr')).map(r => Number(r.dataset.seed))"
    assert page.evaluate(seeds) == [1, 2, 3]
    assert page.wait_for("Array.from(document.images).every(i => i.complete) && document.images.length") == 3
    assert page.evaluate("Array.from(document.images).every(i => i.naturalWidth > 0)"), "every thumbnail loads"

    # Sorting: a click on a header sorts by it, a second click reverses.
    column = "land_fraction"
    header = f"document.querySelector('th[data-column=\"{column}\"]').click()"
    by_land = sorted(rows, key=lambda r: r["summary"][column])
    page.evaluate(header)
    assert page.evaluate(seeds) == [r["seed"] for r in by_land]
    page.evaluate(header)
    assert page.evaluate(seeds) == [r["seed"] for r in reversed(by_land)]

    links = page.evaluate("Array.from(document.links).map(a => a.href)")
    assert len(links) == 6, "each island's thumbnail and name link to its page"
    targets = {Path(unquote(urlparse(link).path)) for link in links}
    assert targets == {tmp_path / f"island_{s}.html" for s in (1, 2, 3)} and all(t.is_file() for t in targets)
    page.navigate(sorted(links)[0])
    page.wait_for(READY)
    assert page.evaluate("window.islandViewer.error") is None

    # Through islandkit view: the folder opens its index, whose links and thumbnails the server answers.
    with _Server(tmp_path) as server:
        assert server.url.endswith("/index.html")
        page.navigate(server.url)
        page.wait_for("window.islandIndex && window.islandIndex.ready")
        assert page.evaluate(seeds) == [1, 2, 3]
        assert page.wait_for("Array.from(document.images).every(i => i.complete && i.naturalWidth > 0) "
                             "&& document.images.length") == 3
        for link in page.evaluate("Array.from(document.links).map(a => a.href)"):
            with urllib.request.urlopen(link, timeout=10) as r:
                assert r.status == 200 and b"island-meta" in r.read()
    assert page.errors == []
