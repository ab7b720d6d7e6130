"""Issue 23's targets as a user meets them (whole processes beside the seed's, same run), then the job per stage.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_export.py [--repeat 3] [--no-million] [--stages] [--baseline ../shared/baseline/seed_reference.py]

Printed first, every figure beside the seed's own process ``python seed_reference.py 5000 50
TMP/seed.png`` measured in the same run, in alternating pairs (ours, seed, ours, seed, ...; each
figure the median over the pairs, ratios pair by pair):

1. **5,000 cells, six formats**: ``islandkit export --format png --format json --format geojson
   --format gltf --format usd --format usdz --cells 5000 --out TMP -q`` (interpreter start-up,
   imports, generation, every file), its wall time over the seed's (target at most 0.25x);
2. **start-up**: ``islandkit --help``, ``islandkit --version`` and ``islandkit export --help``,
   each a whole process (target under 0.3 s);
3. **batch**: ``islandkit batch --seeds 1-N --cells 5000 -f png -f json -f gltf --workers 2 -q``
   (pool start-up included), islands written in the time of one seed process (target at least 12);
4. **1,000,000 cells**, ``islandkit export --preset large --cells 1000000 --format all -v`` as one
   process: wall time, peak RSS (``os.wait4``'s rusage of that child), the per-stage lines and
   every file's size (targets under 120 s and under 4 GB); ``--no-million`` and ``--quick`` skip it.
   ``--force``: the memory check's estimate is conservative and others share the machine.

``--quick`` (what CI runs) does one pair of each of 1-3, with 2 islands in the batch.

``--stages`` adds the job **in process**, per stage (each run a child process, formats imported
before the clock): islandkit's default pipeline (``reference`` preset: uniform sites, 50 Lloyd
steps) at 5000, 20,000 and 100,000 cells, the ``large`` preset (jittered hexagonal sites, 2 Lloyd
steps) at 5000 and 100,000 cells and the ``natural`` preset (relief, erosion, climate on the
reference sites) at 5000 and 100,000 cells: time per stage and per format, total, time per cell,
peak RSS, cell regularity (coefficient of variation of the areas, share of six-sided cells).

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


def seed_cmd(baseline: Path, tmp: str) -> tuple[list[str], dict]:
    """The seed's own process at 5000 cells and 50 Lloyd steps, writing its PNG into ``tmp``."""
    return [sys.executable, str(baseline), "5000", "50", str(Path(tmp) / "seed.png")], {"cwd": str(baseline.parent)}


def paired(ours, seed, repeat: int) -> dict:
    """``ours()`` and ``seed()`` (each returns (wall seconds, peak RSS MB)) in alternating pairs:
    the medians of each, the median of the pair ratios ours / seed, every run."""
    runs = [(ours(), seed()) for _ in range(repeat)]
    mine, theirs = [r[0][0] for r in runs], [r[1][0] for r in runs]
    return {"ours": statistics.median(mine), "seed": statistics.median(theirs), "ours_runs": mine,
            "seed_runs": theirs, "ratio": statistics.median(a / b for a, b in zip(mine, theirs)),
            "ours_rss": max(r[0][1] for r in runs)}


def six_formats(n: int, repeat: int, baseline: Path) -> dict:
    """The 5,000-cell job with the six formats against the seed's process, alternated."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        cmd, kw = seed_cmd(baseline, tmp)
        fmt_args = [a for f in FORMATS for a in ("--format", f)]

        def ours():
            shutil.rmtree(out, ignore_errors=True)
            wall, rss, _ = timed_process([*islandkit_cli(), "export", *fmt_args, "--cells", str(n), "--out", str(out), "-q"])
            return wall, rss

        return paired(ours, lambda: timed_process(cmd, **kw)[:2], repeat)


#: The start-up commands timed (target under 0.3 s each).
STARTUP = (("--help",), ("--version",), ("export", "--help"))


def start_up(repeat: int, baseline: Path) -> dict:
    """Whole-process wall time of each STARTUP command (median of ``repeat``), after one seed run."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd, kw = seed_cmd(baseline, tmp)
        result = {"seed": timed_process(cmd, **kw)[0]}
    for args in STARTUP:
        timed_process([*islandkit_cli(), *args])  # one warm-up: the files in the page cache
        result[" ".join(args)] = statistics.median(timed_process([*islandkit_cli(), *args])[0] for _ in range(repeat))
    return result


#: The batch of issue 23: 5,000 cells, png + json + gltf, 2 local workers.
BATCH_FORMATS = ("png", "json", "gltf")


def batch_throughput(islands: int, repeat: int, baseline: Path) -> dict:
    """``islandkit batch`` of ``islands`` seeds against the seed's process, alternated: islands
    written per seed-process time (pair by pair), and the batch's wall time."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "batch"
        cmd, kw = seed_cmd(baseline, tmp)
        fmt_args = [a for f in BATCH_FORMATS for a in ("--format", f)]

        def ours():
            shutil.rmtree(out, ignore_errors=True)  # a rerun would skip every island already written
            wall, rss, _ = timed_process([*islandkit_cli(), "batch", "--seeds", f"1-{islands}", "--cells", "5000",
                                          *fmt_args, "--workers", "2", "--out", str(out), "-q"])
            return wall, rss

        result = paired(ours, lambda: timed_process(cmd, **kw)[:2], repeat)
    result["islands"] = islands
    result["per_seed"] = islands / result["ratio"]  # islands x seed time / batch time, median over pairs
    return result


def million_job(repeat: int) -> dict:
    """The issue's 1M-cell ``--format all`` CLI job as one process: wall, peak RSS, stage lines, file sizes."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            out = Path(tmp) / "out"
            shutil.rmtree(out, ignore_errors=True)
            wall, rss, done = timed_process([*islandkit_cli(), "export", "--preset", "large", "--cells", "1000000",
                                             "--format", "all", "--out", str(out), "-v", "--force"])
            stages = {m.group(1): float(m.group(2)) for m in _STAGE_LINE.finditer(done.stderr)}
            files = {str(p.relative_to(out)): p.stat().st_size for p in sorted(out.rglob("*")) if p.is_file()}
            runs.append({"wall": wall, "rss_mb": rss, "stages": stages, "files": files})
    best = sorted(runs, key=lambda r: r["wall"])[len(runs) // 2]
    best["wall_median"] = statistics.median(r["wall"] for r in runs)
    best["rss_max_mb"] = max(r["rss_mb"] for r in runs)
    best["walls"] = [r["wall"] for r in runs]
    return best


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


def runs_text(runs: list[float]) -> str:
    return ", ".join(f"{t:.2f}" for t in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="pairs (and runs) of each figure (default 3)")
    ap.add_argument("--no-million", action="store_true", help="skip the 1,000,000-cell --format all job")
    ap.add_argument("--million-repeat", type=int, default=1,
                    help="runs of the 1,000,000-cell job (default 1: several minutes each)")
    ap.add_argument("--million", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for old commands
    ap.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE)
    ap.add_argument("--quick", "--compare-only", action="store_true", dest="quick",
                    help="one pair of each whole-process figure, a 2-island batch, no 1M job (what CI runs)")
    ap.add_argument("--cells", type=int, default=5000, help="cells of the six-format whole-process comparison")
    ap.add_argument("--islands", type=int, default=12, help="islands of the batch comparison (default 12)")
    ap.add_argument("--stages", action="store_true", help="also the in-process per-stage table (slow)")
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

    repeat = 1 if args.quick else args.repeat
    islands = 2 if args.quick else args.islands
    print(f"islandkit {islandkit.__version__}, {os.cpu_count()} cpus, load average {load_average()}, "
          f"medians of {repeat} alternating pair(s) against the seed's process")
    if not args.baseline.exists():
        # A checkout without the seed's script beside it (a CI machine): nothing to compare against.
        raise SystemExit(f"the seed baseline {args.baseline} is not there: give --baseline PATH "
                         "(the ratios are against it, measured in the same run)")
    baseline = args.baseline.resolve()

    whole = six_formats(args.cells, repeat, baseline)
    print(f"\n1. {args.cells} cells, six formats ({', '.join(FORMATS)}), whole process (target <= 0.25x):")
    print(f"   islandkit export: {whole['ours']:.2f} s (runs {runs_text(whole['ours_runs'])}; peak RSS {whole['ours_rss']:.0f} MB)")
    print(f"   seed_reference.py 5000 50: {whole['seed']:.2f} s (runs {runs_text(whole['seed_runs'])})")
    print(f"   ratio islandkit / seed: {whole['ratio']:.2f}x")

    start = start_up(max(3, repeat), baseline)
    print(f"\n2. start-up, whole process, median of {max(3, repeat)} (target < 0.3 s); seed process {start['seed']:.2f} s:")
    for args_ in STARTUP:
        label = " ".join(args_)
        print(f"   islandkit {label:<14} {start[label]:.3f} s ({start[label] / start['seed']:.3f}x the seed's process)")

    batch = batch_throughput(islands, repeat, baseline)
    print(f"\n3. batch, {islands} islands of 5000 cells, {' + '.join(BATCH_FORMATS)}, 2 workers (target >= 12 islands "
          "per seed process):")
    print(f"   islandkit batch: {batch['ours']:.2f} s (runs {runs_text(batch['ours_runs'])}); "
          f"{60 * islands / batch['ours']:.1f} islands a minute")
    print(f"   seed_reference.py 5000 50: {batch['seed']:.2f} s (runs {runs_text(batch['seed_runs'])})")
    print(f"   islands in the time of one seed process: {batch['per_seed']:.1f}")

    if not (args.quick or args.no_million):
        big = million_job(max(1, args.million_repeat))
        print(f"\n4. 1,000,000 cells, large preset, --format all, one process (targets < 120 s, < 4 GB), "
              f"load average {load_average()}:")
        print(f"   wall {big['wall_median']:.1f} s (runs {runs_text(big['walls'])}), peak RSS "
              f"{big['rss_max_mb'] / 1024:.2f} GB; seed process {whole['seed']:.2f} s (1.)")
        for stage, seconds in big["stages"].items():
            print(f"     {stage:<16} {seconds:>8.2f} s")
        print("   files:")
        for name, size in big["files"].items():
            print(f"     {name:<32} {size / 1e6:>10.2f} MB")

    if args.stages:
        stage_table(args.repeat)


def stage_table(repeat: int) -> None:
    """The in-process per-stage table (``--stages``)."""
    results = {}
    jobs: list[tuple[int, str]] = [(5000, "reference"), (20000, "reference"), (100000, "reference"),
                                   (5000, "large"), (100000, "large"), (5000, "natural"), (100000, "natural")]
    for n, preset in jobs:
        results[(n, preset)] = median_job(n, preset, repeat if n <= 20000 else 1)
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


if __name__ == "__main__":
    main()
