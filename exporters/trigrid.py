"""Piecewise-linear interpolation over a triangulation, sampled on a grid by rasterising the triangles.

:func:`linear_on_triangles` gives the same surface as ``scipy.interpolate.LinearNDInterpolator``
evaluated at every point of a grid, but it computes it as a scanline rasteriser in plain vectorised
numpy: no BLAS or LAPACK call anywhere (LinearNDInterpolator makes a small LAPACK call per triangle,
and OpenBLAS threads spin-waiting between those calls make it slow and erratic on a busy machine).

How it works: every triangle is cut into the grid rows its y range covers; each (triangle, row)
pair gets the column interval where that row crosses the triangle (widened by a rounding margin);
every pixel of those intervals is tested with the triangle's barycentric coordinates (tolerance
``100 * machine epsilon``, as scipy's ``find_simplex`` uses) and, when inside, gets the triangle's
linear value. Triangles, pairs and pixels are processed in bounded chunks, so the working memory is
at most a few tens of MB on top of the output, whatever the grid and the triangulation.

:func:`heightmap_metres` is a drop-in for :func:`exporters.png.heightmap_metres` built on it.
"""
from __future__ import annotations

import numpy as np

__all__ = ["linear_on_triangles", "linear_on_delaunay", "triangle_weights", "TriangleWeights"]

#: Barycentric tolerance: a grid point counts as inside a triangle when every barycentric
#: coordinate is >= -_EPS (scipy.spatial.Delaunay.find_simplex uses the same 100 * DBL_EPSILON).
_EPS = 100.0 * np.finfo(np.float64).eps
#: Candidate pixels handled per numpy pass (about 15 float64 / int64 temporaries of this length;
#: small enough to stay in cache, which is faster than bigger passes).
_PIXEL_CHUNK = 1 << 16
#: (triangle, row) pairs handled per pass.
_PAIR_CHUNK = 1 << 14
#: Triangles whose coefficients are computed at once (~300 bytes each).
_TRIANGLE_CHUNK = 1 << 16


def linear_on_triangles(points, values, triangles, xs, ys) -> np.ndarray:
    """Piecewise-linear interpolation of ``values`` over ``triangles``, sampled on the grid ``xs`` x ``ys``.

    Equivalent to ``LinearNDInterpolator(points-with-triangles, values)`` evaluated at every
    ``(xs[j], ys[i])`` (agreement to rounding, ~1e-12 relative), without any BLAS/LAPACK call.

    Parameters
    ----------
    points : (p, 2) float64-convertible
        Vertex coordinates (x, y).
    values : (p,) float64-convertible
        Value at each vertex.
    triangles : (t, 3) integer
        Vertex indices into ``points``; orientation does not matter. The triangles should not
        overlap (a triangulation); where they do, a pixel takes the value of one of them.
        Degenerate (zero-area) triangles are ignored.
    xs : (nx,) float64-convertible, non-decreasing
        Grid column coordinates.
    ys : (ny,) float64-convertible, non-decreasing
        Grid row coordinates.

    Returns
    -------
    grid : (ny, nx) float64
        ``grid[i, j]`` is the interpolated value at ``(xs[j], ys[i])``; NaN where that point lies in
        no triangle (outside the hull). A point on an edge or vertex shared by several triangles
        takes the value of one of them (they agree up to rounding). The inputs are not modified.

    Notes
    -----
    Memory is O(nx * ny) for the output plus bounded chunks (tens of MB at most); time is
    O(t + nx * ny) for a triangulation. Long thin triangles cost only the pixels they cover, not
    their bounding box.
    """
    pts = np.asarray(points, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    tri = np.asarray(triangles)
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (p, 2), not {pts.shape}")
    if vals.shape != (len(pts),):
        raise ValueError(f"values must have shape ({len(pts)},), not {vals.shape}")
    if tri.size == 0:
        tri = tri.reshape(0, 3)
    if tri.ndim != 2 or tri.shape[1] != 3 or not np.issubdtype(tri.dtype, np.integer):
        raise ValueError(f"triangles must be a (t, 3) integer array, not {tri.shape} {tri.dtype}")
    if len(tri) and (tri.min() < 0 or tri.max() >= len(pts)):
        raise ValueError("triangles index outside points")
    for name, axis in (("xs", xs), ("ys", ys)):
        if axis.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, not {axis.shape}")
        if not np.all(np.isfinite(axis)) or np.any(np.diff(axis) < 0):
            raise ValueError(f"{name} must be finite and non-decreasing")

    grid = np.full((len(ys), len(xs)), np.nan)
    if len(tri) == 0 or len(xs) == 0 or len(ys) == 0:
        return grid

    # Rounding margin for the row / column prefilter (only widens the candidate set; the
    # barycentric test decides).
    scale = max(float(np.abs(pts).max(initial=0.0)), float(np.abs(xs).max()), float(np.abs(ys).max()), 1e-300)
    margin = 1e-9 * scale
    for lo in range(0, len(tri), _TRIANGLE_CHUNK):
        _rasterise(pts, vals, tri[lo : lo + _TRIANGLE_CHUNK], xs, ys, margin, grid.reshape(-1))
    return grid


def _rasterise(pts, vals, tri, xs, ys, margin, out, bary=None, first_id: int = 0, only=None, tri_ids=None) -> None:
    """Write the value of every grid pixel inside one of ``tri`` into ``out`` (the flat grid, a view).

    With ``bary = (tri_out, l1_out, l2_out)`` (flat grids) it writes, instead of a value, the index
    of the pixel's triangle (``first_id`` + its row in ``tri``) and its barycentric l1, l2. With
    ``only`` (ascending flat pixel indices) as well, only those pixels are tested and ``bary``'s
    arrays are indexed like ``only``: the same pairs in the same order, so the same results there.
    ``tri_ids`` (ascending) replaces ``first_id`` + row as the triangles' indices."""
    # Per-triangle affine maps, vertex 0 as origin: barycentric l1 = a1*dx + b1*dy,
    # l2 = a2*dx + b2*dy with (dx, dy) = p - p0; value = v0 + l1*(v1 - v0) + l2*(v2 - v0).
    p0, p1, p2 = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    ok = (det != 0.0) & np.isfinite(det)
    ids = np.arange(first_id, first_id + len(tri)) if tri_ids is None else tri_ids
    if not ok.all():
        ids = ids[ok]
        tri, p0, p1, p2, e1, e2, det = tri[ok], p0[ok], p1[ok], p2[ok], e1[ok], e2[ok], det[ok]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = 1.0 / det
    a1, b1 = e2[:, 1] * inv, -e2[:, 0] * inv
    a2, b2 = -e1[:, 1] * inv, e1[:, 0] * inv
    if vals is None:  # weights only (triangle_weights): no value to carry
        v0 = dv1 = dv2 = np.zeros(len(tri))
    else:
        v0 = vals[tri[:, 0]]
        dv1 = vals[tri[:, 1]] - v0
        dv2 = vals[tri[:, 2]] - v0

    tx = np.stack([p0[:, 0], p1[:, 0], p2[:, 0]], axis=1)
    ty = np.stack([p0[:, 1], p1[:, 1], p2[:, 1]], axis=1)
    ymin, ymax = ty.min(axis=1), ty.max(axis=1)
    xmin, xmax = tx.min(axis=1), tx.max(axis=1)
    row_lo = np.searchsorted(ys, ymin - margin, side="left")
    row_hi = np.searchsorted(ys, ymax + margin, side="right")
    col_lo_box = np.searchsorted(xs, xmin - margin, side="left")
    col_hi_box = np.searchsorted(xs, xmax + margin, side="right")
    n_rows = np.where(col_hi_box > col_lo_box, row_hi - row_lo, 0).astype(np.int64)

    for t_lo, t_hi in _chunks(n_rows, _PAIR_CHUNK):
        counts = n_rows[t_lo:t_hi]
        if not counts.any():
            continue
        # (triangle, row) pairs of this chunk.
        pair_t = np.repeat(np.arange(t_lo, t_hi), counts)
        starts = np.cumsum(counts) - counts
        pair_row = row_lo[pair_t] + (np.arange(len(pair_t)) - np.repeat(starts, counts))
        y = ys[pair_row]
        c_lo, c_hi = _row_columns(y, tx[pair_t], ty[pair_t], ymin[pair_t], ymax[pair_t], xs, margin)
        c_lo = np.maximum(c_lo, col_lo_box[pair_t])
        c_hi = np.minimum(c_hi, col_hi_box[pair_t])
        widths = np.maximum(c_hi - c_lo, 0)
        dy = y - p0[pair_t, 1]
        pair_x0 = p0[pair_t, 0]
        pair_a1, pair_a2 = a1[pair_t], a2[pair_t]
        pair_l1 = b1[pair_t] * dy  # l1 and l2 at dx = 0 on the pair's row
        pair_l2 = b2[pair_t] * dy
        # Along a row the value is linear in dx: value = base + slope * dx.
        pair_slope = pair_a1 * dv1[pair_t] + pair_a2 * dv2[pair_t]
        pair_base = v0[pair_t] + pair_l1 * dv1[pair_t] + pair_l2 * dv2[pair_t]
        # Flat grid index of each pair's first candidate pixel.
        pair_flat = pair_row * len(xs) + c_lo
        if only is not None:
            # The wanted pixels of each pair's columns: a contiguous stretch of ``only``.
            first_wanted = np.searchsorted(only, pair_flat)
            widths = np.maximum(np.searchsorted(only, pair_row * len(xs) + c_hi) - first_wanted, 0)
        for q_lo, q_hi in _chunks(widths, _PIXEL_CHUNK):
            w = widths[q_lo:q_hi]
            if not w.any():
                continue
            q = slice(q_lo, q_hi)
            first = np.cumsum(w) - w  # where each pair's pixels start in this chunk
            step = np.arange(int(first[-1] + w[-1]), dtype=np.int64)  # pixel k of the chunk
            if only is not None:
                at_only = step + np.repeat(first_wanted[q] - first, w)  # positions in ``only``
                col = only[at_only] - np.repeat(pair_row[q] * len(xs), w)
            else:
                col = step + np.repeat(c_lo[q] - first, w)
            dx = xs[col]
            dx -= np.repeat(pair_x0[q], w)
            l1 = np.repeat(pair_a1[q], w) * dx
            l1 += np.repeat(pair_l1[q], w)
            l2 = np.repeat(pair_a2[q], w) * dx
            l2 += np.repeat(pair_l2[q], w)
            inside = (l1 >= -_EPS) & (l2 >= -_EPS)
            if bary is not None:
                inside &= l1 + l2 <= 1.0 + _EPS
                if only is not None:
                    at = at_only[inside]
                else:
                    flat = step
                    flat += np.repeat(pair_flat[q] - first, w)
                    at = flat[inside]
                bary[0][at] = np.repeat(ids[pair_t[q]], w)[inside]
                bary[1][at] = l1[inside]
                bary[2][at] = l2[inside]
                continue
            l1 += l2
            inside &= l1 <= 1.0 + _EPS
            value = np.repeat(pair_slope[q], w) * dx
            value += np.repeat(pair_base[q], w)
            flat = step
            flat += np.repeat(pair_flat[q] - first, w)
            out[flat[inside]] = value[inside]


class TriangleWeights:
    """Which triangle every grid pixel lies in and its barycentric weights: the rasterisation of
    :func:`linear_on_triangles` computed once, for many values over the same triangles.

    Attributes
    ----------
    triangles : (t, 3) int64, the triangles (vertex indices)
    which : (ny, nx) int64, the pixel's triangle, -1 outside every triangle
    l1, l2 : (ny, nx) float64, its barycentric weights of vertices 1 and 2 (vertex 0 has the rest)
    """

    def __init__(self, triangles: np.ndarray, which: np.ndarray, l1: np.ndarray, l2: np.ndarray) -> None:
        self.triangles, self.which, self.l1, self.l2 = triangles, which, l1, l2

    @property
    def inside(self) -> np.ndarray:
        """(ny, nx) bool: the pixels inside some triangle."""
        return self.which >= 0

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """``values`` (p,) at the vertices, linear across the triangles: (ny, nx) float64 (NaN
        outside), the arithmetic of :func:`linear_on_triangles` (v0 + l1 (v1 - v0) + l2 (v2 - v0))."""
        v = np.asarray(values, dtype=np.float64)[self.triangles]  # (t, 3)
        v0 = np.append(v[:, 0], np.nan)  # index -1: outside
        d1 = np.append(v[:, 1] - v[:, 0], np.nan)
        d2 = np.append(v[:, 2] - v[:, 0], np.nan)
        out = d1[self.which]
        out *= self.l1
        out += v0[self.which]
        out += d2[self.which] * self.l2
        return out


def triangle_weights(points, triangles, xs, ys, only=None) -> TriangleWeights:
    """The triangle and barycentric weights of every grid point ``(xs[j], ys[i])``
    (:class:`TriangleWeights`), by the same rasteriser, tolerance and tie rule as
    :func:`linear_on_triangles`, so ``weights.interpolate(values)`` equals it to rounding.

    With ``only``, ascending flat indices ``i * len(xs) + j`` of the grid points wanted, only those
    are located: ``which``, ``l1`` and ``l2`` are then (len(only),) arrays in that order, equal to
    the full grid's at those points (the same candidates tested in the same order), at the cost of
    the points asked for rather than of the whole grid."""
    pts = np.asarray(points, dtype=np.float64)
    tri = np.asarray(triangles).reshape(-1, 3).astype(np.int64)
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.asarray(ys, dtype=np.float64)
    if only is not None:
        only = np.asarray(only, dtype=np.int64)
    n = len(xs) * len(ys) if only is None else len(only)
    which = np.full(n, -1, dtype=np.int64)
    l1 = np.zeros(n)
    l2 = np.zeros(n)
    if len(tri) and n:
        scale = max(float(np.abs(pts).max(initial=0.0)), float(np.abs(xs).max()), float(np.abs(ys).max()), 1e-300)
        margin = 1e-9 * scale
        ids = np.arange(len(tri))
        if only is not None:
            ids = ids[_boxes_meet(pts, tri, xs, ys, margin, only)]  # the others cannot hold a point asked for
        for lo in range(0, len(ids), _TRIANGLE_CHUNK):
            part = ids[lo : lo + _TRIANGLE_CHUNK]
            _rasterise(pts, None, tri[part], xs, ys, margin, None, (which, l1, l2), 0, only, part)
    shape = (len(ys), len(xs)) if only is None else (n,)
    return TriangleWeights(tri, which.reshape(shape), l1.reshape(shape), l2.reshape(shape))


#: Side in grid points of the blocks :func:`_boxes_meet` counts the points asked for in.
_BLOCK = 16


def _boxes_meet(pts, tri, xs, ys, margin, only) -> np.ndarray:
    """(t,) bool: whether each triangle's bounding box (widened by ``margin``, as the rasteriser's)
    meets a block of the grid holding a point of ``only``; the others can skip rasterising."""
    nx = len(xs)
    blocks_y, blocks_x = -(-len(ys) // _BLOCK), -(-nx // _BLOCK)
    occupied = np.zeros((blocks_y + 1, blocks_x + 1), dtype=np.int64)
    rows, cols = np.divmod(only, nx)
    occupied[1:, 1:][rows // _BLOCK, cols // _BLOCK] = 1
    integral = occupied.cumsum(axis=0).cumsum(axis=1)  # integral[i, j]: blocks above-left of (i, j)
    tx, ty = pts[tri, 0], pts[tri, 1]
    r0 = np.searchsorted(ys, ty.min(axis=1) - margin, side="left") // _BLOCK
    r1 = (np.maximum(np.searchsorted(ys, ty.max(axis=1) + margin, side="right"), 1) - 1) // _BLOCK + 1
    c0 = np.searchsorted(xs, tx.min(axis=1) - margin, side="left") // _BLOCK
    c1 = (np.maximum(np.searchsorted(xs, tx.max(axis=1) + margin, side="right"), 1) - 1) // _BLOCK + 1
    r0, c0 = np.minimum(r0, blocks_y), np.minimum(c0, blocks_x)
    r1, c1 = np.maximum(r1, r0), np.maximum(c1, c0)
    return (integral[r1, c1] - integral[r0, c1] - integral[r1, c0] + integral[r0, c0]) > 0


def linear_on_delaunay(tri, values, xs, ys) -> np.ndarray:
    """:func:`linear_on_triangles` over a ``scipy.spatial.Delaunay`` triangulation.

    Parameters
    ----------
    tri : scipy.spatial.Delaunay, 2-D
        Its ``points`` (p, 2) float64 and ``simplices`` (t, 3) int32 are used (no other attribute,
        so its LAPACK-computed ``transform`` is never built).
    values : (p,) float64-convertible
    xs : (nx,) float64, non-decreasing
    ys : (ny,) float64, non-decreasing

    Returns
    -------
    grid : (ny, nx) float64, NaN outside the hull
    """
    if tri.points.shape[1] != 2:
        raise ValueError(f"a 2-D triangulation is needed, not {tri.points.shape[1]}-D")
    return linear_on_triangles(tri.points, values, tri.simplices, xs, ys)


def _chunks(counts: np.ndarray, limit: int):
    """Consecutive index ranges [lo, hi) of ``counts`` whose sums are at most about ``limit``.

    A range sums to less than ``limit`` plus its largest item; no range is empty.
    """
    n = len(counts)
    if n == 0:
        return
    cum = np.cumsum(counts, dtype=np.int64)
    total = int(cum[-1])
    if total <= limit:
        yield 0, n
        return
    cuts = np.searchsorted(cum, np.arange(limit, total, limit, dtype=np.int64), side="right")
    bounds = np.unique(np.concatenate([[0], np.minimum(cuts, n), [n]]))
    for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        yield lo, hi


def _row_columns(y, tx, ty, ymin, ymax, xs, margin):
    """Column interval [lo, hi) where each horizontal line ``y`` crosses its triangle, widened by ``margin``.

    y : (m,) float64; tx, ty : (m, 3) vertex coordinates; ymin, ymax : (m,); returns two (m,) int64.
    """
    yc = np.clip(y, ymin, ymax)  # rows just outside by rounding: use the nearest edge of the triangle
    left = np.full(len(y), np.inf)
    right = np.full(len(y), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        px, py, qx, qy = tx[:, i], ty[:, i], tx[:, j], ty[:, j]
        lo_y, hi_y = np.minimum(py, qy), np.maximum(py, qy)
        crosses = (yc >= lo_y) & (yc <= hi_y)
        flat = py == qy
        with np.errstate(divide="ignore", invalid="ignore"):
            x = px + (yc - py) * ((qx - px) / (qy - py))
        x = np.clip(x, np.minimum(px, qx), np.maximum(px, qx))
        xa = np.where(flat, np.minimum(px, qx), x)
        xb = np.where(flat, np.maximum(px, qx), x)
        left = np.where(crosses, np.minimum(left, xa), left)
        right = np.where(crosses, np.maximum(right, xb), right)
    lo = np.searchsorted(xs, left - margin, side="left")
    hi = np.searchsorted(xs, right + margin, side="right")
    return lo.astype(np.int64), hi.astype(np.int64)
