"""Colour conversions of the mesh family: sRGB to linear, for formats that want linear vertex colour.

The vertex colours of :class:`~exporters.mesh.islandmesh.IslandMesh` are the 8-bit biome colours
(sRGB) over 255; glTF ``COLOR_0`` and USD ``displayColor`` want linear RGB, which
:func:`_linear_colors` gives a chunk of rows at a time by table lookup.
"""
from __future__ import annotations

import numpy as np

__all__ = ["srgb_to_linear"]

def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (IEC 61966-2-1), elementwise on values in [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)

#: The float32 values ``k / 255`` (k = 0..255) and their linear counterparts: the vertex colours
#: are 8-bit biome colours over 255, so the transfer function is looked up, not evaluated per vertex.
_BYTE_LEVELS = (np.arange(256) / 255.0).astype(np.float32)
_BYTE_LEVELS_LINEAR = srgb_to_linear(_BYTE_LEVELS)
_COLOR_CHUNK = 1 << 20


def _linear_colors(srgb: np.ndarray) -> np.ndarray:
    """``srgb`` (v, 4) float32 with RGB made linear, in row chunks: a 256-entry table lookup where
    a value is exactly ``k / 255`` in float32 (always, for the biome colours), else the formula.
    Both give the same float32 bits, since :func:`srgb_to_linear` works value by value."""
    out = np.array(srgb, dtype=np.float32, copy=True)
    for lo in range(0, len(out), _COLOR_CHUNK):
        rgb = out[lo : lo + _COLOR_CHUNK, :3]
        code = np.rint(rgb * np.float32(255.0))
        np.clip(code, 0, 255, out=code)
        code = code.astype(np.uint8)
        if np.array_equal(_BYTE_LEVELS[code], rgb):
            rgb[...] = _BYTE_LEVELS_LINEAR[code]
        else:
            rgb[...] = srgb_to_linear(rgb)
    return out
