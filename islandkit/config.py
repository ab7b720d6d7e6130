"""Island configuration: frozen dataclasses grouped by pipeline stage, validated on construction.

Every field is checked when a config is built, so a bad value is reported once, by name, with the
range it must lie in, before any work starts. Configs load from TOML (sections named like the
groups below) and convert back with :meth:`IslandConfig.to_dict`.

Defaults follow the seed report: 5000 sites in a 1500 x 1500 canvas, 50 Lloyd iterations, land
where ``falloff + 0.5 * perlin > 0.3``, freshwater from the 0.5 +- 0.1 elevation band at 20 %.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

__all__ = [
    "ConfigError",
    "CanvasConfig",
    "SitesConfig",
    "LandConfig",
    "WaterConfig",
    "IslandConfig",
    "MIN_CELLS",
    "MAX_CELLS",
    "PRESETS",
]

#: Fewer cells than this cannot hold a coast, an interior and a sea around it.
MIN_CELLS = 16
#: More than this does not fit the memory budget of one process (see PEAK_BYTES_PER_CELL).
MAX_CELLS = 5_000_000
#: Peak memory of generating and exporting every format, per cell (benchmarks/bench_export.py
#: measured about 3 kB at 1,000,000 cells); used to refuse impossible requests up front.
PEAK_BYTES_PER_CELL = 3_000
#: Largest seed accepted: numpy's SeedSequence takes any non-negative int, TOML stops at 2**63 - 1.
MAX_SEED = 2**63 - 1
#: Upper bound of the file size read by :meth:`IslandConfig.from_toml`; configs are a few hundred bytes.
MAX_TOML_BYTES = 1_000_000

SAMPLING_METHODS = ("uniform", "poisson", "hex")

#: Named starting points for a config: ``seed`` is the seed report's pipeline (the defaults);
#: ``large`` is the fast path for big maps: a jittered hexagonal lattice needs two Lloyd steps to
#: be as even as 50 steps from uniform points (benchmarks/bench_export.py measures it).
PRESETS: dict[str, dict[str, Any]] = {
    "seed": {},
    "large": {"sampling": "hex", "lloyd_iterations": 2},
}


class ConfigError(ValueError):
    """A config value, key or file that is not allowed; the message names it and says what is."""


def _check_int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} = {value!r}: must be an integer from {lo} to {hi}")
    if not lo <= value <= hi:
        raise ConfigError(f"{name} = {value}: must be an integer from {lo} to {hi}")


def _check_float(name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False) -> None:
    bracket = "(" if lo_open else "["
    allowed = f"a finite number in {bracket}{lo:g}, {hi:g}]"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} = {value!r}: must be {allowed}")
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value}: must be {allowed}")
    if value > hi or value < lo or (lo_open and value == lo):
        raise ConfigError(f"{name} = {value:g}: must be {allowed}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name} = {value!r}: must be one of {', '.join(choices)}")


@dataclass(frozen=True)
class CanvasConfig:
    """The square canvas the sites live in: x right, y down, ``size`` canvas units a side."""

    size: float = 1500.0

    def __post_init__(self) -> None:
        _check_float("canvas.size", self.size, 0.0, 1e7, lo_open=True)
        object.__setattr__(self, "size", float(self.size))


@dataclass(frozen=True)
class SitesConfig:
    """How many Voronoi sites, how they are sampled, and how many Lloyd iterations relax them."""

    cells: int = 5000
    sampling: str = "uniform"
    lloyd_iterations: int = 50

    def __post_init__(self) -> None:
        if isinstance(self.cells, int) and not isinstance(self.cells, bool) and self.cells > MAX_CELLS:
            need = self.cells * PEAK_BYTES_PER_CELL / 1e9
            raise ConfigError(
                f"sites.cells = {self.cells}: must be an integer from {MIN_CELLS} to {MAX_CELLS}; "
                f"that many cells would need about {need:,.0f} GB of memory"
            )
        _check_int("sites.cells", self.cells, MIN_CELLS, MAX_CELLS)
        _check_choice("sites.sampling", self.sampling, SAMPLING_METHODS)
        _check_int("sites.lloyd_iterations", self.lloyd_iterations, 0, 1000)


@dataclass(frozen=True)
class LandConfig:
    """Land mask: ``1 - d**falloff + noise_amplitude * perlin(x / noise_scale) > threshold``.

    ``d`` is the distance from the canvas centre divided by half the canvas size (1 at the middle of
    each edge), ``perlin`` is ``noise.pnoise2`` summed over ``octaves``.
    """

    noise_scale: float = 300.0
    octaves: int = 4
    persistence: float = 0.5
    lacunarity: float = 2.0
    noise_amplitude: float = 0.5
    threshold: float = 0.3
    falloff: float = 1.0

    def __post_init__(self) -> None:
        _check_float("land.noise_scale", self.noise_scale, 0.0, 1e7, lo_open=True)
        _check_int("land.octaves", self.octaves, 1, 16)
        _check_float("land.persistence", self.persistence, 0.0, 1.0)
        _check_float("land.lacunarity", self.lacunarity, 1.0, 8.0)
        _check_float("land.noise_amplitude", self.noise_amplitude, 0.0, 10.0)
        _check_float("land.threshold", self.threshold, -10.0, 10.0)
        _check_float("land.falloff", self.falloff, 0.0, 10.0, lo_open=True)
        for f in ("noise_scale", "persistence", "lacunarity", "noise_amplitude", "threshold", "falloff"):
            object.__setattr__(self, f, float(getattr(self, f)))


@dataclass(frozen=True)
class WaterConfig:
    """Freshwater: a random ``fraction`` of the land cells whose elevation is within
    ``tolerance`` of ``target_elevation`` (strictly)."""

    target_elevation: float = 0.5
    tolerance: float = 0.1
    fraction: float = 0.2

    def __post_init__(self) -> None:
        _check_float("water.target_elevation", self.target_elevation, 0.0, 1.0)
        _check_float("water.tolerance", self.tolerance, 0.0, 1.0)
        _check_float("water.fraction", self.fraction, 0.0, 1.0)
        for f in ("target_elevation", "tolerance", "fraction"):
            object.__setattr__(self, f, float(getattr(self, f)))


_GROUPS: dict[str, type] = {
    "canvas": CanvasConfig,
    "sites": SitesConfig,
    "land": LandConfig,
    "water": WaterConfig,
}


@dataclass(frozen=True)
class IslandConfig:
    """Everything that determines an island. Equal configs give equal islands, byte for byte."""

    seed: int = 1
    canvas: CanvasConfig = field(default_factory=CanvasConfig)
    sites: SitesConfig = field(default_factory=SitesConfig)
    land: LandConfig = field(default_factory=LandConfig)
    water: WaterConfig = field(default_factory=WaterConfig)

    def __post_init__(self) -> None:
        _check_int("seed", self.seed, 0, MAX_SEED)
        for group, cls in _GROUPS.items():
            if not isinstance(getattr(self, group), cls):
                raise ConfigError(f"{group}: must be a {cls.__name__}, got {type(getattr(self, group)).__name__}")

    # -- conversion -------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (``{"seed": 1, "canvas": {"size": 1500.0}, ...}``), TOML/JSON ready."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "config") -> "IslandConfig":
        """Build from a nested mapping as :meth:`to_dict` returns; unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: must be a table of settings, got {type(data).__name__}")
        allowed = ["seed", *_GROUPS]
        unknown = [k for k in data if k not in allowed]
        if unknown:
            raise ConfigError(f"{source}: unknown key {unknown[0]!r}; allowed: {', '.join(allowed)}")
        kwargs: dict[str, Any] = {}
        if "seed" in data:
            kwargs["seed"] = data["seed"]
        for group, group_cls in _GROUPS.items():
            if group not in data:
                continue
            section = data[group]
            if not isinstance(section, Mapping):
                raise ConfigError(f"{source}: [{group}] must be a table, got {type(section).__name__}")
            names = [f.name for f in fields(group_cls)]
            bad = [k for k in section if k not in names]
            if bad:
                raise ConfigError(
                    f"{source}: unknown key {group}.{bad[0]!r}; allowed in [{group}]: {', '.join(names)}"
                )
            try:
                kwargs[group] = group_cls(**section)
            except ConfigError as exc:
                raise ConfigError(f"{source}: {exc}") from None
        try:
            return cls(**kwargs)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "IslandConfig":
        """Load a TOML file whose top level holds ``seed`` and tables ``[canvas]``, ``[sites]``,
        ``[land]``, ``[water]``. Raises :class:`ConfigError` naming the file on any problem."""
        path = Path(path)
        try:
            size = path.stat().st_size
            if size > MAX_TOML_BYTES:
                raise ConfigError(f"{path}: config file is {size} bytes; at most {MAX_TOML_BYTES} are read")
            raw = path.read_bytes()
        except ConfigError:
            raise
        except IsADirectoryError:
            raise ConfigError(f"{path}: is a folder, expected a TOML config file") from None
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read config file ({exc.strerror or exc})") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not UTF-8 text at byte {exc.start}; a TOML config must be UTF-8") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        return cls.from_dict(data, source=str(path))

    # -- overrides ------------------------------------------------------------------------------------

    def with_preset(self, name: str) -> "IslandConfig":
        """This config with the settings of preset ``name`` (see :data:`PRESETS`) applied."""
        if name not in PRESETS:
            raise ConfigError(f"preset {name!r}: must be one of {', '.join(PRESETS)}")
        return self.replace(**PRESETS[name]) if PRESETS[name] else self

    def replace(self, **overrides: Any) -> "IslandConfig":
        """A copy with fields replaced by their plain names (``cells=2000``, ``threshold=0.4``).

        Field names are unique across the groups, so a plain name says which group it belongs to;
        ``lloyd`` is accepted as a short name for ``lloyd_iterations``.
        """
        if "lloyd" in overrides:
            overrides["lloyd_iterations"] = overrides.pop("lloyd")
        top: dict[str, Any] = {}
        per_group: dict[str, dict[str, Any]] = {}
        for key, value in overrides.items():
            if key == "seed":
                top["seed"] = value
                continue
            if key in _GROUPS:
                top[key] = value
                continue
            group = _FIELD_GROUP.get(key)
            if group is None:
                raise ConfigError(f"unknown setting {key!r}; allowed: {', '.join(sorted(['seed', *_FIELD_GROUP]))}")
            per_group.setdefault(group, {})[key] = value
        for group, changes in per_group.items():
            top[group] = dataclasses.replace(top.get(group, getattr(self, group)), **changes)
        return dataclasses.replace(self, **top)


_FIELD_GROUP: dict[str, str] = {f.name: g for g, cls in _GROUPS.items() for f in fields(cls)}
assert len(_FIELD_GROUP) == sum(len(fields(c)) for c in _GROUPS.values()), "field names must be unique"
