"""Format registry and export entry points: an Island in, the files engines and pipelines import out.

Each format lives in its own module with a ``write(island, folder, name, options)`` function that
writes plain files into ``folder`` and returns their paths. The registry below names those
modules; they are imported only when used, so a format whose package is missing (usd-core,
trimesh) fails with a message saying what to install while every other format keeps working.

All files of one export are written to a hidden staging folder first and renamed into place only
when every requested format has finished, so a failure leaves nothing half-written.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from ._files import ExportError, check_name, check_out_dir, publish, staging_dir
from ._memo import shared_work
from ._report import reporting
from .options import ExportOptionError, ExportOptions

__all__ = [
    "export",
    "export_many",
    "available_formats",
    "register_format",
    "resolve_formats",
    "check_target",
    "Format",
    "ExportOptions",
    "ExportError",
    "ExportOptionError",
    "UnknownFormatError",
]

Writer = Callable[..., list[Path]]


class UnknownFormatError(ExportOptionError):
    """A format name that is not registered; the message lists the registered ones."""


@dataclass(frozen=True)
class Format:
    """One registered format.

    ``writer`` is a callable or a ``"module:function"`` string imported on first use;
    ``requires`` maps import names to the pip package that provides them.
    """

    name: str
    suffixes: tuple[str, ...]
    description: str
    writer: Writer | str
    requires: tuple[tuple[str, str], ...] = ()

    def load(self) -> Writer:
        if callable(self.writer):
            return self.writer
        module_name, _, func = self.writer.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            missing = getattr(exc, "name", None) or ""
            for import_name, package in self.requires:
                if missing == import_name or missing.startswith(import_name + "."):
                    raise ExportError(
                        f"format {self.name!r} needs the Python package {package} "
                        f"(pip install {package}); the other formats work without it"
                    ) from None
            raise
        return getattr(module, func)


_FORMATS: dict[str, Format] = {}


def register_format(
    name: str,
    suffixes: Iterable[str],
    writer: Writer | str,
    description: str = "",
    requires: Iterable[tuple[str, str]] = (),
) -> None:
    """Add a format (or replace one of the same name), in the style of meshio's registry."""
    _FORMATS[name] = Format(name, tuple(suffixes), description, writer, tuple(requires))


def available_formats() -> list[str]:
    """Registered format names, in registration order."""
    return list(_FORMATS)


def resolve_formats(formats: Iterable[str]) -> list[str]:
    """Expand ``all``, drop repeats, and reject unknown names (listing the valid ones)."""
    result: list[str] = []
    for fmt in formats:
        names = available_formats() if fmt == "all" else [fmt]
        for name in names:
            if name not in _FORMATS:
                raise UnknownFormatError(
                    f"unknown format {fmt!r}; available: {', '.join(available_formats())}, all"
                )
            if name not in result:
                result.append(name)
    return result


def check_target(out_dir: str | Path, name: str) -> None:
    """Raise :class:`ExportOptionError` unless ``name`` is a plain file stem and ``out_dir`` is a
    folder or does not exist yet. Called before any work, so a bad target costs nothing."""
    try:
        check_name(name)
        check_out_dir(Path(out_dir))
    except ValueError as exc:
        raise ExportOptionError(str(exc)) from None


def export(island: Any, fmt: str, out_dir: str | Path = ".", name: str | None = None, **options: Any) -> list[Path]:
    """Write ``island`` in one format (or ``"all"``) and return every file written.

    Parameters
    ----------
    island : islandkit.Island
    fmt : a name from :func:`available_formats`, or ``"all"``
    out_dir : folder for the files; created if missing
    name : file stem, default ``island_<seed>``
    **options : fields of :class:`ExportOptions` (``texture_size=1024``, ``mesh_style="smooth"``)
    """
    return export_many(island, [fmt], out_dir, name, ExportOptions.from_kwargs(**options))


def export_many(
    island: Any,
    formats: Iterable[str],
    out_dir: str | Path = ".",
    name: str | None = None,
    options: ExportOptions | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[Path]:
    """Write several formats as one export: all of them land, or none does.

    ``progress(stage, done, total)`` is called with ``stage = "export <format>"`` as each format
    finishes. Raises :class:`ExportOptionError` (bad arguments, nothing written) or
    :class:`ExportError` (a failure while writing, nothing written).
    """
    names = resolve_formats(formats)
    options = options or ExportOptions()
    name = f"island_{island.seed}" if name is None else name
    out_dir = Path(out_dir)
    check_target(out_dir, name)
    writers = [(fmt, _FORMATS[fmt].load()) for fmt in names]
    with staging_dir(out_dir) as stage, shared_work(), reporting(progress):
        staged: list[Path] = []
        for fmt, write in writers:
            try:
                staged.extend(write(island, stage, name, options))
            except OSError as exc:
                raise ExportError(f"writing {fmt} failed: {exc.strerror or exc}") from None
            if progress is not None:
                progress(f"export {fmt}", 1, 1)
        return publish(stage, staged, out_dir)


# Built-in formats. Writers are imported on first use (see Format.load).
_TRIMESH = (("trimesh", "trimesh"),)
_PXR = (("pxr", "usd-core"),)
register_format("png", (".png", ".height.png", ".masks0.png"), "exporters.png:write",
                "biome texture, 16-bit heightmap and RGBA biome masks (splat maps)")
register_format("json", (".regions.json",), "exporters.regions:write",
                "region list: every cell with polygon, neighbours and attributes")
register_format("geojson", (".geojson",), "exporters.geojson:write",
                "GeoJSON FeatureCollection, one polygon per cell (local canvas frame)")
register_format("gltf", (".glb", ".gltf"), "exporters.gltf:write",
                "elevation mesh as binary glTF 2.0 with embedded biome texture", _TRIMESH)
register_format("usd", (".usda", ".usdc"), "exporters.usd:write",
                "layered USD asset: interface layer with geometry and material payload layers", _TRIMESH + _PXR)
register_format("usdz", (".usdz",), "exporters.usd:write_usdz",
                "the USD asset packed into one .usdz archive", _TRIMESH + _PXR)
