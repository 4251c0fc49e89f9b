"""Where sweep cases run: in this process, in local processes, or on dask.distributed.

An executor is a small frozen strategy with one method,
``results(fn, tasks)``, a generator of ``(index, ok, value)`` in completion
order: ``ok`` True with ``fn(tasks[index])``, or False with a message when
the infrastructure lost the task more than ``max_attempts`` times (a worker
process killed, a pool broken). Errors raised *by a case* never reach the
executor: :func:`run_batch` records them as failed rows.

Tasks are batches of cases (see :func:`optform.sweep.run`, ``batch=``), so the
per-task overhead of a pool or a scheduler stays a small fraction of the work.
dask is imported only when the dask executor is used.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from .._validation import describe
from ..errors import InvalidParameterError

__all__ = ["Serial", "Processes", "Dask", "executor_from_name", "run_batch", "run_case",
           "EXECUTORS"]

EXECUTORS = ("serial", "processes", "dask")


# ------------------------------------------------------------------ the task function
def run_case(scenario: dict, save_path: str | None = None) -> dict:
    """Simulate one case; a dict with status, stats or error/traceback, wall time."""
    from ..sim import Scenario, simulate

    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        sc = Scenario.from_dict(scenario, source="case")
        res = simulate(sc, progress=False)
        path = None
        if save_path is not None:
            path = str(res.save(save_path))
        return {"status": "ok", "stats": dict(res.stats), "error": None, "traceback": None,
                "wall_time_s": time.perf_counter() - t0, "worker": worker, "result_path": path}
    except Exception as exc:  # a failing case is data, not a crash of the sweep
        return {"status": "failed", "stats": None,
                "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(),
                "wall_time_s": time.perf_counter() - t0, "worker": worker, "result_path": None}


def run_batch(batch: Sequence[tuple[str, dict, str | None]]) -> list[dict]:
    """Run a batch ``[(key, scenario_dict, save_path or None), ...]``; one dict per case
    (:func:`run_case` plus ``key`` and ``finished_at``)."""
    out = []
    for key, scenario, save in batch:
        row = run_case(scenario, save)
        row["key"] = key
        row["finished_at"] = time.time()
        out.append(row)
    return out


def _die_with_parent():  # pragma: no cover - runs in the pool's children
    """Linux: have the kernel SIGKILL this worker when the sweep process dies, so a
    killed sweep leaves no orphaned workers."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PDEATHSIG
    except Exception:
        pass


def _check_workers(workers, what: str) -> int | None:
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidParameterError(
            f"workers={describe(workers)} is invalid for the {what} executor: expected an "
            "integer >= 1")
    return workers


def _check_attempts(n) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidParameterError(f"max_attempts={describe(n)} is invalid: expected an "
                                    "integer >= 1")
    return n


# ------------------------------------------------------------------ serial
@dataclass(frozen=True)
class Serial:
    """Run every task in this process, in order."""

    name = "serial"

    @property
    def n_workers(self) -> int:
        return 1

    def results(self, fn: Callable, tasks: Sequence) -> Iterator[tuple[int, bool, object]]:
        for i, task in enumerate(tasks):
            yield i, True, fn(task)


# ------------------------------------------------------------------ local processes
@dataclass(frozen=True)
class Processes:
    """A pool of local worker processes (``concurrent.futures``).

    Parameters
    ----------
    workers : int, optional
        Processes (default ``os.cpu_count()``).
    start_method : {"fork", "forkserver", "spawn"}, optional
        Default "fork" where available (workers inherit the loaded, compiled engine).
    max_attempts : int
        A task whose worker died (pool broken) is resubmitted to a new pool up to
        this many times in all, then reported as lost.
    window : int, optional
        Tasks in flight at once (default 4 per worker), which bounds memory.
    """

    workers: int | None = None
    start_method: str | None = None
    max_attempts: int = 3
    window: int | None = None
    name = "processes"

    def __post_init__(self):
        _check_workers(self.workers, "processes")
        _check_attempts(self.max_attempts)
        methods = mp.get_all_start_methods()
        if self.start_method is not None and self.start_method not in methods:
            raise InvalidParameterError(
                f"start_method={self.start_method!r} is not available: expected one of "
                + ", ".join(map(repr, methods)))

    @property
    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    def _pool(self):
        method = self.start_method or ("fork" if "fork" in mp.get_all_start_methods()
                                       else None)
        ctx = mp.get_context(method)
        return ProcessPoolExecutor(max_workers=self.n_workers, mp_context=ctx,
                                   initializer=_die_with_parent)

    def results(self, fn, tasks):
        window = self.window or 4 * self.n_workers
        attempts = [0] * len(tasks)
        pending = list(range(len(tasks)))[::-1]  # a stack: pop() gives the lowest index
        pool = self._pool()
        inflight: dict = {}
        try:
            while pending or inflight:
                while pending and len(inflight) < window:
                    i = pending.pop()
                    attempts[i] += 1
                    inflight[pool.submit(fn, tasks[i])] = i
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                broken = False
                for fut in done:
                    i = inflight.pop(fut)
                    try:
                        value = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        if attempts[i] >= self.max_attempts:
                            yield i, False, (f"worker process died {attempts[i]} times "
                                             "running this task (pool broken)")
                        else:
                            pending.append(i)
                        continue
                    yield i, True, value
                if broken:
                    # every other in-flight task of the broken pool is lost as well
                    for fut, i in list(inflight.items()):
                        try:
                            value = fut.result()
                        except BrokenProcessPool:
                            if attempts[i] >= self.max_attempts:
                                yield i, False, (f"worker process died {attempts[i]} times "
                                                 "running this task (pool broken)")
                            else:
                                pending.append(i)
                        else:
                            yield i, True, value
                    inflight.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = self._pool()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------ dask.distributed
def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(
            "the dask executor needs dask.distributed: pip install 'optform[dask]'") from exc
    return distributed


@dataclass(frozen=True)
class Dask:
    """dask.distributed: an existing scheduler, or a LocalCluster started for the sweep.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``"tcp://host:8786"``). Without it a
        ``LocalCluster`` with ``workers`` single-threaded worker processes is started
        and closed after the sweep.
    workers : int, optional
        LocalCluster workers (default ``os.cpu_count()``); ignored with ``scheduler``.
    timeout : float
        Seconds to wait for the scheduler to answer (s).
    max_attempts : int
        A task lost with its worker more often than dask tolerates (``KilledWorker``)
        is resubmitted, up to this many times in all.
    window : int, optional
        Tasks in flight at once (default 8 per worker).
    start_method : {"spawn", "forkserver", "fork"}, optional
        How a LocalCluster starts its worker processes (dask's
        ``distributed.worker.multiprocessing-method``; default: dask's, "spawn").
        "fork" starts workers that already hold the loaded engine, several
        seconds sooner on this machine, but forks a process that runs threads.
    """

    scheduler: str | None = None
    workers: int | None = None
    timeout: float = 10.0
    max_attempts: int = 3
    window: int | None = None
    start_method: str | None = None
    name = "dask"

    def __post_init__(self):
        _check_workers(self.workers, "dask")
        _check_attempts(self.max_attempts)
        if self.scheduler is not None and (not isinstance(self.scheduler, str)
                                           or not self.scheduler):
            raise InvalidParameterError(
                f"scheduler={describe(self.scheduler)} is invalid: expected an address like "
                "'tcp://127.0.0.1:8786'")
        if self.start_method is not None and self.start_method not in (
                "spawn", "forkserver", "fork"):
            raise InvalidParameterError(
                f"start_method={describe(self.start_method)} is invalid: expected 'spawn', "
                "'forkserver' or 'fork'")
        if isinstance(self.timeout, bool) or not isinstance(self.timeout, int | float) \
                or not self.timeout > 0:
            raise InvalidParameterError(
                f"timeout={describe(self.timeout)} is invalid: expected seconds > 0")

    @property
    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    def connect(self):
        """A ``(client, cluster or None)`` pair; raises a clear error if the scheduler
        does not answer within ``timeout``."""
        distributed = _import_distributed()
        if self.scheduler is None:
            import warnings

            import dask

            cfg = {} if self.start_method is None else {
                "distributed.worker.multiprocessing-method": self.start_method}
            with warnings.catch_warnings(), dask.config.set(cfg):
                # the scheduler's HTTP port: any free one is fine
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                cluster = distributed.LocalCluster(
                    n_workers=self.n_workers, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=40)
            try:
                return distributed.Client(cluster, timeout=self.timeout), cluster
            except BaseException:
                cluster.close()
                raise
        t0 = time.monotonic()
        try:
            client = distributed.Client(self.scheduler, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(
                f"scheduler={self.scheduler!r} did not answer within {self.timeout:g} s "
                f"(waited {time.monotonic() - t0:.1f} s): expected a running dask scheduler "
                f"at that address ({type(exc).__name__}: {exc})") from None
        return client, None

    def results(self, fn, tasks):
        distributed = _import_distributed()
        client, cluster = self.connect()
        try:
            if cluster is None:
                n = max(len(client.scheduler_info().get("workers", {})), 1)
            else:
                n = self.n_workers
            window = self.window or 8 * n
            attempts = [0] * len(tasks)
            pending = list(range(len(tasks)))[::-1]
            futs = {}
            ac = distributed.as_completed()

            def submit():
                while pending and len(futs) < window:
                    i = pending.pop()
                    attempts[i] += 1
                    f = client.submit(fn, tasks[i], pure=False, key=f"optform-sweep-{i}-"
                                      f"{attempts[i]}-{os.getpid()}-{time.time_ns()}")
                    futs[f.key] = i
                    ac.add(f)

            submit()
            while futs:
                fut = next(ac)
                i = futs.pop(fut.key)
                try:
                    value = fut.result()
                except Exception as exc:  # KilledWorker, CommClosedError, ...
                    if attempts[i] >= self.max_attempts:
                        yield i, False, (f"task lost {attempts[i]} times on dask workers: "
                                         f"{type(exc).__name__}: {exc}")
                    else:
                        pending.append(i)
                else:
                    yield i, True, value
                fut.release()
                submit()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def executor_from_name(name, *, workers=None, scheduler=None, timeout: float = 10.0):
    """An executor from ``"serial"``, ``"processes"`` or ``"dask"`` (or pass one through)."""
    if isinstance(name, Serial | Processes | Dask):
        return name
    if name not in EXECUTORS:
        raise InvalidParameterError(
            f"executor={describe(name)} is not known: expected one of "
            + ", ".join(map(repr, EXECUTORS)) + " or an executor object")
    if scheduler is not None and name != "dask":
        raise InvalidParameterError(
            f"scheduler={scheduler!r} needs executor='dask', got executor={name!r}")
    if name == "serial":
        return Serial()
    if name == "processes":
        return Processes(workers=workers)
    return Dask(scheduler=scheduler, workers=workers, timeout=timeout)


def default_results_dir(db) -> Path:
    """Where Result files of a sweep go: ``<db folder>/<db stem>_results``."""
    p = Path(db)
    return p.parent / f"{p.stem}_results"
