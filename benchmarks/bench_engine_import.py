"""Issue 21's speed target: one export with every engine-import option against the same export without them.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_engine_import.py [--cells 1000000] [--repeat 1] [--quick]

Each job is one ``islandkit export --preset large`` process (start-up and generation included),
timed as a whole, its peak RSS from ``os.wait4``:

- **plain**: ``-f png -f json -f gltf -f usd --tiles 4``;
- **engine**: the same plus ``-f scatter -f masks -f layers -f rivers --lods 2 --navmesh``.

The issue asks, at 1,000,000 cells, for the engine job under 2x the plain one and under 4 GB.
``--quick`` (what CI runs) does both jobs once at 5,000 cells.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

PLAIN = ["-f", "png", "-f", "json", "-f", "gltf", "-f", "usd", "--tiles", "4"]
ENGINE = [*PLAIN, "-f", "scatter", "-f", "masks", "-f", "layers", "-f", "rivers", "--lods", "2", "--navmesh"]


def run(args: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one ``islandkit export`` process."""
    out = tempfile.mkdtemp(prefix="bench_engine_")
    try:
        start = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "islandkit", "export", *args, "--out", out, "-q", "--force"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        err = proc.stderr.read().decode(errors="replace")
        proc.stderr.close()
        if os.waitstatus_to_exitcode(status) != 0:
            raise SystemExit(f"islandkit export {' '.join(args)} failed:\n{err[-2000:]}")
        return wall, usage.ru_maxrss / 1024.0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=1, help="alternating pairs (plain, engine)")
    ap.add_argument("--quick", action="store_true", help="one pair at 5,000 cells")
    args = ap.parse_args()
    cells, repeat = (5000, 1) if args.quick else (args.cells, args.repeat)
    common = ["--preset", "large", "--cells", str(cells)]
    plain, engine = [], []
    for _ in range(repeat):
        plain.append(run([*common, *PLAIN]))
        engine.append(run([*common, *ENGINE]))
    p = statistics.median(w for w, _ in plain)
    e = statistics.median(w for w, _ in engine)
    print(f"{cells} cells, --preset large, median of {repeat} alternating pair(s), load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"  plain  ({' '.join(PLAIN)}): {p:.1f} s, peak RSS {max(r for _, r in plain):.0f} MB")
    print(f"  engine (+ scatter masks layers rivers --lods 2 --navmesh): {e:.1f} s, peak RSS "
          f"{max(r for _, r in engine):.0f} MB")
    print(f"  ratio engine / plain: {e / p:.2f}x (target at 1,000,000 cells: under 2x and under 4096 MB)")


if __name__ == "__main__":
    main()
