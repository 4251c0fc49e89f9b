"""Where sweep cases run: in this process, in local child processes, or on dask.distributed.

An executor is a small frozen strategy with one method,
``results(batches, *, case_timeout)``: it pulls batches (lists of
``(key, scenario_dict, save_path or None)``) from the iterable as it has room
for them and yields lists of finished rows, one row per case (``status`` "ok"
or "failed"). Errors raised *by a case* are rows, not exceptions
(:func:`run_case`); so are crashes and timeouts wherever cases run in child
processes (:mod:`optform.sweep._isolate`). An executor raises only when it
cannot go on (:class:`SweepInterruptedError`, e.g. the dask scheduler died).

=================  ==============================  ====================================
executor           where a case runs               a case that segfaults / never ends
=================  ==============================  ====================================
``Serial()``       this process                    kills the sweep / blocks it; the
                                                   rerun runs it in a child process
                                                   (stored failed, with its signal /
                                                   at its timeout)
``Serial(True)``   one child process               stored failed with its signal / at
                                                   its timeout; the sweep goes on
``Processes``      ``workers`` child processes     the same
``Dask()``         a child of a dask worker        the same
``Dask(False)``    a dask worker                   the worker dies; after dask's
                                                   retries each case of the batch runs
                                                   alone, the culprit is stored failed
                                                   ("LostTask") / blocks
=================  ==============================  ====================================

dask is imported only when the dask executor is used.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from .._registry import Registry
from .._validation import check_bool, check_int, describe
from ..errors import InvalidParameterError, UnknownNameError
from ._errors import SweepInterruptedError
from ._isolate import START_METHODS, Supervisor, failed_row, run_isolated

__all__ = ["Serial", "Processes", "Dask", "executor_from_name", "run_batch", "run_case",
           "EXECUTORS", "SuspectBatch", "local_cluster", "MALLOC_VARIABLE"]

#: The executors by name (``"serial"``, ``"processes"``, ``"dask"``): each class declares
#: its ``name`` and builds itself from the sweep's options with ``from_options``
#: (:func:`executor_from_name`).
EXECUTORS = Registry("executor", key="executor")
#: Seconds between checks that the dask scheduler still answers.
DASK_POLL = 0.5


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
    """Run a batch ``[(key, scenario_dict, save_path or None), ...]`` in this process; one
    dict per case (:func:`run_case` plus ``key`` and ``finished_at``)."""
    out = []
    for key, scenario, save in batch:
        row = run_case(scenario, save)
        row["key"] = key
        row["finished_at"] = time.time()
        out.append(row)
    return out


class SuspectBatch(list):
    """A batch of cases that were running when a sweep process died: every executor
    runs it in a child process (it may be what killed that process)."""


def _check_workers(workers, what: str) -> int | None:
    if workers is None:
        return None
    try:
        return check_int("workers", workers, minimum=1)
    except InvalidParameterError:
        raise InvalidParameterError(
            f"workers={describe(workers)} is invalid for the {what} executor: expected an "
            "integer >= 1") from None


def _check_attempts(n) -> int:
    return check_int("max_attempts", n, minimum=1)


def _check_start_method(method, allowed=START_METHODS):
    import multiprocessing as mp

    avail = [m for m in allowed if m in mp.get_all_start_methods()]
    if method is not None and method not in avail:
        raise InvalidParameterError(
            f"start_method={describe(method)} is not available: expected one of "
            + ", ".join(map(repr, avail)))


# ------------------------------------------------------------------ serial
@EXECUTORS.register
@dataclass(frozen=True)
class Serial:
    """Run every case here, one after the other.

    Parameters
    ----------
    isolate : bool
        False (default): in this process, the fastest and the easiest to debug
        (``pdb``, profilers), but a case that crashes the interpreter ends the sweep
        and ``case_timeout`` cannot stop a case. The rerun then runs the cases that
        were running in a child process first; once one of them proves to crash or to
        hang, the rest of that run is isolated too, so it finishes. True: in one child
        process
        (:mod:`optform.sweep._isolate`): crashes and timeouts cost their case only.
    start_method, max_attempts
        As for :class:`Processes` (used when isolating).
    """

    isolate: bool = False
    start_method: str | None = None
    max_attempts: int = 2
    name = "serial"

    def __post_init__(self):
        check_bool("isolate", self.isolate)
        _check_start_method(self.start_method)
        _check_attempts(self.max_attempts)

    @classmethod
    def from_options(cls, *, workers=None, scheduler=None, timeout: float = 10.0,
                     isolate: bool | None = None) -> Serial:
        """The executor of ``executor="serial"`` (``workers`` and ``scheduler`` do not
        apply and are refused; ``timeout``, the dask scheduler's, is not used)."""
        _no_scheduler(scheduler, cls.name)
        if workers is not None and workers != 1:
            raise InvalidParameterError(
                f"workers={describe(workers)} is invalid for the serial executor, which runs "
                "one case at a time: expected executor='processes' or 'dask' (command line: "
                "--executor processes) to run cases in parallel")
        return cls(isolate=bool(isolate))

    @property
    def n_workers(self) -> int:
        return 1

    @property
    def in_process(self) -> bool:
        return not self.isolate

    def map(self, fn, items) -> Iterator[tuple[int, bool, object]]:
        """``fn(item)`` for every item, in this process: ``(index, ok, value or error
        text)`` in order. For work that is not a sweep case (certify's Monte Carlo)."""
        for k, item in enumerate(items):
            try:
                yield k, True, fn(item)
            except Exception as exc:  # noqa: BLE001 - a failed item is data
                yield k, False, f"{type(exc).__name__}: {exc}"

    def results(self, batches: Iterable[list], *, case_timeout=None) -> Iterator[list[dict]]:
        sup = Supervisor(1, start_method=self.start_method, case_timeout=case_timeout,
                         max_attempts=self.max_attempts)
        if self.isolate:
            yield from sup.run(batches)
            return
        watchdog = _Watchdog(case_timeout)
        try:
            yield from self._in_process(batches, sup, watchdog)
        finally:
            watchdog.close()

    def _in_process(self, batches, sup, watchdog):
        isolating = False
        for batch in batches:
            if isolating or isinstance(batch, SuspectBatch):
                for out in sup.run([batch]):
                    # a case left in flight by a dead sweep did crash or hang: this design
                    # has such cases, so the rest of the sweep runs in a child process
                    isolating = isolating or any(
                        (r.get("error") or "").startswith(("CaseCrashed", "CaseTimeout"))
                        for r in out)
                    yield out
                continue
            for task in batch:
                yield []  # before each case: the caller may commit what finished
                watchdog.start(task[0])
                rows = run_batch([task])
                watchdog.start(None)
                yield rows


class _Watchdog:
    """Says on stderr when a case running in this process outlives ``case_timeout``
    (it cannot be stopped from here) and what to do."""

    def __init__(self, case_timeout):
        self.timeout = case_timeout
        self.key, self.t0, self.warned = None, 0.0, None
        self._stop = threading.Event()
        self._thread = None
        if case_timeout is not None and math.isfinite(case_timeout):
            self._thread = threading.Thread(target=self._watch, daemon=True,
                                            name="optform-sweep-watchdog")
            self._thread.start()

    def start(self, key):
        self.key, self.t0 = key, time.monotonic()

    def _watch(self):
        while not self._stop.wait(min(1.0, self.timeout / 4)):
            key, t0 = self.key, self.t0
            if key is None or key == self.warned or time.monotonic() - t0 <= self.timeout:
                continue
            self.warned = key
            print(f"[sweep] case {key} has run {time.monotonic() - t0:.0f} s, past "
                  f"case_timeout={self.timeout:g} s, in this process, where it cannot be "
                  "stopped: interrupt the sweep (Ctrl-C) and run it again; the rerun runs "
                  "this case in a child process and stops it at its timeout (or use "
                  "--isolate / Serial(isolate=True))", file=sys.stderr, flush=True)

    def close(self):
        self._stop.set()


# ------------------------------------------------------------------ local processes
@EXECUTORS.register
@dataclass(frozen=True)
class Processes:
    """``workers`` local child processes, each running one case at a time.

    Every case runs in a child process, so a case that crashes (segfault, abort, the
    kernel's OOM killer) or outlives ``case_timeout`` costs only its own row (stored
    failed with the signal, or as timed out); see :mod:`optform.sweep._isolate`.

    Parameters
    ----------
    workers : int, optional
        Processes (default ``os.cpu_count()``).
    start_method : {"fork", "forkserver", "spawn"}, optional
        Default "fork" where available (children inherit the loaded, compiled engine).
    max_attempts : int
        A case whose process died is run again alone in a fresh process up to this
        many times in all, then stored failed with the way it died (2: a second death
        shows it was the case, not an outside kill).
    """

    workers: int | None = None
    start_method: str | None = None
    max_attempts: int = 2
    name = "processes"

    def __post_init__(self):
        _check_workers(self.workers, "processes")
        _check_attempts(self.max_attempts)
        _check_start_method(self.start_method)

    @classmethod
    def from_options(cls, *, workers=None, scheduler=None, timeout: float = 10.0,
                     isolate: bool | None = None) -> Processes:
        """The executor of ``executor="processes"`` (cases always run in child processes:
        ``isolate=False`` is refused, as is a scheduler)."""
        _no_scheduler(scheduler, cls.name)
        if isolate is False:
            raise InvalidParameterError(
                "isolate=False is invalid for the processes executor: its workers are the "
                "child processes cases run in; use executor='serial' to run them in this "
                "process")
        return cls(workers=workers)

    @property
    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    @property
    def in_process(self) -> bool:
        return False

    def map(self, fn, items) -> Iterator[tuple[int, bool, object]]:
        """``fn(item)`` for every item in ``n_workers`` processes (``fn`` and items
        picklable): ``(index, ok, value or error text)`` as they finish. For work that is
        not a sweep case (certify's Monte Carlo); a crashed worker fails its items."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx = multiprocessing.get_context(self.start_method) if self.start_method else None
        items = list(items)
        with ProcessPoolExecutor(max_workers=min(self.n_workers, max(len(items), 1)),
                                 mp_context=ctx) as pool:
            futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
            for fut in as_completed(futures):
                try:
                    yield futures[fut], True, fut.result()
                except Exception as exc:  # noqa: BLE001 - a failed item is data
                    yield futures[fut], False, f"{type(exc).__name__}: {exc}"

    def results(self, batches, *, case_timeout=None):
        sup = Supervisor(self.n_workers, start_method=self.start_method,
                         case_timeout=case_timeout, max_attempts=self.max_attempts)
        yield from sup.run(batches)


# ------------------------------------------------------------------ dask.distributed
#: glibc's variable that dask's nanny sets for every worker it spawns (its config
#: ``distributed.nanny.pre-spawn-environ``, default 65536) and writes into the spawning
#: process's own environment. Any value switches glibc's dynamic mmap threshold off, so
#: every large numpy array is mapped and unmapped afresh: measured here (200 cases run
#: serially in a plain process, benchmarks/README.md) 1.3x the time and 2.7x the minor
#: page faults of glibc's default. The LocalClusters optform starts leave it unset.
MALLOC_VARIABLE = "MALLOC_TRIM_THRESHOLD_"
#: the dask config that unsets it for workers a nanny spawns (also as the environment
#: variable ``DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON__MALLOC_TRIM_THRESHOLD_=None``
#: for ``dask worker`` processes started by hand)
WORKER_ENVIRON = {f"distributed.nanny.pre-spawn-environ.{MALLOC_VARIABLE}": None}


class _CallerEnvironment:
    """Restores ``os.environ`` as it was on entry: dask's nanny writes its
    ``pre-spawn-environ`` into the process that spawns the workers (ours)."""

    def __enter__(self):
        self.saved = dict(os.environ)
        return self

    def __exit__(self, *exc):
        for k in [k for k in os.environ if k not in self.saved]:
            del os.environ[k]
        for k, v in self.saved.items():
            if os.environ.get(k) != v:
                os.environ[k] = v
        return False


def _worker_malloc(client) -> list[str]:
    """The workers whose environment sets :data:`MALLOC_VARIABLE` (``"addr=value"``)."""
    try:
        got = client.run(lambda: os.environ.get(MALLOC_VARIABLE))
    except Exception:  # noqa: BLE001 - a worker that cannot answer is not ours to judge
        return []
    return [f"{w}={v}" for w, v in sorted(got.items()) if v is not None]


def local_cluster(workers: int | None = None, *, start_method: str | None = None):
    """A ``distributed.LocalCluster`` of single-threaded worker processes, started as the
    dask executor starts one: without :data:`MALLOC_VARIABLE` in the workers'
    environment, and with this process's environment left as it was (dask's nanny
    writes its ``pre-spawn-environ`` into it). For a warm cluster that several sweeps
    share: ``run(design, db, executor="dask", scheduler=cluster.scheduler_address)``;
    close it with ``cluster.close()`` (or use it as a context manager).

    Parameters
    ----------
    workers : int, optional
        Worker processes (default ``os.cpu_count()``).
    start_method : {"spawn", "forkserver", "fork"}, optional
        As for :class:`Dask`.
    """
    import warnings

    distributed = _import_distributed()
    import dask

    n = _check_workers(workers, "dask") or os.cpu_count() or 1
    if start_method is not None and start_method not in ("spawn", "forkserver", "fork"):
        raise InvalidParameterError(
            f"start_method={describe(start_method)} is invalid: expected 'spawn', "
            "'forkserver' or 'fork'")
    cfg = dict(WORKER_ENVIRON)
    if start_method is not None:
        cfg["distributed.worker.multiprocessing-method"] = start_method
    with warnings.catch_warnings(), dask.config.set(cfg), _CallerEnvironment():
        # the scheduler's HTTP port: any free one is fine
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        os.environ.pop(MALLOC_VARIABLE, None)  # the nanny prefers it to its config
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=40)
    closer = cluster.close

    def close(*args, **kwargs):
        # a nanny that restarted a worker meanwhile wrote its environment into ours again
        with _CallerEnvironment():
            return closer(*args, **kwargs)

    cluster.close = close
    return cluster


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(
            "the dask executor needs dask.distributed: pip install 'optform[dask]'") from exc
    return distributed


def dask_task(tasks: list, isolate: bool, case_timeout, max_attempts: int) -> list[dict]:
    """What a dask worker runs: a batch, in a child process of the worker if
    ``isolate`` (forked per task, so it never outlives the task)."""
    if isolate:
        return run_isolated(list(tasks), case_timeout=case_timeout, max_attempts=max_attempts)
    return run_batch(tasks)


@EXECUTORS.register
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
        Seconds to wait for the scheduler to answer, at the start and whenever the
        connection is lost during the sweep (s). A scheduler that dies mid-sweep stops
        it with :class:`SweepInterruptedError` within ``timeout + 0.5`` s of the
        client noticing (at once for a process that died: its socket closes);
        everything finished before is stored and a rerun resumes.
    isolate : bool
        Run each task's cases in a child process of the dask worker (default True),
        so a crash or a timeout costs only its case. With False, a crashing case
        kills its worker; once its batch is lost ``max_attempts`` times, each of the
        batch's cases runs alone (nothing else in flight, so a death is its own) and
        the culprit alone is stored failed ("LostTask"); timeouts do not apply.
    max_attempts : int
        A task lost with its worker more often than dask tolerates (``KilledWorker``)
        is resubmitted, up to this many times in all (then split, see ``isolate``);
        with ``isolate``, also the attempts of a crashing case.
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
    max_attempts: int = 2
    window: int | None = None
    start_method: str | None = None
    isolate: bool = True
    name = "dask"

    def __post_init__(self):
        _check_workers(self.workers, "dask")
        _check_attempts(self.max_attempts)
        check_bool("isolate", self.isolate)
        if self.window is not None:
            check_int("window", self.window, minimum=1)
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
                or not 0 < self.timeout < float("inf"):
            raise InvalidParameterError(
                f"timeout={describe(self.timeout)} is invalid: expected seconds > 0 (finite)")

    @classmethod
    def from_options(cls, *, workers=None, scheduler=None, timeout: float = 10.0,
                     isolate: bool | None = None) -> Dask:
        """The executor of ``executor="dask"`` (``isolate`` None: True)."""
        return cls(scheduler=scheduler, workers=workers, timeout=timeout,
                   isolate=True if isolate is None else isolate)

    @property
    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    @property
    def in_process(self) -> bool:
        return False

    def connect(self):
        """A ``(client, cluster or None)`` pair; raises a clear error if the scheduler
        does not answer within ``timeout``."""
        distributed = _import_distributed()
        if self.scheduler is None:
            cluster = local_cluster(self.n_workers, start_method=self.start_method)
            try:
                return distributed.Client(cluster, timeout=self.timeout), cluster
            except BaseException:
                cluster.close()
                raise
        t0 = time.monotonic()
        try:
            client = distributed.Client(self.scheduler, timeout=self.timeout)
            slow = _worker_malloc(client)
            if slow:
                print(f"[sweep] dask workers {', '.join(slow[:4])}{' ...' if len(slow) > 4 else ''}"
                      f" run with {MALLOC_VARIABLE} set (dask's default 65536): cases run "
                      "about 1.3x slower there; start the workers with "
                      "DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON__MALLOC_TRIM_THRESHOLD_=None "
                      "(benchmarks/README.md)", file=sys.stderr, flush=True)
        except (OSError, TimeoutError) as exc:
            raise InvalidParameterError(
                f"scheduler={self.scheduler!r} did not answer within {self.timeout:g} s "
                f"(waited {time.monotonic() - t0:.1f} s): expected a running dask scheduler "
                f"at that address ({type(exc).__name__}: {exc})") from None
        except (ValueError, TypeError) as exc:
            raise InvalidParameterError(
                f"scheduler={self.scheduler!r} is not a dask scheduler address ({exc}): "
                "expected an address like 'tcp://127.0.0.1:8786'") from None
        return client, None

    def map(self, fn, items) -> Iterator[tuple[int, bool, object]]:
        """``fn(item)`` for every item on the dask cluster: ``(index, ok, value or error
        text)`` as they finish. For work that is not a sweep case (certify's Monte
        Carlo)."""
        distributed = _import_distributed()
        client, cluster = self.connect()
        try:
            futures = client.map(fn, list(items), pure=False)
            index = {f.key: k for k, f in enumerate(futures)}
            for fut in distributed.as_completed(futures):
                try:
                    yield index[fut.key], True, fut.result()
                except Exception as exc:  # noqa: BLE001 - a failed item is data
                    yield index[fut.key], False, f"{type(exc).__name__}: {exc}"
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    def results(self, batches, *, case_timeout=None):
        distributed = _import_distributed()
        client, cluster = self.connect()
        source = iter(batches)
        try:
            if cluster is None:
                n = max(len(client.scheduler_info().get("workers", {})), 1)
            else:
                n = self.n_workers
            window = self.window or 8 * n
            futs: dict = {}  # future key -> [tasks, attempts, future, alone]
            retry: list = []  # (tasks, attempts) to submit before new batches
            # single cases of a batch lost too often: each runs with nothing else in
            # flight, so that a worker's death can only be its own doing
            quarantine: deque = deque()
            exhausted = False
            lost_since = None

            def submit(tasks, attempts, alone=False):
                isolate = self.isolate or isinstance(tasks, SuspectBatch)
                f = client.submit(dask_task, list(tasks), isolate, case_timeout,
                                  self.max_attempts, pure=False,
                                  key=f"optform-sweep-{os.getpid()}-{time.time_ns()}-"
                                  f"{len(futs)}")
                futs[f.key] = [tasks, attempts + 1, f, alone]

            def fill():
                nonlocal exhausted
                if quarantine:
                    if not futs:
                        submit(*quarantine.popleft(), alone=True)
                    return
                while len(futs) < window:
                    if retry:
                        submit(*retry.pop())
                        continue
                    if exhausted:
                        return
                    try:
                        tasks = next(source)
                    except StopIteration:
                        exhausted = True
                        return
                    if tasks:
                        submit(tasks, 0)

            fill()
            while futs:
                try:
                    distributed.wait([v[2] for v in futs.values()], timeout=DASK_POLL,
                                     return_when="FIRST_COMPLETED")
                except Exception:  # TimeoutError, or futures cancelled by a lost scheduler
                    pass
                if client.status != "running":
                    lost_since = lost_since or time.monotonic()
                    if time.monotonic() - lost_since > self.timeout:
                        where = self.scheduler or "of the LocalCluster"
                        raise SweepInterruptedError(
                            f"the dask scheduler {where} stopped answering (client "
                            f"{client.status!r} for more than {self.timeout:g} s): the sweep "
                            "stops; the cases finished before are stored, run the sweep again "
                            "to resume")
                    time.sleep(DASK_POLL)
                    yield []
                    continue
                lost_since = None
                out: list[dict] = []
                for k, (tasks, attempts, f, alone) in list(futs.items()):
                    status = f.status
                    if status == "finished":
                        del futs[k]
                        out.extend(f.result())
                        f.release()
                    elif status == "cancelled":  # the scheduler was lost and is back
                        del futs[k]
                        (quarantine.appendleft if alone else retry.append)((tasks, attempts - 1))
                    elif status in ("error", "lost"):
                        del futs[k]
                        exc = f.exception() if status == "error" else RuntimeError(status)
                        f.release()
                        if alone and attempts >= self.max_attempts:
                            out.append(failed_row(
                                tasks[0][0], f"LostTask: its dask worker died {attempts} times "
                                f"running this case alone ({type(exc).__name__}: {exc}); the "
                                "case probably crashes its process (run it with isolate=True "
                                "to learn the signal)"))
                        elif alone:
                            quarantine.appendleft((tasks, attempts))
                        elif attempts < self.max_attempts:
                            retry.append((tasks, attempts))
                        else:  # find the culprit: every case on its own, alone
                            cls = SuspectBatch if isinstance(tasks, SuspectBatch) else list
                            quarantine.extend((cls([t]), 0) for t in tasks)
                yield out  # also when empty: a heartbeat, so the caller can commit rows
                fill()
        finally:
            try:
                client.close(timeout=2)
            except Exception:
                pass
            if cluster is not None:
                cluster.close()


def _no_scheduler(scheduler, name: str) -> None:
    if scheduler is not None:
        raise InvalidParameterError(
            f"scheduler={scheduler!r} needs executor='dask', got executor={name!r}")


def executor_from_name(name, *, workers=None, scheduler=None, timeout: float = 10.0,
                       isolate: bool | None = None):
    """An executor from its name in :data:`EXECUTORS` (``"serial"``, ``"processes"``,
    ``"dask"``), or an executor object passed through.

    ``isolate`` (None: the executor's default) runs cases in child processes: False
    for serial by default, always for processes, True for dask by default.

    Raises
    ------
    UnknownNameError
        ``name`` is neither a registered name nor an executor object; the message lists
        the names.
    InvalidParameterError
        Options that contradict the executor (``scheduler`` without dask,
        ``isolate=False`` with processes, ``isolate`` beside an executor object).
    """
    if not isinstance(name, str) and hasattr(name, "results") and hasattr(name, "n_workers"):
        if isolate is not None:
            raise InvalidParameterError(
                "isolate= goes into the executor object when one is passed")
        return name
    try:
        cls = EXECUTORS.get(name)
    except UnknownNameError as exc:
        raise UnknownNameError(f"{exc}, or an executor object") from None
    if workers is not None:
        check_int("workers", workers, minimum=1)
    if isolate is not None:
        check_bool("isolate", isolate)
    return cls.from_options(workers=workers, scheduler=scheduler, timeout=timeout,
                            isolate=isolate)


def default_results_dir(db) -> Path:
    """Where Result files of a sweep go: ``<db folder>/<db stem>_results``."""
    p = Path(db)
    return p.parent / f"{p.stem}_results"
