"""Developer commands: ``python -m islandkit.dev regenerate`` remakes every generated artefact after a change.

What it remakes, in order:

1. the JSON Schemas shipped with the exporters (``python -m exporters.regions`` and
   ``python -m exporters.geojson``: they embed every setting's declaration);
2. the generated blocks of the Markdown docs: a block starts with ``<!-- generated: NAME -->`` and
   ends with ``<!-- end generated -->``, NAME one of :data:`BLOCKS` (the attribute table, the stage
   table, the settings table);
3. the sample files under ``samples/`` that islandkit writes itself (``samples/seed7``,
   ``samples/lakes``, ``samples/previews``), by the commands ``samples/README.md`` gives. Renders made with Blender are
   not remade here.

``--check`` remakes nothing and exits 1 naming what is stale. The exporters are run as programs
(``python -m ...``), not imported: :mod:`islandkit` never imports :mod:`exporters`.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["main", "BLOCKS", "regenerate_blocks", "attributes_block", "stages_block", "settings_block"]

def _checkout(start: Path) -> Path | None:
    """The islandkit checkout holding ``start`` (a folder with pyproject.toml and islandkit/), or None."""
    for folder in (start, *start.parents):
        if (folder / "pyproject.toml").is_file() and (folder / "islandkit").is_dir():
            return folder
    return None


# The checkout this module was imported from (an editable install), else the one the command runs in.
ROOT = _checkout(Path(__file__).resolve().parent) or _checkout(Path.cwd()) or Path.cwd()
_BLOCK = re.compile(r"(<!-- generated: (?P<name>[a-z]+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)

#: The sample exports this command remakes: (output folder, islandkit arguments, files kept).
SAMPLES = (
    ("samples/seed7", ["--config", "samples/seed_defaults.toml", "--cells", "2000", "--format", "png", "--format",
                       "json", "--format", "gltf", "--texture-size", "1024", "--heightmap-size", "513", "--name", "seed7"],
     None),
    ("samples/lakes", ["--config", "samples/lakes.toml", "--format", "png", "--format", "gltf", "--texture-size",
                       "1024", "--heightmap-size", "513", "--name", "lakes"],
     ("lakes.png", "lakes.height.png", "lakes.water.png")),
    # The shaded map previews of three uplift islands (the land users see), 512 px.
    *(("samples/previews", ["--preset", "uplift", "--seed", str(seed), "--format", "preview", "--preview-size", "512",
                            "--name", f"uplift{seed}"], None) for seed in (1, 2, 4)),
)


def attributes_block() -> str:
    """The per-cell attribute table (Markdown), as ``islandkit attributes`` prints it."""
    from .attributes import markdown_table
    from .pipeline import declared_attributes

    return markdown_table(declared_attributes("cell")) + "\n"


def stages_block() -> str:
    """The pipeline table: one row per stage, what it reads and writes and its settings group."""
    from .stages import STAGES

    rows = ["| stage | reads | writes (~ refines an earlier value) | settings |", "|---|---|---|---|"]
    for stage in STAGES:
        reads = ", ".join([*(f"`{n}`" for n in stage.reads), *(f"`{n}`?" for n in stage.optional_reads)])
        writes = ", ".join(f"~`{n}`" if n in stage.updates else f"`{n}`" for n in stage.output_names)
        rows.append(f"| `{stage.name}` | {reads or '-'} | {writes} | {f'`[{stage.group}]`' if stage.group else '-'} |")
    return "\n".join(rows) + "\n"


def settings_block() -> str:
    """Every island setting: TOML key, flag, default, allowed values and unit, help."""
    from .config import setting_infos

    rows = ["| TOML key | flag | default | allowed | what it does |", "|---|---|---|---|---|"]
    for info in setting_infos():
        default = f"{info.default:g}" if isinstance(info.default, float) else str(info.default).lower() \
            if isinstance(info.default, bool) else info.default
        flags = ", ".join(f"`{f}`" for f in (info.flag, *info.aliases))
        unit = f" ({info.unit})" if info.unit else ""
        cells = (info.allowed + unit, info.help)  # a "|" in help text (|perlin|) would split the cell
        allowed, help_text = (c.replace("|", "\\|") for c in cells)
        rows.append(f"| `{info.key}` | {flags} | `{default}` | {allowed} | {help_text} |")
    return "\n".join(rows) + "\n"


#: Generated Markdown blocks by name.
BLOCKS: dict[str, Callable[[], str]] = {"attributes": attributes_block, "stages": stages_block,
                                        "settings": settings_block}


def regenerate_blocks(text: str) -> str:
    """``text`` with every generated block's body made anew (unknown names raise ValueError)."""
    def fill(match: re.Match) -> str:
        name = match["name"]
        if name not in BLOCKS:
            raise ValueError(f"unknown generated block {name!r}; known: {', '.join(BLOCKS)}")
        return match.group(1) + BLOCKS[name]() + match.group(4)

    return _BLOCK.sub(fill, text)


def _markdown_files(root: Path | None = None) -> list[Path]:
    """README.md and every Markdown file under docs/ of the checkout ``root`` (default :data:`ROOT`)."""
    root = ROOT if root is None else root
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def _write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _run(args: list[str]) -> None:
    subprocess.run([sys.executable, *args], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)


def _schemas(check: bool) -> list[str]:
    stale = []
    for module, name in (("exporters.regions", "regions"), ("exporters.geojson", "geojson"),
                         ("exporters.rivers", "rivers"), ("exporters.scatter", "scatter")):
        path = ROOT / "exporters" / "schemas" / f"{name}.schema.json"
        before = path.read_bytes() if path.exists() else b""
        _run(["-m", module])
        if path.read_bytes() != before:
            stale.append(str(path.relative_to(ROOT)))
            if check:
                _write(path, before)
    return stale


def _blocks(check: bool) -> list[str]:
    stale = []
    for path in _markdown_files():
        text = path.read_text(encoding="utf-8")
        new = regenerate_blocks(text)
        if new != text:
            stale.append(str(path.relative_to(ROOT)))
            if not check:
                _write(path, new.encode("utf-8"))
    return stale


def _samples(check: bool) -> list[str]:
    if check:
        return []  # the sample tests compare content; remaking them to compare takes minutes
    for folder, args, keep in SAMPLES:
        with tempfile.TemporaryDirectory() as tmp:
            _run(["-m", "islandkit", "export", *args, "--out", tmp, "--quiet"])
            for path in sorted(Path(tmp).iterdir()):
                if path.is_file() and (keep is None or path.name in keep):
                    _write(ROOT / folder / path.name, path.read_bytes())
    return [folder for folder, _, _ in SAMPLES]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m islandkit.dev", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    regen = sub.add_parser("regenerate", help="remake schemas, generated doc tables and samples")
    regen.add_argument("--check", action="store_true", help="remake nothing; exit 1 naming what is stale")
    regen.add_argument("--no-samples", action="store_true", help="leave the sample files alone")
    args = parser.parse_args(argv)
    if _checkout(Path(__file__).resolve().parent) is None:
        # The exporters write their schemas beside their own files: those must be the checkout's.
        print("python -m islandkit.dev: needs islandkit installed from a checkout in editable mode "
              "(pip install -e .)", file=sys.stderr)
        return 2
    stale = _schemas(args.check) + _blocks(args.check)
    if not args.no_samples:
        stale += _samples(args.check)
    if args.check:
        if stale:
            print("stale: " + ", ".join(stale) + " (run python -m islandkit.dev regenerate)", file=sys.stderr)
            return 1
        return 0
    for item in stale:
        print(f"regenerated {item}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
