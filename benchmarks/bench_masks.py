"""Times the masks and layers formats (issue 21): one export of each, and beside it the png format's, at two island and heightmap sizes.

Usage (from the repository root)::

    python benchmarks/bench_masks.py [--repeat 3] [--quick]

Prints the median (and min) wall time of each export over ``--repeat`` runs, and the process's
peak resident memory at the end. ``--quick``: once, a 5,000-cell island at 257 px only. The
default also runs a 100,000-cell island (2 Lloyd iterations: the formats do not depend on how
relaxed it is) at 1025 and 4097 px. On a shared machine read the minimum next to the median.
"""
from __future__ import annotations

import argparse
import resource
import tempfile
import time

import numpy as np

import islandkit
from islandkit.formats import export_many, export_options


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
    parser.add_argument("--quick", action="store_true", help="a smoke run: once, 5,000 cells at 257 px")
    args = parser.parse_args()
    repeat = 1 if args.quick else args.repeat
    cases = [("5000", dict(seed=7, cells=5000), (257,))]
    if not args.quick:
        cases = [("5000", dict(seed=7, cells=5000), (1025,)), ("100k", dict(seed=7, cells=100_000, lloyd=2), (1025, 4097))]
    for label, settings, sizes in cases:
        island = islandkit.generate(**settings)
        for size in sizes:
            for formats, extra in ((["masks"], {}), (["masks"], {"tiles": 4}), (["layers"], {"tiles": 4}),
                                   (["png"], {"texture_size": size - 1})):
                options = export_options(formats, heightmap_size=size, **extra)

                def run():
                    with tempfile.TemporaryDirectory() as tmp:
                        export_many(island, formats, tmp, "b", options)

                what = "+".join(formats) + "".join(f" {k}={v}" for k, v in extra.items())
                print(f"{what:28s} {size} px / {label} cells: {timed(run, repeat)}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of the process: {peak:.0f} MB")


if __name__ == "__main__":
    main()
