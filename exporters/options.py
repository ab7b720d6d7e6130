"""Export options shared by every format, validated once before anything is generated or written."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

__all__ = ["ExportOptions", "ExportOptionError", "HEIGHTMAP_SIZES", "MESH_STYLES", "UP_AXES", "USD_LAYOUTS"]

#: Heightmap sides Unity terrain accepts: 2**k + 1 from 33 to 4097.
HEIGHTMAP_SIZES = tuple(2**k + 1 for k in range(5, 13))
MESH_STYLES = ("terraced", "smooth")
UP_AXES = ("Y", "Z")
USD_LAYOUTS = ("layered", "single")
MIN_TEXTURE_SIZE = 16
MAX_TEXTURE_SIZE = 16384


class ExportOptionError(ValueError):
    """An export option that is not allowed; the message names it and says what is."""


@dataclass(frozen=True)
class ExportOptions:
    """Options every writer receives; each format reads the ones that concern it.

    Attributes
    ----------
    texture_size : side of the square biome texture in pixels (``--texture-size``)
    heightmap_size : side of the square 16-bit heightmap, 2**k + 1 (``--heightmap-size``)
    outline : draw thin cell borders on the texture (``--outline``)
    show_freshwater : paint freshwater cells in their own colour (``--freshwater``)
    height_scale : metres of height at elevation 1; sea floor at -depth_scale * height_scale
    depth_scale : sea depth at elevation -1 as a fraction of ``height_scale``
    meters_per_unit : metres per canvas unit in the 3D formats
    mesh_style : ``terraced`` (flat cell prisms) or ``smooth`` (a surface through the corners)
    sea : add a flat sea-level surface as its own mesh (``--sea``)
    up_axis : USD stage up axis (glTF is always +Y up)
    gltf_separate : write ``NAME.gltf`` + ``.bin`` + texture instead of one ``NAME.glb``
    vertex_colors : also write the biome colours as glTF ``COLOR_0`` (viewers multiply it into
        the texture, which darkens the look; off keeps the texture's exact colours)
    usd_layout : ``layered`` (interface + payload layers) or ``single`` (one ``NAME.usdc``)
    """

    texture_size: int = 2048
    heightmap_size: int = 1025
    outline: bool = False
    show_freshwater: bool = False
    height_scale: float = 150.0
    depth_scale: float = 0.25
    meters_per_unit: float = 1.0
    mesh_style: str = "terraced"
    sea: bool = False
    up_axis: str = "Y"
    gltf_separate: bool = False
    vertex_colors: bool = True
    usd_layout: str = "layered"

    def __post_init__(self) -> None:
        _int_in("texture_size", self.texture_size, MIN_TEXTURE_SIZE, MAX_TEXTURE_SIZE)
        if isinstance(self.heightmap_size, bool) or not isinstance(self.heightmap_size, int) or (
            self.heightmap_size not in HEIGHTMAP_SIZES
        ):
            raise ExportOptionError(
                f"heightmap_size = {self.heightmap_size!r}: must be 2^k + 1, one of "
                + ", ".join(map(str, HEIGHTMAP_SIZES))
            )
        for flag in ("outline", "show_freshwater", "sea", "gltf_separate", "vertex_colors"):
            if not isinstance(getattr(self, flag), bool):
                raise ExportOptionError(f"{flag} = {getattr(self, flag)!r}: must be true or false")
        _float_in("height_scale", self.height_scale, 0.0, 1e6)
        _float_in("depth_scale", self.depth_scale, 0.0, 100.0)
        _float_in("meters_per_unit", self.meters_per_unit, 0.0, 1e6)
        _choice("mesh_style", self.mesh_style, MESH_STYLES)
        _choice("up_axis", self.up_axis, UP_AXES)
        _choice("usd_layout", self.usd_layout, USD_LAYOUTS)

    @classmethod
    def from_kwargs(cls, **options: Any) -> "ExportOptions":
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in options if k not in names]
        if unknown:
            raise ExportOptionError(f"unknown export option {unknown[0]!r}; allowed: {', '.join(names)}")
        return cls(**options)


def _int_in(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ExportOptionError(f"{name} = {value!r}: must be an integer from {lo} to {hi}")


def _float_in(name: str, value: Any, lo: float, hi: float) -> None:
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value) and lo < value <= hi
    if not ok:
        raise ExportOptionError(f"{name} = {value!r}: must be a finite number > {lo:g} and <= {hi:g}")


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ExportOptionError(f"{name} = {value!r}: must be one of {', '.join(choices)}")
