"""Exact, scale-invariant check of whether ``V = 1/2 sum_axes e^T Q e`` increases.

Between events every velocity is held, so ``V'`` is linear in time and its sign
on an interval is decided at the interval's two ends. Both event loops and
:func:`lyapunov_audit` use the same test: an increase is counted at an event
time (just before or just after the updates) when

.. math:: V' > \\mathrm{RTOL}\\, K\\, r_{max}\\, V + \\mathrm{NOISE} \\sum_{ij} |e_i Q_{ij} \\dot e_j|

(``r_max = max_i sum_j |Q_ij|``): both sides scale as ``e^2``, so scaling a scenario
changes no count, and the second term is a bound on the round-off of ``V'``.
When ``Q 1 = 0`` (consensus: ``V`` vanishes on the agreement subspace) the
common component of ``e`` is removed first, so a converged fleet's large common
offset does not turn round-off into increases.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

try:
    from .._jit import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        def wrap(fn):
            return fn

        return wrap(args[0]) if args and callable(args[0]) else wrap

__all__ = ["RTOL", "NOISE", "QMatrix", "vdot_at", "is_increase", "LYAPUNOV_CHECK_LIMIT",
           "lyapunov_audit", "PART_RTOL", "AUDIT_PARTS", "ACC0", "z_norm", "audit_note",
           "new_audit", "audit_rows", "audit_dict", "audit_monotone", "audit_ball",
           "audit_interval", "guarantee_audit"]

#: relative size below which a positive V' is not counted (times K r_max V)
RTOL = 1e-9
#: round-off allowance of the computed V' (times sum |e_i Q_ij edot_j|)
NOISE = 64.0 * np.finfo(float).eps
#: the engines check V' at every event up to this many vehicles (the check is O(nnz))
LYAPUNOV_CHECK_LIMIT = 2000


class QMatrix:
    """``Q`` per axis on one CSR pattern: ``indptr``, ``indices``, ``data (nnz, d)``,
    whether ``Q 1 = 0`` on every axis, and ``r_max``."""

    def __init__(self, matrices):
        mats = [sp.csr_array(m) for m in matrices]
        pattern = abs(mats[0])
        for m in mats[1:]:
            pattern = pattern + abs(m)
        pattern = sp.csr_array(pattern)
        pattern.sort_indices()
        n = pattern.shape[0]
        rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
        self.indptr = pattern.indptr.astype(np.int64)
        self.indices = pattern.indices.astype(np.int64)
        self.data = np.column_stack(
            [np.asarray(m[rows, self.indices]).ravel() for m in mats]).astype(float)
        scale = max(float(abs(m).max()) if m.nnz else 0.0 for m in mats) or 1.0
        self.consensus = all(
            float(np.abs(np.asarray(m.sum(axis=1)).ravel()).max()) <= 1e-12 * scale for m in mats)
        self.rmax = max(float(np.asarray(abs(m).sum(axis=1)).max()) for m in mats)


@njit(cache=True, nogil=True)
def vdot_at(t, qp, qi, qd, consensus, x_rec, t_rec, u, offsets, center, ff):
    """``(V'(t), V(t), noise)`` with every vehicle holding ``u`` (right derivative)."""
    n, d = x_rec.shape
    vdot = 0.0
    v = 0.0
    noise = 0.0
    for k in range(d):
        mean = 0.0
        if consensus:
            for i in range(n):
                mean += (x_rec[i, k] + u[i, k] * (t - t_rec[i])) - (offsets[i, k] + center[k])
            mean /= n
        for i in range(n):
            ei = (x_rec[i, k] + u[i, k] * (t - t_rec[i])) - (offsets[i, k] + center[k]) - mean
            qe = 0.0
            qde = 0.0
            for p in range(qp[i], qp[i + 1]):
                j = qi[p]
                ej = (x_rec[j, k] + u[j, k] * (t - t_rec[j])) - (offsets[j, k] + center[k]) - mean
                dej = u[j, k] - ff[k]
                qe += qd[p, k] * ej
                qde += qd[p, k] * dej
                noise += abs(ei * qd[p, k] * dej)
            vdot += ei * qde
            v += 0.5 * ei * qe
    return vdot, v, noise


@njit(cache=True, nogil=True)
def is_increase(vdot, v, noise, gain, rmax):
    """The test of the module docstring."""
    return vdot > RTOL * gain * rmax * max(v, 0.0) + NOISE * noise and not math.isnan(vdot)


# ------------------------------------------------------------------ parts of a guarantee
#: the parts of a rule's guarantee the event loops audit, in the rows of their audit array
AUDIT_PARTS = ("monotone", "ball", "min_interval")
#: relative excess of a ball radius or a minimum interval counted as a violation (the
#: monotone part uses the scale-invariant test above)
PART_RTOL = 1e-9


@njit(cache=True, nogil=True)
def z_norm(i, t, indptr, indices, data, x_rec, t_rec, u, offsets, center):
    """``|z_i(t)|`` (Euclidean over axes, ``z = M e`` of the held records) at ``t``."""
    d = x_rec.shape[1]
    s = 0.0
    for k in range(d):
        z = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            z += data[p, k] * ((x_rec[j, k] + u[j, k] * (t - t_rec[j])) - (offsets[j, k] + center[k]))
        s += z * z
    return math.sqrt(s)


#: the empty accumulator of one part's audit: ``(checked, violations, first violation
#: time, worst excess, vehicle)`` (a tuple of floats the loops carry in registers)
ACC0 = (0.0, 0.0, -1.0, -math.inf, -1.0)


def new_audit() -> np.ndarray:
    """The loops' audit array: one row per part of :data:`AUDIT_PARTS`, the columns of
    :data:`ACC0`."""
    return np.array([ACC0] * len(AUDIT_PARTS), dtype=float)


@njit(cache=True, nogil=True)
def audit_note(acc, t, excess, violated, vehicle):
    """``acc`` with one more check at ``t`` (its relative ``excess``; ``violated``)."""
    c, b, f, w, v = acc
    c += 1.0
    if excess > w:
        w = excess
    if violated:
        b += 1.0
        if f < 0.0:
            f = t
            v = float(vehicle)
    return (c, b, f, w, v)


@njit(cache=True, nogil=True)
def audit_monotone(acc, t, vd, vv, noise, K, rmax, slack_act, mono_w, v_start, w_int, inc):
    """The monotone part at one check of ``V'``: ``V' <= K slack_act`` with
    :func:`is_increase`'s test (``inc``: that test on ``V'`` itself, reused when
    ``slack_act = 0``), or (``mono_w``) ``V <= V(0) + w_int`` (``w_int = K int
    sum_active slack``). Returns the new accumulator."""
    if mono_w:
        if v_start < 0.0:
            return acc
        ex = (vv - v_start - w_int) / max(v_start, 1e-300)
        return audit_note(acc, t, ex, ex > PART_RTOL, -1)
    vs = vd - K * slack_act  # the excess of is_increase's test, relative to K r_max V
    bad = inc if slack_act == 0.0 else is_increase(vs, vv, noise, K, rmax)
    return audit_note(acc, t, (vs - NOISE * noise) / (K * rmax * max(vv, 1e-300)), bad, -1)


@njit(cache=True, nogil=True)
def audit_ball(acc, v, t, indptr, indices, data, x_rec, t_rec, u, offsets, center, rad):
    """The ball part for idle vehicle ``v`` at ``t``."""
    if math.isinf(rad):
        return acc
    zn = z_norm(v, t, indptr, indices, data, x_rec, t_rec, u, offsets, center)
    ex = zn / rad - 1.0 if rad > 0.0 else (math.inf if zn > 0.0 else 0.0)
    return audit_note(acc, t, ex, ex > PART_RTOL, v)


@njit(cache=True, nogil=True)
def audit_interval(acc, v, t, interval, h, travel, speed):
    """The minimum-interval part for ``v``'s own trigger at ``t``."""
    bound = h
    if travel > 0.0 and speed > 0.0 and travel / speed > bound:
        bound = travel / speed
    if bound <= 0.0:
        return acc
    ex = 1.0 - interval / bound
    return audit_note(acc, t, ex, ex > PART_RTOL, v)


def audit_rows(*accs) -> np.ndarray:
    """The audit array (rows of :data:`AUDIT_PARTS`) from the parts' accumulators."""
    return np.array([tuple(float(x) for x in a) for a in accs], dtype=float)


def audit_dict(aud: np.ndarray, kinds) -> dict:
    """``stats["audit"]`` for the parts ``kinds`` of a guarantee from an audit array."""
    out = {}
    for k, kind in enumerate(AUDIT_PARTS):
        if kind not in kinds:
            continue
        checked, bad, first, worst, veh = aud[k]
        out[kind] = {"checked": int(checked), "violations": int(bad),
                     "first_violation": float(first) if bad else None,
                     "worst": float(worst) if checked and np.isfinite(worst) else None,
                     "vehicle": int(veh) if bad and veh >= 0 and kind != "monotone" else None}
    return out


def _replay_start(sc):
    """``(n, dim, x_rec, t_rec, u, offsets, path)``: the hub's records before the
    deployment of a resolved scenario (a replay of its events table starts there)."""
    n, dim = sc.initial.shape
    return (n, dim, np.array(sc.initial, dtype=float), np.zeros(n), np.zeros((n, dim)),
            np.ascontiguousarray(sc.formation.offsets, dtype=float), sc.formation.path)


def lyapunov_audit(scenario, result, matrices=None) -> dict:
    """Exact audit of ``V = 1/2 sum_axes e^T Q e`` over a run, from its events table alone.

    The events are replayed (each row sets the vehicle's record and held velocity); at
    every event time ``V'`` is evaluated just before and just after the updates, and at
    the end of the run, with the test of :func:`is_increase`. Because ``V'`` is linear
    between events, this decides every interval.

    Parameters
    ----------
    scenario : Scenario
    result : Result
        Of ``simulate(scenario)``.
    matrices : list of (N, N) arrays, optional
        ``Q`` per axis; default the symmetric part of the law's ``M`` (``1/2 x^T L x`` in
        consensus), the function the trigger rules are stated with.

    Returns
    -------
    dict
        ``checks`` (evaluations), ``increases``, ``first_increase`` (time or None),
        ``max_rate`` (largest ``V'`` relative to ``K r_max V``), ``V0``, ``V_end``.
    """
    sc = scenario.resolved()
    if matrices is None:
        mats = sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)
        matrices = [0.5 * (sp.csr_array(m) + sp.csr_array(m).T) for m in mats]
    q = QMatrix(matrices)
    ev = result.events
    n, dim, x_rec, t_rec, u, offsets, path = _replay_start(sc)
    end = float(result.stats.get("horizon_reached", sc.horizon))
    times = np.unique(ev.time)
    bounds = np.searchsorted(ev.time, times)
    bounds = np.r_[bounds, ev.time.size]
    out = {"checks": 0, "increases": 0, "first_increase": None, "max_rate": -np.inf,
           "V0": None, "V_end": None}

    def check(t, left=False):
        center = np.asarray(path.center(t), dtype=float).reshape(dim)
        tv = np.nextafter(t, -np.inf) if left and t > 0 else t  # left limit at a path break
        ff = np.asarray(path.velocity(tv), dtype=float).reshape(dim)
        vdot, v, noise = vdot_at(float(t), q.indptr, q.indices, q.data, q.consensus, x_rec,
                                 t_rec, u, offsets, center, ff)
        out["checks"] += 1
        scale = sc.gain * q.rmax * max(v, 1e-300)
        out["max_rate"] = max(out["max_rate"], vdot / scale)
        if is_increase(vdot, v, noise, sc.gain, q.rmax):
            out["increases"] += 1
            if out["first_increase"] is None:
                out["first_increase"] = float(t)
        return v

    v = None
    last = None
    for g, t in enumerate(times):
        if t > end:
            break
        if g > 0:
            check(t, left=True)
        rows = slice(bounds[g], bounds[g + 1])
        vs = ev.vehicle[rows]
        x_rec[vs] = ev.position[rows]
        t_rec[vs] = t
        u[vs] = ev.velocity[rows]
        v = check(t)
        last = t
        if g == 0:
            out["V0"] = v
    if last is not None and end > last:
        v = check(end, left=True)
    out["V_end"] = v
    return out


def guarantee_audit(scenario, result, rule=None) -> dict:
    """Replay audit of every part of a trigger rule's guarantee, from the events table
    alone (independent of the event loops' own audits, ``Result.stats["audit"]``).

    The rows are replayed (each sets its vehicle's record and held velocity); a vehicle
    is idle where the rule has a dead band and its held velocity equals the formation's
    (no correction). At every event time, before and after its rows, and at the end of
    the run:

    * monotone: ``V' <= K sum_active slack_i`` with the test of :func:`is_increase`
      (``V = 1/2 sum_axes e^T Q e``, ``Q`` the symmetric part of ``M``), or for a rule whose
      function is ``W``: ``V <= V(0) + K int sum_active slack_i``;
    * ball: ``|z_i| <= radius_i`` for every idle vehicle (``|z_i|`` is convex between
      events, so the event times decide it);
    * min_interval: every broadcast's interval since the vehicle's previous broadcast,
      where the rule chose it (the row's clamp code 0 or 1), against
      ``max(minimum_interval_i, minimum_travel_i / s_i)``; not checked (``checked`` 0 and
      a note) for a rule whose neighbours upload with the triggering vehicle, whose forced
      broadcasts the table does not tell from its own.

    Parameters
    ----------
    scenario : Scenario
    result : Result
        Of ``simulate(scenario)``.
    rule : TriggerRule, optional
        Default: the scenario's communication model.

    Returns
    -------
    dict
        Per part of the rule's guarantee, as ``stats["audit"]``: ``checked``,
        ``violations``, ``first_violation``, ``worst``, ``vehicle``.
    """
    from ..comm import LoopData, TriggerRule
    from ..errors import InvalidParameterError

    sc = scenario.resolved()
    rule = sc.communication if rule is None else rule
    if not isinstance(rule, TriggerRule):
        raise InvalidParameterError(
            f"rule={type(rule).__name__} is invalid: expected a trigger rule (the scenario's "
            "communication model is not one)")
    mats = [sp.csr_array(m) for m in sc.law.matrices(sc.topology, sc.formation.points,
                                                      sc.pinning)]
    loop = LoopData(tuple(mats), float(sc.gain))
    q = QMatrix([0.5 * (m + m.T) for m in mats])
    mq = QMatrix(mats)  # z = M e on its own pattern
    n, dim, x_rec, t_rec, u, offsets, path = _replay_start(sc)
    center0 = np.asarray(path.center(0.0), dtype=float).reshape(dim)
    _, v0, _ = vdot_at(0.0, q.indptr, q.indices, q.data, q.consensus, x_rec, t_rec, u, offsets,
                       center0, np.zeros(dim))
    parts = rule.part_data(loop, max(float(v0), 0.0) * (1.0 + 1e-9))
    eps = np.asarray(rule.deadband(n), dtype=float)
    k_gain = float(sc.gain)
    acc = [ACC0, ACC0, ACC0]
    ev = result.events
    end = float(result.stats.get("horizon_reached", sc.horizon))
    times = np.unique(ev.time)
    bounds = np.r_[np.searchsorted(ev.time, times), ev.time.size]
    t_hat = np.zeros(n)
    speed = np.zeros(n)
    state = {"v0": -1.0, "int": 0.0, "t": 0.0}
    mini = "min_interval" in parts["kinds"] and not rule.neighbours_upload
    h_min, travel = parts["h_min"], parts["travel"]

    def frame(t, left=False):
        center = np.asarray(path.center(t), dtype=float).reshape(dim)
        tv = np.nextafter(t, -np.inf) if left and t > 0 else t
        return center, np.asarray(path.velocity(tv), dtype=float).reshape(dim)

    def idle_mask(ff):
        return (eps > 0) & np.all(u == ff[None, :], axis=1)

    def check(t, left=False, first=False):
        center, ff = frame(t, left)
        idle = idle_mask(ff)
        slack = float(parts["slack"][~idle].sum())
        if "monotone" in parts["kinds"]:
            vd, v, noise = vdot_at(float(t), q.indptr, q.indices, q.data, q.consensus, x_rec,
                                   t_rec, u, offsets, center, ff)
            if first:
                state["v0"] = float(v)
            acc[0] = audit_monotone(acc[0], float(t), vd, v, noise, k_gain, q.rmax, slack,
                                    parts["monotone_w"], state["v0"],
                                    state["int"] + k_gain * slack * (t - state["t"]),
                                    is_increase(vd, v, noise, k_gain, q.rmax))
        if "ball" in parts["kinds"]:
            for i in np.flatnonzero(idle):
                acc[1] = audit_ball(acc[1], int(i), float(t), mq.indptr, mq.indices, mq.data,
                                    x_rec, t_rec, u, offsets, center, float(parts["radius"][i]))
        return slack

    last = None
    slack = 0.0
    for g, t in enumerate(times):
        if t > end:
            break
        rows = np.arange(bounds[g], bounds[g + 1])
        if g > 0:
            state["int"] += k_gain * slack * (t - state["t"])
            state["t"] = float(t)
            check(t, left=True)
            if mini:
                for r in rows:
                    i = int(ev.vehicle[r])
                    if ev.role[r] == 0 and ev.clamp[r] <= 1:
                        acc[2] = audit_interval(acc[2], i, float(t), float(t - t_hat[i]),
                                                float(h_min[i]), float(travel[i]),
                                                float(speed[i]))
        vs = ev.vehicle[rows]
        x_rec[vs] = ev.position[rows]
        t_rec[vs] = t
        u[vs] = ev.velocity[rows]
        _, ff = frame(t)
        for r in rows:
            i = int(ev.vehicle[r])
            spd = float(np.sqrt(np.sum((u[i] - ff) ** 2)))
            if ev.role[r] == 0:
                t_hat[i] = t
                speed[i] = spd
            else:
                speed[i] = max(speed[i], spd)
        slack = check(t, first=(g == 0))
        last = float(t)
    if last is not None and end > last:
        state["int"] += k_gain * slack * (end - state["t"])
        state["t"] = end
        check(end, left=True)
    out = audit_dict(audit_rows(*acc), parts["kinds"])
    if "min_interval" in out and not mini:
        out["min_interval"]["note"] = ("not checked from the events table: the rule's "
                                       "neighbours upload with the triggering vehicle")
    return out
