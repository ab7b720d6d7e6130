"""Times islandkit.generate against the seed report's pipeline, measured in the same run.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_generate.py [--repeat 3] [--sizes 1000 5000 20000] [--large 100000]
                                        [--baseline ../shared/baseline/seed_reference.py]
                                        [--natural 100000] [--natural-million]

For every size it prints the median wall time of islandkit.generate (50 Lloyd iterations) and of
the seed pipeline's generation (Lloyd + attributes) and whole run (+ its PNG), their ratios, and
islandkit's Lloyd time divided by (iterations x one scipy Delaunay of the same final sites): the
floor any exact Lloyd step built on scipy pays. ``--large`` times one generate at that size in a
child process and reports its peak RSS.

``--natural N`` times ``generate`` with ``--preset natural`` (relief, erosion, climate) against
the reference preset at N cells, alternated in the same run (each in a child process, medians of
``--repeat``), with the natural stages' seconds; ``--natural-million`` times one 1,000,000-cell
generate with the ``large`` preset's sites and the natural stages (``--preset large`` then
``natural``), in a child process, with its per-stage seconds and peak RSS. ``--sizes`` with no
value and ``--large 0`` skip the other parts.

``--landscape N ...`` (default 5000 100000) times, at each size, one landscape-model step of
islandkit (depressions filled and routed, drainage area, implicit stream power: what one step of
the transient landscape model does before its diffusion) beside one fastscapelib step on the same graph
(``TriMesh`` of the sites' Delaunay triangulation, ``SingleFlowRouter`` + ``MSTSinkResolver``,
``accumulate``, ``SPLEroder.erode``), medians of several in the same run, and ``generate`` with
``--preset uplift`` (shapes, the steady-state landscape, climate and rivers in metres) against
the reference preset at that size (child processes, alternated). ``--uplift-million`` times one
1,000,000-cell generate of ``--preset large`` then ``uplift`` with its peak RSS. ``--quick`` is ``--sizes --large 0 --repeat 1`` with the landscape part at the
sizes up to 20,000 only (under a minute).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay

import islandkit

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_BASELINE = ROOT.parent / "shared" / "baseline" / "seed_reference.py"


def load_baseline(path: Path):
    spec = importlib.util.spec_from_file_location("seed_reference", path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def time_baseline(seed_ref, n: int, iterations: int) -> tuple[float, float]:
    """(generation seconds, whole-run seconds) of the seed pipeline, as its main() runs it."""
    random.seed(1)
    t0 = time.perf_counter()
    pts = np.array([[random.randint(0, seed_ref.SIZE), random.randint(0, seed_ref.SIZE)] for _ in range(n)], float)
    vor = seed_ref.lloyd_relaxation(pts, iterations)
    land, elev, moist, _ = seed_ref.assign_attributes(vor.points)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        seed_ref.plot_coloured_voronoi(vor, land, elev, moist, os.path.join(tmp, "seed.png"))
    t2 = time.perf_counter()
    return t1 - t0, t2 - t0


def time_islandkit(n: int, iterations: int) -> tuple[float, float, float]:
    """(generate seconds, Lloyd seconds, Delaunay floor seconds for the same sites)."""
    t0 = time.perf_counter()
    island = islandkit.generate(seed=1, cells=n, lloyd=iterations)
    total = time.perf_counter() - t0
    sites = np.array(island.sites)
    floor = []
    for _ in range(5):
        s = time.perf_counter()
        Delaunay(sites)
        floor.append(time.perf_counter() - s)
    return total, island.stage_seconds["lloyd"], iterations * statistics.median(floor)


_LARGE_CHILD = """
import json, resource, sys, time, islandkit
n, it = int(sys.argv[1]), int(sys.argv[2])
t = time.perf_counter()
island = islandkit.generate(seed=1, cells=n, lloyd=it)
total = time.perf_counter() - t
print(json.dumps({"seconds": total, "stages": dict(island.stage_seconds),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


_PRESET_CHILD = """
import json, resource, sys, time, islandkit
n, presets = int(sys.argv[1]), sys.argv[2].split("+")
config = islandkit.IslandConfig(seed=1).replace(cells=n)
for p in presets:
    config = config.with_preset(p)
t = time.perf_counter()
island = islandkit.generate(config)
total = time.perf_counter() - t
print(json.dumps({"seconds": total, "stages": dict(island.stage_seconds),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

NATURAL_STAGES = ("relief", "rainfall", "erosion", "temperature", "climate_moisture", "whittaker")


def time_presets(n: int, presets: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _PRESET_CHILD, str(n), presets],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def natural_stages(stages: dict) -> str:
    return ", ".join(f"{k} {v:.2f}" for k, v in stages.items() if any(k.startswith(s) for s in NATURAL_STAGES))


_LANDSCAPE_CHILD = """
import json, resource, sys, time, islandkit
n, presets = int(sys.argv[1]), sys.argv[2].split("+")  # "reference" too: the default is the uplift island
t = time.perf_counter()
config = islandkit.IslandConfig(seed=1)
for preset in presets:
    config = config.with_preset(preset)
island = islandkit.generate(config.replace(cells=n))
total = time.perf_counter() - t
print(json.dumps({"seconds": total, "landscape": island.stage_seconds["landscape"],
                  "stages": dict(island.stage_seconds),
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "report": island.products.get("landscape_report")}))
"""


def time_landscape_generate(n: int, mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _LANDSCAPE_CHILD, str(n), mode],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def time_model_steps(n: int, repeat: int = 7) -> dict:
    """Median seconds of one islandkit landscape step and one fastscapelib step on the same graph."""
    from islandkit import streampower as sp
    from islandkit.blas import single_blas_thread

    island = islandkit.generate(seed=1, cells=n, lloyd=5 if n > 20000 else 20)
    sites = np.array(island.sites)
    land = np.asarray(island.is_land)
    area = np.asarray(island.area)
    z = np.where(land, island.elevation * 150.0, 0.0)  # the seed's cone in metres
    cells = island.cells
    base = ~land | np.asarray(cells.is_border)
    rate = np.where(base, 1e-3, 0.0)
    k, m, dt = 3e-5, 0.45, 2e4

    def ours():
        g = sp.graph(sites, cells.neighbor_offsets, cells.neighbor_cells)
        dr = sp.route(z, g, base, area, land, cells.is_border, cells.neighbor_offsets, cells.neighbor_cells)
        return sp.stream_power_step(dr.surface, dr.receivers, dr.distance, dr.area, dr.stack, k, m, dt, rate)

    def median(f):
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            f()
            times.append(time.perf_counter() - t)
        return statistics.median(times)

    result = {"cells": n, "land": int(land.sum())}
    with single_blas_thread():
        g = sp.graph(sites, cells.neighbor_offsets, cells.neighbor_cells)
        result["ours_graph_built_each_step"] = median(ours)

        def ours_graph_kept():
            dr = sp.route(z, g, base, area, land, cells.is_border, cells.neighbor_offsets, cells.neighbor_cells)
            return sp.stream_power_step(dr.surface, dr.receivers, dr.distance, dr.area, dr.stack, k, m, dt, rate)

        result["ours"] = median(ours_graph_kept)
        try:
            import fastscapelib as fs
        except ImportError:
            return result
        tri = Delaunay(sites).simplices.astype(np.uint64)
        grid = fs.TriMesh(sites, tri, np.where(base, 1, 0).astype(np.uint8))
        graph = fs.FlowGraph(grid, [fs.SingleFlowRouter(), fs.MSTSinkResolver()])
        eroder = fs.SPLEroder(graph, k, m, 1.0, 1e-5)

        def theirs():
            uplifted = z + dt * rate
            graph.update_routes(uplifted)
            return uplifted - eroder.erode(uplifted, graph.accumulate(1.0), dt)

        result["fastscapelib"] = median(theirs)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 5000, 20000])
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--large", type=int, default=100_000, help="0 to skip")
    ap.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE)
    ap.add_argument("--natural", type=int, default=0, metavar="N",
                    help="also time --preset natural against reference at N cells (0: skip)")
    ap.add_argument("--natural-million", action="store_true",
                    help="also time one 1,000,000-cell generate with the large preset and the natural stages")
    ap.add_argument("--landscape", type=int, nargs="*", default=[5000, 100_000], metavar="N",
                    help="sizes of the landscape-step and landscape-generate timings (none: skip)")
    ap.add_argument("--uplift-million", action="store_true",
                    help="one 1,000,000-cell generate with the large preset's sites and the uplift preset")
    ap.add_argument("--quick", action="store_true", help="only the landscape part, one run each (under a minute)")
    args = ap.parse_args()
    if args.quick:
        args.sizes, args.large, args.repeat = [], 0, 1
        args.landscape = [n for n in args.landscape if n <= 20000] or [5000]

    print(f"islandkit {islandkit.__version__}, numpy {np.__version__}, {os.cpu_count()} cpus, "
          f"{args.iterations} Lloyd iterations, medians of {args.repeat} runs")
    if args.sizes:
        seed_ref = load_baseline(args.baseline)
        header = (f"{'cells':>7} {'islandkit s':>11} {'seed gen s':>10} {'seed all s':>10} "
                  f"{'speedup gen':>11} {'speedup all':>11} {'lloyd s':>8} {'floor s':>8} {'lloyd/floor':>11}")
        print(header)
        for n in args.sizes:
            ours, lloyd, floor, base_gen, base_all = [], [], [], [], []
            for _ in range(args.repeat):
                t, l, f = time_islandkit(n, args.iterations)
                ours.append(t), lloyd.append(l), floor.append(f)
                g, a = time_baseline(seed_ref, n, args.iterations)
                base_gen.append(g), base_all.append(a)
            m = statistics.median
            print(f"{n:>7} {m(ours):>11.3f} {m(base_gen):>10.3f} {m(base_all):>10.3f} "
                  f"{m(base_gen) / m(ours):>10.1f}x {m(base_all) / m(ours):>10.1f}x "
                  f"{m(lloyd):>8.3f} {m(floor):>8.3f} {m(lloyd) / m(floor):>11.2f}", flush=True)
    if args.large:
        out = subprocess.run([sys.executable, "-c", _LARGE_CHILD, str(args.large), str(args.iterations)],
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out)
        stages = ", ".join(f"{k} {v:.2f}" for k, v in r["stages"].items())
        print(f"{args.large} cells: generate {r['seconds']:.1f} s, peak RSS {r['peak_rss_mb']:.0f} MB ({stages})")
    if args.natural:
        runs: dict[str, list[dict]] = {"reference": [], "natural": []}
        for _ in range(args.repeat):
            for preset in runs:  # alternated, so both see the same machine
                runs[preset].append(time_presets(args.natural, preset))
        m = statistics.median
        ref, nat = (m(r["seconds"] for r in runs[p]) for p in ("reference", "natural"))
        mid = sorted(runs["natural"], key=lambda r: r["seconds"])[len(runs["natural"]) // 2]
        listed = {p: ", ".join(f"{r['seconds']:.2f}" for r in runs[p]) for p in runs}
        print(f"{args.natural} cells, generate: reference {ref:.2f} s (runs {listed['reference']}), "
              f"natural {nat:.2f} s (runs {listed['natural']}), natural / reference {nat / ref:.2f}x")
        print(f"  natural stages (median run): {natural_stages(mid['stages'])}; "
              f"lloyd {mid['stages'].get('lloyd', 0.0):.2f}")
    if args.landscape:
        print(f"{'cells':>7} {'land':>6} {'our step ms':>11} {'fsl step ms':>11} {'ours/fsl':>8} "
              f"{'ref gen s':>9} {'uplift gen s':>12} {'ratio':>6} {'stage s':>7} {'iters':>5} {'max dz m':>8}")
        for n in args.landscape:
            st = time_model_steps(n)
            runs: dict[str, list[dict]] = {"reference": [], "uplift": []}
            for _ in range(args.repeat):
                for mode in runs:  # alternated, so both see the same machine
                    runs[mode].append(time_landscape_generate(n, mode))
            m = statistics.median
            ref, up = (m(r["seconds"] for r in runs[p]) for p in ("reference", "uplift"))
            mid = sorted(runs["uplift"], key=lambda r: r["seconds"])[len(runs["uplift"]) // 2]
            fsl = st.get("fastscapelib", float("nan"))
            print(f"{n:>7} {st['land']:>6} {1e3 * st['ours']:>11.2f} {1e3 * fsl:>11.2f} {st['ours'] / fsl:>7.2f}x "
                  f"{ref:>9.2f} {up:>12.2f} {up / ref:>5.2f}x {mid['landscape']:>7.2f} "
                  f"{mid['report']['iterations']:>5} {mid['report']['max_change_m']:>8.3f}", flush=True)
    if args.uplift_million:
        r = time_landscape_generate(1_000_000, "large+uplift")
        stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items())
        print(f"1000000 cells, --preset large then uplift: generate {r['seconds']:.1f} s, peak RSS "
              f"{r['peak_rss_mb']:.0f} MB ({stages})", flush=True)
    if args.natural_million:
        r = time_presets(1_000_000, "large+natural")
        stages = ", ".join(f"{k} {v:.2f}" for k, v in r["stages"].items())
        print(f"1000000 cells, large preset + natural stages: generate {r['seconds']:.1f} s, "
              f"peak RSS {r['peak_rss_mb']:.0f} MB ({stages})")


if __name__ == "__main__":
    main()
