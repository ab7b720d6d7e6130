"""Times the png format's stages: texture (fast vs per-pixel cell lookup), heightmap, masks, whole write.

Usage (from the repository root)::

    python benchmarks/bench_png.py [--repeat 3] [--skip-large]

Prints the median (and min) wall time of each stage over ``--repeat`` runs. The 100,000-cell island
is generated once with 2 Lloyd iterations (the stages do not depend on how relaxed it is). The fast
and per-pixel cell lookups are also compared for equality. On a shared machine the numbers move a
lot with other load; read the minimum next to the median.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import islandkit
from exporters import heightmap, png, texture
from exporters import ExportOptions


def timed(func, repeat: int) -> str:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return f"median {np.median(times):.3f} s (min {min(times):.3f} s, n={repeat})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-large", action="store_true", help="skip the 100,000-cell island")
    parser.add_argument("--quick", action="store_true", help="a smoke run: once, without the 100,000-cell island")
    args = parser.parse_args()
    if args.quick:
        args.repeat, args.skip_large = 1, True
    r = args.repeat
    islands = {"2000": islandkit.generate(seed=7, cells=2000), "5000": islandkit.generate(seed=7, cells=5000)}
    cases = [("5000", 2048)]
    if not args.skip_large:
        islands["100k"] = islandkit.generate(cells=100_000, lloyd=2)
        cases.append(("100k", 4096))
    for key, size in cases:
        isl = islands[key]
        print(f"texture {size} px / {key} cells, fast:      ", timed(lambda: texture.biome_texture(isl, size), r))
        brute = texture.cell_of_pixel_bruteforce(isl, size)
        print(f"texture {size} px / {key} cells, per pixel: ",
              timed(lambda: texture.biome_texture(isl, size, cells=texture.cell_of_pixel_bruteforce(isl, size)), r))
        cells = texture.cell_of_pixel(isl, size)
        print(f"  fast == per pixel: {np.array_equal(cells, brute)}")
        print(f"masks {size} px / {key} cells (cells given):", timed(lambda: texture.biome_masks(isl, cells=cells), r))
    for key, isl in islands.items():
        for n in (1025, 4097):
            options = ExportOptions(heightmap_size=n)
            print(f"heightmap {n} / {key} cells:", timed(lambda: heightmap.heightmap(isl, options), r))
    with tempfile.TemporaryDirectory() as folder:
        print("png.write, default options, 2000 cells:",
              timed(lambda: png.write(islands["2000"], Path(folder), "bench", ExportOptions()), r))


if __name__ == "__main__":
    main()
