"""Peak memory of a generate or export, estimated before any work, and the memory this process may use.

The estimate adds what the measured peaks (peak RSS, ``benchmarks/bench_memory.py``, which prints
each configuration's measured peak beside this estimate) grow with:

- a base of the interpreter with numpy and scipy, and each format family's own imports (usd-core
  about 100 MB, trimesh about 30 MB for stl's normals);
- per cell: the generation (about 1.5 kB a cell whatever the preset) and the export, where the
  dearest format counts whole and each further one a quarter (they share the mesh);
- per texture pixel (``texture_size`` squared): the texture, masks and the cell-of-pixel map of
  the dearest texture format whole, each further one 15 %; per heightmap pixel for ``png``.

Measured on this project's reference machine (Linux, glibc, usd-core 26, 2 cores), the estimate
lies 0-40 % above the measured peak: it is meant to refuse what cannot fit, not to predict to the MB.

What may be used is the least of ``MemAvailable`` (``/proc/meminfo``), the room left under the
process's cgroup memory limit (v2 ``memory.max``, v1 ``memory.limit_in_bytes``) and the room
left under ``RLIMIT_AS`` (``ulimit -v``). Where none of them can be read, nothing is refused.
"""
from __future__ import annotations

import os
import resource
from pathlib import Path
from typing import Any, Iterable

__all__ = ["estimate_peak_bytes", "available_bytes", "MemoryCheck", "check_memory"]

MB = 1 << 20

#: The interpreter with numpy, scipy and islandkit imported (peak RSS of a 1000-cell generate: 82 MB).
BASE_BYTES = 85 * MB
#: Generation, per cell (peak RSS 96 MB at 10,000 cells, 139 MB at 40,000, 224 MB at 100,000;
#: the natural and uplift presets 140 MB at 40,000).
GENERATE_BYTES_PER_CELL = 1_500

#: Per format: (bytes per cell of its export, bytes of its own imports, bytes per texture pixel).
#: From peak RSS at 300, 10,000, 40,000 and 100,000 cells and textures of 256 to 8192 pixels.
FORMAT_COST: dict[str, tuple[float, float, float]] = {
    "json": (500, 0, 0),
    "geojson": (1_000, 0, 0),
    "png": (0, 0, 32),  # the default island's six mask files; the reference preset's two need about 26
    "gltf": (6_500, 10 * MB, 18),
    "usd": (8_000, 100 * MB, 23),
    "usdz": (8_000, 100 * MB, 23),
    # obj, stl and ply stream the shared mesh in chunks (exporters/meshfiles.py), charged once
    # together: +54 MB over generate's peak at 40,000 cells (trimesh's exporters took 13 kB a cell).
    "meshfiles": (2_000, 30 * MB, 0),
    "html": (2_500, 0, 0),  # +78 MB over generate at 40,000 cells
    "preview": (5_500, 0, 0),  # +215 MB over generate at 40,000 cells (its own 2048 px raster)
}
#: Formats whose imports are the same packages, charged once (usd and usdz both import usd-core).
IMPORT_FAMILY = {"usd": "pxr", "usdz": "pxr"}
#: The mesh file formats, charged once together.
MESH_FILE_FORMATS = ("obj", "stl", "ply")
#: A format islandkit does not know (a plug-in) is charged like the dearest mesh format.
UNKNOWN_FORMAT_COST = (12_700, 30 * MB, 27)
#: The heightmap grid and its files, per pixel of ``heightmap_size`` squared (png).
HEIGHTMAP_BYTES_PER_PIXEL = 11
#: Share of the dearest format's per-cell and per-pixel cost that each further format adds.
FURTHER_CELL_SHARE, FURTHER_PIXEL_SHARE = 0.25, 0.15


def estimate_peak_bytes(cells: int, formats: Iterable[str] = (), texture_size: int = 0,
                        heightmap_size: int = 0) -> int:
    """Estimated peak resident memory of generating an island of ``cells`` cells and exporting
    it in ``formats`` (none: only generating) with these texture and heightmap sides, in bytes."""
    costs: list[tuple[float, float, float]] = []
    families: list[str] = []
    seen_mesh_files = False
    for name in formats:
        if name in MESH_FILE_FORMATS:
            if seen_mesh_files:
                continue
            seen_mesh_files = True
            name = "meshfiles"
        costs.append(FORMAT_COST.get(name, UNKNOWN_FORMAT_COST))
        families.append(IMPORT_FAMILY.get(name, name))
    total = BASE_BYTES + GENERATE_BYTES_PER_CELL * cells
    if costs:
        imports: dict[str, float] = {}
        for name, cost in zip(families, costs):
            imports[name] = max(imports.get(name, 0), cost[1])
        total += sum(imports.values())
        per_cell = sorted((c[0] for c in costs), reverse=True)
        total += cells * (per_cell[0] + FURTHER_CELL_SHARE * sum(per_cell[1:]))
        per_pixel = sorted((c[2] for c in costs if c[2] > 0), reverse=True)
        if per_pixel:
            total += texture_size ** 2 * (per_pixel[0] + FURTHER_PIXEL_SHARE * sum(per_pixel[1:]))
        if "png" in formats:
            total += heightmap_size ** 2 * HEIGHTMAP_BYTES_PER_PIXEL
    return int(total)


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup memory limit (the tightest of it and its parents), or None."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    rooms = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, rel = parts
        if controllers == "":  # v2
            root, limit_name, usage_name = Path("/sys/fs/cgroup"), "memory.max", "memory.current"
        elif "memory" in controllers.split(","):
            root, limit_name, usage_name = Path("/sys/fs/cgroup/memory"), "memory.limit_in_bytes", "memory.usage_in_bytes"
        else:
            continue
        here = root / rel.lstrip("/")
        while True:
            limit, usage = _read_int(here / limit_name), _read_int(here / usage_name)
            if limit is not None and usage is not None and limit < 1 << 60:
                rooms.append(max(0, limit - usage))
            if here == root or root not in here.parents:
                break
            here = here.parent
    return min(rooms) if rooms else None


def _address_space_room() -> int | None:
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return max(0, soft - int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    return soft


def available_bytes() -> tuple[int | None, str]:
    """The memory this process may still take, and where that figure comes from (None: unknown)."""
    found = [(v, what) for v, what in ((_meminfo_available(), "MemAvailable"), (_cgroup_room(), "the cgroup limit"),
                                       (_address_space_room(), "ulimit -v")) if v is not None]
    if not found:
        return None, "unknown"
    return min(found)


class MemoryCheck:
    """The estimate of one run beside the memory available: ``fits``, and a line saying both."""

    def __init__(self, need: int, available: int | None, source: str, processes: int = 1) -> None:
        self.need, self.available, self.source, self.processes = need, available, source, processes

    @property
    def fits(self) -> bool:
        return self.available is None or self.need * self.processes <= self.available

    def message(self) -> str:
        each = f"{self.processes} workers at about {_gb(self.need)} each, " if self.processes > 1 else ""
        return (f"this run needs about {_gb(self.need * self.processes)} of memory ({each}estimated from the cells, "
                f"texture and heightmap sizes and formats) but {_gb(self.available or 0)} is available "
                f"({self.source})")


def _gb(n: int) -> str:
    return f"{n / 1e9:.1f} GB" if n >= 1e8 else f"{n / 1e6:.0f} MB"


def check_memory(config: Any, formats: Iterable[str] = (), options: Any = None, processes: int = 1) -> MemoryCheck:
    """The :class:`MemoryCheck` of generating ``config`` (and exporting ``formats`` with ``options``)
    in ``processes`` processes at once."""
    formats = list(formats)
    texture = heightmap = 0
    if options is not None and formats:
        texture = int(getattr(options, "texture_size", 0) or 0)
        heightmap = int(getattr(options, "heightmap_size", 0) or 0)
    need = estimate_peak_bytes(config.sites.cells, formats, texture, heightmap)
    available, source = available_bytes()
    return MemoryCheck(need, available, source, processes)
