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
- ``NAME.height.exr``: one FLOAT channel ``Y``, metres above sea level (no mapping needed; it is in
  string header attributes ``islandkit:height_min_m`` etc. anyway, exact reprs), ZIP-compressed scanlines, written with the ASWF ``OpenEXR``
  bindings (PyPI ``OpenEXR``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["r16_bytes", "sidecar", "sidecar_bytes", "write_exr", "UNREAL_Z_RANGE_AT_100"]

#: Unreal: at Z scale 100 the 16-bit range spans 512 m (value 32768 at the landscape actor's Z).
UNREAL_Z_RANGE_AT_100 = 512.0


def r16_bytes(values: np.ndarray) -> bytes:
    """The RAW file: ``values`` (N, N) uint16 as little-endian, row 0 first."""
    return np.ascontiguousarray(values, dtype="<u2").tobytes()


def sidecar(mapping: dict, name: str, formats: tuple[str, ...], canvas: float, meters_per_unit: float,
            provenance: dict) -> dict:
    """The NAME.height.json content: what the RAW/EXR files are and how to import them.

    ``metres = value * metres_per_value + height_min_m``; the ground is ``(N - 1) * metres_per_pixel``
    metres on a side. Unreal: X/Y scale = cm per pixel, Z scale = ``span_cm * 128 / 65535`` (at
    Z scale 100 the 16-bit range is 512 m) and location Z = the height of value 32768, so every
    value lands at its metres; Unity: terrain height = span, terrain position y = ``height_min_m``.
    """
    size = int(mapping["size"])
    lo, hi = float(mapping["height_min_m"]), float(mapping["height_max_m"])
    span = hi - lo
    mpp = float(canvas) * float(meters_per_unit) / (size - 1)
    ground = mpp * (size - 1)
    files = {}
    if "r16" in formats:
        files["r16"] = f"{name}.height.r16"
    if "exr" in formats:
        files["exr"] = f"{name}.height.exr"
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
        "exr_layout": "one FLOAT channel Y, metres above sea level, row 0 first",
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


def sidecar_bytes(content: dict) -> bytes:
    return (json.dumps(content, indent=1, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def write_exr(path: Path, metres: np.ndarray, mapping: dict, text: dict[str, str]) -> Path:
    """Write ``metres`` (N, N) as a single-channel 32-bit float EXR; the mapping and ``text`` go
    into string/double header attributes named ``islandkit:...``."""
    try:
        import OpenEXR
    except ImportError:
        from islandkit.publish import ExportError

        raise ExportError("heightmap_format exr needs the Python package OpenEXR (pip install OpenEXR)") from None
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in text.items():
        header[key] = str(value)
    header["islandkit:units"] = "metres above sea level"
    # As strings (repr, exact), like the PNG's tEXt chunks: OpenEXR's float attributes are 32-bit.
    for key in ("height_min_m", "height_max_m", "metres_per_value", "pixel_spacing"):
        header[f"islandkit:{key}"] = repr(float(mapping[key]))
    header["islandkit:pixel_to_canvas"] = mapping["pixel_to_canvas"]
    pixels = np.ascontiguousarray(metres, dtype=np.float32)
    with OpenEXR.File(header, {"Y": pixels}) as exr:
        exr.write(str(path))
    return Path(path).resolve()
