"""``islandkit batch`` end to end: a real local pool and a real Dask cluster, worker deaths, kill -9, Ctrl-C, bad input.

Small islands throughout (200 cells, 2 Lloyd steps, 64 px textures, 33 px heightmaps, png + json),
so the file stays well under a minute on a 2-core machine. The scheduler's logic (retries, resume,
keep, completion order), the seed language and the manifest are tested without process pools in
tests/test_batch_units.py, over a fake engine.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from islandkit import IslandConfig, generate
from islandkit.batch import CONTACT_SHEET_NAME, INDEX_NAME, MANIFEST_NAME, SUMMARY_NAME, config_hash, run
from helpers import BATCH_TEST_HOOKS, dask_cluster_on_localhost, free_port
from islandkit.cli import main
from islandkit.formats import get_format
from islandkit.options import ExportOptions
from islandkit.summary import summary, summary_fields

REPO = Path(__file__).resolve().parents[1]
CONFIG = IslandConfig().replace(cells=200, lloyd_iterations=2)
OPTIONS = ExportOptions(texture_size=64, heightmap_size=33)
FORMATS = ["png", "json"]
SMALL = ["--cells", "200", "--lloyd", "2", "--texture-size", "64", "--heightmap-size", "33", "-f", "png", "-f", "json"]
SEEDS = "1-20"
VOLATILE = ("seconds", "peak_rss_bytes", "worker")


def expected_files(name: str) -> set[str]:
    """The files ``png`` + ``json`` write for one island, from the formats' own declarations."""
    return {f"{name}{suffix}" for fmt in FORMATS for suffix in get_format(fmt).suffixes}  # the default island: 6 mask files


def island_files(out: Path) -> dict[str, bytes]:
    """Every published island file (not the manifest, the csv, the index page, the sheet or hidden files)."""
    skip = {MANIFEST_NAME, SUMMARY_NAME, INDEX_NAME, CONTACT_SHEET_NAME}
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())
            if p.is_file() and p.name not in skip and not p.name.startswith(".")}


def manifest_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / MANIFEST_NAME).read_text().splitlines()]


def stable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in VOLATILE} for row in rows]


def _default_sigint() -> None:
    """In the child before exec: Ctrl-C as a terminal gives it, even when pytest runs as a shell
    background job (which starts with SIGINT ignored, and children inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def batch_process(*args: str, env: dict | None = None) -> subprocess.Popen:
    """``islandkit batch`` in a process group of its own (so the test can signal the whole batch)."""
    full_env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "islandkit", "batch", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=full_env, start_new_session=True,
                            preexec_fn=_default_sigint)


def wait_for_rows(out: Path, count: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        path = out / MANIFEST_NAME
        if path.exists() and path.read_bytes().count(b"\n") >= count:
            return
        assert proc.poll() is None, f"the batch ended early: {proc.stderr.read()}"
        time.sleep(0.05)
    raise AssertionError(f"the batch never wrote {count} manifest rows")


def group_gone(pgid: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """Seeds 1-20 on two local workers: the reference every other run is compared with."""
    out = tmp_path_factory.mktemp("local") / "out"
    rows = run(SEEDS, FORMATS, out, config=CONFIG, options=OPTIONS, workers=2)
    return out, rows


# -- the local pool ------------------------------------------------------------------------------------------


def test_manifest_lists_every_island_once_with_its_files_hashes_and_summary(local_run):
    out, rows = local_run
    assert [r["seed"] for r in rows] == list(range(1, 21))
    lines = manifest_lines(out)
    assert stable(lines) == stable(rows), "after a run the file holds exactly one row per island, by seed"
    assert len({(r["seed"], r["name"]) for r in lines}) == len(lines) == 20
    listed = set()
    for row in rows:
        assert row["status"] == "ok" and row["error"] is None and row["attempts"] == 1
        assert row["name"] == f"island_{row['seed']}"
        assert row["config_hash"] == config_hash(CONFIG.replace(seed=row["seed"]), OPTIONS, FORMATS)
        assert row["seconds"] > 0 and row["peak_rss_bytes"] > 10_000_000
        assert {f["path"] for f in row["files"]} == expected_files(row["name"])
        for entry in row["files"]:
            data = (out / entry["path"]).read_bytes()
            assert len(data) == entry["bytes"] and hashlib.sha256(data).hexdigest() == entry["sha256"]
            listed.add(entry["path"])
        # summary_fields() lists every field any island can have; switched-off stages (climate) add none.
        assert set(row["summary"]) <= set(summary_fields())
        assert {"n_cells", "land_fraction", "cells_ocean", "mean_elevation"} <= set(row["summary"])
    assert set(island_files(out)) == listed, "nothing published that the manifest does not list"
    assert not [p for p in out.iterdir() if p.name.startswith(".islandkit-staging-")]
    # The summary is computed from the island itself, and agrees with the region list's own.
    island = generate(CONFIG.replace(seed=7))
    row7 = rows[6]
    assert row7["summary"] == summary(island)
    regions = json.loads((out / "island_7.regions.json").read_text())["summary"]
    assert row7["summary"]["land_cells"] == regions["land_cells"]
    assert row7["summary"]["freshwater_cells"] == regions["freshwater_cells"]
    columns = ["cells_" + name.replace(" ", "_") for name in island.biome_names]
    assert [row7["summary"][k] for k in columns] == regions["biome_cells"]
    csv_lines = (out / SUMMARY_NAME).read_text().splitlines()
    assert len(csv_lines) == 21 and csv_lines[0].startswith("seed,name,status")
    assert csv_lines[7].startswith("7,island_7,ok,")
    # index.html: the csv's rows, each with the island's shaded map as its thumbnail; no html format, no links.
    index = (out / INDEX_NAME).read_text()
    assert index.count("<tr class=") == 20 and index.count('<img src=".islandkit-thumbs/island_') == 20
    assert 'src=".islandkit-thumbs/island_7.png"' in index and "<a href=" not in index
    assert (out / ".islandkit-thumbs" / "island_7.png").is_file()


def test_contact_sheet_without_png_renders_thumbnails_itself(tmp_path):
    out = tmp_path / "out"
    rows = run("1-3", ["json"], out, config=CONFIG, options=OPTIONS, workers=1, contact_sheet=True)
    assert all(r["status"] == "ok" for r in rows)
    assert (out / CONTACT_SHEET_NAME).stat().st_size > 1000
    assert not list(out.glob("island_*.png")), "the thumbnails are rendered aside, not published"
    # Each thumbnail is the island's shaded map (the preview format at 128 px), not the flat texture.
    from PIL import Image
    from exporters.preview import render_preview

    with Image.open(out / ".islandkit-thumbs" / "island_2.png") as thumb:
        pixels = np.asarray(thumb.convert("RGB"))
    expected, _ = render_preview(generate(CONFIG.replace(seed=2)), OPTIONS.replace(preview_size=128))
    assert np.abs(pixels.astype(int) - expected.astype(int)).max() <= 2


def test_contact_sheet_with_the_preview_format_has_label_free_thumbnails(tmp_path):
    """With the preview format asked for too, the thumbnails are still rendered at 128 px (a
    published 256 px preview, shrunk, would carry its legend as clutter)."""
    from PIL import Image
    from exporters.preview import render_preview

    out = tmp_path / "out"
    rows = run("1-2", ["preview"], out, config=CONFIG, options=OPTIONS.replace(preview_size=256), workers=1,
               contact_sheet=True)
    assert all(r["status"] == "ok" for r in rows)
    with Image.open(out / "island_1.preview.png") as big:
        assert "islandkit:legend" in big.text
    expected, text = render_preview(generate(CONFIG.replace(seed=1)), OPTIONS.replace(preview_size=128))
    assert "islandkit:legend" not in text
    with Image.open(out / ".islandkit-thumbs" / "island_1.png") as thumb:
        assert np.abs(np.asarray(thumb.convert("RGB")).astype(int) - expected.astype(int)).max() <= 2
    with Image.open(out / CONTACT_SHEET_NAME) as sheet:
        assert np.abs(np.asarray(sheet.convert("RGB"))[2:130, 2:130].astype(int) - expected.astype(int)).max() <= 2


# -- a real Dask cluster ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_cluster():
    with dask_cluster_on_localhost(workers=2) as address:
        yield address


def test_a_dask_cluster_writes_the_same_rows_and_bytes_as_the_local_pool(dask_cluster, local_run, tmp_path, capsys):
    out, rows = local_run
    remote = tmp_path / "remote"
    code = main(["batch", "--seeds", SEEDS, *SMALL, "--out", str(remote), "--scheduler", dask_cluster, "-q"])
    assert code == 0, capsys.readouterr().err
    assert stable(manifest_lines(remote)) == stable(rows)
    assert island_files(remote) == island_files(out)
    pids = {r["peak_rss_bytes"] for r in manifest_lines(remote)}
    assert all(isinstance(p, int) and p > 10_000_000 for p in pids)


# -- faults ---------------------------------------------------------------------------------------------------


def test_a_dying_worker_is_retried_alone_and_only_it_is_charged(tmp_path, monkeypatch):
    monkeypatch.setenv("ISLANDKIT_BATCH_CRASH_ONCE_SEEDS", "4")
    monkeypatch.setenv("ISLANDKIT_BATCH_CRASH_SEEDS", "6")
    out = tmp_path / "out"
    code = main(["batch", "--seeds", "1-8", *SMALL, "--out", str(out), "--workers", "2", "-q"])
    assert code == 1
    rows = {r["seed"]: r for r in manifest_lines(out)}
    assert rows[4]["status"] == "ok" and rows[4]["attempts"] == 2, "died once, then finished"
    assert rows[6]["status"] == "failed" and rows[6]["attempts"] == 2 and "died" in rows[6]["error"]
    assert all(rows[s]["status"] == "ok" and rows[s]["attempts"] == 1 for s in (1, 2, 3, 5, 7, 8))
    assert len(rows) == 8


def test_kill_9_of_the_whole_batch_then_a_rerun_finishes_it(local_run, tmp_path):
    reference, ref_rows = local_run
    out = tmp_path / "out"
    proc = batch_process("--seeds", "1-12", *SMALL, "--out", str(out), "--workers", "2", "-q",
                         env={"ISLANDKIT_BATCH_DELAY_SECONDS": "0.4"})
    wait_for_rows(out, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    assert group_gone(proc.pid), "no worker is left running"
    assert len(manifest_lines(out)) < 12
    assert run("1-12", FORMATS, out, config=CONFIG, options=OPTIONS, workers=2)
    lines = manifest_lines(out)
    assert [r["seed"] for r in lines] == list(range(1, 13)) and all(r["status"] == "ok" for r in lines)
    expected = {k: v for k, v in island_files(reference).items() if int(k.split("_")[1].split(".")[0]) <= 12}
    assert island_files(out) == expected, "every file whole, and the same bytes as an uninterrupted run"
    assert not [p for p in out.iterdir() if p.name.startswith(".islandkit-staging-")]


def test_ctrl_c_stops_the_batch_with_130_and_a_consistent_manifest(tmp_path):
    out = tmp_path / "out"
    proc = batch_process("--seeds", "1-40", *SMALL, "--out", str(out), "--workers", "2",
                         env={"ISLANDKIT_BATCH_DELAY_SECONDS": "0.4"})
    wait_for_rows(out, 2, proc)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground group gets it
    start = time.monotonic()
    code = proc.wait(timeout=30)
    assert code == 130 and time.monotonic() - start < 6
    err = proc.stderr.read()
    assert "interrupted" in err and "Traceback" not in err
    assert group_gone(proc.pid, timeout=5)
    lines = manifest_lines(out)  # every line valid JSON
    assert 2 <= len(lines) < 40 and len({r["seed"] for r in lines}) == len(lines)
    for row in lines:
        for entry in row["files"]:
            assert hashlib.sha256((out / entry["path"]).read_bytes()).hexdigest() == entry["sha256"]
    assert not [p for p in out.iterdir() if p.name.startswith(".islandkit-staging-")]


# -- bad input ------------------------------------------------------------------------------------------------

BAD = [
    (["--seeds", ""], "empty"),
    (["--seeds", "5-1"], "reversed"),
    (["--seeds", "abc"], "not a seed"),
    (["--seeds", "1,,2"], "empty item"),
    (["--seeds=-3"], "negative"),
    (["--seeds", "9007199254740992"], "largest seed"),
    (["--seeds", "0-10000000"], "at most 10,000,000"),
    (["--seeds", "0-5000000", "--seeds", "6000000-11000000"], "at most 10,000,000"),
    ([], "no seeds"),
    (["--seed", "3"], "--seeds"),
    (["--seeds", "1-3", "--keep", "nope=0:1"], "fields: n_cells, land_fraction"),
    (["--seeds", "1-3", "--keep", "land_fraction=abc:1"], "not a number"),
    (["--seeds", "1-3", "--keep", "land_fraction=0.6:0.3"], "reversed"),
    (["--seeds", "1-3", "--keep", "land_fraction"], "FIELD=LO:HI"),
    (["--seeds", "1-3", "--keep", "land_fraction=0.3"], "LO:HI"),
    (["--seeds", "1-3", "--name-template", "island"], "{seed}"),
    (["--seeds", "1-3", "--name-template", "a/{seed}"], "'/'"),
    (["--seeds", "1-3", "--name-template", ".{seed}"], "leading '.'"),
    (["--seeds", "1-3", "--name-template", "{seed.real}"], "not allowed"),
    (["--seeds", "1-3", "--name-template", "{seed}{other}"], "not allowed"),
    (["--seeds", "1-3", "--name-template", "x" * 245 + "{seed}"], "255"),
    # Fits the untiled files, not NAME_x15_y15.masks0.png: refused before any island, as export does.
    (["--seeds", "1-3", "--tiles", "16", "--name-template", "x" * 236 + "{seed}"], "255"),
    (["--seeds", "1-3", "--workers", "0"], "--workers"),
    (["--seeds", "1-3", "--retries", "-1"], "--retries"),
    (["--seeds", "1-3", "--format", "nope"], "unknown format"),
    (["--seeds", "1-3", "--texture-size", "7"], "texture_size"),
    (["--seeds", "1-3", "--cells", "3"], "cells"),
    (["--seeds-file", "MISSING"], "cannot read"),
    (["--seeds-file", "BADFILE"], "line 2"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a)[:40] or "no-seeds" for a, _ in BAD])
def test_bad_input_is_refused_with_one_line_and_exit_2_before_any_work(args, message, tmp_path, capsys):
    out = tmp_path / "out"
    (tmp_path / "bad.txt").write_text("1-3\n7,x9\n")
    args = [str(tmp_path / "missing.txt") if a == "MISSING" else str(tmp_path / "bad.txt") if a == "BADFILE" else a
            for a in args]
    start = time.perf_counter()
    code = main(["batch", *SMALL, "--out", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("islandkit: error:") and message in err, err
    assert not out.exists(), "nothing written"
    assert time.perf_counter() - start < 5


def test_an_output_path_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["batch", "--seeds", "1-3", *SMALL, "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"] and target.read_text() == "x"


def test_scheduler_without_dask_says_what_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    out = tmp_path / "out"
    assert main(["batch", "--seeds", "1-3", *SMALL, "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install "islandkit[dask]"' in err
    assert not out.exists()


def test_an_unreachable_scheduler_fails_fast_with_one_line_and_writes_nothing(tmp_path, capsys):
    pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'islandkit[dask]')")
    out = tmp_path / "out"
    start = time.monotonic()
    code = main(["batch", "--seeds", "1-3", *SMALL, "--out", str(out), "--scheduler",
                 f"tcp://127.0.0.1:{free_port()}", "--scheduler-timeout", "2"])
    assert code == 1 and time.monotonic() - start < 12
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot reach the Dask scheduler" in err, err
    assert not out.exists()


_FAULTS = """
import resource, numpy as np
from islandkit.batch import _undo_frozen_mmap_threshold

def faults():  # page faults of 50 texture-sized arrays made and dropped
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        # Just under 4 MiB: from 4 MiB numpy asks for transparent huge pages, and whether it gets them
        # (2 faults an array) depends on where mmap happened to place it, not on malloc.
        a = np.ones((1 << 19) - 4096)
        small = np.ones(10)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

frozen = faults()
_undo_frozen_mmap_threshold()
faults()
print(frozen, faults())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.confstr("CS_GNU_LIBC_VERSION"),
                    reason="glibc's malloc thresholds only")
def test_workers_started_like_dasks_reuse_memory_for_big_arrays():
    # Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which freezes glibc's mmap
    # threshold: every 4 MiB array then costs ~1000 fresh zeroed pages. An island task undoes that.
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    env.pop("MALLOC_MMAP_THRESHOLD_", None)
    out = subprocess.run([sys.executable, "-c", _FAULTS], env=env, capture_output=True, text=True, check=True)
    frozen, tuned = map(int, out.stdout.split())
    assert frozen > 50 * 500  # the cost the worker is spared: each array faulted in anew
    assert tuned < 1000
