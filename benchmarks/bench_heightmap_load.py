"""Times the heightmap grid (LinearNDInterpolator vs exporters.trigrid) on a quiet machine and beside CPU-bound load.

Usage (from the repository root)::

    python benchmarks/bench_heightmap_load.py [--runs 20] [--size 1025] [--cells 5000] [--burners 1]

Every run is a fresh Python process (``python -c``) that generates a ``--cells`` island, then times
only ``heightmap_metres(island, size, options)`` -- the old interpolation (Delaunay +
LinearNDInterpolator, as islandkit did before) or the new one (:func:`exporters.heightmap.heightmap_metres`,
Delaunay + the numpy rasteriser) -- and prints the seconds. Runs alternate old / new. The
"loaded" condition starts ``--burners`` Python busy loops first and stops them afterwards.

The children get the BLAS thread settings of an ordinary run: OPENBLAS_NUM_THREADS,
OMP_NUM_THREADS and MKL_NUM_THREADS are removed from their environment (unless
``--keep-thread-env``). A run that takes longer than ``--timeout`` seconds is stopped and counted
as ``--timeout`` seconds (the table says how many were). Prints min / median / max per variant and
condition, and max / min, the spread the new path is meant to keep under 2 under load.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import time
import numpy as np
import islandkit
from exporters import ExportOptions, heightmap
island = islandkit.generate(seed={seed}, cells={cells})
options = ExportOptions(heightmap_size={size})
if {old}:  # the heightmap as islandkit computed it before: scipy's LinearNDInterpolator
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import Delaunay

    def linear_nd(tri, values, xs, ys):
        gx, gy = np.meshgrid(xs, ys)
        return LinearNDInterpolator(tri, values)(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)

    heightmap.linear_on_delaunay = linear_nd
start, cpu = time.perf_counter(), time.process_time()
grid = heightmap.heightmap_metres(island, {size}, options)
print(time.perf_counter() - start, time.process_time() - cpu)
"""

VARIANTS = {"old": True, "new": False}


def child_env(keep_thread_env: bool) -> dict[str, str]:
    env = dict(os.environ)
    if not keep_thread_env:
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env.pop(name, None)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def one_run(variant: str, args, env) -> tuple[float, float, bool]:
    """Wall and CPU seconds (all threads) of one heightmap in a fresh process; whether it timed out."""
    code = CHILD.format(old=VARIANTS[variant], seed=args.seed, cells=args.cells, size=args.size)
    try:
        done = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True,
                              text=True, timeout=args.timeout, check=True)
    except subprocess.TimeoutExpired:
        return float(args.timeout), float("nan"), True
    wall, cpu = map(float, done.stdout.strip().splitlines()[-1].split())
    return wall, cpu, False


def start_burners(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def stop_burners(burners: list[subprocess.Popen]) -> None:
    for p in burners:
        p.terminate()
    for p in burners:
        p.wait()


def run_condition(name: str, args, env) -> dict[str, tuple[list[float], int]]:
    times = {v: [] for v in VARIANTS}
    cpus = {v: [] for v in VARIANTS}
    timeouts = {v: 0 for v in VARIANTS}
    start = time.perf_counter()
    for i in range(args.runs):
        for variant in VARIANTS:
            seconds, cpu, timed_out = one_run(variant, args, env)
            times[variant].append(seconds)
            cpus[variant].append(cpu)
            timeouts[variant] += timed_out
        print(f"  {name} run {i + 1}/{args.runs}: "
              + ", ".join(f"{v} {times[v][-1]:.3f} s (cpu {cpus[v][-1]:.3f} s)" for v in VARIANTS), flush=True)
    print(f"  ({name}: {time.perf_counter() - start:.0f} s)", flush=True)
    return {v: (times[v], cpus[v], timeouts[v]) for v in VARIANTS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="runs per variant and condition")
    parser.add_argument("--size", type=int, default=1025, help="heightmap side, 2**k + 1")
    parser.add_argument("--cells", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--burners", type=int, default=1, help="CPU-bound busy loops in the loaded condition")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds before a run is stopped")
    parser.add_argument("--skip-quiet", action="store_true")
    parser.add_argument("--keep-thread-env", action="store_true",
                        help="pass OPENBLAS_NUM_THREADS etc. through to the runs")
    parser.add_argument("--speed", action="store_true", help="time linear_on_triangles alone (see above)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: 3 runs each, a 257 px heightmap")
    args = parser.parse_args()
    if args.quick:
        args.runs, args.size, args.cells = 3, 257, 1000
    if args.speed:
        speed(args)
        return
    env = child_env(args.keep_thread_env)

    print(f"heightmap {args.size} x {args.size}, island of {args.cells} cells, {args.runs} runs each, "
          f"{os.cpu_count()} CPUs, load average at start {os.getloadavg()[0]:.2f}")
    print("BLAS thread env of the runs: " + ", ".join(
        f"{k}={env.get(k, 'unset')}" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")))
    results = {}
    if not args.skip_quiet:
        results["quiet"] = run_condition("quiet", args, env)
    burners = start_burners(args.burners)
    try:
        time.sleep(0.5)
        results[f"loaded ({args.burners} busy loop{'s' if args.burners != 1 else ''})"] = run_condition(
            "loaded", args, env)
    finally:
        stop_burners(burners)

    print()
    print(f"{'condition':<26} {'variant':<8} {'n':>3} {'min s':>8} {'median s':>9} {'max s':>8} "
          f"{'max/min':>8} {'cpu med s':>9} {'timeouts':>8}")
    for condition, by_variant in results.items():
        for variant, (times, cpus, timeouts) in by_variant.items():
            print(f"{condition:<26} {variant:<8} {len(times):>3} {min(times):>8.3f} "
                  f"{statistics.median(times):>9.3f} {max(times):>8.3f} {max(times) / min(times):>8.2f} "
                  f"{statistics.median(cpus):>9.3f} {timeouts:>8}")


def speed(args) -> None:
    import tracemalloc

    sys.path.insert(0, str(ROOT))  # this checkout's packages, not an installed islandkit

    import numpy as np
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import Delaunay
    from threadpoolctl import threadpool_limits

    import islandkit
    from exporters import ExportOptions, heightmap, trigrid

    island = islandkit.generate(seed=args.seed, cells=5000)
    points, values, _, canvas = heightmap.heightmap_points(island, ExportOptions())
    rng = np.random.default_rng(0)
    big = np.vstack([rng.uniform(0.0, canvas, size=(1_000_000 - 4, 2)),
                     [[0.0, 0.0], [canvas, 0.0], [0.0, canvas], [canvas, canvas]]])
    sets = {"5000-cell island (+ mirrors)": (points, values), "1,000,000 random sites": (big, rng.normal(size=len(big)))}
    for label, (pts, vals) in sets.items():
        start = time.perf_counter()
        tri = Delaunay(pts)
        print(f"{label}: {len(pts)} points, {len(tri.simplices)} triangles (Delaunay {time.perf_counter() - start:.2f} s)")
        for size in (1025, 4097):
            axis = heightmap.heightmap_axis(canvas, size)
            times = []
            for _ in range(3 if size == 1025 else 2):
                start = time.perf_counter()
                grid = trigrid.linear_on_triangles(tri.points, vals, tri.simplices, axis, axis)
                times.append(time.perf_counter() - start)
            del grid
            tracemalloc.start()
            grid = trigrid.linear_on_triangles(tri.points, vals, tri.simplices, axis, axis)
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            line = (f"  {size} x {size}: linear_on_triangles min {min(times):.3f} s (runs: "
                    + ", ".join(f"{t:.3f}" for t in times) + f"), peak traced {peak / 2**20:.0f} MB "
                    f"(output {grid.nbytes / 2**20:.0f} MB)")
            if size == 1025:
                gx, gy = np.meshgrid(axis, axis)
                start = time.perf_counter()
                with threadpool_limits(limits=1):
                    ref = LinearNDInterpolator(tri, vals)(gx, gy)
                line += f"; LinearNDInterpolator (1 thread, fresh) {time.perf_counter() - start:.3f} s"
                line += f", max |diff| {np.nanmax(np.abs(grid - ref)):.2g}"
                del ref, gx, gy
            print(line, flush=True)
            del grid


if __name__ == "__main__":
    main()
