"""Island configuration: one frozen settings group per pipeline stage, validated on construction, TOML in and out.

Every field is checked when a config is built, so a bad value is reported once, by name, with the
range it must lie in, before any work starts. The groups are the ``canvas`` here and the settings
classes the stages declare (``sites`` in :mod:`islandkit.sampling`, ``land`` in
:mod:`islandkit.terrain`, ``water`` in :mod:`islandkit.water`, ...); configs load from TOML
(one table per group) and convert back with :meth:`IslandConfig.to_dict`.

The canvas and sites follow the seed report (5000 sites in a 1500 x 1500 canvas, 50 Lloyd
iterations); the land is the uplift terrain (:data:`DEFAULT_PRESET`), and ``--preset reference``
(:data:`PRESETS`) gives the seed's pipeline. A TOML file may start from a preset with a top-level
``preset = "reference"``: its tables then change that preset's values.
"""
from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from .limits import MAX_CELLS, MAX_SEED, MAX_TOML_BYTES, MIN_CANVAS, MIN_CELLS, PEAK_BYTES_PER_CELL
from .settings import ConfigError, Settings, setting
from . import stages as _stages

__all__ = [
    "ConfigError",
    "CanvasConfig",
    "IslandConfig",
    "config_groups",
    "field_groups",
    "setting_infos",
    "MIN_CELLS",
    "MAX_CELLS",
    "PRESETS",
    "PRESET_ALIASES",
    "DEFAULT_PRESET",
]

SAMPLING_METHODS = ("uniform", "poisson", "hex")

#: The seed report's values of the settings whose defaults are the uplift terrain's: applied over
#: any config, they give the seed's pipeline (distance-to-sea elevation, one radial island, rivers
#: and lakes counted in cells, no climate stages) bit for bit.
_SEED_PIPELINE: dict[str, Any] = {
    "island_shape": "radial", "land_share": 0.35, "landscape": "distance", "lake_basin_depth": 0.0,
    "simulate": False, "diffuse_moisture": False, "whittaker": False, "moisture_scale_height": 0.0,
    "upslope_height": 0.0, "beach_width": 0.0, "marsh_moisture": 0.85, "channel_area": 0.0,
    "width_coefficient": 0.0, "meander_amplitude": 0.0, "min_lake_area": 0.0, "lake_catchment_ratio": 0.0,
    "monotone_beds": False,
}

#: Named starting points for a config, each a set of settings applied over it. ``uplift`` is the
#: default island (elevation from uplift and stream power, :mod:`islandkit.uplift`; rivers, lakes,
#: beaches and rain in metres): its values are the declared defaults, written out so that
#: ``--config old.toml --preset uplift`` turns any config into it. ``reference`` is the seed
#: report's pipeline; ``natural`` is the seed's elevation with relief, erosion
#: (:mod:`islandkit.erosion`) and the climate stages (:mod:`islandkit.climate`). ``large`` is the
#: fast path for big maps, with any of them: a jittered hexagonal lattice needs two Lloyd steps to
#: be as even as 50 steps from uniform points (benchmarks/bench_export.py measures it).
PRESETS: dict[str, dict[str, Any]] = {
    "uplift": {"island_shape": "auto", "land_share": 0.4, "landscape": "uplift", "critical_slope": 90.0,
               "lake_basin_depth": 3.0,
               "simulate": True, "diffuse_moisture": True, "whittaker": True, "moisture_scale_height": 2200.0,
               "upslope_height": 1000.0, "beach_width": 25.0, "channel_area": 3000.0, "width_coefficient": 8.0,
               "meander_amplitude": 1.5, "marsh_moisture": 0.95, "min_lake_area": 1000.0,
               "lake_catchment_ratio": 6.0, "monotone_beds": True},
    "reference": dict(_SEED_PIPELINE),
    "large": {"sampling": "hex", "lloyd_iterations": 2},
    "natural": {**_SEED_PIPELINE, "weight": 0.5, "ridged": True, "simulate": True, "erosion_passes": 8,
                "talus": 0.2, "diffuse_moisture": True, "whittaker": True},
}
#: The preset whose values are the declared defaults: ``IslandConfig()`` is this island.
DEFAULT_PRESET = "uplift"
#: Old preset names still accepted, with a deprecation message: ``seed`` read too much like ``--seed``.
PRESET_ALIASES = {"seed": "reference"}


#: Most dots before the ``=`` of a line (or in a ``[table]`` header) of a config file. Real keys
#: have at most two (``[sites] cells``, ``sites.cells``); tomllib's time grows faster than the key,
#: 15 s for one 31,000-part key in 62 kB, so such a line is refused before it is parsed.
MAX_KEY_DOTS = 256


def _check_dotted_keys(text: str, path: Path) -> None:
    for number, line in enumerate(text.splitlines(), 1):
        head = line.split("=", 1)[0] if "=" in line else line
        if head.count(".") > MAX_KEY_DOTS:
            raise ConfigError(f"{path}: line {number}: a key of {head.count('.') + 1} dotted parts; "
                              f"config keys have at most {MAX_KEY_DOTS + 1}")


@dataclass(frozen=True)
class CanvasConfig(Settings):
    """The square canvas the sites live in: x right, y down, ``size`` canvas units a side."""

    group = "canvas"
    error = ConfigError

    size: float = setting(1500.0, "canvas side (1 canvas unit is meters_per_unit metres in 3D files)", low=MIN_CANVAS,
                          high=1e7, flag="--canvas-size", unit="canvas units")


def _stage_groups(stage_list) -> dict[str, type]:
    groups: dict[str, type] = {"canvas": CanvasConfig}
    for stage in stage_list:
        if stage.group is None:
            continue
        if getattr(stage.settings, "group", None) != stage.group:
            raise TypeError(f"stage {stage.name!r}: its settings class {stage.settings.__name__} must declare "
                            f"group = {stage.group!r}")
        if groups.setdefault(stage.group, stage.settings) is not stage.settings:
            raise TypeError(f"config group {stage.group!r} is declared with two settings classes")
    return groups


def _owners(groups: Mapping[str, type]) -> dict[str, str]:
    owner: dict[str, str] = {}
    for group, cls in groups.items():
        for f in fields(cls):
            if owner.setdefault(f.name, group) != group:
                raise TypeError(f"config field {f.name!r} is in two groups: field names must be unique")
    return owner


class _Registry:
    """The groups and field owners of one stage list, built once per list (the list is a tuple,
    replaced whole when a test or a plug-in extends the pipeline)."""

    stage_list: tuple = ()
    groups: Mapping[str, type] = MappingProxyType({})
    owners: Mapping[str, str] = MappingProxyType({})

    @classmethod
    def current(cls) -> "type[_Registry]":
        if _stages.STAGES is not cls.stage_list:
            groups = _stage_groups(_stages.STAGES)
            cls.owners = MappingProxyType(_owners(groups))
            cls.groups = MappingProxyType(groups)
            cls.stage_list = _stages.STAGES
        return cls


# Checked at import: every group declares its name, and field names are unique across groups.
_Registry.current()


def config_groups() -> Mapping[str, type]:
    """Every config group, ``name -> settings class``: ``canvas``, then each stage's, in pipeline order
    (read from the stage declarations, :data:`islandkit.stages.STAGES`)."""
    return _Registry.current().groups


def field_groups() -> Mapping[str, str]:
    """Plain field name -> its group; field names are unique across groups, so a name says its group."""
    return _Registry.current().owners


def setting_infos() -> tuple:
    """Every island setting's :class:`~islandkit.settings.SettingInfo`, group by group."""
    return tuple(info for cls in config_groups().values() for info in cls.infos())


class IslandConfig:
    """Everything that determines an island. Equal configs give equal islands, byte for byte.

    ``IslandConfig(seed=7, land=LandConfig(threshold=0.4))``; groups not given take their
    defaults. Each group is an attribute (``config.sites.cells``); the config is immutable.
    """

    __slots__ = ("seed", "_groups")

    def __init__(self, seed: int = 1, **groups: Any) -> None:
        known = config_groups()
        unknown = [g for g in groups if g not in known]
        if unknown:
            raise ConfigError(f"unknown config group {unknown[0]!r}; allowed: {', '.join(known)}")
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ConfigError(f"seed = {seed!r}: must be an integer from 0 to {MAX_SEED}")
        values = {}
        for group, cls in known.items():
            value = groups.get(group)
            value = cls() if value is None else value
            if not isinstance(value, cls):
                raise ConfigError(f"{group}: must be a {cls.__name__}, got {type(value).__name__}")
            values[group] = value
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "_groups", values)

    def __getattr__(self, name: str) -> Any:
        groups = object.__getattribute__(self, "_groups")
        try:
            return groups[name]
        except KeyError:
            raise AttributeError(f"IslandConfig has no group {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, IslandConfig) and (self.seed, self._groups) == (other.seed, other._groups)

    def __hash__(self) -> int:
        return hash((self.seed, tuple(self._groups.values())))

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self._groups.items())
        return f"IslandConfig(seed={self.seed}, {inner})"

    def __reduce__(self):  # picklable for process pools
        return (_rebuild, (self.seed, self._groups))

    @property
    def groups(self) -> Mapping[str, Any]:
        """``group name -> settings``, in order."""
        return MappingProxyType(self._groups)

    # -- conversion -------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (``{"seed": 1, "canvas": {"size": 1500.0}, ...}``), TOML/JSON ready."""
        return {"seed": self.seed, **{g: dataclasses.asdict(v) for g, v in self._groups.items()}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "config") -> "IslandConfig":
        """Build from a nested mapping as :meth:`to_dict` returns; unknown keys are errors.

        A top-level ``preset`` (a name in :data:`PRESETS`) is the starting point the tables change;
        without it they change the defaults.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: must be a table of settings, got {type(data).__name__}")
        groups = config_groups()
        allowed = ["seed", "preset", *groups]
        unknown = [k for k in data if k not in allowed]
        if unknown:
            raise ConfigError(f"{source}: unknown key {unknown[0]!r}; allowed: {', '.join(allowed)}")
        base = cls()
        if "preset" in data:
            preset = data["preset"]
            if not isinstance(preset, str) or preset not in PRESETS:
                raise ConfigError(f"{source}: preset = {preset!r}: must be one of {', '.join(map(repr, PRESETS))}")
            base = base.with_preset(preset)
        kwargs: dict[str, Any] = {}
        if "seed" in data:
            kwargs["seed"] = data["seed"]
        for group, group_cls in groups.items():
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
                kwargs[group] = dataclasses.replace(base.groups[group], **section)
            except ConfigError as exc:
                raise ConfigError(f"{source}: {exc}") from None
        try:
            return cls(**{**base.groups, **kwargs})
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "IslandConfig":
        """Load a TOML file whose top level holds ``seed``, optionally ``preset``, and one table per group
        (``[canvas]``, ``[sites]``, ``[land]``, ``[water]``, ...). Raises :class:`ConfigError` naming the file
        on any problem."""
        from .userfiles import UserFileError, read_capped

        path = Path(path)
        try:
            raw = read_capped(path, MAX_TOML_BYTES, "config file")
        except UserFileError as exc:
            raise ConfigError(str(exc)) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not UTF-8 text at byte {exc.start}; a TOML config must be UTF-8") from None
        _check_dotted_keys(text, path)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        except RecursionError:  # arrays or inline tables nested thousands deep: no config is
            raise ConfigError(f"{path}: arrays or inline tables nested too deeply; a config nests "
                              f"at most a few levels") from None
        return cls.from_dict(data, source=str(path))

    # -- overrides ------------------------------------------------------------------------------------

    def with_preset(self, name: str) -> "IslandConfig":
        """This config with the settings of preset ``name`` (see :data:`PRESETS`) applied.

        An old name from :data:`PRESET_ALIASES` works and raises a ``DeprecationWarning``.
        """
        if name in PRESET_ALIASES:
            import warnings

            new = PRESET_ALIASES[name]
            warnings.warn(f"preset {name!r} is now called {new!r}; the old name will go", DeprecationWarning,
                          stacklevel=2)
            name = new
        if name not in PRESETS:
            raise ConfigError(f"preset {name!r}: must be one of {', '.join(PRESETS)}")
        return self.replace(**PRESETS[name])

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
            if key in config_groups():
                top[key] = value
                continue
            owner = field_groups()
            group = owner.get(key)
            if group is None:
                raise ConfigError(f"unknown setting {key!r}; allowed: {', '.join(sorted(['seed', *owner]))}")
            per_group.setdefault(group, {})[key] = value
        for group, changes in per_group.items():
            top[group] = dataclasses.replace(top.get(group, self._groups[group]), **changes)
        seed = top.pop("seed", self.seed)
        return IslandConfig(seed, **{**self._groups, **top})


def _rebuild(seed: int, groups: dict[str, Any]) -> IslandConfig:
    return IslandConfig(seed, **groups)
