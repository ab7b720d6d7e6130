"""Island shapes that differ by seed: a template's land potential decides the land mask and a relative uplift field.

The seed's land stage makes every island the same centred blob (radial falloff plus noise). This
stage, in the spirit of the heightmap templates of Azgaar's Fantasy Map Generator, draws one of
several island *templates* and its parameters from the seed's stream:

``volcano``      one off-centre cone with one or two parasitic cones on its flanks
``ridge``        an elongated, gently bent ridge at a random angle within 25 degrees of a diagonal
``massif``       two to four overlapping uplift centres in a winding chain
``crescent``     an arc of land whose horns thin towards their tips
``atoll``        a ring of land around a lagoon, cut by one or two passes
``satellites``   a main island with two to five islets around it
``archipelago``  four to eight islands of mixed size

Each template is a smooth *land potential* ``P(x, y)`` on continuous canvas coordinates: its
bumps (cones and Gaussians about points, polylines and arcs, in shares of the canvas) read
through a gentle domain warp, plus multi-octave Perlin noise of amplitude ``coast_roughness`` and
wavelength ``coast_wavelength`` (canvas units), minus a taper that makes it strongly negative
within ``shape_margin`` of the canvas border. Land is ``P > t``, the threshold ``t`` chosen so
that ``land_share`` of a fixed 256 x 256 lattice over the canvas is land. Nothing depends on the
cells but where ``P`` is read, so one seed gives the same island at 8,000 and at 50,000 cells.

Templates made of separate islands (``satellites``, ``archipelago``) take the largest of their
islands' bumps and lower the potential where the two largest are about equal, so a channel of
sea stays between islands whatever the land share.

The ``uplift`` field is the relative rock uplift rate a terrain model turns into relief:

    uplift = ramp(P - t) * (0.2 + 0.8 * spine) * max(0, 1 + uplift_noise * perlin(x / uplift_wavelength))

normalised to a maximum of 1 over the land, where ``ramp`` is a smooth step from 0 at the coast
to 1 at the median inland potential of the lattice, and ``spine`` is the template's own
sharper field (1 along the ridge line, at each cone's summit, along the atoll's ring). It is 0 at
sea and on the coast, rises inland and is highest along the template's spine, with its own
larger-wavelength noise so there are several high points.

``island_shape = "radial"`` (the default, and the reference preset) switches the stage off: the
seed's radial island stays exactly what it was. ``"auto"`` draws the template from the seed's
stream among all the others.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import noise
import numpy as np

from .attributes import Attribute
from .settings import ConfigError, Settings, setting
from .stage import Stage
from .terrain import IS_LAND, noise_offsets

__all__ = ["ShapeConfig", "TEMPLATES", "SHAPES", "LATTICE", "shape", "shape_stage", "land_potential", "UPLIFT", "STAGE"]

#: The island templates, in the order ``auto`` draws from.
TEMPLATES = ("volcano", "ridge", "massif", "crescent", "atoll", "satellites", "archipelago")
#: Every value of ``island_shape``.
SHAPES = ("radial", "auto", *TEMPLATES)
#: Points per side of the fixed lattice the land threshold is chosen on. Its four Perlin calls a
#: point were the stage's cost (0.55 s at 256); at 128 the land of seeds 1-8 (8000 cells) is the
#: same to a land IoU of 0.996-0.9998 against 256, the land share within 0.002 of the asked.
LATTICE = 128

# Potential within the border margin: far below any threshold the lattice can choose.
_FLOOR = -10.0
# Width, as a share of the canvas, over which the potential tapers down to the margin.
_TAPER = 0.1


@dataclass(frozen=True)
class ShapeConfig(Settings):
    """Which island template, how much land and how rough its coast."""

    group = "shape"
    error = ConfigError

    island_shape: str = setting("auto", "island template (radial: the seed's centred island, this stage off; "
                                "auto: one of the others drawn from the seed)", choices=SHAPES)
    land_share: float = setting(0.4, "share of the canvas that is land (at most the share inside the margin)",
                                low=0.05, high=0.8)
    coast_roughness: float = setting(0.22, "amplitude of the Perlin noise on the land potential, a share of the "
                                     "canvas side the coast moves by (0: the template's smooth coast)",
                                     low=0.0, high=0.5)
    coast_wavelength: float = setting(350.0, "Perlin wavelength of the coastline noise", low=1.0, high=1e7,
                                      unit="canvas units")
    coast_octaves: int = setting(4, "Perlin octaves of the coastline noise", low=1, high=10)
    shape_margin: float = setting(0.06, "sea kept along the canvas border, as a share of the canvas side",
                                  low=0.02, high=0.3)
    uplift_noise: float = setting(0.6, "amplitude of the Perlin noise on the uplift field (0: the template's alone)",
                                  low=0.0, high=2.0)
    uplift_wavelength: float = setting(500.0, "Perlin wavelength of the uplift noise", low=1.0, high=1e7,
                                       unit="canvas units")


# -- noise -----------------------------------------------------------------------------------------


def _perlin(x: np.ndarray, y: np.ndarray, wavelength: float, octaves: int, offsets: tuple[float, float, int]
            ) -> np.ndarray:
    """Fractal Perlin noise at canvas points (``x / wavelength`` noise units, shifted by ``offsets``)."""
    ox, oy, base = offsets
    nx = (x / wavelength + ox).tolist()
    ny = (y / wavelength + oy).tolist()
    # pnoise2 is a scalar C function (about 0.4 us a call): one call per point is cheap enough.
    return np.fromiter((noise.pnoise2(a, b, octaves=octaves, persistence=0.5, lacunarity=2.0, base=base)
                        for a, b in zip(nx, ny)), dtype=np.float64, count=len(nx))


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# -- primitives, in shares of the canvas ------------------------------------------------------------


def _polyline_distance(u: np.ndarray, v: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point to a polyline, and where along it (0 at its start, 1 at its end)
    the nearest point lies."""
    seg = np.diff(points, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    starts = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
    best = np.full(u.shape, np.inf)
    along = np.zeros(u.shape)
    for k, (p, d, length) in enumerate(zip(points[:-1], seg, lengths)):
        s = np.clip(((u - p[0]) * d[0] + (v - p[1]) * d[1]) / (length * length), 0.0, 1.0)
        dist = np.hypot(u - p[0] - s * d[0], v - p[1] - s * d[1])
        closer = dist < best
        best = np.where(closer, dist, best)
        along = np.where(closer, starts[k] + s * (starts[k + 1] - starts[k]), along)
    return best, along


def _elliptic(u: np.ndarray, v: np.ndarray, cx: float, cy: float, rx: float, ry: float, angle: float) -> np.ndarray:
    """Distance from (cx, cy) in units of an ellipse of semi-axes rx, ry turned by ``angle``: 1 on it."""
    c, s = math.cos(angle), math.sin(angle)
    du, dv = u - cx, v - cy
    a = (du * c + dv * s) / rx
    b = (-du * s + dv * c) / ry
    return np.hypot(a, b)


def _offset_centre(rng: np.random.Generator, low: float, high: float) -> np.ndarray:
    """A point ``low`` to ``high`` (shares of the canvas) from its centre, in a random direction."""
    r, a = rng.uniform(low, high), rng.uniform(0.0, 2.0 * math.pi)
    return np.array([0.5 + r * math.cos(a), 0.5 + r * math.sin(a)])


# A template draws its parameters from the stream and returns field(u, v) -> (potential, spine):
# the land potential, a signed distance in shares of the canvas to the template's own coast
# (positive inside, so about ``land_share`` of the canvas is above 0), and the spine in [0, 1],
# both without noise. ``room`` is how far from the canvas centre land may reach (half the canvas
# less the margin and a little more, for the coast noise).
Field = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _within(rng: np.random.Generator, reach: float, room: float, most: float) -> np.ndarray:
    """A centre at most ``most`` from the canvas centre and, where there is room, so that ``reach``
    about it stays within ``room``."""
    return _offset_centre(rng, 0.0, max(0.0, min(most, room - reach)))


def _volcano(rng: np.random.Generator, share: float, room: float) -> Field:
    radius = math.sqrt(share / math.pi)
    stretch, angle = rng.uniform(1.0, 1.5), rng.uniform(0.0, math.pi)
    stretch = max(1.0, min(stretch, room / radius))  # no longer than the canvas holds
    centre = _within(rng, radius * stretch, room, 0.15)
    vents = []
    for _ in range(int(rng.integers(1, 3))):
        a = rng.uniform(0.0, 2.0 * math.pi)
        r = radius * rng.uniform(0.5, 0.8)
        vents.append((centre[0] + r * math.cos(a), centre[1] + r * math.sin(a), radius * rng.uniform(0.25, 0.4),
                      rng.uniform(0.4, 0.7)))

    def field(u, v):
        q = _elliptic(u, v, centre[0], centre[1], stretch, 1.0 / stretch, angle)
        potential = radius - q
        spine = np.exp(-(q / (0.3 * radius)) ** 2)
        for x, y, r, h in vents:
            dv = np.hypot(u - x, v - y)
            potential = np.maximum(potential, r - dv)
            spine = np.maximum(spine, h * np.exp(-(dv / (0.5 * r)) ** 2))
        return potential, spine
    return field


def _ridge(rng: np.random.Generator, share: float, room: float) -> Field:
    # Within 25 degrees of a diagonal: a third of the canvas as land is only elongated along one.
    angle = math.pi / 4.0 + 0.5 * math.pi * int(rng.integers(2)) + math.radians(rng.uniform(-25.0, 25.0))
    direction = np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-direction[1], direction[0]])
    # As long as the canvas allows along its direction (the tips are thin), as wide as the land
    # share then asks: 2 * 0.85 * length * half + pi * half**2 = share.
    span = 2.0 * room / max(abs(direction[0]), abs(direction[1]))
    length = rng.uniform(0.8, 1.0) * span
    for _ in range(6):
        half = (-1.7 * length + math.sqrt((1.7 * length) ** 2 + 4.0 * math.pi * share)) / (2.0 * math.pi)
        length = min(length, max(span - 0.8 * half, 0.2))
    centre = _within(rng, 0.5 * length + 0.4 * half, room, 0.08)
    ts = np.linspace(-0.5, 0.5, 5)
    bends = rng.uniform(-0.12, 0.12, size=5) * np.sin(np.pi * (ts + 0.5))
    points = centre + np.outer(ts * length, direction) + np.outer(bends, normal)

    def field(u, v):
        d, _ = _polyline_distance(u, v, points)
        # Where along the ridge, from its straight axis: continuous, unlike the nearest point's place.
        along = np.clip(((u - centre[0]) * direction[0] + (v - centre[1]) * direction[1]) / length + 0.5, 0.0, 1.0)
        width = half * (1.3 - 0.9 * (2.0 * np.abs(along - 0.5)) ** 2)
        potential = width - d
        spine = np.exp(-(d / (0.4 * width)) ** 2) * (1.0 - 0.5 * np.abs(along - 0.5))
        return potential, spine
    return field


def _fit(centres: np.ndarray, reaches: np.ndarray, room: float) -> np.ndarray:
    """``centres`` moved as one so that discs of ``reaches`` about them stay within ``room`` of the
    canvas centre where they can (centred where they cannot)."""
    low = (centres - reaches[:, None]).min(axis=0)
    high = (centres + reaches[:, None]).max(axis=0)
    shift = np.where(high - low > 2.0 * room, 0.5 - 0.5 * (low + high),
                     np.maximum(0.5 - room - low, 0.0) + np.minimum(0.5 + room - high, 0.0))
    return centres + shift


def _massif(rng: np.random.Generator, share: float, room: float) -> Field:
    k = int(rng.integers(2, 5))
    sizes = rng.uniform(0.6, 1.0, size=k)
    # The bumps overlap: their discs hold about 1.3 times the land share.
    radii = sizes * math.sqrt(1.3 * share / (math.pi * (sizes**2).sum()))
    # A chain of uplift centres turning at random, each overlapping the one before.
    heading = rng.uniform(0.0, 2.0 * math.pi)
    centres = [np.zeros(2)]
    for a, b in zip(radii[:-1], radii[1:]):
        heading += rng.uniform(-0.9, 0.9)
        step = rng.uniform(0.7, 1.0) * (a + b)
        centres.append(centres[-1] + step * np.array([math.cos(heading), math.sin(heading)]))
    centres = np.array(centres)
    centres = centres - centres.mean(axis=0) + _offset_centre(rng, 0.0, 0.1)
    stretch = rng.uniform(1.0, 1.4, size=k)
    centres = _fit(centres, radii * stretch, room)
    bumps = [(c[0], c[1], r, st, rng.uniform(0.0, math.pi), h)
             for c, r, st, h in zip(centres, radii, stretch, sizes)]

    def field(u, v):
        parts, spine = [], np.zeros(u.shape)
        for cx, cy, r, stretch, a, h in bumps:
            q = _elliptic(u, v, cx, cy, stretch, 1.0 / stretch, a)
            parts.append(r - q)
            spine = np.maximum(spine, h * np.exp(-(q / (0.5 * r)) ** 2))
        # A smooth maximum (log-sum-exp, 0.04 of the canvas wide) fills the saddles between bumps.
        stack = np.stack(parts) / 0.04
        top = stack.max(axis=0)
        potential = 0.04 * (top + np.log(np.exp(stack - top).sum(axis=0))) - 0.04 * math.log(k)
        return potential, spine
    return field


def _crescent(rng: np.random.Generator, share: float, room: float) -> Field:
    radius = rng.uniform(0.22, 0.27)
    sweep = math.radians(rng.uniform(200.0, 260.0))
    half = share / (2.0 * radius * sweep * 0.8)
    facing = rng.uniform(0.0, 2.0 * math.pi)
    centre = _within(rng, radius + half, room, 0.1)
    a = facing - 0.5 * sweep + np.linspace(0.0, sweep, 41)
    points = centre + radius * np.column_stack([np.cos(a), np.sin(a)])

    def field(u, v):
        d, _ = _polyline_distance(u, v, points)
        # Where along the arc, from the angle about its centre: continuous (both horns meet at the
        # back of the gap with the same width).
        turn = np.abs(np.angle(np.exp(1j * (np.arctan2(v - centre[1], u - centre[0]) - facing))))
        horns = np.minimum(turn / (0.5 * sweep), 1.0) ** 2
        width = half * (1.25 - 0.75 * horns)
        potential = width - d
        spine = np.exp(-(d / (0.4 * width)) ** 2) * (1.0 - 0.5 * horns)
        return potential, spine
    return field


def _atoll(rng: np.random.Generator, share: float, room: float) -> Field:
    radius = rng.uniform(0.26, 0.3)
    half = min(share / (4.0 * math.pi * radius), 0.6 * radius)
    stretch, angle = rng.uniform(1.0, 1.2), rng.uniform(0.0, math.pi)
    stretch = max(1.0, min(stretch, room / (radius + half)))
    centre = _within(rng, (radius + half) * stretch, room, 0.05)
    passes = rng.uniform(0.0, 2.0 * math.pi, size=int(rng.integers(1, 3)))

    def field(u, v):
        q = _elliptic(u, v, centre[0], centre[1], stretch, 1.0 / stretch, angle)
        d = np.abs(q - radius)
        theta = np.arctan2(v - centre[1], u - centre[0])
        cut = np.zeros(u.shape)
        for p in passes:
            gap = np.angle(np.exp(1j * (theta - p)))
            cut = np.maximum(cut, np.exp(-(gap / 0.1) ** 2))
        # The lagoon stays sea whatever the land share.
        lagoon = 1.0 - _smoothstep(0.3 * radius, 0.6 * radius, q)
        potential = half - d - 1.5 * half * cut - lagoon
        spine = np.exp(-(d / (0.45 * half)) ** 2) * (1.0 - 0.8 * cut)
        return potential, spine
    return field


def _islands(centres: np.ndarray, radii: np.ndarray, heights: np.ndarray) -> Field:
    """Separate islands: the largest cone wins, and a channel opens where the two largest are equal."""
    def field(u, v):
        dist = [np.hypot(u - cx, v - cy) for cx, cy in centres]
        cones = np.stack([r - d for d, r in zip(dist, radii)])
        peaks = np.stack([h * np.exp(-(d / (0.5 * r)) ** 2) for d, r, h in zip(dist, radii, heights)])
        order = np.sort(cones, axis=0)
        first, second = order[-1], order[-2]
        channel = 0.1 * (1.0 - _smoothstep(0.0, 0.05, first - second))
        return first - channel, peaks.max(axis=0)
    return field


def _place(rng: np.random.Generator, radii: np.ndarray, fixed: list[tuple[np.ndarray, float]], room: float,
           spacing: float) -> list[np.ndarray]:
    """Centres for ``radii`` within ``room`` of the canvas centre, each at least
    ``spacing * (r_i + r_j)`` from the others (relaxed step by step when the canvas is too crowded)."""
    placed = list(fixed)
    result = []
    for r in radii:
        gap = spacing
        for attempt in range(400):
            if attempt and attempt % 50 == 0:
                gap *= 0.85
            reach = max(0.0, room - 0.8 * r)
            c = rng.uniform(0.5 - reach, 0.5 + reach, size=2)
            if all(np.hypot(*(c - q)) >= gap * (r + s) for q, s in placed):
                break
        placed.append((c, r))
        result.append(c)
    return result


def _satellites(rng: np.random.Generator, share: float, room: float) -> Field:
    k = int(rng.integers(2, 6))
    small = rng.uniform(0.2, 0.35, size=k)
    scale = math.sqrt(share / (math.pi * (1.0 + (small**2).sum())))
    main_r, small_r = scale, small * scale
    centre = _within(rng, main_r, room, 0.12)
    islets = _place(rng, small_r, [(centre, main_r)], room, 1.2)
    return _islands(np.array([centre, *islets]), np.array([main_r, *small_r]),
                    np.array([1.0, *(0.8 * np.sqrt(small))]))


def _archipelago(rng: np.random.Generator, share: float, room: float) -> Field:
    k = int(rng.integers(4, 9))
    sizes = np.sort(np.exp(rng.uniform(math.log(0.3), 0.0, size=k)))[::-1]
    radii = sizes * math.sqrt(share / (math.pi * (sizes**2).sum()))
    centres = _place(rng, radii, [], room, 1.15)
    return _islands(np.array(centres), radii, np.sqrt(sizes))


_MAKERS = {"volcano": _volcano, "ridge": _ridge, "massif": _massif, "crescent": _crescent, "atoll": _atoll,
           "satellites": _satellites, "archipelago": _archipelago}


# -- the field and the stage -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Drawn:
    template: str
    field: Field
    coast: tuple[float, float, int]
    warp_x: tuple[float, float, int]
    warp_y: tuple[float, float, int]
    rise: tuple[float, float, int]


def _draw(settings: ShapeConfig, rng: np.random.Generator) -> _Drawn:
    coast, warp_x, warp_y, rise = (noise_offsets(rng) for _ in range(4))
    template = settings.island_shape
    if template == "auto":
        template = TEMPLATES[int(rng.integers(len(TEMPLATES)))]
    field = _MAKERS[template](rng, settings.land_share, 0.5 - settings.shape_margin - 0.04)
    return _Drawn(template, field, coast, warp_x, warp_y, rise)


def _evaluate(points: np.ndarray, size: float, settings: ShapeConfig, drawn: _Drawn
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Potential, spine and uplift noise at canvas points."""
    x, y = points[:, 0], points[:, 1]
    u, v = x / size, y / size
    # A gentle domain warp (at most about 0.1 of the canvas with the default roughness) bends the
    # template's geometric bumps into less regular outlines; it moves with the coast noise.
    warp = 0.6 * settings.coast_roughness
    wavelength = 2.0 * settings.coast_wavelength
    wu = u + warp * _perlin(x, y, wavelength, 3, drawn.warp_x)
    wv = v + warp * _perlin(x, y, wavelength, 3, drawn.warp_y)
    potential, spine = drawn.field(wu, wv)
    potential = potential + settings.coast_roughness * _perlin(x, y, settings.coast_wavelength,
                                                               settings.coast_octaves, drawn.coast)
    # The taper towards the margin reads the border distance through the warp too (twice as
    # strong), so an island pressed against the margin gets a wavy coast there, not a straight one;
    # within the margin itself the potential is far below any threshold.
    m = settings.shape_margin
    bu, bv = 2.0 * wu - u, 2.0 * wv - v
    wavy = np.minimum(np.minimum(bu, bv), np.minimum(1.0 - bu, 1.0 - bv))
    potential = potential - 0.3 * (1.0 - _smoothstep(m, m + _TAPER, wavy))
    border = np.minimum(np.minimum(u, v), np.minimum(1.0 - u, 1.0 - v))
    potential = np.where(border <= m, _FLOOR, potential)
    rise = _perlin(x, y, settings.uplift_wavelength, 3, drawn.rise) / 0.7
    return potential, np.clip(spine, 0.0, 1.0), rise


def _lattice(size: float) -> np.ndarray:
    c = (np.arange(LATTICE) + 0.5) * (size / LATTICE)
    gx, gy = np.meshgrid(c, c)
    return np.column_stack([gx.ravel(), gy.ravel()])


def land_potential(sites: np.ndarray, canvas_size: float, settings: ShapeConfig, rng: np.random.Generator
                   ) -> tuple[str, np.ndarray, float, float, np.ndarray, np.ndarray] | None:
    """The template drawn, the potential at ``sites``, the land threshold, the inland ramp width,
    the spine and the uplift noise at ``sites``; None for ``radial``."""
    if settings.island_shape == "radial":
        return None
    drawn = _draw(settings, rng)
    lattice, _, _ = _evaluate(_lattice(canvas_size), canvas_size, settings, drawn)
    threshold = max(float(np.quantile(lattice, 1.0 - settings.land_share)), _FLOOR + 1.0)
    inland = lattice[lattice > threshold] - threshold
    ramp = float(np.median(inland)) if len(inland) else 1.0
    potential, spine, rise = _evaluate(np.asarray(sites, dtype=np.float64), canvas_size, settings, drawn)
    return drawn.template, potential, threshold, max(ramp, 1e-9), spine, rise


def shape(sites: np.ndarray, canvas_size: float, settings: ShapeConfig, rng: np.random.Generator
          ) -> tuple[np.ndarray, np.ndarray] | None:
    """The land mask and relative uplift of the seed's island template; None for ``radial``.

    Parameters
    ----------
    sites : (n, 2) float64, canvas units
    canvas_size : the canvas side, canvas units
    settings : ShapeConfig
    rng : the stage's random stream (template, noise offsets and template parameters)

    Returns
    -------
    is_land : (n,) bool, where the potential exceeds the lattice threshold
    uplift : (n,) float64 in [0, 1], 0 at sea, rising from 0 at the coast, max 1 over the land
    """
    found = land_potential(sites, canvas_size, settings, rng)
    if found is None:
        return None
    _, potential, threshold, ramp, spine, rise = found
    is_land = potential > threshold
    uplift = (_smoothstep(0.0, ramp, potential - threshold) * (0.2 + 0.8 * spine)
              * np.maximum(0.0, 1.0 + settings.uplift_noise * rise))
    uplift = np.where(is_land, uplift, 0.0)
    top = float(uplift.max()) if len(uplift) else 0.0
    uplift = uplift / top if top > 0.0 else uplift
    return is_land, np.clip(uplift, 0.0, 1.0)


def shape_stage(sites: np.ndarray, canvas_size: float, is_border: np.ndarray, settings: ShapeConfig,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """The stage: :func:`shape`, with no land in the cells touching the canvas border (the ocean
    beyond the map), whatever the cell count."""
    result = shape(sites, canvas_size, settings, rng)
    if result is None:
        return None
    is_land, uplift = result
    is_land = is_land & ~is_border
    uplift = np.where(is_land, uplift, 0.0)
    top = float(uplift.max()) if len(uplift) else 0.0
    return is_land, uplift / top if top > 0.0 else uplift


UPLIFT = Attribute("uplift", "float", "relative rock uplift rate from the island's shape template: 0 at sea and "
                   "on the coast, 1 where it is strongest", minimum=0.0, maximum=1.0, decimals=4)

# Its stream is derived from its name: adding it reshuffled no other stage. It rewrites the land
# stage's mask, so the elevation stage after it measures the distance to this coast.
STAGE = Stage("shape", shape_stage, reads=("sites", "canvas_size", "is_border"), writes=(IS_LAND, UPLIFT), updates=("is_land",),
              group="shape", settings=ShapeConfig, random=True, optional=True)
