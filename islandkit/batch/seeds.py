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
        intervals = _read_seeds_file(Path(file), intervals)
    seeds = Seeds(intervals)
    if not seeds.intervals:
        raise BatchUsageError("no seeds: give --seeds (e.g. --seeds 1-5000) or --seeds-file")
    return seeds


def _read_seeds_file(path: Path, intervals: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """``intervals`` with the seeds of one file added, read in blocks of lines (a regular file of
    at most :data:`_MAX_SEEDS_FILE_BYTES`). The seeds are counted as they stream, so a file past
    :data:`MAX_SEEDS` is refused as the limit is reached, holding at most about that many intervals."""
    from ..userfiles import UserFileError, iter_blocks

    count = _StreamCount(f"--seeds-file {str(path)!r}", intervals)
    rest = b""
    try:
        for block in iter_blocks(path, _MAX_SEEDS_FILE_BYTES, "--seeds-file"):
            lines = (rest + block).split(b"\n")
            rest = lines.pop()
            count.add_lines(lines)
        if rest:
            count.add_lines([rest])
    except UserFileError as exc:
        raise BatchUsageError(str(exc)) from None
    if len(count.intervals) == len(intervals):
        raise BatchUsageError(f"{count.where}: holds no seed")
    _check_count(count.intervals, count.where)
    return count.intervals


class _StreamCount:
    """Seed intervals gathered line by line: when their sizes add up past :data:`MAX_SEEDS` (repeats
    count twice there) they are merged and counted exactly, refused past the limit; a further merge
    waits until the list has doubled, so repeats cost a few merges, not one a line."""

    def __init__(self, where: str, intervals: list[tuple[int, int]]) -> None:
        self.where, self.intervals, self.number, self.offset = where, list(intervals), 0, 0
        self.raw = sum(hi - lo + 1 for lo, hi in intervals)
        self.merge_at = 0

    def add_lines(self, lines: list[bytes]) -> None:
        if self._add_plain(lines):
            return
        for raw in lines:
            self.number += 1
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise BatchUsageError(f"{self.where}: not UTF-8 text at byte {self.offset + exc.start} "
                                      f"(line {self.number})") from None
            self.offset += len(raw) + 1
            for token in re.split(r"[,\s]+", line.split("#", 1)[0].strip()):
                if token:
                    lo, hi = _parse_token(token, f"{self.where} line {self.number}")
                    self.intervals.append((lo, hi))
                    self.raw += hi - lo + 1
            self._maybe_merge()

    def _maybe_merge(self) -> None:
        if self.raw > MAX_SEEDS and len(self.intervals) >= self.merge_at:
            self.intervals = list(Seeds(self.intervals).intervals)
            self.raw = sum(hi - lo + 1 for lo, hi in self.intervals)
            _check_count(self.intervals, self.where)
            self.merge_at = 2 * len(self.intervals) + 1024

    def _add_plain(self, lines: list[bytes]) -> bool:
        """A block of plain seeds (digits, commas and white space only, no range, no comment):
        parsed and merged with numpy, the common case of a file of one seed a line. False (nothing
        added) for any other block, which the line-by-line reader then takes with its messages."""
        block = b"\n".join(lines)
        if _PLAIN.fullmatch(block) is None:
            return False
        import numpy as np

        if not block.strip(b", \t\n\r\x0b\x0c"):
            return self._count_lines(lines)
        if _LONG.search(block):  # 16 digits may pass MAX_SEED: the exact path says so
            return False
        # numpy's text scanner and a sort: a tenth of the time of int() per token and np.unique's hash.
        seeds = np.sort(np.fromstring(block.replace(b",", b" "), dtype=np.int64, sep=" "))
        seeds = seeds[np.diff(seeds, prepend=seeds[0] - 1) != 0]
        starts = np.flatnonzero(np.diff(seeds, prepend=seeds[0] - 2) != 1)
        ends = np.append(starts[1:], len(seeds)) - 1
        self.intervals.extend(zip(seeds[starts].tolist(), seeds[ends].tolist()))
        self.raw += len(seeds)
        self._maybe_merge()
        return self._count_lines(lines)

    def _count_lines(self, lines: list[bytes]) -> bool:
        self.number += len(lines)
        self.offset += sum(map(len, lines)) + len(lines)
        return True


_PLAIN = re.compile(rb"[0-9,\s]*")
_LONG = re.compile(rb"[0-9]{16}")


def _check_count(intervals: list[tuple[int, int]], where: str = "") -> None:
    count = len(Seeds(intervals))
    if count > MAX_SEEDS:
        raise BatchUsageError(f"{where + ': ' if where else ''}{count:,} seeds: one batch takes at most {MAX_SEEDS:,}; split it into several batches")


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
