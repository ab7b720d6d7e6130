"""The ``islandkit`` command: ``generate`` prints a summary, ``export`` writes files, ``formats`` lists them.

The export flags are built from the option groups the formats declare (:mod:`islandkit.options`):
their names, defaults, ranges and help text are written once, beside the format.

``main(argv)`` returns the exit code instead of exiting, so tests call the CLI in-process.
Exit codes: 0 success, 2 usage or config error, 1 any other failure, 130 interrupted.
Errors are one line on stderr, never a traceback.
"""
from __future__ import annotations

import argparse
import sys
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

from ._version import __version__
from .settings import ConfigError

# numpy, the config (which imports every stage) and the formats are imported where a command
# needs them: ``islandkit --version`` and ``islandkit --help`` import none of them.

__all__ = ["main"]

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141


class UsageError(Exception):
    """Bad command-line arguments (exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing a usage block and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _add_config_args(p: argparse.ArgumentParser) -> None:
    """The island flags: config file, preset, seed, ``--set``, then one flag per declared setting
    (:func:`islandkit.config.setting_infos`), grouped as the TOML tables are."""
    from .config import DEFAULT_PRESET, PRESET_ALIASES, PRESETS, IslandConfig, config_groups

    defaults = IslandConfig()
    g = p.add_argument_group("island settings (override the config file)")
    g.add_argument("--config", type=Path, metavar="FILE.toml", help="TOML config file (see samples/*.toml)")
    g.add_argument("--preset", choices=sorted([*PRESETS, *PRESET_ALIASES]), metavar="PRESET",
                   help=f"settings applied over the config: {', '.join(PRESETS)}; "
                        f"{DEFAULT_PRESET}: the default island (uplift and stream-power terrain, rivers, lakes and "
                        "rain in metres); reference: the seed report's pipeline; large: jittered hexagonal sites "
                        f"and {PRESETS['large']['lloyd_iterations']} Lloyd steps, for maps of 100,000+ cells; "
                        "natural: the seed's elevation with relief, erosion and the climate stages "
                        f"({', '.join(f'{old!r} is the old name of {new!r}' for old, new in PRESET_ALIASES.items())})")
    g.add_argument("--seed", type=int, metavar="N", help=f"random seed (default {defaults.seed})")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any setting by name, e.g. --set noise_scale=250 --set fraction=0.3 (repeatable)")
    for group, cls in config_groups().items():
        table = p.add_argument_group(f"[{group}] settings")
        for info in cls.infos():
            _add_setting_flag(table, info)


def _add_setting_flag(g, info) -> None:
    """One island setting's flag: ``--name VALUE``, or ``--name/--no-name`` for a boolean."""
    flags = [info.flag, *info.aliases]
    default = f"{info.default:g}" if isinstance(info.default, float) else info.default
    unit = f" {info.unit}" if info.unit and info.unit != "canvas units" else ""
    text = f"{info.help} ({info.allowed}{unit}; default {default}; [{info.key.split('.')[0]}] {info.name})"
    text = text.replace("%", "%%")  # argparse formats help with %
    if info.type is bool:
        g.add_argument(*flags, dest=_SETTING_DEST + info.name, action=argparse.BooleanOptionalAction, default=None,
                       help=text)
        return
    kind = info.type if info.choices is None or info.type is not str else str
    metavar = info.metavar or {int: "N", float: "X"}.get(info.type, "NAME")
    g.add_argument(*flags, dest=_SETTING_DEST + info.name, type=kind, metavar=metavar, default=None,
                   help=text)


# argparse destinations of the island settings' flags: apart from the export options' names.
_SETTING_DEST = "setting__"


def _config_from_args(args: argparse.Namespace) -> "IslandConfig":
    from .config import PRESET_ALIASES, IslandConfig

    config = IslandConfig.from_toml(args.config) if args.config is not None else IslandConfig()
    if args.preset is not None:
        preset = args.preset
        if preset in PRESET_ALIASES:
            print(f"islandkit: warning: --preset {preset} is deprecated; use --preset {PRESET_ALIASES[preset]}",
                  file=sys.stderr)
            preset = PRESET_ALIASES[preset]
        config = config.with_preset(preset)
    overrides: dict[str, Any] = {}
    for item in args.set:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set noise_scale=250")
        overrides[key.strip()] = _parse_value(raw.strip())
    if args.seed is not None:
        overrides["seed"] = args.seed
    for key, value in vars(args).items():
        if key.startswith(_SETTING_DEST) and value is not None:
            overrides[key[len(_SETTING_DEST):]] = value
    return config.replace(**overrides) if overrides else config


def _parse_value(raw: str) -> Any:
    """A --set value read as a TOML value (numbers, booleans, quoted strings); bare words stay strings."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw
    except RecursionError:
        raise UsageError(f"--set value {raw[:20]!r}...: arrays or inline tables nested too deeply") from None


def _add_export_args(p: argparse.ArgumentParser) -> list:
    """The export flags: target and formats, then one flag per declared option. Returns the options."""
    from .formats import all_option_specs, available_formats

    p.add_argument("--format", "-f", action="append", dest="formats", metavar="FMT", required=True,
                   help=f"format to write (repeatable): {', '.join(available_formats())}, or all")
    p.add_argument("--out", "-o", type=Path, default=Path("."), metavar="DIR", help="output folder (default .)")
    p.add_argument("--name", help="file stem (default island_<seed>; one starting with '-' is given as --name=-x)")
    p.add_argument("--target", choices=sorted(TARGETS), metavar="ENGINE",
                   help=f"option defaults for one engine: {', '.join(sorted(TARGETS))} (explicit flags override)")
    return _add_format_options(p)


#: --target: export option defaults per engine (README "Engine outputs" says why each).
TARGETS = {
    "godot": {"up_axis": "Y", "heightmap_format": "png16,r16", "heightmap_size": 1025, "collision": True,
              "vertex_colors": False, "gltf_quantize": False},
    # Unity: no quantization. glTFast reads KHR_mesh_quantization, but is reported (its issue #340)
    # to compute smooth normals for a primitive without any, which would round the quantized
    # terraces; the plain file carries its flat normals.
    "unity": {"up_axis": "Y", "heightmap_format": "r16", "heightmap_size": 1025, "collision": True,
              "vertex_colors": False, "gltf_quantize": False},
    "unreal": {"up_axis": "Z", "heightmap_format": "r16", "heightmap_size": 1009, "collision": True,
               "vertex_colors": False, "gltf_quantize": False},
    "blender": {"up_axis": "Z", "heightmap_format": "exr", "heightmap_size": 1025, "collision": False,
                "vertex_colors": False, "gltf_quantize": True},
    "usd": {"up_axis": "Y", "heightmap_format": "png16", "heightmap_size": 1025, "collision": True,
            "vertex_colors": True, "gltf_quantize": False},
    # Panda3D (panda3d-gltf 1.3): its loader fails on the _CELL_ID attribute ("'NoneType' object has
    # no attribute 'basename'"), ignores the node scale of KHR_mesh_quantization (the island comes in
    # 32,767x too large) and draws the collision node as a visible mesh (it knows no -colonly);
    # GeoMipTerrain reads a 2^k + 1 16-bit PNG.
    "panda3d": {"up_axis": "Z", "heightmap_format": "png16", "heightmap_size": 1025, "collision": False,
                "vertex_colors": False, "gltf_quantize": False, "cell_id": False},
}


def _target_defaults(target: str | None, given: dict, known: set, quiet: bool) -> dict:
    """``given`` over the ``--target`` profile's defaults (only options some format declares);
    says on stderr what the profile chose."""
    if target is None:
        return given
    chosen = {k: v for k, v in TARGETS[target].items() if k in known and k not in given}
    if not quiet:
        text = ", ".join(f"{k}={v}" for k, v in chosen.items()) or "nothing (every option given)"
        print(f"islandkit: --target {target}: {text}", file=sys.stderr)
    return {**chosen, **given}


def _add_format_options(p: argparse.ArgumentParser) -> list:
    """One flag per option the formats declare (export and batch alike). Returns the options."""
    from .formats import all_option_specs

    g = p.add_argument_group("format options (see 'islandkit formats' for which format reads which)")
    infos = [info for spec in all_option_specs() for info in spec.infos()]
    for info in infos:
        if info.type is bool:
            action = "store_false" if info.default else "store_true"
            g.add_argument(info.flag, dest=info.name, action=action, default=None, help=info.help)
            continue
        default = f"{info.default:g}" if isinstance(info.default, float) else info.default
        allowed = f"{info.allowed}; " if info.type is not str or info.choices is None else ""
        if info.repeatable:  # a comma list: each use of the flag adds to it
            g.add_argument(info.flag, dest=info.name, action="append", type=str, metavar=info.metavar or "VALUE",
                           default=None, help=f"{info.help} (repeatable; {allowed}default {default})")
            continue
        g.add_argument(info.flag, dest=info.name, type=info.type, metavar=info.metavar or "VALUE", default=None,
                       help=f"{info.help} ({allowed}default {default})")
    return infos


def _given_options(args: argparse.Namespace) -> dict:
    """The format options given on the command line, by name (a repeated flag's values joined with commas)."""
    given = {}
    for info in args.export_options:
        value = getattr(args, info.name)
        if value is None:
            continue
        given[info.name] = ",".join(value) if info.repeatable else value
    return given


#: The commands that generate an island: (name, help); their flags come from the declarations.
_ISLAND_COMMANDS = (("generate", "generate an island and print a summary"),
                    ("export", "generate an island and write it in one or more formats"),
                    ("batch", "generate and export many seeds into one folder, with a manifest"),
                    ("metrics", "generate an island and print geomorphic measures beside real-world ranges"))


def build_parser(command: str | None = None, *, only: bool = False) -> argparse.ArgumentParser:
    """The ``islandkit`` parser. With ``only``, the island commands other than ``command`` get
    their name and help but not their flags: building those means importing every setting and
    format declaration, which ``islandkit --help`` (``command`` None) and ``--version`` need not."""
    parser = _Parser(prog="islandkit", description="Procedural Voronoi islands for game assets.")
    parser.add_argument("--version", action="version", version=f"islandkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in _ISLAND_COMMANDS:
        p = sub.add_parser(name, help=help_text, description=help_text)
        if only and name != command:
            continue
        _add_config_args(p)
        if name == "metrics":  # -- islandkit metrics (islandkit/metrics.py) --
            p.add_argument("--json", action="store_true", help="print a JSON object (undefined measures null)")
            p.add_argument("--height-scale", type=float, default=150.0, metavar="M",
                           help="metres per elevation unit when the island has no height in metres (default 150)")
        if name == "export":
            p.set_defaults(export_options=_add_export_args(p))
        if name == "batch":  # -- islandkit batch (islandkit/batch.py) --
            from .batch import add_arguments
            from .formats import available_formats

            p.add_argument("--format", "-f", action="append", dest="formats", metavar="FMT", required=True,
                           help=f"format to write (repeatable): {', '.join(available_formats())}, or all")
            p.add_argument("--out", "-o", type=Path, required=True, metavar="DIR", help="output folder")
            add_arguments(p)
            p.set_defaults(export_options=_add_format_options(p))
        p.add_argument("--force", action="store_true",
                       help="go on when the estimated peak memory exceeds what is available (a warning, "
                            "not an error)")
        out = p.add_mutually_exclusive_group()
        out.add_argument("--quiet", "-q", action="store_true", help="no progress on stderr")
        out.add_argument("--verbose", "-v", action="store_true",
                         help="a line per island" if name == "batch" else "print per-stage timings at the end")
    view = sub.add_parser("view", help="serve a folder on 127.0.0.1 and open its page (NAME.html, index.html) "
                          "in the browser", description="serve the folder of an islandkit page (NAME.html, a "
                          "batch's index.html) on 127.0.0.1 on a free port, print the page's URL and open it in "
                          "the browser, until Ctrl-C; pages whose mesh lies beside them need this, since a page "
                          "opened from a file cannot read other files")
    view.add_argument("path", metavar="DIR_OR_FILE", help="a page, or a folder (its index.html or its only page)")
    view.add_argument("--no-open", dest="open_browser", action="store_false", help="only serve and print the URL")
    view.add_argument("--port", type=int, default=0, metavar="N", help="port to listen on (default: a free one)")
    sub.add_parser("formats", help="list the formats: files written, options read, packages needed",
                   description="list the formats: files written, options read, packages needed")
    sub.add_parser("attributes", help="list the cell attributes the stages make (a Markdown table)",
                   description="list the cell attributes the stages make (a Markdown table)")
    sub.add_parser("stages", help="list the pipeline stages in order: name: reads -> writes [settings group]",
                   description="list the pipeline stages in order: name: reads -> writes [settings group]; "
                               "~name is a value an earlier stage wrote and this one refines, name? an optional read")
    return parser


def _formats_listing() -> str:
    """``islandkit formats``: one block per format."""
    from .formats import loadable_formats, skipped_formats

    lines = []
    for fmt in loadable_formats():
        lines.append(f"{fmt.name}: {fmt.description}")
        lines.append(f"  files:   {', '.join('NAME' + s for s in fmt.suffixes)}")
        flags = [info.flag for spec in fmt.options for info in spec.infos()]
        lines.append(f"  options: {' '.join(flags) if flags else '(none)'}")
        needs = ", ".join(f"{package} ({'installed' if _importable(module) else 'missing: pip install ' + package})"
                          for module, package in fmt.requires)
        lines.append(f"  needs:   {needs or 'nothing beyond islandkit'}")
    skipped = skipped_formats()
    if skipped:
        lines.append("skipped plug-ins (not usable until fixed):")
        lines.extend(f"  {name}: {reason}" for name, reason in skipped.items())
    return "\n".join(lines)


def _check_memory(args: argparse.Namespace, config: "IslandConfig", names=(), options=None, processes: int = 1) -> None:
    """Refuse (exit 2) a run whose estimated peak memory exceeds what is available, before any
    work; with ``--force``, say so on stderr and go on (:mod:`islandkit.memory`)."""
    from .memory import check_memory

    check = check_memory(config, names, options, processes)
    if check.fits:
        return
    if args.force:
        print(f"islandkit: warning: {check.message()}; going on (--force)", file=sys.stderr)
        return
    hint = "fewer --workers, " if processes > 1 else ""
    raise UsageError(f"{check.message()}; use {hint}fewer cells or smaller textures, or --force to try anyway")


def _importable(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _summary(island, seconds: dict[str, float]) -> str:
    import numpy as np

    shares = np.bincount(island.biome, weights=island.area, minlength=len(island.biome_names)) / island.area.sum()
    lines = [
        f"islandkit {__version__}: seed {island.seed}, {island.n_cells} cells "
        f"({island.config.sites.sampling} sites, {island.config.sites.lloyd_iterations} Lloyd iterations), "
        f"canvas {island.canvas_size:g} x {island.canvas_size:g}",
        f"land {100 * island.land_fraction:.1f} % of the area, {int(island.is_land.sum())} land cells, "
        f"{int(island.is_freshwater.sum())} freshwater cells",
        "biomes present (share of the area):",
    ]
    present = [k for k in np.argsort(-shares, kind="stable") if shares[k] > 0]  # 22 in the default table: one screen
    width = max(len(island.biome_names[k]) for k in present)
    for k in present:
        lines.append(f"  {island.biome_names[k]:<{width}} {100 * shares[k]:5.1f} %")
    lines.append("timings: " + ", ".join(f"{k} {v:.3f} s" for k, v in seconds.items()))
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    if args.command == "formats":
        print(_formats_listing())
        return EXIT_OK
    if args.command == "stages":
        from .stage import describe
        from .stages import STAGES

        print("\n".join(describe(stage) for stage in STAGES))
        return EXIT_OK
    if args.command == "view":
        from .view import ViewError, serve

        if not 0 <= args.port <= 65535:
            raise UsageError(f"--port {args.port}: must be from 0 (a free port) to 65535")
        try:
            return serve(args.path, open_browser=args.open_browser, port=args.port)
        except ViewError as exc:
            raise UsageError(str(exc)) from None
    if args.command == "attributes":
        from .attributes import markdown_table
        from .pipeline import declared_attributes

        print(markdown_table(declared_attributes("cell")))
        return EXIT_OK
    from .pipeline import generate
    from .progress import StderrProgress

    config = _config_from_args(args)
    if args.command == "metrics" and not 0 < args.height_scale < float("inf"):
        raise UsageError(f"--height-scale {args.height_scale:g}: must be a finite number above 0")
    if args.command == "batch":  # -- islandkit batch (islandkit/batch.py) --
        from . import formats
        from .batch import cli_run
        from .options import ExportOptions

        options = ExportOptions(**_given_options(args))
        if args.scheduler is None:  # a cluster's memory is its workers'; each local worker holds one island
            import os

            workers = args.workers if isinstance(args.workers, int) and args.workers > 0 else (os.cpu_count() or 1)
            _check_memory(args, config, formats.resolve_formats(args.formats), options, workers)
        return cli_run(args, config, options)
    if args.command == "export":
        from . import formats
        from .options import ExportOptions

        given = _target_defaults(args.target, _given_options(args), {i.name for i in args.export_options}, args.quiet)
        options = ExportOptions(**given)
        names = formats.resolve_formats(args.formats)
        name = args.name if args.name is not None else f"island_{config.seed}"
        formats.check_target(args.out, name, names, options, "--name" if args.name is not None else "name")  # with the suffixes the options add (tiles, r16)
        formats.check_options(names, options)
        _check_memory(args, config, names, options)
    else:
        _check_memory(args, config)
    progress = StderrProgress(quiet=args.quiet)
    try:
        island = generate(config, progress=progress)
        if args.command == "generate":
            print(_summary(island, dict(island.stage_seconds)))
            return EXIT_OK
        if args.command == "metrics":  # -- islandkit metrics (islandkit/metrics.py) --
            from . import metrics

            values = metrics.island_metrics(island, height_scale=args.height_scale)
            print(metrics.to_json(values) if args.json else metrics.format_table(values))
            return EXIT_OK
        start = time.perf_counter()
        paths = formats.export_many(island, names, args.out, name, options, progress=progress)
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


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: handled as Ctrl-C is (staging folders removed, workers stopped),
    then the command exits 128 + the signal number with one line."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminate(signum, frame) -> None:
    raise Terminated(signum)


@contextmanager
def _termination_handled() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Terminated` while the command runs (``timeout``, systemd,
    container stops and cluster schedulers send SIGTERM; closing a terminal sends SIGHUP); the
    handlers before are put back after (tests call :func:`main` in-process)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {}
    for signum in (signal.SIGTERM, signal.SIGHUP):
        current = signal.getsignal(signum)
        if current == signal.SIG_IGN:  # nohup: the user asked for this signal to be ignored
            continue
        saved[signum] = current
        signal.signal(signum, _terminate)
    try:
        yield
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)


def main(argv: Sequence[str] | None = None, *, parser: argparse.ArgumentParser | None = None) -> int:
    """Run the command line; returns the exit code. ``parser``: one :func:`command_parser` built
    for ``argv`` already (the launcher builds it while it handles signals itself)."""
    with _termination_handled():
        try:
            return _main(argv, parser)
        except Terminated as exc:  # arrived between the handlers below and the return
            return _terminated(exc)


def _terminated(exc: Terminated) -> int:
    import signal

    print(f"islandkit: terminated by {signal.Signals(exc.signum).name}", file=sys.stderr)
    return 128 + exc.signum


def _command_of(argv: Sequence[str]) -> str | None:
    """The command word of ``argv``: its first argument that is not an option (the top-level
    parser takes only ``--help`` and ``--version``, neither with a value)."""
    return next((arg for arg in argv if not arg.startswith("-")), None)


def command_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    """The parser :func:`main` uses for ``argv``: only its command's flags built, so building it
    imports what that command needs (the config and its stages, the formats) and no more."""
    return build_parser(_command_of(argv), only=True)


def _main(argv: Sequence[str] | None, parser: argparse.ArgumentParser | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if parser is None:
        parser = command_parser(argv)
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
    except Terminated as exc:
        return _terminated(exc)
    except KeyboardInterrupt:
        print("islandkit: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader of stdout went away (islandkit formats | head): what was asked is done, so
        # no message; the status a process killed by SIGPIPE has, as other command-line tools.
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, no traceback
        return _report_failure(exc)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush of a closed pipe stays quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # not a real file (a test's stand-in)
        pass


def _report_failure(exc: Exception) -> int:
    from .options import ExportOptionError
    from .publish import ExportError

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
