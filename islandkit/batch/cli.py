"""The ``islandkit batch`` command line: its batch-only flags (:func:`add_arguments`) and the command (:func:`cli_run`).

The island and format flags are ``islandkit export``'s, added by :mod:`islandkit.cli`.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import CONTACT_SHEET_NAME, BatchUsageError
from .runner import run

if TYPE_CHECKING:
    from ..config import IslandConfig
    from ..options import ExportOptions

__all__ = ["add_arguments", "cli_run"]


def add_arguments(parser) -> None:
    """The batch-only flags of ``islandkit batch`` (the island and format flags are export's)."""
    g = parser.add_argument_group("batch")
    g.add_argument("--seeds", action="append", default=[], metavar="SPEC",
                   help="seeds: N, LO-HI or a comma list such as 1-5000,7,9 (repeatable; repeats are merged)")
    g.add_argument("--seeds-file", action="append", default=[], type=Path, metavar="FILE",
                   help="file of seeds, separated by commas, spaces or lines; '#' starts a comment (repeatable)")
    g.add_argument("--name-template", default="island_{seed}", metavar="TEMPLATE",
                   help="file stem of each island, with {seed} (or e.g. {seed:06d}) (default island_{seed})")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"local worker processes (default the number of CPUs, {os.cpu_count()})")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT of its scheduler (needs islandkit[dask]; "
                        "--out must be on a file system every worker sees)")
    g.add_argument("--scheduler-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the scheduler (default 10)")
    g.add_argument("--keep", action="append", default=[], metavar="FIELD=LO:HI",
                   help="publish only islands whose summary field lies in LO..HI (either may be left out, "
                        "e.g. --keep land_fraction=0.3:0.6 --keep cells_desert=:100); others are 'skipped'")
    g.add_argument("--contact-sheet", action="store_true", help=f"also write {CONTACT_SHEET_NAME}")
    g.add_argument("--retries", type=int, default=1, metavar="K",
                   help="further attempts for an island that fails or whose worker dies (default 1)")


def cli_run(args, config: IslandConfig, options: ExportOptions) -> int:
    """``islandkit batch``: returns 0 if every island is ok or skipped, 1 if any failed."""
    if getattr(args, "seed", None) is not None:
        raise BatchUsageError("--seed names one island; a batch takes --seeds (e.g. --seeds 1-5000)")
    if not args.seeds and not args.seeds_file:
        raise BatchUsageError("no seeds: give --seeds (e.g. --seeds 1-5000) or --seeds-file")
    if not (args.scheduler_timeout > 0 and math.isfinite(args.scheduler_timeout)):
        raise BatchUsageError(f"--scheduler-timeout {args.scheduler_timeout!r}: must be a positive number of seconds")
    rows = run(args.seeds, args.formats, args.out, config=config, options=options,
               name_template=args.name_template, seeds_files=args.seeds_file, workers=args.workers,
               scheduler=args.scheduler, scheduler_timeout=args.scheduler_timeout, keep=args.keep,
               contact_sheet=args.contact_sheet, retries=args.retries, quiet=args.quiet, verbose=args.verbose)
    return 1 if any(row["status"] == "failed" for row in rows) else 0
