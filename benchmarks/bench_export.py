"""The whole job, generate + the six file formats, timed per stage and as a user runs it, against the seed pipeline.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_export.py [--repeat 3] [--million] [--baseline ../shared/baseline/seed_reference.py]

Printed:

1. **whole process** (what a user waits for: interpreter start-up, imports, generation, every
   file): the wall time of ``islandkit export --format png --format json --format geojson
   --format gltf --format usd --format usdz --cells 5000 --out TMP -q`` against the seed's own
   process ``python seed_reference.py 5000 50 TMP/seed.png``, both run in turn in this run,
   medians of ``--repeat``, and their ratio;
2. **in process**, per stage (each run a child process, formats imported before the clock):
   islandkit's default pipeline (``reference`` preset: uniform sites, 50 Lloyd steps) at 5000,
   20,000 and 100,000 cells and the ``large`` preset (jittered hexagonal sites, 2 Lloyd steps) at
   5000 and 100,000 cells, and the ``natural`` preset (relief, erosion, climate on the reference
   sites) at 5000 and 100,000 cells: time per stage and per format, total, time per cell, peak RSS, cell
   regularity (coefficient of variation of the areas, share of six-sided cells);
3. with ``--million``: the issue's job, ``islandkit export --preset large --cells 1000000`` with
   the six formats and ``-v``, as one process: wall time, the per-stage lines it prints and its
   peak RSS (``os.wait4``'s rusage of that child), and every file's size.

``--quick`` runs only part 1.

``--engine-outputs`` runs only the engine outputs of issue 13 instead (:func:`engine_outputs`):
for each of 5000 and 100,000 cells (reference preset) and, with ``--engine-million``, 1,000,000
(large preset), one child process generates the island once and times ``export_many`` of each
variant (glTF plain, ``--gltf-quantize``, ``--tiles 4``, ``--collision``, all three; png with each
heightmap format and with ``--tiles 4``), medians of ``--repeat``, with the size of the files each
writes; with ``--engine-million`` also the whole 1M CLI job plain and with ``--tiles 4
--gltf-quantize --collision`` (wall time, peak RSS, .glb size), medians of ``--repeat``.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_BASELINE = ROOT.parent / "shared" / "baseline" / "seed_reference.py"
FORMATS = ("png", "json", "geojson", "gltf", "usd", "usdz")

_CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import exporters, islandkit

n, preset, out, formats = int(sys.argv[1]), sys.argv[2], Path(sys.argv[3]), sys.argv[4].split(",")
for fmt in formats:  # imports happen before the clock
    exporters.get_format(fmt)
if "usd" in formats or "usdz" in formats:
    import exporters._usdlayers  # pxr, imported lazily by the usd formats
config = islandkit.IslandConfig().with_preset(preset).replace(cells=n)
stages, last = {}, [time.perf_counter()]

def progress(stage, done, total):
    if done >= total:
        now = time.perf_counter()
        stages[stage] = stages.get(stage, 0.0) + now - last[0]
        last[0] = now

start = time.perf_counter()
island = islandkit.generate(config, progress=progress)
paths = exporters.export_many(island, formats, out, "bench", progress=progress)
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


def timed_process(cmd: list[str], **kwargs) -> tuple[float, float, subprocess.CompletedProcess]:
    """Run ``cmd`` to the end: (wall seconds, peak RSS MB of that process, result)."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)
    # wait4 gives this child's own rusage (ru_maxrss in kB on Linux); communicate() then reads
    # whatever is left in the pipes, so the outputs must stay small (they do: -q / -v lines).
    out_text, err_text = "", ""
    if proc.stdout is not None:
        out_text = proc.stdout.read()
    if proc.stderr is not None:
        err_text = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    done = subprocess.CompletedProcess(cmd, proc.returncode, out_text, err_text)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{err_text[-2000:]}")
    return wall, usage.ru_maxrss / 1024, done


def islandkit_cli() -> list[str]:
    exe = shutil.which("islandkit", path=os.path.dirname(sys.executable)) or shutil.which("islandkit")
    return [exe] if exe else [sys.executable, "-m", "islandkit"]


def whole_process(n: int, repeat: int, baseline: Path) -> dict:
    """Median wall times of the islandkit CLI job and of the seed's script, alternated."""
    ours, seed, ours_rss = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            out = Path(tmp) / "out"
            shutil.rmtree(out, ignore_errors=True)
            fmt_args = [a for f in FORMATS for a in ("--format", f)]
            wall, rss, _ = timed_process([*islandkit_cli(), "export", *fmt_args, "--cells", str(n),
                                          "--out", str(out), "-q"])
            ours.append(wall)
            ours_rss.append(rss)
            wall, _, _ = timed_process([sys.executable, str(baseline), str(n), "50", str(Path(tmp) / "seed.png")],
                                       cwd=str(baseline.parent))
            seed.append(wall)
    return {"ours": statistics.median(ours), "seed": statistics.median(seed), "ours_runs": ours,
            "seed_runs": seed, "ours_rss": max(ours_rss)}


def run_job(n: int, preset: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run([sys.executable, "-c", _CHILD, str(n), preset, tmp, ",".join(FORMATS)],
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


_STAGE_LINE = re.compile(r"islandkit: (.+?) done in ([0-9.]+) s")


def million_job(repeat: int) -> dict:
    """The issue's 1M-cell CLI job as one process: wall, peak RSS, stage lines, file sizes."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            out = Path(tmp) / "out"
            shutil.rmtree(out, ignore_errors=True)
            fmt_args = [a for f in FORMATS for a in ("--format", f)]
            wall, rss, done = timed_process([*islandkit_cli(), "export", "--preset", "large", "--cells", "1000000",
                                             *fmt_args, "--out", str(out), "-v"])
            stages = {m.group(1): float(m.group(2)) for m in _STAGE_LINE.finditer(done.stderr)}
            files = {str(p.relative_to(out)): p.stat().st_size for p in sorted(out.rglob("*")) if p.is_file()}
            runs.append({"wall": wall, "rss_mb": rss, "stages": stages, "files": files})
    best = sorted(runs, key=lambda r: r["wall"])[len(runs) // 2]
    best["wall_median"] = statistics.median(r["wall"] for r in runs)
    best["rss_max_mb"] = max(r["rss_mb"] for r in runs)
    return best


# -- issue 13: engine outputs ------------------------------------------------------------------------

#: label -> (formats, export options) of each engine-output variant.
ENGINE_VARIANTS = {
    "gltf": (["gltf"], {}),
    "gltf --gltf-quantize": (["gltf"], {"gltf_quantize": True}),
    "gltf --tiles 4": (["gltf"], {"tiles": 4}),
    "gltf --collision": (["gltf"], {"collision": True}),
    "gltf --tiles 4 --gltf-quantize --collision": (["gltf"], {"tiles": 4, "gltf_quantize": True, "collision": True}),
    "png (heightmap png16)": (["png"], {"heightmap_format": "png16"}),
    "png --heightmap-format r16": (["png"], {"heightmap_format": "r16"}),
    "png --heightmap-format exr": (["png"], {"heightmap_format": "exr"}),
    "png --tiles 4": (["png"], {"tiles": 4}),
}

_ENGINE_CHILD = r"""
import json, statistics, sys, tempfile, time
from pathlib import Path
import exporters, islandkit

n, preset, repeat, variants = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), json.loads(sys.argv[4])
for fmt in ("png", "gltf"):
    exporters.get_format(fmt)
import OpenEXR  # noqa: F401 - imported before the clock, as the formats are
island = islandkit.generate(islandkit.IslandConfig().with_preset(preset).replace(cells=n))
out = {}
for label, (formats, options) in variants.items():
    times, files = [], {}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            paths = exporters.export_many(island, formats, tmp, "bench", exporters.ExportOptions(**options))
            times.append(time.perf_counter() - start)
            files = {p.name: p.stat().st_size for p in paths}
    out[label] = {"seconds": statistics.median(times), "runs": times, "files": files}
print(json.dumps(out))
"""


def _engine_sizes(label: str, files: dict[str, int]) -> str:
    """The size column of a variant: the .glb, or the heightmap files (tiles summed) and all png files."""
    total = sum(files.values())
    if label.startswith("gltf"):
        return f"{files['bench.glb'] / 1e6:.1f} MB"
    height = sum(size for name, size in files.items() if ".height." in name)
    return f"{height / 1e6:.2f} MB heightmap ({total / 1e6:.1f} MB in all)"


def engine_outputs(repeat: int, million: bool) -> None:
    """Issue 13's engine outputs: per variant export time (median) and file sizes, per cell count;
    with ``million`` also the 1M whole-job CLI comparison (see the module docstring)."""
    jobs = [(5000, "reference"), (100000, "reference")] + ([(1_000_000, "large")] if million else [])
    results = {}
    for n, preset in jobs:
        runs = repeat if n <= 100000 else max(1, min(repeat, 3))
        done = subprocess.run([sys.executable, "-c", _ENGINE_CHILD, str(n), preset, str(runs), json.dumps(ENGINE_VARIANTS)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"engine-outputs child failed for {n} cells:\n{done.stderr[-3000:]}")
        results[(n, preset)] = (runs, json.loads(done.stdout))
    print("\nengine outputs: export time in process (island generated before the clock; median of the runs) "
          "and file sizes:")
    for (n, preset), (runs, table) in results.items():
        plain = table["gltf"]["files"]["bench.glb"]
        print(f"\n  {n} cells, {preset} preset, {runs} run(s):")
        for label, r in table.items():
            ratio = f"  ({100 * r['files']['bench.glb'] / plain:.1f} % of plain)" if label.startswith("gltf") else ""
            print(f"    {label:<46} {r['seconds']:>8.2f} s   {_engine_sizes(label, r['files'])}{ratio}")
    if million:
        _engine_million(max(1, repeat))


def _engine_million(repeat: int) -> None:
    """The 1M large-preset CLI job, plain glTF against --tiles 4 --gltf-quantize --collision, alternated."""
    jobs = {"plain": [], "--tiles 4 --gltf-quantize --collision": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            for label, runs in jobs.items():
                out = Path(tmp) / "out"
                shutil.rmtree(out, ignore_errors=True)
                extra = [] if label == "plain" else label.split()
                wall, rss, _ = timed_process([*islandkit_cli(), "export", "--preset", "large", "--cells", "1000000",
                                              "--format", "gltf", *extra, "--out", str(out), "-q"])
                runs.append({"wall": wall, "rss_mb": rss, "glb": sum(p.stat().st_size for p in out.glob("*.glb"))})
    print(f"\n1,000,000 cells, large preset, `islandkit export --format gltf [...] -q`, whole process, "
          f"medians of {repeat}, load average {load_average()}:")
    plain = statistics.median(r["glb"] for r in jobs["plain"])
    for label, runs in jobs.items():
        wall = statistics.median(r["wall"] for r in runs)
        rss = max(r["rss_mb"] for r in runs)
        glb = statistics.median(r["glb"] for r in runs)
        walls = ", ".join(f"{r['wall']:.1f}" for r in runs)
        print(f"  {label:<40} {wall:>7.1f} s (runs {walls})   peak RSS {rss / 1024:.2f} GB   "
              f".glb {glb / 1e6:.1f} MB ({100 * glb / plain:.1f} %)")


def load_average() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--million", action="store_true", help="also run the 1,000,000-cell large-preset CLI job")
    ap.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE)
    ap.add_argument("--quick", "--compare-only", action="store_true", dest="quick",
                    help="only the whole-process comparison at 5000 cells")
    ap.add_argument("--cells", type=int, default=5000, help="cells of the whole-process comparison")
    ap.add_argument("--engine-outputs", action="store_true",
                    help="only issue 13's engine outputs (glTF quantize/tiles/collision, heightmap formats)")
    ap.add_argument("--engine-million", action="store_true",
                    help="with --engine-outputs: also at 1,000,000 cells, and the 1M whole-job comparison (slow)")
    args = ap.parse_args()
    import islandkit

    if args.engine_outputs:
        print(f"islandkit {islandkit.__version__}, {os.cpu_count()} cpus, load average {load_average()}")
        engine_outputs(args.repeat, args.engine_million)
        return

    print(f"islandkit {islandkit.__version__}, {os.cpu_count()} cpus, load average {load_average()}, "
          f"medians of {args.repeat} runs; formats: {', '.join(FORMATS)}")

    if not args.baseline.exists():
        # A checkout without the seed's script beside it (a CI machine): nothing to compare against.
        raise SystemExit(f"the seed baseline {args.baseline} is not there: give --baseline PATH "
                         "(the ratios are against it, measured in the same run)")
    whole = whole_process(args.cells, args.repeat, args.baseline.resolve())
    print(f"\nwhole process, {args.cells} cells (start-up and imports included), same run:")
    print(f"  islandkit export (6 formats): {whole['ours']:.2f} s  (runs {', '.join(f'{t:.2f}' for t in whole['ours_runs'])};"
          f" peak RSS {whole['ours_rss']:.0f} MB)")
    print(f"  seed_reference.py {args.cells} 50: {whole['seed']:.2f} s  (runs {', '.join(f'{t:.2f}' for t in whole['seed_runs'])})")
    print(f"  ratio islandkit / seed: {whole['ours'] / whole['seed']:.2f}x")
    if args.quick and not args.million:
        return

    results = {}
    if not args.quick:
        jobs: list[tuple[int, str]] = [(5000, "reference"), (20000, "reference"), (100000, "reference"),
                                       (5000, "large"), (100000, "large"), (5000, "natural"), (100000, "natural")]
        for n, preset in jobs:
            repeat = args.repeat if n <= 20000 else 1
            results[(n, preset)] = median_job(n, preset, repeat)

        stage_names: list[str] = []
        for r in results.values():
            for k in r["stages"]:
                if k not in stage_names:
                    stage_names.append(k)
        print("\nin process, per stage, seconds:")
        print(f"{'stage':<16}" + "".join(f"{f'{n} {p}':>17}" for n, p in results))
        for stage in stage_names:
            print(f"{stage:<16}" + "".join(f"{r['stages'].get(stage, 0.0):>17.3f}" for r in results.values()))
        print(f"{'total':<16}" + "".join(f"{r['total_median']:>17.3f}" for r in results.values()))
        print(f"{'us per cell':<16}" + "".join(f"{1e6 * r['total_median'] / n:>17.1f}" for (n, _), r in results.items()))
        print(f"{'peak RSS MB':<16}" + "".join(f"{r['peak_rss_mb']:>17.0f}" for r in results.values()))
        print(f"{'area CV':<16}" + "".join(f"{r['area_cv']:>17.4f}" for r in results.values()))
        print(f"{'six-sided':<16}" + "".join(f"{r['six_sided']:>17.3f}" for r in results.values()))

    if args.million:
        big = million_job(1 if args.repeat < 3 else args.repeat)
        print(f"\n1,000,000 cells, large preset, CLI job (-v), load average {load_average()}:")
        for stage, seconds in big["stages"].items():
            print(f"  {stage:<16} {seconds:>8.2f} s")
        print(f"  {'wall':<16} {big['wall_median']:>8.2f} s   peak RSS {big['rss_max_mb'] / 1024:.2f} GB")
        print("  files:")
        for name, size in big["files"].items():
            print(f"    {name:<32} {size / 1e6:>10.2f} MB")


if __name__ == "__main__":
    main()
