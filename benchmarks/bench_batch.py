"""Islands per minute of ``islandkit batch``: 1 and 2 local workers and a local Dask cluster of 2 workers, one run.

    python benchmarks/bench_batch.py                  # 20 islands of 5000 cells, png + json + gltf, each engine
    python benchmarks/bench_batch.py --islands 40
    python benchmarks/bench_batch.py --big            # also 1000 islands on 2 local workers, then the rerun

Every engine writes the same islands (default export options: 2048 px texture, 1025 px
heightmap) into a fresh temporary folder; the figure is islands over the wall time of
``islandkit.batch.run`` (pool or client start-up included, the Dask cluster's own start-up not).
Peak memory is each worker process's peak RSS (``getrusage`` in the worker), the largest per worker.
The Dask cluster (``dask scheduler`` + two ``dask worker --nworkers 1 --nthreads 1``) is started by
this script on free local ports and stopped at the end. ``--big`` adds a 1000-island run and its
rerun, which skips every island after checking the sha256 of its files.
"""
from __future__ import annotations

import argparse
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from islandkit import IslandConfig, __version__  # noqa: E402
from islandkit.batch import run  # noqa: E402

FORMATS = ["png", "json", "gltf"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class DaskCluster:
    """A scheduler and two single-threaded workers on this machine, as separate processes."""

    def __init__(self, workers: int = 2) -> None:
        import distributed

        port = free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        common = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
        self.procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                        "--port", str(port), "--no-dashboard"], **common)]
        for _ in range(workers):
            self.procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", self.address,
                                                "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                                                "--host", "127.0.0.1"], **common))
        client = distributed.Client(self.address, timeout=60)
        try:
            client.wait_for_workers(workers, timeout=120)
        finally:
            client.close()

    def close(self) -> None:
        for proc in reversed(self.procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in reversed(self.procs):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


def measure(label: str, seeds: str, n: int, config: IslandConfig, out: Path, **kwargs) -> dict:
    start = time.perf_counter()
    rows = run(seeds, FORMATS, out, config=config, **kwargs)
    elapsed = time.perf_counter() - start
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"{label}: {len(bad)} islands failed, e.g. {bad[0]['error']}")
    per_worker: dict[str, int] = defaultdict(int)
    for row in rows:
        if row.get("worker") and row.get("peak_rss_bytes"):
            per_worker[row["worker"]] = max(per_worker[row["worker"]], row["peak_rss_bytes"])
    island_seconds = sorted(r["seconds"] for r in rows)
    result = {"label": label, "islands": n, "seconds": elapsed, "per_minute": n / elapsed * 60,
              "median_island_s": island_seconds[len(island_seconds) // 2],
              "peaks_mb": sorted(v / 2**20 for v in per_worker.values()),
              "bytes": sum(f["bytes"] for r in rows for f in r["files"])}
    peaks = ", ".join(f"{p:.0f}" for p in result["peaks_mb"]) or "-"
    print(f"{label:<34} {n:>5} islands {elapsed:8.1f} s {result['per_minute']:8.1f} islands/min  "
          f"median island {result['median_island_s']:.2f} s  peak RSS per worker (MB): {peaks}", flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--islands", type=int, default=20, help="islands per engine (default 20)")
    parser.add_argument("--cells", type=int, default=5000, help="cells per island (default 5000)")
    parser.add_argument("--big", action="store_true", help="also 1000 islands on 2 local workers, and the rerun")
    parser.add_argument("--no-dask", action="store_true", help="leave out the Dask cluster")
    parser.add_argument("--forkserver", action="store_true", help="also 2 local workers with the forkserver start method")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 4 islands of 1000 cells, no Dask, no big run")
    args = parser.parse_args()
    if args.quick:
        args.islands, args.cells, args.no_dask, args.big, args.forkserver = 4, 1000, True, False, False

    config = IslandConfig().replace(cells=args.cells)
    n = args.islands
    seeds = f"1-{n}"
    print(f"islandkit {__version__}, Python {platform.python_version()}, {os.cpu_count()} CPUs; "
          f"{args.cells} cells, formats {' + '.join(FORMATS)}, default export options", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        tmp = Path(tmp)
        measure("local, 1 worker (spawn)", seeds, n, config, tmp / "w1", workers=1)
        measure("local, 2 workers (spawn)", seeds, n, config, tmp / "w2", workers=2)
        rerun(tmp / "w2", seeds, n, config)
        if args.forkserver:
            measure("local, 2 workers (forkserver)", seeds, n, config, tmp / "w2f", workers=2,
                    start_method="forkserver")
        if not args.no_dask:
            try:
                cluster = DaskCluster(2)
            except ImportError:
                print("dask: not installed (pip install 'islandkit[dask]'); skipped")
            else:
                try:
                    measure("dask, 2 workers x 1 thread", seeds, n, config, tmp / "dask",
                            scheduler=cluster.address)
                finally:
                    cluster.close()
        if args.big:
            out = tmp / "big"
            measure("local, 2 workers, 1000 islands", "1-1000", 1000, config, out, workers=2)
            rerun(out, "1-1000", 1000, config)


def rerun(out: Path, seeds: str, n: int, config: IslandConfig) -> None:
    """The same batch again: every island is skipped after its files' sha256 are checked."""
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    start = time.perf_counter()
    rows = run(seeds, FORMATS, out, config=config, workers=2)
    elapsed = time.perf_counter() - start
    after = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    assert all(r["status"] == "ok" for r in rows) and after == before, "a rerun rewrites nothing"
    files = sum(len(r["files"]) for r in rows)
    size = sum(f["bytes"] for r in rows for f in r["files"])
    print(f"{'rerun, all up to date':<34} {n:>5} islands {elapsed:8.1f} s   verified {files} files, "
          f"{size / 2**20:.0f} MB by sha256, nothing rewritten", flush=True)


if __name__ == "__main__":
    main()
