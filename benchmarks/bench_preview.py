"""Times the preview format (NAME.preview.png at 1024 px) and the blended texture, against the issue's targets.

Usage (from the repository root)::

    python benchmarks/bench_preview.py [--repeat 5] [--skip-large] [--quick]

Prints the median (and min) wall time of rendering and encoding the 1024 px preview of a
5000-cell island (target: under 0.5 s) and, unless ``--skip-large``, of a 1,000,000-cell island
(``--preset large``, about 45 s to generate; target: under 10 s, measured once), and of the 2048 px
biome texture with ``--texture-blend 0`` and the default blend. ``--quick`` (what CI runs): once,
the 5000-cell island only. Each line also gives the process's CPU time: on a shared machine the
wall time grows with the others' load, the CPU time much less.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import islandkit
from exporters import ExportOptions
from exporters.preview import preview_png
from exporters.texture import texture_png
from islandkit.formats import shared_work


def timed(func, repeat: int) -> str:
    """Median and min wall time, and the median CPU time of this process (which a busy shared
    machine inflates less than the wall time)."""
    times, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        func()
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return f"median {np.median(times):.3f} s (min {min(times):.3f} s, cpu {np.median(cpu):.3f} s, n={repeat})"


def texture(island, blend: float) -> None:
    with shared_work():  # a fresh export's memo: the cell raster is computed each time, as in an export
        texture_png(island, ExportOptions(texture_blend=blend))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--skip-large", action="store_true", help="skip the 1,000,000-cell island")
    parser.add_argument("--quick", action="store_true", help="a smoke run: once, without the large island")
    args = parser.parse_args()
    if args.quick:
        args.repeat, args.skip_large = 1, True
    options = ExportOptions(preview_size=1024)
    small = islandkit.generate(islandkit.IslandConfig().with_preset("uplift").replace(seed=1, cells=5000))
    print("preview 1024 px / 5000 cells (uplift):  ", timed(lambda: preview_png(small, options), args.repeat))
    print("texture 2048 px / 5000 cells, blend 0:  ", timed(lambda: texture(small, 0.0), args.repeat))
    print("texture 2048 px / 5000 cells, blend 3:  ", timed(lambda: texture(small, 3.0), args.repeat))
    if not args.skip_large:
        start = time.perf_counter()
        large = islandkit.generate(islandkit.IslandConfig().with_preset("large").replace(seed=1, cells=1_000_000))
        print(f"generate 1,000,000 cells (--preset large): {time.perf_counter() - start:.1f} s")
        print("preview 1024 px / 1,000,000 cells:      ", timed(lambda: preview_png(large, options), 1))


if __name__ == "__main__":
    main()
