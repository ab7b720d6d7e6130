"""Engine heightmap files beside ``NAME.height.png``: 16-bit RAW (``.r16``) with a JSON sidecar, and 32-bit float EXR.

Written by the png format when ``heightmap_format`` asks (:mod:`exporters.png`); all three files hold
the same grid as the PNG (:mod:`exporters.heightmap`: (2^k + 1) or Unreal-size square, corner pixels
on the canvas corners, row 0 at canvas y = 0).

- ``NAME.height.r16``: little-endian unsigned 16-bit, row-major, row 0 first, no header: exactly
  ``N * N * 2`` bytes, the PNG's very values. Unity (Terrain > Import Raw: Depth 16 bit, Byte Order
  Windows) and Unreal (Landscape > Import from File) read it.
- ``NAME.height.json``: the sidecar: size, the metres mapping of
  :func:`exporters.heightmap.heightmap_mapping`, the ground size, and the settings to type into
  Unity's and Unreal's import dialogs (:func:`sidecar`).
- ``NAME.height.exr``: one FLOAT channel ``Y`` (heightmap_format exr; with exr16 one HALF channel,
  16-bit float: 11 significant bits, so steps of 1/16 m between 64 and 128 m, 1/8 m up to 256 m),
  metres above sea level (no mapping needed; it is in string header attributes
  ``islandkit:height_min_m`` etc. anyway, exact reprs), ZIP-compressed scanlines, written with the
  ASWF ``OpenEXR`` bindings (PyPI ``OpenEXR``).

For ``tiles`` K > 1, :func:`exr_tiles` and :func:`raw_tiles` give every tile (column i, row j;
:mod:`exporters.tiles`) the same files, ``NAME_x{i}_y{j}.height.exr`` / ``.height.r16`` /
``.height.json``, cut from the very grid like the png16 tiles: (N - 1) / K + 1 square, neighbours
sharing their border row and column; each tile's sidecar gives its own size and import settings
and, under ``tile``, where it lies in the untiled heightmap.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["r16_bytes", "sidecar", "sidecar_bytes", "write_exr", "write_channel_exr", "exr_tiles", "raw_tiles", "tile_sidecar",
           "UNREAL_Z_RANGE_AT_100"]

#: Unreal: at Z scale 100 the 16-bit range spans 512 m (value 32768 at the landscape actor's Z).
UNREAL_Z_RANGE_AT_100 = 512.0


def r16_bytes(values: np.ndarray) -> bytes:
    """The RAW file: ``values`` (N, N) uint16 as little-endian, row 0 first."""
    return np.ascontiguousarray(values, dtype="<u2").tobytes()


def sidecar(mapping: dict, name: str, formats: tuple[str, ...], canvas: float, meters_per_unit: float,
            provenance: dict, size: int | None = None) -> dict:
    """The NAME.height.json content: what the RAW/EXR files are and how to import them.

    ``metres = value * metres_per_value + height_min_m``; the ground is ``(N - 1) * metres_per_pixel``
    metres on a side. Unreal: X/Y scale = cm per pixel, Z scale = ``span_cm * 128 / 65535`` (at
    Z scale 100 the 16-bit range is 512 m) and location Z = the height of value 32768, so every
    value lands at its metres; Unity: terrain height = span, terrain position y = ``height_min_m``.
    """
    whole = int(mapping["size"])
    size = whole if size is None else int(size)  # a tile's side (:func:`tile_sidecar`)
    lo, hi = float(mapping["height_min_m"]), float(mapping["height_max_m"])
    span = hi - lo
    mpp = float(canvas) * float(meters_per_unit) / (whole - 1)
    ground = mpp * (size - 1)
    files = {}
    if "r16" in formats:
        files["r16"] = f"{name}.height.r16"
    exr = next((kind for kind in formats if kind in ("exr", "exr16")), None)
    if exr is not None:
        files[exr] = f"{name}.height.exr"
    if "png16" in formats:
        files["png16"] = f"{name}.height.png"
    mapping = {k: v for k, v in mapping.items() if k != "file_suffix"}
    return {
        "format": "islandkit.heightmap",
        "format_version": 1,
        **provenance,
        "files": files,
        "size": size,
        "r16_layout": "uint16 little-endian, row-major, row 0 first (canvas y = 0, the texture's top), "
                      "no header: size * size * 2 bytes",
        "exr_layout": ("one HALF (16-bit float) channel Y" if exr == "exr16" else "one FLOAT channel Y")
                      + ", metres above sea level, row 0 first",
        "mapping": mapping,
        "metres_per_pixel": mpp,
        "ground_size_m": ground,
        "unity": {
            "dialog": "Terrain > Import Raw",
            "depth": "Bit 16",
            "byte_order": "Windows",
            "width": size,
            "height": size,
            "flip_vertically": False,
            "terrain_size": [ground, span, ground],
            "terrain_height": span,
            "terrain_position_y": lo,
        },
        "unreal": {
            "dialog": "Landscape mode > Manage > Import from File (.r16)",
            "resolution": [size, size],
            "scale_cm": [mpp * 100.0, mpp * 100.0, span * 100.0 * 128.0 / 65535.0],
            "location_z_cm": (lo + 32768.0 * span / 65535.0) * 100.0,
            "z_range_m_at_scale_100": UNREAL_Z_RANGE_AT_100,
        },
    }


def tile_sidecar(content: dict, name: str, i: int, j: int, k: int, rows: tuple[int, int],
                 columns: tuple[int, int]) -> dict:
    """The sidecar of tile (column ``i``, row ``j``) of ``k`` x ``k``, from the untiled file's
    (:func:`sidecar`, called with ``size`` the tile's side): its own files and, under ``tile``,
    the pixel ``rows`` and ``columns`` of the untiled heightmap it holds (given as ``(lo, hi)``,
    hi excluded; written inclusive) and where its first pixel lies in metres from the canvas
    corner (x right, y down, as the texture)."""
    from .tiles import tile_suffix

    stem = f"{name}{tile_suffix(i, j)}"
    mpp = content["metres_per_pixel"]
    out = dict(content)
    out["files"] = {kind: f"{stem}{file[len(name):]}" for kind, file in content["files"].items()}
    out["tile"] = {
        "x": i, "y": j, "tiles": k,
        "rows": [rows[0], rows[1] - 1], "columns": [columns[0], columns[1] - 1],
        "of": f"{name}.height.json",
        "origin_m": [columns[0] * mpp, rows[0] * mpp],
        "layout": "rows and columns (inclusive) of the untiled heightmap; neighbouring tiles share their border "
                  "row and column; mapping is the untiled heightmap's",
    }
    return out


def exr_tiles(folder: Path, name: str, metres: np.ndarray, mapping: dict, text: dict[str, str],
              k: int, *, half: bool = False) -> list[tuple[Path, None]]:
    """Write ``NAME_x{i}_y{j}.height.exr`` of every tile of ``metres`` (the untiled (N, N) grid,
    :func:`exporters.tiles.heightmap_ranges`); ``[(path, None)]``, nothing when ``k`` is 1."""
    from .tiles import heightmap_ranges, tile_indices, tile_suffix

    if k == 1:
        return []
    ranges = heightmap_ranges(metres.shape[0], k)
    out = []
    for i, j in tile_indices(k):
        (r0, r1), (c0, c1) = ranges[j], ranges[i]
        where = {"islandkit:tile": f"x={i} y={j} of {k} x {k}",
                 "islandkit:tile_pixels": f"rows {r0}..{r1 - 1}, columns {c0}..{c1 - 1} of the untiled heightmap "
                                          "(neighbouring tiles share their border row and column)"}
        path = Path(folder) / f"{name}{tile_suffix(i, j)}.height.exr"
        write_exr(path, metres[r0:r1, c0:c1], mapping, {**text, **where}, half=half)
        out.append((path, None))
    return out


def raw_tiles(folder: Path, name: str, formats: tuple[str, ...], values: np.ndarray, mapping: dict, canvas: float,
              meters_per_unit: float, provenance: dict, k: int) -> list[tuple[Path, bytes]]:
    """``NAME_x{i}_y{j}.height.r16`` (with r16) and ``.height.json`` (with r16, exr or exr16) of every tile
    of ``values`` (the untiled (N, N) uint16 grid), as ``[(path, bytes)]``; ``mapping`` to
    ``provenance`` are :func:`sidecar`'s arguments for the untiled file. Nothing when ``k`` is 1."""
    from .tiles import heightmap_ranges, tile_indices, tile_suffix

    if k == 1 or not ({"r16", "exr", "exr16"} & set(formats)):
        return []
    ranges = heightmap_ranges(values.shape[0], k)
    side = ranges[0][1] - ranges[0][0]
    meta = sidecar(mapping, name, formats, canvas, meters_per_unit, provenance, size=side)
    out = []
    for i, j in tile_indices(k):
        (r0, r1), (c0, c1) = ranges[j], ranges[i]
        stem = Path(folder) / f"{name}{tile_suffix(i, j)}"
        if "r16" in formats:
            out.append((stem.with_name(stem.name + ".height.r16"), r16_bytes(values[r0:r1, c0:c1])))
        tile = tile_sidecar(meta, name, i, j, k, (r0, r1), (c0, c1))
        out.append((stem.with_name(stem.name + ".height.json"), sidecar_bytes(tile)))
    return out


def sidecar_bytes(content: dict) -> bytes:
    return (json.dumps(content, indent=1, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def write_exr(path: Path, metres: np.ndarray, mapping: dict, text: dict[str, str], *, half: bool = False) -> Path:
    """Write ``metres`` (N, N) as a single-channel EXR, 32-bit float (or with ``half`` 16-bit half
    float, heightmap_format exr16); the mapping and ``text`` go into string header attributes
    named ``islandkit:...``."""
    header = dict(text)
    header["islandkit:units"] = "metres above sea level"
    # As strings (repr, exact), like the PNG's tEXt chunks: OpenEXR's float attributes are 32-bit.
    for key in ("height_min_m", "height_max_m", "metres_per_value", "pixel_spacing"):
        header[f"islandkit:{key}"] = repr(float(mapping[key]))
    header["islandkit:pixel_to_canvas"] = mapping["pixel_to_canvas"]
    return write_channel_exr(path, metres, header, half=half)


def write_channel_exr(path: Path, values: np.ndarray, text: dict[str, str], *, half: bool = False) -> Path:
    """Write ``values`` (h, w) as a one-channel (``Y``) scanline EXR, ZIP-compressed, FLOAT or with
    ``half`` HALF pixels (numpy float16: 11 significant bits, about 3 decimal digits), ``text`` as
    string header attributes. Shared by the heightmap and the masks format's EXR files."""
    try:
        import OpenEXR
    except ImportError:
        from islandkit.publish import ExportError

        raise ExportError("EXR files need the Python package OpenEXR (pip install OpenEXR)") from None
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in text.items():
        header[key] = str(value)
    pixels = np.ascontiguousarray(values, dtype=np.float16 if half else np.float32)
    with OpenEXR.File(header, {"Y": pixels}) as exr:
        exr.write(str(path))
    return Path(path).resolve()
