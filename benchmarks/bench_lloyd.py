"""Times Lloyd relaxation with the repaired triangulation against a fresh Delaunay per step.

Usage (from the repository root)::

    python benchmarks/bench_lloyd.py [--sizes 1000 5000 20000 100000] [--iterations 50] [--repeat 3] [--quick]

For every size (uniform start, canvas 1500, seed 1) it prints the median total and per-iteration
time of ``lloyd_relax`` (``reuse=True``, the default) and of the reference (``reuse=False``), the
number of full rebuilds, the largest difference between the two results, and the "floor":
iterations x the median time of one plain ``scipy.spatial.Delaunay`` of the final sites.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.spatial import Delaunay

from islandkit import lloyd, sampling


def timed(fn, repeat):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000, 100000])
    parser.add_argument("--iterations", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one small size, few iterations, once (a smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.sizes, args.iterations, args.repeat = [1000], 10, 1
    size, it = 1500.0, args.iterations
    print(f"{'n':>7} {'new s':>8} {'ms/it':>7} {'rebuilds':>8} {'old s':>8} {'ms/it':>7} "
          f"{'floor s':>8} {'new/floor':>9} {'old/floor':>9} {'max|diff|':>10}")
    for n in args.sizes:
        sites = sampling.sample_uniform(n, size, np.random.default_rng(1))
        t_new, (new, stats) = timed(lambda: lloyd.relax(sites, size, it, reuse=True), args.repeat)
        t_old, (old, _) = timed(lambda: lloyd.relax(sites, size, it, reuse=False), args.repeat)
        floor = it * statistics.median(timed(lambda: Delaunay(new), 1)[0] for _ in range(5))
        print(f"{n:>7} {t_new:8.3f} {1e3 * t_new / it:7.2f} {sum(stats.rebuilds):>8} {t_old:8.3f} "
              f"{1e3 * t_old / it:7.2f} {floor:8.3f} {t_new / floor:9.2f} {t_old / floor:9.2f} "
              f"{np.abs(new - old).max():10.2e}")
        print(f"        rebuild steps: {[i for i, r in enumerate(stats.rebuilds) if r]}, "
              f"flips per step (last 5): {list(stats.flips[-5:])}", flush=True)


if __name__ == "__main__":
    main()
