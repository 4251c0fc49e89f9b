"""Compile the engine's event loops in parallel, before a job that needs several.

Every built-in trigger rule has its own compiled event loop (the rule's kernel is
inlined into it), and numba compiles each on first use: about 13 s of CPU for a
rule's loop on the machine of ``benchmarks/README.md`` (``bench_coldstart.py
--profile``). numba keeps the machine code on disk (:mod:`optform._jit` says where), so
this is paid once per installation; :func:`precompile` pays it on several cores at
once, by running a short copy of each scenario in worker processes, which write the
cache that the calling process then loads. ``optform precompile``
(:mod:`optform._install`) does it for everything the commands compile.
"""

from __future__ import annotations

import os
import sys
import time
import warnings

from .. import _jit
from .._validation import check_int, check_positive
from ..comm import SampledModel, TriggerRule
from ._engine import simulate
from ._kernel import run_timetable
from ._kernel_triggered import CACHED_LOOPS
from ._scenario import Scenario

__all__ = ["precompile", "loops_cached", "entry_points", "short_run", "short_spec", "run_in_workers",
           "say_compiling", "loop_kind", "estimate_seconds"]


def entry_points(scenario) -> list:
    """The compiled functions a scenario's run enters from Python and that numba can
    cache (empty: nothing to compile ahead, e.g. a continuous model, or a user's rule,
    whose loop is compiled in every process)."""
    model = scenario.communication
    if isinstance(model, TriggerRule):
        loop = CACHED_LOOPS.get(model.kernel)
        return [] if loop is None else [loop]
    if isinstance(model, SampledModel) and model.fixed_schedule(
            scenario.n, min(float(scenario.horizon), 1.0)) is not None:
        return [run_timetable]
    return []


def loops_cached(scenarios=None) -> bool:
    """Whether numba's cache holds compiled event loops, for this machine, in a folder
    that this process reads (:mod:`optform._jit`: the installation's ``__pycache__``
    even when read-only, the user cache folder, the private temporary folder).

    Parameters
    ----------
    scenarios : iterable of Scenario, optional
        When given: whether the loop of every one of them is cached. Without: whether
        the loop of at least one built-in self-triggered rule is.

    Returns
    -------
    bool
    """
    if scenarios is None:
        return any(_jit.is_cached(loop) for loop in CACHED_LOOPS.values())
    return all(_jit.is_cached(f) for sc in scenarios for f in entry_points(sc))


def short_run(spec: dict) -> float:
    """Worker: simulate a short copy of a scenario (its kernels compile and are cached)."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        simulate(Scenario.from_dict(spec, source="precompile"), progress=False)
    return time.perf_counter() - t0


def short_spec(scenario, horizon: float) -> dict:
    """The scenario as a dict, shortened to ``horizon`` (s), 11 samples, no vehicles
    (the unicycles are not compiled by numba)."""
    d = scenario.to_dict()
    d["horizon"] = min(float(d.get("horizon", horizon)), check_positive("horizon", horizon))
    d["samples"] = 11
    d.pop("vehicles", None)
    return d


def run_in_workers(fn, payloads: list, workers: int | None):
    """``fn(payload)`` for each payload in worker processes (fork on Linux, else spawn;
    the workers do not repeat the compile notice).

    Returns
    -------
    outcomes : list
        ``fn``'s value, or the exception it raised, per payload.
    wall, cpu : float
        Wall time and the workers' CPU time (s; NaN without :mod:`resource`).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    n = check_int("workers", workers, minimum=1) if workers is not None else (os.cpu_count() or 1)
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    before = _children_cpu()
    t0 = time.perf_counter()
    outcomes = []
    said = _jit.silence_notice(True)
    try:
        with ProcessPoolExecutor(max_workers=min(n, len(payloads)),
                                 mp_context=multiprocessing.get_context(method)) as pool:
            for fut in [pool.submit(fn, p) for p in payloads]:
                try:
                    outcomes.append(fut.result())
                except Exception as exc:  # noqa: BLE001 - compiles in the caller later instead
                    outcomes.append(exc)
    finally:
        _jit.silence_notice(said)
    return outcomes, time.perf_counter() - t0, _children_cpu() - before


def _children_cpu() -> float:
    """User + system seconds of the finished child processes (NaN where the platform
    does not say: no :mod:`resource` module)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return float("nan")
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def say_compiling(what: str, seconds: float, workers: int | None, jobs: int) -> None:
    """The compile notice (:func:`optform._jit.compile_notice`) for ``jobs`` run in
    ``workers`` processes, naming where the engine's loops are cached."""
    n = min(workers or os.cpu_count() or 1, max(jobs, 1))
    probe = next(iter(CACHED_LOOPS.values()))
    _jit.compile_notice(what=f"{what} in {n} process{'es' if n > 1 else ''} at once",
                        seconds=seconds, cache=getattr(probe, "_cache", None))


def loop_kind(spec: dict) -> str:
    """The module whose loop a scenario (as a dict) runs: the key of its cost in
    :data:`optform._jit.COMPILE_ESTIMATES`."""
    rule = spec.get("communication", {}).get("model") == "self_triggered"
    return "optform.sim._kernel_triggered" if rule else "optform.sim._kernel"


def estimate_seconds(kinds: list[str], workers: int | None) -> float:
    """CPU seconds to compile the code of ``kinds`` (modules, one entry per job) in
    ``workers`` processes (:meth:`optform._jit.CompileCost.seconds`)."""
    n = workers or os.cpu_count() or 1
    return sum(_jit.estimate(k).seconds(kinds.count(k), n) for k in set(kinds))


def precompile(scenarios, *, workers: int | None = None, horizon: float = 1.0) -> float:
    """Compile (or load from numba's cache) the kernels ``scenarios`` need, in
    ``workers`` processes at once.

    Each scenario whose loop is not cached yet (:func:`loops_cached`) is run once,
    shortened to ``horizon`` seconds, in a worker process; the compiled code lands in
    numba's on-disk cache, from which the first :func:`optform.simulate` of the same
    kind in this process loads it. Give one scenario per communication model or rule
    class (parameters do not matter, the compiled loop depends on the class only).
    When something is compiled, one line on stderr says so first, with an estimate
    and where the cache goes.

    Parameters
    ----------
    scenarios : iterable of Scenario
    workers : int, optional
        Processes (default: the CPU count, at most the number of scenarios).
    horizon : float
        Seconds each short copy runs (s).

    Returns
    -------
    float
        Wall time (s).

    Notes
    -----
    A failure in a worker is not an error here: the scenario then compiles in this
    process when it first runs, as without :func:`precompile`.
    """
    t0 = time.perf_counter()
    check_positive("horizon", horizon)
    if workers is not None:
        check_int("workers", workers, minimum=1)
    specs = [short_spec(sc, horizon) for sc in scenarios if not loops_cached([sc])]
    if specs:
        kinds = [loop_kind(spec) for spec in specs]
        kinds += ["optform.assignment" for spec in specs if spec.get("assignment")]
        say_compiling(f"the event loops of {len(specs)} scenario(s)",
                      estimate_seconds(kinds, workers), workers, len(specs))
        run_in_workers(short_run, specs, workers)
    return time.perf_counter() - t0
