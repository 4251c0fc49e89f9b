"""Size limits, work estimates and numerical health of runs and analyses (issue 14).

Every limit of optform's guards is defined here, once. A run or an analysis whose
estimate exceeds a limit is refused *before* anything large is allocated, with a
:class:`~optform.errors.SizeLimitError` that names the estimate, the limit and the
override: ``allow_large=True`` on :func:`optform.simulate` and
:func:`optform.analysis.margins`, ``--allow-large`` on ``optform run`` and
``optform margins``.

==========================  ===========  =====================================================
constant                    value        what it bounds
==========================  ===========  =====================================================
``MEMORY_LIMIT``            4 GiB        estimated peak memory of the arrays one ``simulate``
                                         call allocates: ``SAMPLE_ARRAYS`` arrays of
                                         ``T x N x d`` float64 (samples) plus
                                         :func:`event_bytes` per surfacing (events table,
                                         timetable, sort). Fixed timetables (common and
                                         individual periods) are counted arithmetically
                                         before they are built; self-triggered rules, whose
                                         events are not known in advance, stop at the row
                                         that would exceed it (the events so far are kept
                                         on the error). Override: ``allow_large``.
``CONTINUOUS_WORK_LIMIT``   5e10 flop    the closed form of continuous communication
                                         (:meth:`ContinuousTrajectory.work`): its cost is
                                         proportional to ``samples`` (not to the horizon) for
                                         ``N <= 2000``; above, ``expm_multiply`` costs about
                                         ``6 K ||M||_1 horizon`` sparse products. Override:
                                         ``allow_large``.
``STATE_LIMIT``             1e100        ``|x|`` and ``|u|`` of any vehicle at any event or
                                         sample: beyond it a run stops with
                                         :class:`~optform.errors.NumericalError` (time and
                                         vehicle named). Below it every square the statistics
                                         take (``|x - x_f|``, ``V``) is finite. No override:
                                         rescale the units.
``MARGIN_CHECK_LIMIT``      500          vehicles up to which ``simulate`` computes the
                                         stability margin of its communication model before
                                         running (a dense eigen-solve) and warns with
                                         :class:`~optform.errors.MarginWarning`; above it the
                                         check is skipped and ``stats["margin_check"]`` says so.
``MARGIN_CHECK_WORK``       2e8 flop     the exact monodromy test of individual periods in
                                         that check (hyperperiod events x (2N)^3); above it
                                         only the sufficient bound is checked.
``EIGEN_LIMIT``             50,000       vehicles above which ``margins`` refuses the sparse
                                         (ARPACK) eigen-solve (minutes on 1-D-like graphs
                                         whose spectra cluster). Rings, paths, complete
                                         graphs, stars and grids have closed-form spectra
                                         (:func:`optform.graphs._spectrum.family_spectrum`)
                                         and are answered exactly at any N. Override:
                                         ``allow_large``.
``PLOT_VEHICLE_LIMIT``      50           vehicles drawn by the trajectory and timeline plots;
                                         above it an evenly spaced subsample is drawn and the
                                         figure says so.
``PROGRESS_EVENTS``         2**20        surfacings the compiled timetable kernel runs between
                                         two progress checks (progress lines every ~2 s).
``PROGRESS_RESULT_ENTRIES`` 2e7          float64 entries of a Result (3 sample arrays and the
                                         events table) above which ``optform run`` prints
                                         progress lines while it saves and draws (a 10^5
                                         vehicle run saved in ~14 s here).
==========================  ===========  =====================================================
"""

from __future__ import annotations

import math

import numpy as np

from .._limits import ALLOW_LARGE_HINT, MEMORY_LIMIT, human_bytes
from .._validation import check_limit
from ..errors import NumericalError

__all__ = ["MEMORY_LIMIT", "CONTINUOUS_WORK_LIMIT", "STATE_LIMIT", "MARGIN_CHECK_LIMIT",
           "MARGIN_CHECK_WORK", "EIGEN_LIMIT", "PLOT_VEHICLE_LIMIT", "PROGRESS_EVENTS",
           "PROGRESS_RESULT_ENTRIES",
           "SAMPLE_ARRAYS", "event_bytes", "estimate_events", "check_size", "max_rows",
           "check_initial_state", "first_unhealthy", "margin_check", "human_bytes",
           "ALLOW_LARGE_HINT"]

CONTINUOUS_WORK_LIMIT = 5e10
STATE_LIMIT = 1e100
MARGIN_CHECK_LIMIT = 500
MARGIN_CHECK_WORK = 2e8
EIGEN_LIMIT = 50_000
PLOT_VEHICLE_LIMIT = 50
PROGRESS_EVENTS = 1 << 20
PROGRESS_RESULT_ENTRIES = 20_000_000

#: float64 arrays of shape (T, N, d) alive at the peak of a simulate call (positions,
#: velocities, references, the error and two temporaries of the statistics; measured
#: with tracemalloc: 5.0-6.0)
SAMPLE_ARRAYS = 6

def event_bytes(dim: int, reference: bool = False) -> int:
    """Peak bytes per surfacing: measured with tracemalloc, 74 + 32 d for the compiled
    loops (events table, timetable, sort keys, the sorted copy of the exact trajectory),
    rounded up to ``80 + 48 d`` for the doubling buffers of the self-triggered loop;
    about 900 bytes for the Python reference loop (one small array per column and
    event)."""
    return (1000 + 48 * dim) if reference else (80 + 48 * dim)


def estimate_events(model, n: int, horizon: float) -> float | None:
    """Surfacings (deployment included) of a state-independent timetable, counted
    arithmetically before it is built: ``N (horizon / tau + 2)`` for a common period,
    ``N + sum_i ((horizon - phi_i) / tau_i + 1)`` for individual periods with offsets
    ``phi_i`` (upper bounds within 2N of the exact count); None for models whose events
    are not known in advance."""
    from ..comm import CommonPeriod, IndividualPeriods

    if isinstance(model, CommonPeriod):
        return float(n) * (math.floor(horizon / model.period) + 1.0) + n
    if isinstance(model, IndividualPeriods):
        per = np.asarray(model.periods, dtype=float)
        off = np.asarray(model.offsets, dtype=float)
        return float(np.sum(np.floor(np.maximum(horizon - off, 0.0) / per) + 1.0)) + n
    return None


_LIMIT_NAMES = {"memory": "MEMORY_LIMIT", "work": "CONTINUOUS_WORK_LIMIT",
                "vehicles": "EIGEN_LIMIT"}


def check_size(what: str, estimate: float, limit: float, unit: str, detail: str,
               allow_large: bool) -> None:
    """Raise :class:`SizeLimitError` when ``estimate > limit`` (unless ``allow_large``).

    ``what`` names the quantity ("memory", "work" or "vehicles"), ``unit`` its unit
    ("bytes", "flop", "vehicles"), ``detail`` says what was estimated and from which
    parameters."""
    check_limit(what, estimate, limit, unit, detail, allow_large,
                limit_name=_LIMIT_NAMES.get(what, "the limit"), where="optform.sim._guards")


def max_rows(dim: int, allow_large: bool, reference: bool = False) -> int:
    """Most events-table rows a run whose events are not known in advance may write."""
    if allow_large:
        return np.iinfo(np.int64).max // 4
    return int(MEMORY_LIMIT // event_bytes(dim, reference))


def check_initial_state(scenario) -> None:
    """Refuse initial or desired positions beyond :data:`STATE_LIMIT` (squares of them
    overflow): :class:`NumericalError` at ``t = 0`` naming the vehicle."""
    for label, arr in (("initial position", scenario.initial),
                       ("desired position x_f(0)", scenario.formation.positions(0.0))):
        arr = np.asarray(arr, dtype=float).reshape(scenario.n, -1)
        bad = ~(np.abs(arr) <= STATE_LIMIT).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise NumericalError(
                f"the {label} of vehicle {i} is {arr[i].tolist()} at t = 0: beyond "
                f"STATE_LIMIT = {STATE_LIMIT:g}, where the squares the run takes (|x - x_f|, "
                "V) overflow; rescale the units (the dynamics are linear)", time=0.0, vehicle=i)


def first_unhealthy(positions, velocities):
    """``(k, i)``: the first sample ``k`` and vehicle ``i`` whose position or velocity is
    non-finite or beyond :data:`STATE_LIMIT` (``(T, N, d)`` arrays), or None."""
    with np.errstate(invalid="ignore"):
        ok = (np.abs(positions) <= STATE_LIMIT) & (np.abs(velocities) <= STATE_LIMIT)
    ok = ok.all(axis=2)
    if ok.all():
        return None
    k = int(np.flatnonzero(~ok.all(axis=1))[0])
    return k, int(np.flatnonzero(~ok[k])[0])


def unhealthy_message(t: float, vehicle: int, position, velocity, where: str) -> str:
    """The message of a NumericalError found by an engine."""
    return (f"the state became non-finite or beyond STATE_LIMIT = {STATE_LIMIT:g} at t = "
            f"{t:.6g} s ({where}): vehicle {vehicle} has position {np.asarray(position).tolist()} "
            f"and velocity {np.asarray(velocity).tolist()}; the run diverges (check the gain "
            "and the periods against optform.analysis.margins); the error's .partial holds "
            "the run up to the failure, .events the events table up to it")


# ------------------------------------------------------------------ margins before a run
def margin_check(scenario, matrices, forms=None, spectra=None) -> tuple[list[str], str]:
    """The stability margins a scenario's communication model can be checked against,
    before it runs: ``(warnings, note)``.

    * continuous: ``e' = -K M e`` needs ``min Re lambda(M) > 0`` (zero mode excluded when
      unpinned); ``spectra`` (the eigenvalues the closed form computed anyway, per axis)
      decide it for free;
    * common period ``tau``: stable iff ``tau < tau* = min 2 Re(l) / (K |l|^2)``
      (``= 2 / (K lambda_max)`` for real spectra; :func:`optform.analysis.margins`): a
      period at or above it warns "unstable". For a real spectrum (``forms``, the law's
      symmetric forms) of a built-in law (positive semidefinite) a period below
      ``2 / (K g)``, ``g`` the Gershgorin bound of ``M`` (``lambda_max <= g``), is stable
      without an eigen-solve;
    * individual periods (extrapolated downloads): the sufficient ``tau_i K M_ii < 1``
      (:func:`optform.analysis.sufficient_periods`, ``O(N)``); where it fails, the exact
      hyperperiod monodromy test if its cost is below :data:`MARGIN_CHECK_WORK`
      ("unstable" when ``rho >= 1``), else "not certified" (the bound is sufficient,
      not necessary);
    * trigger rules and other models: not checked here (``optform certify``).

    Eigen-solves happen only where the cheap tests cannot decide, and are skipped above
    :data:`MARGIN_CHECK_LIMIT` vehicles (the note says so).
    """
    from ..comm import CommonPeriod, IndividualPeriods

    model = scenario.communication
    gain = scenario.gain
    where = (f"scenario {scenario.name!r} (law {scenario.law.name!r} on topology "
             f"{scenario.topology.name!r}, K = {gain:g})")
    if not (model.continuous or isinstance(model, CommonPeriod | IndividualPeriods)):
        return [], (f"not checked: {type(model).__name__} has no margin computed before the "
                    "run (self-triggered rules: optform certify)")
    if isinstance(model, IndividualPeriods):
        return _individual_check(scenario, model, matrices, where)
    if model.continuous and spectra is not None and all(w is not None for w in spectra):
        lmin = min(_nonzero_min(w, scenario) for w in spectra)
        if lmin == float("inf"):
            return [], "ok: continuous, no mode besides the consensus (zero) mode"
        if lmin > 0:
            return [], f"ok: continuous, convergence rate K lambda_min = {gain * lmin:.6g}/s"
        return [_unstable(where, lmin)], "warned: not stable"
    builtin = type(scenario.law).__module__ == "optform.formation._laws"
    if isinstance(model, CommonPeriod) and forms is not None and builtin:
        # a built-in law's symmetric form is positive semidefinite (and its zero mode, when
        # unpinned, is the excluded consensus): only lambda_max can break the margin
        g = max(float(abs(sp_csr(m)).sum(axis=1).max()) for m in matrices)
        if g == 0.0:  # M = 0 (one unpinned vehicle): nothing couples, no period can break it
            return [], "ok: M = 0 (no coupling), so no period can destabilise the loop"
        if model.period * gain * g < 2.0:
            return [], (f"ok: period {model.period:g} s < 2/(K g) = {2.0 / (gain * g):.6g} s "
                        f"<= tau* (g = {g:.6g}: Gershgorin bound of lambda_max)")
    m = _margins(scenario, matrices, forms)
    if isinstance(m, str):
        return [], m
    if not m.lambda_min > 0:
        return [_unstable(where, m.lambda_min)], "warned: not stable"
    if model.continuous:
        return [], f"ok: continuous, convergence rate K lambda_min = {m.convergence_rate:.6g}/s"
    tau, star = model.period, m.max_sampling_period
    if tau >= star:
        return [f"period = {tau:g} s is at or above tau* = {star:.6g} s, the largest stable "
                f"common period for {where} (tau* = min 2 Re(l)/(K |l|^2) = 2/(K lambda_max) "
                "for real spectra; optform.analysis.margins): e_{k+1} = (I - tau K M) e_k "
                "is unstable and the error will grow"], f"warned: period >= tau* = {star:.6g} s"
    return [], f"ok: period {tau:g} s < tau* = {star:.6g} s"


def sp_csr(m):
    import scipy.sparse as sp

    return sp.csr_array(m)


def _without_zero_mode(w, scenario) -> np.ndarray:
    """A spectrum with its zero (consensus) mode removed when nothing is pinned."""
    w = np.asarray(w)
    if not np.any(scenario.pinning > 0) and w.size:  # one vehicle: only the zero mode
        w = np.delete(w, int(np.argmin(np.abs(w))))
    return w


def _nonzero_min(w, scenario) -> float:
    """Smallest real part of a spectrum, the zero mode removed when nothing is pinned
    (``inf`` when no other mode is left: one unpinned vehicle, nothing to converge)."""
    w = _without_zero_mode(w, scenario)
    return float(np.min(np.real(w))) if w.size else float("inf")


def _unstable(where, lmin) -> str:
    return (f"the continuous closed loop e' = -K M e is not asymptotically stable for {where}: "
            f"min Re lambda(M) = {lmin:.3g} <= 0 (optform.analysis.margins); the error will "
            "not converge under any communication")


def _margins(scenario, matrices, forms=None):
    """``lambda_min``, ``convergence_rate`` and ``max_sampling_period`` (tau*) of the
    matrices the engine built, one dense eigen-solve per axis (the law is not called
    again), or a note why not. The formulas are those of
    :func:`optform.analysis.margins`: the zero mode is excluded when nothing is pinned,
    ``tau* = min 2 Re(l) / (K |l|^2)`` over the other modes
    (:func:`optform.analysis.sampling_period_limit`)."""
    from types import SimpleNamespace

    from ..analysis._margins import sampling_period_limit

    if scenario.n > MARGIN_CHECK_LIMIT:
        return (f"skipped: N = {scenario.n} > MARGIN_CHECK_LIMIT = {MARGIN_CHECK_LIMIT} (a "
                "dense eigen-solve; optform.analysis.margins gives the margins)")
    gain = float(scenario.gain)
    lmin, star = np.inf, np.inf
    for k, m in enumerate(matrices):
        if forms is not None:
            dense = sp_csr(forms[k][0]).toarray()
            w = np.linalg.eigvalsh(0.5 * (dense + dense.T)).astype(complex)
        else:
            w = np.linalg.eigvals(sp_csr(m).toarray())
        if not np.all(np.isfinite(w)):
            return "skipped: the spectrum is not finite"
        lmin = min(lmin, _nonzero_min(w, scenario))
        star = min(star, sampling_period_limit(_without_zero_mode(w, scenario), gain))
    return SimpleNamespace(lambda_min=lmin, convergence_rate=gain * lmin,
                           max_sampling_period=star)


class _Loop:
    """The part of a ClosedLoop that :func:`optform.analysis.sufficient_periods` reads,
    from the matrices the engine built."""

    def __init__(self, matrices):
        self._m = [sp_csr(m) for m in matrices]
        self.axes = len(self._m)

    def matrix(self, axis=0, sparse=True):
        return self._m[axis]


def _individual_check(scenario, model, matrices, where):
    from ..analysis._monodromy import periods_stability, sufficient_periods

    per = np.asarray(model.periods, dtype=float)
    if not getattr(model, "extrapolate", True):
        return [], ("not checked: individual periods with stale downloads (extrapolate=False) "
                    "have no margin here")
    ok = sufficient_periods(_Loop(matrices), per, scenario.gain)
    if ok.all():
        return [], "ok: tau_i K M_ii < 1 for every vehicle (sufficient)"
    n = scenario.n
    if n > MARGIN_CHECK_LIMIT:
        return [], (f"skipped: tau_i K M_ii < 1 fails for {int((~ok).sum())} vehicles and N = "
                    f"{n} > MARGIN_CHECK_LIMIT = {MARGIN_CHECK_LIMIT} (no exact test)")
    budget = int(MARGIN_CHECK_WORK // (2 * n) ** 3)
    ps = periods_stability(scenario.topology, per, model.offsets, gain=scenario.gain,
                           pinning=scenario.pinning, law=scenario.law,
                           formation=scenario.formation.points, max_events=max(budget, 1))
    bad = np.flatnonzero(~ok)
    names = ", ".join(str(int(i)) for i in bad[:8]) + (" ..." if bad.size > 8 else "")
    if ps.exact and ps.stable:
        return [], (f"ok: the sufficient tau_i K M_ii < 1 fails for vehicles {names} but the "
                    f"exact monodromy test gives rho = {ps.spectral_radius:.6g} < 1")
    if ps.exact:
        return [f"individual periods are unstable for {where}: the exact hyperperiod monodromy "
                f"test (optform.analysis.periods_stability) gives rho(Phi) = "
                f"{ps.spectral_radius:.6g} >= 1; the error will grow"], (
            f"warned: rho = {ps.spectral_radius:.6g} >= 1")
    why = "; ".join(x.removeprefix("no exact test: ") for x in ps.notes[1:]) or "too costly"
    return [f"individual periods are not certified stable for {where}: the sufficient bound "
            f"tau_i K M_ii < 1 fails for vehicles {names} (it allows K up to "
            f"{ps.sufficient_gain:.6g}) and the exact monodromy test was not possible ({why}); "
            "the bound is sufficient, not necessary: this does not mean unstable"], (
        "warned: not certified")
