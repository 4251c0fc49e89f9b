"""Communication savings that hold: trigger rules against tuned schedules at equal error.

[P]'s promise for self-triggered surfacing is fewer surfacings for the same
formation precision. :func:`compare_schedules` measures it fairly:

1. every rule runs on the scenario (its own clamp; the rules of
   :mod:`optform.comm` surface at the path's known velocity breaks by default);
2. the error it reached is measured by an :class:`ErrorCriterion` (default: the
   time-mean and the peak of the formation error ``|x - x_f|`` after the transient,
   the peak including every turn of the path after it);
3. every baseline family (:class:`CommonPeriodFamily`, :class:`PeriodicWithBreaksFamily`,
   :class:`IndividualPeriodsFamily`) is tuned, *separately for each rule*, to the
   error that rule reached: the member with the fewest surfacings whose every
   criterion component is at most the rule's (a scan and a bisection,
   :class:`Tuning`). "At equal error" means exactly this: the tuned baseline is at
   least as precise as the rule on every component, and the next member with
   fewer surfacings that was tried is not;
4. every rule's verdict comes from :func:`optform.analysis.certify_trigger`
   (through :func:`_verdict`, the one place that reads a certificate); every
   baseline gets what optform's exact analysis says about the schedule (the
   common-period bound ``tau* = 2/(K lambda_max)`` of :func:`~optform.analysis.margins`,
   the monodromy test of :func:`~optform.analysis.periods_stability`), labelled as
   a fact about the schedule.

Surfacings are counted as in :class:`optform.Result`: every row of the events
table after the deployment, so a DFJ-type listener (``role = 1``) counts (under
[P]'s premise a listener must be at the surface too); broadcasts and listens are
reported separately.
"""

from __future__ import annotations

import inspect
import math
import time
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

from .._results import ResultRecord
from .._validation import check_bool, check_nonnegative, check_positive, describe
from ..errors import InvalidParameterError, OptformWarning

__all__ = ["compare_schedules", "ScheduleComparison", "SchemeRow", "ErrorCriterion",
           "FinalErrorCriterion", "Tuning", "scan_values", "select_tuned", "schedule_context",
           "rule_verdict",
           "CommonPeriodFamily", "PeriodicWithBreaksFamily", "IndividualPeriodsFamily",
           "default_rules", "default_baselines", "default_epsilon", "EPSILON_FRACTION",
           "SETTLE_FRACTION"]

#: dead band of :func:`default_rules`, as a fraction of the formation's radius
EPSILON_FRACTION = 0.01
#: default end of the transient of :class:`ErrorCriterion`, as a fraction of the horizon
SETTLE_FRACTION = 1.0 / 3.0
#: default ``sigma`` of :func:`default_rules` (the rules' own default)
DEFAULT_SIGMA = 0.5


# ====================================================================== the criterion
@dataclass(frozen=True)
class ErrorCriterion:
    """What "equal error" means: the components a baseline must match.

    The formation error is ``|e(t)| = |x(t) - x_f(t)|`` (Frobenius norm over vehicles
    and axes, m), evaluated exactly: on a uniform grid of ``rate`` points per second
    plus every kink of the piecewise-linear error (every surfacing and every velocity
    break of the path), so the peak is exact and the mean is a trapezoid rule on
    pieces where ``|e|`` is smooth.

    Components (both must be met):

    * ``mean``: time-average of ``|e|`` over ``[settle, T]``;
    * ``peak``: largest ``|e|`` over ``[settle, T]``, which includes the peak after
      every turn of the path after the transient (reported per turn as ``turn_peaks``).

    A value ``m`` meets a target ``v`` if ``m <= v (1 + rtol) + floor |e(0)|``: errors
    below ``floor |e(0)|`` are round-off and count as equal.

    Parameters
    ----------
    settle : float or None
        End of the transient (s); default ``SETTLE_FRACTION * horizon`` (20 s of the
        60 s demo).
    rate : float > 0
        Points per second of the uniform part of the evaluation grid.
    rtol : float >= 0
        Relative slack of a target (default 0: at least as precise).
    floor : float >= 0
        Round-off level, relative to ``|e(0)|`` (default 1e-9).
    tol : float > 0
        Reported convergence time: the first time after which ``|e| <= tol |e(0)|``
        for the rest of the run (not a criterion component).
    """

    settle: float | None = None
    rate: float = 20.0
    rtol: float = 0.0
    floor: float = 1e-9
    tol: float = 1e-3

    components = ("mean", "peak")

    def __post_init__(self):
        if self.settle is not None:
            object.__setattr__(self, "settle", check_nonnegative("settle", self.settle))
        object.__setattr__(self, "rate", check_positive("rate", self.rate))
        object.__setattr__(self, "rtol", check_nonnegative("rtol", self.rtol))
        object.__setattr__(self, "floor", check_nonnegative("floor", self.floor))
        object.__setattr__(self, "tol", check_positive("tol", self.tol))

    def settle_time(self, horizon: float) -> float:
        """The end of the transient for a run of length ``horizon`` (s)."""
        t = SETTLE_FRACTION * horizon if self.settle is None else self.settle
        if t >= horizon:
            raise InvalidParameterError(
                f"settle={t!r} is invalid for horizon={horizon!r}: expected settle < horizon "
                "(the criterion measures the error after the transient)")
        return float(t)

    def describe(self) -> str:
        s = "horizon/3" if self.settle is None else f"{self.settle:g} s"
        return (f"mean and peak of |x - x_f| over [settle, T] (settle = {s}); a baseline meets "
                f"a value v if it is <= v (1 + {self.rtol:g}) + {self.floor:g} |e(0)|")

    def to_dict(self) -> dict:
        return {"settle": self.settle, "rate": self.rate, "rtol": self.rtol,
                "floor": self.floor, "tol": self.tol, "components": list(self.components),
                "text": self.describe()}

    # ------------------------------------------------------------------ measuring
    def measure(self, result, formation, horizon: float, turns=()) -> dict:
        """The components and the report values of one run.

        Parameters
        ----------
        result : optform.Result
        formation : optform.formation.Formation
            The desired formation of the run (after any slot assignment).
        horizon : float
            ``T`` (s); a run stopped early (Zeno) is measured up to where it stopped.
        turns : (K,) array_like
            Velocity breaks of the path (s).

        Returns
        -------
        dict
            ``mean``, ``peak`` (m), ``turn_peaks`` (m, one per turn before the end),
            ``initial`` (``|e(0)|``), ``convergence_time`` (s or None), ``settle`` (s),
            ``end`` (s).
        """
        end = float(result.stats.get("horizon_reached") or horizon)
        settle = self.settle_time(horizon)
        turns = np.asarray(turns, dtype=float)
        ev = np.asarray(result.events.time, dtype=float)
        grid = np.linspace(0.0, end, max(int(math.ceil(end * self.rate)) + 1, 2))
        ts = np.union1d(grid, np.r_[ev[(ev > 0) & (ev < end)], turns[(turns > 0) & (turns < end)],
                                    min(settle, end)])
        err = np.sqrt(np.sum((result.positions_at(ts) - formation.positions(ts)) ** 2,
                             axis=(1, 2)))
        initial = float(err[0])
        after = ts >= settle
        if after.sum() >= 2:
            mean = float(np.trapezoid(err[after], ts[after]) / (ts[after][-1] - ts[after][0]))
            peak = float(err[after].max())
        else:  # the run stopped before the transient ended
            mean = peak = float("nan")
        peaks = []
        bounds = [b for b in turns if 0 < b < end]
        for k, b in enumerate(bounds):
            nxt = bounds[k + 1] if k + 1 < len(bounds) else end
            sel = (ts > b) & (ts <= nxt)
            peaks.append(float(err[sel].max()) if sel.any() else float("nan"))
        conv = None
        if initial == 0.0:
            conv = 0.0
        else:
            above = np.flatnonzero(~(err <= self.tol * initial))
            if above.size == 0:
                conv = 0.0
            elif above[-1] + 1 < ts.size:
                conv = float(ts[above[-1] + 1])
        return {"mean": mean, "peak": peak, "turn_peaks": peaks, "initial": initial,
                "convergence_time": conv, "settle": settle, "end": end}

    def meets(self, measured: dict, target: dict) -> bool:
        """Whether ``measured`` is at least as precise as ``target`` on every component."""
        slack = self.floor * float(target.get("initial") or 0.0)
        for c in self.components:
            m, v = measured[c], target[c]
            if not (math.isfinite(m) and math.isfinite(v)):
                return False
            if m > v * (1.0 + self.rtol) + slack:
                return False
        return True


@dataclass(frozen=True)
class FinalErrorCriterion:
    """Equal error read from a run's statistics alone (what a sweep stores per case).

    Components (both must be met):

    * ``final``: the error at the horizon, ``|e(T)|`` (``stats["final_error"]``, m);
    * ``settling``: the first time after which ``|e| <= 1e-3 |e(0)|`` for the rest of
      the run (``stats["convergence_time"]``, s; None if never). A baseline meets it if
      it settles no later than the target; a target that never settled constrains
      nothing.

    Weaker than :class:`ErrorCriterion` on moving formations, in the baselines' favour:
    an error bump after a turn counts only if it comes after the target settled and
    rises above ``1e-3 |e(0)|``, or if it lasts to the horizon.

    Parameters
    ----------
    rtol, floor : float >= 0
        As in :class:`ErrorCriterion`.
    """

    rtol: float = 0.0
    floor: float = 1e-9

    components = ("final", "settling")

    def __post_init__(self):
        object.__setattr__(self, "rtol", check_nonnegative("rtol", self.rtol))
        object.__setattr__(self, "floor", check_nonnegative("floor", self.floor))

    def settle_time(self, horizon: float) -> float:
        return 0.0

    def describe(self) -> str:
        return ("|e(T)| and the time after which |e| <= 1e-3 |e(0)| to the end (run "
                f"statistics); a baseline meets |e(T)| = v if it is <= v (1 + {self.rtol:g}) + "
                f"{self.floor:g} |e(0)| and settles no later")

    def to_dict(self) -> dict:
        return {"rtol": self.rtol, "floor": self.floor, "components": list(self.components),
                "text": self.describe()}

    def measure(self, result, formation=None, horizon=None, turns=()) -> dict:
        """The components of one run (reads ``result.stats`` only)."""
        return self.measure_stats(result.stats)

    @staticmethod
    def measure_stats(stats: dict) -> dict:
        """The components from a run's statistics (a :class:`optform.Result`'s ``stats``
        or a sweep record)."""
        conv = stats.get("convergence_time")
        return {"final": float(stats["final_error"]), "initial": float(stats["initial_error"]),
                "settling": None if conv is None else float(conv)}

    def meets(self, measured: dict, target: dict) -> bool:
        slack = self.floor * float(target.get("initial") or 0.0)
        m, v = measured["final"], target["final"]
        if not (math.isfinite(m) and math.isfinite(v)) or m > v * (1.0 + self.rtol) + slack:
            return False
        if target["settling"] is None:
            return True
        return measured["settling"] is not None and measured["settling"] <= target["settling"]


@dataclass(frozen=True)
class Tuning:
    """How a baseline family is tuned to a target: a scan, then a bisection.

    The family's range is scanned at ``grid`` geometrically spaced values (plus the
    family's own candidates, e.g. the periods that divide every break time); between
    the largest value that meets the target and the next scanned value that does not,
    ``steps`` geometric bisection steps follow. The tuned member is the one with the
    fewest surfacings among every value tried that meets the target. The scan is run
    once per family and shared by all the rules' targets.

    Parameters
    ----------
    grid : int >= 2
    steps : int >= 0
    """

    grid: int = 16
    steps: int = 8

    def __post_init__(self):
        for name, lo in (("grid", 2), ("steps", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise InvalidParameterError(
                    f"{name}={describe(v)} is invalid: expected an integer >= {lo}")

    def to_dict(self) -> dict:
        return {"grid": int(self.grid), "steps": int(self.steps)}


# ====================================================================== families
@dataclass(frozen=True, eq=False)
class _Context:
    """What every run and every family needs: the resolved scenario and its closed loop."""

    scenario: object
    loop: object
    tau_star: float
    turns: np.ndarray
    margins: object

    @property
    def horizon(self) -> float:
        return float(self.scenario.horizon)


def _plan_period(turns) -> float | None:
    """The largest period that divides every break time (None without breaks or if they
    are not commensurate)."""
    from ..comm import as_ticks

    turns = np.asarray(turns, dtype=float)
    if turns.size == 0:
        return None
    got = as_ticks(turns)
    if got is None:
        return None
    ticks, unit = got
    return float(np.gcd.reduce(ticks.astype(np.int64)) * unit)


@dataclass(frozen=True)
class CommonPeriodFamily:
    """Baseline: every vehicle surfaces every ``tau`` (:class:`optform.comm.CommonPeriod`),
    ``tau`` in ``[low tau*, high tau*]`` with ``tau* = 2/(K lambda_max)`` the exact
    stability bound. The scan also tries the periods ``P/m`` that divide every break
    time of the path (``P`` their common divisor), where a common period surfaces at
    every turn by construction."""

    low: float = 0.02
    high: float = 0.995

    label = "common period"
    unit = "s"

    def __post_init__(self):
        _check_range(self)

    def bounds(self, ctx) -> tuple[float, float]:
        return self.low * ctx.tau_star, self.high * ctx.tau_star

    def candidates(self, ctx) -> list[float]:
        base = _plan_period(ctx.turns)
        lo, hi = self.bounds(ctx)
        if base is None:
            return []
        m0 = max(1, math.ceil(base / hi))
        return [base / m for m in range(m0, m0 + 8) if lo <= base / m <= hi]

    def model(self, value, ctx):
        from ..comm import CommonPeriod

        return CommonPeriod(float(value))

    def parameter_text(self, value) -> str:
        return f"tau = {value:.4g} s"

    def fact(self, model, ctx) -> tuple[str, str, str]:
        m = ctx.margins
        exact = "exact" if m.real_spectrum else "exact for this spectrum"
        ok = model.period < m.max_sampling_period
        return ("STABLE" if ok else "UNSTABLE",
                "schedule fact: optform.analysis.margins",
                f"common period {model.period:.4g} s {'<' if ok else '>='} tau* = "
                f"{m.max_sampling_period:.4g} s = 2/(K lambda_max) ({exact}: the zero-order "
                "hold e_{k+1} = (I - tau K M) e_k)")


@dataclass(frozen=True)
class PeriodicWithBreaksFamily(CommonPeriodFamily):
    """Baseline: a common period that also surfaces at every velocity break of the path
    (:class:`optform.comm.PeriodicWithBreaks`): a schedule that uses the mission plan
    as much as a rule does (the rules surface at the breaks by default). Its scan tries
    the same periods as :class:`CommonPeriodFamily` (those that divide the break times are
    common periods of this family too)."""

    label = "common period + breaks"

    def model(self, value, ctx):
        from ..comm import PeriodicWithBreaks

        return PeriodicWithBreaks(float(value), breaks=tuple(ctx.turns.tolist()))

    def fact(self, model, ctx) -> tuple[str, str, str]:
        m = ctx.margins
        ok = model.period < m.max_sampling_period
        if ok and ctx.loop.symmetric:
            return ("STABLE", "schedule fact: optform.analysis.margins",
                    f"every interval s <= {model.period:.4g} s < tau* = "
                    f"{m.max_sampling_period:.4g} s and all vehicles update together, so each "
                    "update I - s K M is a contraction (M symmetric)")
        if not ok:
            return ("UNKNOWN", "schedule fact: optform.analysis.margins",
                    f"period {model.period:.4g} s >= tau* = {m.max_sampling_period:.4g} s: the "
                    "periodic part alone is unstable; the breaks may shorten some intervals")
        return ("UNKNOWN", "schedule fact: optform.analysis.margins",
                "M is not symmetric: no contraction argument")


@dataclass(frozen=True)
class IndividualPeriodsFamily:
    """Baseline: vehicle ``i`` surfaces every ``tau_i = s / (K M_ii)``
    (:class:`optform.comm.IndividualPeriods`, no offsets), one scale ``s`` in
    ``[low, high]`` for the fleet: a vehicle with more neighbours (larger ``M_ii``)
    surfaces more often, as the sufficient bound ``tau_i K M_ii < 1`` ([P] 1.1)
    suggests. ``s < 2`` is necessary (each vehicle's own update ``1 - s`` must
    contract). On a regular graph (equal ``M_ii``) this is the common period."""

    low: float = 0.02
    high: float = 1.99

    label = "individual periods"
    unit = ""

    def __post_init__(self):
        _check_range(self)

    def bounds(self, ctx) -> tuple[float, float]:
        return self.low, self.high

    def candidates(self, ctx) -> list[float]:
        """Scales at which every ``tau_i`` divides every break time (when the ``M_ii`` are
        commensurate): ``s = P K g / m`` with ``P`` the breaks' common divisor and ``g``
        that of the ``M_ii``, so that ``tau_i = P / (m M_ii / g)``."""
        from ..comm import as_ticks

        base = _plan_period(ctx.turns)
        got = as_ticks(ctx.loop.diag)
        if base is None or got is None:
            return []
        ticks, unit = got
        g = float(np.gcd.reduce(ticks.astype(np.int64)) * unit)
        top = base * ctx.scenario.gain * g
        lo, hi = self.bounds(ctx)
        m0 = max(1, math.ceil(top / hi))  # s may reach past stability: try more of them
        return [top / m for m in range(m0, m0 + 16) if lo <= top / m <= hi]

    def periods(self, value, ctx) -> np.ndarray:
        return float(value) / (ctx.scenario.gain * ctx.loop.diag)

    def model(self, value, ctx):
        from ..comm import IndividualPeriods

        return IndividualPeriods(tuple(self.periods(value, ctx).tolist()))

    def parameter_text(self, value) -> str:
        return f"s = {value:.4g} (tau_i = s/(K M_ii))"

    def fact(self, model, ctx) -> tuple[str, str, str]:
        from ._monodromy import periods_stability

        per = np.asarray(model.periods, dtype=float)
        if np.ptp(per) == 0.0:  # one period for all, no offsets: the common period
            from ..comm import CommonPeriod

            return CommonPeriodFamily.fact(self, CommonPeriod(float(per[0])), ctx)
        sc = ctx.scenario
        ps = periods_stability(sc.topology, list(model.periods), gain=sc.gain,
                               pinning=sc.pinning, law=sc.law, formation=sc.formation.points)
        if ps.exact:
            return ("STABLE" if ps.stable else "UNSTABLE",
                    "schedule fact: optform.analysis.periods_stability",
                    f"exact monodromy over the hyperperiod {ps.hyperperiod:.4g} s: spectral "
                    f"radius {ps.spectral_radius:.4g}")
        return ("STABLE" if ps.sufficient else "UNKNOWN",
                "schedule fact: optform.analysis.periods_stability",
                ("sufficient tau_i K M_ii < 1 holds for every vehicle (incommensurate periods: "
                 "no exact test)") if ps.sufficient else
                "incommensurate periods and tau_i K M_ii >= 1 for some vehicle: no test decides")


def _check_range(fam):
    lo = check_positive("low", fam.low)
    hi = check_positive("high", fam.high)
    if lo >= hi:
        raise InvalidParameterError(f"low={lo!r} >= high={hi!r}: expected low < high")


# ====================================================================== rules
def default_epsilon(scenario) -> float:
    """``EPSILON_FRACTION`` of the formation's radius (m): the largest distance of a
    slot from the slots' centroid (of the initial positions, for a formation of one
    point). 0.02 m for [P] Fig 16's diamond of radius 2 m."""
    pts = np.asarray(scenario.formation.points, dtype=float)
    radius = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    if radius == 0.0:
        x0 = np.asarray(scenario.initial, dtype=float)
        radius = float(np.max(np.linalg.norm(x0 - x0.mean(axis=0), axis=1)))
    return EPSILON_FRACTION * radius


def default_rules(scenario, epsilon: float | None = None, sigma: float = DEFAULT_SIGMA) -> dict:
    """DFJ, its dynamic variant, the hub rule and the z-drift rule, each without and with
    the dead band ``epsilon`` (default :func:`default_epsilon`), every one with its own
    default clamp (no ``tau_min``, no ``tau_max``, surfacing at the path's breaks: what
    their proofs assume)."""
    from ..comm import DFJ, DynamicDFJ, HubPromise, ZDrift

    eps = default_epsilon(scenario) if epsilon is None else check_positive("epsilon", epsilon)
    out = {}
    for cls in (DFJ, DynamicDFJ, HubPromise, ZDrift):
        out[cls.rule_name] = cls(sigma=sigma)
        out[f"{cls.rule_name} eps={eps:.3g}"] = cls(sigma=sigma, epsilon=eps)
    return out


def default_baselines(scenario) -> tuple:
    """Common period, common period + breaks (only if the path has breaks within the
    horizon) and individual periods."""
    turns = _turns(scenario)
    fams = [CommonPeriodFamily()]
    if turns.size:
        fams.append(PeriodicWithBreaksFamily())
    fams.append(IndividualPeriodsFamily())
    return tuple(fams)


def rule_label(rule) -> str:
    """A short label: the rule's name and the parameters that differ from its defaults."""
    default = type(rule)()
    parts = [rule.rule_name]
    for f in fields(rule):
        if f.name in ("clamp", "extrapolate"):
            continue
        val, ref = getattr(rule, f.name), getattr(default, f.name)
        if repr(val) != repr(ref):
            name = "eps" if f.name == "epsilon" else f.name
            parts.append(f"{name}={val:.3g}" if isinstance(val, float) else f"{name}={val}")
    c, d = rule.clamp, default.clamp
    for k in ("tau_min", "tau_max"):
        if repr(getattr(c, k)) != repr(getattr(d, k)):
            parts.append(f"{k}={getattr(c, k)}")
    if c.at_path_breaks != d.at_path_breaks:
        parts.append("breaks" if c.at_path_breaks else "no breaks")
    return " ".join(parts)


# ====================================================================== certificates
def _certify_kwargs(ctx, rule) -> tuple[dict, list]:
    """Keyword arguments of :func:`certify_trigger` for ``rule`` (the rule object itself,
    every parameter and its clamp included) on the scenario's closed loop; the second
    item lists parameters the certificate cannot see (none since certify_trigger takes
    rule objects; kept so that a row always says what its verdict is for)."""
    from ..formation import law_from_name

    sc = ctx.scenario
    pin = np.asarray(sc.pinning, dtype=float)
    law = sc.law
    try:
        law = law.name if type(law_from_name(law.name)) is type(law) else law
    except Exception:  # noqa: BLE001 - a user's own law: pass the object
        pass
    kw = {"rule": rule, "gain": float(sc.gain), "law": law,
          "pinning": float(pin[0]) if np.all(pin == pin[0]) else pin.tolist(),
          "dim": int(sc.formation.dim)}
    return kw, []


def _certifier():
    """:func:`optform.analysis.certify_trigger`, looked up where users (and tests) see it."""
    import importlib

    return importlib.import_module("optform.analysis").certify_trigger


class _Everything:
    def __contains__(self, key):
        return True


def _accepted():
    """The keyword arguments :func:`certify_trigger` takes (all, with ``**kwargs``)."""
    params = inspect.signature(_certifier()).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return _Everything()
    return params


def _certify(ctx, rule, options: dict, cache: dict) -> dict:
    kw, dropped = _certify_kwargs(ctx, rule)
    params = _accepted()
    kw.update({k: v for k, v in options.items() if k in params})
    key = repr(sorted((k, repr(v)) for k, v in kw.items()))  # rules are frozen dataclasses
    if key not in cache:
        cert = _certifier()(ctx.scenario.topology, **kw)
        cache[key] = cert
    cert = cache[key]
    verdict = str(cert.verdict)
    detail = []
    failed = [c["name"] for c in cert.conditions if c.get("holds") is False]
    if failed:
        detail.append("conditions not met: " + ", ".join(failed))
    if dropped:
        detail.append("certify_trigger takes no " + ", ".join(dropped)
                      + ": the verdict is for the rule without them")
    return {"verdict": verdict, "verdict_source": "certify_trigger",
            "verdict_detail": "; ".join(detail),
            "certified_as": {k: (v.describe() if k == "rule" and hasattr(v, "describe") else v)
                             for k, v in kw.items() if k not in options}}


def rule_verdict(scenario, rule, certify_options: dict | None = None) -> dict:
    """The verdict of :func:`certify_trigger` for ``rule`` on ``scenario``'s closed loop
    (topology, law, gain, pinning, dimension), through the adapter that
    :func:`compare_schedules` uses: ``verdict``, ``verdict_source``, ``verdict_detail`` (the
    rule parameters certify_trigger does not take), ``certified_as``."""
    ctx = scenario if isinstance(scenario, _Context) else schedule_context(scenario)
    return _certify(ctx, rule, dict(certify_options or {}), {})


# ====================================================================== the record
_FLOAT_FIELDS = ("parameter", "mean_error", "peak_error", "initial_error", "convergence_time",
                 "max_interval", "rule_over_baseline", "settle", "end")


@dataclass(frozen=True)
class SchemeRow:
    """One scheme of a comparison: a rule, or a baseline tuned to one rule's error.

    Attributes
    ----------
    label, kind : str
        ``kind`` is ``"rule"`` or ``"baseline"``.
    family : str
        The rule's name (``"dfj"``, ...) or the baseline family.
    model : dict
        The communication model (``describe()``).
    tuned_to : str or None
        The rule whose error a baseline was tuned to.
    parameter : float or None
        A baseline's tuned parameter (period in s, or the scale ``s``).
    surfacings, broadcasts, listens : int
        After the deployment; ``surfacings = broadcasts + listens``.
    surfacings_per_vehicle : tuple of int
    mean_error, peak_error, initial_error : float
        The criterion's components (m) and ``|e(0)|``.
    turn_peaks : tuple of float
        Peak of ``|e|`` after each turn (m).
    convergence_time : float or None
        First time after which ``|e| <= tol |e(0)|`` (s).
    max_interval : float
        Longest time a vehicle stayed down, including from its last surfacing to the
        horizon (s).
    meets : bool or None
        A baseline meets its rule's error (None for rules).
    rule_over_baseline : float or None
        Rule surfacings / baseline surfacings (< 1: the rule saves).
    verdict, verdict_source, verdict_detail : str
        Rules: the verdict of :func:`certify_trigger`; baselines: ``"STABLE"``,
        ``"UNSTABLE"`` or ``"UNKNOWN"``, a fact about the schedule.
    claim : str or None
        The rule's claim (``rule.guarantee().claim``).
    lyapunov_increases : int or None
        Exact V-increase count of the run (the engine's audit).
    zeno : bool
    evaluations : int
        Simulations the tuning used (baselines).
    bracket : tuple or None
        ``(largest value that meets, smallest larger value tried that does not)``.
    certified_as : dict or None
        The arguments :func:`certify_trigger` saw.
    settle, end : float
        The window of the error columns (s).
    criterion_values : dict
        The values of the comparison's criterion (the error columns are always those of
        :class:`ErrorCriterion`).
    """

    label: str
    kind: str
    family: str
    model: dict
    surfacings: int
    broadcasts: int
    listens: int
    surfacings_per_vehicle: tuple
    mean_error: float
    peak_error: float
    initial_error: float
    turn_peaks: tuple
    convergence_time: float | None
    max_interval: float
    verdict: str
    verdict_source: str
    verdict_detail: str = ""
    tuned_to: str | None = None
    parameter: float | None = None
    meets: bool | None = None
    rule_over_baseline: float | None = None
    claim: str | None = None
    lyapunov_increases: int | None = None
    zeno: bool = False
    evaluations: int = 0
    bracket: tuple | None = None
    certified_as: dict | None = None
    settle: float | None = None
    end: float | None = None
    criterion_values: dict | None = None

    def __post_init__(self):
        # the dictionaries in their JSON form (infinities as "inf"), as load() gives them back
        for name in ("model", "certified_as", "criterion_values"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _finite(_plain(v)))

    def to_dict(self) -> dict:
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return _finite(_plain(out))

    @classmethod
    def from_dict(cls, d: dict) -> SchemeRow:
        kw = {}
        for f in fields(cls):
            if f.name not in d:
                continue
            v = d[f.name]
            if f.name in _FLOAT_FIELDS and isinstance(v, str):
                v = float(v)
            if f.name in ("surfacings_per_vehicle", "turn_peaks", "bracket") and v is not None:
                v = tuple(float(x) if isinstance(x, str) else x for x in v)
            kw[f.name] = v
        return cls(**kw)


@dataclass(frozen=True)
class ScheduleComparison(ResultRecord):
    """Outcome of :func:`compare_schedules` (one row per scheme).

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``, ``save``/``load``; ``to_pandas``: one row per scheme); :meth:`table` is the
    text.

    Attributes
    ----------
    scenario : dict
        Name, vehicles, topology, law, gain, horizon, path breaks.
    criterion, tuning : dict
    rows : tuple of SchemeRow
        Rules first (in the order given), then the baselines tuned to each rule.
    lower_bound : dict
        ``N floor(T / tau*)``: no stable common period surfaces fewer times.
    wall_time_s : float
    results : dict
        ``label -> optform.Result`` of every row (not saved; empty after :meth:`load`).
    """

    scenario: dict
    criterion: dict
    tuning: dict
    rows: tuple
    lower_bound: dict
    wall_time_s: float = 0.0
    results: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ views
    def rule_rows(self) -> list[SchemeRow]:
        return [r for r in self.rows if r.kind == "rule"]

    def baselines_for(self, label: str) -> list[SchemeRow]:
        """The baselines tuned to rule ``label``."""
        return [r for r in self.rows if r.kind == "baseline" and r.tuned_to == label]

    def row(self, label: str) -> SchemeRow:
        for r in self.rows:
            if r.label == label:
                return r
        raise InvalidParameterError(
            f"label={label!r} is not a row: expected one of "
            + ", ".join(repr(r.label) for r in self.rows))

    def savings(self) -> list[dict]:
        """Per rule: its surfacings and, per baseline family, the tuned baseline's
        surfacings and ``baseline / rule`` (> 1: the rule needs fewer)."""
        out = []
        for r in self.rule_rows():
            d = {"rule": r.label, "verdict": r.verdict, "surfacings": r.surfacings,
                 "baselines": {}}
            best = None
            for b in self.baselines_for(r.label):
                if not b.meets:
                    d["baselines"][b.family] = {"surfacings": None, "factor": None,
                                                "meets": False}
                    continue
                f = b.surfacings / r.surfacings if r.surfacings else math.inf
                d["baselines"][b.family] = {"surfacings": b.surfacings, "factor": f,
                                            "parameter": b.parameter, "meets": True}
                if best is None or b.surfacings < best[1]:
                    best = (b.family, b.surfacings, f)
            d["best_baseline"] = None if best is None else {
                "family": best[0], "surfacings": best[1], "factor": best[2]}
            out.append(d)
        return out

    def headline(self, family: str = "common period") -> dict | None:
        """The CERTIFIED rule that saves most against the tuned ``family``: its label,
        surfacings, the baseline's and the factor ``baseline / rule``."""
        best = None
        for s in self.savings():
            b = s["baselines"].get(family)
            if s["verdict"] != "CERTIFIED" or not b or not b["meets"]:
                continue
            if best is None or b["factor"] > best["factor"]:
                best = {"rule": s["rule"], "surfacings": s["surfacings"],
                        "baseline": family, "baseline_surfacings": b["surfacings"],
                        "baseline_parameter": b["parameter"], "factor": b["factor"],
                        "best_baseline": s["best_baseline"]}
        return best

    # ------------------------------------------------------------------ protocol
    def _record(self) -> dict:
        return {"scenario": _plain(self.scenario), "criterion": _plain(self.criterion),
                "tuning": _plain(self.tuning), "rows": [r.to_dict() for r in self.rows],
                "lower_bound": _plain(self.lower_bound), "savings": self.savings(),
                "headline": self.headline(), "wall_time_s": float(self.wall_time_s)}

    @classmethod
    def _from_record(cls, record: dict, reader) -> ScheduleComparison:
        """Rebuild (without the Results), checking that the stored ``savings`` and
        ``headline`` follow from the stored rows."""
        from .._io import json_ready

        rows = []
        for k, r in enumerate(reader.field(record, "rows", list)):
            if not isinstance(r, dict):
                raise reader.error(f"data.rows[{k}] is {describe(r)}: expected an object")
            for key in ("label", "kind", "family", "verdict", "verdict_source"):
                reader.field(r, key, str, f"data.rows[{k}]")
            for key in ("surfacings", "broadcasts", "listens"):
                reader.field(r, key, int, f"data.rows[{k}]")
            rows.append(SchemeRow.from_dict(r))
        out = cls(scenario=reader.field(record, "scenario", dict),
                  criterion=reader.field(record, "criterion", dict),
                  tuning=reader.field(record, "tuning", dict), rows=tuple(rows),
                  lower_bound=reader.field(record, "lower_bound", dict),
                  wall_time_s=reader.field(record, "wall_time_s", float))
        for key, fresh in (("savings", out.savings()), ("headline", out.headline())):
            if json_ready(record.get(key)) != json_ready(fresh):
                raise reader.error(f"data.{key} does not follow from data.rows: the file was "
                                   "edited")
        return out

    def summary(self) -> dict:
        h = self.headline()
        return {"scenario": self.scenario.get("name"), "rules": len(self.rule_rows()),
                "baselines": sum(r.kind == "baseline" for r in self.rows),
                "certified_rules": sum(r.verdict == "CERTIFIED" for r in self.rule_rows()),
                "headline_rule": h["rule"] if h else None,
                "headline_surfacings": h["surfacings"] if h else None,
                "common_period_surfacings": h["baseline_surfacings"] if h else None,
                "factor_vs_common_period": h["factor"] if h else None,
                "lower_bound_common_period": self.lower_bound.get("surfacings"),
                "wall_time_s": self.wall_time_s}

    def _rows(self):
        """One row per scheme."""
        return [r.to_dict() for r in self.rows]

    def table(self) -> str:
        """The comparison as text: each rule, then the baselines tuned to its error."""
        lines = [_TABLE_HEAD, "-" * len(_TABLE_HEAD)]
        for r in self.rule_rows():
            lines.append(_table_line(r, r.label))
            for b in self.baselines_for(r.label):
                factor = (f"x{b.surfacings / max(r.surfacings, 1):.2f}" if b.meets
                          else "no member")
                lines.append(_table_line(b, f"  {b.family}", factor))
        notes = {}
        for r in self.rule_rows():
            if r.verdict_detail:
                notes.setdefault(r.verdict_detail, []).append(r.label)
        for text, labels in notes.items():
            lines.append(f"verdict of {', '.join(labels)}: {text}")
        lines.append(f"criterion: {self.criterion.get('text', '')}")
        lines.append("base/rule: surfacings of the baseline tuned to the rule's error, over the "
                     "rule's (> 1: the rule needs fewer); parameter: period (s) or scale s")
        return "\n".join(lines)

    def plot(self, ax=None, **kwargs):
        """Surfacings of each rule and of the baselines tuned to its error (log scale)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(8, 0.35 * len(self.rows) + 1.5))
        labels, values, colors = [], [], []
        palette = {"rule": "tab:blue"}
        fam_colors = ["tab:orange", "tab:green", "tab:red", "tab:purple"]
        fams = sorted({r.family for r in self.rows if r.kind == "baseline"})
        for k, f in enumerate(fams):
            palette[f] = fam_colors[k % len(fam_colors)]
        for r in self.rule_rows():
            labels.append(f"{r.label} [{r.verdict}]")
            values.append(max(r.surfacings, 1))
            colors.append(palette["rule"])
            for b in self.baselines_for(r.label):
                labels.append(f"   {b.family}" + ("" if b.meets else " (no member meets)"))
                values.append(max(b.surfacings, 1))
                colors.append(palette[b.family] if b.meets else "0.7")
        y = np.arange(len(values))[::-1]
        ax.barh(y, values, color=colors, **kwargs)
        ax.set_yticks(y)
        ax.set_yticklabels(labels, fontsize=7)
        ax.set_xscale("log")
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())  # no crowded minor labels
        ax.set_xlabel("surfacings after the deployment (all vehicles, listens included)")
        ax.set_ylabel("scheme (baselines tuned to the rule above them)")
        lb = self.lower_bound.get("surfacings")
        if lb:
            ax.axvline(lb, color="k", ls=":", lw=0.8,
                       label=f"N floor(T/tau*) = {lb}: fewest of any stable common period")
            ax.legend(fontsize=7, loc="lower right")
        return ax


def _fmt(v, spec=".3g"):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, spec)


_TABLE_HEAD = (f"{'scheme':<30}{'parameter':>10}{'surfacings':>11}{'(bc+li)':>12}"
               f"{'mean err':>10}{'peak err':>10}{'conv. s':>8}{'max int':>8}"
               f"{'base/rule':>10}  verdict")


def _table_line(r: SchemeRow, label: str, factor: str = "") -> str:
    bl = f"({r.broadcasts}+{r.listens})"
    verdict = r.verdict if r.kind == "rule" else f"{r.verdict} (schedule fact)"
    par = "" if r.parameter is None else f"{r.parameter:.4g}"
    return (f"{label[:30]:<30}{par:>10}{r.surfacings:>11}{bl:>12}{_fmt(r.mean_error):>10}"
            f"{_fmt(r.peak_error):>10}{_fmt(r.convergence_time, '.1f'):>8}"
            f"{_fmt(r.max_interval, '.2f'):>8}{factor:>10}  {verdict}")


def _plain(obj):
    from .._io import to_plain

    return to_plain(obj)


def _finite(obj):
    """NaN and infinities as the strings "nan", "inf", "-inf" (the CLI's JSON convention)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


# ====================================================================== the comparison
def _turns(scenario) -> np.ndarray:
    path = scenario.formation.path
    t = np.asarray(path.turn_times(scenario.horizon), dtype=float)
    return t[(t > 0) & (t <= scenario.horizon)]


def _run_stats(res, crit_values: dict) -> dict:
    ev = res.events
    iv = ev.interval[~np.isnan(ev.interval)]
    end = crit_values["end"]
    last = np.zeros(res.n)
    np.maximum.at(last, ev.vehicle, ev.time)
    tail = end - last
    return {"surfacings": int(res.stats["surfacings"]),
            "broadcasts": int(res.stats["broadcasts"]), "listens": int(res.stats["listens"]),
            "surfacings_per_vehicle": tuple(int(c) for c in res.stats["surfacings_per_vehicle"]),
            "mean_error": crit_values["mean"], "peak_error": crit_values["peak"],
            "initial_error": crit_values["initial"],
            "turn_peaks": tuple(crit_values["turn_peaks"]),
            "convergence_time": crit_values["convergence_time"],
            "max_interval": float(max(iv.max() if iv.size else 0.0, tail.max())),
            "lyapunov_increases": res.stats.get("lyapunov_increases"),
            "zeno": bool(res.stats.get("deadlock") is not None),
            "settle": crit_values["settle"], "end": end}


class _Runner:
    """Runs models on the resolved scenario, measures them, caches by model."""

    def __init__(self, ctx, criterion, keep: bool):
        self.ctx, self.criterion, self.keep = ctx, criterion, keep
        # the error columns of every row (the criterion's own values are kept beside)
        self.report = criterion if isinstance(criterion, ErrorCriterion) else ErrorCriterion()
        self.cache: dict = {}
        self.runs = 0

    def __call__(self, model, quiet: bool = False):
        from .. import simulate

        key = repr(model)
        if key not in self.cache:
            sc = self.ctx.scenario.replace(communication=model)
            with warnings.catch_warnings():
                if quiet:
                    warnings.simplefilter("ignore", OptformWarning)
                res = simulate(sc, progress=False)
            args = (res, self.ctx.scenario.formation, self.ctx.horizon, self.ctx.turns)
            report = self.report.measure(*args)
            vals = report if self.report is self.criterion else self.criterion.measure(*args)
            stats = _run_stats(res, report)
            stats["criterion_values"] = vals
            self.cache[key] = (vals, stats, res if self.keep else None)
            self.runs += 1
        return self.cache[key]


def scan_values(family, scenario, tuning: Tuning | None = None) -> list[float]:
    """The values a :class:`Tuning`'s scan tries for ``family`` on ``scenario`` (sorted):
    ``tuning.grid`` geometric values over the family's range and its candidates."""
    tuning = Tuning() if tuning is None else tuning
    ctx = scenario if isinstance(scenario, _Context) else schedule_context(scenario)
    lo, hi = family.bounds(ctx)
    return sorted(set(np.geomspace(lo, hi, tuning.grid).tolist()) | set(family.candidates(ctx)))


def select_tuned(tried: dict, target: dict, criterion) -> dict | None:
    """The tuned member among the values tried.

    Parameters
    ----------
    tried : dict value -> (measured, surfacings)
        Every value of the family tried, the criterion's values of its run and its
        surfacings (a failed run: ``measured = None``).
    target : dict
        The criterion's values of the rule's run.
    criterion : ErrorCriterion or FinalErrorCriterion

    Returns
    -------
    dict or None
        ``best`` (the value with the fewest surfacings that meets the target; the larger on
        a tie), ``surfacings``, ``bracket`` (the largest value that meets, the next larger
        value tried or None); None if no value meets.
    """
    def ok(v):
        m = tried[v][0]
        return m is not None and criterion.meets(m, target)

    feasible = [v for v in tried if ok(v)]
    if not feasible:
        return None
    v_ok = max(feasible)
    above = sorted(v for v in tried if v > v_ok)
    best = min(feasible, key=lambda v: (tried[v][1], -v))
    return {"best": best, "surfacings": tried[best][1],
            "bracket": (v_ok, above[0] if above else None)}


def _tune(fam, ctx, run, tuning, target, criterion, scanned: dict):
    """Tune ``fam`` to ``target``; ``scanned`` (value -> (vals, surfacings)) is shared by
    the targets."""
    if not scanned:
        for v in scan_values(fam, ctx, tuning):
            vals, stats, _ = run(fam.model(v, ctx), quiet=True)
            scanned[v] = (vals, stats["surfacings"])
    tried = dict(scanned)
    sel = select_tuned(tried, target, criterion)
    if sel is None:
        return None, tried, None
    a, b = sel["bracket"]
    if b is not None:
        for _ in range(tuning.steps):
            mid = math.sqrt(a * b)
            if mid in tried:
                break
            vals, stats, _ = run(fam.model(mid, ctx), quiet=True)
            tried[mid] = (vals, stats["surfacings"])
            if criterion.meets(vals, target):
                a = mid
            else:
                b = mid
        sel = select_tuned(tried, target, criterion)
    return sel["best"], tried, sel["bracket"]


def schedule_context(scenario) -> _Context:
    """The resolved scenario (slot assignment done, no vehicles), its closed loop, the
    exact common-period bound and the path's breaks: what the baseline families read."""
    from ..comm import LoopData
    from ._margins import margins

    base = scenario.resolved().replace(vehicles=None)
    mats = base.law.matrices(base.topology, base.formation.points, base.pinning)
    loop = LoopData(tuple(mats), base.gain)
    m = margins(base.topology, gain=base.gain, pinning=base.pinning, law=base.law,
                formation=base.formation.points)
    return _Context(scenario=base, loop=loop, tau_star=float(m.max_sampling_period),
                    turns=_turns(base), margins=m)


def compare_schedules(scenario, rules=None, baselines=None, criterion: ErrorCriterion | None = None,
                      tuning: Tuning | None = None, *, certify: bool = True,
                      certify_options: dict | None = None, keep_results: bool = True,
                      progress: bool = False) -> ScheduleComparison:
    """Run trigger rules and tuned schedules on one scenario and compare their surfacings
    at equal error (see the module docstring for what "equal" means).

    Parameters
    ----------
    scenario : optform.Scenario
        Any scenario with a sampled model or not (its ``communication`` is replaced);
        a slot assignment is done once, before every run. Vehicles (unicycles) are not
        simulated here.
    rules : dict label -> TriggerRule, sequence of TriggerRule, or None
        Default :func:`default_rules` (DFJ, DynamicDFJ, HubPromise, ZDrift, each with and
        without the dead band ``EPSILON_FRACTION`` of the formation's radius).
    baselines : sequence, optional
        Families (:class:`CommonPeriodFamily`, :class:`PeriodicWithBreaksFamily`,
        :class:`IndividualPeriodsFamily`, or any object with their methods), tuned to
        each rule; or fixed :class:`~optform.comm.SampledModel` objects, run as they are
        and checked against each rule's error. Default :func:`default_baselines`.
    criterion : ErrorCriterion, optional
        Default ``ErrorCriterion()``: mean and peak of ``|x - x_f|`` after ``T/3``.
    tuning : Tuning, optional
        Default ``Tuning()``: 16 scanned values and 8 bisection steps per target.
    certify : bool
        Ask :func:`certify_trigger` for every rule's verdict (else ``"not asked"``).
    certify_options : dict, optional
        Extra arguments of :func:`certify_trigger` (e.g. ``trials``, ``horizon``, ``rng``);
        arguments it does not take are left out.
    keep_results : bool
        Keep every run's :class:`optform.Result` in ``ScheduleComparison.results``.
    progress : bool
        One line per rule on stderr.

    Returns
    -------
    ScheduleComparison

    Raises
    ------
    InvalidParameterError
        A rule that is not a :class:`~optform.comm.TriggerRule`, an empty rule set, a
        baseline that is neither a family nor a sampled model.

    Examples
    --------
    Ring of 4 with every vehicle pinned, K = 0.5 (``tau* = 0.8 s``), 2-D, 12 s: over so
    short a run the transient dominates, and the tuned common period needs fewer
    surfacings than the dead-band rule:

    >>> import numpy as np, optform
    >>> from optform.comm import ZDrift
    >>> from optform.graphs import ring
    >>> sc = optform.Scenario(topology=ring(4), formation=np.zeros((4, 2)), gain=0.5,
    ...                       initial=[[3.0, 1.0], [-2.0, 0.5], [1.0, -3.0], [0.0, 2.0]],
    ...                       horizon=12.0)
    >>> cmp = compare_schedules(sc, rules={"zdrift": ZDrift(sigma=0.5, epsilon=0.05)},
    ...                         baselines=[CommonPeriodFamily()], certify=False)
    >>> rule, base = cmp.rows
    >>> base.meets and base.mean_error <= rule.mean_error and base.peak_error <= rule.peak_error
    True
    >>> rule.surfacings, base.surfacings, round(base.parameter, 3)
    (108, 72, 0.634)
    """
    from .. import Scenario
    from ..comm import SampledModel, TriggerRule

    for name, flag in (("certify", certify), ("keep_results", keep_results),
                       ("progress", progress)):
        check_bool(name, flag)
    t0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        raise InvalidParameterError(
            f"scenario={describe(scenario)} is invalid: expected an optform.Scenario")
    criterion = ErrorCriterion() if criterion is None else criterion
    tuning = Tuning() if tuning is None else tuning
    if not isinstance(criterion, ErrorCriterion | FinalErrorCriterion):
        raise InvalidParameterError(
            f"criterion={describe(criterion)} is invalid: expected an ErrorCriterion or a "
            "FinalErrorCriterion")
    if not isinstance(tuning, Tuning):
        raise InvalidParameterError(f"tuning={describe(tuning)} is invalid: expected a Tuning")
    base = scenario.resolved().replace(vehicles=None)
    criterion.settle_time(base.horizon)  # a settle time past the horizon fails here
    rules = default_rules(base) if rules is None else rules
    if not isinstance(rules, dict):
        rules = {rule_label(r) if isinstance(r, TriggerRule) else str(r): r for r in rules}
    if not rules:
        raise InvalidParameterError("rules is empty: expected at least one trigger rule")
    for label, r in rules.items():
        if not isinstance(r, TriggerRule):
            raise InvalidParameterError(
                f"rules[{label!r}]={describe(r)} is invalid: expected an optform.comm.TriggerRule")
    baselines = default_baselines(base) if baselines is None else tuple(baselines)
    for b in baselines:
        if not (isinstance(b, SampledModel) or all(
                hasattr(b, a) for a in ("bounds", "model", "candidates", "fact", "label"))):
            raise InvalidParameterError(
                f"baselines contains {describe(b)}: expected a baseline family "
                "(CommonPeriodFamily(), ...) or a sampled communication model")
    ctx = schedule_context(base)
    m = ctx.margins
    run = _Runner(ctx, criterion, keep_results)
    certify_options = dict(certify_options or {})
    cert_cache: dict = {}
    rows: list[SchemeRow] = []
    results: dict = {}
    scans: dict = {}
    rule_rows = []
    for label, rule in rules.items():
        vals, stats, res = run(rule)
        if certify:
            ver = _certify(ctx, rule, certify_options, cert_cache)
        else:
            ver = {"verdict": "not asked", "verdict_source": "certify=False",
                   "verdict_detail": "", "certified_as": None}
        row = SchemeRow(label=label, kind="rule", family=rule.rule_name, model=rule.describe(),
                        claim=rule.guarantee().claim, **stats, **ver)
        rule_rows.append((row, vals))
        results[label] = res
        if progress:
            import sys

            print(f"[compare] {label}: {row.surfacings} surfacings, {row.verdict}",
                  file=sys.stderr)
    rows.extend(r for r, _ in rule_rows)
    for row, target in rule_rows:
        if row.zeno or not all(math.isfinite(target[c]) for c in criterion.components
                               if target[c] is not None):
            continue  # a run stopped early has no error to tune to
        for fam in baselines:
            if isinstance(fam, SampledModel):
                vals, stats, res = run(fam)
                verdict = ("UNKNOWN", "schedule fact", "fixed baseline: not analysed")
                label = f"{fam.name} (fixed) vs {row.label}"
                rows.append(SchemeRow(
                    label=label, kind="baseline", family=fam.name, model=fam.describe(),
                    tuned_to=row.label, meets=criterion.meets(vals, target),
                    rule_over_baseline=row.surfacings / max(stats["surfacings"], 1),
                    verdict=verdict[0], verdict_source=verdict[1], verdict_detail=verdict[2],
                    evaluations=0, **{k: v for k, v in stats.items()
                                      if k not in ("lyapunov_increases", "zeno")}))
                results[label] = res
                continue
            scanned = scans.setdefault(id(fam), {})
            best, tried, bracket = _tune(fam, ctx, run, tuning, target, criterion, scanned)
            label = f"{fam.label} tuned to {row.label}"
            if best is None:
                v = min(tried)
                model = fam.model(v, ctx)
                vals, stats, res = run(model, quiet=True)
                fact = ("UNKNOWN", "schedule fact", "no member of the family meets the target")
                meets = False
            else:
                v = best
                model = fam.model(v, ctx)
                vals, stats, res = run(model, quiet=True)
                fact = fam.fact(model, ctx)
                meets = criterion.meets(vals, target)
            rows.append(SchemeRow(
                label=label, kind="baseline", family=fam.label, model=model.describe(),
                tuned_to=row.label, parameter=float(v), meets=meets,
                rule_over_baseline=row.surfacings / max(stats["surfacings"], 1),
                verdict=fact[0], verdict_source=fact[1], verdict_detail=fact[2],
                evaluations=len(tried), bracket=bracket,
                **{k: v for k, v in stats.items() if k not in ("lyapunov_increases", "zeno")}))
            results[label] = res
    n, horizon = base.n, float(base.horizon)
    tau_star = ctx.tau_star
    lower = {"surfacings": int(n * math.floor(horizon / tau_star * (1 + 1e-15))),
             "text": (f"a stable common period needs tau < tau* = {tau_star:.4g} s, so at least "
                      f"N floor(T / tau*) = {n} x {math.floor(horizon / tau_star)} surfacings")}
    info = {"name": base.name, "n": n, "dim": int(base.formation.dim),
            "topology": base.topology.name, "law": base.law.name, "gain": float(base.gain),
            "horizon": horizon, "path": type(base.formation.path).__name__,
            "breaks": ctx.turns.tolist(), "tau_star": tau_star,
            "lambda_max": float(m.lambda_max), "simulations": run.runs}
    return ScheduleComparison(
        scenario=info, criterion=criterion.to_dict(), tuning=tuning.to_dict(), rows=tuple(rows),
        lower_bound=lower, wall_time_s=time.perf_counter() - t0,
        results=results if keep_results else {})
