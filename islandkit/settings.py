"""One way to declare a setting: a frozen dataclass field with its help, range, flag and TOML key, validated on construction.

Every group of settings in islandkit (each stage's ``[land]``, ``[hydrology]``, ... table and each
export format's option group) is a frozen dataclass deriving from :class:`Settings` whose fields are
made with :func:`setting`::

    @dataclass(frozen=True)
    class LandConfig(Settings):
        group = "land"
        threshold: float = setting(0.3, "land where the shape plus noise exceeds this", low=-10, high=10)

From that one declaration come the validation (one line naming the setting and what is allowed),
the command-line flag (``--threshold``, named after the setting), its help and default, the TOML
key (``[land] threshold``), the JSON Schema of the recorded config and the hypothesis strategy the
property tests draw from (:meth:`SettingInfo.strategy`). A group with a rule between two of its
settings states it in :meth:`Settings.check`.

This module is a leaf: it imports nothing of islandkit, so every stage and format can import it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Iterable

__all__ = ["Settings", "setting", "SettingInfo", "SettingError", "ConfigError", "ExportOptionError"]


class SettingError(ValueError):
    """A setting's value, key or file that is not allowed; the message names it and says what is."""


class ConfigError(SettingError):
    """An island setting (a stage's config group, the seed, a config file) that is not allowed."""


class ExportOptionError(SettingError):
    """An export option that is not allowed; the message names it and says what is."""


def setting(default: Any, help: str, *, low: float | None = None, high: float | None = None,
            low_open: bool = False, choices: Iterable[Any] | None = None, allowed_text: str | None = None,
            flag: str | None = None, aliases: tuple[str, ...] = (), metavar: str | None = None,
            repeatable: bool = False, unit: str | None = None) -> Any:
    """A field of a :class:`Settings` group.

    Parameters
    ----------
    default : its value when not given; its type (bool, int, float, str) is the setting's type
    help : what it does, one phrase (the CLI appends the allowed values and the default)
    low, high : the allowed range of a number (``high`` inclusive; ``low`` inclusive unless ``low_open``)
    choices : the allowed values (strings, or integers such as the heightmap sizes)
    allowed_text : how messages describe ``choices`` (default: the list)
    flag : the CLI flag; default ``--`` plus the name with dashes (an export option that defaults
        to true gets ``--no-...``; an island setting that is a boolean gets both ``--x`` and ``--no-x``)
    aliases : further flags for the same setting (short names kept from earlier versions)
    metavar : the CLI placeholder for its value
    repeatable : a string setting whose value is a comma list: on the command line its flag may be
        given several times, the values joined with commas (``--f a --f b`` is ``a,b``)
    unit : the unit of a physical quantity (``m``, ``m2``, ``deg``), shown in help and docs
    """
    if repeatable and not isinstance(default, str):
        raise TypeError("only a string setting (a comma list) can be repeatable")
    if type(default) in (int, float) and choices is None and (low is None or high is None):
        raise TypeError("a numeric setting needs low and high (or choices)")
    meta = {"help": help, "low": low, "high": high, "low_open": low_open,
            "choices": tuple(choices) if choices is not None else None, "allowed_text": allowed_text,
            "flag": flag, "aliases": tuple(aliases), "metavar": metavar, "repeatable": repeatable, "unit": unit}
    return field(default=default, metadata={"islandkit": meta})


@dataclass(frozen=True)
class SettingInfo:
    """One setting as the CLI, the docs, the schemas and the property tests see it."""

    name: str
    type: type
    default: Any
    help: str
    flag: str
    metavar: str | None
    choices: tuple | None
    allowed: str
    spec: type
    repeatable: bool = False
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    aliases: tuple[str, ...] = ()
    unit: str | None = None

    @property
    def key(self) -> str:
        """Where it stands in a TOML config (``land.threshold``), or its bare name for an export option."""
        group = getattr(self.spec, "group", None)
        return f"{group}.{self.name}" if group else self.name

    def strategy(self):
        """A hypothesis strategy of the values this setting allows (hypothesis is a test dependency)."""
        from hypothesis import strategies as st

        if self.choices is not None:
            return st.sampled_from(self.choices)
        if self.type is bool:
            return st.booleans()
        if self.type is int:
            return st.integers(int(self.low), int(self.high))
        if self.type is float:
            return st.floats(self.low, self.high, exclude_min=self.low_open, allow_nan=False, allow_infinity=False)
        return st.text(min_size=1, max_size=8)

    def json_schema(self) -> dict:
        """The JSON Schema (draft 2020-12, ajv-strict clean) of the values it allows."""
        schema: dict[str, Any] = {"description": self.help + (f" ({self.unit})" if self.unit else ""),
                                  "type": {bool: "boolean", int: "integer", float: "number", str: "string"}[self.type]}
        if self.choices is not None:
            schema["enum"] = list(self.choices)
        elif self.type in (int, float):
            schema["exclusiveMinimum" if self.low_open else "minimum"] = self.low
            schema["maximum"] = self.high
        return schema


@dataclass(frozen=True)
class Settings:
    """Base of every settings group: validates each field against its :func:`setting` declaration.

    Class attributes of a subclass: ``group``, the config group name (``land``; None for an export
    option group), which prefixes the names in messages; ``error``, the exception it raises.
    """

    group: ClassVar[str | None] = None
    error: ClassVar[type[SettingError]] = SettingError

    def __post_init__(self) -> None:
        for info in self.infos():
            value = getattr(self, info.name)
            checked = _check(info, value, self.error)
            if checked is not value:
                object.__setattr__(self, info.name, checked)
        self.check()

    def check(self) -> None:
        """Rules between settings of the group; raise ``self.error`` naming them. None by default."""

    @classmethod
    def infos(cls) -> tuple[SettingInfo, ...]:
        cached = cls.__dict__.get("_infos")
        if cached is not None:
            return cached
        result = []
        for f in fields(cls):
            meta = f.metadata.get("islandkit")
            if meta is None:
                continue
            kind = type(f.default)
            result.append(SettingInfo(
                f.name, kind, f.default, meta["help"], meta["flag"] or _default_flag(cls, f.name, kind, f.default),
                meta["metavar"], meta["choices"], _allowed_text(kind, meta), cls, meta["repeatable"], meta["low"],
                meta["high"], meta["low_open"], meta["aliases"], meta["unit"]))
        result = tuple(result)
        type.__setattr__(cls, "_infos", result)
        return result

    def file_suffixes(self, options, declared: tuple[str, ...]) -> tuple[str, ...]:
        """What follows NAME in the files a format declaring ``declared`` writes beyond those,
        because of this group's values (``options``: the whole export's, for groups that combine):
        the 255-byte file-name check before any work counts them too. None by default."""
        return ()


def _default_flag(cls: type, name: str, kind: type, default: Any) -> str:
    # An export option that is on by default is switched off by its flag; an island setting may be
    # set either way by a preset or a config file, so its flag takes both forms (BooleanOptionalAction).
    dashed = name.replace("_", "-")
    if kind is bool and default and getattr(cls, "group", None) is None:
        return "--no-" + dashed
    return "--" + dashed


def _allowed_text(kind: type, meta: dict) -> str:
    if meta["choices"] is not None:
        return meta["allowed_text"] or "one of " + ", ".join(map(str, meta["choices"]))
    if kind is bool:
        return "true or false"
    if kind is int:
        return f"an integer from {meta['low']} to {meta['high']}"
    if kind is float:
        bracket = "(" if meta["low_open"] else "["
        return f"a finite number in {bracket}{meta['low']:g}, {meta['high']:g}]"
    return "a string"


def _check(info: SettingInfo, value: Any, error: type[SettingError]) -> Any:
    """``value`` if ``info`` allows it (an int given for a float becomes a float); else raises ``error``."""
    def bad(shown: str | None = None) -> SettingError:
        return error(f"{info.key} = {shown if shown is not None else repr(value)}: must be {info.allowed}")

    if info.type is bool:
        if not isinstance(value, bool):
            raise bad()
        return value
    if info.type in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad()
        if info.type is int and not isinstance(value, int):
            raise bad()
        if info.choices is not None:
            if value not in info.choices:
                raise bad()
            return value
        if not math.isfinite(value) or value > info.high or value < info.low or (info.low_open and value == info.low):
            raise bad(f"{value:g}" if isinstance(value, float) else None)
        return float(value) if info.type is float and not isinstance(value, float) else value
    if info.choices is not None and value not in info.choices:
        raise bad()
    if not isinstance(value, str):
        raise bad()
    return value
