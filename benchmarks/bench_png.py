"""Times the png format: in process per part and whole, as a user runs it beside the seed's process, and its PNG encoding.

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_png.py [--repeat 5] [--levels] [--skip-large] [--baseline ../shared/baseline/seed_reference.py]

Printed:

1. **in process** (issue 23's target: under 0.5 s at 5000 cells and 2048 px): the median (and
   min) wall time of the png format's whole write (``exporters.export_many(island, ["png"])``,
   the ``export png`` stage ``--verbose`` prints, publishing included) on the default island of
   5000 cells at the default options (2048 px texture and masks, 1025 px heightmap), each run in
   a fresh export scope so nothing is reused; beside it the parts: the cell raster (scan
   conversion, and the per-pixel KD-tree query it replaced, compared for equality), the masks;
2. **whole process**: ``islandkit export -f png --cells 5000 --out TMP -q`` and the seed's own
   ``python seed_reference.py 5000 50 TMP/seed.png``, alternated in this run, medians of
   ``--repeat`` and their ratio (skipped, saying so, when the seed script is not there);
3. with ``--levels``: every file of that export encoded at zlib levels 1..9 (PNG filter "Up" on
   every row, default strategy) and with run-length matching (``Z_RLE``), size and time, beside
   Pillow's level 6 (the encoder before :mod:`exporters.pngfile`): the table of
   docs/benchmarks.md, "PNG encoding";
4. unless ``--skip-large`` (or ``--quick``): the raster and the png write at 100,000 cells and
   4096 px (2 Lloyd iterations; the format does not depend on how relaxed the cells are).

``--quick`` runs parts 1 and 2 once each. On a shared machine the numbers move a lot with other
load; read the minimum next to the median.
"""
from __future__ import annotations

import argparse
import io
import shutil
import statistics
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

import exporters
import islandkit
from exporters import pngfile, raster, texture

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_export import DEFAULT_BASELINE, islandkit_cli, timed_process  # noqa: E402  (a sibling script)


def timed(func, repeat: int) -> tuple[float, float, float]:
    """(median wall, min wall, median CPU) seconds of ``repeat`` calls of ``func``."""
    times, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        func()
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(times), min(times), statistics.median(cpu)


def show(label: str, figures: tuple[float, float, float], repeat: int) -> None:
    print(f"{label:52s} median {figures[0]:7.3f} s (min {figures[1]:.3f} s, CPU {figures[2]:.3f} s, n={repeat})")


def in_process(island, size_label: str, repeat: int, folder: Path, size: int = 2048) -> None:
    """The png write and its parts on ``island``, default options but the texture ``size``."""
    exporters.get_format("png")  # imports before the clock
    options = exporters.ExportOptions(texture_size=size)

    def write() -> None:
        exporters.export_many(island, ["png"], folder, "bench", options)

    write()  # warm: first-call costs (imports inside functions) are start-up, not the format
    show(f"png format, whole write, {size_label}", timed(write, repeat), repeat)
    cells = raster.cell_of_pixel(island, size)
    show(f"  cell raster {size} px, scan conversion", timed(lambda: raster.cell_of_pixel(island, size), repeat), repeat)
    brute = raster.cell_of_pixel_bruteforce(island, size)
    show(f"  cell raster {size} px, KD-tree per pixel (the oracle)",
         timed(lambda: raster.cell_of_pixel_bruteforce(island, size), max(1, repeat // 2)), max(1, repeat // 2))
    print(f"  scan conversion == per-pixel KD-tree query: {np.array_equal(cells, brute)}")
    show(f"  biome masks {size} px (raster given)", timed(lambda: texture.biome_masks(island, cells=cells), repeat),
         repeat)


def whole_process(repeat: int, baseline: Path) -> None:
    """``islandkit export -f png`` against the seed's process, alternated."""
    if not baseline.is_file():
        print(f"whole process: skipped, no seed script at {baseline}")
        return
    ours, seed = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            out = Path(tmp) / "out"
            shutil.rmtree(out, ignore_errors=True)
            wall, _, _ = timed_process([*islandkit_cli(), "export", "-f", "png", "--cells", "5000", "--out", str(out), "-q"])
            ours.append(wall)
            wall, _, _ = timed_process([sys.executable, str(baseline), "5000", "50", str(Path(tmp) / "seed.png")],
                                       cwd=str(baseline.parent))
            seed.append(wall)
    o, s = statistics.median(ours), statistics.median(seed)
    print(f"whole process, islandkit export -f png --cells 5000: median {o:.2f} s (runs {', '.join(f'{t:.2f}' for t in ours)})")
    print(f"whole process, seed_reference.py 5000 50:           median {s:.2f} s (runs {', '.join(f'{t:.2f}' for t in seed)})")
    print(f"  ratio {o / s:.3f}x the seed's process")


def _cpu(func, repeat: int = 3):
    """(min CPU seconds, result) of ``func``: the encoders run on one thread, so CPU time is their cost."""
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.process_time()
        result = func()
        best = min(best, time.process_time() - start)
    return best, result


def levels(folder: Path) -> None:
    """Every PNG file of the export in ``folder`` re-encoded at zlib levels 1..9 and as runs."""
    from PIL import Image

    print("PNG encoding: size in kB / CPU ms of each file (filter Up on every row; zlib level, then Z_RLE), "
          "and Pillow level 6 (before)")
    totals: dict[str, list[float]] = {}
    for path in sorted(folder.glob("bench*.png")):
        image = _decode(path)
        row = {}
        for level in range(1, 10):
            row[f"L{level}"] = _cpu(lambda: pngfile.encode_png(image, level=level, strategy=pngfile.DEFAULT))
        row["RLE"] = _cpu(lambda: pngfile.encode_png(image, level=1, strategy=pngfile.RUNS))
        if image.ndim == 2 or image.dtype == np.uint8:
            def pillow() -> bytes:
                buf = io.BytesIO()
                Image.fromarray(image).save(buf, format="PNG", compress_level=6)
                return buf.getvalue()
            row["Pillow L6"] = _cpu(pillow)
        cells = "  ".join(f"{k} {len(v[1]) / 1000:7.1f}/{v[0] * 1000:5.0f}" for k, v in row.items())
        print(f"  {path.name[len('bench'):]:14s} {cells}  (written: {path.stat().st_size / 1000:.1f} kB)")
        for k, v in row.items():
            total = totals.setdefault(k, [0.0, 0.0])
            total[0] += len(v[1])
            total[1] += v[0]
    print("  all files      " + "  ".join(f"{k} {v[0] / 1000:7.1f}/{v[1] * 1000:5.0f}" for k, v in totals.items())
          + "  (Pillow: without the 16-bit RGB normal map, which it cannot write)")


def _decode(path: Path) -> np.ndarray:
    """A PNG's pixels exactly (16-bit too), through zlib: the files are islandkit's own, Up filter, one IDAT."""
    data = path.read_bytes()
    at, idat, header = 8, b"", None
    while at < len(data):
        n = int.from_bytes(data[at : at + 4], "big")
        kind, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + n]
        if kind == b"IHDR":
            header = body
        elif kind == b"IDAT":
            idat += body
        at += 12 + n
    w, h = int.from_bytes(header[0:4], "big"), int.from_bytes(header[4:8], "big")
    depth, colour = header[8], header[9]
    channels = {0: 1, 4: 2, 2: 3, 6: 4}[colour]
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, -1)
    assert (raw[:, 0] == 2).all(), "expected the Up filter on every row"
    rows = np.cumsum(raw[:, 1:], axis=0, dtype=np.uint8)  # undo Up: running sum modulo 256
    if depth == 16:
        image = rows.view(">u2").astype(np.uint16)
    else:
        image = rows
    return image.reshape(h, w, channels) if channels > 1 else image.reshape(h, w)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--levels", action="store_true", help="the PNG encoding table (zlib levels 1..9, runs, Pillow)")
    parser.add_argument("--skip-large", action="store_true", help="skip the 100,000-cell island")
    parser.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE, help="the seed's seed_reference.py")
    parser.add_argument("--quick", action="store_true", help="a smoke run: parts 1 and 2 once, nothing else")
    args = parser.parse_args()
    if args.quick:
        args.repeat, args.skip_large, args.levels = 1, True, False
    island = islandkit.generate(cells=5000)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        in_process(island, "5000 cells, 2048 px", args.repeat, folder)
        whole_process(args.repeat, args.baseline)
        if args.levels:
            levels(folder)
        if not args.skip_large:
            large = islandkit.generate(cells=100_000, lloyd=2)
            in_process(large, "100k cells, --texture-size 4096", max(1, args.repeat // 2), folder, 4096)


if __name__ == "__main__":
    main()
