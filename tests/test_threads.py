"""Threads inside one island: all cores for a single export, the worker's share in a batch, same bytes either way."""
from __future__ import annotations

import threading

import pytest

from islandkit import IslandConfig, generate
from islandkit.formats import export_many
from islandkit.threads import THREADS_ENV, island_executor, island_threads, limit_threads


def test_an_export_may_use_every_core_unless_told_otherwise(monkeypatch):
    monkeypatch.delenv(THREADS_ENV, raising=False)
    monkeypatch.setattr("os.cpu_count", lambda: 6)
    assert island_threads() == 6
    monkeypatch.setenv(THREADS_ENV, "3")
    assert island_threads() == 3
    for nonsense in ("0", "-2", "many", ""):
        monkeypatch.setenv(THREADS_ENV, nonsense)
        assert island_threads() == 6


def test_a_limit_holds_inside_its_block_only_and_in_its_own_thread(monkeypatch):
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    monkeypatch.delenv(THREADS_ENV, raising=False)
    seen = {}
    with limit_threads(1):
        assert island_threads() == 1
        # Another thread (a second island in a Dask worker, say) keeps its own setting.
        t = threading.Thread(target=lambda: seen.setdefault("other", island_threads()))
        t.start()
        t.join()
        with limit_threads(0):  # never below one thread
            assert island_threads() == 1
    assert seen["other"] == 4
    assert island_threads() == 4


def test_one_thread_means_no_second_thread():
    caller = threading.get_ident()
    with limit_threads(1), island_executor(max_workers=2) as pool:
        assert pool.submit(threading.get_ident).result() == caller
        failed = pool.submit(lambda: 1 / 0)
        with pytest.raises(ZeroDivisionError):
            failed.result()
    with limit_threads(2), island_executor(max_workers=2) as pool:
        assert pool.submit(threading.get_ident).result() != caller


def test_the_files_do_not_depend_on_the_threads(tmp_path):
    island = generate(IslandConfig().replace(seed=5, cells=800, lloyd_iterations=1))
    written = {}
    for threads in (1, 2):
        with limit_threads(threads):
            paths = export_many(island, ["png"], tmp_path / str(threads), "isle")
        written[threads] = {p.name: p.read_bytes() for p in paths}
    assert written[1].keys() == written[2].keys() and len(written[1]) >= 3
    assert written[1] == written[2]
