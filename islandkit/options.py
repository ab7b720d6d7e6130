"""Export option specs: small frozen groups of options declared by the formats, validated once, turned into CLI flags.

A format declares the option groups it reads (its own, such as ``GltfOptions``, and shared ones
such as the texture's or the heights', which several formats read). Each group is a frozen
dataclass deriving from :class:`OptionSpec` whose fields are made with :func:`option`: the
default, the help text, the allowed values. From those declarations

- the group validates itself on construction (one line naming the option and what is allowed),
- the command line builds its flags, defaults, ranges and help (``islandkit export --help``),
- a shared product (the texture, the mesh, the heightmap) is memoised under the frozen groups it
  was built from, never under a hand-written tuple,

and :class:`ExportOptions` is the bag of every group's values one export uses.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Iterable

__all__ = ["OptionSpec", "option", "OptionInfo", "ExportOptions", "ExportOptionError"]


class ExportOptionError(ValueError):
    """An export option that is not allowed; the message names it and says what is."""


def option(default: Any, help: str, *, low: float | None = None, high: float | None = None,
           low_open: bool = False, choices: Iterable[Any] | None = None, allowed_text: str | None = None,
           flag: str | None = None, metavar: str | None = None, repeatable: bool = False) -> Any:
    """A field of an :class:`OptionSpec`.

    Parameters
    ----------
    default : its value when not given; its type (bool, int, float, str) is the option's type
    help : what it does, one phrase (the CLI appends the default)
    low, high : the allowed range (``high`` inclusive; ``low`` inclusive unless ``low_open``)
    choices : the allowed values (strings, or integers such as the heightmap sizes)
    allowed_text : how the message describes ``choices`` (default: the list)
    flag : the CLI flag (default ``--`` plus the name with dashes); a boolean that defaults to
        true gets ``--no-...`` and turns it off
    metavar : the CLI placeholder for its value
    repeatable : a string option whose value is a comma list: on the command line its flag may be
        given several times, the values joined with commas (``--f a --f b`` is ``a,b``)
    """
    if repeatable and not isinstance(default, str):
        raise TypeError("only a string option (a comma list) can be repeatable")
    meta = {"help": help, "low": low, "high": high, "low_open": low_open,
            "choices": tuple(choices) if choices is not None else None, "allowed_text": allowed_text,
            "flag": flag, "metavar": metavar, "repeatable": repeatable}
    return field(default=default, metadata={"islandkit": meta})


@dataclass(frozen=True)
class OptionInfo:
    """One option as the CLI and ``islandkit formats`` show it."""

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


@dataclass(frozen=True)
class OptionSpec:
    """Base of the option groups: validates every field against its :func:`option` declaration."""

    def __post_init__(self) -> None:
        for info in self.infos():
            value = getattr(self, info.name)
            checked = _check(info, value)
            if checked is not value:
                object.__setattr__(self, info.name, checked)

    @classmethod
    def infos(cls) -> tuple[OptionInfo, ...]:
        result = []
        for f in fields(cls):
            meta = f.metadata.get("islandkit")
            if meta is None:
                continue
            kind = type(f.default)
            flag = meta["flag"] or ("--no-" if kind is bool and f.default else "--") + f.name.replace("_", "-")
            result.append(OptionInfo(f.name, kind, f.default, meta["help"], flag, meta["metavar"],
                                     meta["choices"], _allowed_text(kind, meta), cls, meta.get("repeatable", False)))
        return tuple(result)

    def file_suffixes(self, options: "ExportOptions", declared: tuple[str, ...]) -> tuple[str, ...]:
        """What follows NAME in the files a format declaring ``declared`` writes beyond those,
        because of this group's values (``options``: the whole export's, for groups that combine):
        the 255-byte file-name check before any work counts them too. None by default."""
        return ()


def _allowed_text(kind: type, meta: dict) -> str:
    if meta["choices"] is not None:
        return meta["allowed_text"] or "one of " + ", ".join(map(str, meta["choices"]))
    if kind is bool:
        return "true or false"
    if kind is int:
        return f"an integer from {meta['low']} to {meta['high']}"
    if kind is float:
        low = f"> {meta['low']:g}" if meta["low_open"] else f">= {meta['low']:g}"
        return f"a finite number {low} and <= {meta['high']:g}"
    return "a string"


def _check(info: OptionInfo, value: Any) -> Any:
    meta = info.spec.__dataclass_fields__[info.name].metadata["islandkit"]
    bad = ExportOptionError(f"{info.name} = {value!r}: must be {info.allowed}")
    if info.type is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if info.type in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if info.type is int and not isinstance(value, int):
            raise bad
        if info.choices is not None:
            if value not in info.choices:
                raise bad
            return value
        if not math.isfinite(value) or value > meta["high"] or value < meta["low"] or (
                meta["low_open"] and value == meta["low"]):
            raise bad
        return float(value) if info.type is float and not isinstance(value, float) else value
    if info.choices is not None and value not in info.choices:
        raise bad
    if not isinstance(value, str):
        raise bad
    return value


class ExportOptions:
    """The options of one export: one validated instance of every option group the formats declare.

    ``ExportOptions(texture_size=1024, mesh_style="smooth")``; option names are unique across the
    groups, so a plain name says which group it sets. ``options.texture_size`` reads a value;
    ``options.spec(TextureOptions)`` gives the frozen group (what shared products are keyed by).

    Parameters
    ----------
    specs : the option groups to hold; default every group of every registered format
    **values : option values by name
    """

    __slots__ = ("_specs", "_by_name")

    def __init__(self, *, specs: Iterable[type] | None = None, **values: Any) -> None:
        if specs is None:
            from .formats import all_option_specs

            specs = all_option_specs()
        specs = tuple(dict.fromkeys(specs))
        owner = {info.name: spec for spec in specs for info in spec.infos()}
        unknown = [k for k in values if k not in owner]
        if unknown:
            raise ExportOptionError(f"unknown export option {unknown[0]!r}; allowed: {', '.join(owner)}")
        built = {spec: spec(**{k: v for k, v in values.items() if owner[k] is spec}) for spec in specs}
        object.__setattr__(self, "_specs", built)
        object.__setattr__(self, "_by_name", {name: built[spec] for name, spec in owner.items()})

    @classmethod
    def from_kwargs(cls, **values: Any) -> "ExportOptions":
        return cls(**values)

    def __getattr__(self, name: str) -> Any:
        try:
            return getattr(object.__getattribute__(self, "_by_name")[name], name)
        except KeyError:
            raise AttributeError(f"no export option {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ExportOptions is immutable; use replace()")

    def spec(self, cls: type) -> OptionSpec:
        """The frozen instance of option group ``cls``."""
        try:
            return self._specs[cls]
        except KeyError:
            raise KeyError(f"option group {cls.__name__} is not declared by any registered format") from None

    def file_suffixes(self, fmt) -> tuple[str, ...]:
        """Every suffix of the files ``fmt`` (a :class:`~islandkit.formats.Format`) writes with these
        options: its declared ones and those its option groups add (:meth:`OptionSpec.file_suffixes`,
        such as tile and heightmap files), for the file-name check before any work."""
        extra = [s for cls in fmt.options if cls in self._specs
                 for s in self._specs[cls].file_suffixes(self, tuple(fmt.suffixes))]
        return tuple(dict.fromkeys([*fmt.suffixes, *extra]))

    def replace(self, **values: Any) -> "ExportOptions":
        current = {k: getattr(spec, k) for k, spec in self._by_name.items()}
        return ExportOptions(specs=tuple(self._specs), **{**current, **values})

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(spec, k) for k, spec in self._by_name.items()}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ExportOptions) and self._specs == other._specs

    def __hash__(self) -> int:
        return hash(tuple(self._specs.values()))

    def __repr__(self) -> str:
        return "ExportOptions(" + ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items()) + ")"

    def __reduce__(self):
        return (_rebuild, (tuple(self._specs), self.to_dict()))


def _rebuild(specs, values):
    return ExportOptions(specs=specs, **values)
