"""Parameter sweeps: designs over scenario parameters, crash-safe SQLite results,
serial / local-process / dask.distributed execution (docs/corrections.md, D7).

    >>> import optform.sweep as sw
    >>> d = sw.Design(base={"topology": {"name": "ring", "n": 4},
    ...                     "formation": {"offsets": [0, 1, 2, 3]},
    ...                     "initial": {"positions": [3, 1, 0, 2]},
    ...                     "communication": {"model": "periodic", "period": 0.2}},
    ...               parameters={"communication.period": [0.1, 0.2, 0.4]}, seeds=3)
    >>> d.count()
    9

Run it with ``sw.run(d, "sweep.sqlite", executor="processes")`` and read the
rows back with ``sw.ResultStore("sweep.sqlite").table(sweep=d.name)`` (column
dict, for ``pandas.DataFrame``) or ``.to_csv(path)``.

What survives which fault (``in process``: ``Serial()``, the default;
``isolated``: ``Serial(isolate=True)`` / ``--isolate``, ``Processes``, ``Dask``):

=================================  =============================================
fault                              outcome
=================================  =============================================
a case raises                      failed row with the error and traceback
a case segfaults, aborts, is       isolated: failed row "killed by SIGSEGV" (run
OOM-killed                         twice, each time alone, with the Python stack
                                   at the signal); the other cases of its batch
                                   run again; the sweep goes on. In process: the
                                   sweep dies; the rerun runs the cases it left
                                   in flight in a child process first, stores
                                   the culprit so, and isolates the rest
a case never ends                  isolated: killed at ``case_timeout`` (default
                                   600 s), failed row "CaseTimeout". In process:
                                   a warning at the timeout; after Ctrl-C the
                                   rerun handles it as above
a case killed from outside         run again in a fresh process (ok if it was
                                   not the case's doing)
the sweep killed at any instant    every committed row kept (rows commit within
                                   ``FLUSH_SECONDS``); its case processes die
                                   with it; the rerun resumes
reruns                             skip stored cases, failed ones too (crashed,
                                   timed out) unless ``retry_failed``
a dask worker dies                 its tasks run again; a batch lost twice runs
                                   case by case, alone (``isolate=False``: the
                                   culprit is stored "LostTask")
the dask scheduler dies            :class:`SweepInterruptedError` within
                                   ``timeout + 0.5`` s (default 10.5 s), exit 1;
                                   rows kept; the rerun resumes on any executor
two sweeps write one file at once  WAL and a busy timeout; each case stored once
two designs share one file         each sees all of its rows; shared cases run
                                   once
a changed design under a stored    refused (:class:`SweepDatabaseError`), rows
name                               kept; under a new name it reuses shared cases
a schema version not 1 or 2,       refused with :class:`SweepDatabaseError`,
a trigger, view, virtual table,    naming the file; the file is not changed
foreign index or altered table,
a corrupted or non-SQLite file
a design above ``max_cases``       refused before any case or file exists
(default 10^6)
fewer rows stored than cases       ``optform sweep`` exits 1 ("N without a row")
=================================  =============================================
"""

from ._design import (
    DEFAULT_CASE_TIMEOUT,
    DEFAULT_MAX_CASES,
    Case,
    Design,
    Parameter,
    case_key,
    get_path,
    load_design,
    set_path,
)
from ._errors import SweepDatabaseError, SweepInterruptedError
from ._executors import (
    EXECUTORS,
    Dask,
    Processes,
    Serial,
    executor_from_name,
    local_cluster,
    run_batch,
    run_case,
)
from ._run import FLUSH_SECONDS, SweepSummary, auto_batch, run
from ._store import SCHEMA_VERSION, ResultStore

__all__ = [
    "Design", "Parameter", "Case", "load_design", "case_key", "get_path", "set_path",
    "run", "SweepSummary", "auto_batch", "ResultStore",
    "Serial", "Processes", "Dask", "EXECUTORS", "executor_from_name", "local_cluster",
    "run_batch", "run_case",
    "SweepDatabaseError", "SweepInterruptedError", "DEFAULT_CASE_TIMEOUT", "DEFAULT_MAX_CASES",
    "FLUSH_SECONDS", "SCHEMA_VERSION",
]
