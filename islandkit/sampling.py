"""Site sampling for large maps: a jittered hexagonal lattice, blue noise that needs no dart throwing."""
from __future__ import annotations

import numpy as np

__all__ = ["sample_jittered_hex", "HEX_JITTER"]

#: Jitter radius as a fraction of the lattice spacing: enough to break the rows up, little enough
#: that two Lloyd steps give cells as even as 50 steps from uniform points (benchmarks/bench_export.py).
HEX_JITTER = 0.4


def sample_jittered_hex(n: int, size: float, rng: np.random.Generator, jitter: float = HEX_JITTER) -> np.ndarray:
    """``n`` sites on a hexagonal lattice over the canvas, each moved uniformly within a disc.

    The lattice is the densest even spacing of the plane, so a few Lloyd steps from it reach the
    regularity of many steps from uniform points; the jitter keeps it from reading as a grid. The
    lattice is sized for ``n`` points; the few left over (or missing) at the canvas edges are
    dropped at random (or added uniformly), and Lloyd relaxation closes the gaps.

    Returns
    -------
    sites : (n, 2) float64, in lattice row order (spatially coherent), inside ``(0, size)``
    """
    row_step = np.sqrt(np.sqrt(3.0) / 2.0 * size * size / n)
    col_step = row_step * 2.0 / np.sqrt(3.0)
    rows = int(np.ceil(size / row_step))
    cols = int(np.ceil(size / col_step))
    j, i = np.mgrid[0:rows, 0:cols]
    x = (i + 0.5 * (j % 2) + 0.25) * col_step
    y = (j + 0.5) * row_step
    lattice = np.column_stack([x.ravel(), y.ravel()])
    lattice = lattice[(lattice[:, 0] < size) & (lattice[:, 1] < size)]
    if len(lattice) > n:
        lattice = lattice[np.sort(rng.choice(len(lattice), n, replace=False))]
    elif len(lattice) < n:
        lattice = np.concatenate([lattice, rng.uniform(0.0, size, size=(n - len(lattice), 2))])
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    radius = jitter * col_step * np.sqrt(rng.uniform(0.0, 1.0, n))
    sites = lattice + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    # Jitter that comes closer than a twentieth of a spacing to an edge is mirrored back in at that
    # distance: clipping would pile sites onto the edges, and a site almost on the edge is almost
    # on its own mirror image in the cell construction, which makes needle-thin cells.
    margin = 0.05 * col_step
    sites = margin + np.abs(sites - margin)
    sites = (size - margin) - np.abs((size - margin) - sites)
    return sites
