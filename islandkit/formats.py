"""The export protocol: the format registry (entry points ``islandkit.formats``), shared work, and export_many.

A format is a :class:`Format` object: its name, the files it writes, the option groups it reads,
the packages it needs, and ``write(island, folder, name, options) -> [paths]``. Formats register
through the Python entry-point group ``islandkit.formats`` (``name = "module:FORMAT"`` in a
distribution's metadata; islandkit's own are in its ``pyproject.toml``, under ``exporters``), so a
third-party package that declares one gets ``islandkit export --format NAME``, its options as
flags, and a line in ``islandkit formats``. Entry points are loaded on first use, one format at a
time; a format whose packages are missing fails with a message saying what to install while every
other format keeps working. :func:`register_format` adds one in-process (tests, notebooks).

All files of one export are written to a hidden staging folder first and renamed into place only
when every requested format has finished (:mod:`islandkit.publish`), so a failure leaves nothing
half-written. Within one export, :func:`memoized` computes each shared product (the texture, the
mesh) once, keyed by the frozen option groups it was built from, and keeps it only while a format
still to run may read it: each format names the products it reads (:attr:`Format.uses`), and after
each format :func:`export_many` drops every product no later format names, so a million-cell
export does not carry the mesh (about 2 GB) into the formats that no longer need it. A format
that is done with a product before it has finished says so with :func:`release`.
"""
from __future__ import annotations

import importlib.util
import sys
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Hashable, Iterable, Iterator, TypeVar

from .blas import single_blas_thread
from .options import ExportOptionError, ExportOptions, OptionSpec, set_default_specs
from .progress import reporting
from .publish import ExportError, check_name, check_out_dir, check_targets, publish, stall_after_staging, staging_dir

__all__ = [
    "Format",
    "ENTRY_POINT_GROUP",
    "register_format",
    "unregister_format",
    "get_format",
    "available_formats",
    "all_option_specs",
    "resolve_formats",
    "check_target",
    "check_options",
    "export",
    "export_many",
    "shared_work",
    "memoized",
    "release",
    "wanted_later",
    "lookup",
    "ExportError",
    "ExportOptionError",
    "UnknownFormatError",
]

ENTRY_POINT_GROUP = "islandkit.formats"

Writer = Callable[..., list[Path]]
T = TypeVar("T")


class UnknownFormatError(ExportOptionError):
    """A format name that is not registered; the message lists the registered ones."""


@dataclass(frozen=True)
class Format:
    """One file format.

    Attributes
    ----------
    name : what ``--format`` takes
    suffixes : what follows ``NAME`` in the files it writes (``.png``, ``.height.png``, ...;
        ``/`` for a folder named ``NAME``), the longest first is not required
    description : one line for ``islandkit formats``
    write : ``write(island, folder, name, options) -> list[Path]``
    options : the :class:`~islandkit.options.OptionSpec` groups it reads
    requires : ``(import name, pip package)`` pairs it needs beyond islandkit's own dependencies
    check : ``check(options)``, raising :class:`ExportOptionError` for a combination of options
        this format cannot write (across groups, such as tiles that must divide the texture);
        run before any island is generated
    uses : the shared products it reads through :func:`memoized` (the first item of their keys:
        ``"mesh"``, ``"texture_png"``, ...), or ``uses(options)`` giving them; within an export a
        product is kept only while a format still to run names it. None (the default, for
        formats that do not say) keeps every product until the format has run.
    order : where it stands in ``islandkit formats``, ``--help`` and ``all`` (ascending; ties by
        name). islandkit's own formats say 10 to 95; a plug-in that does not say comes after them.
    """

    name: str
    suffixes: tuple[str, ...]
    description: str
    write: Writer
    options: tuple[type, ...] = ()
    requires: tuple[tuple[str, str], ...] = ()
    check: Callable[[Any], None] | None = None
    uses: tuple[str, ...] | Callable[[Any], Iterable[str]] | None = None
    order: int = 1000

    def products(self, options: Any) -> frozenset[str] | None:
        """The names of the shared products this format reads with ``options``; None: unknown (all)."""
        if self.uses is None:
            return None
        return frozenset(self.uses(options) if callable(self.uses) else self.uses)

    def check_requirements(self) -> None:
        """Raise :class:`ExportError` naming the pip package of the first missing requirement."""
        for import_name, package in self.requires:
            if importlib.util.find_spec(import_name) is None:
                raise ExportError(f"format {self.name!r} needs the Python package {package} "
                                  f"(pip install {package}); the other formats work without it")


# name -> Format, or the entry point not loaded yet.
_REGISTRY: dict[str, Any] = {}
_DISCOVERED = False
#: Plug-ins left out, by entry-point name: why (a one-line reason), for the warning and ``islandkit formats``.
_SKIPPED: dict[str, str] = {}
_WARNED: set[str] = set()
#: The names of islandkit's own formats (its distribution's entry points): a plug-in never replaces one.
_BUILTIN: set[str] = set()
#: Flags of the commands themselves (islandkit.cli and islandkit.batch add them); a plug-in option
#: taking one of these, an island setting's or a built-in format option's flag is refused.
COMMAND_FLAGS = frozenset({
    "--help", "-h", "--version", "--format", "-f", "--out", "-o", "--name", "--target", "--quiet", "-q",
    "--verbose", "-v", "--config", "--preset", "--seed", "--set", "--json", "--height-scale", "--force",
    "--seeds", "--seeds-file", "--name-template", "--workers", "--scheduler", "--scheduler-timeout", "--keep",
    "--contact-sheet", "--retries", "--no-open", "--port",
})


def _discover() -> None:
    global _DISCOVERED
    if _DISCOVERED:
        return
    _DISCOVERED = True
    from importlib.metadata import entry_points  # 30 ms of imports that --version and --help skip

    eps = sorted(entry_points(group=ENTRY_POINT_GROUP), key=_entry_point_order)
    for ep in eps:
        if _is_builtin(ep):
            _BUILTIN.add(ep.name)
    for ep in eps:
        if not _is_builtin(ep) and ep.name in _BUILTIN:
            _skip(ep.name, f"plug-in {_origin(ep)} is named like islandkit's own format {ep.name!r} "
                           f"(islandkit's own always win); rename it")
            continue
        _REGISTRY.setdefault(ep.name, ep)


def _is_builtin(ep) -> bool:
    dist = getattr(ep, "dist", None)
    return ep.value.startswith("exporters.") and (dist is None or dist.name == "islandkit")


def _origin(ep) -> str:
    dist = getattr(ep, "dist", None)
    return f"{ep.value!r}" + (f" (package {dist.name})" if dist is not None else "")


def _entry_point_order(ep) -> tuple:
    # islandkit's own formats in the order their Format declares (loading them costs a few tens of
    # milliseconds); plug-ins after them by name, not loaded here, so a broken one breaks nothing.
    if _is_builtin(ep):
        fmt = ep.load()
        if isinstance(fmt, Format):
            return (0, fmt.order, ep.name)
    return (1, 0, ep.name)


def _skip(name: str, reason: str) -> None:
    """Leave the plug-in ``name`` out of this process's registry, saying why once on stderr."""
    if name not in _BUILTIN:
        _REGISTRY.pop(name, None)
    _SKIPPED[name] = reason
    if name not in _WARNED:
        _WARNED.add(name)
        print(f"islandkit: warning: format {name!r} skipped: {reason}", file=sys.stderr)


def skipped_formats() -> dict[str, str]:
    """The plug-ins left out of the registry so far (``name -> reason``): they failed to load, are
    named like a built-in format, or declare an option whose flag or name another format or the
    command already has. ``islandkit formats`` lists them; loading every format first fills it."""
    _discover()
    return dict(_SKIPPED)


def register_format(fmt: Format) -> None:
    """Add a format in-process (or replace one of the same name), as an entry point would."""
    _discover()
    if not isinstance(fmt, Format):
        raise TypeError(f"register_format takes a Format, got {type(fmt).__name__}")
    _REGISTRY[fmt.name] = fmt


def unregister_format(name: str) -> None:
    """Remove a format from this process's registry (a no-op if it is not there)."""
    _discover()
    _REGISTRY.pop(name, None)


def available_formats() -> list[str]:
    """Registered format names: islandkit's own in their documented order, then plug-ins."""
    _discover()
    return list(_REGISTRY)


def get_format(name: str) -> Format:
    """The :class:`Format` called ``name``, loading its entry point on first use.

    Raises
    ------
    UnknownFormatError
        If no format has that name.
    ExportError
        If its entry point cannot be loaded (a plug-in with a missing dependency, one that raises
        or does not compile), or it clashes with islandkit's own options: the plug-in is then
        skipped for the rest of the process (:func:`skipped_formats`).
    """
    _discover()
    try:
        entry = _REGISTRY[name]
    except KeyError:
        if name in _SKIPPED:
            raise ExportError(f"format {name!r} was skipped: {_SKIPPED[name]}") from None
        raise UnknownFormatError(f"unknown format {name!r}; available: {', '.join(available_formats())}, all") from None
    if isinstance(entry, Format):
        return entry
    try:
        fmt = entry.load()
    except ImportError as exc:
        missing = getattr(exc, "name", None) or str(exc)
        reason = (f"it cannot be loaded: it needs the Python module {missing!r} "
                  f"(pip install the package that provides it)")
        if _is_builtin(entry):
            raise ExportError(f"format {name!r} {reason}") from None
        _skip(name, reason)
        raise ExportError(f"format {name!r} {reason}") from None
    except Exception as exc:  # noqa: BLE001 - a broken plug-in (raises, SyntaxError) breaks only itself
        if _is_builtin(entry):
            raise
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())
        if isinstance(exc, SyntaxError) and exc.filename:
            detail = f"SyntaxError in {exc.filename} line {exc.lineno}: {exc.msg}"
        _skip(name, f"plug-in {_origin(entry)} failed to import ({detail})")
        raise ExportError(f"format {name!r} was skipped: {_SKIPPED[name]}") from None
    if not isinstance(fmt, Format):
        reason = f"entry point {entry.value!r} is not an islandkit Format"
        _skip(name, reason)
        raise ExportError(f"format {name!r}: {reason}")
    if not _is_builtin(entry):
        clash = _option_clash(fmt)
        if clash is not None:
            _skip(name, f"plug-in {_origin(entry)}: {clash}")
            raise ExportError(f"format {name!r} was skipped: {_SKIPPED[name]}")
    _REGISTRY[name] = fmt
    return fmt


def _option_clash(fmt: Format) -> str | None:
    """Why a plug-in's option groups cannot join the command line, or None: a group that is not an
    OptionSpec, or an option of its own group whose name or flag a built-in format's option, an
    island setting, a command flag or an earlier plug-in already has."""
    from .config import setting_infos

    builtin_specs: dict[type, None] = {}
    for other in _BUILTIN:
        entry = _REGISTRY.get(other)
        if entry is not None:
            builtin_specs.update(dict.fromkeys(get_format(other).options))
    plugin_specs = {spec: None for n, e in _REGISTRY.items() if isinstance(e, Format) and n not in _BUILTIN
                    and n != fmt.name for spec in e.options}
    taken: dict[str, str] = {}
    for info in setting_infos():
        for flag in (info.flag, *info.aliases):
            taken[flag] = f"the island setting {info.name!r}"
    for spec in (*builtin_specs, *plugin_specs):
        for info in spec.infos():
            taken[info.flag] = taken[info.name] = f"the option {info.name!r} of {spec.__name__}"
    for flag in COMMAND_FLAGS:
        taken[flag] = f"the command's own {flag}"
    for spec in fmt.options:
        if not (isinstance(spec, type) and issubclass(spec, OptionSpec)):
            return f"option group {spec!r} is not an OptionSpec"
        if spec in builtin_specs or spec in plugin_specs:
            continue  # reading a shared group (the texture's, say) is what plug-ins should do
        for info in spec.infos():
            for key in (info.name, info.flag, *info.aliases):
                if key in taken:
                    return (f"its option {info.name!r} ({info.flag}) in {spec.__name__} clashes with "
                            f"{taken[key]}; rename it")
    return None


def loadable_formats() -> list[Format]:
    """Every format that loads, in registry order; a plug-in that does not load, or clashes with
    islandkit's own names, is skipped with a one-line warning on stderr (once a process; ``--format``
    with its name then says why, and ``islandkit formats`` lists it)."""
    result = []
    for name in available_formats():
        try:
            result.append(get_format(name))
        except ExportError as exc:
            if name not in _SKIPPED and name not in _WARNED:
                _WARNED.add(name)
                print(f"islandkit: warning: {exc}", file=sys.stderr)
    return result


# ExportOptions() without groups takes every registered format's: the registry is here, above it.
set_default_specs(lambda: all_option_specs())


def all_option_specs() -> tuple[type, ...]:
    """Every option group some loadable format reads, each once, in first-use order."""
    specs: dict[type, None] = {}
    for fmt in loadable_formats():
        for spec in fmt.options:
            if not (isinstance(spec, type) and issubclass(spec, OptionSpec)):
                raise ExportError(f"format {fmt.name!r}: option group {spec!r} is not an OptionSpec")
            specs.setdefault(spec)
    return tuple(specs)


def resolve_formats(formats: Iterable[str]) -> list[str]:
    """Expand ``all``, drop repeats, and reject unknown names (listing the valid ones)."""
    result: list[str] = []
    for fmt in formats:
        names = available_formats() if fmt == "all" else [fmt]
        for name in names:
            if name not in available_formats():
                if name in _SKIPPED:
                    raise ExportError(f"format {name!r} was skipped: {_SKIPPED[name]}")
                raise UnknownFormatError(f"unknown format {fmt!r}; available: {', '.join(available_formats())}, all")
            if name not in result:
                result.append(name)
    return result


def check_options(formats: Iterable[str], options: ExportOptions) -> None:
    """Raise :class:`ExportOptionError` if a requested format cannot write this combination of
    options (its ``check``); called before any work."""
    for name in formats:
        fmt = get_format(name)
        if fmt.check is not None:
            fmt.check(options)


def check_target(out_dir: str | Path, name: str, formats: Iterable[str] = (),
                 options: ExportOptions | None = None, what: str = "name") -> None:
    """Raise :class:`ExportOptionError` unless ``name`` is a plain file stem whose files (for
    ``formats``: every file name they write must fit 255 bytes, with the suffixes ``options`` add
    such as tiles' ``_x15_y15.masks0.png``) can be written, and ``out_dir`` is a folder or does not
    exist yet (nor a file above it), with no folder where a file goes and no symbolic link where a
    folder of these files goes. Called before any work, so a bad target costs nothing; ``what``
    names the name in the message (``--name``)."""
    suffixes = tuple(s for fmt in formats
                     for s in (options.file_suffixes(get_format(fmt)) if options is not None else get_format(fmt).suffixes))
    try:
        check_name(name, suffixes, what)
        check_out_dir(Path(out_dir))
        check_targets(Path(out_dir), name, suffixes)
    except ValueError as exc:
        raise ExportOptionError(str(exc)) from None


def export(island: Any, fmt: str, out_dir: str | Path = ".", name: str | None = None, **options: Any) -> list[Path]:
    """Write ``island`` in one format (or ``"all"``) and return every file written.

    Parameters
    ----------
    island : islandkit.Island
    fmt : a name from :func:`available_formats`, or ``"all"``
    out_dir : folder for the files; created if missing
    name : file stem, default ``island_<seed>``
    **options : option values by name (``texture_size=1024``, ``mesh_style="smooth"``)
    """
    return export_many(island, [fmt], out_dir, name, ExportOptions(**options))


def export_many(
    island: Any,
    formats: Iterable[str],
    out_dir: str | Path = ".",
    name: str | None = None,
    options: ExportOptions | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[Path]:
    """Write several formats as one export: all of them land, or none does.

    ``progress(stage, done, total)`` is called with ``stage = "export <format>"`` as each format
    finishes (and as streaming writers advance). Raises :class:`ExportOptionError` (bad arguments,
    nothing written) or :class:`ExportError` (a failure while writing, nothing written).
    """
    names = resolve_formats(formats)
    options = options or ExportOptions()
    name = f"island_{island.seed}" if name is None else name
    out_dir = Path(out_dir)
    check_target(out_dir, name, names, options)
    check_options(names, options)
    chosen = [get_format(fmt) for fmt in names]
    for fmt in chosen:
        fmt.check_requirements()
    with staging_dir(out_dir) as stage, shared_work(), reporting(progress), single_blas_thread():
        staged: list[Path] = []
        needs = [fmt.products(options) for fmt in chosen]
        for k, fmt in enumerate(chosen):
            # What the formats after this one read: release() and the eviction below keep only that.
            later = _Later.of(needs[k + 1 :])
            token = _later.set(later)
            try:
                staged.extend(fmt.write(island, stage, name, options))
            except OSError as exc:
                raise ExportError(f"writing {fmt.name} failed: {exc.strerror or exc}") from None
            finally:
                _later.reset(token)
            _evict(later)
            stall_after_staging(k + 1)
            if progress is not None:
                progress(f"export {fmt.name}", 1, 1)
        return publish(stage, staged, out_dir)


# -- work shared between the formats of one export -----------------------------------------------

_scope: ContextVar[dict | None] = ContextVar("islandkit_export_scope", default=None)


@dataclass(frozen=True)
class _Later:
    """What the formats still to run read: ``every`` the products any of them may read (None when
    one does not say: then it may read anything), ``declared`` those some of them name."""

    every: frozenset[str] | None
    declared: frozenset[str]

    @staticmethod
    def of(needs: list[frozenset[str] | None]) -> "_Later":
        named = [n for n in needs if n is not None]
        return _Later(None if len(named) < len(needs) else frozenset().union(*named), frozenset().union(*named))

    def keeps(self, product: Hashable, only_declared: bool) -> bool:
        if only_declared:
            return product in self.declared
        return self.every is None or product in self.every


# What the formats still to run read; None outside export_many (keep everything).
_later: ContextVar[_Later | None] = ContextVar("islandkit_later_products", default=None)


def _product(key: Hashable) -> Hashable:
    """A memo key's product name: its first item (``("mesh", specs...)`` is a ``"mesh"``)."""
    return key[0] if isinstance(key, tuple) and key else key


def _evict(later: _Later | None, only: Hashable | None = None) -> None:
    """Drop the memoized products no format still to run reads (all of them, or only ``only``)."""
    scope = _scope.get()
    if scope is None or later is None:
        return
    for full_key, (_, _, only_declared) in list(scope.items()):
        product = _product(full_key[1])
        if (only is None or product == only) and not later.keeps(product, only_declared):
            del scope[full_key]


@contextmanager
def shared_work() -> Iterator[None]:
    """A scope in which :func:`memoized` keeps results; :func:`export_many` opens one per export,
    so ``--format all`` builds the texture and the mesh once, and nothing outlives the export."""
    token = _scope.set({})
    try:
        yield
    finally:
        _scope.reset(token)


def memoized(island: Any, key: Hashable, compute: Callable[[], T], *, only_declared: bool = False) -> T:
    """``compute()``, or its earlier result for the same island and key within this scope.

    ``key`` is what the product was built from: a product name and the frozen option groups.
    Results are shared, so callers must not modify them (arrays come back read-only where it matters).
    A product is kept while a format still to run reads it (:attr:`Format.uses`; a format that
    does not say keeps everything), or with ``only_declared`` only while one names it in its
    ``uses``: for products only their own formats read (the JSON formats' cell texts), which a
    format that does not say what it reads must not keep alive.
    """
    scope = _scope.get()
    if scope is None:
        return compute()
    full_key = (id(island), key)
    if full_key not in scope:
        # Keep the island itself in the entry so its id cannot be reused while the scope lives.
        scope[full_key] = (island, compute(), only_declared)
    return scope[full_key][1]


def shared(island: Any, product: str, compute: Callable[..., T], options: ExportOptions, groups: tuple[type, ...],
           *extra: Hashable) -> T:
    """``compute(island, view, *extra)`` memoized under exactly what it is given.

    ``view`` holds only the option ``groups`` of ``options`` (:meth:`ExportOptions.only`): the
    compute function cannot read an option its key leaves out (that raises), so the key is never
    a hand-written tuple that forgets one. ``extra`` are further hashable arguments (a triangle
    budget).
    """
    view = options.only(groups)
    key = (product, *(view.spec(g) for g in groups), *extra)
    return memoized(island, key, lambda: compute(island, view, *extra))


def export_options(formats: Iterable[str] | None = None, **values: Any) -> ExportOptions:
    """The options of an export of ``formats`` (default every loadable format): every option
    group they read, each validated, ``values`` by option name."""
    if formats is None:
        return ExportOptions(specs=all_option_specs(), **values)
    specs: dict[type, None] = {}
    for name in resolve_formats(formats):
        specs.update(dict.fromkeys(get_format(name).options))
    return ExportOptions(specs=tuple(specs), **values)


def lookup(island: Any, key: Hashable, default: Any = None) -> Any:
    """The memoized result for ``island`` and ``key`` in this scope, or ``default`` (nothing is computed)."""
    scope = _scope.get()
    entry = None if scope is None else scope.get((id(island), key))
    return default if entry is None else entry[1]


def wanted_later(product: str) -> bool:
    """Whether a format still to run in this export names ``product`` in its :attr:`Format.uses`
    (False outside :func:`export_many`): worth memoizing a product only a later format would reuse."""
    later = _later.get()
    return later is not None and product in later.declared


def release(product: str) -> None:
    """Say that the running format is done with ``product`` (a memo key's first item, ``"mesh"``):
    it is dropped now unless a format still to run in this export reads it (:attr:`Format.uses`).

    The caller must drop its own references too for the memory to come back. Outside
    :func:`export_many` nothing is dropped, nor while a later format does not say what it reads
    (unless the product was memoized ``only_declared``).
    """
    _evict(_later.get(), only=product)
