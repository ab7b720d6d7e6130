"""The whole job, generate + every exporter (``--format all``), timed per stage, against the seed pipeline.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_export.py [--repeat 3] [--million] [--baseline ../shared/baseline/seed_reference.py]

Each run is a child process, so its peak RSS is its own. Printed:

1. the seed pipeline (50 Lloyd iterations) at 5000 and 20,000 cells: generation + its one PNG,
   against islandkit's whole job with the default settings, medians of ``--repeat`` runs;
2. islandkit's default pipeline (uniform sites, 50 Lloyd steps) at 5000, 20,000 and 100,000 cells
   and the ``large`` preset (jittered hexagonal sites, 2 Lloyd steps) at 5000, 100,000 and, with
   ``--million``, 1,000,000 cells: time per stage and per exporter, total, time per cell, peak RSS;
3. cell regularity (coefficient of variation of cell areas, share of six-sided cells) of both;
4. every file's size for the largest run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_generate import DEFAULT_BASELINE, load_baseline, time_baseline  # noqa: E402

_CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import numpy as np
import exporters, islandkit

n, preset, out = int(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
for fmt in exporters.available_formats():  # imports happen before the clock, as for the baseline
    exporters._FORMATS[fmt].load()
config = islandkit.IslandConfig().replace(cells=n).with_preset(preset)
stages, last = {}, [time.perf_counter()]

def progress(stage, done, total):
    if done >= total:
        now = time.perf_counter()
        stages[stage] = stages.get(stage, 0.0) + now - last[0]
        last[0] = now

start = time.perf_counter()
island = islandkit.generate(config, progress=progress)
paths = exporters.export_many(island, ["all"], out, "bench", progress=progress)
total = time.perf_counter() - start
area = island.area
print(json.dumps({
    "total": total, "stages": stages,
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "area_cv": float(area.std() / area.mean()),
    "six_sided": float((island.polygon_sizes == 6).mean()),
    "files": {str(p.relative_to(out)): p.stat().st_size for p in paths},
}))
"""


def run_job(n: int, preset: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-c", _CHILD, str(n), preset, tmp],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"benchmark child failed for {n} cells ({preset}):\n{done.stderr}")
        return json.loads(done.stdout)


def median_job(n: int, preset: str, repeat: int) -> dict:
    runs = [run_job(n, preset) for _ in range(repeat)]
    best = sorted(runs, key=lambda r: r["total"])[len(runs) // 2]  # the median run, whole
    best["total_median"] = statistics.median(r["total"] for r in runs)
    best["peak_rss_mb"] = max(r["peak_rss_mb"] for r in runs)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--million", action="store_true", help="also export 1,000,000 cells with the large preset")
    ap.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE)
    ap.add_argument("--compare-only", action="store_true", help="only the comparison with the seed pipeline")
    args = ap.parse_args()
    seed_ref = load_baseline(args.baseline)
    import islandkit

    print(f"islandkit {islandkit.__version__}, {os.cpu_count()} cpus, medians of {args.repeat} runs, "
          "whole job = generate + --format all with default export options")

    jobs: list[tuple[int, str]] = [(5000, "seed"), (20000, "seed"), (100000, "seed"),
                                   (5000, "large"), (100000, "large")]
    if args.million:
        jobs.append((1_000_000, "large"))
    if args.compare_only:
        jobs = [(5000, "seed"), (20000, "seed")]
    results = {}
    for n, preset in jobs:
        repeat = args.repeat if n <= 20000 else 1
        results[(n, preset)] = median_job(n, preset, repeat)

    print("\nagainst the seed pipeline (its generation + one PNG, 50 Lloyd iterations), same run:")
    print(f"{'cells':>8} {'seed s':>8} {'islandkit all s':>16} {'ratio':>7}")
    for n in (5000, 20000):
        base_runs = [time_baseline(seed_ref, n, 50)[1] for _ in range(args.repeat if n <= 5000 else 1)]
        base = statistics.median(base_runs)
        ours = results[(n, "seed")]["total_median"]
        print(f"{n:>8} {base:>8.2f} {ours:>16.2f} {ours / base:>6.2f}x")

    stage_names: list[str] = []
    for r in results.values():
        for k in r["stages"]:
            if k not in stage_names:
                stage_names.append(k)
    print("\nper stage, seconds (whole job):")
    header = f"{'stage':<16}" + "".join(f"{f'{n} {p}':>15}" for n, p in results)
    print(header)
    for stage in stage_names:
        print(f"{stage:<16}" + "".join(f"{r['stages'].get(stage, 0.0):>15.3f}" for r in results.values()))
    print(f"{'total':<16}" + "".join(f"{r['total_median']:>15.3f}" for r in results.values()))
    print(f"{'us per cell':<16}" + "".join(f"{1e6 * r['total_median'] / n:>15.1f}" for (n, _), r in results.items()))
    print(f"{'peak RSS MB':<16}" + "".join(f"{r['peak_rss_mb']:>15.0f}" for r in results.values()))
    print(f"{'area CV':<16}" + "".join(f"{r['area_cv']:>15.4f}" for r in results.values()))
    print(f"{'six-sided':<16}" + "".join(f"{r['six_sided']:>15.3f}" for r in results.values()))

    if args.compare_only:
        return
    largest = max(results, key=lambda k: k[0])
    print(f"\nfiles of the {largest[0]} cell ({largest[1]}) export:")
    for name, size in results[largest]["files"].items():
        print(f"  {name:<28} {size / 1e6:>10.2f} MB")


if __name__ == "__main__":
    main()
