"""Which islands a batch publishes under which names: ``{seed}`` name templates, their 255-byte checks, ``--keep`` rules.

:func:`name_function` turns a template into ``seed -> name``; :func:`_check_names` refuses a
template whose names some format could not write (before any work); :func:`parse_keep` reads
``FIELD=LO:HI`` rules and :func:`_kept` says why an island's summary falls outside them.
"""
from __future__ import annotations

import math
import re
import string
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

from ..options import ExportOptionError, ExportOptions
from .errors import BatchUsageError
from .seeds import Seeds

__all__ = ["name_function", "Keep", "parse_keep"]

#: Below this many islands every generated name goes through check_target; above, see _check_names.
_CHECK_EVERY_NAME_UP_TO = 100_000

_INT_SPEC = re.compile(r"^0?\d{0,2}[dxXob]?$")


def name_function(template: str) -> Callable[[int], str]:
    """``seed -> name`` for a template such as ``"island_{seed}"`` or ``"reef_{seed:06d}"``.

    Only the field ``{seed}`` is allowed (at least once), with an integer format (width, zero fill,
    ``d``/``x``/``X``/``o``/``b``), so distinct seeds always get distinct names and nothing in the
    template is evaluated. ``{{`` and ``}}`` are literal braces.
    """
    if not isinstance(template, str):
        raise BatchUsageError(f"--name-template {template!r}: must be text containing {{seed}}")
    try:
        parts = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise BatchUsageError(f"--name-template {template!r}: {exc} (write literal braces as {{{{ and }}}})") from None
    fields = [(field, spec, conv) for _, field, spec, conv in parts if field is not None]
    for field, spec, conv in fields:
        if field != "seed" or conv or not _INT_SPEC.match(spec or ""):
            shown = "{" + field + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"
            raise BatchUsageError(f"--name-template {template!r}: {shown} is not allowed; the only field is "
                                  f"{{seed}}, optionally with an integer format such as {{seed:06d}}")
    if not fields:
        raise BatchUsageError(f"--name-template {template!r}: must contain {{seed}} so every island gets its own name")
    return lambda seed: template.format(seed=seed)


def _check_names(out: Path, seeds: Seeds, name_of: Callable[[int], str], formats: list[str],
                 options: ExportOptions) -> None:
    """check_target for the generated names before any work.

    Up to :data:`_CHECK_EVERY_NAME_UP_TO` seeds every name is checked. Beyond that, the names of
    both ends of every seed interval: a name is the template's fixed text around the seed written
    with an integer format (digits and hex letters only, which no rule refuses), and its length
    never falls as the seed grows, so the shortest and the longest name of each interval decide
    for every name in it.
    """
    from ..formats import check_target

    try:
        if len(seeds) <= _CHECK_EVERY_NAME_UP_TO:
            for seed in seeds:
                check_target(out, name_of(seed), formats, options)
        else:
            for lo, hi in seeds.intervals:
                check_target(out, name_of(lo), formats, options)
                check_target(out, name_of(hi), formats, options)
    except ExportOptionError as exc:
        raise BatchUsageError(f"--name-template / --out: {exc}") from None


@dataclass(frozen=True)
class Keep:
    """One ``--keep FIELD=LO:HI``: the island is published only if ``LO <= summary[FIELD] <= HI``."""

    field: str
    low: float | None
    high: float | None

    def admits(self, summary: dict) -> bool:
        value = summary.get(self.field)
        if value is None:
            return False
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def text(self) -> str:
        def fmt(v):
            return "" if v is None else f"{v:g}"

        return f"{self.field}={fmt(self.low)}:{fmt(self.high)}"


def parse_keep(items: Iterable[str]) -> tuple[Keep, ...]:
    """``["land_fraction=0.3:0.6", "cells_desert=:100"]`` -> :class:`Keep` rules. Fields are the
    flat numeric fields of :func:`islandkit.summary.summary`; either bound may be left out."""
    from ..summary import summary_fields

    known = summary_fields()
    rules = []
    for item in items:
        field, sep, span = str(item).partition("=")
        field = field.strip()
        if not sep or not field:
            raise BatchUsageError(f"--keep {item!r}: expected FIELD=LO:HI (e.g. land_fraction=0.3:0.6); "
                                  f"fields: {', '.join(known)}")
        if field not in known:
            raise BatchUsageError(f"--keep {item!r}: unknown field {field!r}; fields: {', '.join(known)}")
        low_text, colon, high_text = span.partition(":")
        if not colon or (not low_text.strip() and not high_text.strip()):
            raise BatchUsageError(f"--keep {item!r}: expected a range LO:HI, LO: or :HI (e.g. {field}=0.3:0.6)")
        bounds = []
        for text in (low_text.strip(), high_text.strip()):
            if not text:
                bounds.append(None)
                continue
            try:
                value = float(text)
            except ValueError:
                raise BatchUsageError(f"--keep {item!r}: {text!r} is not a number") from None
            if not math.isfinite(value):
                raise BatchUsageError(f"--keep {item!r}: {text!r} must be a finite number")
            bounds.append(value)
        if bounds[0] is not None and bounds[1] is not None and bounds[0] > bounds[1]:
            raise BatchUsageError(f"--keep {item!r}: reversed range ({bounds[0]:g} > {bounds[1]:g})")
        rules.append(Keep(field, bounds[0], bounds[1]))
    return tuple(rules)


def _kept(summary: dict, keep: Sequence[Keep]) -> str | None:
    """None if ``summary`` passes every rule, else why not (one line)."""
    for rule in keep:
        if not rule.admits(summary):
            return f"{rule.field} = {summary.get(rule.field)!r} is outside --keep {rule.text()}"
    return None
