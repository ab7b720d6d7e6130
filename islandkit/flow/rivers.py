"""River networks on the cell graph: Strahler orders, river and lake records, polylines through the cells (and, in metres, meandering) to the shore or the confluence."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .graph import _frozen, _run_starts
from .routing import _by_depth, _levels

__all__ = ["River", "Lake"]



@dataclass(frozen=True, eq=False, slots=True)  # slots: a million-cell map can hold 10^4 of them
class Lake:
    """A filled depression of at least ``min_lake_cells`` cells.

    Attributes
    ----------
    id : int
    cells : (k,) int64, ascending
    level : float, the surface (spill) height; ``filled`` equals it on every lake cell
    outlet : int, the cell outside the lake the water spills into (land rim cell or sea cell)
    area : float, total area of the lake cells
    """

    id: int
    cells: np.ndarray
    level: float
    outlet: int
    area: float


@dataclass(frozen=True, eq=False, slots=True)  # slots: a million-cell map can hold 10^4 of them
class River:
    """One river polyline from its source to its mouth or to the confluence with a bigger river.

    Attributes
    ----------
    id : int
    cells : (k,) int64, source to mouth; a tributary's last cell is the confluence cell on the
        river it ``joins``
    points : (p, 2) float64, one polyline point per cell (sites, smoothed by meander_smoothing,
        p = k); a tributary's last point is exactly the main stem's point at the confluence. With
        ``meander_amplitude > 0`` a finer polyline in metres (p >= 2): from the source site along
        the corner-cut, meandering valley to the middle of the shore edge between the last cell
        and its mouth cell (the canvas border off the map), or to one of the points of the river
        it joins
    flow, width : (p,) float64, per point (width in metres)
    mouth : str, ``"sea"`` or ``"lake"``: where its water finally goes (through the rivers it
        joins). Water leaving the canvas border counts as ``"sea"``.
    mouth_cell : int, the sea or lake cell the river network ends in, -1 for off the map
    joins : int, id of the river this one flows into, -1 for a main stem
    strahler : int, Strahler order of its last own cell
    length : float, polyline length in canvas units
    """

    id: int
    cells: np.ndarray
    points: np.ndarray
    flow: np.ndarray
    width: np.ndarray
    mouth: str
    mouth_cell: int
    joins: int
    strahler: int
    length: float


def _strahler(network: np.ndarray, down: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Strahler order on the sub-forest of ``network`` cells (0 elsewhere), one pass per depth."""
    n = down.size
    order = np.zeros(n, dtype=np.int64)
    best = np.zeros(n, dtype=np.int64)  # highest order among network children
    count = np.zeros(n, dtype=np.int64)  # how many children reach it
    for cs in _by_depth(np.flatnonzero(network), depth):
        # Children (one level deeper) are final, so this level's orders are too.
        order[cs] = np.where(count[cs] >= 2, best[cs] + 1, np.maximum(best[cs], 1))
        d = down[cs]
        ok = d >= 0
        ok[ok] = network[d[ok]]
        c2, d2 = cs[ok], d[ok]
        np.maximum.at(best, d2, order[c2])
        hit = order[c2] == best[d2]
        np.add.at(count, d2[hit], 1)
    return order


def _midpoints(pairs_a, pairs_b, sites, n, edge_cells, edge_corners, corners):
    """Midpoint of the edge shared by cells a and b: the Voronoi edge if given, else the site midpoint.

    Parameters
    ----------
    pairs_a, pairs_b : (k,) int64, adjacent cells
    edge_cells, edge_corners : (e, 2) int64 and corners : (m, 2) float64, or None

    Returns
    -------
    (k, 2) float64
    """
    mid = 0.5 * (sites[pairs_a] + sites[pairs_b])
    if edge_cells is None or pairs_a.size == 0:
        return mid
    ec = np.asarray(edge_cells, dtype=np.int64)
    # Only edges of the queried cells matter: keep those before sorting (rivers are a few % of cells).
    wanted = np.zeros(n + 1, dtype=bool)  # slot n stands for the border's -1
    wanted[pairs_a] = True
    wanted[pairs_b] = True
    sel = np.flatnonzero(wanted[ec[:, 0]] & wanted[ec[:, 1]] & (ec[:, 1] >= 0))
    lo, hi = np.minimum(ec[sel, 0], ec[sel, 1]), np.maximum(ec[sel, 0], ec[sel, 1])
    keys = lo * n + hi
    order = np.argsort(keys)
    keys, sel = keys[order], sel[order]
    if keys.size == 0:
        return mid
    q = np.minimum(pairs_a, pairs_b) * n + np.maximum(pairs_a, pairs_b)
    pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
    found = keys[pos] == q
    ends = np.asarray(edge_corners, dtype=np.int64)[sel[pos[found]]]
    c = np.asarray(corners, dtype=np.float64)
    mid[found] = 0.5 * (c[ends[:, 0]] + c[ends[:, 1]])
    return mid


def _river_objects(river, down, flow, width, strahler, lake, land, depth, sites, config, n,
                   edge_cells, edge_corners, corners, area=None, rng=None) -> list[River]:
    """Cut the river forest into polylines: at each confluence the biggest inflow continues."""
    rc = np.flatnonzero(river)
    if rc.size == 0:
        return []
    d = down[rc]
    into_river = d >= 0
    into_river[into_river] = river[d[into_river]]
    # Main child of each confluence: largest flow, then lowest id.
    kids, parents = rc[into_river], d[into_river]
    o = np.lexsort((kids, -flow[kids], parents))
    kids, parents = kids[o], parents[o]
    first = _run_starts(parents)
    main_child = np.full(n, -1, dtype=np.int64)
    main_child[parents[first]] = kids[first]
    # Chain links: a cell continues into its downslope cell when it is that cell's main child.
    nxt = np.full(n, -1, dtype=np.int64)
    cont = main_child[np.maximum(down[rc], 0)] == rc
    cont &= down[rc] >= 0
    nxt[rc[cont]] = down[rc[cont]]
    tail_of, _ = _levels(nxt, rc)  # reuse: terminal of the "continue" forest is each chain's tail

    # Points: inner cells pulled towards the mean of the midpoints of the edges they cross.
    s = config.meander_smoothing
    pts = sites.copy()
    up = main_child[rc]
    dn = down[rc]
    has_up, has_dn = up >= 0, dn >= 0
    m_up = _midpoints(rc[has_up], up[has_up], sites, n, edge_cells, edge_corners, corners)
    m_dn = _midpoints(rc[has_dn], dn[has_dn], sites, n, edge_cells, edge_corners, corners)
    acc = np.zeros((rc.size, 2))
    cnt = np.zeros(rc.size)
    acc[has_up] += m_up
    cnt[has_up] += 1
    acc[has_dn] += m_dn
    cnt[has_dn] += 1
    inner = has_up  # sources stay on their site
    pts[rc[inner]] = (1 - s) * sites[rc[inner]] + s * acc[inner] / cnt[inner, None]

    # Group river cells by chain tail, source first (deeper = further upstream).
    t = tail_of[rc]
    o = np.lexsort((-depth[rc], t))
    cs, ts = rc[o], t[o]
    start = _run_starts(ts)
    heads, tails = cs[start], ts[start]
    nch = tails.size
    # Deterministic ids: biggest flow at the tail first, then lowest source cell.
    by_id = np.lexsort((heads, -flow[tails]))
    new_id = np.empty(nch, dtype=np.int64)
    new_id[by_id] = np.arange(nch)
    cid = new_id[np.cumsum(start) - 1]
    chain_of_cell = np.full(n, -1, dtype=np.int64)
    chain_of_cell[cs] = cid
    o = np.argsort(cid, kind="stable")  # stable: keeps each chain source first
    cs, cid = cs[o], cid[o]
    tails = tails[by_id]

    # Where each chain's water goes next: a bigger river (a tributary), a lake, or the sea / off
    # the map across the canvas border (the sea beyond the canvas).
    dc = down[tails]
    safe = np.maximum(dc, 0)
    trib = (dc >= 0) & river[safe]
    joins = np.where(trib, chain_of_cell[safe], -1)
    into_lake = (dc >= 0) & ~trib & (lake[safe] >= 0)
    # Tributaries take their main stem's mouth: jump along joins to the chain that leaves the network.
    final = np.where(trib, joins, np.arange(nch))
    while True:
        nxt = final[final]
        if np.array_equal(nxt, final):
            break
        final = nxt
    mouth_lake = into_lake[final].tolist()
    mouth_cell = dc[final].tolist()

    # One array of all polylines: each tributary gets its confluence cell appended.
    counts = np.bincount(cid, minlength=nch)
    ext = np.insert(cs, np.cumsum(counts)[trib], dc[trib])
    ext_counts = counts + trib
    ext_id = np.repeat(np.arange(nch), ext_counts)
    p = pts[ext]
    seg = np.sqrt(((p[1:] - p[:-1]) ** 2).sum(axis=1))
    same = ext_id[1:] == ext_id[:-1]
    length = np.bincount(ext_id[1:][same], weights=seg[same], minlength=nch).tolist()
    cuts = np.cumsum(ext_counts)[:-1]
    cells_l = np.split(ext, cuts)
    pts_l = np.split(p, cuts)
    flow_l = np.split(flow[ext], cuts)
    width_l = np.split(width[ext], cuts)
    order_l = strahler[tails].tolist()
    joins_l = joins.tolist()
    if config.meander_amplitude > 0:
        pts_l, flow_l, width_l = _metre_polylines(
            cells_l, joins_l, dc.tolist(), pts, flow, width, area, sites, config, n, edge_cells, edge_corners,
            corners, rng if rng is not None else np.random.default_rng(0))
        length = [float(np.sqrt((np.diff(q, axis=0) ** 2).sum(axis=1)).sum()) for q in pts_l]
    return [
        River(id=i, cells=_frozen(cells_l[i]), points=_frozen(pts_l[i]), flow=_frozen(flow_l[i]),
              width=_frozen(width_l[i]), mouth="lake" if mouth_lake[i] else "sea", mouth_cell=mouth_cell[i],
              joins=joins_l[i], strahler=order_l[i], length=length[i])
        for i in range(nch)
    ]
#: Meander bends never reach further than this share of a cell's size (sqrt of its area) from the
#: valley line, so a river stays among its own cells and their neighbours.
MEANDER_REACH = 0.3
#: The smallest meander amplitude, metres.
MIN_BEND = 1.0
#: The most meander bends drawn along one cell of a river.
MAX_BENDS_PER_CELL = 4.0
#: Polyline points per meander wavelength, and at least this many per cell size.
POINTS_PER_BEND, POINTS_PER_CELL = 8, 4


def _monotone_beds(bed: np.ndarray, river: np.ndarray, down: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """River beds that never rise downstream: first each river cell is lowered to the lowest bed
    upstream of it (sources to mouths, one pass per depth), then each is raised to its receiver's
    surface (mouths to sources), so a river meets a lake at its level and the sea above its floor."""
    bed = bed.copy()
    levels = _by_depth(np.flatnonzero(river), depth)
    for cs in levels:
        d = down[cs]
        ok = d >= 0
        ok[ok] = river[d[ok]]
        np.minimum.at(bed, d[ok], bed[cs[ok]])
    for cs in reversed(levels):
        d = down[cs]
        ok = d >= 0
        bed[cs[ok]] = np.maximum(bed[cs[ok]], bed[d[ok]])
    return bed


def _chaikin(p: np.ndarray, u: np.ndarray, rounds: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Chaikin corner cutting of an open polyline, end points kept; ``u`` rides along."""
    for _ in range(rounds):
        if len(p) < 3:
            break
        a, b = p[:-1], p[1:]
        q = np.empty((2 * len(a), 2))
        q[0::2], q[1::2] = 0.75 * a + 0.25 * b, 0.25 * a + 0.75 * b
        ua, ub = u[:-1], u[1:]
        v = np.empty(2 * len(ua))
        v[0::2], v[1::2] = 0.75 * ua + 0.25 * ub, 0.25 * ua + 0.75 * ub
        p = np.vstack([p[:1], q[1:-1], p[-1:]])
        u = np.concatenate([u[:1], v[1:-1], u[-1:]])
    return p, u


def _cumulative(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Trapezoid integral of ``x`` over ``s`` from the first point."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(s))])


def _meander(c: np.ndarray, u: np.ndarray, width: np.ndarray, size: np.ndarray, config, r: np.ndarray):
    """Resample the valley line ``c`` (parameter ``u``; ``width``, ``size`` (cell size, metres) at
    each point) and bend it sideways by a seeded meander: amplitude ``meander_amplitude`` widths
    (at most :data:`MEANDER_REACH` of a cell size), wavelength ``meander_wavelength / meander_amplitude``
    amplitudes, both wandering by up to 30 %, fading out at the two ends (which stay put)."""
    s = np.concatenate([[0.0], np.cumsum(np.sqrt((np.diff(c, axis=0) ** 2).sum(axis=1)))])
    total = s[-1]
    if total <= 0:
        return c, u
    amp = np.minimum(config.meander_amplitude * width, MEANDER_REACH * size)
    # A brook narrower than MIN_BEND / meander_amplitude still bends by MIN_BEND metres (bends
    # finer than that no map shows, and they would cost many points).
    amp = np.maximum(amp, np.minimum(MIN_BEND, MEANDER_REACH * size))
    # At most MAX_BENDS_PER_CELL bends a cell: finer ones no map shows, and the point count must
    # stay in proportion to the cells whatever the settings (a 1-width wavelength on a wide river
    # of a huge canvas would otherwise ask for millions of points).
    wave = np.maximum(config.meander_wavelength / config.meander_amplitude * amp, size / MAX_BENDS_PER_CELL)
    phase0 = _cumulative(2 * np.pi / wave, s)
    phase = phase0 + 0.8 * np.sin(phase0 / 3.1 + r[0]) + r[1]
    swing = amp * (1.0 + 0.3 * np.sin(phase0 / 4.3 + r[2]))
    count = _cumulative(np.maximum(POINTS_PER_BEND / wave, POINTS_PER_CELL / size), s)
    m = max(int(np.ceil(count[-1])), 2) + 1
    sj = np.interp(np.linspace(0.0, count[-1], m), count, s)
    sj[0], sj[-1] = 0.0, total
    x = np.column_stack([np.interp(sj, s, c[:, 0]), np.interp(sj, s, c[:, 1])])
    uj = np.interp(sj, s, u)
    t = np.clip(np.minimum(sj, total - sj) / (0.5 * np.interp(sj, s, wave)), 0.0, 1.0)
    off = np.interp(sj, s, swing) * t * t * (3 - 2 * t) * np.sin(np.interp(sj, s, phase))
    tan = np.gradient(x, axis=0)
    norm = np.sqrt((tan ** 2).sum(axis=1))
    normal = np.column_stack([-tan[:, 1], tan[:, 0]]) / np.maximum(norm, 1e-300)[:, None]
    p = x + off[:, None] * normal
    p[0], p[-1] = c[0], c[-1]
    return p, uj


def _mouth_points(tails, mouth_cells, sites, n, edge_cells, edge_corners, corners) -> list:
    """Where each main stem meets the sea, a lake or the canvas border: the middle of the Voronoi
    edge between its last cell and the mouth cell (the border edge nearest its site off the map);
    None where the edges are not known and the river leaves the map."""
    tails = np.asarray(tails, dtype=np.int64)
    mc = np.asarray(mouth_cells, dtype=np.int64)
    out = [None] * tails.size
    inside = np.flatnonzero(mc >= 0)
    mids = _midpoints(tails[inside], mc[inside], sites, n, edge_cells, edge_corners, corners)
    for k, i in enumerate(inside.tolist()):
        out[i] = mids[k]
    off = np.flatnonzero(mc < 0)
    if off.size and edge_cells is not None:
        ec = np.asarray(edge_cells, dtype=np.int64)
        rows = np.flatnonzero(ec[:, 1] < 0)
        c = np.asarray(corners, dtype=np.float64)
        ends = np.asarray(edge_corners, dtype=np.int64)[rows]
        mid = 0.5 * (c[ends[:, 0]] + c[ends[:, 1]])
        for i in off.tolist():
            mine = np.flatnonzero(ec[rows, 0] == tails[i])
            if mine.size:
                dist = ((mid[mine] - sites[tails[i]]) ** 2).sum(axis=1)
                out[i] = mid[mine[int(np.argmin(dist))]]
    return out


def _metre_polylines(cells_l, joins_l, mouth_l, pts, flow, width, area, sites, config, n, edge_cells,
                     edge_corners, corners, rng):
    """Polylines in metres with bends finer than a cell: corner-cut valley lines bent by a seeded
    meander, main stems ending on the shore (the edge to the sea or lake cell, or the canvas
    border), tributaries exactly on a point of the river they join; a river with one point of its
    own is the straight line from its site to that end. Per-point flow and width follow the cells."""
    nch = len(cells_l)
    rand = rng.random((nch, 3)) * 2 * np.pi
    size = np.sqrt(np.asarray(area, dtype=np.float64))
    if corners is not None and len(corners):
        lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    else:
        lo, hi = sites.min(axis=0), sites.max(axis=0)
    mains = [i for i in range(nch) if joins_l[i] < 0]
    mouths = _mouth_points([cells_l[i][-1] for i in mains], [mouth_l[i] for i in mains], sites, n,
                           edge_cells, edge_corners, corners)
    mouth_of = dict(zip(mains, mouths))
    # Rivers before their tributaries: by the number of joins to a main stem.
    level = [0] * nch
    for i in range(nch):
        j, k = i, 0
        while joins_l[j] >= 0:
            j, k = joins_l[j], k + 1
        level[i] = k
    pts_l, flow_l, width_l = [None] * nch, [None] * nch, [None] * nch
    u_l = [None] * nch
    for i in sorted(range(nch), key=lambda i: (level[i], i)):
        c = cells_l[i]
        if joins_l[i] >= 0:
            j = joins_l[i]
            pos = int(np.flatnonzero(cells_l[j] == c[-1])[0])
            at = int(np.argmin(np.abs(u_l[j] - pos)))
            base = np.vstack([pts[c[:-1]], pts_l[j][at:at + 1]])
            cell_of = c
        else:
            end = mouth_of[i]
            base = pts[c] if end is None else np.vstack([pts[c], end[None]])
            cell_of = c if end is None else np.append(c, c[-1])
        u = np.arange(len(base), dtype=np.float64)
        if len(base) > 2:
            dense, du = _chaikin(base, u)
            idx = np.arange(len(cell_of))
            p, u = _meander(dense, du, np.interp(du, idx, width[cell_of]), np.interp(du, idx, size[cell_of]),
                            config, rand[i])
            end_point = p[-1].copy()
            p = np.clip(p, lo, hi)
            p[-1] = end_point  # the shore or confluence point itself (on the canvas already)
        else:
            p = base.copy()
        idx = np.arange(len(cell_of))
        pts_l[i], u_l[i] = _frozen(p), u
        flow_l[i] = _frozen(np.interp(u, idx, flow[cell_of]))
        width_l[i] = _frozen(np.interp(u, idx, width[cell_of]))
    return pts_l, flow_l, width_l
