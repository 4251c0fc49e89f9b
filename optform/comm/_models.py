"""Communication models: when each vehicle surfaces ([P] 1.1, Figs 1-2; docs/corrections.md, D2).

A model is a small frozen strategy. Every vehicle surfaces at ``t = 0``
(synchronised deployment); after that the engine never branches on a model's
name: it reads four flags that say who takes part in an event (all ``False``
here: only the vehicles whose time came surface, upload and recompute; the
listening trigger rules of :mod:`optform.comm._rules` set them) and asks

``schedule(state, vehicles, t) -> Schedule``
    the next surfacing times of ``vehicles`` after an event at ``t``.

Models whose times do not depend on the state also give the whole timetable at
once (``fixed_schedule``), which the engine runs in its compiled fast path.
``state`` is the engine's :class:`optform.sim.EngineState` (records of the
information hub, held velocities, topology, closed-loop matrix, gain).

Information model (the hub, docs/corrections.md, D2): the hub holds each vehicle's last record
``(t_k, x(t_k), v(t_k))``. A surfacing vehicle uploads its record and downloads
its neighbours'. With ``extrapolate=True`` (default, [P] eq 24) it uses
``x_j(t) = x_j(t_k^j) + v_j (t - t_k^j)``, exact while ``j`` holds its velocity;
with ``extrapolate=False`` it uses the stale ``x_j(t_k^j)`` ([P] Fig 2 reading).
Simultaneous surfacings: all surfacing vehicles upload first, then all compute.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .._registry import Registry
from .._validation import as_float_array, check_bool, check_nonnegative, check_positive, describe
from ..errors import InvalidParameterError, ShapeMismatchError
from ._surfacing import as_ticks

__all__ = [
    "Schedule",
    "CommunicationModel",
    "Continuous",
    "SampledModel",
    "CommonPeriod",
    "IndividualPeriods",
    "COMMUNICATION_MODELS",
    "MODEL_REGISTRY",
    "register_model",
    "model_from_dict",
    "PeriodicWithBreaks",
]

#: communication models by scenario name (``[communication] model = "..."``);
#: ``self_triggered`` builds the trigger rule that ``rule = "..."`` names
COMMUNICATION_MODELS = Registry("communication model", key="model")
#: the same registry under its former name
MODEL_REGISTRY = COMMUNICATION_MODELS


@dataclass(frozen=True)
class Schedule:
    """Next surfacing times chosen by a model.

    Attributes
    ----------
    vehicles : (k,) int array
    times : (k,) float array
        Absolute times (``inf`` = never again).
    clamp : (k,) int8 array
        What limited each time: 0 nothing, 1 ``tau_min``, 2 ``tau_max``, 3 a path
        break (:mod:`optform.comm._rules._clamp`).
    breach : (k,) float array or None
        A trigger rule's report that float64 cannot honour its condition from now on
        for that vehicle (1: reported, 0: honoured); the engine then stops the run
        (:mod:`optform.sim._accumulation`). None: nothing reported.
    """

    vehicles: np.ndarray
    times: np.ndarray
    clamp: np.ndarray = field(default=None)
    breach: np.ndarray | None = None

    def __post_init__(self):
        v = np.atleast_1d(np.asarray(self.vehicles, dtype=np.int64))
        t = np.atleast_1d(np.asarray(self.times, dtype=float))
        if v.shape != t.shape:
            raise ShapeMismatchError(f"Schedule: {v.size} vehicles but {t.size} times")
        c = np.zeros(v.size, np.int8) if self.clamp is None else np.atleast_1d(
            np.asarray(self.clamp, dtype=np.int8))
        object.__setattr__(self, "vehicles", v)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "clamp", c)


class CommunicationModel:
    """Base of all communication models (subclass :class:`Continuous` or
    :class:`SampledModel`; the engine accepts nothing else)."""

    name = "model"
    continuous = False

    def validate(self, n: int) -> None:
        """Check the model against the number of vehicles (raise on mismatch)."""

    def describe(self) -> dict:
        """JSON-friendly description (for results and scenario files)."""
        out = {"model": self.name}
        for k in getattr(self, "__dataclass_fields__", {}):
            val = getattr(self, k)
            out[k] = val.tolist() if isinstance(val, np.ndarray) else val
        return out


@dataclass(frozen=True)
class Continuous(CommunicationModel):
    """All-to-all information at every instant: ``e' = -K M e`` solved in closed form
    (matrix exponential)."""

    name = "continuous"
    continuous = True


@dataclass(frozen=True)
class SampledModel(CommunicationModel, ABC):
    """Base of models where vehicles surface at discrete times and hold their velocity."""

    extrapolate: bool = field(default=True, kw_only=True)

    #: the neighbours of a triggering vehicle surface and upload too
    neighbours_upload = False
    #: the neighbours of a triggering vehicle listen and recompute their control
    neighbours_update = False
    #: vehicles next to an updated one recompute their next time
    reschedule_neighbours = False
    #: controls use the neighbours' last broadcast states instead of the hub's records
    control_from_broadcast = False

    def validate(self, n: int) -> None:
        """Check the model against the number of vehicles; ``extrapolate`` must be a bool
        (``"false"`` is refused: it would read as true)."""
        check_bool("extrapolate", self.extrapolate)

    def deadband(self, n: int) -> np.ndarray:
        """Dead band ``epsilon_i`` per vehicle (none for fixed schedules), ``(N,)``."""
        return np.zeros(n)

    @abstractmethod
    def schedule(self, state, surfaced: np.ndarray, t: float) -> Schedule:
        """Next surfacing times after ``surfaced`` updated at ``t``."""

    def lyapunov_matrices(self, closed_loop: list, law_matrices: list) -> list:
        """Per-axis ``Q`` of the ``V = 1/2 e^T Q e`` that the engine checks (and
        samples) for this model: by default the law's sound ``V``. Rules proven with
        another function override this."""
        return law_matrices

    def fixed_schedule(self, n: int, horizon: float):
        """The whole timetable ``(times (E,), vehicles (E,))`` sorted by time then
        vehicle, including the deployment surfacing of everyone at ``t = 0``, if it
        does not depend on the state; else ``None``."""
        return None


def _timetable(ticks_period, ticks_offset, unit, n, horizon):
    """All surfacing times ``offset_i + k period_i <= horizon`` (k >= 0, > 0) plus 0."""
    hor = int(np.floor(horizon / unit * (1 + 1e-15) + 1e-9))
    off = np.where(ticks_offset == 0, ticks_period, ticks_offset)  # t = 0 handled below
    counts = np.where(off <= hor, (hor - off) // ticks_period + 1, 0).astype(np.int64)
    total = int(counts.sum())
    veh = np.repeat(np.arange(n, dtype=np.int64), counts)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(total, dtype=np.int64) - starts
    ticks = off[veh] + k * ticks_period[veh]
    ticks = np.r_[np.zeros(n, np.int64), ticks]
    veh = np.r_[np.arange(n, dtype=np.int64), veh]
    if hor < (2**62) // max(n, 1):  # one int64 key sorts faster than lexsort
        order = np.argsort(ticks * n + veh, kind="stable")
    else:  # pragma: no cover - astronomically long horizons
        order = np.lexsort((veh, ticks))
    return ticks[order].astype(float) * unit, veh[order]


@dataclass(frozen=True)
class IndividualPeriods(SampledModel):
    """Vehicle ``i`` surfaces at ``offset_i + k period_i`` ([P] Fig 2; docs/corrections.md, C1).

    Periods and offsets that are commensurate are turned into integer ticks of a
    common unit, so simultaneous surfacings coincide exactly.

    Parameters
    ----------
    periods : (N,) array_like of float > 0
    offsets : (N,) array_like of float >= 0, optional (default 0)
    extrapolate : bool
        See the module docstring.
    """

    periods: tuple = ()
    offsets: tuple | None = None
    name = "individual"

    def __post_init__(self):
        check_bool("extrapolate", self.extrapolate)
        per = as_float_array("periods", self.periods, ndim=1)
        if per.size == 0:
            raise InvalidParameterError("periods=() is invalid: expected one period > 0 per "
                                        "vehicle (at least one)")
        for k, p in enumerate(per):
            check_positive(f"periods[{k}]", p)
        off = np.zeros_like(per) if self.offsets is None else as_float_array(
            "offsets", self.offsets, ndim=1)
        if off.shape != per.shape:
            raise ShapeMismatchError(
                f"offsets has length {off.size}: expected one per vehicle ({per.size})")
        for k, o in enumerate(off):
            check_nonnegative(f"offsets[{k}]", o)
        object.__setattr__(self, "periods", tuple(per.tolist()))
        object.__setattr__(self, "offsets", tuple(off.tolist()))

    def validate(self, n):
        super().validate(n)
        if len(self.periods) != n:
            raise ShapeMismatchError(
                f"periods has length {len(self.periods)}: expected one per vehicle ({n})")

    @cached_property
    def _ticks(self):
        per, off = np.asarray(self.periods), np.asarray(self.offsets)
        tk = as_ticks(np.r_[per, off])
        if tk is None:
            return None
        ticks, unit = tk
        return ticks[: per.size], ticks[per.size:], unit

    def schedule(self, state, surfaced, t):
        per, off = np.asarray(self.periods), np.asarray(self.offsets)
        tk = self._ticks
        if tk is not None:
            tp, to, unit = tk
            cur = np.rint(t / unit).astype(np.int64)
            nxt = np.where(cur < to[surfaced], to[surfaced],
                           to[surfaced] + ((cur - to[surfaced]) // tp[surfaced] + 1) * tp[surfaced])
            return Schedule(surfaced, nxt.astype(float) * unit)
        p, o = per[surfaced], off[surfaced]
        k = np.floor((t - o) / p + 1e-12) + 1
        nxt = np.where(t < o, o, o + np.maximum(k, 0) * p)
        return Schedule(surfaced, nxt)

    def fixed_schedule(self, n, horizon):
        tk = self._ticks
        if tk is None:
            per, off = np.asarray(self.periods), np.asarray(self.offsets)
            # incommensurate: float times offset + k period, computed by multiplication
            first = np.where(off == 0, per, off)
            counts = np.where(first <= horizon, np.floor((horizon - first) / per) + 1, 0)
            counts = counts.astype(np.int64)
            veh = np.repeat(np.arange(n), counts)
            starts = np.repeat(np.cumsum(counts) - counts, counts)
            k = np.arange(int(counts.sum())) - starts
            times = first[veh] + k * per[veh]
            times = np.r_[np.zeros(n), times]
            veh = np.r_[np.arange(n), veh]
            order = np.lexsort((veh, times))
            return times[order], veh[order]
        tp, to, unit = tk
        return _timetable(tp, to, unit, n, horizon)


class _Phased:
    """``describe()`` without a zero ``offset`` (files written before the phase existed
    read the same)."""

    def describe(self) -> dict:
        out = CommunicationModel.describe(self)
        if out.get("offset") == 0.0:
            del out["offset"]
        return out


@dataclass(frozen=True)
class CommonPeriod(_Phased, SampledModel):
    """Every vehicle surfaces together every ``period`` ([P] Fig 1, ``tau = 0.3``):
    a zero-order hold, ``e_{k+1} = (I - tau K M) e_k``.

    Parameters
    ----------
    period : float > 0
        Surfacing interval (s).
    offset : float in [0, period)
        Phase (s): after the deployment surfacing at ``t = 0`` every vehicle surfaces at
        ``offset + k period``, ``k >= 0`` (default 0: at ``k period``). Every interval is
        at most ``period``, so the stability bound ``period < tau*`` holds whatever the
        phase; what the phase changes is where the surfacings fall against events of the
        mission (the turns of a path).
    """

    period: float = 1.0
    offset: float = 0.0
    name = "periodic"

    def __post_init__(self):
        check_bool("extrapolate", self.extrapolate)
        object.__setattr__(self, "period", check_positive("period", self.period))
        object.__setattr__(self, "offset", _check_offset(self.offset, self.period))

    def schedule(self, state, surfaced, t):
        if t < self.offset - _SAME_TIME * max(1.0, self.offset):
            return Schedule(surfaced, np.full(surfaced.size, self.offset))
        k = np.rint((t - self.offset) / self.period)
        return Schedule(surfaced, np.full(surfaced.size, self.offset + (k + 1) * self.period))

    def fixed_schedule(self, n, horizon):
        times = _phased_grid(self.period, self.offset, horizon)
        ticks = np.repeat(times, n)
        veh = np.tile(np.arange(n, dtype=np.int64), times.size)
        return ticks, veh


def _check_offset(offset, period) -> float:
    """A phase in ``[0, period)`` (s)."""
    off = check_nonnegative("offset", offset)
    if off >= period:
        raise InvalidParameterError(
            f"offset={describe(offset)} is invalid for period={period!r}: expected "
            "0 <= offset < period (the phase of the schedule, s)")
    return off


def _phased_grid(period: float, offset: float, upto: float) -> np.ndarray:
    """``0`` and every ``offset + k period <= upto`` (``k >= 0``; each time computed by one
    multiplication, so that no error accumulates)."""
    steps = int(np.floor((upto - offset) / period * (1 + 1e-15) + 1e-9))
    grid = offset + np.arange(max(steps, -1) + 1, dtype=float) * period
    # a time within _SAME_TIME of the deployment is the deployment
    return np.r_[0.0, grid[grid > _SAME_TIME * np.maximum(1.0, grid)]]


#: times closer than this (relative to ``max(1, t)``) are one surfacing time
_SAME_TIME = 1e-9


@dataclass(frozen=True)
class PeriodicWithBreaks(_Phased, SampledModel):
    """A common period that also surfaces at known times: ``k * period`` and every time in
    ``breaks`` (every vehicle together; a state-independent timetable, run in the
    compiled kernel).

    The times meant are the velocity breaks of the formation's path (the turns of a
    sawtooth): the plan is known to every vehicle, so a schedule can use it as much as
    a trigger rule can (the rules surface at the breaks by default,
    ``Clamp(at_path_breaks=True)``). A vehicle that surfaces at a break takes the new
    feed-forward ``x_f'`` at once, instead of holding the old one until its next
    periodic surfacing. :meth:`for_path` reads the breaks from a path.

    A break within ``1e-9 max(1, t)`` of a periodic time replaces it (one surfacing).
    Every interval is at most ``period``; with ``M`` symmetric and
    ``period < tau* = 2/(K lambda_max)`` each synchronous update ``I - s K M``
    (``0 < s <= period``) is a contraction, so the schedule is stable whatever the breaks.

    Parameters
    ----------
    period : float > 0
        Periodic surfacing interval (s).
    breaks : sequence of float >= 0
        Extra surfacing times (s); sorted and de-duplicated, ``0`` dropped (everybody
        surfaces at the deployment anyway).
    offset : float in [0, period)
        Phase of the periodic part (s), as in :class:`CommonPeriod`: ``offset + k period``.

    Examples
    --------
    >>> m = PeriodicWithBreaks(0.4, breaks=(1.0, 1.5))
    >>> times, vehicles = m.fixed_schedule(1, 2.0)
    >>> times.round(6).tolist()
    [0.0, 0.4, 0.8, 1.0, 1.2, 1.5, 1.6, 2.0]
    """

    period: float = 1.0
    breaks: tuple = ()
    offset: float = 0.0
    name = "periodic_breaks"

    def __post_init__(self):
        object.__setattr__(self, "period", check_positive("period", self.period))
        object.__setattr__(self, "offset", _check_offset(self.offset, self.period))
        if isinstance(self.breaks, str | bytes) or np.ndim(self.breaks) != 1:
            raise InvalidParameterError(
                f"breaks={describe(self.breaks)} is invalid: expected a sequence of times (s)")
        arr = as_float_array("breaks", self.breaks, ndim=1)
        for k, b in enumerate(arr):
            check_nonnegative(f"breaks[{k}]", b)
        arr = np.unique(arr[arr > 0])
        keep = [float(b) for k, b in enumerate(arr)  # breaks closer than _SAME_TIME are one
                if k == 0 or b - arr[k - 1] > _SAME_TIME * max(1.0, b)]
        object.__setattr__(self, "breaks", tuple(keep))

    @classmethod
    def for_path(cls, period: float, path, horizon: float, **kwargs) -> PeriodicWithBreaks:
        """The schedule that surfaces every ``period`` and at every velocity break of
        ``path`` (``path.turn_times(horizon)``) up to ``horizon``."""
        return cls(period, breaks=tuple(np.asarray(path.turn_times(horizon), float).tolist()),
                   **kwargs)

    def _merged(self, upto: float) -> np.ndarray:
        """Every surfacing time in ``[0, upto]`` (sorted; breaks replace periodic times
        that coincide with them)."""
        grid = _phased_grid(self.period, self.offset, upto)
        brk = np.asarray(self.breaks, dtype=float)
        brk = brk[brk <= upto * (1 + 1e-15)]
        if brk.size:
            pos = np.clip(np.searchsorted(brk, grid), 1, brk.size) - 1
            near = np.minimum(np.abs(grid - brk[pos]),
                              np.abs(grid - brk[np.minimum(pos + 1, brk.size - 1)]))
            grid = grid[(near > _SAME_TIME * np.maximum(1.0, grid)) | (grid == 0)]
        return np.union1d(grid, brk)

    def schedule(self, state, surfaced, t):
        t = float(t)
        k = np.floor((t - self.offset) / self.period + 1e-9)  # -1 before the first
        nxt = self.offset + (k + 1) * self.period
        if nxt <= t + _SAME_TIME * max(1.0, t):
            nxt = self.offset + (k + 2) * self.period
        brk = np.asarray(self.breaks, dtype=float)
        later = brk[brk > t + _SAME_TIME * max(1.0, t)]
        if later.size and later[0] <= nxt + _SAME_TIME * max(1.0, nxt):
            nxt = float(later[0])  # the break, or the break that replaces this periodic time
        return Schedule(surfaced, np.full(np.size(surfaced), nxt))

    def fixed_schedule(self, n, horizon):
        times = self._merged(horizon)
        return np.repeat(times, n), np.tile(np.arange(n, dtype=np.int64), times.size)


for _model in (Continuous, CommonPeriod, IndividualPeriods, PeriodicWithBreaks):
    COMMUNICATION_MODELS.register(_model)


def register_model(name: str, factory, *, replace: bool = False) -> None:
    """Make a model (a class or a factory taking keyword arguments) available to
    scenario files as ``[communication] model = name`` (:data:`COMMUNICATION_MODELS`)."""
    check_bool("replace", replace)
    COMMUNICATION_MODELS.register(factory, name=name, replace=replace)


def model_from_dict(spec, where: str = "communication") -> CommunicationModel:
    """Build a model from a scenario table ``{model = "...", ...}`` (default
    ``"continuous"``); keys and value types are checked strictly.

    Raises
    ------
    ScenarioError
        Not a table, a key that is not a parameter of the model, a value of the wrong
        type or refused by the model (the message names ``where.key``).
    UnknownNameError
        An unknown model.
    """
    from collections.abc import Mapping

    from ..errors import ScenarioError

    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{where}={spec!r} is invalid: expected a table with model = ...")
    model = COMMUNICATION_MODELS.from_dict(spec, where=where, default="continuous")
    if not isinstance(model, CommunicationModel):
        raise ScenarioError(
            f"{where}.model: the factory registered as {spec.get('model')!r} returned "
            f"{type(model).__name__}, not a communication model")
    return model
