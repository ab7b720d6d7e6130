"""Cell elevation in metres: the one height rule the heightmap and the 3D meshes share."""
from __future__ import annotations

import numpy as np

__all__ = ["elevation_to_metres"]


def elevation_to_metres(elevation: np.ndarray, options) -> np.ndarray:
    """Metres above sea level for elevations in [-1, 1].

    Land (``e > 0``) rises to ``height_scale`` at ``e = 1``; the sea floor (``e < 0``) sinks to
    ``-depth_scale * height_scale`` at ``e = -1``, so both follow one scale and the coast is at 0 m.

    Parameters
    ----------
    elevation : (n,) float64, ``island.elevation`` or values interpolated from it
    options : ExportOptions (``height_scale``, ``depth_scale``)

    Returns
    -------
    metres : (n,) float64
    """
    e = np.asarray(elevation, dtype=np.float64)
    return np.where(e > 0.0, e, e * options.depth_scale) * options.height_scale
