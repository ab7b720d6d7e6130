"""Relief: the seed's distance-to-sea elevation modulated by multi-octave Perlin noise, so islands get hills, valleys and hollows.

The seed report's elevation (distance to the sea) makes every island a cone, and a cone has no
depression for water to gather in. Section 9.2 of the report proposes mixing it with multi-octave
noise; this stage does that, on land only:

    e' = e * (1 + weight * n(x, y)),  renormalised so the highest land cell is 1 again,

where ``n`` is fractal Perlin noise in [-1, 1] (or, with ``ridged``, ``1 - 2|perlin|``, whose
sharp crests read as mountain chains). Multiplying by ``e`` keeps the coast at 0 and the land
above it; the sea floor is left as it was. ``weight = 0`` (the default, and the reference preset)
switches the stage off, so the seed's islands stay exactly what they were; 0.3 to 0.6 gives lakes.
"""
from __future__ import annotations

from dataclasses import dataclass

import noise
import numpy as np

from .settings import ConfigError, Settings, setting
from .stage import Stage
from .terrain import ELEVATION, noise_offsets

__all__ = ["ReliefConfig", "relief", "STAGE"]


@dataclass(frozen=True)
class ReliefConfig(Settings):
    """How strongly, and at what scale, noise reshapes the land."""

    group = "relief"
    error = ConfigError

    weight: float = setting(0.0, "how strongly Perlin noise reshapes the land's height (0: off)", low=0.0, high=0.95)
    relief_scale: float = setting(100.0, "Perlin wavelength of the relief noise", low=1e-3, high=1e7,
                                  unit="canvas units")
    relief_octaves: int = setting(4, "Perlin octaves of the relief noise", low=1, high=16)
    ridged: bool = setting(False, "ridged noise (1 - 2|perlin|): sharp crests like mountain chains")


def relief(sites: np.ndarray, is_land: np.ndarray, elevation: np.ndarray, settings: ReliefConfig,
           rng: np.random.Generator) -> np.ndarray | None:
    """The modulated elevation: (n,) float64 in [-1, 1], 0 < e <= 1 on land; None when ``weight`` is 0.

    ``weight`` below 1 keeps ``1 + weight * n`` positive, so no land cell reaches the sea level.
    """
    if settings.weight == 0.0 or not is_land.any():
        return None
    ox, oy, base = noise_offsets(rng)
    land = np.flatnonzero(is_land)
    nx = sites[land, 0] / settings.relief_scale + ox
    ny = sites[land, 1] / settings.relief_scale + oy
    field = np.fromiter(
        (noise.pnoise2(x, y, octaves=settings.relief_octaves, persistence=0.5, lacunarity=2.0, base=base)
         for x, y in zip(nx.tolist(), ny.tolist())),
        dtype=np.float64, count=len(land),
    )
    # Fractal Perlin noise rarely leaves [-0.7, 0.7]; stretch it towards [-1, 1] and clip.
    n = np.clip(field / 0.7, -1.0, 1.0)
    if settings.ridged:
        n = 1.0 - 2.0 * np.abs(n)
    result = np.array(elevation, dtype=np.float64)
    shaped = result[land] * (1.0 + settings.weight * n)
    result[land] = shaped / shaped.max()
    return result


# Its stream is derived from its name: adding it reshuffled no other stage.
STAGE = Stage("relief", relief, reads=("sites", "is_land", "elevation"), writes=(ELEVATION,), updates=("elevation",),
              group="relief", settings=ReliefConfig, random=True, optional=True)
