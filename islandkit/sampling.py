"""Site sampling: uniform points, Poisson-disk blue noise, and a jittered hexagonal lattice for big maps."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .limits import MAX_CELLS, MIN_CELLS, PEAK_BYTES_PER_CELL
from .settings import ConfigError, Settings, setting
from .stage import Stage

__all__ = ["sample_uniform", "sample_poisson_disk", "sample_jittered_hex", "spatially_ordered", "keep_inside",
           "HEX_JITTER", "SAMPLERS", "SitesConfig", "sample_sites", "STAGE"]

# Sites are kept this far (relative to the canvas size) from the edges, so no site coincides
# with its own mirror image in the cell construction (Qhull would drop the duplicate and the cell).
_EDGE_GAP = 1e-9

def sample_uniform(n: int, size: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` sites uniformly distributed in the canvas ``[0, size]^2``.

    Returns
    -------
    sites : (n, 2) float64
    """
    sites = rng.uniform(0.0, size, size=(n, 2))
    return keep_inside(spatially_ordered(sites, size), size)


def sample_poisson_disk(n: int, size: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` blue-noise sites: no two closer than a radius ``r`` chosen so that ``n`` fit easily.

    Parallel dart throwing on a background grid of squares ``r / sqrt(2)`` wide, so each square
    holds at most one site and a conflict can only come from the 5 x 5 squares around it. The
    squares are swept in nine phases (row and column modulo 3): squares of one phase are three
    apart, so their candidates cannot conflict with each other and a whole phase is tested at
    once. Each round throws one candidate into every empty square, phase by phase, until ``n``
    sites are accepted. Every phase spans the whole canvas, so stopping part-way through a round
    leaves no region favoured. Should the canvas saturate first, ``r`` shrinks by 5 %.

    Returns
    -------
    sites : (n, 2) float64
    """
    # Random sequential addition saturates at a disc packing density of about 0.547; aiming at 0.4
    # reaches n sites after a modest number of rounds.
    radius = float(np.sqrt(4.0 * 0.40 * size * size / (np.pi * n)))
    while True:
        sites = _dart_throwing(n, size, radius, rng)
        if sites is not None:
            return keep_inside(spatially_ordered(sites, size), size)
        radius *= 0.95


def _dart_throwing(n: int, size: float, radius: float, rng: np.random.Generator) -> np.ndarray | None:
    square = radius / np.sqrt(2.0)
    g = int(np.ceil(size / square))
    pad = 2
    # owner[i + pad, j + pad] is the site in square (i, j) (column i along x), or -1.
    owner = np.full((g + 2 * pad, g + 2 * pad), -1, dtype=np.int64)
    xy = np.empty((n, 2))
    count = 0
    offsets = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3) if (di, dj) != (0, 0)]
    phases = [(a, b) for a in range(3) for b in range(3)]
    idle_rounds = 0
    while count < n:
        accepted_this_round = 0
        for a, b in phases:
            free = owner[pad + a : pad + g : 3, pad + b : pad + g : 3] < 0
            fi, fj = np.nonzero(free)
            if len(fi) == 0:
                continue
            i, j = fi * 3 + a, fj * 3 + b
            cand = (np.column_stack([i, j]) + rng.random((len(i), 2))) * square
            ok = (cand[:, 0] < size) & (cand[:, 1] < size)
            for di, dj in offsets:
                other = owner[i + pad + di, j + pad + dj]
                has = other >= 0
                if not has.any():
                    continue
                d2 = ((cand[has] - xy[other[has]]) ** 2).sum(axis=1)
                ok[np.flatnonzero(has)[d2 < radius * radius]] = False
            take = np.flatnonzero(ok)[: n - count]
            owner[i[take] + pad, j[take] + pad] = np.arange(count, count + len(take))
            xy[count : count + len(take)] = cand[take]
            count += len(take)
            accepted_this_round += len(take)
            if count == n:
                return xy
        idle_rounds = idle_rounds + 1 if accepted_this_round < max(1, n // 10000) else 0
        if idle_rounds >= 3:
            return None
    return xy


def spatially_ordered(sites: np.ndarray, size: float) -> np.ndarray:
    """The sites in serpentine row order over a grid of about two sites per square.

    Neighbouring cells get nearby indices: Qhull triangulates such input about 10-25 % faster
    (fewer cache misses), and so do later per-cell gathers in the exporters.
    """
    rows = max(1, int(np.sqrt(len(sites) / 2.0)))
    g = np.minimum((sites / size * rows).astype(np.int64), rows - 1)
    along = np.where(g[:, 1] % 2 == 0, sites[:, 0], -sites[:, 0])
    return sites[np.lexsort((along, g[:, 1]))]


def keep_inside(sites: np.ndarray, size: float) -> np.ndarray:
    """The sites clipped to ``1e-9 * size`` inside the canvas edges: (n, 2) float64, a new array."""
    gap = _EDGE_GAP * size
    return np.clip(sites, gap, size - gap)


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


#: Sampling methods by their config name.
SAMPLERS = {"uniform": sample_uniform, "poisson": sample_poisson_disk, "hex": sample_jittered_hex}


@dataclass(frozen=True)
class SitesConfig(Settings):
    """How many Voronoi sites, how they are sampled, and how many Lloyd iterations relax them."""

    group = "sites"
    error = ConfigError

    cells: int = setting(5000, "number of Voronoi cells", low=MIN_CELLS, high=MAX_CELLS)
    sampling: str = setting("uniform", "site sampling: uniform, poisson (Poisson-disk) or hex (jittered hexagonal)",
                            choices=tuple(SAMPLERS))
    lloyd_iterations: int = setting(50, "Lloyd relaxation iterations", low=0, high=1000, aliases=("--lloyd",))

    def __post_init__(self) -> None:
        if isinstance(self.cells, int) and not isinstance(self.cells, bool) and self.cells > MAX_CELLS:
            need = self.cells * PEAK_BYTES_PER_CELL / 1e9
            raise ConfigError(
                f"sites.cells = {self.cells}: must be an integer from {MIN_CELLS} to {MAX_CELLS}; "
                f"that many cells would need about {need:,.0f} GB of memory"
            )
        super().__post_init__()


def sample_sites(canvas_size: float, settings: SitesConfig, rng: np.random.Generator) -> np.ndarray:
    """``settings.cells`` sites by ``settings.sampling``: (n, 2) float64 inside the canvas."""
    return SAMPLERS[settings.sampling](settings.cells, canvas_size, rng)


# Stream 0: the first of the seed's three streams, so sites stay what they were.
STAGE = Stage("sites", sample_sites, reads=("canvas_size",), writes=("sites",),
              group="sites", settings=SitesConfig, random=True, stream=0)
