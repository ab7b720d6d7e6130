"""Peak memory of generate and export, measured beside islandkit.memory's estimate (its calibration).

Usage (from the repository root, with islandkit installed)::

    python benchmarks/bench_memory.py [--quick] [--repeat 1]

Each configuration runs as its own ``islandkit`` process; its peak RSS is ``os.wait4``'s rusage of
that child (``ru_maxrss``, kB on Linux). Printed per configuration: the measured peak (median of
``--repeat``), :func:`islandkit.memory.estimate_peak_bytes` for it, and their ratio; then the
range of the ratios. The coefficients in ``islandkit/memory.py`` come from these figures: the
estimate should stay at or above 1.0 times the measured peak, and not far above it.

``--quick`` runs three small configurations (CI runs it so, to keep the script working).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

from islandkit.memory import estimate_peak_bytes

# (label, cells, formats, texture_size, heightmap_size, extra flags)
FULL = [
    ("generate 10,000 cells", 10_000, [], 0, 0, []),
    ("generate 100,000 cells", 100_000, [], 0, 0, ["--lloyd", "10"]),
    ("generate natural 40,000", 40_000, [], 0, 0, ["--preset", "natural"]),
    ("png texture 2048", 300, ["png"], 2048, 1025, []),
    ("png texture 8192", 300, ["png"], 8192, 1025, []),
    ("png heightmap 4097", 300, ["png"], 256, 4097, []),
    ("png texture 4096, 4 x 4 tiles", 300, ["png"], 4096, 1025, ["--tiles", "4"]),
    ("gltf 40,000 cells", 40_000, ["gltf"], 1024, 1025, []),
    ("usd 40,000 cells", 40_000, ["usd"], 1024, 1025, []),
    ("obj+stl+ply 40,000 cells", 40_000, ["obj", "stl", "ply"], 256, 1025, []),
    ("all 10,000 cells", 10_000, "all", 256, 1025, []),
    ("all 100,000 cells", 100_000, "all", 1024, 1025, ["--lloyd", "10"]),
    ("all natural, texture 8192", 300, "all", 8192, 1025, ["--preset", "natural"]),
]
QUICK = [
    ("generate 2,000 cells", 2_000, [], 0, 0, ["--lloyd", "5"]),
    ("png texture 1024", 300, ["png"], 1024, 1025, []),
    ("all 2,000 cells", 2_000, "all", 256, 1025, ["--lloyd", "5"]),
]


def _formats(formats) -> list[str]:
    from islandkit.formats import resolve_formats

    return resolve_formats(["all"] if formats == "all" else formats)


def measure(cells: int, formats, texture: int, heightmap: int, extra: list[str]) -> int:
    """Peak RSS in bytes of one ``islandkit`` process running this configuration."""
    with tempfile.TemporaryDirectory(prefix="islandkit-bench-memory-") as tmp:
        if formats:
            argv = ["export", *(a for f in _formats(formats) for a in ("-f", f)), "--texture-size", str(texture),
                    "--heightmap-size", str(heightmap), "--out", tmp]
        else:
            argv = ["generate"]
        proc = subprocess.Popen([sys.executable, "-m", "islandkit", *argv, "--cells", str(cells), *extra, "-q",
                                 "--force"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        # wait4 gives this child's own rusage; stderr is small (one line at most), so no deadlock.
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        err = proc.stderr.read().decode()
        proc.stderr.close()
        if proc.returncode != 0 and "warning" not in err:
            raise SystemExit(f"islandkit {' '.join(argv)} failed: {err.strip()}")
        return usage.ru_maxrss * 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three small configurations only")
    parser.add_argument("--repeat", type=int, default=1, help="runs per configuration (median)")
    args = parser.parse_args()
    ratios = []
    print(f"{'configuration':<32} {'measured':>10} {'estimate':>10} {'ratio':>6}")
    for label, cells, formats, texture, heightmap, extra in QUICK if args.quick else FULL:
        peak = statistics.median(measure(cells, formats, texture, heightmap, extra) for _ in range(args.repeat))
        estimate = estimate_peak_bytes(cells, _formats(formats) if formats else [], texture, heightmap)
        ratios.append(estimate / peak)
        print(f"{label:<32} {peak / 2**20:>8.0f} MB {estimate / 2**20:>7.0f} MB {estimate / peak:>6.2f}", flush=True)
    print(f"estimate / measured: {min(ratios):.2f} to {max(ratios):.2f}")


if __name__ == "__main__":
    main()
