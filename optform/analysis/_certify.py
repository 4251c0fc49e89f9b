"""Certificates for self-triggered rule parameters (SPEC 7; [P] 4.3).

:func:`certify_trigger` checks the analytic conditions of a rule for a topology
and law, then runs a seeded Monte Carlo over initial conditions (and formation
offsets) that checks: no Zeno/deadlock, convergence within the horizon, and,
for the rule with a proof (``dfj``), that ``V = 1/2 e^T M e`` never increases
(exactly, interval by interval: :func:`optform.comm.trigger_lyapunov_audit`).
For the other rules ``V`` increases are measured and reported, not certified.
A FAIL names the condition; the first failing trial is saved as a TOML
scenario that ``optform run FILE`` replays.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validation import check_positive, make_rng
from ..errors import InvalidParameterError

__all__ = ["certify_trigger", "TriggerCertificate", "scenario_to_toml"]


@dataclass(frozen=True)
class TriggerCertificate:
    """Outcome of :func:`certify_trigger`.

    Attributes
    ----------
    passed : bool
    conditions : list of dict
        ``name``, ``passed``, ``value``, ``bound``, ``detail`` (analytic and Monte Carlo).
    trials : list of dict
        One row per Monte Carlo run (surfacings, V increases, deadlock, V_end/V0).
    parameters : dict
    counterexample : str or None
        Path of the saved TOML scenario of the first failing trial.
    report : str or None
        Path of the JSON report.
    """

    passed: bool
    conditions: list
    trials: list
    parameters: dict
    counterexample: str | None = None
    report: str | None = None
    failed: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"passed": self.passed, "failed": self.failed, "parameters": self.parameters,
                "conditions": self.conditions, "trials": self.trials,
                "counterexample": self.counterexample, "report": self.report}

    def table(self) -> str:
        """A readable PASS/FAIL table."""
        rows = [f"{'condition':<28} {'result':<6} detail"]
        for c in self.conditions:
            res = "PASS" if c["passed"] else ("FAIL" if c["passed"] is False else "info")
            rows.append(f"{c['name']:<28} {res:<6} {c['detail']}")
        rows.append(f"{'overall':<28} {'PASS' if self.passed else 'FAIL'}")
        if self.counterexample:
            rows.append(f"counterexample: {self.counterexample} (replay: optform run FILE)")
        return "\n".join(rows)


def _cond(name, passed, detail, value=None, bound=None):
    return {"name": name, "passed": passed, "detail": detail,
            "value": value, "bound": bound}


def certify_trigger(topology, *, rule: str = "dfj", a=None, sigma: float = 0.5,
                    tau_min=None, tau_max=None, gain: float = 1.0,
                    law: str = "displacement", pinning: float = 0.0, dim: int = 1,
                    trials: int = 20, horizon: float = 30.0, tol: float = 1e-4,
                    rng=0, out=None, progress: bool = False) -> TriggerCertificate:
    """Certify self-triggered parameters ``(a, sigma, tau_min, tau_max)`` for a topology.

    Parameters
    ----------
    topology : Topology
    rule, a, sigma, tau_min, tau_max :
        As :class:`optform.comm.SelfTriggered` (its defaults apply to ``None``).
    gain : float
        ``K``.
    law : str
        Formation law (``"displacement"``; ``M = L + A0``).
    pinning : float
        ``a0`` of every vehicle; 0 gives consensus (offsets 0), > 0 a formation
        with random offsets per trial.
    dim : {1, 2}
    trials : int
        Monte Carlo runs (seeded by ``rng``).
    horizon : float
        Each run's length (s); convergence means ``V_end <= tol V_0``.
    tol : float
    rng : Generator, int or None
    out : path, optional
        Folder for the JSON report and the counterexample TOML.

    Returns
    -------
    TriggerCertificate

    Notes
    -----
    Analytic conditions (``r_i = sum_j |M_ij|``, ``n_i`` neighbours):

    * undirected graph (the Lyapunov arguments need a symmetric ``M``);
    * ``dfj``: ``a < 2/r_i`` (``1/n_i`` in consensus, DFJ 2012);
      ``corrected`` and ``paper``: ``a < 2/(3 n_i)`` (the bound after [P] eq 31;
      the printed ``a < 2 n_i/3`` is wrong: ``1 - 3 n_i a / 2 > 0``);
    * ``tau_max_i < 1/(K M_ii)`` (convergence of the asynchronous scheme);
    * ``tau_min <= tau_max_i``; ``tau_min > 0`` (every relative-threshold rule is
      Zeno at a zero crossing of ``z_i`` without it) -- for ``dfj`` a positive
      ``tau_min`` voids the monotonicity proof while the clamp acts, which the
      Monte Carlo then checks.

    Examples
    --------
    >>> from optform.graphs import named
    >>> cert = certify_trigger(named("path", 4), rule="dfj", tau_max=0.6, trials=2,
    ...                        horizon=30.0)
    >>> cert.passed, [c["name"] for c in cert.conditions if c["passed"] is False]
    (False, ['tau_max < 1/(K M_ii)'])
    """
    from .. import Scenario, simulate
    from ..comm import SelfTriggered, trigger_lyapunov_audit

    model = SelfTriggered(rule, a=a, sigma=sigma, tau_min=tau_min, tau_max=tau_max)
    gain = check_positive("gain", gain)
    horizon = check_positive("horizon", horizon)
    if int(trials) != trials or trials < 0:
        raise InvalidParameterError(f"trials={trials!r} is invalid: expected an integer >= 0")
    gen = make_rng(rng)
    n = topology.n
    params = {"topology": topology.name, "n": n, "rule": rule, "a": a, "sigma": sigma,
              "tau_min": tau_min, "tau_max": tau_max, "gain": gain, "law": law,
              "pinning": pinning, "dim": dim, "trials": int(trials), "horizon": horizon,
              "tol": tol, "seed": rng if isinstance(rng, int) else None}
    conds = []
    # ---------------------------------------------------------------- analytic
    conds.append(_cond("undirected graph", not topology.directed,
                       "symmetric M needed by the Lyapunov arguments"
                       if not topology.directed else "directed: no Lyapunov proof"))
    probe = Scenario(topology=topology, formation=np.zeros((n, dim)), initial=np.zeros((n, dim)),
                     law=law, gain=gain, pinning=pinning, communication=model)
    from ..sim import EngineState

    state = EngineState(probe, probe.law.matrices(topology, probe.formation.points,
                                                  probe.pinning))
    try:
        const = model.constants(state)
        const_err = None
    except InvalidParameterError as exc:
        const, const_err = None, str(exc)
    m_ii = _diag(state)
    nbrs = np.bincount(np.repeat(np.arange(n), np.diff(state.indptr))[
        state.indices != np.repeat(np.arange(n), np.diff(state.indptr))], minlength=n)
    rsum = np.bincount(np.repeat(np.arange(n), np.diff(state.indptr)),
                       weights=np.abs(state.data).max(axis=1), minlength=n)
    if rule == "dfj":
        bound = 2.0 / rsum
        aval = 1.0 / rsum if a is None else np.full(n, a)
        ok = bool(np.all(aval < bound))
        k = int(np.argmin(bound - aval))
        conds.append(_cond("a < 2/r_i (dfj)", ok,
                           f"a={aval[k]:.4g} vs 2/r_i={bound[k]:.4g} at vehicle {k}",
                           float(aval[k]), float(bound[k])))
    elif rule in ("corrected", "paper"):
        bound = 2.0 / (3.0 * np.maximum(nbrs, 1))
        aval = 1.0 / (3.0 * np.maximum(nbrs, 1)) if a is None else np.full(n, a)
        ok = bool(np.all(aval < bound))
        k = int(np.argmin(bound - aval))
        conds.append(_cond("a < 2/(3 n_i)", ok,
                           f"a={aval[k]:.4g} vs 2/(3 n_i)={bound[k]:.4g} at vehicle {k}",
                           float(aval[k]), float(bound[k])))
        printed = 2.0 * nbrs / 3.0
        conds.append(_cond("printed a < 2 n_i/3 [P]", None,
                           f"{'met' if np.all(aval < printed) else 'not met'}; wrong bound, "
                           "not used", None, None))
    tmax = const["tau_max"] if const is not None else (
        np.broadcast_to(np.asarray(tau_max, float), (n,)) if tau_max is not None
        else 0.99 / (gain * m_ii))
    lim = 1.0 / (gain * m_ii)
    k = int(np.argmin(lim - tmax))
    conds.append(_cond("tau_max < 1/(K M_ii)", bool(np.all(tmax < lim)),
                       f"tau_max={tmax[k]:.4g} vs 1/(K M_ii)={lim[k]:.4g} at vehicle {k}",
                       float(tmax[k]), float(lim[k])))
    tmin = const["tau_min"] if const is not None else (
        np.full(n, tau_min) if tau_min is not None else 0.01 * tmax)
    conds.append(_cond("tau_min <= tau_max", bool(np.all(tmin <= tmax)),
                       f"tau_min={float(np.max(tmin)):.4g}"))
    conds.append(_cond("tau_min > 0", bool(np.all(tmin > 0)),
                       f"tau_min={float(np.min(tmin)):.4g} (0: Zeno at zero crossings of z_i)"))
    if const_err:
        conds.append(_cond("rule accepts parameters", False, const_err))
    analytic_ok = all(c["passed"] is not False for c in conds)
    # ---------------------------------------------------------------- Monte Carlo
    rows, first_bad, first_reason = [], None, None
    if const_err is None:
        for trial in range(int(trials)):
            x0 = gen.uniform(-5.0, 5.0, size=(n, dim))
            off = gen.uniform(-3.0, 3.0, size=(n, dim)) if pinning else np.zeros((n, dim))
            sc = Scenario(topology=topology, formation=off, initial=x0, law=law, gain=gain,
                          pinning=pinning, communication=model, horizon=horizon,
                          name=f"certify_{topology.name}_{rule}_trial{trial}")
            res = simulate(sc, progress=False)
            audit = trigger_lyapunov_audit(sc, res)
            ratio = audit["V_end"] / audit["V0"] if audit["V0"] > 0 else 0.0
            row = {"trial": trial, "surfacings": res.stats["surfacings"],
                   "V_increases": audit["increases"], "deadlock": res.stats["deadlock"],
                   "V_ratio": ratio, "min_interval": res.stats["min_interval"],
                   "clamp_min": res.stats["clamp_min_count"],
                   "clamp_max": res.stats["clamp_max_count"]}
            rows.append(row)
            reasons = []
            if res.stats["deadlock"] is not None:
                reasons.append("no Zeno")
            if rule == "dfj" and audit["increases"]:
                reasons.append("V never increases")
            if not ratio <= tol:
                reasons.append("convergence")
            row["failed"] = reasons
            if reasons and first_bad is None:
                first_bad, first_reason = sc, reasons
            if progress:
                import sys

                print(f"[certify] trial {trial + 1}/{trials}: {reasons or 'ok'}", file=sys.stderr)
    for name, key in (("no Zeno", "no Zeno"), ("V never increases", "V never increases"),
                      ("convergence", "convergence")):
        bad = [r["trial"] for r in rows if key in r["failed"]]
        if name == "V never increases" and rule != "dfj":
            inc = sum(r["V_increases"] > 0 for r in rows)
            conds.append(_cond("V never increases (measured)", None,
                               f"{inc}/{len(rows)} runs with V increases (no proof for {rule!r})"))
            continue
        detail = f"{len(rows) - len(bad)}/{len(rows)} runs ok" + (
            f"; first failing trial {bad[0]}" if bad else "")
        if name == "convergence":
            detail += f" (V_end <= {tol:g} V0 by t={horizon:g})"
        conds.append(_cond(f"MC: {name}", not bad if rows else None, detail))
    failed = [c["name"] for c in conds if c["passed"] is False]
    passed = analytic_ok and not failed
    cex = None
    if out is not None:
        outp = Path(out)
        outp.mkdir(parents=True, exist_ok=True)
        stem = f"certify_{topology.name}_{rule}"
        if first_bad is not None:
            p = outp / f"{stem}_counterexample.toml"
            p.write_text(f"# counterexample: {', '.join(first_reason)}\n"
                         + scenario_to_toml(first_bad.to_dict()))
            cex = str(p)
    cert = TriggerCertificate(passed=passed, conditions=conds, trials=rows, parameters=params,
                              counterexample=cex, failed=failed)
    if out is not None:
        rp = Path(out) / f"certify_{topology.name}_{rule}.json"
        cert = TriggerCertificate(passed=passed, conditions=conds, trials=rows,
                                  parameters=params, counterexample=cex, report=str(rp),
                                  failed=failed)
        rp.write_text(json.dumps(cert.to_dict(), indent=2, default=_json_default))
    return cert


def _diag(state):
    rows = np.repeat(np.arange(state.n), np.diff(state.indptr))
    d = np.zeros(state.n)
    on = state.indices == rows
    d[rows[on]] = np.abs(state.data[on]).max(axis=1)
    return d


def _json_default(obj):
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


# ---------------------------------------------------------------- TOML writing
def _toml_value(v):
    if isinstance(v, bool):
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
