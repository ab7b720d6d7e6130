"""One batch from arguments to folder: :func:`run` checks everything, then fills the folder through a scheduler and an engine.

Arguments are refused before anything is written; the scheduler is reached before the folder is
created; the folder's lock is held for the whole run; the manifest is compacted at the start and
at the end; ``summary.csv``, ``index.html`` and the contact sheet are written last.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

from ..options import ExportOptionError, ExportOptions
from .engines import DaskEngine, LocalEngine
from .errors import BatchError, BatchUsageError
from .manifest import _batch_lock, _Manifest
from .names import _check_names, name_function, parse_keep
from .index import _write_index_html
from .outputs import _write_contact_sheet, _write_summary_csv
from .scheduler import Display, Scheduler
from .seeds import _as_seeds

if TYPE_CHECKING:
    from ..config import IslandConfig  # imported where used: the config imports every stage

__all__ = ["run"]


def run(
    seeds: Any,
    formats: Sequence[str],
    out: str | Path,
    *,
    config: IslandConfig | None = None,
    options: ExportOptions | None = None,
    name_template: str = "island_{seed}",
    seeds_files: Iterable[str | Path] = (),
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    keep: Iterable[str] = (),
    contact_sheet: bool = False,
    retries: int = 1,
    quiet: bool = True,
    verbose: bool = False,
    start_method: str = "spawn",
) -> list[dict]:
    """Generate and export one island per seed into ``out``; return the manifest rows of these
    islands, in seed order (see :mod:`islandkit.batch` for the folder, resume and failures).

    Parameters
    ----------
    seeds : ``"1-5000"``, ``"7,9,11"``, a list of such strings or of ints, a ``range``, or :class:`Seeds`
    formats : format names as ``islandkit export --format`` takes (``"all"`` too)
    out : the output folder (created if missing; with ``scheduler`` it must be the same path on
        every worker: a shared file system)
    config : the island settings; each island is ``config.replace(seed=seed)``
    options : the export options (default: every default)
    name_template : file stem of each island, with ``{seed}``
    seeds_files : files of seeds (tokens as in ``seeds``, by commas, spaces or lines; ``#`` comments)
    workers : local worker processes (default ``os.cpu_count()``); ignored with ``scheduler``
    scheduler : ``tcp://HOST:PORT`` of a Dask scheduler; one task per island on its cluster
    scheduler_timeout : seconds to wait for the scheduler before giving up
    keep : ``FIELD=LO:HI`` rules on the island summary; islands outside are recorded ``skipped``
    contact_sheet : also write ``contact_sheet.png``
    retries : further attempts for an island that fails or whose worker dies
    quiet, verbose : progress on stderr (a bar on a terminal, the closing line); per-island lines
    start_method : multiprocessing start method of the local pool (``spawn`` or ``forkserver``)

    Raises
    ------
    BatchUsageError (an ExportOptionError) or ConfigError
        Bad arguments, before anything is written.
    BatchError
        Unreachable scheduler or a folder another batch holds, before anything is written.
    KeyboardInterrupt
        Workers are stopped; the manifest holds every island finished so far.
    """
    from .. import formats as formats_module

    from ..config import IslandConfig

    config = config or IslandConfig()
    options = options or ExportOptions()
    names = formats_module.resolve_formats(formats)
    if not names:
        raise BatchUsageError("no format: give at least one --format")
    for fmt in names:
        formats_module.get_format(fmt).check_requirements()
    seed_set = _as_seeds(seeds, seeds_files)
    name_of = name_function(name_template)
    rules = parse_keep(keep)
    out = Path(out)
    _check_names(out, seed_set, name_of, names, options)
    try:
        formats_module.check_options(names, options)
    except ExportOptionError as exc:
        raise BatchUsageError(str(exc)) from None
    if scheduler is None:
        workers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024:
            raise BatchUsageError(f"--workers {workers!r}: must be an integer from 1 to 1024")
    elif not isinstance(scheduler, str) or not scheduler.strip():
        raise BatchUsageError(f"--scheduler {scheduler!r}: expected an address such as tcp://HOST:8786")
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 100:
        raise BatchUsageError(f"--retries {retries!r}: must be an integer from 0 to 100")
    if start_method not in ("spawn", "forkserver"):
        raise BatchUsageError(f"start_method {start_method!r}: must be spawn or forkserver")

    # The scheduler is reached before anything is written: unreachable means nothing on disk.
    engine: Any = DaskEngine(scheduler, scheduler_timeout) if scheduler is not None else None
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BatchError(f"cannot create output folder {str(out)!r}: {exc.strerror or exc}") from None
        out_abs = out.resolve()
        with _batch_lock(out_abs):
            manifest = _Manifest(out_abs)
            if engine is None:
                engine = LocalEngine(workers, start_method)
            display = Display(len(seed_set), quiet, verbose)
            finished = False
            try:
                Scheduler(engine, manifest, display, seed_set, name_of, config, options, names, rules, retries,
                          out_abs, thumbs=True).run()  # index.html shows a thumbnail of every island
                finished = True
            finally:
                engine.close(kill=not finished)
                if not finished and isinstance(engine, LocalEngine):
                    from ..publish import _remove_orphaned_stages

                    _remove_orphaned_stages(out_abs)  # the staging folders of the workers just stopped
                manifest.close(compact=finished)
                display.close(finished)
            rows = [manifest.rows[(seed, name_of(seed))] for seed in seed_set
                    if (seed, name_of(seed)) in manifest.rows]
            _write_summary_csv(out_abs, manifest.rows)
            _write_index_html(out_abs, manifest.rows, names)
            if contact_sheet:
                _write_contact_sheet(out_abs, rows)
            return rows
    finally:
        if engine is not None:
            engine.close(kill=True)
            engine.finish()
