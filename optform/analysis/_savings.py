"""Communication savings as fronts: every rule's (surfacings, error) trade-off against the
schedules' and the oracle's, under one information model.

[P]'s promise for self-triggered surfacing is fewer surfacings for the same
formation precision. One point per scheme cannot show it: a rule has parameters
(``sigma``, the dead band ``epsilon``, the promise factor ``kappa``) and a schedule a
period, and each traces a curve of surfacings against error. :func:`compare_schedules`
measures those curves and compares them where they overlap:

1. **Points.** Every rule family (:class:`RuleFamily`: a rule of
   :data:`optform.comm.TRIGGER_RULES` by name, over the documented grid
   :func:`default_grid`) runs once per grid point; every schedule family
   (:class:`CommonPeriodFamily`, :class:`IndividualPeriodsFamily`) runs over its periods
   (geometric over the stable range, refined where the error jumps), each period at
   :data:`PHASES` phase offsets; the oracle (the rule named ``"oracle"`` when one is
   registered: the same condition with exact knowledge of every neighbour, the limit)
   runs like a rule.
2. **Error.** One number per point (:class:`ErrorCriterion`): the peak of the formation
   error ``|x - x_f|`` (m, all vehicles) over ``[T/3, T]`` by default. For a schedule,
   the worst over its phases, so that no point rests on where its samples happen to
   fall against the turns of the path (see :data:`PHASES`); its surfacings are the
   fewest over the phases (in the schedule's favour).
3. **Fronts.** Per family, the points no other point dominates
   (:func:`~optform.analysis._fronts.pareto_front`): ``S(e)``, the fewest surfacings
   that reach an error ``<= e``. The rule fronts are built twice: from every point, and
   from the CERTIFIED points only. ``best schedule`` is the front of every schedule
   point pooled.
4. **Saving** at an error level ``e``: ``S_schedule(e) / S_rule(e)`` (> 1: the rule
   needs fewer), reported over the range of ``e`` both fronts cover, with its median
   (over ``log e``), its range, the part of the range where the rule's front is below,
   and its value at three named levels (:data:`LEVEL_FRACTIONS` of the formation's
   radius). Beside it, the price of not listening: ``S_rule(e) / S_oracle(e)``.
5. **Verdicts.** Every rule point's verdict comes from
   :func:`optform.analysis.certify_trigger` (cached per comparison by its arguments, or
   across comparisons with a shared ``verdicts`` dict); every schedule gets what
   optform's exact analysis says about it (``tau < tau* = 2/(K lambda_max)``, the
   monodromy test), labelled as a fact about the schedule.
6. **One information model** (:class:`InformationModel`) for every scheme of a
   comparison: vehicles hold their velocity between surfacings and every scheme
   surfaces at the path's turns (``"turns"``, the default), or nobody does
   (``"held"``), or each vehicle knows the plan and applies ``x_f'(t)`` itself
   (``"plan"``, so that turns need no surfacing). The comparison carries its model and
   its table says which.

Surfacings are counted as in :class:`optform.Result`: every row of the events table
after the deployment, so a listener (``role = 1``) counts (under [P]'s premise a
listener must be at the surface too).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import time
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

from .._results import ResultRecord
from .._validation import check_bool, check_int, check_nonnegative, check_positive, describe
from ..errors import InvalidParameterError, OptformError, OptformWarning
from ._fronts import Front, front_saving, pareto_front

__all__ = ["compare_schedules", "ScheduleComparison", "SchemeRow", "ErrorCriterion",
           "InformationModel", "RuleFamily", "CommonPeriodFamily", "IndividualPeriodsFamily",
           "Front", "pareto_front", "front_saving", "default_grid", "default_levels",
           "default_rule_families", "default_baselines", "default_epsilon", "rule_verdict",
           "schedule_context", "rule_label", "EPSILON_FRACTION", "SETTLE_FRACTION", "PHASES",
           "SIGMAS", "EPSILON_FACTORS", "KAPPAS", "LEVEL_FRACTIONS", "DEFAULT_RULES",
           "ORACLE"]

#: the dead band unit of :func:`default_grid`, as a fraction of the formation's radius
EPSILON_FRACTION = 0.01
#: default end of the transient of :class:`ErrorCriterion`, as a fraction of the horizon
SETTLE_FRACTION = 1.0 / 3.0
#: Phase offsets per schedule period: offsets ``k period / PHASES``, ``k = 0..PHASES-1``.
#: Why 8 is enough: the error a turn adds grows linearly with the delay from the turn to
#: the next surfacing, which the phase sets anywhere in ``[0, period)``; 8 evenly spaced
#: phases put one within ``period/8`` of the worst delay, so their worst is at least 7/8
#: of the supremum over all phases. Measured on ``optform demo``'s scenario against 64
#: phases (an independent sampled-data simulation, 15 periods from 0.3 s to 0.79 s): at
#: least 0.889 of it when nobody surfaces at the turns (one phase alone: 0.0006, i.e. a
#: single phase can miss the turn error entirely), at least 0.966 when everybody does;
#: 16 phases reach 0.952 and 0.966. On the fronts' log axis 7/8 is 0.06 of a decade.
PHASES = 8
#: the ``sigma`` values of :func:`default_grid`
SIGMAS = (0.3, 0.5, 0.7, 0.9)
#: the dead bands of :func:`default_grid`, in units of :func:`default_epsilon` (0: no
#: dead band): doublings from 1/64 to 4, so that a dead-band rule's front (its error is
#: about 1.5 epsilon) has a point every factor 2 in error down to where the rule without
#: a dead band is; a coarser grid leaves the front flat at the no-dead-band cost over the
#: gap and understates the rule
EPSILON_FACTORS = (0.0, 1 / 64, 1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0, 2.0, 4.0)
#: the promise factors ``kappa >= 1`` of :func:`default_grid` (rules that have one)
KAPPAS = (1.0, 2.0, 4.0)
#: the named error levels of :func:`default_levels`, as fractions of the formation's radius
LEVEL_FRACTIONS = (0.005, 0.01, 0.05)
#: the rule families of :func:`default_rule_families` (those registered)
DEFAULT_RULES = ("dfj", "dynamic_dfj", "hub", "zdrift", "promise")
#: the name of the oracle rule (the limit), used when it is registered
ORACLE = "oracle"


# ====================================================================== the criterion
@dataclass(frozen=True)
class ErrorCriterion:
    """The error of one run, the number a front is drawn against.

    The formation error is ``|e(t)| = |x(t) - x_f(t)|`` (Frobenius norm over vehicles and
    axes, m), evaluated exactly: on a uniform grid of ``rate`` points per second plus
    every kink of the piecewise-linear error (every surfacing and every velocity break of
    the path), so the peak is exact and the mean is a trapezoid rule on pieces where
    ``|e|`` is smooth.

    Parameters
    ----------
    statistic : {"peak", "mean"}
        What the fronts use: the largest ``|e|`` over ``[settle, T]`` (default: the
        precision the formation keeps after the transient, every turn included), or its
        time-average.
    settle : float or None
        End of the transient (s); default ``SETTLE_FRACTION * horizon``.
    rate : float > 0
        Points per second of the uniform part of the evaluation grid.
    floor : float >= 0
        Errors below ``floor |e(0)|`` are round-off: the front uses ``floor |e(0)|``
        (default 1e-9), so that a log axis stays finite.
    tol : float > 0
        Reported convergence time: the first time after which ``|e| <= tol |e(0)|``
        for the rest of the run (not used by the fronts).
    """

    statistic: str = "peak"
    settle: float | None = None
    rate: float = 20.0
    floor: float = 1e-9
    tol: float = 1e-3

    def __post_init__(self):
        if self.statistic not in ("peak", "mean"):
            raise InvalidParameterError(
                f"statistic={describe(self.statistic)} is invalid: expected 'peak' or 'mean'")
        if self.settle is not None:
            object.__setattr__(self, "settle", check_nonnegative("settle", self.settle))
        object.__setattr__(self, "rate", check_positive("rate", self.rate))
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

    def window_text(self) -> str:
        return "[T/3, T]" if self.settle is None else f"[{self.settle:g} s, T]"

    def describe(self) -> str:
        what = "peak" if self.statistic == "peak" else "time-mean"
        return (f"{what} of |x - x_f| (m, all vehicles and axes) over {self.window_text()}; "
                f"a schedule's is the worst over its {PHASES} phases")

    def to_dict(self) -> dict:
        return {"statistic": self.statistic, "settle": self.settle, "rate": self.rate,
                "floor": self.floor, "tol": self.tol, "phases": PHASES,
                "text": self.describe()}

    def value(self, measured: dict) -> float:
        """The front's error of a run measured by :meth:`measure` (m)."""
        v = measured[self.statistic]
        return max(v, self.floor * measured["initial"]) if math.isfinite(v) else v

    def measure(self, result, formation, horizon: float, turns=()) -> dict:
        """The error statistics of one run.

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
            ``mean``, ``peak`` (m; nan if the run stopped before ``settle``),
            ``turn_peaks`` (m, one per turn before the end), ``initial`` (``|e(0)|``),
            ``convergence_time`` (s or None), ``settle`` (s), ``end`` (s).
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


# ====================================================================== information model
#: the scenario option by which vehicles apply the plan's ``x_f'(t)`` themselves
_PLAN_OPTION = "plan_known"
_MODEL_TEXT = {
    "turns": "held velocity, every scheme surfaces at the path's turns",
    "held": "held velocity, no scheme surfaces at the turns",
    "plan": "plan known onboard (vehicles apply x_f'(t) themselves; turns need no surfacing)",
}


@dataclass(frozen=True)
class InformationModel:
    """What the vehicles know between surfacings, the same for every scheme of a
    comparison.

    Parameters
    ----------
    name : {"turns", "held", "plan"}
        ``"turns"`` (default): a vehicle holds its velocity (its correction and the
        feed-forward ``x_f'`` of its last surfacing) and every scheme surfaces at the
        velocity breaks of the path: the rules with ``Clamp(at_path_breaks=True)``, the
        schedules with the breaks added (:class:`optform.comm.PeriodicWithBreaks`).
        ``"held"``: held velocity and no surfacing at the turns ([P]'s plain premise;
        after a turn every vehicle drifts until its next surfacing). ``"plan"``: the
        path is known onboard, each vehicle applies ``x_f'(t)`` itself (the scenario
        option ``plan_known``), so that the error dynamics are those of a stationary
        formation and nobody surfaces at the turns. On a stationary formation the
        three coincide.

        Under ``"turns"`` and ``"plan"`` the error dynamics of a moving formation are
        exactly those of a stationary one (a surfacing at a turn is one more event), so
        :func:`certify_trigger`'s verdict for the closed loop is the verdict for the run;
        under ``"held"`` the turns disturb them and a CERTIFIED is reported UNKNOWN.
    """

    name: str = "turns"

    def __post_init__(self):
        if self.name not in _MODEL_TEXT:
            raise InvalidParameterError(
                f"information_model={describe(self.name)} is invalid: expected one of "
                + ", ".join(map(repr, _MODEL_TEXT)))

    @property
    def surface_at_turns(self) -> bool:
        return self.name == "turns"

    def text(self, turns) -> str:
        if len(turns) == 0:
            return "stationary formation: no turns, the information models coincide"
        at = ", ".join(f"{t:g}" for t in turns[:6]) + (", ..." if len(turns) > 6 else "")
        return f"{_MODEL_TEXT[self.name]} (turns at {at} s)"

    def apply(self, scenario):
        """The scenario under this model (``"plan"`` sets the scenario option)."""
        from .. import Scenario

        if self.name != "plan":
            return scenario
        if _PLAN_OPTION not in {f.name for f in fields(Scenario)}:
            raise InvalidParameterError(
                "information_model='plan' needs the scenario option plan_known (vehicles "
                "apply the plan's x_f'(t) themselves), which this optform.Scenario does not "
                "have: use 'turns' or 'held'")
        return scenario.replace(**{_PLAN_OPTION: True})

    def rule(self, rule):
        """``rule`` with the clamp's ``at_path_breaks`` this model says."""
        flag = self.surface_at_turns
        if rule.clamp.at_path_breaks == flag:
            return rule
        return dataclasses.replace(rule, clamp=dataclasses.replace(rule.clamp,
                                                                   at_path_breaks=flag))

    def to_dict(self, turns=()) -> dict:
        return {"name": self.name, "surface_at_turns": self.surface_at_turns,
                "plan_known": self.name == "plan", "text": self.text(list(turns))}


def _information_model(value) -> InformationModel:
    if isinstance(value, InformationModel):
        return value
    if isinstance(value, str):
        return InformationModel(value)
    raise InvalidParameterError(
        f"information_model={describe(value)} is invalid: expected 'turns', 'held', 'plan' "
        "or an InformationModel")


# ====================================================================== context
@dataclass(frozen=True, eq=False)
class _Context:
    """What every run and every family needs: the resolved scenario under the comparison's
    information model, its closed loop, the exact common-period bound, the path's breaks."""

    scenario: object
    loop: object
    tau_star: float
    turns: np.ndarray
    margins: object
    info: InformationModel

    @property
    def horizon(self) -> float:
        return float(self.scenario.horizon)

    @property
    def regular(self) -> bool:
        """Every vehicle has the same ``M_ii`` (individual periods are the common period)."""
        d = np.asarray(self.loop.diag, dtype=float)
        return bool(np.ptp(d) <= 1e-12 * max(float(np.max(np.abs(d))), 1.0))


def schedule_context(scenario, information_model="turns") -> _Context:
    """The resolved scenario (slot assignment done, no vehicles, the information model
    applied), its closed loop, the exact common-period bound and the path's breaks: what
    the families read."""
    from ..comm import LoopData
    from ._margins import margins

    info = _information_model(information_model)
    base = info.apply(scenario.resolved().replace(vehicles=None))
    mats = base.law.matrices(base.topology, base.formation.points, base.pinning)
    loop = LoopData(tuple(mats), base.gain)
    m = margins(base.topology, gain=base.gain, pinning=base.pinning, law=base.law,
                formation=base.formation.points)
    return _Context(scenario=base, loop=loop, tau_star=float(m.max_sampling_period),
                    turns=_turns(base), margins=m, info=info)


def _turns(scenario) -> np.ndarray:
    path = scenario.formation.path
    t = np.asarray(path.turn_times(scenario.horizon), dtype=float)
    return t[(t > 0) & (t <= scenario.horizon)]


# ====================================================================== schedule families
def _check_range(fam):
    lo = check_positive("low", fam.low)
    hi = check_positive("high", fam.high)
    if lo >= hi:
        raise InvalidParameterError(f"low={lo!r} >= high={hi!r}: expected low < high")
    check_int("count", fam.count, minimum=2)
    check_int("refine", fam.refine, minimum=0)
    if not (isinstance(fam.jump, int | float) and fam.jump > 1):
        raise InvalidParameterError(
            f"jump={describe(fam.jump)} is invalid: expected a ratio > 1")


@dataclass(frozen=True)
class _PeriodGrid:
    """How a schedule family's values are chosen: ``count`` geometric values over
    ``[low, high]`` (in the family's unit), then up to ``refine`` rounds that insert the
    geometric midpoint between neighbours whose errors differ by more than a factor
    ``jump`` (and whose values differ by more than 0.1 %): the front changes fastest
    where the error does, near the stability bound."""

    low: float
    high: float
    count: int = 24
    refine: int = 8
    jump: float = 2.0

    def __post_init__(self):
        _check_range(self)

    def grid_dict(self) -> dict:
        return {"low": self.low, "high": self.high, "count": self.count,
                "refine": self.refine, "jump": self.jump}


@dataclass(frozen=True)
class CommonPeriodFamily(_PeriodGrid):
    """Schedule: every vehicle surfaces together every ``tau``, ``tau`` in
    ``[low tau*, high tau*]`` with ``tau* = 2/(K lambda_max)`` the exact stability bound;
    at each phase offset ``phi`` (:data:`PHASES`) it surfaces at ``phi + k tau``. Under
    the ``"turns"`` information model it also surfaces at every turn of the path
    (:class:`optform.comm.PeriodicWithBreaks`), else it is
    :class:`optform.comm.CommonPeriod`."""

    low: float = 0.02
    high: float = 0.995

    unit = "s"

    def label(self, ctx) -> str:
        return "common period + turns" if _with_turns(ctx) else "common period"

    def bounds(self, ctx) -> tuple[float, float]:
        return self.low * ctx.tau_star, self.high * ctx.tau_star

    def available(self, ctx) -> str | None:
        """None, or why the family is left out of this comparison."""
        return None

    def model(self, value, phase: float, ctx):
        """The schedule at ``value`` (s) and phase ``phase`` (a fraction of the period)."""
        from ..comm import CommonPeriod, PeriodicWithBreaks

        tau = float(value)
        off = float(phase) * tau
        if _with_turns(ctx):
            return PeriodicWithBreaks(tau, breaks=tuple(ctx.turns.tolist()), offset=off)
        return CommonPeriod(tau, offset=off)

    def parameter_text(self, value) -> str:
        return f"tau={value:.4g} s"

    def fact(self, model, ctx) -> tuple[str, str, str]:
        m = ctx.margins
        ok = model.period < m.max_sampling_period
        if not ok:
            return ("UNSTABLE" if not _with_turns(ctx) else "UNKNOWN",
                    "schedule fact: optform.analysis.margins",
                    f"period {model.period:.4g} s >= tau* = {m.max_sampling_period:.4g} s")
        if ctx.loop.symmetric:
            return ("STABLE", "schedule fact: optform.analysis.margins",
                    f"every interval <= {model.period:.4g} s < tau* = "
                    f"{m.max_sampling_period:.4g} s = 2/(K lambda_max) and all vehicles update "
                    "together, so each update I - s K M is a contraction (M symmetric)")
        if not _with_turns(ctx) and model.offset == 0.0:
            return ("STABLE", "schedule fact: optform.analysis.margins",
                    f"common period {model.period:.4g} s < tau* = {m.max_sampling_period:.4g} "
                    "s (exact for this spectrum: e_{k+1} = (I - tau K M) e_k)")
        return ("UNKNOWN", "schedule fact: optform.analysis.margins",
                "M is not symmetric and the intervals are not all equal: no contraction "
                "argument")


def _with_turns(ctx) -> bool:
    return ctx.info.surface_at_turns and ctx.turns.size > 0


@dataclass(frozen=True)
class IndividualPeriodsFamily(_PeriodGrid):
    """Schedule: vehicle ``i`` surfaces every ``tau_i = s / (K M_ii)``
    (:class:`optform.comm.IndividualPeriods`), one scale ``s`` in ``[low, high]`` for the
    fleet, at the offsets ``phi tau_i`` (``phi`` the phase fraction, :data:`PHASES`): a
    vehicle with more neighbours surfaces more often, as the sufficient bound
    ``tau_i K M_ii < 1`` ([P] 1.1) suggests. ``s < 2`` is necessary. Left out where it
    is the common period (every ``M_ii`` equal) and under the ``"turns"`` model on a
    moving formation (these periods do not surface at the turns)."""

    low: float = 0.02
    high: float = 1.99

    unit = ""

    def label(self, ctx) -> str:
        return "individual periods"

    def bounds(self, ctx) -> tuple[float, float]:
        return self.low, self.high

    def available(self, ctx) -> str | None:
        if ctx.regular:
            return ("individual periods: every M_ii is equal, so tau_i = s/(K M_ii) is the "
                    "common period")
        if _with_turns(ctx):
            return ("individual periods: they do not surface at the turns, which the "
                    "information model 'turns' requires of every scheme")
        return None

    def periods(self, value, ctx) -> np.ndarray:
        return float(value) / (ctx.scenario.gain * np.asarray(ctx.loop.diag, dtype=float))

    def model(self, value, phase: float, ctx):
        from ..comm import IndividualPeriods

        per = self.periods(value, ctx)
        return IndividualPeriods(tuple(per.tolist()), offsets=tuple((float(phase) * per).tolist()))

    def parameter_text(self, value) -> str:
        return f"s={value:.4g} (tau_i = s/(K M_ii))"

    def fact(self, model, ctx) -> tuple[str, str, str]:
        from ._monodromy import periods_stability

        sc = ctx.scenario
        if any(o > 0 for o in model.offsets):
            return ("UNKNOWN", "schedule fact: optform.analysis.periods_stability",
                    "offsets: the monodromy test is for aligned periods (phase 0 is "
                    "reported on the phase-0 row)")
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


def default_baselines(scenario=None) -> tuple:
    """The schedule families: common period and individual periods (each leaves itself
    out where it does not apply, saying why)."""
    return (CommonPeriodFamily(), IndividualPeriodsFamily())


# ====================================================================== rule families
def default_epsilon(scenario) -> float:
    """``EPSILON_FRACTION`` of the formation's radius (m): the largest distance of a
    slot from the slots' centroid (of the initial positions, for a formation of one
    point). 0.02 m for [P] Fig 16's diamond of radius 2 m."""
    return EPSILON_FRACTION * _radius(scenario)


def _radius(scenario) -> float:
    pts = np.asarray(scenario.formation.points, dtype=float)
    radius = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    if radius == 0.0:
        x0 = np.asarray(scenario.initial, dtype=float)
        radius = float(np.max(np.linalg.norm(x0 - x0.mean(axis=0), axis=1)))
    return radius


def default_grid(scenario) -> dict:
    """The documented parameter grid of every rule family: ``sigma`` in :data:`SIGMAS`,
    ``epsilon`` in :data:`EPSILON_FACTORS` times :func:`default_epsilon` (m; 0 is no
    dead band), ``kappa`` in :data:`KAPPAS`. A rule uses the entries it has a parameter
    for (DFJ: sigma and epsilon; the promise rule: all three)."""
    eps = default_epsilon(scenario)
    return {"sigma": SIGMAS, "epsilon": tuple(f * eps for f in EPSILON_FACTORS),
            "kappa": KAPPAS}


def default_levels(scenario) -> dict:
    """The three named error levels: :data:`LEVEL_FRACTIONS` of the formation's radius
    ``R`` (m), named ``"0.5 % R"``, ``"1 % R"``, ``"5 % R"``."""
    r = _radius(scenario)
    return {f"{100 * f:g} % R": f * r for f in LEVEL_FRACTIONS}


@dataclass(frozen=True)
class RuleFamily:
    """One trigger rule over a grid of its parameters.

    Parameters
    ----------
    rule : str
        A name of :data:`optform.comm.TRIGGER_RULES` (``"hub"``, ``"zdrift"``, ...).
    grid : dict name -> sequence, optional
        Values per parameter (default :func:`default_grid`); entries the rule has no
        parameter for are ignored, so one grid serves every rule.
    fixed : dict, optional
        Other parameters, the same at every point (as :func:`optform.comm.trigger_rule`
        takes them; the clamp's ``at_path_breaks`` is the comparison's information model).
    label : str, optional
        The family's name in the comparison (default: ``rule``).
    """

    rule: str
    grid: dict | None = None
    fixed: dict = field(default_factory=dict)
    label: str | None = None

    def __post_init__(self):
        from ..comm import TRIGGER_RULES

        TRIGGER_RULES.get(self.rule, where="rule")  # an unknown name fails here
        if self.grid is not None and not isinstance(self.grid, dict):
            raise InvalidParameterError(
                f"grid={describe(self.grid)} is invalid: expected a dict name -> values")
        if not isinstance(self.fixed, dict):
            raise InvalidParameterError(
                f"fixed={describe(self.fixed)} is invalid: expected a dict of parameters")
        if "at_path_breaks" in self.fixed:
            raise InvalidParameterError(
                "fixed['at_path_breaks'] is set by the comparison's information model: leave "
                "it out")

    @property
    def name(self) -> str:
        return self.label or self.rule

    def rule_class(self):
        from ..comm import TRIGGER_RULES

        return TRIGGER_RULES.get(self.rule, where="rule")

    def used_grid(self, scenario) -> dict:
        """The grid entries this rule has a parameter for."""
        grid = default_grid(scenario) if self.grid is None else self.grid
        names = set(self.rule_class().__dataclass_fields__)
        out = {}
        for k, vals in grid.items():
            if k not in names or k in self.fixed:
                continue
            vals = tuple(vals) if np.ndim(vals) else (vals,)
            if not vals:
                raise InvalidParameterError(f"grid[{k!r}] is empty: expected values")
            out[k] = vals
        return out

    def points(self, ctx) -> list[tuple[dict, object]]:
        """``(parameters, rule)`` at every grid point, the information model applied."""
        import itertools

        from ..comm import trigger_rule

        grid = self.used_grid(ctx.scenario)
        keys = list(grid)
        out = []
        for combo in itertools.product(*(grid[k] for k in keys)):
            params = {k: float(v) if isinstance(v, int | float | np.floating) else v
                      for k, v in zip(keys, combo, strict=True)}
            rule = trigger_rule(self.rule, **params, **self.fixed,
                                at_path_breaks=ctx.info.surface_at_turns)
            out.append((params, rule))
        return out


class _Single:
    """A rule object given as it is: a family of one point."""

    def __init__(self, label, rule):
        self.name, self.rule_obj = label, rule

    def points(self, ctx):
        return [({}, ctx.info.rule(self.rule_obj))]


def default_rule_families() -> tuple:
    """:data:`DEFAULT_RULES` that are registered in :data:`optform.comm.TRIGGER_RULES`,
    each over :func:`default_grid`."""
    from ..comm import TRIGGER_RULES

    return tuple(RuleFamily(name) for name in DEFAULT_RULES if name in TRIGGER_RULES)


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
    return " ".join(parts)


# ====================================================================== certificates
def _certify_kwargs(ctx, rule) -> dict:
    """Keyword arguments of :func:`certify_trigger` for ``rule`` (the rule object itself,
    every parameter and its clamp included) on the scenario's closed loop."""
    from ..formation import law_from_name

    sc = ctx.scenario
    pin = np.asarray(sc.pinning, dtype=float)
    law = sc.law
    try:
        law = law.name if type(law_from_name(law.name)) is type(law) else law
    except Exception:  # noqa: BLE001 - a user's own law: pass the object
        pass
    return {"rule": rule, "gain": float(sc.gain), "law": law,
            "pinning": float(pin[0]) if np.all(pin == pin[0]) else pin.tolist(),
            "dim": int(sc.formation.dim)}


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


def _verdict_key(ctx, kw) -> str:
    """The cache key of one certificate: every argument certify_trigger sees (rules are
    frozen dataclasses: their repr is their value) and the topology's edges."""
    a = ctx.scenario.topology.adjacency
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    edges = [(int(i), int(j), float(a[i, j])) for i, j in np.argwhere(a != 0)]
    return repr((a.shape[0], edges, sorted((k, repr(v)) for k, v in kw.items())))


def _verdict_of(cert) -> dict:
    """What a comparison keeps of a certificate (small and picklable)."""
    failed = [c["name"] for c in cert.conditions if c.get("holds") is False]
    out = {"verdict": str(cert.verdict),
           "detail": ("conditions not met: " + ", ".join(failed)) if failed else ""}
    parts = getattr(cert, "parts", None)
    if isinstance(parts, dict):
        out["parts"] = {k: (v.get("verdict") if isinstance(v, dict) else str(v))
                        for k, v in parts.items()}
    return out


def _certify_task(item):
    """Run one certificate (executor task): ``(topology, kwargs) -> verdict dict``."""
    topology, kw = item
    return _verdict_of(_certifier()(topology, **kw))


def _verdict_row(kw, verdict: dict, options: dict) -> dict:
    return {"verdict": verdict["verdict"], "verdict_source": "certify_trigger",
            "verdict_detail": verdict["detail"],
            "certified_as": {k: (v.describe() if k == "rule" and hasattr(v, "describe") else v)
                             for k, v in kw.items() if k not in options}}


def _certify_all(ctx, rules, options: dict, cache: dict, executor) -> list[dict]:
    """The verdict of every rule (certify_trigger, once per distinct argument set)."""
    params = _accepted()
    kws = []
    for rule in rules:
        kw = _certify_kwargs(ctx, rule)
        kw.update({k: v for k, v in options.items() if k in params})
        kws.append(kw)
    keys = [_verdict_key(ctx, kw) for kw in kws]
    todo = {}
    for key, kw in zip(keys, kws, strict=True):
        if key not in cache and key not in todo:
            todo[key] = kw
    items = [(ctx.scenario.topology, kw) for kw in todo.values()]
    for key, (_, ok, value) in zip(todo, _map(executor, _certify_task, items), strict=True):
        # a rule certify_trigger refuses (an error of its own) gets no proof: UNKNOWN
        cache[key] = value if ok else {"verdict": "UNKNOWN",
                                       "detail": f"certify_trigger refused: {value}"}
    return [_verdict_row(kw, cache[key], options) for key, kw in zip(keys, kws, strict=True)]


def _uncovered(v: dict) -> dict:
    """A verdict under held velocity on a path with turns that nobody surfaces at:
    certify_trigger certifies the error dynamics of a stationary formation (exact under
    the models "turns" and "plan"); here every turn disturbs them, which no certificate
    covers, so a CERTIFIED becomes UNKNOWN, saying why."""
    if v["verdict"] != "CERTIFIED":
        return v
    why = ("certify_trigger CERTIFIED the stationary error dynamics; under held velocity "
           "without surfacing at the turns each turn disturbs them, which it does not cover")
    return {**v, "verdict": "UNKNOWN",
            "verdict_detail": "; ".join(x for x in (v["verdict_detail"], why) if x)}


def rule_verdict(scenario, rule, certify_options: dict | None = None,
                 information_model="turns") -> dict:
    """The verdict of :func:`certify_trigger` for ``rule`` on ``scenario``'s closed loop
    (topology, law, gain, pinning, dimension), through the adapter that
    :func:`compare_schedules` uses: ``verdict``, ``verdict_source``, ``verdict_detail``,
    ``certified_as``."""
    ctx = scenario if isinstance(scenario, _Context) else schedule_context(
        scenario, information_model)
    return _certify_all(ctx, [rule], dict(certify_options or {}), {}, None)[0]


# ====================================================================== running
def _map(executor, fn, items):
    """``(index, ok, value)`` of ``fn(item)`` for every item, in order."""
    items = list(items)
    if not items:
        return []
    if executor is None:
        out = []
        for k, item in enumerate(items):
            try:
                out.append((k, True, fn(item)))
            except (OptformError, ArithmeticError) as exc:
                out.append((k, False, f"{type(exc).__name__}: {exc}"))
        return out
    # a task per chunk, a few per worker: one run takes milliseconds, so sending the
    # scenario with every run would cost more than the run
    import functools

    size = max(1, math.ceil(len(items) / (4 * max(int(executor.n_workers), 1))))
    chunks = [items[k:k + size] for k in range(0, len(items), size)]
    out: list = [None] * len(items)
    for c, ok, value in executor.map(functools.partial(_chunk, fn), chunks):
        for j in range(len(chunks[c])):
            out[c * size + j] = (c * size + j, *value[j]) if ok else (c * size + j, False, value)
    return out


def _chunk(fn, items) -> list:
    """``(ok, value)`` of ``fn(item)`` for each item (an executor task)."""
    out = []
    for item in items:
        try:
            out.append((True, fn(item)))
        except (OptformError, ArithmeticError) as exc:
            out.append((False, f"{type(exc).__name__}: {exc}"))
    return out


def _run_stats(res, vals: dict) -> dict:
    ev = res.events
    iv = ev.interval[~np.isnan(ev.interval)]
    end = vals["end"]
    last = np.zeros(res.n)
    np.maximum.at(last, ev.vehicle, ev.time)
    tail = end - last
    return {"surfacings": int(res.stats["surfacings"]),
            "broadcasts": int(res.stats["broadcasts"]), "listens": int(res.stats["listens"]),
            "surfacings_per_vehicle": tuple(int(c) for c in res.stats["surfacings_per_vehicle"]),
            "mean_error": vals["mean"], "peak_error": vals["peak"],
            "initial_error": vals["initial"], "turn_peaks": tuple(vals["turn_peaks"]),
            "convergence_time": vals["convergence_time"],
            "max_interval": float(max(iv.max() if iv.size else 0.0, tail.max())),
            "lyapunov_increases": res.stats.get("lyapunov_increases"),
            "zeno": bool(res.stats.get("deadlock") is not None),
            "settle": vals["settle"], "end": end}


def _run_task(item):
    """One run (executor task): ``(scenario, model, criterion, turns, keep)`` ->
    ``(criterion values, stats, warnings, Result or None)``."""
    from .. import simulate

    scenario, model, criterion, turns, keep = item
    sc = scenario.replace(communication=model)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OptformWarning)
        res = simulate(sc, progress=False)
    vals = criterion.measure(res, sc.formation, float(sc.horizon), turns)
    texts = tuple(sorted({str(w.message).split(":")[0][:120] for w in caught
                          if issubclass(w.category, OptformWarning)}))
    return vals, _run_stats(res, vals), texts, (res if keep else None)


class _Runner:
    """Runs models on the resolved scenario, measures them, caches by model."""

    def __init__(self, ctx, criterion, keep: bool, executor):
        self.ctx, self.criterion, self.keep, self.executor = ctx, criterion, keep, executor
        self.cache: dict = {}
        self.runs = 0

    def __call__(self, models) -> list:
        """``(vals, stats, warnings, result)`` or ``(None, error text)`` per model."""
        keep = self.keep and self.executor is None
        todo = {}
        for m in models:
            key = repr(m)
            if key not in self.cache and key not in todo:
                todo[key] = m
        items = [(self.ctx.scenario, m, self.criterion, self.ctx.turns, keep)
                 for m in todo.values()]
        for key, (_, ok, value) in zip(todo, _map(self.executor, _run_task, items),
                                       strict=True):
            self.cache[key] = value if ok else (None, value)
            self.runs += 1
        return [self.cache[repr(m)] for m in models]


# ====================================================================== the record
_FLOAT_FIELDS = ("parameter", "error", "mean_error", "peak_error", "initial_error",
                 "convergence_time", "max_interval", "settle", "end")


@dataclass(frozen=True)
class SchemeRow:
    """One point of a comparison: a rule at one grid point, or a schedule at one period
    (over its phases).

    Attributes
    ----------
    label : str
        Unique in the comparison.
    kind : str
        ``"rule"``, ``"oracle"`` or ``"schedule"``.
    family : str
        The rule family's name (``"hub"``) or the schedule family's label.
    model : dict
        The communication model (``describe()``; a schedule's at phase 0).
    params : dict
        A rule's grid parameters (empty for schedules).
    parameter : float or None
        A schedule's period (s) or scale ``s``.
    surfacings : int
        After the deployment; a schedule's fewest over its phases.
    surfacings_max : int
        A schedule's most over its phases (= ``surfacings`` for rules).
    broadcasts, listens : int
        ``surfacings = broadcasts + listens`` (of the run counted in ``surfacings``).
    surfacings_per_vehicle : tuple of int
    error : float
        The comparison's criterion (m): for a schedule the worst over its phases; nan
        if the run stopped before the transient ended or failed.
    mean_error, peak_error : float
        Time-mean and peak of ``|x - x_f|`` after the transient (m; worst over phases).
    initial_error : float
        ``|e(0)|`` (m).
    phases : int or None
        A schedule's phase offsets (``k period / phases``).
    phase_errors : tuple of float or None
        The criterion at each phase (m).
    turn_peaks : tuple of float
        Peak of ``|e|`` after each turn (m; worst over phases).
    convergence_time : float or None
        First time after which ``|e| <= tol |e(0)|`` (s; the latest over phases).
    max_interval : float
        Longest time a vehicle stayed down, including from its last surfacing to the
        horizon (s; the longest over phases).
    verdict, verdict_source, verdict_detail : str
        Rules: the verdict of :func:`certify_trigger`; schedules: ``"STABLE"``,
        ``"UNSTABLE"`` or ``"UNKNOWN"``, a fact about the schedule.
    listening : bool or None
        A rule needs its neighbours to listen (``rule.listening``).
    claim : str or None
        The rule's claim (``rule.guarantee().claim``).
    lyapunov_increases : int or None
        Exact V-increase count of the run (the engine's audit).
    zeno : bool
        The run stopped at an accumulation of events.
    failure : str or None
        Why a run failed (then the point is on no front).
    warnings : tuple of str
        The distinct warnings the runs raised (first words).
    certified_as : dict or None
        The arguments :func:`certify_trigger` saw.
    settle, end : float
        The window of the error (s).
    """

    label: str
    kind: str
    family: str
    model: dict
    surfacings: int
    broadcasts: int
    listens: int
    surfacings_per_vehicle: tuple
    error: float
    mean_error: float
    peak_error: float
    initial_error: float
    verdict: str
    verdict_source: str
    verdict_detail: str = ""
    params: dict = field(default_factory=dict)
    parameter: float | None = None
    surfacings_max: int | None = None
    phases: int | None = None
    phase_errors: tuple | None = None
    turn_peaks: tuple = ()
    convergence_time: float | None = None
    max_interval: float = 0.0
    listening: bool | None = None
    claim: str | None = None
    lyapunov_increases: int | None = None
    zeno: bool = False
    failure: str | None = None
    warnings: tuple = ()
    certified_as: dict | None = None
    settle: float | None = None
    end: float | None = None

    def __post_init__(self):
        # the dictionaries in their JSON form (infinities as "inf"), as load() gives them back
        for name in ("model", "certified_as", "params"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _finite(_plain(v)))
        if self.surfacings_max is None:
            object.__setattr__(self, "surfacings_max", self.surfacings)

    def communication(self):
        """The communication model of this point (at phase 0 for a schedule), rebuilt
        from :attr:`model` (:func:`optform.comm.model_from_dict`)."""
        from ..comm import model_from_dict

        def back(v):
            if isinstance(v, str) and v in ("inf", "-inf", "nan"):
                return float(v)
            if isinstance(v, list):
                return [back(x) for x in v]
            return v

        return model_from_dict({k: back(v) for k, v in self.model.items()})

    @property
    def on_front(self) -> bool:
        """Whether the point can be on a front (a finite error, no failure)."""
        return self.failure is None and math.isfinite(self.error)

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
            if f.name in ("surfacings_per_vehicle", "turn_peaks", "phase_errors",
                          "warnings") and v is not None:
                v = tuple(float(x) if isinstance(x, str) and f.name != "warnings" else x
                          for x in v)
            kw[f.name] = v
        return cls(**kw)


@dataclass(frozen=True)
class ScheduleComparison(ResultRecord):
    """Outcome of :func:`compare_schedules`: every point, the fronts and the savings.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``, ``save``/``load``; ``to_pandas``: one row per point); :meth:`table` is
    the text. The fronts, savings and headline are computed from the rows (a loaded
    file whose stored savings do not follow from its rows is refused).

    Attributes
    ----------
    scenario : dict
        Name, vehicles, topology, law, gain, horizon, path breaks, ``tau*``.
    criterion : dict
        :meth:`ErrorCriterion.to_dict`.
    grid : dict
        What was run: the rule families' grids, the schedule families' period grids,
        the phases.
    rows : tuple of SchemeRow
        Rule points (family by family), the oracle's, then the schedule points.
    lower_bound : dict
        ``N floor(T / tau*)``: no stable common period surfaces fewer times.
    information_model : dict
        :meth:`InformationModel.to_dict` (with the turns).
    levels : dict
        Named error levels (m) at which the savings are reported.
    notes : tuple of str
        Families left out and why.
    wall_time_s : float
    results : dict
        ``label -> optform.Result`` of the runs made in this process (a schedule's worst
        phase; not saved, empty after :meth:`load`).
    """

    scenario: dict
    criterion: dict
    grid: dict
    rows: tuple
    lower_bound: dict
    information_model: dict = field(default_factory=dict)
    levels: dict = field(default_factory=dict)
    notes: tuple = ()
    wall_time_s: float = 0.0
    results: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ views
    def rule_rows(self) -> list[SchemeRow]:
        return [r for r in self.rows if r.kind == "rule"]

    def schedule_rows(self) -> list[SchemeRow]:
        return [r for r in self.rows if r.kind == "schedule"]

    def row(self, label: str) -> SchemeRow:
        for r in self.rows:
            if r.label == label:
                return r
        raise InvalidParameterError(
            f"label={label!r} is not a row: expected one of "
            + ", ".join(repr(r.label) for r in self.rows))

    def families(self, kind: str | None = None) -> list[str]:
        """Family names in row order (of one ``kind`` if given)."""
        out = []
        for r in self.rows:
            if (kind is None or r.kind == kind) and r.family not in out:
                out.append(r.family)
        return out

    def front(self, family: str, certified: bool = False) -> Front:
        """The Pareto front of one family (``"best schedule"``: every schedule point
        pooled); ``certified``: of its CERTIFIED points only."""
        if family == "best schedule":
            rows = [r for r in self.schedule_rows() if r.on_front]
            kind = "best schedule"
        else:
            rows = [r for r in self.rows if r.family == family and r.on_front]
            if not rows and family not in self.families():
                raise InvalidParameterError(
                    f"family={family!r} is not in the comparison: expected one of "
                    + ", ".join(map(repr, self.families() + ["best schedule"])))
            kind = rows[0].kind if rows else "rule"
        if certified:
            rows = [r for r in rows if r.verdict == "CERTIFIED"]
        return Front.of(family, kind, [(r.surfacings, r.error) for r in rows],
                        [r.label for r in rows], certified)

    def fronts(self) -> dict:
        """Every family's front (rules and oracle: all points and certified points;
        schedules; the best schedule front), as :meth:`Front.to_dict`."""
        out = {}
        for fam in self.families():
            kind = next(r.kind for r in self.rows if r.family == fam)
            entry = {"kind": kind, "all": self.front(fam).to_dict()}
            if kind != "schedule":
                entry["certified"] = self.front(fam, certified=True).to_dict()
                entry["listening"] = next(r.listening for r in self.rows if r.family == fam)
            out[fam] = entry
        if self.schedule_rows():
            out["best schedule"] = {"kind": "best schedule",
                                    "all": self.front("best schedule").to_dict()}
        return out

    def savings(self) -> list[dict]:
        """For every rule family (and the oracle), its front (all points, and CERTIFIED
        points) against every schedule family's front and the best schedule front:
        :func:`~optform.analysis._fronts.front_saving`, plus ``oracle_ratio``, the median
        of ``S_rule(e) / S_oracle(e)`` over their common range (the price of not
        listening; None without an oracle)."""
        scheds = self.families("schedule") + (["best schedule"] if self.schedule_rows() else [])
        oracles = self.families("oracle")
        out = []
        for fam in self.families("rule") + oracles:
            row0 = next(r for r in self.rows if r.family == fam)
            for certified in (True, False):
                rf = self.front(fam, certified)
                ratio = None
                if oracles and fam not in oracles:
                    o = front_saving(self.front(oracles[0], certified), rf)
                    ratio = o["median"]
                for s in scheds:
                    d = front_saving(rf, self.front(s), self.levels)
                    out.append({"rule": fam, "kind": row0.kind, "listening": row0.listening,
                                "front": "certified" if certified else "all", "against": s,
                                **d, "oracle_ratio": ratio})
        return out

    def saving(self, rule: str, against: str = "best schedule",
               certified: bool = True) -> dict:
        """One entry of :meth:`savings`."""
        want = "certified" if certified else "all"
        for s in self.savings():
            if s["rule"] == rule and s["against"] == against and s["front"] == want:
                return s
        raise InvalidParameterError(
            f"no saving of rule={rule!r} against {against!r}: expected a rule family and a "
            "schedule family (or 'best schedule') of the comparison")

    def headline(self) -> dict | None:
        """The best CERTIFIED rule that needs no listening: ``rule``, ``listening``,
        ``verdict``, ``saving_median`` (the median over the common error range of the
        best schedule front over the rule's certified front) and ``saving_range``
        ([min, max] over that range); None if no such rule has a front that overlaps."""
        best = None
        for s in self.savings():
            if (s["kind"] != "rule" or s["listening"] is not False or s["front"] != "certified"
                    or s["against"] != "best schedule" or s["median"] is None):
                continue
            if best is None or s["median"] > best["saving_median"]:
                best = {"rule": s["rule"], "listening": False, "verdict": "CERTIFIED",
                        "saving_median": s["median"], "saving_range": [s["min"], s["max"]]}
        return best

    # ------------------------------------------------------------------ protocol
    def _record(self) -> dict:
        return {"scenario": _plain(self.scenario), "criterion": _plain(self.criterion),
                "grid": _plain(self.grid), "information_model": _plain(self.information_model),
                "levels": _plain(self.levels), "notes": list(self.notes),
                "rows": [r.to_dict() for r in self.rows],
                "lower_bound": _plain(self.lower_bound), "fronts": _finite(self.fronts()),
                "savings": _finite(self.savings()), "headline": self.headline(),
                "wall_time_s": float(self.wall_time_s)}

    @classmethod
    def _from_record(cls, record: dict, reader) -> ScheduleComparison:
        """Rebuild (without the Results), checking that the stored savings, fronts and
        headline follow from the stored rows."""
        from .._json import json_ready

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
                  grid=reader.field(record, "grid", dict), rows=tuple(rows),
                  lower_bound=reader.field(record, "lower_bound", dict),
                  information_model=reader.field(record, "information_model", dict),
                  levels={k: float(v) for k, v in
                          reader.field(record, "levels", dict).items()},
                  notes=tuple(reader.field(record, "notes", list)),
                  wall_time_s=reader.field(record, "wall_time_s", float))
        for key, fresh in (("savings", _finite(out.savings())), ("fronts", _finite(out.fronts())),
                           ("headline", out.headline())):
            if json_ready(record.get(key)) != json_ready(fresh):
                raise reader.error(f"data.{key} does not follow from data.rows: the file was "
                                   "edited")
        return out

    def summary(self) -> dict:
        h = self.headline()
        return {"scenario": self.scenario.get("name"),
                "information_model": self.information_model.get("name"),
                "rule_points": len(self.rule_rows()),
                "schedule_points": len(self.schedule_rows()),
                "certified_points": sum(r.verdict == "CERTIFIED" for r in self.rule_rows()),
                "headline_rule": h["rule"] if h else None,
                "saving_median": h["saving_median"] if h else None,
                "saving_min": h["saving_range"][0] if h else None,
                "saving_max": h["saving_range"][1] if h else None,
                "lower_bound_common_period": self.lower_bound.get("surfacings"),
                "wall_time_s": self.wall_time_s}

    def _rows(self):
        """One row per point."""
        return [r.to_dict() for r in self.rows]

    # ------------------------------------------------------------------ text
    def table(self, fronts: bool = True) -> str:
        """The comparison as text: the model, the savings of every rule family (CERTIFIED
        front) against the best schedule front, then (``fronts``) every front's points,
        and a legend."""
        lv = list(self.levels)
        lines = [f"information model: {self.information_model.get('text', '')}",
                 f"error e: {self.criterion.get('text', '')}", ""]
        head = (f"{'rule (certified front)':<24}{'listens':>8}{'e range (m)':>20}"
                f"{'median x':>10}{'min-max x':>14}{'below %':>9}"
                + "".join(f"{'x at ' + k:>14}" for k in lv) + f"{'/oracle':>9}")
        lines += [head, "-" * len(head)]
        for s in self.savings():
            if s["front"] != "certified" or s["against"] != "best schedule":
                continue
            rng = s["error_range"]
            lines.append(
                f"{s['rule'][:24]:<24}{_yes(s['listening']):>8}"
                f"{(f'{rng[0]:.2g}-{rng[1]:.2g}' if rng else 'no overlap'):>20}"
                f"{_fmt(s['median'], '.2f'):>10}"
                f"{(_fmt(s['min'], '.2f') + '-' + _fmt(s['max'], '.2f')) if rng else '-':>14}"
                f"{_fmt(None if s['below_fraction'] is None else 100 * s['below_fraction'], '.0f'):>9}"
                + "".join(f"{_fmt(s['levels'].get(k), '.2f'):>14}" for k in lv)
                + f"{_fmt(s['oracle_ratio'], '.2f'):>9}")
        if fronts:
            lines.append("")
            ph = (f"{'front point':<40}{'surfacings':>11}{'(bc+li)':>12}{'e (m)':>10}"
                  f"{'mean (m)':>10}{'max down (s)':>13}  verdict")
            lines += [ph, "-" * len(ph)]
            for fam in self.families():
                fr = self.front(fam)
                lines.append(f"{fam} ({len([r for r in self.rows if r.family == fam])} points, "
                             f"{len(fr.labels)} on the front)")
                for lab in fr.labels:
                    r = self.row(lab)
                    lines.append(
                        f"  {r.label[:38]:<38}{r.surfacings:>11}"
                        f"{f'({r.broadcasts}+{r.listens})':>12}{_fmt(r.error):>10}"
                        f"{_fmt(r.mean_error):>10}{_fmt(r.max_interval, '.2f'):>13}  "
                        + (r.verdict if r.kind != "schedule" else f"{r.verdict} (schedule fact)"))
        for note in self.notes:
            lines.append(f"left out: {note}")
        lb = self.lower_bound
        lines += ["", "legend:",
                  "  e: the error of a point (m, see above); R: the formation's radius "
                  f"({self.scenario.get('radius', float('nan')):.3g} m)",
                  "  x: saving = surfacings of the best schedule front / of the rule's "
                  "certified front at equal e (> 1: the rule needs fewer)",
                  "  e range: where both fronts are defined; median x over log e on it; "
                  "below %: the part of it where the rule's front needs fewer surfacings",
                  "  /oracle: surfacings of the rule's front / of the oracle's at equal e "
                  "(the price of not listening; - without an oracle)",
                  "  listens: the rule needs its neighbours to listen (surface with it) at "
                  "every event",
                  "  (bc+li): surfacings = broadcasts (own events) + listens (surfacing for "
                  "a neighbour's event)",
                  "  max down: the longest time a vehicle stayed submerged (s)",
                  f"  no stable common period surfaces fewer than {lb.get('text', '')}"]
        return "\n".join(lines)

    def plot(self, ax=None, legend: bool = True, **kwargs):
        """The fronts: surfacings against error on log-log axes, one staircase per family
        (the oracle dashed, schedules dash-dotted), CERTIFIED front points filled, other
        front points hollow, dominated points small; the axes span the fronts (dominated
        points far outside are cut). ``legend=False`` leaves the legend out (a figure of
        several comparisons draws one)."""
        from .._results import axes_for

        ax = axes_for(ax, figsize=(7.5, 5.2))
        colors = iter(["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                       "tab:brown", "tab:pink", "tab:olive", "tab:cyan"])
        handles, on_fronts = [], []
        for fam in self.families():
            rows = [r for r in self.rows if r.family == fam and r.on_front]
            if not rows:
                continue
            kind = rows[0].kind
            color = "0.3" if kind == "schedule" and fam.startswith("common") else next(colors)
            fr = self.front(fam)
            style = {"oracle": "--", "schedule": "-."}.get(kind, "-")
            what = {"oracle": "oracle: the limit", "schedule": "schedule"}.get(
                kind, "rule, listens" if rows[0].listening else "rule, no listening")
            (line,) = _staircase(ax, fr, color=color, ls=style, lw=1.6, label=f"{fam} ({what})")
            handles.append(line)
            ax.scatter([r.error for r in rows], [max(r.surfacings, 1) for r in rows], s=6,
                       color=color, alpha=0.35, lw=0)
            on = [self.row(lab) for lab in fr.labels]
            on_fronts += on
            if kind != "schedule":
                cert = [r for r in on if r.verdict == "CERTIFIED"]
                other = [r for r in on if r.verdict != "CERTIFIED"]
                ax.scatter([r.error for r in cert], [r.surfacings for r in cert], s=28,
                           color=color, edgecolor="k", lw=0.6, zorder=3)
                ax.scatter([r.error for r in other], [r.surfacings for r in other], s=28,
                           facecolor="white", edgecolor=color, lw=1.0, zorder=3)
        lb = self.lower_bound.get("surfacings")
        if lb:
            handles.append(ax.axhline(lb, color="k", ls=":", lw=0.8,
                                      label=f"N floor(T/tau*) = {lb}: fewest of a stable "
                                            "common period"))
        from matplotlib.lines import Line2D

        handles += [Line2D([], [], marker="o", ls="", color="0.5", markeredgecolor="k",
                           label="front point, CERTIFIED (certify_trigger)"),
                    Line2D([], [], marker="o", ls="", markerfacecolor="white",
                           markeredgecolor="0.5", label="front point, not certified"),
                    Line2D([], [], marker="o", ls="", color="0.5", alpha=0.35, markersize=3,
                           label="dominated point")]
        ax.set_xscale("log")
        ax.set_yscale("log")
        if on_fronts:
            e = [r.error for r in on_fronts]
            n = [r.surfacings for r in on_fronts] + ([lb] if lb else [])
            ax.set_xlim(min(e) / 1.6, max(e) * 1.6)
            ax.set_ylim(max(min(n), 1) / 1.25, max(n) * 1.5)
        _label_log_ticks(ax)
        ax.set_xlabel(f"error e: {self.criterion.get('text', '')}".replace("; a schedule",
                                                                             ";\na schedule"),
                      fontsize=8)
        ax.set_ylabel("surfacings after the deployment (all vehicles)")
        if legend:
            ax.legend(handles=handles, fontsize=7, loc="upper right", framealpha=0.9)
        ax.grid(True, which="major", alpha=0.3)
        return ax


def _staircase(ax, front: Front, **kw):
    """``S(e)`` drawn as a step function over the front's range."""
    return ax.step(list(front.errors), list(front.surfacings), where="post", **kw)


def _tick_text(v, _=None) -> str:
    """``0.002``, ``5e-5``, ``300``, ``2000``: short labels for log ticks."""
    if v <= 0:
        return ""
    if 1e-3 <= v < 1e6:
        return f"{v:g}"
    m, e = f"{v:.0e}".split("e")
    return f"{m}e{int(e)}"


def _label_log_ticks(ax):
    """Labelled log ticks: at 1, 2 and 5 of every decade on an axis that spans up to 2.5
    decades, at every decade (1, 2 and 5 as unlabelled minor ticks) on a wider one, so
    that a ratio reads as one."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        wide = math.log10(hi / lo) > 2.5 if lo > 0 and hi > lo else True
        axis.set_major_locator(LogLocator(base=10, subs=(1.0,) if wide else (1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(_tick_text))
        axis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0) if wide else
                                          tuple(range(1, 10))))
        axis.set_minor_formatter(NullFormatter())


def _yes(v):
    return "-" if v is None else ("yes" if v else "no")


def _fmt(v, spec=".3g"):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, spec)


def _plain(obj):
    from .._json import to_plain

    return to_plain(obj)


def _finite(obj):
    """NaN and infinities as the strings "nan", "inf", "-inf": the one JSON convention
    (:func:`optform._json.json_ready`)."""
    from .._json import json_ready

    return json_ready(obj)


# ====================================================================== the comparison
def _rule_row(label, family, kind, rule, params, got, verdict, criterion) -> SchemeRow:
    if got[0] is None:
        return SchemeRow(label=label, kind=kind, family=family, model=rule.describe(),
                         params=params, surfacings=0, broadcasts=0, listens=0,
                         surfacings_per_vehicle=(), error=math.nan, mean_error=math.nan,
                         peak_error=math.nan, initial_error=math.nan, failure=got[1],
                         listening=bool(rule.listening), claim=rule.guarantee().claim,
                         **verdict)
    vals, stats, texts, _ = got
    err = criterion.value(vals)
    return SchemeRow(label=label, kind=kind, family=family, model=rule.describe(),
                     params=params, error=err if not stats["zeno"] else math.nan,
                     listening=bool(rule.listening), claim=rule.guarantee().claim,
                     warnings=texts, **stats, **verdict)


def _schedule_row(label, family, fam, value, models, got, ctx, criterion) -> SchemeRow:
    bad = [g[1] for g in got if g[0] is None]
    if bad:
        return SchemeRow(label=label, kind="schedule", family=family,
                         model=models[0].describe(), parameter=float(value), surfacings=0,
                         broadcasts=0, listens=0, surfacings_per_vehicle=(), error=math.nan,
                         mean_error=math.nan, peak_error=math.nan, initial_error=math.nan,
                         phases=len(models), verdict="UNKNOWN",
                         verdict_source="schedule fact", failure=bad[0])
    errs = [criterion.value(g[0]) for g in got]
    worst = int(np.argmax(errs))
    fewest = int(np.argmin([g[1]["surfacings"] for g in got]))
    st = got[fewest][1]
    conv = [g[1]["convergence_time"] for g in got]
    verdict = fam.fact(models[0], ctx)
    texts = tuple(sorted({t for g in got for t in g[2]}))
    return SchemeRow(
        label=label, kind="schedule", family=family, model=models[0].describe(),
        parameter=float(value), surfacings=st["surfacings"],
        surfacings_max=max(g[1]["surfacings"] for g in got), broadcasts=st["broadcasts"],
        listens=st["listens"], surfacings_per_vehicle=st["surfacings_per_vehicle"],
        error=float(errs[worst]), mean_error=max(g[1]["mean_error"] for g in got),
        peak_error=max(g[1]["peak_error"] for g in got), initial_error=st["initial_error"],
        phases=len(models), phase_errors=tuple(float(e) for e in errs),
        turn_peaks=tuple(np.max([g[1]["turn_peaks"] for g in got], axis=0).tolist())
        if st["turn_peaks"] else (),
        convergence_time=None if any(c is None for c in conv) else max(conv),
        max_interval=max(g[1]["max_interval"] for g in got), verdict=verdict[0],
        verdict_source=verdict[1], verdict_detail=verdict[2], warnings=texts,
        settle=st["settle"], end=st["end"])


def _schedule_points(fam, ctx, run, criterion, phases, progress) -> tuple[list, dict]:
    """The rows of one schedule family: its grid, refined where the error jumps."""
    family = fam.label(ctx)
    lo, hi = fam.bounds(ctx)
    values = list(np.geomspace(lo, hi, fam.count))
    rows: dict = {}
    results: dict = {}

    def measure(vals):
        models = {v: [fam.model(v, k / phases, ctx) for k in range(phases)] for v in vals}
        flat = [m for v in vals for m in models[v]]
        got = run(flat)
        k = 0
        for v in vals:
            g = got[k:k + phases]
            k += phases
            label = f"{family} {fam.parameter_text(v)}"
            rows[v] = _schedule_row(label, family, fam, v, models[v], g, ctx, criterion)
            if g[0][0] is not None:
                worst = int(np.argmax([criterion.value(x[0]) for x in g]))
                if g[worst][3] is not None:
                    results[label] = g[worst][3]

    measure(values)
    for _ in range(fam.refine):
        vs = sorted(rows)
        new = []
        for a, b in zip(vs[:-1], vs[1:], strict=True):
            ea, eb = rows[a].error, rows[b].error
            if b / a <= 1.001 or not (math.isfinite(ea) and math.isfinite(eb)):
                continue
            if max(ea, eb) > fam.jump * min(ea, eb):
                new.append(math.sqrt(a * b))
        if not new:
            break
        measure(new)
    if progress:
        import sys

        print(f"[compare] {family}: {len(rows)} periods x {phases} phases", file=sys.stderr)
    return [rows[v] for v in sorted(rows)], results


def _rule_families(rules, oracle) -> list:
    """``[(family object, kind)]`` from the ``rules`` and ``oracle`` arguments."""
    from ..comm import TRIGGER_RULES, TriggerRule

    def one(r, where):
        if isinstance(r, RuleFamily):
            return r
        if isinstance(r, str):
            return RuleFamily(r)
        if isinstance(r, TriggerRule):
            return _Single(rule_label(r), r)
        raise InvalidParameterError(
            f"{where}={describe(r)} is invalid: expected a rule name (one of "
            + ", ".join(map(repr, TRIGGER_RULES.names())) + "), a RuleFamily or a TriggerRule")

    if rules is None:
        fams = list(default_rule_families())
    elif isinstance(rules, dict):
        fams = []
        for label, r in rules.items():
            if not isinstance(r, TriggerRule):
                raise InvalidParameterError(
                    f"rules[{label!r}]={describe(r)} is invalid: expected an "
                    "optform.comm.TriggerRule")
            fams.append(_Single(str(label), r))
    elif isinstance(rules, str | RuleFamily | TriggerRule):
        fams = [one(rules, "rules")]
    else:
        fams = [one(r, f"rules[{k}]") for k, r in enumerate(rules)]
    if not fams:
        raise InvalidParameterError("rules is empty: expected at least one rule family")
    out = [(f, "rule") for f in fams]
    if oracle == "default":
        oracle = ORACLE if ORACLE in TRIGGER_RULES else None
    if oracle is not None:
        out.append((one(oracle, "oracle"), "oracle"))
    names = [f.name for f, _ in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidParameterError(
            f"rule families named twice: {', '.join(dup)}: expected one family per name "
            "(give a RuleFamily a label)")
    return out


def compare_schedules(scenario, rules=None, baselines=None, criterion: ErrorCriterion | None = None,
                      *, oracle="default", information_model="turns", phases: int = PHASES,
                      levels: dict | None = None, certify: bool = True,
                      certify_options: dict | None = None, verdicts: dict | None = None,
                      executor=None, keep_results: bool = True,
                      progress: bool = False) -> ScheduleComparison:
    """Fronts of surfacings against error for trigger rules, schedules and the oracle on
    one scenario, under one information model, and the savings between them (see the
    module docstring).

    Parameters
    ----------
    scenario : optform.Scenario
        Any scenario (its ``communication`` is replaced); a slot assignment is done
        once, before every run. Vehicles (unicycles) are not simulated here.
    rules : sequence or dict, optional
        Rule families: names of :data:`optform.comm.TRIGGER_RULES` (each over
        :func:`default_grid`), :class:`RuleFamily` objects, or
        :class:`~optform.comm.TriggerRule` objects (a family of one point); a dict
        ``label -> TriggerRule`` names single rules. Default
        :func:`default_rule_families` (:data:`DEFAULT_RULES` that are registered).
    baselines : sequence, optional
        Schedule families (default :func:`default_baselines`: common period, individual
        periods; a family that does not apply leaves itself out, in ``notes``).
    criterion : ErrorCriterion, optional
        Default ``ErrorCriterion()``: the peak of ``|x - x_f|`` over ``[T/3, T]``.
    oracle : str, RuleFamily or None
        The limit (drawn dashed, and the denominator of ``oracle_ratio``); default the
        rule named :data:`ORACLE` if it is registered, else none.
    information_model : {"turns", "held", "plan"} or InformationModel
        The same for every scheme (:class:`InformationModel`); every rule's clamp gets
        the model's ``at_path_breaks``.
    phases : int >= 1
        Phase offsets per schedule period (default :data:`PHASES`, which says why 8).
    levels : dict name -> error (m), optional
        Where the savings are reported (default :func:`default_levels`).
    certify : bool
        Ask :func:`certify_trigger` for every rule point's verdict (else "not asked").
    certify_options : dict, optional
        Extra arguments of :func:`certify_trigger` (``trials``, ``horizon``, ``rng``);
        arguments it does not take are left out.
    verdicts : dict, optional
        A cache of verdicts shared between comparisons (filled in place): certify_trigger
        depends on the closed loop and the rule, not on the initial state or the path.
    executor : str or executor object, optional
        Where the runs and the certificates run (:func:`optform.sweep.executor_from_name`:
        ``"processes"``, ``"dask"``, or an object with ``map``); default this process.
        Results are kept only for runs made in this process.
    keep_results : bool
        Keep the runs' :class:`optform.Result` in ``ScheduleComparison.results``.
    progress : bool
        One line per family on stderr.

    Returns
    -------
    ScheduleComparison

    Raises
    ------
    InvalidParameterError
        Not a scenario; an empty or unknown rule set; a baseline that is not a family;
        a settle time past the horizon; an information model the scenario cannot have.

    Examples
    --------
    Ring of 4 with every vehicle pinned, K = 0.5 (``tau* = 0.8 s``), 2-D, 12 s, the
    hub rule (no listening) over three dead bands against the common period:

    >>> import numpy as np, optform
    >>> from optform.graphs import ring
    >>> sc = optform.Scenario(topology=ring(4), formation=np.zeros((4, 2)), gain=0.5,
    ...                       initial=[[3.0, 1.0], [-2.0, 0.5], [1.0, -3.0], [0.0, 2.0]],
    ...                       horizon=12.0)
    >>> fam = RuleFamily("hub", grid={"sigma": [0.5], "epsilon": [0.01, 0.05, 0.2]})
    >>> cmp = compare_schedules(sc, rules=[fam], baselines=[CommonPeriodFamily(count=8)],
    ...                         certify=False, oracle=None)
    >>> [r.params["epsilon"] for r in cmp.rule_rows()]
    [0.01, 0.05, 0.2]
    >>> front = cmp.front("hub")
    >>> list(front.surfacings) == sorted(front.surfacings, reverse=True)
    True
    >>> s = cmp.saving("hub", certified=False)
    >>> s["error_range"][0] <= s["error_range"][1]
    True
    """
    from .. import Scenario

    for name, flag in (("certify", certify), ("keep_results", keep_results),
                       ("progress", progress)):
        check_bool(name, flag)
    t0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        raise InvalidParameterError(
            f"scenario={describe(scenario)} is invalid: expected an optform.Scenario")
    criterion = ErrorCriterion() if criterion is None else criterion
    if not isinstance(criterion, ErrorCriterion):
        raise InvalidParameterError(
            f"criterion={describe(criterion)} is invalid: expected an ErrorCriterion")
    phases = check_int("phases", phases, minimum=1)
    ctx = schedule_context(scenario, information_model)
    base = ctx.scenario
    criterion.settle_time(base.horizon)  # a settle time past the horizon fails here
    families = _rule_families(rules, oracle)
    baselines = default_baselines(base) if baselines is None else tuple(baselines)
    for b in baselines:
        if not all(hasattr(b, a) for a in ("bounds", "model", "fact", "label", "available")):
            raise InvalidParameterError(
                f"baselines contains {describe(b)}: expected a schedule family "
                "(CommonPeriodFamily(), IndividualPeriodsFamily())")
    levels = default_levels(base) if levels is None else {str(k): check_positive(
        f"levels[{k!r}]", v) for k, v in levels.items()}
    if executor is not None:
        from ..sweep import executor_from_name

        executor = executor_from_name(executor)
    run = _Runner(ctx, criterion, keep_results, executor)
    certify_options = dict(certify_options or {})
    cache = {} if verdicts is None else verdicts
    rows: list[SchemeRow] = []
    results: dict = {}
    # rules and the oracle: every grid point of every family in one batch
    points, labels = [], []
    for fam, kind in families:
        for params, rule in fam.points(ctx):
            points.append((fam.name, kind, params, rule))
            if isinstance(fam, _Single):
                labels.append(fam.name)
            else:
                lab = rule_label(rule)
                labels.append(lab if fam.name == fam.rule else f"{fam.name}: {lab}")
    labels = _unique(labels)
    got = run([p[3] for p in points])
    if certify:
        vers = _certify_all(ctx, [p[3] for p in points], certify_options, cache, executor)
        if not ctx.info.surface_at_turns and ctx.info.name != "plan" and ctx.turns.size:
            vers = [_uncovered(v) for v in vers]
    else:
        vers = [{"verdict": "not asked", "verdict_source": "certify=False",
                 "verdict_detail": "", "certified_as": None}] * len(points)
    for (name, kind, params, rule), label, g, ver in zip(points, labels, got, vers, strict=True):
        rows.append(_rule_row(label, name, kind, rule, params, g, ver, criterion))
        if g[0] is not None and g[3] is not None:
            results[label] = g[3]
    if progress:
        import sys

        print(f"[compare] {len(points)} rule points, {sum(r.verdict == 'CERTIFIED' for r in rows)}"
              " CERTIFIED", file=sys.stderr)
    notes = []
    grid_sched = {}
    for fam in baselines:
        why = fam.available(ctx)
        if why is not None:
            notes.append(why)
            continue
        srows, sres = _schedule_points(fam, ctx, run, criterion, phases, progress)
        rows.extend(srows)
        results.update(sres)
        grid_sched[fam.label(ctx)] = {**fam.grid_dict(), "unit": fam.unit,
                                      "values": len(srows)}
    n, horizon = base.n, float(base.horizon)
    tau_star = ctx.tau_star
    lower = {"surfacings": int(n * math.floor(horizon / tau_star * (1 + 1e-15))),
             "text": (f"N floor(T / tau*) = {n} x {math.floor(horizon / tau_star)} surfacings "
                      f"(tau* = {tau_star:.4g} s = 2/(K lambda_max))")}
    grid = {"rules": {f.name: (f.used_grid(base) if isinstance(f, RuleFamily) else "one point")
                      for f, _ in families},
            "schedules": grid_sched, "phases": phases}
    info = {"name": base.name, "n": n, "dim": int(base.formation.dim),
            "topology": base.topology.name, "law": base.law.name, "gain": float(base.gain),
            "horizon": horizon, "path": type(base.formation.path).__name__,
            "breaks": ctx.turns.tolist(), "tau_star": tau_star, "radius": _radius(base),
            "lambda_max": float(ctx.margins.lambda_max), "simulations": run.runs}
    return ScheduleComparison(
        scenario=info, criterion=criterion.to_dict(), grid=_plain(grid), rows=tuple(rows),
        lower_bound=lower, information_model=ctx.info.to_dict(ctx.turns.tolist()),
        levels=levels, notes=tuple(notes), wall_time_s=time.perf_counter() - t0,
        results=results if keep_results else {})


def _unique(labels: list[str]) -> list[str]:
    """Labels made unique by a suffix ``#2``, ``#3`` (two families of one rule)."""
    seen: dict = {}
    out = []
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
        out.append(lab if seen[lab] == 1 else f"{lab} #{seen[lab]}")
    return out
