"""``islandkit batch`` without process pools: the scheduler over a fake in-process engine, the seed language, the manifest.

:class:`FakeEngine` implements :class:`islandkit.batch.Engine`: a task's result is computed when it
is submitted (a small text file per island, a summary made up from the seed), and handed back in
an order the test picks. A script per seed makes an attempt ``ok``, ``raise`` (the island fails)
or ``die`` (its worker dies: on a pool-like engine every island in flight dies with it and
``submit`` raises ``PoolBroken`` until ``restart``, as a ProcessPoolExecutor does). The real pools
and a real Dask cluster are tests/test_batch.py's.
"""
from __future__ import annotations

import ast
import io
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from islandkit import IslandConfig
from islandkit.batch import (MANIFEST_NAME, SUMMARY_NAME, BatchUsageError, Engine, PoolBroken, Scheduler, Seeds,
                             WorkerDied, parse_keep, parse_seeds, read_manifest)
from islandkit.batch import runner
from islandkit.batch.errors import THUMBS_DIR, _one_line
from islandkit.batch.manifest import _file_record, _Manifest, _write_atomic
from islandkit.batch.names import _kept, name_function
from islandkit.batch.scheduler import Display
from islandkit.batch.seeds import _as_seeds
from islandkit.cli import main
from islandkit.formats import get_format
from islandkit.options import ExportOptions

REPO = Path(__file__).resolve().parents[1]
CONFIG = IslandConfig().replace(cells=200, lloyd_iterations=2)
OPTIONS = ExportOptions(texture_size=64, heightmap_size=33)
FORMATS = ["png", "json"]
VOLATILE = ("seconds", "peak_rss_bytes", "worker")


# -- the fake engine -----------------------------------------------------------------------------------


class Handle:
    """One submitted task: its result (or the death it causes) is known from the start."""

    def __init__(self, number: int, task: dict, outcome: str) -> None:
        self.number, self.task, self.outcome = number, task, outcome
        self.result: dict | None = None
        self.lost = False  # died with its pool

    def __repr__(self) -> str:
        return f"Handle(#{self.number}, seed {self.task['seed']}, attempt {self.task['attempt']}, {self.outcome})"


def land_fraction(seed: int) -> float:
    return (seed * 37 % 100) / 100


def fake_island(task: dict) -> dict:
    """What ``_work`` returns for an island that runs: a file ``NAME.txt`` whose bytes depend on the
    config, a made-up summary, ``--keep`` judged by the real rule."""
    out, name, seed = Path(task["out"]), task["name"], task["seed"]
    summary = {"n_cells": task["config"].to_dict()["sites"]["cells"], "land_fraction": land_fraction(seed)}
    result = {"seed": seed, "name": name, "status": "ok", "error": None, "reason": None, "summary": summary,
              "files": [], "thumbnail": None, "seconds": 0.001, "peak_rss_bytes": 1, "worker": "fake:1"}
    reason = _kept(summary, task["keep"])
    if reason is not None:
        result.update(status="skipped", reason=reason)
        return result
    path = out / f"{name}.txt"
    path.write_text(json.dumps({"config": task["config"].to_dict(), "formats": task["formats"]}, sort_keys=True))
    result["files"] = [_file_record(out, path)]
    if task["thumbnail"]:
        result["thumbnail"] = tiny_png(seed)
    return result


def tiny_png(seed: int) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (8, 8), (seed % 256, 100, 50)).save(buf, format="PNG")
    return buf.getvalue()


class FakeEngine:
    """An in-process :class:`~islandkit.batch.Engine`.

    ``script``: seed -> outcome of each attempt (``"ok"``, ``"raise"``, ``"die"``; the last repeats).
    ``order``: which done handle ``wait`` reports first: ``"fifo"``, ``"lifo"`` or a ``random.Random``.
    ``report_all``: on a death, ``wait`` reports every island in flight (as a broken pool does) or
    only the killer (the rest are then found by ``salvage``).
    ``breaks_on_death``: pool-like (True) or cluster-like (False: a death is its island's alone).
    ``broken_at_submit``: how many times ``submit`` raises PoolBroken first (a worker died idle).
    """

    island_threads = 1

    def __init__(self, script: dict | None = None, capacity: int = 3, order="fifo", report_all: bool = True,
                 breaks_on_death: bool = True, broken_at_submit: int = 0) -> None:
        self.script = script or {}
        self.capacity = capacity
        self.order = order
        self.report_all = report_all
        self.breaks_on_death = breaks_on_death
        self.broken_at_submit = broken_at_submit
        self.pending: list[Handle] = []
        self.submitted: list[tuple[int, int, int]] = []  # (seed, attempt, islands already in flight)
        self.broken = False
        self.restarts = 0
        self.closed = None
        self._count = 0

    def submit(self, task: dict) -> Handle:
        if self.broken_at_submit:
            self.broken_at_submit -= 1
            raise PoolBroken()
        if self.broken:
            raise PoolBroken()
        steps = self.script.get(task["seed"], ["ok"])
        outcome = steps[min(task["attempt"], len(steps)) - 1]
        handle = Handle(self._count, task, outcome)
        self._count += 1
        if outcome == "ok":
            handle.result = fake_island(task)
        elif outcome == "raise":
            handle.result = {"seed": task["seed"], "name": task["name"], "status": "failed",
                             "error": _one_line(RuntimeError(f"scripted failure\n  of seed {task['seed']}")),
                             "reason": None, "summary": None, "files": [], "thumbnail": None, "seconds": 0.001,
                             "peak_rss_bytes": 1, "worker": "fake:1"}
        self.submitted.append((task["seed"], task["attempt"], len(self.pending)))
        self.pending.append(handle)
        return handle

    def wait(self, handles, timeout: float) -> list:
        handles = [h for h in handles if h in self.pending]
        assert handles, "the scheduler waits on nothing"
        if self.order == "fifo":
            first = min(handles, key=lambda h: h.number)
        elif self.order == "lifo":
            first = max(handles, key=lambda h: h.number)
        else:
            first = self.order.choice(sorted(handles, key=lambda h: h.number))
        if first.outcome == "die" and self.breaks_on_death:
            self.broken = True
            for other in self.pending:
                other.lost = other is not first
            done = sorted(self.pending, key=lambda h: h.number) if self.report_all else [first]
        else:
            done = [first]
        for h in done:
            self.pending.remove(h)
        return done

    def outcome(self, handle: Handle) -> dict:
        if handle.outcome == "die" or handle.lost:
            raise WorkerDied("the worker process died (exit code 70) while running this island: fake")
        return dict(handle.result)

    def salvage(self, handle: Handle) -> dict | None:
        self.pending.remove(handle)
        return None  # lost with the pool

    def restart(self) -> None:
        assert not self.pending or all(h.lost for h in self.pending)
        self.pending.clear()
        self.broken = False
        self.restarts += 1

    def close(self, kill: bool = False) -> None:
        self.closed = kill

    def finish(self) -> None:
        pass


def batch(out: Path, engine: FakeEngine, seeds="1-8", *, config=CONFIG, keep=(), retries=1, thumbs=False,
          formats=FORMATS) -> dict[tuple[int, str], dict]:
    """One batch over ``engine`` the way :func:`islandkit.batch.run` drives it; returns the manifest rows."""
    out.mkdir(parents=True, exist_ok=True)
    manifest = _Manifest(out)
    display = Display(0, quiet=True, verbose=False)
    finished = False
    try:
        Scheduler(engine, manifest, display, _as_seeds(seeds, ()), name_function("island_{seed}"), config, OPTIONS,
                  list(formats), parse_keep(keep), retries, out, thumbs).run()
        finished = True
    finally:
        manifest.close(compact=finished)
    batch.display = display
    return manifest.rows


def stable(rows) -> list[dict]:
    rows = [rows[key] for key in sorted(rows)] if isinstance(rows, dict) else rows
    return [{k: v for k, v in row.items() if k not in VOLATILE} for row in rows]


def lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / MANIFEST_NAME).read_text().splitlines()]


def files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name.startswith("island_")}


def by_seed(rows) -> dict[int, dict]:
    return {seed: row for (seed, _), row in rows.items()}


def test_the_fake_and_both_real_engines_have_what_the_protocol_names():
    from islandkit.batch import DaskEngine, LocalEngine

    members = ("submit", "wait", "outcome", "salvage", "restart", "close", "finish")
    assert isinstance(FakeEngine(), Engine)
    for cls in (LocalEngine, DaskEngine):
        assert all(callable(getattr(cls, m, None)) for m in members), cls
        assert isinstance(cls.breaks_on_death, bool)
    assert LocalEngine.breaks_on_death and not DaskEngine.breaks_on_death


# -- retries and failures ----------------------------------------------------------------------------------


@pytest.mark.parametrize("retries", [0, 1, 3])
def test_an_island_that_fails_is_retried_then_recorded_failed_with_a_one_line_error(tmp_path, retries):
    engine = FakeEngine({3: ["raise"]})
    rows = by_seed(batch(tmp_path, engine, retries=retries))
    assert rows[3]["status"] == "failed" and rows[3]["attempts"] == retries + 1
    assert rows[3]["error"] == "RuntimeError: scripted failure of seed 3"
    assert rows[3]["files"] == [] and not list(tmp_path.glob("island_3.*"))
    assert all(rows[s]["status"] == "ok" and rows[s]["attempts"] == 1 for s in rows if s != 3)
    assert [a for s, a, _ in engine.submitted if s == 3] == list(range(1, retries + 2))
    assert batch.display.counts == {"ok": 7, "failed": 1, "skipped": 0, "up to date": 0}


def test_an_island_that_fails_once_is_ok_on_its_retry(tmp_path):
    rows = by_seed(batch(tmp_path, FakeEngine({5: ["raise", "ok"]})))
    assert rows[5]["status"] == "ok" and rows[5]["attempts"] == 2 and rows[5]["error"] is None


@pytest.mark.parametrize("report_all", [True, False], ids=["pool-reports-all", "pool-reports-killer"])
@pytest.mark.parametrize("order", ["fifo", "lifo"])
def test_a_dead_worker_with_several_in_flight_reruns_them_one_at_a_time_and_charges_only_the_killer(
        tmp_path, report_all, order):
    engine = FakeEngine({4: ["die", "ok"], 6: ["die"]}, capacity=3, order=order, report_all=report_all)
    rows = by_seed(batch(tmp_path, engine))
    assert rows[4]["status"] == "ok" and rows[4]["attempts"] == 2, "died once, then finished"
    assert rows[6]["status"] == "failed" and rows[6]["attempts"] == 2
    assert rows[6]["error"].startswith("the worker process died") and "\n" not in rows[6]["error"]
    assert all(rows[s]["status"] == "ok" and rows[s]["attempts"] == 1 for s in (1, 2, 3, 5, 7, 8))
    assert engine.restarts >= 2
    # Whatever was in flight at a death ran again alone: some seed ran twice at attempt 1, with
    # nothing else in flight the second time.
    attempt1 = [(s, busy) for s, a, busy in engine.submitted if a == 1]
    rerun = {s for s, _ in attempt1 if [x for x, _ in attempt1].count(s) > 1}
    assert rerun - {4, 6}, "others were in flight when the workers died"
    for seed in rerun:
        assert [busy for s, busy in attempt1 if s == seed][-1] == 0
    assert all(busy == 0 for s, a, busy in engine.submitted if a == 2), "retries after a death run alone too"


def test_a_death_on_an_engine_that_reschedules_lost_work_is_charged_to_its_island_only(tmp_path):
    engine = FakeEngine({6: ["die"]}, capacity=3, breaks_on_death=False)
    rows = by_seed(batch(tmp_path, engine))
    assert rows[6]["status"] == "failed" and rows[6]["attempts"] == 2 and "died" in rows[6]["error"]
    assert all(rows[s]["status"] == "ok" and rows[s]["attempts"] == 1 for s in rows if s != 6)
    assert engine.restarts == 0 and len(engine.submitted) == 9, "nothing rerun but the dead island's retry"


def test_a_pool_that_broke_while_idle_is_restarted_and_nobody_is_charged(tmp_path):
    engine = FakeEngine(capacity=2, broken_at_submit=2)
    rows = by_seed(batch(tmp_path, engine, seeds="1-4"))
    assert engine.restarts == 2
    assert [(r["status"], r["attempts"]) for r in rows.values()] == [("ok", 1)] * 4


def test_an_interrupted_batch_keeps_the_rows_it_finished_and_stops_its_engine(tmp_path, monkeypatch):
    engine = FakeEngine(capacity=2)
    real_wait = engine.wait
    calls = []

    def wait(handles, timeout):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real_wait(handles, timeout)

    engine.wait = wait
    with pytest.raises(KeyboardInterrupt):
        batch(tmp_path, engine)
    assert [r["seed"] for r in lines(tmp_path)] == [1, 2, 3]
    assert read_manifest(tmp_path).keys() == {(s, f"island_{s}") for s in (1, 2, 3)}


# -- order independence ------------------------------------------------------------------------------------


def test_results_do_not_depend_on_the_order_islands_finish_in(tmp_path):
    script = {3: ["raise"], 4: ["die", "ok"], 7: ["raise", "ok"], 9: ["die"]}
    runs = []
    orders = ["fifo", "lifo", *(random.Random(k) for k in range(4))]
    for index, order in enumerate(orders):
        for capacity in (1, 4):
            out = tmp_path / f"run{index}-{capacity}"
            rows = batch(out, FakeEngine(script, capacity=capacity, order=order), seeds="1-12")
            runs.append((stable(lines(out)), files(out), stable(rows)))
    first = runs[0]
    assert [r["seed"] for r in first[0]] == list(range(1, 13))
    assert {r["seed"]: (r["status"], r["attempts"]) for r in first[0]} == {
        **{s: ("ok", 1) for s in range(1, 13)}, 3: ("failed", 2), 4: ("ok", 2), 7: ("ok", 2), 9: ("failed", 2)}
    for other in runs[1:]:
        assert other == first


# -- resume ------------------------------------------------------------------------------------------------


def test_resume_skips_ok_rows_whose_files_still_hash_the_same_and_reruns_the_rest(tmp_path):
    out = tmp_path / "out"
    first = batch(out, FakeEngine({5: ["raise"]}), seeds="1-6")
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}

    again = FakeEngine()
    assert stable(batch(out, again, seeds="1-6")) != stable(first), "the failed island ran again"
    assert [s for s, _, _ in again.submitted] == [5], "only the failed island"
    assert batch.display.counts == {"ok": 1, "failed": 0, "skipped": 0, "up to date": 5}
    after = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert all(after[n] == t for n, t in before.items() if n.startswith("island_"))

    idle = FakeEngine()
    rows = batch(out, idle, seeds="1-6")
    assert idle.submitted == [] and (out / MANIFEST_NAME).stat().st_mtime_ns == after[MANIFEST_NAME]

    (out / "island_3.txt").write_text("changed")  # same island, other bytes
    (out / "island_4.txt").unlink()  # gone
    redo = FakeEngine()
    fixed = batch(out, redo, seeds="1-7")
    assert sorted(s for s, _, _ in redo.submitted) == [3, 4, 7], "changed, missing and new islands only"
    assert stable(fixed)[:6] == stable(rows) and (out / "island_3.txt").read_text() != "changed"

    # A changed setting changes every island's config hash: all run again, one row each.
    changed = FakeEngine()
    rows = batch(out, changed, seeds="1-7", config=CONFIG.replace(cells=240))
    assert len(changed.submitted) == 7 and all(r["summary"]["n_cells"] == 240 for r in rows.values())
    assert len(lines(out)) == 7


def test_resume_redoes_an_ok_island_whose_thumbnail_went_missing(tmp_path):
    out = tmp_path / "out"
    batch(out, FakeEngine(), seeds="1-3", thumbs=True, formats=["json"])
    assert sorted(p.name for p in (out / THUMBS_DIR).iterdir()) == [f"island_{s}.png" for s in (1, 2, 3)]
    (out / THUMBS_DIR / "island_2.png").unlink()
    again = FakeEngine()
    batch(out, again, seeds="1-3", thumbs=True, formats=["json"])
    assert [s for s, _, _ in again.submitted] == [2] and (out / THUMBS_DIR / "island_2.png").is_file()


# -- keep -----------------------------------------------------------------------------------------------------


def test_keep_skips_islands_outside_the_range_and_a_rerun_judges_them_from_their_summary(tmp_path):
    out = tmp_path / "out"
    rule = ["land_fraction=0.4:"]
    rows = by_seed(batch(out, FakeEngine(), seeds="1-10", keep=rule))
    for seed, row in rows.items():
        if land_fraction(seed) >= 0.4:
            assert row["status"] == "ok" and (out / f"island_{seed}.txt").exists()
        else:
            assert row["status"] == "skipped" and row["files"] == [] and not list(out.glob(f"island_{seed}.*"))
            assert row["reason"] == f"land_fraction = {land_fraction(seed)!r} is outside --keep land_fraction=0.4:"
    kept = {s for s in rows if land_fraction(s) >= 0.4}
    assert 0 < len(kept) < 10

    same = FakeEngine()
    batch(out, same, seeds="1-10", keep=rule)
    assert same.submitted == [], "skipped islands are judged from their recorded summary"

    wider = FakeEngine()
    rows = by_seed(batch(out, wider, seeds="1-10", keep=["land_fraction=0.2:"]))
    assert {s for s, _, _ in wider.submitted} == {s for s in range(1, 11) if 0.2 <= land_fraction(s) < 0.4}
    assert {s for s, r in rows.items() if r["status"] == "ok"} == {s for s in range(1, 11) if land_fraction(s) >= 0.2}


# -- run() and the command line over the fake engine --------------------------------------------------------


SMALL = ["--cells", "200", "--lloyd", "2", "--texture-size", "64", "--heightmap-size", "33", "-f", "png", "-f", "json"]


@pytest.fixture
def fake_pool(monkeypatch):
    """``run`` builds a FakeEngine where it would start a local pool; the test sets its script."""
    made = []
    settings = {"script": {}}

    class Pool(FakeEngine):
        def __init__(self, workers: int, start_method: str) -> None:
            super().__init__(settings["script"], capacity=workers)
            made.append(self)

    monkeypatch.setattr(runner, "LocalEngine", Pool)
    settings["made"] = made
    return settings


def test_the_command_reports_a_failed_island_exits_1_and_a_rerun_redoes_only_it(tmp_path, capsys, fake_pool):
    out = tmp_path / "out"
    fake_pool["script"] = {3: ["raise"]}
    assert main(["batch", "--seeds", "1-5", *SMALL, "--out", str(out), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "islandkit: batch: 4 ok, 1 failed, 0 skipped, 0 already done; 5 islands in" in err and "islands/min" in err
    rows = {r["seed"]: r for r in lines(out)}
    assert rows[3]["status"] == "failed" and rows[3]["attempts"] == 2 and "\n" not in rows[3]["error"]
    csv_lines = (out / SUMMARY_NAME).read_text().splitlines()
    assert csv_lines[0] == "seed,name,status,error,reason,seconds,peak_rss_bytes,files,n_cells,land_fraction"
    assert csv_lines[3].startswith("3,island_3,failed,RuntimeError: scripted failure of seed 3,,")
    assert csv_lines[1] == "1,island_1,ok,,,0.001,1,1,200,0.37"

    fake_pool["script"] = {}
    assert main(["batch", "--seeds", "1-5", *SMALL, "--out", str(out), "--workers", "2", "-v"]) == 0
    err = capsys.readouterr().err
    assert [s for s, _, _ in fake_pool["made"][-1].submitted] == [3]
    assert "islandkit: seed 3 island_3: ok in 0.00 s (1 files)" in err
    assert "1 ok, 0 failed, 0 skipped, 4 already done" in err
    assert [r["status"] for r in lines(out)] == ["ok"] * 5


def test_the_command_with_keep_records_skipped_islands(tmp_path, capsys, fake_pool):
    out = tmp_path / "out"
    assert main(["batch", "--seeds", "1-6", *SMALL, "--out", str(out), "--keep", "land_fraction=0.4:",
                 "--keep", "n_cells=:100000", "-q"]) == 0
    assert capsys.readouterr().err == ""
    statuses = {r["seed"]: r["status"] for r in lines(out)}
    assert statuses == {s: "ok" if land_fraction(s) >= 0.4 else "skipped" for s in range(1, 7)}


# -- the manifest ------------------------------------------------------------------------------------------


def row(seed: int, name: str | None = None, **extra) -> dict:
    return {"seed": seed, "name": name or f"island_{seed}", "status": "ok", "files": [], "summary": None, **extra}


def dump(row: dict) -> str:
    return json.dumps(row)


BROKEN_LINES = [
    '{"seed": 1e999, "name": "island_1", "status": "ok"}',
    '{"seed": -1e999, "name": "island_1", "status": "ok"}',
    'NaN',
    'Infinity',
    '{"seed": NaN, "name": "island_1", "status": "ok"}',
    '{"seed": 1, "name": "island_1", "status": "ok", "summary": {"land_fraction": NaN}}',
    '{"seed": 1, "name": "island_1", "status": "ok", "seconds": 1e999}',
    '{"seed": 1, "name": "island_1", "status": "ok", "seconds": -Infinity}',
    '{"seed": 1, "name": "island_1", "sta',  # a crash mid-append
    '[1, "island_1"]',
    '"island_1"',
    '{"seed": "1", "name": "island_1", "status": "ok"}',
    '{"seed": true, "name": "island_1", "status": "ok"}',
    '{"seed": 1.0, "name": "island_1", "status": "ok"}',
    '{"seed": 1, "name": 1, "status": "ok"}',
    '{"seed": 1, "name": "island_1"}',
    '{"seed": 1, "name": "island_1", "status": "ok", "files": 3}',
    '{"seed": 1, "name": "island_1", "status": "ok", "summary": [1]}',
    '[' * 100_000,
    '\udcff',
]


@pytest.mark.parametrize("line", BROKEN_LINES, ids=[b[:40] for b in BROKEN_LINES])
def test_broken_manifest_lines_are_ignored_and_dropped_on_compaction(tmp_path, line):
    good = row(1, status="failed")
    data = (dump(good) + "\n").encode() + line.encode("utf-8", "surrogateescape") + b"\n" + \
        (dump(row(2)) + "\n").encode()
    (tmp_path / MANIFEST_NAME).write_bytes(data)
    assert read_manifest(tmp_path) == {(1, "island_1"): good, (2, "island_2"): row(2)}
    manifest = _Manifest(tmp_path)  # compacts on open
    manifest.close(compact=True)
    assert (tmp_path / MANIFEST_NAME).read_text().splitlines() == [
        json.dumps(good, separators=(",", ":")), json.dumps(row(2), separators=(",", ":"))]


def test_the_last_row_of_an_island_wins_and_compaction_sorts_and_dedups(tmp_path):
    path = tmp_path / MANIFEST_NAME
    path.write_text("\n".join(dump(r) for r in [row(3), row(1, status="failed"), row(2), row(1), row(3, "other"),
                                                 row(2, status="skipped")]) + "\n\n")
    rows = read_manifest(tmp_path)
    assert list(rows) == [(3, "island_3"), (1, "island_1"), (3, "other"), (2, "island_2")], "last place too"
    assert rows[(1, "island_1")]["status"] == "ok" and rows[(2, "island_2")]["status"] == "skipped"
    (tmp_path / f".{MANIFEST_NAME}.abc.tmp").write_text("half")
    (tmp_path / f".{SUMMARY_NAME}.abc.tmp").write_text("half")
    manifest = _Manifest(tmp_path)
    assert not list(tmp_path.glob(".*.tmp")), "leftovers of a killed rewrite are removed"
    assert [(r["seed"], r["name"]) for r in lines(tmp_path)] == [(1, "island_1"), (2, "island_2"), (3, "island_3"),
                                                                  (3, "other")]
    manifest.append(row(1, status="failed"))
    assert lines(tmp_path)[-1]["status"] == "failed" and len(lines(tmp_path)) == 5, "appended, not yet compacted"
    manifest.close(compact=True)
    assert len(lines(tmp_path)) == 4 and lines(tmp_path)[0]["status"] == "failed"


def test_an_unchanged_manifest_is_not_rewritten_and_a_missing_one_is_not_created_empty(tmp_path):
    manifest = _Manifest(tmp_path)
    manifest.close(compact=True)
    assert (tmp_path / MANIFEST_NAME).read_bytes() == b""  # the append handle creates it
    assert read_manifest(tmp_path / "nowhere") == {}
    assert _write_atomic(tmp_path / "x", b"data") and not _write_atomic(tmp_path / "x", b"data")


# -- the seed language ----------------------------------------------------------------------------------------


def test_seed_lists_merge_ranges_repeats_and_files(tmp_path):
    f = tmp_path / "seeds.txt"
    f.write_text("# picked\n7, 9\n100-102  4\n")
    seeds = parse_seeds(["1-5", "3,7"], [f])
    assert list(seeds) == [1, 2, 3, 4, 5, 7, 9, 100, 101, 102]
    assert seeds.intervals == ((1, 5), (7, 7), (9, 9), (100, 102)) and repr(seeds) == "Seeds(1-5,7,9,100-102)"
    assert len(parse_seeds(["0-9999999"])) == 10_000_000  # the limit itself is fine, and costs nothing
    assert 5 in seeds and 6 not in seeds and "5" not in seeds
    assert Seeds([(1, 3), (4, 6), (10, 12), (11, 20)]).intervals == ((1, 6), (10, 20)), "adjacent ranges merge"


def test_run_takes_seeds_as_text_ints_ranges_and_seed_sets(tmp_path):
    f = tmp_path / "more.txt"
    f.write_text("50\n")
    assert list(_as_seeds("3-5", ())) == [3, 4, 5]
    assert list(_as_seeds([9, "1-2", 9], ())) == [1, 2, 9]
    assert list(_as_seeds(range(4, 7), ())) == [4, 5, 6]
    assert list(_as_seeds(Seeds([(1, 2)]), [f])) == [1, 2, 50]
    for bad, message in [(range(3, 3), "empty range"), ([True], "must be an integer"), ([1.5], "must be an integer"),
                         (range(-2, 3), "negative"), (None, "no seeds")]:
        with pytest.raises(BatchUsageError, match=message):
            _as_seeds(bad, ())


@pytest.mark.parametrize("specs, message", [
    ([""], "empty; give seeds"), (["1,,2"], "empty item between commas"), (["5-1"], "write 1-5"),
    (["x"], "not a seed or a range"), (["-3"], "negative"), (["1- 3"], "not a seed"),
    (["9007199254740992"], "largest seed 9007199254740991"), (["0-5000000", "5000001-10000000"], "at most 10,000,000"),
    ([3], "must be text"), ([], "no seeds"),
])
def test_bad_seed_specs_say_what_is_wrong(specs, message):
    with pytest.raises(BatchUsageError, match=message):
        parse_seeds(specs)


def test_bad_seed_files_say_which_file_and_line(tmp_path):
    (tmp_path / "bad.txt").write_text("1-3\n# fine\n7,x9\n")
    (tmp_path / "empty.txt").write_text("# nothing\n\n")
    (tmp_path / "latin.txt").write_bytes(b"1\n\xe9\n")
    for name, message in [("bad.txt", "line 3: 'x9' is not a seed"), ("empty.txt", "holds no seed"),
                          ("latin.txt", "not UTF-8 text at byte 2"), ("missing.txt", "cannot read it"),
                          (".", "is a folder")]:
        with pytest.raises(BatchUsageError, match=message):
            parse_seeds((), [tmp_path / name])


# -- the worker, in this process -----------------------------------------------------------------------------


def task(tmp_path: Path, seed: int, **extra) -> dict:
    return {"seed": seed, "name": f"island_{seed}", "config": CONFIG.replace(seed=seed), "formats": ["json"],
            "options": OPTIONS, "out": str(tmp_path), "keep": (), "attempt": 1, "thumbnail": False, "threads": 1,
            **extra}


def test_the_worker_reports_a_failing_island_in_one_line_and_never_raises(tmp_path, monkeypatch):
    from islandkit.batch.worker import _work

    monkeypatch.setenv("ISLANDKIT_BATCH_FAIL_SEEDS", "3, 5")
    result = _work(task(tmp_path, 3))
    assert result["status"] == "failed" and result["files"] == [] and result["summary"] is None
    assert result["error"] == "RuntimeError: test failure hook (ISLANDKIT_BATCH_FAIL_SEEDS) for seed 3"
    assert result["seconds"] >= 0 and result["worker"].endswith(f":{os.getpid()}")


def test_the_worker_skips_an_island_outside_keep_and_publishes_one_inside(tmp_path):
    from islandkit.batch.worker import _work

    skipped = _work(task(tmp_path, 7, keep=parse_keep(["land_fraction=2:"])))
    assert skipped["status"] == "skipped" and skipped["files"] == [] and not list(tmp_path.iterdir())
    assert skipped["reason"].startswith("land_fraction = ") and "outside --keep land_fraction=2:" in skipped["reason"]
    kept = _work(task(tmp_path, 7, keep=parse_keep(["land_fraction=0:1"]), thumbnail=True))
    assert kept["status"] == "ok" and kept["summary"] == skipped["summary"]
    assert {f["path"] for f in kept["files"]} == {f"island_7{suffix}" for suffix in get_format("json").suffixes}
    assert kept["thumbnail"][:8] == b"\x89PNG\r\n\x1a\n"


# -- imports -----------------------------------------------------------------------------------------------


def _top_level_imports(path: Path) -> set[str]:
    """The modules a file imports when it is imported: module-level statements (not in functions, not
    under ``if TYPE_CHECKING``), with relative names resolved inside islandkit.batch."""
    found = set()

    def visit(body):
        for node in body:
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = ["islandkit", "batch"][:3 - node.level]
                    base = ".".join([*anchor, base] if base else anchor)
                found.add(base)
                found.update(f"{base}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.If):
                if not (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"):
                    visit(node.body)
                visit(node.orelse)
            elif isinstance(node, (ast.Try, ast.With)):
                visit(node.body)
                for handler in getattr(node, "handlers", []):
                    visit(handler.body)

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    return found


def test_the_batch_package_imports_neither_numpy_nor_the_pipeline_at_import_time():
    # Nothing heavy at the top level of islandkit.batch's own modules (the next test checks the
    # whole import in a fresh interpreter).
    heavy = ("numpy", "scipy", "PIL", "tqdm", "distributed", "threadpoolctl", "islandkit.pipeline",
             "islandkit.formats", "islandkit.summary", "islandkit.stages")
    modules = sorted((REPO / "islandkit" / "batch").glob("*.py"))
    assert {p.stem for p in modules} >= {"__init__", "errors", "seeds", "names", "manifest", "worker", "engines",
                                         "scheduler", "outputs", "cli", "runner"}
    offenders = {p.name: sorted(m for m in _top_level_imports(p) if m.split(".")[0] in heavy or m in heavy
                                or any(m.startswith(h + ".") for h in heavy))
                 for p in modules}
    assert {k: v for k, v in offenders.items() if v} == {}
    for p in modules:
        assert ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))), f"{p.name} says what it computes"


def test_import_islandkit_batch_imports_no_numpy():
    # ``import islandkit`` imports its pipeline on first use (islandkit/__init__.py), so the batch
    # package as a whole can promise no numpy, scipy or stage until an island runs.
    code = ("import islandkit.batch, sys; "
            "print(*[m for m in ('numpy', 'scipy', 'PIL', 'islandkit.stages') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.stdout.strip() == ""


def test_the_old_import_paths_still_work():
    import islandkit.batch as batch_package
    from islandkit.batch import (CONTACT_SHEET_NAME, MANIFEST_NAME, SUMMARY_NAME,  # noqa: F401
                                 _undo_frozen_mmap_threshold, add_arguments, cli_run, config_hash, parse_seeds,
                                 read_manifest, run)

    assert callable(run) and callable(_undo_frozen_mmap_threshold) and callable(add_arguments)

    assert set(batch_package.__all__) >= {"run", "Seeds", "parse_seeds", "parse_keep", "name_function", "config_hash",
                                          "read_manifest", "BatchUsageError", "BatchError", "MAX_SEEDS",
                                          "MANIFEST_NAME", "SUMMARY_NAME", "CONTACT_SHEET_NAME"}
    assert all(hasattr(batch_package, name) for name in batch_package.__all__)


# -- the closing outputs ------------------------------------------------------------------------------------


def test_the_contact_sheet_shows_every_ok_island_and_nothing_else(tmp_path):
    from PIL import Image

    from islandkit.batch import CONTACT_SHEET_NAME
    from islandkit.batch.outputs import _write_contact_sheet

    folder = tmp_path / THUMBS_DIR
    folder.mkdir(exist_ok=True)
    rows = []
    for seed in range(1, 7):
        (folder / f"island_{seed}.png").write_bytes(tiny_png(seed))
        rows.append(row(seed, status="failed" if seed == 4 else "ok"))
    _write_contact_sheet(tmp_path, rows)
    with Image.open(tmp_path / CONTACT_SHEET_NAME) as sheet:
        assert sheet.size == (3 * 132, 2 * 146), "5 ok islands: 3 columns, 2 lines of 128 px thumbnails"
    (tmp_path / CONTACT_SHEET_NAME).unlink()
    _write_contact_sheet(tmp_path, [row(1, status="failed")])
    assert not (tmp_path / CONTACT_SHEET_NAME).exists(), "no ok island, no sheet"


def test_the_package_is_listed_for_the_wheel():
    import tomllib

    from setuptools import find_packages

    include = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]["include"]
    found = set(find_packages(where=str(REPO), include=include))
    assert {"islandkit", "islandkit.batch", "exporters", "exporters.mesh"} <= found
    assert not {p for p in found if p.split(".")[0] not in ("islandkit", "exporters")}  # no tests or docs
