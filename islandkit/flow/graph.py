"""The cell graph as hydrology uses it: CSR owners, the land's directed edges, border cells, path reductions by pointer jumping."""
from __future__ import annotations

import numpy as np

__all__ = ["border_cells", "owner_of_entries"]


def owner_of_entries(offsets: np.ndarray) -> np.ndarray:
    """The row of every entry of a CSR array: ``(offsets[-1],) int64`` (``offsets`` (n + 1,)), the
    "owner of each entry" every per-neighbour computation starts from."""
    offsets = np.asarray(offsets, dtype=np.int64)
    return np.repeat(np.arange(offsets.size - 1), np.diff(offsets))



# -- results ---------------------------------------------------------------------------------------


def _frozen(a: np.ndarray) -> np.ndarray:
    """Mark an array this module just made (a fancy-indexed copy, never an input) read-only."""
    a.flags.writeable = False
    return a


# -- helpers ---------------------------------------------------------------------------------------


def border_cells(n_cells: int, edge_cells: np.ndarray) -> np.ndarray:
    """Which cells touch the canvas border.

    Parameters
    ----------
    n_cells : int
    edge_cells : (e, 2) int64, ``edge_cells[:, 1] == -1`` on the canvas border

    Returns
    -------
    (n_cells,) bool
    """
    edge_cells = np.asarray(edge_cells, dtype=np.int64).reshape(-1, 2)
    out = np.zeros(n_cells, dtype=bool)
    out[edge_cells[edge_cells[:, 1] < 0, 0]] = True
    return out


def _run_starts(a: np.ndarray) -> np.ndarray:
    """(len(a),) bool: True where a sorted array starts a run of equal values."""
    out = np.ones(a.size, dtype=bool)
    out[1:] = a[1:] != a[:-1]
    return out


def _path_reduce(parent: np.ndarray, value: np.ndarray, root: int, op) -> tuple[np.ndarray, np.ndarray]:
    """Reduce ``value`` along every node's path to ``root`` by pointer jumping (log2 depth passes).

    Parameters
    ----------
    parent : (N,) int64, ``parent[root] == root``
    value : (N,) values; the root's must be the identity of ``op``
    op : numpy binary ufunc (np.maximum, ...)

    Returns
    -------
    reduced : (N,) op over the node and all its ancestors
    depth : (N,) int64, steps to the root
    """
    jump = parent.copy()
    val = value.copy()
    depth = (np.arange(parent.size) != root).astype(np.int64)
    # Only nodes whose jump has not reached the root still change; shrink the active set as we go
    # so deep trees with few long branches stay cheap.
    active = np.flatnonzero(jump != root)
    while active.size:
        j = jump[active]
        val[active] = op(val[active], val[j])
        depth[active] += depth[j]
        jump[active] = jump[j]
        active = active[jump[active] != root]
    return val, depth


def _land_edges(is_land: np.ndarray, neighbor_offsets: np.ndarray, neighbor_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(src, dst) of the directed adjacency entries leaving land cells, (k,) int64 each, src ascending.

    Hydrology only ever looks at land cells and their neighbours, so gathering just their CSR rows
    (about 40 % of an island) saves most of the work of expanding the whole adjacency.
    """
    off = np.asarray(neighbor_offsets, dtype=np.int64)
    rows = np.flatnonzero(is_land)
    deg = off[rows + 1] - off[rows]
    src = np.repeat(rows, deg)
    # Entry j of the gathered rows sits at off[row] + (j - start of that row in the gathered list).
    starts = np.cumsum(deg) - deg
    idx = np.arange(src.size, dtype=np.int64) + np.repeat(off[rows] - starts, deg)
    return src, np.asarray(neighbor_cells, dtype=np.int64)[idx]


def _check_inputs(n, elevation, is_land, is_border, neighbor_offsets, neighbor_cells):
    if elevation.shape != (n,) or is_land.shape != (n,) or is_border.shape != (n,):
        raise ValueError("elevation, is_land and is_border must all have shape (n,)")
    if neighbor_offsets.shape != (n + 1,) or neighbor_offsets[0] != 0 or neighbor_offsets[-1] != neighbor_cells.size:
        raise ValueError("neighbor_offsets must be a CSR offset array of shape (n + 1,)")
    if not np.all(np.isfinite(elevation)):
        raise ValueError("elevation must be finite")
