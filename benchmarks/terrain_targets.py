"""Measures a preset against the terrain targets: medians over seeds at two cell counts, as ``islandkit metrics`` computes them.

Usage (from the repository root)::

    python benchmarks/terrain_targets.py [--preset default] [--seeds 1 2 3 4 5 6] [--cells 8000 50000]
                                         [--set KEY=VALUE ...] [--quick]

For every seed and cell count it generates the island, computes :func:`islandkit.metrics.island_metrics`
and the windward/leeward slope rain, then prints per-seed rows and the medians beside each target;
the comparisons between islands (land IoU between seeds; the same seed at both cell counts: land
IoU, river width, lake area and count, beach share and per-pixel biome agreement) follow.
"""
from __future__ import annotations

import argparse
import itertools
import statistics
import sys
import time
import tomllib

import numpy as np

import islandkit
from islandkit import metrics

#: (metric, test on the median, target text)
TARGETS = (
    ("strahler_max_rivers", lambda v: v >= 3, ">= 3"),
    ("largest_basin_share", lambda v: v >= 0.12, ">= 0.12"),
    ("bifurcation_ratio", lambda v: 3.0 <= v <= 5.5, "3.0-5.5"),
    ("length_ratio", lambda v: 1.5 <= v <= 3.5, "1.5-3.5"),
    ("hack_exponent", lambda v: 0.45 <= v <= 0.65, "0.45-0.65"),
    ("flint_theta", lambda v: 0.3 <= v <= 0.7, "0.3-0.7"),
    ("flint_theta_trunks", lambda v: v <= 1.0, "<= 1.0"),
    ("sinuosity", lambda v: v >= 1.15, ">= 1.15"),
    ("uphill_river_steps", lambda v: v == 0, "0"),
    ("high_lake_share", lambda v: v <= 0.35, "<= 0.35"),
    ("coast_distance_r2", lambda v: v <= 0.80, "<= 0.80"),
    ("prominent_peaks", lambda v: v >= 3, ">= 3"),
    ("steep_share", lambda v: v <= 0.10, "<= 0.10"),
    ("flat_share", lambda v: v >= 0.05, ">= 0.05"),
    ("windward_leeward", lambda v: v <= 1.6, "<= 1.6"),
    ("wettest_above_median", lambda v: v >= 0.5, ">= 0.5 (share of the wettest 5 % above the median height)"),
)


def parse_value(raw: str):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def rain_measures(island, height_scale: float) -> tuple[float, float]:
    """Windward / leeward mean rain on land slopes (land above a tenth of the relief, split at the
    median x along the wind), and the share of the wettest 5 % of land above the land's median height."""
    if "rainfall" not in island.cell_data:
        return float("nan"), float("nan")
    land = np.asarray(island.is_land)
    z = np.asarray(island.elevation) * height_scale
    rain = np.asarray(island.rainfall)
    theta = np.radians(island.config.climate.wind_direction)
    along = island.sites @ np.array([np.cos(theta), np.sin(theta)])
    slope = land & (z > 0.1 * z[land].max())
    mid = np.median(along[slope])
    ratio = rain[slope & (along < mid)].mean() / rain[slope & (along >= mid)].mean()
    wet = land & (rain >= np.quantile(rain[land], 0.95))
    above = float(np.mean(z[wet] > np.median(z[land])))
    return float(ratio), above


def generate(preset: str, seed: int, cells: int, overrides: dict):
    config = islandkit.IslandConfig(seed=seed)
    if preset != "default":
        config = config.with_preset(preset)
    return islandkit.generate(config.replace(cells=cells, **overrides))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default", help="a preset name, or default (IslandConfig())")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--cells", type=int, nargs=2, default=[8000, 50000], metavar=("COARSE", "FINE"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--height-scale", type=float, default=150.0)
    ap.add_argument("--quick", action="store_true", help="a smoke run: 2 seeds at 2000 and 4000 cells")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.cells = [1, 2], [2000, 4000]
    overrides = {}
    for item in args.set:
        key, _, raw = item.partition("=")
        overrides[key.strip()] = parse_value(raw.strip())
    islands, values = {}, {}
    for cells in args.cells:
        for seed in args.seeds:
            start = time.perf_counter()
            isl = generate(args.preset, seed, cells, overrides)
            m = metrics.island_metrics(isl, height_scale=args.height_scale)
            m["windward_leeward"], m["wettest_above_median"] = rain_measures(isl, args.height_scale)
            m["max_river_width"] = float(np.max(isl.river_width)) if "river_width" in isl.cell_data else np.nan
            m["lake_area"] = float(m["lake_area_share"] * isl.area[isl.is_land].sum())
            islands[seed, cells], values[seed, cells] = isl, m
            report = isl.products.get("landscape_report", {})
            print(f"seed {seed:>3} cells {cells:>6} ({time.perf_counter() - start:5.1f} s"
                  + (f", {report.get('iterations', report.get('steps'))} {'network iterations' if 'iterations' in report else 'steps'}"
                     f", last max|dz| {report.get('max_change_m', 0):.3g} m, relief {report.get('relief_m', 0):.0f} m"
                     if report else "")
                  + "): " + " ".join(f"{name}={m[name]:.3g}" for name, _, _ in TARGETS), flush=True)
    print(f"\nmedians over seeds {args.seeds}, preset {args.preset} {' '.join(args.set)}")
    ok_all = True
    for name, test, text in TARGETS:
        row = []
        for cells in args.cells:
            vals = [values[s, cells][name] for s in args.seeds if np.isfinite(values[s, cells][name])]
            med = statistics.median(vals) if vals else float("nan")
            good = bool(vals) and test(med)
            ok_all &= good
            row.append(f"{cells}: {med:8.3g} {'ok' if good else 'MISS'}")
        print(f"  {name:<22} target {text:<10} " + "   ".join(row))
    coarse, fine = args.cells
    ious = [metrics.land_iou(islands[a, coarse], islands[b, coarse]) for a, b in itertools.combinations(args.seeds, 2)]
    print(f"  land IoU between seeds    target <= 0.60 median {statistics.median(ious):.3f}")
    same = {
        "land IoU": [metrics.land_iou(islands[s, coarse], islands[s, fine]) for s in args.seeds],
        "biome agreement": [metrics.biome_agreement(islands[s, coarse], islands[s, fine]) for s in args.seeds],
    }
    for name, key in (("max river width ratio", "max_river_width"), ("lake area ratio", "lake_area"),
                      ("lake count ratio", "lake_count"), ("beach share ratio", "beach_share")):
        same[name] = [values[s, fine][key] / values[s, coarse][key] for s in args.seeds
                      if values[s, coarse][key] and np.isfinite(values[s, coarse][key])]
    for name, vals in same.items():
        print(f"  {name:<25} {fine} vs {coarse}: median {statistics.median(vals) if vals else float('nan'):.3f}"
              f"  ({', '.join(f'{v:.2f}' for v in vals)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
