"""``optform precompile``: compile everything the commands compile, for a whole installation.

numba compiles optform's event loops, certify's replay and the assignment solvers on
first use and caches the machine code (:mod:`optform._jit`). Whoever installs optform
for others (a shared or read-only environment) runs :func:`precompile_installation`
(``optform precompile``) once, as the owner of the installation: the code then sits
in the installation's own ``__pycache__`` folders, which every user reads even when
they are read-only, and no user waits for a compiler.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _jit
from .analysis import _counterexample, certify_trigger
from .assignment import (
    AUTO_SPARSE_MIN,
    METHODS,
    _auction,
    _bottleneck,
    _certify,
    _dense,
    _normalize,
    _sparse,
    assign,
    auction_assignment,
    distributed_auction,
    solve_lsap,
)
from .comm import TRIGGER_RULES, CommonPeriod, IndividualPeriods, PaperRule, PeriodicWithBreaks
from .formation import Formation, Sawtooth, diamond
from .graphs import path, ring
from .sim import Scenario
from .sim._kernel_triggered import CACHED_LOOPS
from .sim._precompile import (
    entry_points,
    estimate_seconds,
    loop_kind,
    run_in_workers,
    say_compiling,
    short_run,
    short_spec,
)

__all__ = ["precompile_installation", "installation_jobs", "PrecompileReport"]

_ASSIGNMENT_MODULES = (_auction, _bottleneck, _certify, _dense, _normalize, _sparse)


def _rule_models() -> list:
    """One rule per loop that numba caches (``CACHED_LOOPS``): every registered rule with
    its defaults, and the paper's rule as eq 49 too (a second kernel)."""
    rules, seen = [], set()
    for rule in [TRIGGER_RULES.create(name) for name in TRIGGER_RULES.names()] + [
            PaperRule(equation=49)]:
        if rule.kernel in CACHED_LOOPS and rule.kernel not in seen:
            seen.add(rule.kernel)
            rules.append(rule)
    return rules


def installation_jobs() -> list[tuple[str, object]]:
    """What :func:`precompile_installation` runs, as ``(kind, payload)``: a short
    scenario per built-in trigger rule and sampling timetable (2-D, a diamond on a
    sawtooth), a short :func:`~optform.analysis.certify_trigger` (its Monte Carlo
    replay and search) and every compiled assignment back end."""
    models = _rule_models() + [CommonPeriod(0.5), PeriodicWithBreaks(0.5, breaks=(0.5,)),
                               IndividualPeriods((0.5, 0.6, 0.7, 0.8))]
    rng = np.random.default_rng(0)
    jobs: list[tuple[str, object]] = []
    for m in models:
        sc = Scenario(topology=ring(4), formation=Formation(diamond(2.0), Sawtooth()),
                      initial=rng.uniform(-5, 5, (4, 2)), communication=m, horizon=1.0,
                      name="precompile")
        jobs.append(("scenario", short_spec(sc, 1.0)))
    jobs.append(("certify", "dfj"))
    jobs.append(("assignment", None))
    return jobs


def _assignment_job() -> None:
    """Every compiled assignment back end on small instances: the vehicle level with
    both costs and objectives on the dense and the sparse (point-based) paths, the
    methods of ``solve_lsap``, the plain and the distributed auction."""
    rng = np.random.default_rng(0)
    for n in (6, AUTO_SPARSE_MIN + 8):
        pos, slots = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
        for cost in ("euclidean", "sqeuclidean"):
            for objective in ("sum", "bottleneck"):
                assign(pos, slots, cost=cost, objective=objective)
    c = rng.random((6, 6))
    auction_assignment(c)
    for method in METHODS.names():
        if method != "lp":  # cvxpy, not numba
            solve_lsap(c, method=method)
    cycle = np.roll(np.eye(6), 1, axis=1) + np.roll(np.eye(6), -1, axis=1)
    distributed_auction(c, cycle)


def _job(job: tuple[str, object]) -> int:
    """Worker: run one job of :func:`installation_jobs`; the functions numba compiled."""
    kind, payload = job
    before = _jit.compiled_count()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind == "scenario":
            short_run(payload)
        elif kind == "certify":
            certify_trigger(path(4), rule=payload, trials=2, horizon=2.0, search_evals=4,
                            search_time=0.5, lmi=False, executor="serial")
        else:
            _assignment_job()
    return _jit.compiled_count() - before


def _entries(kind: str, payload) -> list:
    """The cached compiled functions a job enters (to ask the cache before running)."""
    if kind == "scenario":
        return entry_points(Scenario.from_dict(payload, source="precompile"))
    if kind == "certify":
        return [_counterexample._replay_kernel]  # noqa: SLF001
    return [f for mod in _ASSIGNMENT_MODULES for f in vars(mod).values()
            if hasattr(f, "_cache") and getattr(f, "targetoptions", {}).get("inline") != "always"]


def _kind(kind: str, payload) -> str:
    """The key of a job's cost in :data:`optform._jit.COMPILE_ESTIMATES`."""
    if kind == "scenario":
        return loop_kind(payload)
    return "optform.analysis._counterexample" if kind == "certify" else "optform.assignment"


def _missing(jobs: list) -> list:
    """The jobs whose compiled code no cache holds for this machine: a scenario or
    certify whose loop is not cached, the assignment job when none of its functions is
    (some serve branches the job does not take)."""
    out = []
    for k, p in jobs:
        cached = [_jit.is_cached(f) for f in _entries(k, p)]
        if not (any(cached) if k == "assignment" else all(cached)):
            out.append((k, p))
    return out


@dataclass(frozen=True)
class PrecompileReport:
    """What :func:`precompile_installation` did.

    Attributes
    ----------
    jobs : int
        Short runs made (one per trigger rule and timetable, certify, assignment).
    compiled : int
        Functions (type specialisations) numba compiled; 0 when the cache held all.
    failed : list of str
        Jobs that raised, with the error (their code compiles on first use instead).
    wall : float
        Wall time (s).
    cpu : float
        CPU time of the worker processes (s).
    workers : int
        Processes used.
    cache : dict
        Where the engine's loops are read from and written to
        (:func:`optform._jit.cache_report`).
    """

    jobs: int
    compiled: int
    failed: list = field(default_factory=list)
    wall: float = 0.0
    cpu: float = 0.0
    workers: int = 1
    cache: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The report as plain JSON-ready values."""
        return {"jobs": self.jobs, "compiled": self.compiled, "failed": list(self.failed),
                "wall_s": self.wall, "cpu_s": self.cpu, "workers": self.workers,
                "cache": self.cache}


def precompile_installation(workers: int | None = None) -> PrecompileReport:
    """Compile everything optform's commands compile into numba's cache, once.

    For whoever installs optform for others: run it (``optform precompile``) as the
    user who owns the installation, after installing; the compiled code then sits in
    the installation's own ``__pycache__`` folders, which every user reads even when
    the installation is read-only (:mod:`optform._jit`). Run as another user it fills
    the cache that user writes to (and says which). Safe to repeat: what is cached is
    loaded, not compiled again.

    Parameters
    ----------
    workers : int, optional
        Processes compiling at once (default: the CPU count).

    Returns
    -------
    PrecompileReport
    """
    jobs = installation_jobs()
    missing = _missing(jobs)
    if missing:
        say_compiling("the event loops of every trigger rule and timetable, certify's replay "
                      "and the assignment solvers",
                      estimate_seconds([_kind(k, p) for k, p in missing], workers),
                      workers, len(jobs))
    outcomes, wall, cpu = run_in_workers(_job, jobs, workers)
    compiled = sum(o for o in outcomes if not isinstance(o, BaseException))
    failed = [f"{kind}: {type(o).__name__}: {o}" for (kind, _), o in zip(jobs, outcomes,
                                                                         strict=True)
              if isinstance(o, BaseException)]
    n = min(workers or os.cpu_count() or 1, len(jobs))
    return PrecompileReport(jobs=len(jobs), compiled=compiled, failed=failed, wall=wall,
                            cpu=cpu, workers=n,
                            cache=_jit.cache_report(next(iter(CACHED_LOOPS.values()))))
