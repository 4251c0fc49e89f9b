"""Counterexamples to a trigger rule's claim: exact replay, adversarial search, confirmation.

A rule that claims ``V = 1/2 e^T M e`` never increases is refuted by one run on
which it increases. This module

* replays a run's events table exactly (:func:`replay`): between events the
  velocities are held, so ``V`` is a convex quadratic in time on every interval
  (``V'' = sum_axes e'^T Q e' >= 0``); its increases, the time and relative size of
  the first one, the largest ``V'`` relative to ``K r_max V`` and the largest
  ``V / V(0)`` follow in closed form, with the same scale-invariant test as the
  engine (:func:`optform.sim._vcheck.is_increase`);
* searches initial conditions (and, for pinned formations, offsets) that make ``V``
  increase the most (:func:`search`): seeds from the fast modes of ``M``, from the
  critical direction of an LMI and from random restarts, then a (1+1) evolution
  strategy with step adaptation (Rechenberg's 1/5 rule) on the largest relative
  ``V'``; every evaluation is one run of the compiled engine;
* writes the best run as a TOML scenario and confirms it by replaying that file
  with the exact engine: ``stats["lyapunov_increases"] > 0`` and
  :func:`optform.sim.lyapunov_audit` (:func:`confirm`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidParameterError
from ..sim._vcheck import QMatrix, is_increase, njit, vdot_at

__all__ = ["replay", "ReplayStats", "search", "SearchResult", "confirm", "scenario_to_toml",
           "lyapunov_rate"]


# ====================================================================== exact replay
@njit(cache=True, nogil=True)
def _replay_kernel(ev_t, ev_v, ev_p, ev_u, x0, offsets, center, qp, qi, qd, consensus, gain,
                   rmax, end):
    """See :func:`replay`. Returns ``(increases, first_t, first_size, max_rate, vmax, v0,
    v_end)``."""
    n, d = x0.shape
    x_rec = x0.copy()
    t_rec = np.zeros(n)
    u = np.zeros((n, d))
    ff = np.zeros(d)
    m = ev_t.size
    increases = 0
    first_t = -1.0
    first_size = 0.0
    max_rate = -np.inf
    vmax = 0.0
    v0 = 0.0
    v_end = 0.0
    g = 0
    prev_t = 0.0
    prev_v = 0.0
    prev_vd = 0.0
    first_group = True
    while g < m:
        t = ev_t[g]
        if t > end:
            break
        if not first_group:
            vd, v, noise = vdot_at(t, qp, qi, qd, consensus, x_rec, t_rec, u, offsets, center, ff)
            r = vd / (gain * rmax * max(v, 1e-300))
            if r > max_rate:
                max_rate = r
            if v > vmax:
                vmax = v
            if is_increase(vd, v, noise, gain, rmax):
                increases += 1
                if first_t < 0.0:
                    # V convex on [prev_t, t]: it rises from the later of prev_t and its
                    # minimum, where V' = 0 (V' linear in time), up to t
                    dt = t - prev_t
                    slope2 = (vd - prev_vd) / dt if dt > 0 else 0.0
                    s0 = 0.0
                    if prev_vd < 0.0 and slope2 > 0.0:
                        s0 = -prev_vd / slope2
                    vstart = prev_v + prev_vd * s0 + 0.5 * slope2 * s0 * s0
                    first_t = prev_t + s0
                    first_size = (v - vstart) / max(vstart, 1e-300)
        h = g
        while h < m and ev_t[h] == t:
            i = ev_v[h]
            for k in range(d):
                x_rec[i, k] = ev_p[h, k]
                u[i, k] = ev_u[h, k]
            t_rec[i] = t
            h += 1
        vd, v, noise = vdot_at(t, qp, qi, qd, consensus, x_rec, t_rec, u, offsets, center, ff)
        if first_group:
            v0 = v
            vmax = v
            first_group = False
        r = vd / (gain * rmax * max(v, 1e-300))
        if r > max_rate:
            max_rate = r
        if v > vmax:
            vmax = v
        if is_increase(vd, v, noise, gain, rmax):
            increases += 1
            if first_t < 0.0:
                # rises from t on: size over the interval up to the next event (or the end)
                t_next = ev_t[h] if h < m else end
                t_next = min(t_next, end)
                vd2, v2, _ = vdot_at(t_next, qp, qi, qd, consensus, x_rec, t_rec, u, offsets,
                                     center, ff)
                first_t = t
                first_size = (v2 - v) / max(v, 1e-300)
        prev_t = t
        prev_v = v
        prev_vd = vd
        g = h
    if not first_group and end > prev_t:
        vd, v, noise = vdot_at(end, qp, qi, qd, consensus, x_rec, t_rec, u, offsets, center, ff)
        v_end = v
        if v > vmax:
            vmax = v
    else:
        v_end = prev_v
    return increases, first_t, first_size, max_rate, vmax, v0, v_end


@dataclass(frozen=True)
class ReplayStats:
    """Exact facts about ``V`` over one run (:func:`replay`).

    Attributes
    ----------
    increases : int
        Event times with ``V' > 0`` just before or just after the updates (the engine's test).
    first_increase : float or None
        Time from which ``V`` first rises (s).
    first_increase_size : float
        Relative rise ``(V(t_b) - V(t_a)) / V(t_a)`` over that first rising stretch.
    max_rate : float
        Largest ``V' / (K r_max V)`` at the event times (< 0: decreasing everywhere).
    max_ratio : float
        ``max_t V(t) / V(0)`` (``V`` is convex between events: attained at an event).
    V0, V_end : float
    """

    increases: int
    first_increase: float | None
    first_increase_size: float
    max_rate: float
    max_ratio: float
    V0: float
    V_end: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _q_matrices(scenario, matrices=None):
    if matrices is None:
        mats = scenario.law.matrices(scenario.topology, scenario.formation.points,
                                     scenario.pinning)
        matrices = [0.5 * (sp.csr_array(m) + sp.csr_array(m).T) for m in mats]
    return QMatrix(matrices)


def replay(scenario, result, matrices=None, q=None) -> ReplayStats:
    """Replay a run's events table exactly and return :class:`ReplayStats` for
    ``V = 1/2 sum_axes e^T Q e`` (default ``Q`` the symmetric part of ``M``).

    Needs a stationary formation (the certifier's runs).
    """
    sc = scenario
    if not sc.formation.is_stationary:
        raise InvalidParameterError("replay needs a stationary formation (the certifier's runs)")
    q = q or _q_matrices(sc, matrices)
    ev = result.events
    n, dim = sc.initial.shape
    center = np.asarray(sc.formation.path.center(0.0), dtype=float).reshape(dim)
    end = float(result.stats.get("horizon_reached", sc.horizon))
    out = _replay_kernel(np.ascontiguousarray(ev.time, dtype=float),
                         np.ascontiguousarray(ev.vehicle, dtype=np.int64),
                         np.ascontiguousarray(ev.position, dtype=float),
                         np.ascontiguousarray(ev.velocity, dtype=float),
                         np.ascontiguousarray(sc.initial, dtype=float),
                         np.ascontiguousarray(sc.formation.offsets, dtype=float), center,
                         q.indptr, q.indices, q.data, q.consensus, float(sc.gain), q.rmax, end)
    inc, ft, fs, mr, vmax, v0, vend = out
    return ReplayStats(int(inc), None if ft < 0 else float(ft), float(fs), float(mr),
                       float(vmax / v0) if v0 > 0 else 0.0, float(v0), float(vend))


def lyapunov_rate(result, matrices, floor: float = 1e-12) -> float:
    """The worst decay rate of ``V_P = sum_axes e^T P e`` seen on a run's samples:
    ``min_t -log(V_P(t) / V_P(0)) / (2 t)`` over ``t > 0`` while ``V_P(t) > floor V_P(0)``
    (below, round-off). A certificate ``V_P(t) <= exp(-2 alpha t) V_P(0)`` needs
    ``alpha <= this`` on every run (1/s).

    ``V_P`` is evaluated in the eigenbasis of ``P`` with its null space dropped: in
    consensus ``P 1 = 0`` and ``e`` keeps a large common part, whose round-off through
    ``P`` would otherwise set a floor near ``1e-16 V_P(0)``."""
    err = np.asarray(result.positions - result.references)
    t = np.asarray(result.t)
    mats = list(matrices)
    vp = np.zeros(t.size)
    for k in range(err.shape[2]):
        p = np.asarray(mats[min(k, len(mats) - 1)], dtype=float)
        lam, u = np.linalg.eigh(0.5 * (p + p.T))
        keep = lam > 1e-12 * max(float(np.abs(lam).max()), 1e-300)
        y = err[:, :, k] @ u[:, keep]
        vp += (y * y) @ lam[keep]
    if vp[0] <= 0:
        return float("inf")
    keep = (t > 0) & (vp > floor * vp[0])
    if not np.any(keep):
        return float("inf")
    ratio = np.maximum(vp[keep] / vp[0], 1e-300)
    return float(np.min(-np.log(ratio) / (2.0 * t[keep])))


# ====================================================================== TOML
def _toml_value(v):
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        import json

        return json.dumps(v)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InvalidParameterError(f"cannot write {v!r} to TOML")


def scenario_to_toml(spec: dict) -> str:
    """Write a scenario dictionary (``Scenario.to_dict()``) as TOML that
    :func:`optform.load_scenario` reads back (``None`` values are left out)."""
    lines, tables = [], []

    def emit(prefix, table):
        scal = {k: v for k, v in table.items() if not isinstance(v, dict) and v is not None}
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        if prefix:
            tables.append(f"\n[{prefix}]")
            tables.extend(f"{k} = {_toml_value(v)}" for k, v in scal.items())
        else:
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in scal.items())
        for k, v in subs.items():
            emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", spec)
    return "\n".join(lines + tables) + "\n"


# ====================================================================== search
@dataclass
class SearchResult:
    """Outcome of :func:`search`.

    Attributes
    ----------
    found : bool
        A run with an exact V increase was found.
    scenario : Scenario or None
        The best run's scenario (largest relative V' among those tried).
    stats : ReplayStats or None
        Of the best run.
    evaluations : int
    time_s : float
    seeds : list of str
        Where the starting points came from.
    history : list of float
        Best score after each evaluation.
    """

    found: bool
    scenario: object | None
    stats: ReplayStats | None
    evaluations: int
    time_s: float
    seeds: list = field(default_factory=list)
    history: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"found": self.found, "evaluations": self.evaluations, "time_s": self.time_s,
                "seeds": list(self.seeds),
                "best": None if self.stats is None else self.stats.to_dict(),
                "best_score": self.history[-1] if self.history else None}


def _score(st: ReplayStats) -> float:
    """Larger is worse for the claim: an increase scores above any non-increase."""
    if st.increases > 0:
        return 1.0 + math.log1p(max(st.first_increase_size, 0.0)) + 1e-3 * st.increases
    return max(min(st.max_rate, 1.0), -1.0) if math.isfinite(st.max_rate) else -1.0


def search(make_scenario, n: int, dim: int, *, seeds=(), pinned: bool = False, offsets=None,
           rng=None, max_evals: int = 60, time_budget: float = 2.0, refine: int = 8,
           simulate_kwargs=None) -> SearchResult:
    """Maximise the largest relative ``V'`` (and the size of the first increase) over
    initial conditions and, for pinned formations, offsets.

    Parameters
    ----------
    make_scenario : callable ``(x0 (N, d), offsets (N, d)) -> Scenario``
    n, dim : int
    seeds : sequence of ``(name, x0)`` (N, d) arrays
        Starting points (e.g. the fast modes of ``M``, an LMI's critical direction, the
        worst Monte Carlo runs); random restarts are added.
    pinned : bool
        Search offsets too (they matter only for rules stated on ``x``).
    offsets : (N, d) array_like, optional
        The formation offsets when they are not searched (default zeros).
    max_evals, time_budget :
        Stop after this many runs or seconds.
    refine : int
        Local steps after the first increase is found (to enlarge it).
    """
    from ..sim import simulate

    gen = np.random.default_rng(rng)
    t0 = time.perf_counter()
    kw = dict(simulate_kwargs or {})
    best = (-np.inf, None, None, None, None)
    history, names = [], []
    evals = 0

    def evaluate(x0, off):
        nonlocal evals, best
        sc = make_scenario(x0, off)
        res = simulate(sc, progress=False, **kw)
        st = replay(sc, res)
        evals += 1
        s = _score(st)
        if s > best[0]:
            best = (s, sc, st, x0.copy(), off.copy())
        history.append(best[0])
        return s

    def out_of_budget():
        return evals >= max_evals or time.perf_counter() - t0 > time_budget

    starts = [(name, np.asarray(x, dtype=float).reshape(n, dim)) for name, x in seeds]
    for k in range(3):
        starts.append((f"random {k}", gen.uniform(-5.0, 5.0, size=(n, dim))))
    base_off = np.zeros((n, dim)) if offsets is None else np.asarray(offsets, dtype=float)
    for name, x0 in starts:
        if out_of_budget():
            break
        names.append(name)
        off = gen.uniform(-3.0, 3.0, size=(n, dim)) if pinned else base_off
        evaluate(x0, off)
        if best[0] > 1.0 and evals >= 2:
            break
    # (1+1)-ES around the best
    sigma = 0.3
    after_found = 0
    while not out_of_budget() and best[1] is not None:
        x0, off = best[3], best[4]
        scale = max(float(np.abs(x0).max()), 1.0)
        x1 = x0 + sigma * scale * gen.standard_normal(x0.shape)
        off1 = off + (sigma * 3.0 * gen.standard_normal(off.shape) if pinned else 0.0)
        old = best[0]
        s = evaluate(x1, off1)
        sigma = sigma * 1.5 if s > old else sigma * 0.85
        sigma = min(max(sigma, 1e-3), 2.0)
        if best[0] > 1.0:
            after_found += 1
            if after_found >= refine:
                break
    _, sc, st, _, _ = best
    return SearchResult(bool(st is not None and st.increases > 0), sc, st, evals,
                        time.perf_counter() - t0, names, history)


# ====================================================================== confirmation
def reload_scenario(text: str, path=None):
    """The scenario a counterexample's TOML ``text`` describes, read back the way a user
    replays it: written to ``path`` and loaded with :func:`optform.load_scenario`, or,
    without a path, parsed from the text (so the replay never uses the object that
    produced it)."""
    import tomllib

    from ..sim import Scenario, load_scenario

    if path is None:
        return Scenario.from_dict(tomllib.loads(text), source="counterexample")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return load_scenario(p)


def confirm(scenario, path=None, header: str = "", part: str = "monotone") -> dict:
    """Write ``scenario`` as TOML (at ``path`` if given), read it back as a user would,
    replay it with the exact engine and audit the ``part`` of its rule's guarantee.

    Returns
    -------
    dict
        ``path`` (or None), ``toml`` (the text), ``confirmed`` (the engine's audit of the
        part and the independent replay audit, :func:`optform.sim.guarantee_audit`, both
        see it fail), ``part``, ``engine_violations``, ``audit_violations``,
        ``first_violation_time``, ``worst``; for V: ``lyapunov_increases`` (engine),
        ``audit_increases`` (:func:`optform.sim.lyapunov_audit`), ``first_increase_time``
        and ``first_increase_size`` (relative, :func:`replay`), ``max_ratio``;
        ``surfacings``, ``engine``.
    """
    from ..sim import guarantee_audit, lyapunov_audit, simulate

    text = (header + "\n" if header else "") + scenario_to_toml(scenario.to_dict())
    back = reload_scenario(text, path)
    res = simulate(back, progress=False)
    audit = lyapunov_audit(back, res)
    st = replay(back, res)
    eng = (res.stats.get("audit") or {}).get(part) or {}
    rep = guarantee_audit(back, res).get(part) or {}
    ok = (eng.get("violations") or 0) > 0 and (rep.get("violations") or 0) > 0
    return {"path": None if path is None else str(path), "toml": text, "confirmed": bool(ok),
            "part": part, "engine_violations": int(eng.get("violations") or 0),
            "audit_violations": int(rep.get("violations") or 0),
            "first_violation_time": eng.get("first_violation"), "worst": eng.get("worst"),
            "lyapunov_increases": int(res.stats.get("lyapunov_increases") or 0),
            "audit_increases": int(audit["increases"]),
            "first_increase_time": st.first_increase,
            "first_increase_size": st.first_increase_size, "max_ratio": st.max_ratio,
            "surfacings": int(res.stats.get("surfacings", 0)),
            "engine": res.stats.get("engine"), "result": res, "scenario": back}
