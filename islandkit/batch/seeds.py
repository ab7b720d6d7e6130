"""The seed language: ``--seeds`` values and seed files to a sorted set of seeds (:class:`Seeds`).

``"1-5000"``, ``"7,9,11"``, files of such tokens separated by commas, spaces or lines (``#``
starts a comment); repeats merge. A set is held as closed intervals, so a range of millions costs
nothing.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterable, Iterator

from ..limits import MAX_SEED
from .errors import MAX_SEEDS, BatchUsageError

__all__ = ["Seeds", "parse_seeds"]

_MAX_SEEDS_FILE_BYTES = 256 * 1024 * 1024


class Seeds:
    """A sorted set of seeds held as merged closed intervals (a range of millions costs nothing)."""

    def __init__(self, intervals: Iterable[tuple[int, int]] = ()) -> None:
        merged: list[list[int]] = []
        for lo, hi in sorted(intervals):
            if merged and lo <= merged[-1][1] + 1:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        self.intervals: tuple[tuple[int, int], ...] = tuple((lo, hi) for lo, hi in merged)

    def __len__(self) -> int:
        return sum(hi - lo + 1 for lo, hi in self.intervals)

    def __iter__(self) -> Iterator[int]:
        for lo, hi in self.intervals:
            yield from range(lo, hi + 1)

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and any(lo <= seed <= hi for lo, hi in self.intervals)

    def __repr__(self) -> str:
        return "Seeds(" + ",".join(f"{lo}" if lo == hi else f"{lo}-{hi}" for lo, hi in self.intervals) + ")"


_SEED_TOKEN = re.compile(r"^(\d+)(?:-(\d+))?$")


def _parse_token(token: str, where: str) -> tuple[int, int]:
    match = _SEED_TOKEN.match(token)
    if not match:
        if re.match(r"^-\d", token):
            raise BatchUsageError(f"{where}: {token!r} is negative; seeds run from 0 to {MAX_SEED}")
        raise BatchUsageError(f"{where}: {token!r} is not a seed or a range (expected N, LO-HI or a comma list "
                              f"such as 1-5000,7,9)")
    lo = int(match.group(1))
    hi = int(match.group(2)) if match.group(2) is not None else lo
    if lo > hi:
        raise BatchUsageError(f"{where}: {token!r} is a reversed range ({lo} > {hi}); write {hi}-{lo}")
    if hi > MAX_SEED:
        raise BatchUsageError(f"{where}: {token!r} goes above the largest seed {MAX_SEED} (2^53 - 1)")
    return lo, hi


def parse_seeds(specs: Iterable[str] = (), files: Iterable[str | Path] = ()) -> Seeds:
    """The seeds named by ``--seeds`` values (``"1-5000"``, ``"7,9,11"``) and seed files (the same
    tokens separated by commas, spaces or lines; ``#`` starts a comment). Repeats are merged.

    Raises :class:`BatchUsageError` for empty or malformed tokens, negative seeds, reversed ranges,
    seeds above :data:`~islandkit.config.MAX_SEED`, no seed at all, or more than :data:`MAX_SEEDS`.
    """
    intervals: list[tuple[int, int]] = []
    for spec in specs:
        if not isinstance(spec, str):
            raise BatchUsageError(f"--seeds {spec!r}: must be text such as 1-5000 or 7,9,11")
        if not spec.strip():
            raise BatchUsageError("--seeds '': empty; give seeds such as 1-5000 or 7,9,11")
        for token in spec.split(","):
            token = token.strip()
            if not token:
                raise BatchUsageError(f"--seeds {spec!r}: empty item between commas")
            intervals.append(_parse_token(token, f"--seeds {spec!r}"))
        _check_count(intervals)
    for file in files:
        path = Path(file)
        try:
            if path.stat().st_size > _MAX_SEEDS_FILE_BYTES:
                raise BatchUsageError(f"--seeds-file {str(path)!r}: larger than {_MAX_SEEDS_FILE_BYTES} bytes")
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: not UTF-8 text at byte {exc.start}") from None
        except IsADirectoryError:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: is a folder, expected a text file of seeds") from None
        except OSError as exc:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: cannot read it ({exc.strerror or exc})") from None
        before = len(intervals)
        for number, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0]
            for token in re.split(r"[,\s]+", line.strip()):
                if token:
                    intervals.append(_parse_token(token, f"--seeds-file {str(path)!r} line {number}"))
            if number % 10_000 == 0:
                _check_count(intervals)
        if len(intervals) == before:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: holds no seed")
        _check_count(intervals)
    seeds = Seeds(intervals)
    if not seeds.intervals:
        raise BatchUsageError("no seeds: give --seeds (e.g. --seeds 1-5000) or --seeds-file")
    return seeds


def _check_count(intervals: list[tuple[int, int]]) -> None:
    count = len(Seeds(intervals))
    if count > MAX_SEEDS:
        raise BatchUsageError(f"{count} seeds: one batch takes at most {MAX_SEEDS:,}; split it into several batches")


def _as_seeds(seeds: Any, seeds_files: Iterable[str | Path]) -> Seeds:
    """The seeds :func:`~islandkit.batch.run` was given (text, ints, a range, :class:`Seeds`) plus its seed files."""
    if isinstance(seeds, Seeds):
        return seeds if not seeds_files else Seeds([*seeds.intervals, *parse_seeds((), seeds_files).intervals])
    if seeds is None:
        specs: list[str] = []
    elif isinstance(seeds, str):
        specs = [seeds]
    elif isinstance(seeds, range) and seeds.step == 1:
        if len(seeds) == 0:
            raise BatchUsageError("--seeds: empty range")
        specs = [f"{seeds.start}-{seeds.stop - 1}" if seeds.start >= 0 else str(seeds.start)]
    else:
        specs = []
        for item in seeds:
            if isinstance(item, bool) or not isinstance(item, (int, str)):
                raise BatchUsageError(f"seed {item!r}: must be an integer or text such as 1-5000")
            specs.append(str(item))
    return parse_seeds(specs, seeds_files)
