"""Times islandkit.hydrology.drain against the heapq Priority-Flood oracle and against generate().

Usage (from the repository root)::

    python benchmarks/bench_hydrology.py [--repeat 3] [--sizes 5000 100000 1000000] [--skip-million]
                                         [--skip-oracle-million] [--sampling hex] [--lloyd 2] [--seed 1]

For every size it generates one island per repetition (timing ``generate``), then times
``drain`` (the whole stage: filling, routing, flow, watersheds, lakes, rivers),
``fill_depressions`` alone (the MST filling) and ``priority_flood_reference`` (the heapq oracle)
on it, checks that the MST filled levels equal the oracle's exactly, and prints the medians and
the ratios. The default ``hex`` sampling with 2 Lloyd steps is the fast ``large`` preset, so the
hydrology/generate ratio is the pessimistic one. Targets: drain under 5 % of generate at 5k and
100k, under 5 s at 1M, and at least 5x faster than the oracle at 1M.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import islandkit
from islandkit import hydrology


def timed(fn, cpu=None):
    """(wall seconds, result); appends the process CPU seconds to ``cpu`` if given."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    if cpu is not None:
        cpu.append(time.process_time() - c0)
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[5_000, 100_000, 1_000_000])
    ap.add_argument("--skip-million", action="store_true", help="drop sizes of 1,000,000 cells and more")
    ap.add_argument("--skip-oracle-million", action="store_true", help="do not run the heapq oracle at >= 1M cells")
    ap.add_argument("--sampling", default="hex")
    ap.add_argument("--lloyd", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=0.0,
                    help="add N(0, noise) to land elevation (kept > 0): generate()'s terrain rises "
                         "monotonically inland and has no depressions, this makes lakes to fill")
    ap.add_argument("--quick", action="store_true", help="a smoke run: 5,000 cells once")
    args = ap.parse_args()
    if args.quick:
        args.sizes, args.repeat = [5_000], 1
    sizes = [s for s in args.sizes if not (args.skip_million and s >= 1_000_000)]

    print(f"islandkit {islandkit.__version__}; generate(sampling={args.sampling!r}, lloyd={args.lloyd}); "
          f"elevation noise {args.noise:g}; medians of {args.repeat} runs")
    header = (f"{'cells':>9} {'land':>8} {'generate s':>11} {'drain s':>9} {'fill s':>8} {'oracle s':>9} "
              f"{'drain/gen':>10} {'oracle/drain':>13} {'oracle/fill':>12} {'cpu o/d':>8} {'rivers':>7} {'lakes':>6}")
    print(header, flush=True)
    rows = []
    for n in sizes:
        t_gen, t_drain, t_fill, t_oracle = [], [], [], []
        # CPU seconds too: on a shared machine they show the ratio without other jobs' noise.
        c_drain, c_oracle = [], []
        run_oracle = not (args.skip_oracle_million and n >= 1_000_000)
        for r in range(args.repeat):
            tg, island = timed(lambda: islandkit.generate(seed=args.seed + r, cells=n, sampling=args.sampling,
                                                          lloyd=args.lloyd))
            t_gen.append(tg)
            border = hydrology.border_cells(island.sites.shape[0], island.edge_cells)
            z = np.asarray(island.elevation)
            if args.noise:
                rng = np.random.default_rng(args.seed + r)
                z = np.where(island.is_land, np.maximum(z + rng.normal(0.0, args.noise, z.size), 1e-3), z)
            fill_args = (z, island.is_land, border, island.neighbor_offsets, island.neighbor_cells)
            td, d = timed(lambda: hydrology.drain(
                island.sites, island.area, island.is_land, z, island.is_freshwater,
                island.neighbor_offsets, island.neighbor_cells, border,
                edge_cells=island.edge_cells, edge_corners=island.edge_corners, corners=island.corners), c_drain)
            t_drain.append(td)
            tf, (filled, _) = timed(lambda: hydrology.fill_depressions(*fill_args))
            t_fill.append(tf)
            if run_oracle:
                to, ref = timed(lambda: hydrology.priority_flood_reference(*fill_args), c_oracle)
                t_oracle.append(to)
                if not np.array_equal(ref, filled):
                    raise SystemExit(f"MST filled levels differ from the oracle at {n} cells, seed {args.seed + r}")
            land = int(island.is_land.sum())
            del island
        g, dr, fi = (statistics.median(x) for x in (t_gen, t_drain, t_fill))
        o = statistics.median(t_oracle) if t_oracle else float("nan")
        cpu_ratio = statistics.median(c_oracle) / statistics.median(c_drain) if c_oracle else float("nan")
        rows.append(f"{n:>9,} {land:>8,} {g:>11.2f} {dr:>9.3f} {fi:>8.3f} {o:>9.2f} {100 * dr / g:>9.2f}% "
                    f"{o / dr:>12.1f}x {o / fi:>11.1f}x {cpu_ratio:>7.1f}x {len(d.rivers):>7} {len(d.lakes):>6}")
        print(rows[-1], flush=True)
    print("oracle == MST filled levels exactly in every run where the oracle ran; "
          "cpu o/d = oracle / drain in process CPU seconds")


if __name__ == "__main__":
    main()
