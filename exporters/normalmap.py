"""The normal map of the heightmap surface: a 16-bit RGB PNG at heightmap size, OpenGL convention (+Y green up).

Pixel (row i, column j) is the heightmap's pixel (i, j) (:mod:`exporters.heightmap`: corner pixels
on the canvas corners). Its normal is that of the surface ``h(x, y)`` in metres, by central
differences (one-sided on the border) over the heightmap's pixel spacing in metres::

    n = normalize(-dh/dx, dh/dy, 1)      x east (right), y the image's rows (down, south)

stored as ``value = round((n + 1) / 2 * 65535)`` in R, G, B: R is +X (east, right), G is +Y
*up the image* (north: a slope falling towards the top of the image has G above one half), B is
+Z out of the ground. This is the OpenGL convention glTF's ``normalTexture`` and USD's
UsdPreviewSurface ``normal`` use; DirectX-convention engines (Unreal, and Unity's "DirectX" import
setting) want G flipped: ``G' = 65535 - G`` (Unreal's texture setting "Flip Green Channel" does it
on import). Seen as a flat square in the ground (tangent +X east, bitangent up the image), it is
also the tangent-space normal map of any mesh whose shading normals point straight up.

Pillow writes 16-bit PNG only as grayscale; :func:`rgb16_png_bytes` writes it with
:func:`exporters.pngfile.encode_png` (16-bit, colour type 2, PNG's "Up" filter on every row).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from islandkit import provenance
from islandkit.formats import shared
from islandkit.options import OptionSpec, option

from . import pngfile
from .heightmap import HeightmapOptions, shared_heightmap_metres
from .heights import HeightOptions, UnitsOptions

__all__ = ["NormalTextureOptions", "up_normals", "vertex_tangents", "texture_normal_png", "normals_of_heights", "encoded_normals_of_heights", "encode_normals", "decode_normals", "rgb16_png_bytes", "normal_map",
           "normal_png", "normal_text", "NORMAL_SUFFIX"]

#: What follows NAME in the normal map's file name.
NORMAL_SUFFIX = ".normal.png"


@dataclass(frozen=True)
class NormalTextureOptions(OptionSpec):
    """Whether the glTF and USD terrain materials read the normal map."""

    normal_texture: bool = option(False, "glTF/USD: the terrain material reads the heightmap's normal map "
                                  "(glTF normalTexture, UsdPreviewSurface normal); the terrain's top normals "
                                  "then point straight up and the map carries the shading")


def vertex_tangents(normals) -> np.ndarray:
    """glTF TANGENT of every vertex for the normal map: (v, 4) float32, the texture's +u direction
    (+X, east) made orthogonal to the normal (+Z where the normal is along X), w = +1.

    glTF's bitangent is ``cross(normal, tangent) * w``: on an up-facing top that is -Z, up the
    image (towards v = 0), which is where the map's green points (OpenGL convention)."""
    n = np.asarray(normals, dtype=np.float64)
    t = np.zeros((len(n), 3))
    t[:, 0] = 1.0
    t -= n * n[:, :1]
    length = np.linalg.norm(t, axis=1)
    flat = length < 1e-6
    t[flat] = (0.0, 0.0, 1.0)
    t[flat] -= n[flat] * n[flat, 2:3]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.column_stack([t, np.ones(len(n))]).astype(np.float32)


def texture_normal_png(island, options) -> bytes:
    """The normal map at the biome texture's size and pixel centres (what glTF and USD materials
    read with the texture's UVs: pixel k at canvas (k + 0.5) * S / size, power-of-two sides):
    16-bit PNG, computed once per export."""
    from .raster import TextureOptions

    return shared(island, "texture_normal_png", _texture_normal_png, options,
                  (TextureOptions, HeightOptions, UnitsOptions))


def _texture_normal_png(island, options) -> bytes:
    from .heightmap import surface_triangulation
    from .raster import TextureOptions

    size = options.spec(TextureOptions).texture_size
    canvas = float(island.canvas_size)
    axis = (np.arange(size) + 0.5) * (canvas / size)
    surface = surface_triangulation(island, options)
    metres = surface.weights(axis, axis).interpolate(surface.values)
    spacing = canvas * options.spec(UnitsOptions).meters_per_unit / size
    text = {**normal_text(island),
            "islandkit:pixel_to_canvas": "as NAME.png: pixel (row i, column j) centre is canvas "
                                         "((j + 0.5) * S / N, (i + 0.5) * S / N)"}
    return rgb16_png_bytes(encode_normals(normals_of_heights(metres, spacing)), text)


def up_normals(mesh):
    """``mesh`` (an :class:`~exporters.mesh.islandmesh.IslandMesh`) with the normals of its top
    surface's vertices straight up (+Y), walls and base unchanged.

    The normal map is the heightmap surface's normal seen from a flat ground (tangent +X east,
    bitangent up the image): a tangent-space map of a surface whose own normals point up. With
    the top's vertex normals up, the tangent frame a reader computes (MikkTSpace from the normals
    and ``TEXCOORD_0 = (x / S, y / S)``) is exactly that, so the map's normals are the shading
    normals; on the mesh's own tilted normals they would tilt the surface twice.
    """
    from .mesh.islandmesh import TOP

    faces, kind = np.asarray(mesh.faces), np.asarray(mesh.face_kind)
    top = np.zeros(len(mesh.vertices), dtype=bool)
    top[faces[kind == TOP].ravel()] = True
    normals = np.array(mesh.vertex_normals, dtype=np.float64)
    normals[top] = (0.0, 1.0, 0.0)
    return dataclasses.replace(mesh, vertex_normals=normals)


def normals_of_heights(metres: np.ndarray, spacing: float) -> np.ndarray:
    """Unit normals of a height grid.

    Parameters
    ----------
    metres : (h, w) float64, row = y (down), column = x (right)
    spacing : metres between neighbouring pixels

    Returns
    -------
    normals : (h, w, 3) float64, (east, up the image, out of the ground), unit length
    """
    dy, dx = np.gradient(np.asarray(metres, dtype=np.float64), spacing)
    n = np.stack([-dx, dy, np.ones_like(dx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return n


def encoded_normals_of_heights(metres: np.ndarray, spacing: float) -> np.ndarray:
    """``encode_normals(normals_of_heights(metres, spacing))`` without the (h, w, 3) float64
    intermediates: the same operations per component (the norm is sqrt((dx^2 + dy^2) + 1), as
    ``np.linalg.norm`` sums), so the same values, in about half the time: (h, w, 3) uint16."""
    dy, dx = np.gradient(np.asarray(metres, dtype=np.float64), spacing)
    norm = dx * dx
    norm += dy * dy
    norm += 1.0
    np.sqrt(norm, out=norm)
    out = np.empty(dx.shape + (3,), dtype=np.uint16)
    for k, component in enumerate((np.negative(dx, out=dx), dy, None)):
        if component is None:
            component = np.divide(1.0, norm, out=dy)  # dy is encoded already
        else:
            component /= norm
        np.clip(component, -1.0, 1.0, out=component)
        component += 1.0
        component *= 65535.0 / 2.0
        out[..., k] = np.rint(component, out=component)
    return out


def encode_normals(normals: np.ndarray) -> np.ndarray:
    """(h, w, 3) unit normals in [-1, 1] as (h, w, 3) uint16, ``round((n + 1) / 2 * 65535)``."""
    return np.rint((np.clip(normals, -1.0, 1.0) + 1.0) * (65535.0 / 2.0)).astype(np.uint16)


def decode_normals(values: np.ndarray) -> np.ndarray:
    """The inverse of :func:`encode_normals`, renormalised: (h, w, 3) float64 unit vectors."""
    n = np.asarray(values, dtype=np.float64) * (2.0 / 65535.0) - 1.0
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def rgb16_png_bytes(image: np.ndarray, text: dict[str, str] | None = None) -> bytes:
    """A (h, w, 3) uint16 array as a 16-bit RGB PNG (deterministic: no timestamp), with tEXt chunks."""
    image = np.asarray(image)
    if image.dtype != np.uint16 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"rgb16_png_bytes: needs an (h, w, 3) uint16 array, not {image.shape} {image.dtype}")
    # Up-filtered, run-length deflated: smaller than level 6 on these maps, at level 1's speed
    # (docs/benchmarks.md, "PNG encoding").
    return pngfile.encode_png(image, text, level=pngfile.RUNS_LEVEL, strategy=pngfile.RUNS)


def normal_map(island, options) -> np.ndarray:
    """The encoded normal map at heightmap size: (N, N, 3) uint16, N = ``heightmap_size``,
    read-only, computed once per export."""
    return shared(island, "normal_map", _normal_map, options, _KEY)


_KEY = (HeightmapOptions, HeightOptions, UnitsOptions)


def normal_text(island) -> dict[str, str]:
    """The tEXt chunks of the normal map (and its tiles, with their own position added)."""
    return {**provenance.text_chunks(island),
            "islandkit:image": "16-bit normal map of the heightmap surface, OpenGL convention: R = +x (east, right), "
                               "G = +y (up the image, north), B = out of the ground; n = value / 65535 * 2 - 1; "
                               "for DirectX engines flip G (65535 - G)",
            "islandkit:pixel_to_canvas": "as NAME.height.png: row i, column j samples canvas "
                                         "(j * S / (N - 1), i * S / (N - 1))"}


def _normal_map(island, options) -> np.ndarray:
    size = options.spec(HeightmapOptions).heightmap_size
    metres = shared_heightmap_metres(island, options)  # the heightmap files' own grid
    spacing = float(island.canvas_size) * options.spec(UnitsOptions).meters_per_unit / (size - 1)
    values = encoded_normals_of_heights(metres, spacing)
    values.flags.writeable = False
    return values


def normal_png(island, options) -> bytes:
    """``NAME.normal.png``'s bytes, computed once per export (the png format writes it, glTF and
    USD materials may embed or reference it)."""
    return shared(island, "normal_png", lambda i, o: rgb16_png_bytes(normal_map(i, o), normal_text(i)), options, _KEY)
