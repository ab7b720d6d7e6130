"""The ``islandkit`` command: ``generate`` prints a summary, ``export`` writes files for engines.

``main(argv)`` returns the exit code instead of exiting, so tests call the CLI in-process.
Exit codes: 0 success, 2 usage or config error, 1 any other failure, 130 interrupted.
Errors are one line on stderr, never a traceback.
"""
from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import __version__
from .config import PRESETS, ConfigError, IslandConfig

__all__ = ["main"]

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """Bad command-line arguments (exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing a usage block and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _add_config_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("island settings (override the config file)")
    g.add_argument("--config", type=Path, metavar="FILE.toml", help="TOML config file (see samples/*.toml)")
    g.add_argument("--preset", choices=sorted(PRESETS), help="seed: the seed report's pipeline (default); "
                   "large: jittered hexagonal sites and 2 Lloyd steps, for maps of 100,000+ cells")
    g.add_argument("--seed", type=int, metavar="N", help="random seed (default 1)")
    g.add_argument("--cells", type=int, metavar="N", help="number of Voronoi cells (default 5000)")
    g.add_argument("--lloyd", type=int, metavar="N", help="Lloyd relaxation iterations (default 50)")
    g.add_argument("--sampling", choices=["uniform", "poisson", "hex"],
                   help="site sampling: uniform (default), poisson (Poisson-disk) or hex (jittered hexagonal)")
    g.add_argument("--canvas-size", type=float, metavar="UNITS", help="canvas side (default 1500)")
    g.add_argument("--threshold", type=float, metavar="T", help="land threshold (default 0.3; higher = less land)")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any config field by name, e.g. --set noise_scale=250 --set fraction=0.3 (repeatable)")


def _config_from_args(args: argparse.Namespace) -> IslandConfig:
    config = IslandConfig.from_toml(args.config) if args.config is not None else IslandConfig()
    if args.preset is not None:
        config = config.with_preset(args.preset)
    overrides: dict[str, Any] = {}
    for item in args.set:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set noise_scale=250")
        overrides[key.strip()] = _parse_value(raw.strip())
    for option, field in (("seed", "seed"), ("cells", "cells"), ("lloyd", "lloyd_iterations"),
                          ("sampling", "sampling"), ("canvas_size", "size"), ("threshold", "threshold")):
        value = getattr(args, option)
        if value is not None:
            overrides[field] = value
    return config.replace(**overrides) if overrides else config


def _parse_value(raw: str) -> Any:
    """A --set value read as a TOML value (numbers, booleans, quoted strings); bare words stay strings."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def _add_export_args(p: argparse.ArgumentParser) -> None:
    from exporters.options import HEIGHTMAP_SIZES, MESH_STYLES, UP_AXES, USD_LAYOUTS

    p.add_argument("--format", "-f", action="append", dest="formats", metavar="FMT", required=True,
                   help="format to write (repeatable): png, json, geojson, gltf, usd, usdz, or all")
    p.add_argument("--out", "-o", type=Path, default=Path("."), metavar="DIR", help="output folder (default .)")
    p.add_argument("--name", help="file stem (default island_<seed>)")
    g = p.add_argument_group("format options")
    g.add_argument("--texture-size", type=int, metavar="PX", help="biome texture side in pixels (default 2048)")
    g.add_argument("--heightmap-size", type=int, metavar="PX",
                   help=f"heightmap side, 2^k+1 from {HEIGHTMAP_SIZES[0]} to {HEIGHTMAP_SIZES[-1]} (default 1025)")
    g.add_argument("--outline", action="store_true", default=None, help="draw thin cell borders on the texture")
    g.add_argument("--freshwater", dest="show_freshwater", action="store_true", default=None,
                   help="paint freshwater cells in their own colour")
    g.add_argument("--height-scale", type=float, metavar="M", help="metres of height at elevation 1 (default 150)")
    g.add_argument("--depth-scale", type=float, metavar="F", help="sea depth as a fraction of the height scale (default 0.25)")
    g.add_argument("--meters-per-unit", type=float, metavar="M", help="metres per canvas unit (default 1)")
    g.add_argument("--mesh-style", metavar="STYLE", help=f"3D surface: {' or '.join(MESH_STYLES)} (default terraced)")
    g.add_argument("--sea", action="store_true", default=None, help="add a flat sea-level surface mesh")
    g.add_argument("--up-axis", metavar="AXIS", help=f"USD up axis: {' or '.join(UP_AXES)} (default Y)")
    g.add_argument("--gltf-separate", action="store_true", default=None,
                   help="write NAME.gltf + .bin + texture instead of one NAME.glb")
    g.add_argument("--no-vertex-colors", dest="vertex_colors", action="store_false", default=None,
                   help="glTF: leave out COLOR_0 (viewers multiply it into the texture, darkening it)")
    g.add_argument("--usd-layout", metavar="LAYOUT", help=f"USD: {' or '.join(USD_LAYOUTS)} (default layered)")


_EXPORT_OPTION_NAMES = ("texture_size", "heightmap_size", "outline", "show_freshwater", "height_scale",
                        "depth_scale", "meters_per_unit", "mesh_style", "sea", "up_axis", "gltf_separate",
                        "vertex_colors", "usd_layout")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="islandkit", description="Procedural Voronoi islands for game assets.")
    parser.add_argument("--version", action="version", version=f"islandkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in (("generate", "generate an island and print a summary"),
                            ("export", "generate an island and write it in one or more formats")):
        p = sub.add_parser(name, help=help_text, description=help_text)
        _add_config_args(p)
        if name == "export":
            _add_export_args(p)
        out = p.add_mutually_exclusive_group()
        out.add_argument("--quiet", "-q", action="store_true", help="no progress on stderr")
        out.add_argument("--verbose", "-v", action="store_true", help="print per-stage timings at the end")
    return parser


def _summary(island, seconds: dict[str, float]) -> str:
    shares = np.bincount(island.biome, weights=island.area, minlength=len(island.biome_names)) / island.area.sum()
    lines = [
        f"islandkit {__version__}: seed {island.seed}, {island.n_cells} cells "
        f"({island.config.sites.sampling} sites, {island.config.sites.lloyd_iterations} Lloyd iterations), "
        f"canvas {island.canvas_size:g} x {island.canvas_size:g}",
        f"land {100 * island.land_fraction:.1f} % of the area, {int(island.is_land.sum())} land cells, "
        f"{int(island.is_freshwater.sum())} freshwater cells",
        "biomes (share of the area):",
    ]
    for name, share in zip(island.biome_names, shares):
        lines.append(f"  {name:<17} {100 * share:5.1f} %")
    lines.append("timings: " + ", ".join(f"{k} {v:.3f} s" for k, v in seconds.items()))
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from .pipeline import generate
    from .progress import StderrProgress

    config = _config_from_args(args)
    if args.command == "export":
        import exporters

        options_given = {k: getattr(args, k) for k in _EXPORT_OPTION_NAMES if getattr(args, k) is not None}
        options = exporters.ExportOptions.from_kwargs(**options_given)
        formats = exporters.resolve_formats(args.formats)
        name = args.name if args.name is not None else f"island_{config.seed}"
        exporters.check_target(args.out, name)
    progress = StderrProgress(quiet=args.quiet)
    try:
        island = generate(config, progress=progress)
        if args.command == "generate":
            print(_summary(island, dict(island.stage_seconds)))
            return EXIT_OK
        start = time.perf_counter()
        paths = exporters.export_many(island, formats, args.out, name, options, progress=progress)
    finally:
        progress.close()
    for path in paths:
        print(path)
    if args.verbose:
        total = time.perf_counter() - progress.start
        timings = ", ".join(f"{k} {v:.3f} s" for k, v in progress.timings.items())
        print(f"islandkit: {timings}; export {time.perf_counter() - start:.3f} s; total {total:.3f} s",
              file=sys.stderr)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return _run(args)
    except SystemExit as exc:  # --help and --version exit 0 through argparse
        return int(exc.code or 0)
    except (UsageError, ConfigError) as exc:
        print(f"islandkit: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("islandkit: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, no traceback
        return _report_failure(exc)


def _report_failure(exc: Exception) -> int:
    try:
        from exporters import ExportError, ExportOptionError
    except ImportError:  # pragma: no cover - exporters is part of the same distribution
        ExportError = ExportOptionError = ()  # type: ignore[assignment,misc]
    if isinstance(exc, ExportOptionError):
        print(f"islandkit: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, (ExportError, OSError, MemoryError)):
        print(f"islandkit: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    print(f"islandkit: internal error: {type(exc).__name__}: {exc} (please report this)", file=sys.stderr)
    return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
