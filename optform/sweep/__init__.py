"""Parameter sweeps: designs over scenario parameters, crash-safe SQLite results,
serial / local-process / dask.distributed execution (SPEC 8).

    >>> import optform.sweep as sw
    >>> d = sw.Design(base={"topology": {"name": "ring", "n": 4},
    ...                     "formation": {"offsets": [0, 1, 2, 3]},
    ...                     "initial": {"positions": [3, 1, 0, 2]},
    ...                     "communication": {"model": "periodic", "period": 0.2}},
    ...               parameters={"communication.period": [0.1, 0.2, 0.4]}, seeds=3)
    >>> len(d.cases())
    9

Run it with ``sw.run(d, "sweep.sqlite", executor="processes")`` and read the
rows back with ``sw.ResultStore("sweep.sqlite").table()`` (column dict, for
``pandas.DataFrame``) or ``.to_csv(path)``.
"""

from ._design import Case, Design, Parameter, case_key, get_path, load_design, set_path
from ._executors import EXECUTORS, Dask, Processes, Serial, executor_from_name, run_batch, run_case
from ._run import SweepSummary, auto_batch, run
from ._store import ResultStore

__all__ = [
    "Design", "Parameter", "Case", "load_design", "case_key", "get_path", "set_path",
    "run", "SweepSummary", "auto_batch", "ResultStore",
    "Serial", "Processes", "Dask", "EXECUTORS", "executor_from_name", "run_batch", "run_case",
]
