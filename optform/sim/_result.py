"""Frozen simulation results: arrays, the events table, statistics, save/load.

A :class:`Result` is what :func:`optform.simulate` returns and what plots and
metrics read; nothing re-runs. It unpacks like python-control's responses:
``t, x = result``. It follows the result protocol of :mod:`optform._results`
(``to_dict``, ``summary``, ``plot``, ``save``/``load``, ``to_pandas``), and its
``stats`` have the same keys whichever engine ran (:data:`STATS_SCHEMA`).

A saved Result verifies itself on :meth:`Result.load`: besides the format, the
shapes and the checksums, its statistics are recomputed from its arrays, its exact
trajectory (:meth:`Result.positions_at`) is compared with the stored samples, and
the first events are replayed with the engine from the stored scenario.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._results import ArraySpec, ResultRecord, frozen
from ..errors import InvalidParameterError, OptformError, OptformWarning

__all__ = ["EventTable", "Result", "STATS_SCHEMA"]

_NONE = type(None)

#: ``Result.stats``: key -> (types of the value, meaning). Every engine gives every key,
#: in this order, with None where a key does not apply (continuous communication has
#: no events; only the event loops check V between events; only trigger rules can
#: deadlock). Engines may add keys after these; they are not part of the schema.
STATS_SCHEMA = {
    "engine": ((str,), "'closed-form' (continuous communication), 'compiled' (the numba "
                       "kernels: a state-independent timetable or a built-in trigger rule) or "
                       "'reference' (the Python heap loop)"),
    "n_vehicles": ((int,), "N"),
    "surfacings": ((int,), "rows of the events table after the deployment at t = 0 "
                           "(broadcasts and listens); 0 for continuous communication"),
    "surfacings_per_vehicle": ((list,), "the same per vehicle (length N)"),
    "broadcasts": ((int,), "surfacings of role 0 (the vehicle uploaded)"),
    "listens": ((int,), "surfacings of role 1 (it listened to a neighbour's broadcast)"),
    "min_interval": ((float, _NONE), "shortest time between two surfacings of one vehicle (s); "
                                     "None without surfacings"),
    "mean_interval": ((float, _NONE), "mean of those intervals (s); None without surfacings"),
    "initial_error": ((float, _NONE), "``|x - x_f|`` (Frobenius norm over vehicles and axes) at t = 0"),
    "final_error": ((float, _NONE), "``|x - x_f|`` at the last sample"),
    "peak_error": ((float, _NONE), "largest ``|x - x_f|`` over the samples"),
    "convergence_tolerance": ((float,), "relative tolerance of convergence_time"),
    "convergence_time": ((float, _NONE), "first sample time from which ``|x - x_f|`` stays <= "
                                         "tolerance x initial_error; None if it never does, "
                                         "if the initial error is 0, if any sampled error "
                                         "is not finite or if the final error exceeds the "
                                         "initial one"),
    "numerically_finite": ((bool,), "every sampled ``|x - x_f|`` is finite"),
    "error_growing": ((bool,), "the final ``|x - x_f|`` exceeds the initial one, or is not "
                               "finite (a run outside its stability margin)"),
    "clamp_min_count": ((int,), "events whose next interval tau_min lengthened"),
    "clamp_max_count": ((int,), "events whose next interval tau_max shortened"),
    "clamp_break_count": ((int,), "events whose next interval ends at a path break"),
    "lyapunov_checked": ((bool,), "the event loop checked V' exactly at every event (a sound V: "
                                  "undirected graph, N <= LYAPUNOV_CHECK_LIMIT); False for "
                                  "continuous communication"),
    "lyapunov_increases": ((int, _NONE), "event instants at which V' > 0 (None if not checked)"),
    "lyapunov_first_increase": ((float, _NONE), "time of the first of them (None if none or "
                                                "not checked)"),
    "lyapunov_increased": ((bool, _NONE), "lyapunov_increases > 0 (None if not checked)"),
    "lyapunov_initial": ((float, _NONE), "V at t = 0 (None where the law has no sound V)"),
    "lyapunov_final": ((float, _NONE), "V at the last sample (None where undefined)"),
    "lyapunov_sampled_increase": ((bool, _NONE), "V grew between two samples by more than "
                                                 "1e-12 V(0) (None where undefined)"),
    "accumulation": ((dict, _NONE), "{time, vehicles, ratio, events, cause} when the run "
                                    "stopped at an accumulation of events (Zeno) at time t* "
                                    "(optform.sim._accumulation: shrinking intervals, "
                                    "intervals below the resolution of t, or a condition "
                                    "float64 cannot honour); None otherwise"),
    "deadlock": ((dict, _NONE), "the same as accumulation, with the keys vehicle and "
                                "zero_intervals of optform < 0.3"),
    "zeno": ((bool,), "accumulation is not None"),
    "audit": ((dict, _NONE), "per part of a trigger rule's guarantee (monotone, ball, "
                             "min_interval): {checked, violations, first_violation, worst, "
                             "vehicle} (optform.sim._vcheck); None for other models"),
    "horizon_reached": ((float,), "time the run reached (s): the horizon, or t* of an "
                                  "accumulation"),
    "margin_check": ((str, _NONE), "what the stability-margin check before the run found "
                                   "('ok: ...', 'warned: ...'), or why it was skipped or not "
                                   "made (optform.sim._guards.margin_check)"),
    "memory_estimate_bytes": ((int, _NONE), "peak memory of the run's arrays estimated before "
                                            "it allocated them (bytes; MEMORY_LIMIT)"),
    "engine_time_s": ((float, _NONE), "wall time of the engine (s)"),
    "wall_time_s": ((float, _NONE), "wall time of the simulate call, Result included (s)"),
    "surfacings_per_second": ((float, _NONE), "events table rows per second of wall time"),
}

#: relative tolerance of the comparisons :meth:`Result.load` makes between the stored
#: arrays and their recomputation (exact trajectory, engine replay); the engines agree
#: to ~1e-12
LOAD_RTOL = 1e-8
#: distinct event times after t = 0 that :meth:`Result.load` replays with the engine
REPLAY_EVENT_TIMES = 5
#: sample times at which a loaded continuous Result's closed form is compared with the
#: stored samples (a sampled Result is compared at every sample)
CONTINUOUS_CHECK_SAMPLES = 16


def _stats_doc() -> str:
    lines = ["", "    Notes", "    -----", "    ``stats`` keys (:data:`STATS_SCHEMA`, the same for "
             "every engine):", ""]
    for key, (types, text) in STATS_SCHEMA.items():
        names = " or ".join("None" if t is _NONE else t.__name__ for t in types)
        lines.append(f"    - ``{key}`` ({names}): {text}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, eq=False)
class EventTable:
    """Every surfacing of a run, in time order (simultaneous ones by vehicle).

    Columns are read-only numpy arrays of the dtypes below.

    Attributes
    ----------
    time : (E,) float64
    vehicle : (E,) int64
    position : (E, d) float64
        Position at the surfacing (uploaded to the hub).
    velocity : (E, d) float64
        Velocity chosen at the surfacing and held until the next.
    interval : (E,) float64
        Time since the vehicle's previous surfacing (NaN for the deployment at t=0).
    clamp : (E,) int8
        What limited the *next* interval chosen here: 0 nothing, 1 tau_min, 2 tau_max,
        3 a path break.
    oldest_record : (E,) float64
        Age of the oldest neighbour broadcast used (``t - min_j t_k^j``).
    role : (E,) int8
        0: the vehicle surfaced and uploaded (a broadcast); 1: it listened to a
        neighbour's broadcast and recomputed its control (listening rules such as
        DFJ; under [P]'s premise a listener must be at the surface too).
    """

    time: np.ndarray
    vehicle: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    interval: np.ndarray
    clamp: np.ndarray
    oldest_record: np.ndarray
    role: np.ndarray = None

    COLUMNS = ("time", "vehicle", "position", "velocity", "interval", "clamp", "oldest_record",
               "role")
    #: the dtype of each column
    DTYPES = {"time": "float64", "vehicle": "int64", "position": "float64",
              "velocity": "float64", "interval": "float64", "clamp": "int8",
              "oldest_record": "float64", "role": "int8"}

    def __post_init__(self):
        if self.role is None:
            object.__setattr__(self, "role", np.zeros(np.asarray(self.time).size, np.int8))
        for k in self.COLUMNS:
            object.__setattr__(self, k, frozen(getattr(self, k), self.DTYPES[k]))

    @classmethod
    def empty(cls, dim: int) -> EventTable:
        z = np.zeros(0)
        return cls(z, np.zeros(0, np.int64), np.zeros((0, dim)), np.zeros((0, dim)), z.copy(),
                   np.zeros(0, np.int8), z.copy(), np.zeros(0, np.int8))

    def __len__(self) -> int:
        return int(self.time.size)

    def counts(self, n: int, include_deployment: bool = False, role: int | None = None
               ) -> np.ndarray:
        """Surfacings per vehicle, ``(n,)`` (without the t = 0 deployment by default;
        ``role=0`` counts broadcasts only, ``role=1`` listens only)."""
        from .._validation import check_bool

        check_bool("include_deployment", include_deployment)
        keep = np.ones(len(self), bool) if include_deployment else ~np.isnan(self.interval)
        if role is not None:
            keep &= self.role == role
        return np.bincount(self.vehicle[keep], minlength=n)

    def to_dict(self) -> dict:
        """Columns as plain lists (JSON-ready: NaN intervals as the string "nan")."""
        from .._json import json_ready

        return json_ready({k: getattr(self, k) for k in self.COLUMNS})

    def columns(self) -> dict:
        """Flat columns for a table: ``position_0``, ``position_1``, ... per axis."""
        out = {}
        for k in self.COLUMNS:
            v = getattr(self, k)
            if v.ndim == 2:
                out.update({f"{k}_{a}": v[:, a] for a in range(v.shape[1])})
            else:
                out[k] = v
        return out


def error_norms(positions, references) -> np.ndarray:
    """``|x - x_f|`` (Frobenius norm over vehicles and axes) at each sample, ``(T,)``, from
    ``(T, N, d)`` arrays; ``inf``/``nan`` where the state overflowed (no warning)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        d = np.asarray(positions, dtype=float) - np.asarray(references, dtype=float)
        # scaled by the largest entry per sample, so that neither tiny (1e-200) nor huge
        # (1e200) errors under- or overflow in the squares
        scale = np.max(np.abs(d), axis=(1, 2)) if d.size else np.zeros(d.shape[0])
        safe = np.where((scale > 0) & np.isfinite(scale), scale, 1.0)
        r = d / safe[:, None, None]
        out = safe * np.sqrt(np.einsum("tnk,tnk->t", r, r))
        return np.where(np.isfinite(scale), out, scale)


def error_health(err) -> tuple[bool, bool]:
    """``(numerically_finite, error_growing)`` of the error norms ``err (T,)``: every
    sampled error is finite; the error at the last sample exceeds the one at t = 0, or is
    not finite. A run that is not finite or whose error grows never has a
    ``convergence_time`` (issue 14: a blow-up was reported as converged)."""
    err = np.asarray(err, dtype=float)
    finite = bool(np.all(np.isfinite(err)))
    growing = bool(err.size and not err[-1] <= err[0])
    return finite, growing


def _summary_stats(t, positions, references, events, lyapunov, n, tol):
    """The statistics that are functions of the arrays alone (recomputed on load)."""
    err = error_norms(positions, references)
    counts = events.counts(n)
    inter = events.interval[~np.isnan(events.interval)]
    conv = None
    finite, growing = error_health(err)
    if err.size and err[0] > 0 and finite and not growing:
        above = np.flatnonzero(err > tol * err[0])
        if above.size == 0:
            conv = float(t[0])
        elif above[-1] + 1 < t.size:
            conv = float(t[above[-1] + 1])
    stats = {
        "n_vehicles": int(n),
        "surfacings": int(counts.sum()),
        "surfacings_per_vehicle": counts.tolist(),
        "broadcasts": int(events.counts(n, role=0).sum()),
        "listens": int(events.counts(n, role=1).sum()),
        "min_interval": float(inter.min()) if inter.size else None,
        "mean_interval": float(inter.mean()) if inter.size else None,
        "initial_error": float(err[0]) if err.size else None,
        "final_error": float(err[-1]) if err.size else None,
        "peak_error": float(err.max()) if err.size else None,
        "convergence_tolerance": float(tol),
        "convergence_time": conv,
        "numerically_finite": finite,
        "error_growing": growing,
        "clamp_min_count": int(np.sum(events.clamp == 1)),
        "clamp_max_count": int(np.sum(events.clamp == 2)),
        "clamp_break_count": int(np.sum(events.clamp == 3)),
        "lyapunov_initial": None, "lyapunov_final": None, "lyapunov_sampled_increase": None,
    }
    if lyapunov is not None and lyapunov.size:
        stats["lyapunov_initial"] = float(lyapunov[0])
        stats["lyapunov_final"] = float(lyapunov[-1])
        stats["lyapunov_sampled_increase"] = bool(
            np.any(np.diff(lyapunov) > 1e-12 * max(lyapunov[0], 1e-300)))
    return stats


def _normalise_stats(stats: dict, horizon: float) -> dict:
    """The keys of :data:`STATS_SCHEMA` in its order (None where an engine gave none),
    then any other key an engine added."""
    checked = bool(stats.get("lyapunov_checked", False))
    stats["lyapunov_checked"] = checked
    if checked:
        stats["lyapunov_increases"] = int(stats.get("lyapunov_increases") or 0)
        stats["lyapunov_increased"] = stats["lyapunov_increases"] > 0
        if not stats["lyapunov_increased"]:
            stats["lyapunov_first_increase"] = None
    else:  # a count of 0 would claim a check that did not happen
        stats["lyapunov_increases"] = stats["lyapunov_first_increase"] = None
        stats["lyapunov_increased"] = None
    stats["accumulation"] = stats.get("accumulation")
    stats["deadlock"] = stats.get("deadlock")
    stats["zeno"] = stats["accumulation"] is not None or stats["deadlock"] is not None
    stats["audit"] = stats.get("audit")
    reached = stats.get("horizon_reached")
    stats["horizon_reached"] = float(horizon if reached is None else reached)
    out = {k: stats.get(k) for k in STATS_SCHEMA}
    out.update({k: v for k, v in stats.items() if k not in STATS_SCHEMA})
    return out


_F64 = "float64"


@dataclass(frozen=True, eq=False)
class Result(ResultRecord):
    """Outcome of :func:`optform.simulate`.

    Arrays are read-only.

    Attributes
    ----------
    t : (T,) array
        Sample times (a uniform grid, plus every event time for small runs, so that
        linear interpolation between samples is exact).
    positions : (T, N, d) array
        Reference (kinematic) positions ``x(t)``.
    velocities : (T, N, d) array
        Held velocities ``u(t)`` (right-continuous).
    references : (T, N, d) array
        Desired positions ``x_f(t)``.
    events : EventTable
    lyapunov : (T,) array or None
        The law's sound ``V`` at the samples (``None`` where not defined).
    stats : dict
        Surfacings, intervals, errors, convergence time, Lyapunov checks, engine,
        wall time: the keys of :data:`STATS_SCHEMA` (Notes), the same for every engine.
    scenario : dict
        The scenario as a dictionary (``Scenario.to_dict`` of the resolved scenario:
        slots assigned, initial positions explicit).
    version : str
        optform version that produced it.
    tracking : TrackingResult or None
        Vehicle-layer result (unicycles) when the scenario has vehicles.
    """

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    references: np.ndarray
    events: EventTable
    lyapunov: np.ndarray | None
    stats: dict
    scenario: dict
    version: str
    tracking: object = None
    _exact: object = field(default=None, repr=False)

    ARRAYS = {
        "t": ArraySpec(_F64, ("T",)),
        "positions": ArraySpec(_F64, ("T", "N", "d")),
        "velocities": ArraySpec(_F64, ("T", "N", "d")),
        "references": ArraySpec(_F64, ("T", "N", "d")),
        "lyapunov": ArraySpec(_F64, ("T",), optional=True),
        **{f"events.{k}": ArraySpec(EventTable.DTYPES[k],
                                    ("E", "d") if k in ("position", "velocity") else ("E",))
           for k in EventTable.COLUMNS},
    }
    NESTED = {"tracking": "optform.tracking._pipeline:TrackingResult"}

    def __post_init__(self):
        for name in ("t", "positions", "velocities", "references"):
            object.__setattr__(self, name, frozen(getattr(self, name), float))
        if self.lyapunov is not None:
            object.__setattr__(self, "lyapunov", frozen(self.lyapunov, float))

    # ------------------------------------------------------------------ build
    @classmethod
    def build(cls, *, scenario, t, positions, velocities, references, events, lyapunov,
              extra_stats, version, tracking=None, tol: float = 1e-3, started=None,
              matrices=None):
        """Assemble a Result and its statistics from engine output (``matrices``: the
        law's per-axis ``M`` the engine used, so that they are not built again).

        ``extra_stats`` are the engine's own numbers; whatever the engine, the result's
        ``stats`` have the keys of :data:`STATS_SCHEMA`."""
        from ._trajectory import ContinuousTrajectory, PiecewiseLinear

        n = positions.shape[1]
        stats = _summary_stats(t, positions, references, events, lyapunov, n, tol)
        stats.update(extra_stats)
        if started is not None:  # the whole simulate call, Result assembly included
            stats["wall_time_s"] = time.perf_counter() - started
        wall = stats.get("wall_time_s") or 0.0
        stats["surfacings_per_second"] = (len(events) / wall) if wall > 0 else None
        stats = _normalise_stats(stats, scenario.horizon)
        if scenario.communication.continuous:
            if matrices is None:
                matrices = scenario.law.matrices(scenario.topology, scenario.formation.points,
                                                 scenario.pinning)
            exact = ContinuousTrajectory(matrices, scenario.gain, scenario.formation,
                                         scenario.initial)
        else:
            exact = PiecewiseLinear(events, scenario.initial)
            # the loops sample the held velocity just before an event at a sample time (t = 0
            # always): make every sample right-continuous, as documented and as the samples
            # the engine adds at event times already are
            hit = np.isin(t, events.time) if len(events) else np.zeros(0, bool)
            if hit.any():
                velocities = np.array(velocities, dtype=float)
                velocities[hit] = exact.velocities(t[hit])
        return cls(t=t, positions=positions, velocities=velocities, references=references,
                   events=events, lyapunov=lyapunov, stats=stats,
                   scenario=scenario.to_dict(), version=version, tracking=tracking,
                   _exact=exact)

    # ------------------------------------------------------------------ views
    def __iter__(self):
        """``t, x = result``."""
        return iter((self.t, self.positions))

    @property
    def n(self) -> int:
        return self.positions.shape[1]

    @property
    def dim(self) -> int:
        return self.positions.shape[2]

    @property
    def errors(self) -> np.ndarray:
        """``x(t) - x_f(t)``, shape ``(T, N, d)``."""
        return self.positions - self.references

    def formation_error(self) -> np.ndarray:
        """``|x(t) - x_f(t)|`` (Frobenius over vehicles and axes), shape ``(T,)``."""
        return np.sqrt(np.sum(self.errors ** 2, axis=(1, 2)))

    def vehicle_errors(self) -> np.ndarray:
        """Per-vehicle error norms ``|x_i(t) - x_f,i(t)|``, shape ``(T, N)``."""
        return np.linalg.norm(self.errors, axis=2)

    def surfacings_per_vehicle(self) -> np.ndarray:
        """Surfacings after deployment, ``(N,)``."""
        return self.events.counts(self.n)

    def inter_event_times(self, vehicle: int | None = None) -> np.ndarray:
        """Intervals between a vehicle's surfacings (all vehicles if ``None``)."""
        iv = self.events.interval
        keep = ~np.isnan(iv)
        if vehicle is not None:
            keep &= self.events.vehicle == vehicle
        return iv[keep]

    def positions_at(self, t) -> np.ndarray:
        """Exact positions at ``t``: ``(N, d)`` for a scalar, ``(T, N, d)`` for an array."""
        if self._exact is None:
            raise InvalidParameterError("this Result has no exact trajectory attached (it was "
                                        "loaded with verify=False from a continuous run whose "
                                        "scenario cannot be rebuilt)")
        out = self._exact.positions(t)
        return out[0] if np.ndim(t) == 0 else out

    def velocities_at(self, t) -> np.ndarray:
        """Exact (right-continuous) velocities at ``t``; shapes as :meth:`positions_at`."""
        if self._exact is None:
            raise InvalidParameterError("this Result has no exact trajectory attached (it was "
                                        "loaded with verify=False from a continuous run whose "
                                        "scenario cannot be rebuilt)")
        out = self._exact.velocities(t)
        return out[0] if np.ndim(t) == 0 else out

    # ------------------------------------------------------------------ protocol
    #: the keys of :meth:`summary`, a subset of ``stats``
    SUMMARY_KEYS = ("n_vehicles", "surfacings", "broadcasts", "listens", "min_interval",
                    "mean_interval", "initial_error", "final_error", "peak_error",
                    "convergence_time", "lyapunov_checked", "lyapunov_increases",
                    "lyapunov_increased", "zeno", "horizon_reached", "engine", "wall_time_s")

    def summary(self) -> dict:
        """The headline numbers: scalars of ``stats`` (:attr:`SUMMARY_KEYS`)."""
        return {k: self.stats.get(k) for k in self.SUMMARY_KEYS}

    def plot(self, kind="trajectories", ax=None, **kwargs):
        """Plot ``kind`` in {"trajectories", "error", "timeline", "lyapunov"}; returns the axes.

        ``result.plot(ax=ax)`` (the protocol's call) draws the trajectories; an axes
        given as the first argument is accepted too.
        """
        from .. import plot as _plot

        if kind is None:
            kind = "trajectories"
        elif not isinstance(kind, str) and ax is None:  # plot(ax) called positionally
            kind, ax = "trajectories", kind
        return _plot.plot_result(self, kind=kind, ax=ax, **kwargs)

    def _rows(self, table: str = "events"):
        """``"events"``: one row per event; ``"samples"``: one row per sample and vehicle
        (``t``, ``vehicle``, then ``position_k``, ``velocity_k``, ``reference_k`` per axis)."""
        from .._validation import check_choice

        check_choice("table", table, ("events", "samples"))
        if table == "events":
            return self.events.columns()
        tt, nn, d = self.positions.shape
        out = {"t": np.repeat(self.t, nn), "vehicle": np.tile(np.arange(nn), tt)}
        for name, arr in (("position", self.positions), ("velocity", self.velocities),
                          ("reference", self.references)):
            out.update({f"{name}_{a}": arr[:, :, a].reshape(-1) for a in range(d)})
        return out

    def to_pandas(self, table: str = "events"):
        """A ``pandas.DataFrame`` of the events table (``table="events"``, columns
        ``time, vehicle, position_0.., velocity_0.., interval, clamp, oldest_record,
        role``) or of the samples (``table="samples"``, long format: one row per
        sample and vehicle). pandas is optional (``pip install 'optform[pandas]'``)."""
        return super().to_pandas(table)

    def _record(self) -> dict:
        return {"version": self.version, "scenario": self.scenario, "stats": self.stats,
                "t": self.t, "positions": self.positions, "velocities": self.velocities,
                "references": self.references, "lyapunov": self.lyapunov,
                "events": {k: getattr(self.events, k) for k in EventTable.COLUMNS},
                "tracking": self.tracking}

    # ------------------------------------------------------------------ save / load
    @classmethod
    def load(cls, path, *, verify: bool = True, allow_large: bool = False) -> Result:
        """Read a Result written by :meth:`save` (``path`` with or without ``.json``).

        Parameters
        ----------
        path : str or Path
            The ``.json`` (or ``.npz``, or the name without suffix) that :meth:`save`
            wrote; the ``.npz`` must be beside it.
        verify : bool
            Check the stored trajectory against the stored scenario (default): rebuild
            the scenario, compare the initial positions and the references, compare the
            exact trajectory (:meth:`positions_at`: the events table, or the closed form
            for continuous communication) with the stored samples, and replay the first
            :data:`REPLAY_EVENT_TIMES` event times with the reference engine. ``False``
            skips these (for a scenario that cannot be rebuilt, e.g. a user's own law
            or a callable path); the checks of the file itself always run.
        allow_large : bool
            Read files above the size limits (the JSON's ``INPUT_BYTES_LIMIT``, the arrays'
            ``MEMORY_LIMIT``); their sizes are read from the headers first.

        Raises
        ------
        SizeLimitError
            The files are above the size limits (unless ``allow_large``).
        ResultFileError
            The file is not a saved Result (missing, empty, truncated, another kind or
            format version, arrays missing or of the wrong dtype or shape, checksums
            that do not match), its statistics do not match its arrays, or (with
            ``verify``) its trajectory does not match its scenario.
        """
        return super().load(path, verify=verify, allow_large=allow_large)

    @classmethod
    def _from_record(cls, record: dict, reader) -> Result:
        version = reader.field(record, "version", str)
        scenario = reader.field(record, "scenario", dict)
        stats = reader.field(record, "stats", dict)
        tracking = reader.field(record, "tracking", object)
        events = EventTable(**record["events"])
        t, pos = record["t"], record["positions"]
        dims = reader.dims
        n, d = dims["N"], dims["d"]
        for key, (types, _) in STATS_SCHEMA.items():
            reader.field(stats, key, types, "data.stats")
        _check_arrays(reader, t, pos, events, n)
        _check_stats(reader, record, events, n)
        reached, last = stats["horizon_reached"], float(t[-1])
        if (last != reached) if stats["deadlock"] is None else (last > reached):
            raise reader.error(f"the last sample is at t = {last!r} but stats.horizon_reached "
                               f"= {reached!r}: the arrays were cut or the statistics edited")
        verify = reader.options.get("verify", True)
        exact = _exact_trajectory(reader, scenario, events, pos, strict=verify)
        res = cls(t=t, positions=pos, velocities=record["velocities"],
                  references=record["references"], events=events, lyapunov=record["lyapunov"],
                  stats=stats, scenario=scenario, version=version, tracking=tracking,
                  _exact=exact)
        if verify:
            _verify(reader, res, n, d)
        return res


def _check_arrays(reader, t, pos, events, n):
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise reader.error("array 't' is empty or not finite")
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise reader.error("array 't' must start at 0 and increase strictly")
    if len(events):
        et = events.time
        if not np.all(np.isfinite(et)) or np.any(np.diff(et) < 0):
            raise reader.error("events.time must be finite and in time order")
        if et[0] < 0 or et[-1] > t[-1]:
            raise reader.error(f"events.time runs over [{et[0]:g}, {et[-1]:g}], outside the "
                               f"samples' [0, {t[-1]:g}]")
        out = (events.vehicle < 0) | (events.vehicle >= n)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise reader.error(f"events.vehicle[{i}] = {int(events.vehicle[i])}: expected a "
                               f"vehicle 0..{n - 1}")
        if not np.all(np.isin(events.clamp, (0, 1, 2, 3))) or not np.all(
                np.isin(events.role, (0, 1))):
            raise reader.error("events.clamp must be in {0, 1, 2, 3} and events.role in {0, 1}")


def _same(a, b, rel=1e-12) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=rel, abs_tol=0.0) or (math.isnan(a) and math.isnan(b))
    return a == b


def _check_stats(reader, record, events, n):
    """The statistics that are functions of the arrays must be those of the arrays."""
    stats = record["stats"]
    tol = stats["convergence_tolerance"]
    fresh = _summary_stats(record["t"], record["positions"], record["references"], events,
                           record["lyapunov"], n, tol)
    for key, value in fresh.items():
        if not _same(stats[key], value):
            raise reader.error(f"stats.{key} = {stats[key]!r} but the stored arrays give "
                               f"{value!r}: the statistics or the arrays were edited")


def _exact_trajectory(reader, scenario: dict, events, pos, strict: bool):
    """The exact trajectory behind the samples, rebuilt from the stored scenario (or, for
    a sampled run without ``strict``, from the events table alone)."""
    from ._trajectory import ContinuousTrajectory, PiecewiseLinear

    continuous = isinstance(scenario.get("communication"), dict) and \
        scenario["communication"].get("model") == "continuous"
    try:
        sc = _scenario(scenario, reader.options.get("allow_large", False))
    except OptformError as exc:
        if strict:
            raise reader.error(f"its scenario cannot be rebuilt ({exc}): load it with "
                               "verify=False to skip the checks against the scenario") from None
        sc = None
    if sc is not None:
        if sc.n != pos.shape[1] or sc.formation.dim != pos.shape[2]:
            raise reader.error(f"its scenario has {sc.n} vehicles in {sc.formation.dim} axes "
                               f"but the arrays hold {pos.shape[1]} in {pos.shape[2]}")
        if sc.communication.continuous:
            mats = sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)
            return ContinuousTrajectory(mats, sc.gain, sc.formation, sc.initial)
        return PiecewiseLinear(events, sc.initial)
    return None if continuous else PiecewiseLinear(events, np.asarray(pos[0], dtype=float))


def _scenario(spec: dict, allow_large: bool = False):
    from ._scenario import Scenario

    return Scenario.from_dict(spec, source="the stored scenario", allow_large=allow_large)


def _mismatch(reader, what, stored, fresh, scale, source="its scenario", rel=LOAD_RTOL):
    """Refuse when ``stored`` and ``fresh`` differ by more than ``rel * scale``; names the
    first differing entry."""
    stored, fresh = np.asarray(stored, float), np.asarray(fresh, float)
    if stored.shape != fresh.shape:
        raise reader.error(f"{what}: the file holds shape {stored.shape}, {source} gives "
                           f"{fresh.shape}")
    bad = ~np.isclose(stored, fresh, rtol=0.0, atol=rel * scale, equal_nan=True)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise reader.error(f"{what}: entry {idx} is {float(stored[idx])!r} in the file but "
                           f"{float(fresh[idx])!r} from {source} (tolerance {rel * scale:.3g}): "
                           + ("the trajectory does not belong to the stored scenario"
                              if "scenario" in source else
                              "the samples do not follow from it: the file was edited"))


def _scale(*arrays) -> float:
    """Largest finite magnitude in the arrays (at least 1): the scale of the tolerances."""
    out = 1.0
    for a in arrays:
        if a.size:
            m = float(np.max(np.abs(a)))
            if not np.isfinite(m):
                fin = np.abs(a[np.isfinite(a)])
                m = float(fin.max()) if fin.size else 1.0
            out = max(out, m)
    return out


def _verify(reader, res: Result, n: int, d: int) -> None:
    """Compare the stored trajectory with the stored scenario (``Result.load(verify=True)``)."""
    sc = _scenario(res.scenario, reader.options.get("allow_large", False))
    reached = res.stats["horizon_reached"]
    if res.stats["deadlock"] is None and reached != sc.horizon:
        raise reader.error(f"stats.horizon_reached = {reached!r} but the scenario's horizon is "
                           f"{sc.horizon!r} and the run did not deadlock")
    from ._engine import _sample_grid

    grid = _sample_grid(sc.horizon, sc.samples)
    if not np.all(np.isin(grid[grid <= reached], res.t)):
        raise reader.error(f"the sample times are not the scenario's grid of {sc.samples} "
                           f"samples over [0, {sc.horizon:g}]: the arrays or the scenario were "
                           "edited")
    pscale = _scale(res.positions, res.references)
    _mismatch(reader, "positions at t = 0 (the scenario's initial positions)",
              res.positions[0], sc.initial, pscale)
    _mismatch(reader, "references (the scenario's formation)", res.references,
              sc.formation.positions(res.t), pscale)
    if sc.communication.continuous:
        if len(res.events):
            raise reader.error("the scenario's communication is continuous but the file holds "
                               f"{len(res.events)} events")
        k = np.unique(np.linspace(0, res.t.size - 1, CONTINUOUS_CHECK_SAMPLES).round().astype(int))
    else:
        k = np.arange(res.t.size)
    source = ("the closed form of its scenario" if sc.communication.continuous
              else "its events table")
    _mismatch(reader, "positions (the exact trajectory, positions_at)", res.positions[k],
              res.positions_at(res.t[k]), pscale, source)
    _mismatch(reader, "velocities (the exact trajectory, velocities_at)", res.velocities[k],
              res.velocities_at(res.t[k]), _scale(res.velocities), source)
    if not sc.communication.continuous:
        _replay(reader, sc, res)


def _replay(reader, sc, res: Result) -> None:
    """Run the reference engine from the stored scenario over the first event times and
    compare its events with the stored ones."""
    from ._engine import simulate

    ev = res.events
    if len(ev) == 0:
        raise reader.error("a sampled run must have events (the deployment at t = 0): the "
                           "events table is empty")
    times = np.unique(ev.time)
    t_c = float(times[min(times.size - 1, REPLAY_EVENT_TIMES)])
    horizon = t_c if t_c > 0 else sc.horizon
    short = sc.replace(horizon=min(horizon, sc.horizon), samples=2, vehicles=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptformWarning)
        try:
            again = simulate(short, engine="reference", progress=False).events
        except OptformError as exc:
            raise reader.error(f"replaying its scenario with the engine failed ({exc})") from None
    mine = ev.time <= t_c
    theirs = again.time <= t_c
    if int(mine.sum()) != int(theirs.sum()) or not np.array_equal(ev.vehicle[mine],
                                                                  again.vehicle[theirs]):
        raise reader.error(
            f"replaying its scenario gives {int(theirs.sum())} events up to t = {t_c:g} but "
            f"the file holds {int(mine.sum())} (or other vehicles): the trajectory does not "
            "belong to the stored scenario")
    what = f"events up to t = {t_c:g} (rows, axis)"
    source = "its scenario replayed with the engine"
    _mismatch(reader, what + ", time", ev.time[mine], again.time[theirs], max(1.0, t_c), source)
    _mismatch(reader, what + ", position", ev.position[mine], again.position[theirs],
              _scale(ev.position, again.position), source)
    _mismatch(reader, what + ", velocity", ev.velocity[mine], again.velocity[theirs],
              _scale(ev.velocity, again.velocity), source)


Result.__doc__ += _stats_doc()
