"""LOD tiles and the navigation mesh: the whole export with and without ``--lods 2 --navmesh``, time and peak memory.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_lod_navmesh.py [--repeat 3] [--cells 100000] [--million] [--quick]

Each case is one ``islandkit export -f gltf -f usd --preset large --cells N --tiles 4 -q`` process
(generation included: the job a user waits for), run plain and with ``--lods 2 --navmesh``; printed
are the medians of ``--repeat`` wall times, the peak RSS of the child (``os.wait4``'s rusage) and
the ratio of the two jobs. ``--million`` adds 1,000,000 cells. ``--quick``: 5000 cells, once.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXTRA = ("--lods", "2", "--navmesh")


def run(cells: int, extra: tuple[str, ...]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MiB) of one export process."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "islandkit", "export", "-f", "gltf", "-f", "usd", "--preset", "large",
               "--cells", str(cells), "--tiles", "4", "--out", out, "-q", *extra]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        err = proc.stderr.read().decode() if proc.stderr else ""
        if os.waitstatus_to_exitcode(status) != 0:
            raise SystemExit(f"{' '.join(cmd)} failed: {err.strip()[-500:]}")
        files = sorted(p.name for p in Path(out).rglob("*") if p.is_file())
        if extra and not any(name.endswith(".walkable.png") for name in files):
            raise SystemExit("the navmesh job wrote no walkable.png")
    return wall, usage.ru_maxrss / 1024.0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cells", type=int, default=100_000)
    parser.add_argument("--million", action="store_true")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    sizes = [5000] if args.quick else [args.cells] + ([1_000_000] if args.million else [])
    repeat = 1 if args.quick else args.repeat
    print(f"{'cells':>9} {'job':<28} {'median s':>9} {'peak MiB':>9}")
    for cells in sizes:
        results = {}
        for label, extra in (("--tiles 4", ()), ("--tiles 4 --lods 2 --navmesh", EXTRA)):
            runs = [run(cells, extra) for _ in range(repeat)]
            wall = statistics.median(r[0] for r in runs)
            rss = max(r[1] for r in runs)
            results[label] = wall
            print(f"{cells:>9} {label:<28} {wall:>9.2f} {rss:>9.0f}")
        plain, full = results.values()
        print(f"{cells:>9} {'ratio':<28} {full / plain:>9.2f}")


if __name__ == "__main__":
    main()
