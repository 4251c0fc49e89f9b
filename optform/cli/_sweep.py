"""``optform sweep FILE``: run a TOML sweep design into SQLite, optionally export CSV.

Exit status: 0 when every case of the design is stored as ok; 1 when some case
failed (raised, crashed, timed out), some case has no row, or the sweep was
interrupted (dask scheduler lost; rerun to resume); user errors (bad design,
bad arguments, unusable database, design above ``--max-cases``) raise
:mod:`optform.errors` exceptions, which the ``optform`` command reports with
status 2.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .._validation import check_inside
from ..errors import InvalidParameterError
from ..sweep import FLUSH_SECONDS, ResultStore, SweepInterruptedError, load_design
from ..sweep import run as run_sweep
from ._args import EXIT_INTERRUPTED, EXIT_NEGATIVE, EXIT_OK, default_out
from ._render import Outcome, key_values

__all__ = ["command"]

DEFAULT_OUT = default_out("sweep")

def _check_writable(name: str, path: Path) -> Path:
    """Refuse, before any case runs, an output file that could not be written."""
    if path.exists() and path.is_dir():
        raise InvalidParameterError(f"{name}={str(path)!r} is a folder: expected a file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(
            f"{name}={str(path)!r}: its folder cannot be created ({exc}): expected a "
            "writable location") from None
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InvalidParameterError(f"{name}={str(path)!r} is not writable: expected a "
                                    "writable location")
    return path


def _output(name: str, value, root: Path, allow_outside: bool) -> Path:
    """``--db`` / ``--csv``: a relative path is taken inside ``--out``; the resolved path
    must lie inside ``--out`` (symbolic links and ``..`` resolved) unless
    ``--allow-outside`` is given."""
    if allow_outside:
        return Path(value)
    try:
        return check_inside(name, value, root)
    except InvalidParameterError as exc:
        raise InvalidParameterError(
            f"--{exc}; pass --allow-outside to write it there anyway") from None


def command(args: argparse.Namespace) -> Outcome:
    """Run the sweep; the outcome is its summary (a table, or the JSON of
    :class:`~optform.sweep.SweepSummary` and the CSV written) and the exit status
    (``optform.cli._args.SWEEP_EXIT_STATUS``); user errors raise :mod:`optform.errors`
    exceptions."""
    design = load_design(args.file, allow_large=bool(getattr(args, "allow_large", False)))
    out = getattr(args, "out", None)
    root = Path(out) if out else DEFAULT_OUT
    outside = bool(getattr(args, "allow_outside", False))
    if args.db is not None:
        db = _output("db", args.db, root, outside)
    else:
        db = check_inside("db", f"{design.name}.sqlite", root)
    if db.exists() and db.is_dir():
        raise InvalidParameterError(f"db={str(db)!r} is a folder: expected a database file")
    csv_path = None if args.csv is None else _output("csv", args.csv, root, outside)
    _check_writable("db", db)
    if csv_path is not None:
        _check_writable("csv", csv_path)
    executor = "dask" if args.scheduler else args.executor
    try:
        summary = run_sweep(design, db, executor=executor, workers=args.workers,
                            batch=args.batch, scheduler=args.scheduler,
                            retry_failed=args.retry_failed, progress=not args.quiet,
                            timeout=args.timeout, case_timeout=args.case_timeout,
                            isolate=args.isolate, max_cases=args.max_cases)
    except SweepInterruptedError as exc:
        info = None if exc.summary is None else exc.summary.to_dict() | {
            "interrupted": str(exc)}
        return Outcome(document=info, text=None if info is None else key_values(info),
                       exit_code=EXIT_NEGATIVE, messages=(f"optform sweep: {exc}",))
    except KeyboardInterrupt:
        return Outcome(document=lambda: _interrupted(design, db), exit_code=EXIT_INTERRUPTED,
                       messages=(f"optform sweep: interrupted; the rows finished up to "
                                 f"{FLUSH_SECONDS:g} s before are stored in {db}, run again "
                                 "to resume",))
    info = summary.to_dict()
    if csv_path is not None:
        with ResultStore(db) as store:
            info["csv"] = str(store.to_csv(csv_path, sweep=design.name))
    if summary.complete:
        return Outcome(document=info, text=key_values(info), exit_code=EXIT_OK)
    bad = []
    if summary.stored.get("failed"):
        bad.append(f"{summary.stored['failed']} failed")
    if summary.missing:
        bad.append(f"{summary.missing} without a row")
    return Outcome(document=info, text=key_values(info), exit_code=EXIT_NEGATIVE,
                   messages=(f"optform sweep: {design.name}: {', '.join(bad)} of "
                             f"{summary.total} cases (stored ok: {summary.stored.get('ok', 0)})",))


def _interrupted(design, db: Path) -> dict:
    """What an interrupted sweep leaves, for ``--json``: the design, the database, the
    rows stored so far and how to resume."""
    info = {"interrupted": "KeyboardInterrupt", "sweep": design.name, "db": str(db),
            "exit_code": EXIT_INTERRUPTED, "resume": "run the same command again: stored cases are "
            "skipped"}
    try:
        with ResultStore(db) as store:
            counts = store.counts(design.name)
        info["stored"] = counts
        info["total"] = design.count()
    except Exception as exc:  # noqa: BLE001 - the document is written whatever happens
        info["stored"] = f"unknown ({type(exc).__name__})"
    return info
