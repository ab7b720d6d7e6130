"""Export option groups: the formats' settings (:mod:`islandkit.settings`), and the bag of every group one export uses.

A format declares the option groups it reads (its own, such as ``GltfOptions``, and shared ones
such as the texture's or the heights', which several formats read). Each group is a frozen
dataclass deriving from :class:`OptionSpec`, the export side of :class:`islandkit.settings.Settings`,
whose fields are made with :func:`option` (:func:`islandkit.settings.setting`): the default, the
help text, the allowed values. From those declarations

- the group validates itself on construction (one line naming the option and what is allowed),
- the command line builds its flags, defaults, ranges and help (``islandkit export --help``),
- a shared product (the texture, the mesh, the heightmap) is memoised under the frozen groups it
  was built from, never under a hand-written tuple,

and :class:`ExportOptions` is the bag of every group's values one export uses.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from .settings import ExportOptionError, SettingInfo, Settings, setting

__all__ = ["OptionSpec", "option", "OptionInfo", "ExportOptions", "ExportOptionError", "set_default_specs"]

#: An export option is a setting; the old names stay for plug-ins that import them.
option = setting
OptionInfo = SettingInfo


@dataclass(frozen=True)
class OptionSpec(Settings):
    """Base of the export option groups: a :class:`~islandkit.settings.Settings` group that raises
    :class:`ExportOptionError` and has no config group (its flags and names are bare)."""

    error = ExportOptionError


_default_specs_provider = None


def set_default_specs(provider) -> None:
    """Say where ``ExportOptions()`` without ``specs`` finds its groups: :mod:`islandkit.formats`
    passes its registry (every loadable format's groups) when it is imported, so this module, below
    the registry, never imports it."""
    global _default_specs_provider
    _default_specs_provider = provider


def _default_specs() -> tuple[type, ...]:
    if _default_specs_provider is None:  # islandkit/__init__ imports the registry, so never in practice
        raise RuntimeError("ExportOptions() needs the format registry: import islandkit.formats first")
    return _default_specs_provider()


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
            specs = _default_specs()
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

    def only(self, groups) -> "ExportOptions":
        """These options restricted to the option ``groups`` (their values unchanged): what a shared
        product's compute function is given, so it reads nothing its memo key leaves out."""
        view = object.__new__(ExportOptions)
        specs = {cls: self.spec(cls) for cls in groups}
        object.__setattr__(view, "_specs", specs)
        object.__setattr__(view, "_by_name", {info.name: specs[cls] for cls in specs for info in cls.infos()})
        return view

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
