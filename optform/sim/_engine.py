"""The exact event-driven engine (docs/corrections.md, D7).

Between surfacings every reference vehicle holds its velocity, so positions are
piecewise linear and the engine jumps from event to event; nothing is integrated
with a fixed step. Continuous communication is solved in closed form with the
matrix exponential. Two event loops exist and agree to round-off:

* :func:`_run_reference`, a plain Python heap loop that supports every
  communication model (including state-dependent self-triggered rules);
* the compiled kernel (:mod:`optform.sim._kernel`) for models whose timetable
  is known in advance (common and individual periods), used by default.
"""

from __future__ import annotations

import heapq
import sys
import time as _time
import warnings

import numpy as np
import scipy.sparse as sp

from .. import __version__
from ..errors import MarginWarning, NumericalError, SimulationError, SizeLimitError
from . import _guards
from ._kernel import HAVE_NUMBA, run_timetable
from ._result import EventTable, Result
from ._state import EngineState
from ._trajectory import ContinuousTrajectory, PiecewiseLinear

__all__ = ["simulate", "SAMPLE_EVENT_LIMIT"]

#: sample at every event time as well as on the grid while (distinct event times) x N
#: stays below this many entries (exact kinks in plots); beyond it, only the grid
#: (exactness is kept by ``Result.positions_at``, which reads the events table)
SAMPLE_EVENT_LIMIT = 2_000_000


class _Progress:
    """Periodic progress lines on stderr for long runs (every ~2 s)."""

    def __init__(self, enabled: bool, horizon: float, label: str):
        self.enabled, self.horizon, self.label = enabled, horizon, label
        self.t0 = self.last = _time.perf_counter()

    def update(self, t: float, events: int):
        if not self.enabled:
            return
        now = _time.perf_counter()
        if now - self.last >= 2.0:
            self.last = now
            frac = min(t / self.horizon, 1.0) if self.horizon > 0 else 1.0
            rate = events / max(now - self.t0, 1e-9)
            eta = (now - self.t0) * (1 - frac) / max(frac, 1e-9)
            print(f"[{self.label}] t={t:.4g}/{self.horizon:g} ({100 * frac:.0f}%), "
                  f"{events} surfacings, {rate:.3g}/s, ~{eta:.0f} s left", file=sys.stderr)


def _sample_grid(horizon: float, samples: int, event_times=None, n: int = 1) -> np.ndarray:
    grid = np.linspace(0.0, horizon, max(int(samples), 2))
    if event_times is not None and 0 < np.unique(event_times).size * n <= SAMPLE_EVENT_LIMIT:
        grid = np.union1d(grid, event_times[event_times <= horizon])
    return grid


def _diag_q(state) -> np.ndarray | None:
    qs = state.lyapunov_matrices
    if qs is None or not state.stationary:
        return None
    diags = []
    for q in qs:
        q = sp.csr_array(q)
        if (q - sp.diags_array(q.diagonal())).count_nonzero():
            return None
        diags.append(q.diagonal())
    return np.column_stack(diags)


# ------------------------------------------------------------------ continuous
def _run_continuous(scenario, state, traj, progress):
    """``x(t) = x_f(t) + expm(-K M t) e0`` per axis (exact up to round-off), on the
    sample grid: the cost is proportional to ``samples``, not to the horizon
    (:class:`~optform.sim._trajectory.ContinuousTrajectory`)."""
    t = _sample_grid(scenario.horizon, scenario.samples)
    dim = scenario.initial.shape[1]
    if progress.enabled and t.size * state.n > 50_000_000:
        print(f"[{scenario.name}] closed form: {t.size} samples of {state.n} vehicles",
              file=sys.stderr)
    pos, vel = traj.sample(t)
    extra = {}
    bad = _guards.first_unhealthy(pos, vel)
    if bad is not None:
        k, i = bad
        extra["_failure"] = {"time": float(t[k]), "vehicle": i, "position": pos[k, i],
                             "velocity": vel[k, i], "where": "closed form, at a sample",
                             "events": EventTable.empty(dim)}
        t, pos, vel = t[:k], pos[:k], vel[:k]
    ref = scenario.formation.positions(t)
    return t, pos, vel, ref, EventTable.empty(dim), extra


def _failure(events, t_fail, vehicle, where):
    """The ``extra["_failure"]`` record of an event loop whose state failed the health
    check at ``t_fail`` (``events``: the table up to and including that event)."""
    rows = np.flatnonzero((events.time == t_fail) & (events.vehicle == vehicle))
    r = int(rows[-1]) if rows.size else -1
    return {"time": float(t_fail), "vehicle": int(vehicle),
            "position": events.position[r] if r >= 0 else np.nan,
            "velocity": events.velocity[r] if r >= 0 else np.nan, "where": where,
            "events": events}


def _events_before(events, t):
    """The rows of ``events`` strictly before ``t``."""
    cut = int(np.searchsorted(events.time, t, side="left"))
    return EventTable(**{k: getattr(events, k)[:cut] for k in EventTable.COLUMNS})


# ------------------------------------------------------------------ compiled timetable
def _run_compiled(scenario, state, times, vehicles, progress):
    n, dim = state.n, state.dim
    if times.size == 0:
        raise SimulationError("the timetable is empty")
    cut = np.searchsorted(times, scenario.horizon, side="right")
    times, vehicles = times[:cut], vehicles[:cut]
    bounds = np.flatnonzero(np.r_[True, times[1:] != times[:-1], True])
    group_times = times[bounds[:-1]]
    centers = np.atleast_2d(scenario.formation.path.center(group_times)).reshape(-1, dim)
    vels = np.atleast_2d(scenario.formation.path.velocity(group_times)).reshape(-1, dim)
    t_s = _sample_grid(scenario.horizon, scenario.samples, group_times, n)
    e = times.size
    out_samples = np.empty((t_s.size, n, dim))
    out_svel = np.empty((t_s.size, n, dim))
    out_pos = np.empty((e, dim))
    out_vel = np.empty((e, dim))
    out_int = np.empty(e)
    out_old = np.empty(e)
    qdiag = _diag_q(state)
    use_q = qdiag is not None
    qarr = qdiag if use_q else np.zeros((1, 1))
    if progress.enabled and e > 1_000_000:
        print(f"[{scenario.name}] compiled engine: {e} surfacings of {n} vehicles",
              file=sys.stderr)
    veh64 = vehicles.astype(np.int64)
    bounds64 = bounds.astype(np.int64)
    offsets = np.ascontiguousarray(state.offsets)
    data = np.ascontiguousarray(state.data)
    carry = np.array([0.0, 0.0, 0.0, -1.0, 0.0])
    n_groups = bounds.size - 1
    # chunks of about PROGRESS_EVENTS surfacings, progress lines between them
    stops = np.unique(np.r_[np.searchsorted(bounds64, np.arange(_guards.PROGRESS_EVENTS, e,
                                                                _guards.PROGRESS_EVENTS)),
                            n_groups])
    g_begin = 0
    fail_group = fail_vehicle = -1
    for g_end in stops:
        g_end = int(min(max(g_end, g_begin + 1), n_groups))
        fail_group, fail_vehicle = run_timetable(
            times, veh64, bounds64, centers, vels, offsets, state.indptr, state.indices, data,
            state.gain, state.x_rec, state.t_rec, state.u, state.extrapolate, t_s, out_samples,
            out_svel, out_pos, out_vel, out_int, out_old, qarr, use_q, g_begin, g_end, carry,
            _guards.STATE_LIMIT)
        if fail_group >= 0 or g_end >= n_groups:
            break
        progress.update(float(group_times[g_end - 1]), int(bounds64[g_end]))
        g_begin = g_end
    n_inc, first_inc, s_idx = int(carry[2]), float(carry[3]), int(carry[4])
    extra = {"lyapunov_checked": bool(use_q)}
    if use_q:
        extra |= {"lyapunov_increases": int(n_inc),
                  "lyapunov_first_increase": float(first_inc) if n_inc else None}
    if fail_group >= 0:
        end = int(bounds64[fail_group + 1])
        t_fail = float(group_times[fail_group])
        full = EventTable(time=times[:end], vehicle=veh64[:end], position=out_pos[:end],
                          velocity=out_vel[:end], interval=out_int[:end],
                          clamp=np.zeros(end, np.int8), oldest_record=out_old[:end])
        extra["_failure"] = _failure(full, t_fail, fail_vehicle, "compiled timetable kernel")
        extra["horizon_reached"] = t_fail
        events = _events_before(full, t_fail)
        t_s, out_samples, out_svel = t_s[:s_idx], out_samples[:s_idx], out_svel[:s_idx]
    else:
        events = EventTable(time=times, vehicle=veh64, position=out_pos,
                            velocity=out_vel, interval=out_int,
                            clamp=np.zeros(e, np.int8), oldest_record=out_old)
    ref = scenario.formation.positions(t_s)
    return t_s, out_samples, out_svel, ref, events, extra


# ------------------------------------------------------------------ reference loop
def _event_sets(state, model, triggered):
    """Who uploads, who recomputes its control, who recomputes its next time, for
    vehicles ``triggered`` whose time came (read from the model's flags)."""
    up = triggered
    if model.neighbours_upload:
        up = state.neighbour_union(triggered)
    upd = state.neighbour_union(triggered) if model.neighbours_update else up
    upd = np.union1d(upd, up)
    resched = state.neighbour_union(upd) if model.reschedule_neighbours else upd
    return up, upd, resched


def _run_reference(scenario, state, model, progress, max_rows=None):
    """Plain heap loop: every model, every rule (a user rule's ``schedule`` written in
    Python included). Returns the same as the compiled loops.

    After every event the updated vehicles' positions and velocities must satisfy
    ``|x|, |u| <= STATE_LIMIT`` (else the run stops: ``extra["_failure"]``), and the
    events table stays below ``max_rows`` rows (else ``extra["_limit"]``). An
    accumulation of events (:mod:`optform.sim._accumulation`) stops the run before the
    event at which it is detected; a trigger rule's parts are audited as in the compiled
    loop (:mod:`optform.sim._kernel_triggered`)."""
    from ..comm import TriggerRule
    from ._accumulation import (
        accumulation_stats,
        deadlock_alias,
        detector_state,
        extrapolate,
        note_trigger,
    )
    from ._vcheck import (
        ACC0,
        LYAPUNOV_CHECK_LIMIT,
        NOISE,
        QMatrix,
        audit_ball,
        audit_dict,
        audit_interval,
        audit_monotone,
        audit_rows,
        is_increase,
        vdot_at,
    )

    n, dim = state.n, state.dim
    horizon = scenario.horizon
    check_v = state.lyapunov_matrices is not None and n <= LYAPUNOV_CHECK_LIMIT
    q = QMatrix(state.lyapunov_matrices) if check_v else None
    deadband = np.asarray(model.deadband(n), dtype=float)
    from_broadcast = bool(model.control_from_broadcast)
    cols = {k: [] for k in ("time", "vehicle", "position", "velocity", "interval", "clamp",
                            "oldest_record", "role")}
    sample_t = np.linspace(0.0, horizon, max(int(scenario.samples), 2))
    samples, sample_vel, sample_at = [], [], []
    event_times = []
    version = np.zeros(n, np.int64)
    heap: list = []
    clamp_now = np.zeros(n, np.int8)
    last_row = np.zeros(n)
    stats = {"lyapunov_checked": bool(check_v), "lyapunov_increases": 0,
             "lyapunov_first_increase": None, "accumulation": None}
    s_idx = 0
    n_events = 0
    limit = _guards.STATE_LIMIT
    max_rows = np.iinfo(np.int64).max if max_rows is None else int(max_rows)
    health = {"fail": None, "limit": None}
    # accumulation detector and the audits of the rule's parts
    rule = model if isinstance(model, TriggerRule) else None
    if rule is not None:
        parts, acc_prm = _part_audit_data(state, rule)
    else:
        from ..comm import LoopData
        from ._accumulation import detector_params

        parts = None
        acc_prm = detector_params(state.gain, float(LoopData.from_state(state).row_sum.max()))
    det = detector_state(n)
    parts_acc = [ACC0, ACC0, ACC0]  # the parts' audits (monotone, ball, min_interval)
    rule_lo = rule.prepare(state)[1] if rule is not None else np.zeros(n)
    do_ball = parts is not None and bool(np.isfinite(parts["radius"]).any())
    do_mini = parts is not None and bool((parts["h_min"] > 0).any() or (parts["travel"] > 0).any())
    mono = {"plain": parts is not None and not parts["monotone_w"] and not parts["slack"].any(),
            "slack": 0.0 if parts is None else float(parts["slack"][~state.idle].sum()),
            "w": bool(parts and parts["monotone_w"]), "v0": -1.0, "int": 0.0, "t": 0.0}
    speed = np.zeros(n)

    def emit_samples(upto):
        nonlocal s_idx
        while s_idx < sample_t.size and sample_t[s_idx] <= upto:
            sample_at.append(sample_t[s_idx])
            samples.append(state.positions(sample_t[s_idx]))
            sample_vel.append(state.u.copy())
            s_idx += 1

    def note_increase(t, left=False, first=False):
        center = np.asarray(state.path.center(t), dtype=float)
        # just before an event the held velocities meet the path's velocity of the
        # segment that ends there (the left limit at a path break)
        ff = state.feedforward(np.nextafter(t, -np.inf) if left and t > 0 else t)
        vdot, v, noise = vdot_at(float(t), q.indptr, q.indices, q.data, q.consensus,
                                 state.x_rec, state.t_rec, state.u, state.offsets, center, ff)
        inc = is_increase(vdot, v, noise, state.gain, q.rmax)
        if inc:
            stats["lyapunov_increases"] += 1
            if stats["lyapunov_first_increase"] is None:
                stats["lyapunov_first_increase"] = float(t)
        if first:
            mono["v0"] = float(v)
        if parts is not None and mono["plain"]:  # the part is the V' test: its worst excess
            c, b, f, w, _ = parts_acc[0]
            ex = (vdot - NOISE * noise) / (state.gain * q.rmax * max(v, 1e-300))
            parts_acc[0] = (c + 1.0, b + inc, f if f >= 0 or not inc else float(t), max(w, ex),
                            -1.0)
        elif parts is not None:
            parts_acc[0] = audit_monotone(
                parts_acc[0], float(t), vdot, v, noise, state.gain, q.rmax, mono["slack"],
                mono["w"], mono["v0"], mono["int"] + state.gain * mono["slack"] * (t - mono["t"]),
                inc)

    def audit_balls(vehicles, t):
        center = np.asarray(state.path.center(t), dtype=float)
        for v in vehicles:
            parts_acc[1] = audit_ball(parts_acc[1], int(v), float(t), state.indptr,
                                      state.indices, state.data, state.x_rec, state.t_rec,
                                      state.u, state.offsets, center, float(parts["radius"][v]))

    def process(up, upd, t, first=False, trig=()):
        nonlocal n_events
        emit_samples(t)
        if parts is not None:
            mono["int"] += state.gain * mono["slack"] * (t - mono["t"])
            mono["t"] = t
        if check_v and not first:
            note_increase(t, left=True)
        if do_mini and not first:
            for v in trig:
                if clamp_now[v] <= 1:
                    parts_acc[2] = audit_interval(
                        parts_acc[2], int(v), float(t), float(t - state.t_hat[v]),
                        float(parts["h_min"][v]), float(parts["travel"][v]), float(speed[v]))
        is_up = np.isin(upd, up)
        interval = np.full(upd.size, np.nan) if first else t - last_row[upd]
        oldest = np.array([t - state.t_hat[state.neighbors(i)].min()
                           if state.neighbors(i).size else 0.0 for i in upd])
        was_idle = state.idle[upd].copy()
        state.apply_event(up, upd, t, from_broadcast=from_broadcast, deadband=deadband)
        last_row[upd] = t
        if parts is not None:
            if not mono["plain"] and np.any(state.idle[upd] != was_idle):
                mono["slack"] = float(parts["slack"][~state.idle].sum())
            if do_mini:
                spd = np.sqrt(np.sum((state.u[upd] - state.feedforward(t)) ** 2, axis=1))
                speed[upd] = np.where(is_up, spd, np.maximum(speed[upd], spd))
        with np.errstate(invalid="ignore"):
            ok = ((np.abs(state.x_rec[upd]) <= limit) & (np.abs(state.u[upd]) <= limit)).all(axis=1)
        if not ok.all():
            health["fail"] = (float(t), int(upd[np.flatnonzero(~ok)[0]]))
        if do_ball and health["fail"] is None and (state.idle.any() or was_idle.any()):
            near = state.neighbour_union(upd)
            idle_pre = np.zeros(n, bool)
            idle_pre[upd] = was_idle
            audit_balls(near[state.idle[near] | idle_pre[near]], t)
        if check_v and health["fail"] is None:
            note_increase(t, first=first)
        cols["time"].append(np.full(upd.size, t))
        cols["vehicle"].append(upd.copy())
        cols["position"].append(state.x_rec[upd].copy())
        cols["velocity"].append(state.u[upd].copy())
        cols["interval"].append(interval)
        cols["clamp"].append(clamp_now[upd].copy())
        cols["oldest_record"].append(oldest)
        cols["role"].append(np.where(is_up, 0, 1).astype(np.int8))
        event_times.append(t)
        n_events += upd.size

    def push(sched):
        state.next_t[sched.vehicles] = sched.times
        for v, tn, c in zip(sched.vehicles, sched.times, sched.clamp, strict=True):
            version[v] += 1
            clamp_now[v] = c
            if np.isfinite(tn):
                heapq.heappush(heap, (float(tn), int(v), int(version[v])))

    def breached(sched, t):
        """The rule reports that it cannot honour its condition from ``t`` on (where
        tau_min holds the vehicle, or will, it breaks it by design: clamp_schedule has
        scheduled it at once, i.e. at tau_min)."""
        if sched.breach is None or not np.any(sched.breach > 0):
            return False
        bad = sched.breach > 0
        vs = sched.vehicles
        held = (rule_lo[vs] > 0) & ((state.t_hat[vs] == t) | (clamp_now[vs] == 1))
        if not np.any(bad & ~held):
            return False
        who = sched.vehicles[bad & ~held]
        t_star = max(extrapolate(int(w), float(t), det) for w in who)
        stats["accumulation"] = accumulation_stats(3, t_star, who, det)
        return True

    everyone = np.arange(n, dtype=np.int64)
    process(everyone, everyone, 0.0, first=True)
    if health["fail"] is None:
        sched = model.schedule(state, everyone, 0.0)
        if not breached(sched, 0.0):
            push(sched)
    while heap and health["fail"] is None and stats["accumulation"] is None:
        t, v, ver = heapq.heappop(heap)
        if ver != version[v]:
            continue
        if t > horizon:
            break
        triggered = [v]
        while heap and heap[0][0] == t:
            _, v2, ver2 = heapq.heappop(heap)
            if ver2 == version[v2]:
                triggered.append(v2)
        trig = np.unique(np.asarray(triggered, dtype=np.int64))
        found = [(int(c), ts, int(w)) for w in trig
                 for c, ts in [note_trigger(int(w), float(t), det, acc_prm)] if c > 0]
        if found:  # an accumulation: stop before recording this event
            cause = min(c for c, _, _ in found)
            t_star = max(ts for _, ts, _ in found)
            stats["accumulation"] = accumulation_stats(cause, min(t_star, horizon),
                                                       [w for _, _, w in found], det)
            break
        up, upd, resched = _event_sets(state, model, trig)
        if n_events + upd.size > max_rows:
            health["limit"] = float(t)
            break
        process(up, upd, t, trig=trig)
        if health["fail"] is not None:
            break
        sched = model.schedule(state, resched, t)
        if breached(sched, t):
            break
        push(sched)
        progress.update(t, n_events)
    acc = stats["accumulation"]
    last_t = event_times[-1] if event_times else 0.0
    horizon_end = max(acc["time"], last_t) if acc else horizon
    stopped = health["fail"][0] if health["fail"] else health["limit"]
    if stopped is not None:
        horizon_end = stopped
    if stopped is None and horizon_end > last_t:
        # V' is linear and |z_i| convex between events: the far end of the last interval
        if check_v and (acc is None or acc["cause"] != "condition not honoured in float64"):
            note_increase(horizon_end, left=True)
        if do_ball:
            audit_balls(np.flatnonzero(state.idle), horizon_end)
    emit_samples(horizon_end)  # after an accumulation the samples stop where the run stopped
    cat = lambda k, shape: np.concatenate(cols[k]) if cols[k] else np.zeros(shape)  # noqa: E731
    events = EventTable(time=cat("time", 0), vehicle=cat("vehicle", 0).astype(np.int64),
                        position=cat("position", (0, dim)), velocity=cat("velocity", (0, dim)),
                        interval=cat("interval", 0), clamp=cat("clamp", 0).astype(np.int8),
                        oldest_record=cat("oldest_record", 0),
                        role=cat("role", 0).astype(np.int8))
    t_s = np.asarray(sample_at)
    pos = np.asarray(samples).reshape(-1, n, dim)
    vel = np.asarray(sample_vel).reshape(-1, n, dim)
    ev_t = np.asarray(event_times)
    if health["fail"] is not None:
        t_fail, veh = health["fail"]
        stats["_failure"] = _failure(events, t_fail, veh, "reference loop")
        events = _events_before(events, t_fail)
        ev_t = ev_t[ev_t < t_fail]
    elif health["limit"] is not None:
        stats["_limit"] = {"time": health["limit"], "rows": n_events, "max_rows": max_rows}
    t_s, pos, vel = _add_event_samples(events, scenario.initial, ev_t, t_s, pos, vel, n)
    stats["deadlock"] = deadlock_alias(acc)
    stats["audit"] = (None if parts is None else
                      _audit_stats(audit_dict(audit_rows(*parts_acc), parts["kinds"]),
                                   check_v))
    stats["horizon_reached"] = float(horizon_end)
    ref = scenario.formation.positions(t_s)
    return t_s, pos, vel, ref, events, stats


def _add_event_samples(events, initial, ev_t, t_s, pos, vel, n):
    """Add the event instants to the samples of small runs (exact kinks in plots)."""
    if 0 < ev_t.size * n <= SAMPLE_EVENT_LIMIT:
        extra_t = np.setdiff1d(ev_t, t_s)
        if extra_t.size:
            tr = PiecewiseLinear(events, initial)
            allt = np.r_[t_s, extra_t]
            order = np.argsort(allt, kind="stable")
            pos = np.concatenate([pos, tr.positions(extra_t)])[order]
            vel = np.concatenate([vel, tr.velocities(extra_t)])[order]
            t_s = allt[order]
    return t_s, pos, vel


# ------------------------------------------------------------------ compiled self-triggered
def _path_pieces(path, horizon, dim):
    """``(tb, cb, vb)``: start times, centres and velocities of the segments of a
    piecewise-linear path on ``[0, horizon]``, or None for a smooth path."""
    if not getattr(path, "piecewise_linear", False):
        return None
    breaks = np.asarray(path.turn_times(horizon), dtype=float)
    tb = np.unique(np.r_[0.0, breaks[(breaks > 0) & (breaks <= horizon)]])
    cb = np.atleast_2d(path.center(tb)).reshape(-1, dim).astype(float)
    vb = np.atleast_2d(path.velocity(tb)).reshape(-1, dim).astype(float)
    return tb, cb, vb


def _part_audit_data(state, rule):
    """``(part data of the rule's guarantee, detector parameters)`` for an event loop."""
    from ..comm import LoopData
    from ._accumulation import detector_params

    loop = LoopData.from_state(state)

    def v0():  # V(0) = 1/2 sum_axes e^T M e of the initial positions (rounded up)
        e = state.errors(0.0)
        v = 0.5 * sum(float(e[:, k] @ (m @ e[:, k])) for k, m in enumerate(state.matrices))
        return max(v, 0.0) * (1.0 + 1e-9)

    parts = rule.part_data(loop, v0)
    return parts, detector_params(state.gain, float(loop.row_sum.max()))


def _run_triggered(scenario, state, rule, progress, max_rows=None):
    """The compiled loop of :mod:`optform.sim._kernel_triggered` for a built-in rule
    (health check, row limit, accumulation detector and audits as in
    :func:`_run_reference`)."""
    from ._accumulation import accumulation_stats, deadlock_alias, detector_state
    from ._kernel_triggered import run_triggered
    from ._vcheck import LYAPUNOV_CHECK_LIMIT, QMatrix, audit_dict, new_audit

    n, dim = state.n, state.dim
    pieces = _path_pieces(state.path, scenario.horizon, dim)
    data, lo, hi = rule.prepare(state)
    state.ensure_extra(data.extra)
    check_v = state.lyapunov_matrices is not None and n <= LYAPUNOV_CHECK_LIMIT
    q = QMatrix(state.lyapunov_matrices if check_v else state.matrices)
    c = QMatrix(state.matrices)
    parts, acc_prm = _part_audit_data(state, rule)
    flags = np.array([rule.neighbours_upload, rule.neighbours_update, rule.reschedule_neighbours,
                      rule.control_from_broadcast, rule.needs_lyapunov, check_v,
                      parts["monotone_w"], bool(np.isfinite(parts["radius"]).any()),
                      bool((parts["h_min"] > 0).any() or (parts["travel"] > 0).any())],
                     dtype=np.bool_)
    breaks = state.path_breaks() if rule.clamp.at_path_breaks else np.zeros(0)
    if progress.enabled and n >= 10_000:
        print(f"[{scenario.name}] compiled self-triggered loop: {n} vehicles, rule "
              f"{rule.rule_name!r}", file=sys.stderr)
    gp = np.array(data.gp, dtype=float)
    det = detector_state(n)
    aud = new_audit()
    out = run_triggered(
        rule.kernel, flags, float(scenario.horizon), state.gain, state.indptr, state.indices,
        np.ascontiguousarray(state.data), state.t_rec, state.x_rec, state.u, state.t_hat,
        state.e_hat, state.zhat, state.idle, state.next_t, state.extra,
        np.ascontiguousarray(state.offsets, dtype=float), *pieces,
        np.ascontiguousarray(data.vp, dtype=float), gp,
        np.asarray(rule.deadband(n), dtype=float), lo, hi, np.asarray(breaks, dtype=float),
        q.indptr, q.indices, q.data, q.consensus, q.rmax, c.indptr, c.indices, c.data,
        c.consensus, c.rmax, acc_prm, det, parts["slack"], parts["radius"], parts["h_min"],
        parts["travel"], aud, 16 * n + 1024, LYAPUNOV_CHECK_LIMIT, _guards.STATE_LIMIT,
        np.iinfo(np.int64).max if max_rows is None else int(max_rows))
    (rows, ev_t, ev_v, ev_p, ev_u, ev_i, ev_c, ev_o, ev_r, n_inc, first_inc, acc_c, acc_t,
     acc_v, status, st_t, st_v, t_end) = out
    events = EventTable(time=ev_t, vehicle=ev_v, position=ev_p, velocity=ev_u, interval=ev_i,
                        clamp=ev_c, oldest_record=ev_o, role=ev_r)
    acc = None
    if acc_c > 0:
        acc = accumulation_stats(int(acc_c), float(t_end), np.flatnonzero(acc_v), det)
    end = float(t_end)
    stats = {}
    if status == 1:
        stats["_failure"] = _failure(events, st_t, st_v, "compiled self-triggered loop")
        events = _events_before(events, st_t)
    elif status == 2:
        stats["_limit"] = {"time": float(st_t), "rows": int(rows), "max_rows": int(max_rows)}
    t_s = np.linspace(0.0, scenario.horizon, max(int(scenario.samples), 2))
    t_s = t_s[t_s <= end]
    traj = PiecewiseLinear(events, scenario.initial)
    pos, vel = traj.positions(t_s), traj.velocities(t_s)
    ev_times = np.unique(events.time)
    t_s, pos, vel = _add_event_samples(events, scenario.initial, ev_times, t_s, pos, vel, n)
    stats |= {"lyapunov_checked": bool(check_v),
              "lyapunov_increases": int(n_inc) if check_v else 0,
              "lyapunov_first_increase": float(first_inc) if n_inc else None,
              "accumulation": acc, "deadlock": deadlock_alias(acc),
              "audit": _audit_stats(audit_dict(aud, parts["kinds"]), check_v),
              "horizon_reached": end}
    ref = scenario.formation.positions(t_s)
    return t_s, pos, vel, ref, events, stats


def _audit_stats(audit: dict, check_v: bool) -> dict:
    """``stats["audit"]``: the monotone part is checked only where ``V'`` is (else
    ``checked`` 0 and a note)."""
    mono = audit.get("monotone")
    if mono is not None and not check_v:
        mono["note"] = ("not checked: no sound V for this law and graph, or N above "
                        "LYAPUNOV_CHECK_LIMIT")
    return audit


# ------------------------------------------------------------------ entry point
def simulate(scenario, *, engine: str | None = None, progress: bool | None = None,
             allow_large: bool = False) -> Result:
    """Simulate a scenario exactly, event to event, and return a frozen :class:`Result`.

    Parameters
    ----------
    scenario : Scenario
        What to simulate (topology, formation, law, gain, communication, horizon).
    engine : {"auto", "compiled", "reference"}, optional
        ``"compiled"`` runs state-independent timetables in the numba kernel,
        ``"reference"`` the plain Python heap loop; ``"auto"`` (default, or
        ``scenario.engine``) picks the kernel where it applies.
    progress : bool, optional
        Print periodic progress lines on stderr (default: for runs over ~2 s).
    allow_large : bool
        Run even when the estimated memory or work exceeds the documented limits of
        :mod:`optform.sim._guards` (default False: refuse before allocating).

    Returns
    -------
    Result
        ``t (T,)``, ``positions (T, N, d)``, ``references (T, N, d)``, the events
        table and statistics; see :class:`Result`. Among the keys of its schema,
        ``stats`` holds ``margin_check`` (what the check before the run found, or why it
        was skipped), ``memory_estimate_bytes``, ``numerically_finite`` (every sampled
        error is finite) and ``error_growing`` (the error at the end exceeds the error at
        t = 0, or is not finite; then ``convergence_time`` is None); for a trigger rule
        ``accumulation`` (the run stopped at an accumulation point of events t*, nothing
        recorded after it: :mod:`optform.sim._accumulation`) and ``audit`` (each part of
        the rule's guarantee checked at every event).

    Raises
    ------
    NumericalError
        The state became non-finite, or beyond ``STATE_LIMIT`` (its squares overflow), at
        some time: the message names the time and the vehicle; ``.partial`` is the
        Result up to the failure, ``.events`` the events table up to it.
    SizeLimitError
        The estimated memory (samples x N x d, events of a fixed timetable) or the work of
        the continuous closed form exceeds its documented limit, before anything large is
        allocated (or, for a self-triggered rule, the events table reached the memory
        limit: ``.partial`` keeps the run so far). The message names the estimate, the
        limit and ``allow_large=True``.

    Warns
    -----
    MarginWarning
        Before running, when the parameters lie outside a margin the toolkit can compute
        (up to ``MARGIN_CHECK_LIMIT`` vehicles): a common period at or above ``tau*``, an
        unstable continuous loop, individual periods that are unstable (exact monodromy)
        or not certified (the sufficient bound fails).

    Notes
    -----
    The closed loop is ``e' = -K M e`` with ``M`` of the chosen law; under sampled
    communication vehicle ``i`` holds ``u_i = x_f'(t_k) - K sum_j M_ij (x_j - x_f,j)``
    computed from the hub at its surfacing ``t_k`` (docs/corrections.md, D2). A common period
    gives exactly ``e_{k+1} = (I - tau K M) e_k``.
    """
    from ..comm import CommonPeriod, SampledModel, TriggerRule
    from ._scenario import ENGINES, Scenario

    if not isinstance(scenario, Scenario):
        from ..errors import InvalidParameterError

        raise InvalidParameterError(
            f"scenario={type(scenario).__name__} is invalid: expected an optform.Scenario "
            "(build one, or load a TOML file with optform.load_scenario)")
    if not isinstance(allow_large, bool | np.bool_):
        from ..errors import InvalidParameterError

        raise InvalidParameterError(
            f"allow_large={allow_large!r} is invalid: expected True or False")
    from .._validation import check_bool, check_choice

    if engine is not None:  # None: the scenario's own (validated by Scenario)
        check_choice("engine", engine, ENGINES)
    if progress is not None:
        check_bool("progress", progress)
    scenario = scenario.resolved()
    engine = engine or scenario.engine
    show = True if progress is None else bool(progress)
    prog = _Progress(show, scenario.horizon, scenario.name)
    t0 = _time.perf_counter()
    _guards.check_initial_state(scenario)
    model = scenario.communication
    n, dim = scenario.n, scenario.initial.shape[1]
    reference_loop = not HAVE_NUMBA or engine == "reference"
    memory = _memory_estimate(scenario, model, n, dim, reference_loop, allow_large)
    matrices = scenario.law.matrices(scenario.topology, scenario.formation.points,
                                     scenario.pinning)
    try:
        qs = scenario.law.lyapunov_matrices(scenario.topology, scenario.formation.points,
                                            scenario.pinning)
    except Exception:  # noqa: BLE001 - V undefined for this law/formation: not checked
        qs = None
    if scenario.topology.directed:
        qs = None  # the sound V of each law is proven for undirected graphs only
    if qs is not None and hasattr(model, "lyapunov_matrices"):
        # a rule proven with another V (dfj: 1/2 e^T M e) says which one it certifies
        qs = model.lyapunov_matrices(matrices, qs)
    state = EngineState(scenario, matrices, qs)
    model.validate(state.n)
    traj = forms = spectra = None
    if model.continuous or isinstance(model, CommonPeriod):
        forms = _symmetric_forms(scenario, matrices)
    if model.continuous:
        traj = _continuous_trajectory(scenario, matrices, forms, allow_large)
        spectra = traj.spectra()
    messages, margin_note = _guards.margin_check(scenario, matrices, forms, spectra)
    for text in messages:
        warnings.warn(text, MarginWarning, stacklevel=2)
    if model.continuous:
        t, pos, vel, ref, events, extra = _run_continuous(scenario, state, traj, prog)
        used = "closed-form"
    elif isinstance(model, SampledModel):
        table = model.fixed_schedule(state.n, scenario.horizon)
        use_kernel = table is not None and engine in ("auto", "compiled") and HAVE_NUMBA
        triggered = (table is None and isinstance(model, TriggerRule) and HAVE_NUMBA
                     and engine in ("auto", "compiled") and model.extrapolate
                     and _path_pieces(state.path, scenario.horizon, state.dim) is not None)
        if engine == "compiled" and not (use_kernel or triggered):
            raise SimulationError(
                f"engine='compiled' needs numba and either a state-independent timetable or a "
                f"built-in trigger rule (extrapolated downloads) on a piecewise-linear path; "
                f"model {model.name!r} has neither (use engine='reference')")
        if table is not None:  # a user's model may give a timetable no estimate knew
            memory = max(memory, _memory_estimate(scenario, model, n, dim, not use_kernel,
                                                  allow_large, events=table[0].size))
        if use_kernel:
            t, pos, vel, ref, events, extra = _run_compiled(scenario, state, *table, prog)
            used = "compiled"
        elif triggered:
            t, pos, vel, ref, events, extra = _run_triggered(
                scenario, state, model, prog, max_rows=_guards.max_rows(dim, allow_large))
            used = "compiled"
        else:
            t, pos, vel, ref, events, extra = _run_reference(
                scenario, state, model, prog, max_rows=_guards.max_rows(dim, allow_large, True))
            used = "reference"
    else:
        raise SimulationError(f"communication={model!r} is not a communication model")
    extra = dict(extra)
    failure, limit = extra.pop("_failure", None), extra.pop("_limit", None)
    extra.update(engine=used, engine_time_s=_time.perf_counter() - t0,
                 margin_check=margin_note, memory_estimate_bytes=int(memory))
    if failure is not None or limit is not None:
        stop = failure["time"] if failure is not None else limit["time"]
        extra["horizon_reached"] = float(stop)
        if failure is not None:  # the samples strictly before the failure, in every engine
            keep = t < stop
            t, pos, vel, ref = t[keep], pos[keep], vel[keep], ref[keep]
        partial = None
        if t.size:
            partial = _assemble(scenario, state, qs, matrices, traj, t, pos, vel, ref, events,
                                extra, t0)
        if failure is not None:
            raise NumericalError(
                _guards.unhealthy_message(failure["time"], failure["vehicle"],
                                          failure["position"], failure["velocity"],
                                          failure["where"]),
                time=failure["time"], vehicle=failure["vehicle"], events=failure["events"],
                partial=partial)
        raise SizeLimitError(
            f"the events table of this run reached {limit['rows']} rows at t = "
            f"{limit['time']:.6g} s (limit {limit['max_rows']} rows: MEMORY_LIMIT = "
            f"{_guards.human_bytes(_guards.MEMORY_LIMIT)} of optform.sim._guards at "
            f"{_guards.event_bytes(dim, used == 'reference')} bytes per row); the run so far is "
            f"in .partial; {_guards.ALLOW_LARGE_HINT}",
            estimate=float(limit["rows"]), limit=float(limit["max_rows"]), quantity="events",
            partial=partial)
    result = _assemble(scenario, state, qs, matrices, traj, t, pos, vel, ref, events, extra, t0)
    if scenario.vehicles is not None:
        # the vehicle layer ([P] Figs 5-6): unicycles chase the exact references
        import dataclasses

        from ..tracking import track_from_dict

        tracking = track_from_dict(result, scenario.vehicles)
        result = dataclasses.replace(result, tracking=tracking)
    return result


def _memory_estimate(scenario, model, n, dim, reference_loop, allow_large, events=None):
    """Peak bytes of the arrays of a run (samples and, for a fixed timetable, events),
    refused above ``MEMORY_LIMIT`` unless ``allow_large``; see :mod:`optform.sim._guards`."""
    samples = max(int(scenario.samples), 2)
    if events is None and not model.continuous:
        events = _guards.estimate_events(model, n, scenario.horizon)
    n_events = 0.0 if events is None else float(events)
    t_out = samples + (min(n_events, SAMPLE_EVENT_LIMIT / max(n, 1)) if n_events else 0)
    sample_bytes = _guards.SAMPLE_ARRAYS * 8.0 * t_out * n * dim
    ev_bytes = n_events * _guards.event_bytes(dim, reference_loop)
    total = sample_bytes + ev_bytes
    grid = f"{samples}" if t_out == samples else (
        f"({samples} grid points + up to {int(t_out - samples)} event instants)")
    parts = [f"samples = {grid} x N = {n} x d = {dim} ({_guards.human_bytes(sample_bytes)} in "
             f"{_guards.SAMPLE_ARRAYS} such arrays)"]
    if n_events:
        parts.append(f"{n_events:.4g} surfacings of its timetable "
                     f"({_guards.human_bytes(ev_bytes)}, counted from the horizon and periods)")
    _guards.check_size("memory", total, _guards.MEMORY_LIMIT, "bytes",
                       f"scenario {scenario.name!r}: " + " and ".join(parts), allow_large)
    return total


def _symmetric_forms(scenario, matrices):
    """``[(S, s), ...]`` with ``M = diag(s) S diag(s)^-1`` per axis: ``(M, 1)`` where ``M``
    is symmetric itself (no law call), else the law's ``symmetric_forms`` (or None)."""
    mats = [sp.csr_array(m) for m in matrices]
    if all(m.nnz == 0 or abs(m - m.T).max() == 0 for m in mats):
        return [(m, np.ones(m.shape[0])) for m in mats]
    try:
        return scenario.law.symmetric_forms(scenario.topology, scenario.formation.points,
                                            scenario.pinning)
    except Exception:  # noqa: BLE001 - no symmetric form: the dense/sparse solutions
        return None


def _continuous_trajectory(scenario, matrices, forms, allow_large):
    """The closed form of continuous communication, its work checked before it runs."""
    traj = ContinuousTrajectory(matrices, scenario.gain, scenario.formation, scenario.initial,
                                forms=forms)
    samples = max(int(scenario.samples), 2)
    work = traj.work(samples, scenario.horizon)
    how = ", ".join(sorted({traj.method(k) for k in range(len(matrices))}))
    _guards.check_size(
        "work", work, _guards.CONTINUOUS_WORK_LIMIT, "flop",
        f"scenario {scenario.name!r}: the closed form of continuous communication ({how}) "
        f"over {samples} samples of N = {scenario.n} vehicles, horizon {scenario.horizon:g} s, "
        f"K = {scenario.gain:g}", allow_large)
    return traj


def _assemble(scenario, state, qs, matrices, traj, t, pos, vel, ref, events, extra, t0):
    """V at the samples and the frozen Result (its health flags: _summary_stats)."""
    err = pos - ref
    lyap = None
    if qs is not None:
        qdiag = _diag_q(state) if state.stationary else None
        if qdiag is not None:
            lyap = 0.5 * np.einsum("tnk,nk->t", err * err, qdiag)
        else:
            lyap = 0.5 * sum(np.einsum("tn,tn->t", err[:, :, k], (q @ err[:, :, k].T).T)
                             for k, q in enumerate(qs))
    result = Result.build(scenario=scenario, t=t, positions=pos, velocities=vel,
                          references=ref, events=events, lyapunov=lyap, extra_stats=extra,
                          version=__version__, started=t0, matrices=matrices)
    if traj is not None:  # the closed form the engine sampled (its eigen-solve done once)
        import dataclasses

        result = dataclasses.replace(result, _exact=traj)
    return result
