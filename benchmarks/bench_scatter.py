"""Times the scatter placements and the scatter format, against scipy.stats.qmc.PoissonDisk, and their peak memory.

Usage (from the repository root)::

    python benchmarks/bench_scatter.py [--repeat 3] [--cells 5000,100000,1000000] [--quick]

For each island (generated once, ``--preset large`` beyond 5000 cells: a hex lattice with 2 Lloyd
steps; the placements do not depend on how relaxed it is) prints the median (and min) wall time of

- the placements alone (:func:`exporters.scatterpoints.scatter_points`, default species, default
  1024 px raster),
- the whole ``scatter`` format (CSV, JSON, masks, glb),

and the count of placements, plus the Python heap's peak during one placement run
(``tracemalloc``; numpy's arrays are counted). Then one Poisson-disc pattern of 1.5 m spacing over a
150 m square (a meadow's grass, about 6,000 points), by :func:`exporters.scatterpoints.poisson_disc` and by
``scipy.stats.qmc.PoissonDisk`` (Bridson's algorithm, a Python loop per point; ``--quick`` uses a 60 m square). On a shared
machine the numbers move with other load; read the minimum next to the median.
"""
from __future__ import annotations

import argparse
import math
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

import islandkit
from exporters import ExportOptions, scatter
from exporters.scatterpoints import poisson_disc, scatter_points


def timed(func, repeat: int) -> tuple[str, object]:
    times, cpu, result = [], [], None
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = func()
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return (f"median {np.median(times):.3f} s (min {min(times):.3f} s, n={repeat}; "
            f"process CPU median {np.median(cpu):.3f} s)"), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cells", default="5000,100000,1000000", help="comma list of island sizes")
    parser.add_argument("--quick", action="store_true", help="a smoke run: once, 2000 cells, a small square")
    args = parser.parse_args()
    sizes = [int(c) for c in args.cells.split(",")]
    side = 150.0
    if args.quick:
        args.repeat, sizes, side = 1, [2000], 60.0
    options = ExportOptions()
    for cells in sizes:
        start = time.perf_counter()
        isl = islandkit.generate(cells=cells, **({"sampling": "hex", "lloyd": 2} if cells > 5000 else {}))
        print(f"{cells} cells: island generated in {time.perf_counter() - start:.1f} s")
        text, placements = timed(lambda: scatter_points(isl, options), args.repeat)
        print(f"  placements ({len(placements)}):", text)
        tracemalloc.start()
        scatter_points(isl, options)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"  placements, peak traced memory: {peak / 2**20:.0f} MiB")
        with tempfile.TemporaryDirectory() as folder:
            text, _ = timed(lambda: scatter.write(isl, Path(folder), "bench", options), args.repeat)
            print("  scatter format (csv, json, masks, glb):", text)
    r = 1.5
    cell = r / math.sqrt(2)
    n = int(side / cell)
    text, points = timed(lambda: poisson_disc(np.ones((n, n), bool), cell, np.random.default_rng(1)), args.repeat)
    print(f"poisson_disc, r = {r} m over {side:.0f} m square ({len(points)} points):", text)
    from scipy.stats import qmc

    engine = lambda: qmc.PoissonDisk(2, radius=r / side, seed=1).fill_space()  # noqa: E731
    text, points = timed(engine, 1)
    print(f"scipy.stats.qmc.PoissonDisk, same ({len(points)} points):", text)


if __name__ == "__main__":
    main()
