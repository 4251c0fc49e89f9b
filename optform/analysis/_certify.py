"""Certificates of self-triggered rules and sampling schedules: three verdicts, each
backed by what it says ([P] 4.3; docs/corrections.md D6).

:func:`certify_trigger` answers for the claim a rule declares
(:meth:`optform.comm.TriggerRule.guarantee`, e.g. "V non-increasing" for
``V = 1/2 e^T M e``), for all initial conditions, offsets and admissible
interleavings:

``CERTIFIED``
    only from a proof: the rule's own closed-form conditions
    (:meth:`~optform.comm.TriggerRule.conditions`, each with its source; every
    decidable one must hold), for rules whose claim is proven. A rule that keeps a
    quadratic condition also gets an LMI rate certificate (S-procedure,
    :func:`optform.analysis.trigger_lmi`): decay rate, Lyapunov matrix, solver status
    and the smallest eigenvalue margin of every LMI, re-checked with numpy.
``REFUTED``
    only from a counterexample: an adversarial search over initial conditions (and
    offsets) for the largest increase of the claimed function, run on the compiled
    engine, written as a TOML scenario and confirmed by replaying that file with the
    exact engine (its counter and :func:`optform.sim.lyapunov_audit`); ``optform run
    FILE`` replays it.
``UNKNOWN``
    neither; the reasons say what failed and what was tried.

The seeded Monte Carlo is falsification only (it never certifies): a proven claim
contradicted by the exact engine is reported as UNKNOWN with the contradiction (a
bug to report), not as CERTIFIED. What the clamp ``[tau_min, tau_max]`` alone
guarantees is reported separately (``schedule_fact``): the input-delay LMI
(:func:`optform.analysis.asynchronous_lmi`) certifies that *any* rule whose
intervals stay in the clamp converges, at a certified rate; it says nothing about
the rule.

:func:`certify_schedule` gives the same verdicts for a sampling schedule (common
period or individual periods with arbitrary offsets and interleavings) and
:func:`max_certified_tau` the largest certified bound.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._results import ArraySpec, ResultRecord, frozen
from .._validation import (
    check_bool,
    check_choice,
    check_int,
    check_positive,
    describe,
    make_rng,
)
from ..errors import InvalidParameterError, OptformError

__all__ = ["certify_trigger", "certify_schedule", "max_certified_tau", "TriggerCertificate",
           "scenario_to_toml", "VERDICTS", "EXIT_CODES"]

from ._counterexample import scenario_to_toml  # noqa: E402  (re-exported)

#: the three verdicts
VERDICTS = ("CERTIFIED", "REFUTED", "UNKNOWN")
#: exit codes of ``optform certify`` per verdict (2 is a usage error)
EXIT_CODES = {"CERTIFIED": 0, "REFUTED": 1, "UNKNOWN": 3}
#: Monte Carlo runs of this many vehicles or more go to worker processes by default
PARALLEL_N = 20
#: samples kept per curve in a certificate's trace (plot data)
TRACE_POINTS = 1500


# ====================================================================== plain data
def _plain(obj):
    """Plain Python data: numpy as Python (arrays as lists), tuples as lists, anything
    else that is not JSON data as its ``str``; non-finite floats stay floats (they become
    the strings "nan"/"inf"/"-inf" only in :meth:`TriggerCertificate.to_dict`)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj)
    if obj is None or isinstance(obj, int | str):
        return obj
    return str(obj)


def _num(v):
    """A number back from the JSON convention (strings "nan"/"inf" included)."""
    if isinstance(v, str):
        return float(v)
    return v


#: the trace's arrays and their dtypes (``event_vehicle``: vehicle index of each interval)
_TRACE_ARRAYS = {"t": "float64", "V": "float64", "event_t": "float64",
                 "event_interval": "float64", "event_vehicle": "int64"}
#: the dictionary fields (key -> allowed types when loading)
_CERT_FIELDS = {"claim": (dict,), "proof": (dict, type(None)),
                "counterexample": (dict, type(None)), "conditions": (list,), "lmi": (dict,),
                "monte_carlo": (dict,), "schedule_fact": (dict,), "reasons": (list,),
                "parameters": (dict,), "timings": (dict,), "trace": (dict, type(None))}


def _trace_plain(trace):
    """The trace with its curves as read-only numpy arrays (``t``, ``V`` of one length,
    the three event arrays of another) and its other keys as plain data."""
    if trace is None:
        return None
    out = {k: v for k, v in _plain({k: v for k, v in dict(trace).items()
                                    if k not in _TRACE_ARRAYS}).items()}
    for key, dtype in _TRACE_ARRAYS.items():
        out[key] = frozen(np.asarray(trace.get(key, []), dtype=dtype).reshape(-1))
    if out["t"].size != out["V"].size:
        raise InvalidParameterError(f"trace has {out['t'].size} times and {out['V'].size} "
                                    "values of V: expected one V per time")
    sizes = {out[k].size for k in ("event_t", "event_interval", "event_vehicle")}
    if len(sizes) != 1:
        raise InvalidParameterError("trace: event_t, event_interval and event_vehicle have "
                                    "different lengths")
    return out


def _proof_plain(proof):
    """The proof as plain data with its Lyapunov matrices as one read-only
    ``(A, N, N)`` array (one ``P`` per distinct axis matrix), or None."""
    if proof is None:
        return None
    p = dict(proof)
    lyap = p.pop("lyapunov_matrix", None)
    out = _plain(p)
    if lyap is not None:
        arr = np.asarray([np.asarray(m, dtype=float) for m in lyap], dtype=float) \
            if not isinstance(lyap, np.ndarray) else np.asarray(lyap, dtype=float)
        if arr.ndim == 2:
            arr = arr[None]
        if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
            raise InvalidParameterError(f"proof['lyapunov_matrix'] has shape {arr.shape}: "
                                        "expected (axes, N, N)")
        lyap = frozen(arr)
    out["lyapunov_matrix"] = lyap
    return out


# ====================================================================== result
@dataclass(frozen=True, eq=False)
class TriggerCertificate(ResultRecord):
    """Verdict of :func:`certify_trigger` or :func:`certify_schedule`.

    Follows the result protocol of :mod:`optform._results` (``to_dict``, ``summary``,
    ``plot``, ``save``/``load``, ``to_pandas``: the Monte Carlo runs); :meth:`table`
    (also ``str(cert)``) is the text report.

    Attributes
    ----------
    verdict : {"CERTIFIED", "REFUTED", "UNKNOWN"}
    claim : dict
        What is answered for: the rule's :class:`~optform.comm.Guarantee` (``claim``,
        ``lyapunov``, ``assumptions``, ``source``, ``ball``, ``min_interval``,
        ``proven``) plus ``subject`` (rule or schedule) and ``statement``.
    proof : dict or None
        With CERTIFIED: ``method`` (list: "closed-form", "lmi"), ``conditions`` (name,
        value, bound, source of every condition the proof uses), ``lmi`` (the rate
        certificate or None), ``decay_rate`` (1/s, of ``V_P = e^T P e``; None without an
        LMI), ``lyapunov_matrix`` (``P``: a read-only ``(A, N, N)`` array, one matrix
        per distinct axis matrix, or None), ``min_interval`` (certified minimum
        inter-event time: ``value`` in s or None, ``formula``, ``source``).
    counterexample : dict or None
        With REFUTED (or a contradiction): ``path`` of the TOML scenario (None without
        ``out``), ``toml`` (its text), ``confirmed``, the engine's ``lyapunov_increases``,
        the audit's ``audit_increases``, ``first_increase_time`` (s),
        ``first_increase_size`` (relative rise of V over its first rising stretch),
        ``max_ratio`` (``max V / V(0)``), ``surfacings``, ``search`` (evaluations, time,
        seeds); ``part`` (the refuted part), ``engine_violations`` and
        ``audit_violations`` of that part (the loop's audit and
        :func:`optform.sim.guarantee_audit` of the replayed file), ``first_violation_time``,
        ``worst``; its cause: ``held_by_clamp`` (fraction of its events after t = 0 whose
        interval tau_min lengthened) and ``cause`` ("clamp" when that is above
        ``CLAMP_CAUSE_FRACTION``, else "condition"); with cause "clamp", ``without_clamp``:
        the same start run with ``tau_min = 0`` (``outcome`` "violation", "accumulation" or
        "holds", ``first_violation``, ``accumulation``, ``statement``).
    conditions : list of dict
        Every condition of the rule (:class:`~optform.comm.Condition` fields; ``holds``
        None is informational), plus "rule accepts parameters" when its constants refuse.
    lmi : dict
        ``rule`` and ``schedule`` certificates (kind, verified, status, decay_rate,
        margins, size, time_s, solves, formulation, tau_max) or None.
    monte_carlo : dict
        Falsification only: ``runs``, ``seed``, ``horizon``, ``executor``,
        ``runs_with_increase``, ``runs_above_V0``, ``zeno``, ``converged``,
        ``worst_rate`` (per certificate: ``rule``, ``schedule``), ``min_interval``,
        ``surfacings``, ``time_s``, ``rows``.
    schedule_fact : dict
        What the clamp alone guarantees, a fact about the schedule, not the rule.
    reasons : list of str
        Why this verdict, and what was tried.
    parameters : dict
    timings : dict
        Seconds per stage and ``total``.
    trace : dict or None
        Plot data: ``t`` and ``V`` ((T,) read-only arrays: the claimed function over the
        counterexample, or over the first Monte Carlo run), ``event_t``,
        ``event_interval``, ``event_vehicle`` ((E,) read-only arrays), ``source``,
        ``label``.
    report : str or None
        Path of the JSON report written (with ``out``).
    parts : dict
        One entry per part of the rule's guarantee (``"monotone"``, ``"ball"``,
        ``"min_interval"``, :class:`optform.comm.GuaranteePart`): ``verdict`` (CERTIFIED only
        with a proof of that part and no run against it; REFUTED when a run breaks it,
        confirmed by replaying that run's file), ``statement``, ``proven``, ``source``,
        ``reasons``, ``runs``, ``runs_violating``, ``checks`` (the engine's audits of that
        part over the Monte Carlo runs), ``counterexample`` (with REFUTED: ``path``,
        ``first_violation_time``, ``worst``, ``held_by_clamp``, ``cause``,
        ``without_clamp``). ``verdict`` is the weakest part's. Empty for a schedule.

    Non-finite numbers are floats in the attributes and the strings "nan", "inf", "-inf"
    in :meth:`to_dict` and the saved file.
    """

    verdict: str
    claim: dict
    proof: dict | None
    counterexample: dict | None
    conditions: list
    lmi: dict
    monte_carlo: dict
    schedule_fact: dict
    reasons: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    trace: dict | None = None
    report: str | None = None
    parts: dict = field(default_factory=dict)

    ARRAYS = {"proof.lyapunov_matrix": ArraySpec("float64", ("A", "N", "N"), optional=True),
              **{f"trace.{k}": ArraySpec(d, ("T",) if k in ("t", "V") else ("E",),
                                         optional=True)
                 for k, d in _TRACE_ARRAYS.items()}}

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise InvalidParameterError(
                f"verdict={self.verdict!r} is invalid: expected one of {', '.join(VERDICTS)}")
        # plain data (numpy scalars and tuples gone), arrays read-only: a fresh and a
        # loaded certificate hold the same data
        for name in ("claim", "counterexample", "conditions", "lmi", "monte_carlo",
                     "schedule_fact", "reasons", "parameters", "timings", "parts"):
            object.__setattr__(self, name, _plain(getattr(self, name)))
        object.__setattr__(self, "proof", _proof_plain(self.proof))
        object.__setattr__(self, "trace", _trace_plain(self.trace))
        if self.report is not None:
            object.__setattr__(self, "report", str(self.report))

    # ------------------------------------------------------------------ views
    @property
    def certified(self) -> bool:
        return self.verdict == "CERTIFIED"

    @property
    def refuted(self) -> bool:
        return self.verdict == "REFUTED"

    @property
    def exit_code(self) -> int:
        """0 CERTIFIED, 1 REFUTED, 3 UNKNOWN (``optform certify``)."""
        return EXIT_CODES[self.verdict]

    @property
    def lyapunov_matrix(self) -> np.ndarray | None:
        """``P`` of the certified rate, ``(A, N, N)`` read-only (one per distinct axis
        matrix), or None without a verified LMI in the proof."""
        return None if self.proof is None else self.proof.get("lyapunov_matrix")

    # ------------------------------------------------------------------ protocol
    def _record(self) -> dict:
        return {"verdict": self.verdict, "claim": self.claim, "proof": self.proof,
                "counterexample": self.counterexample, "conditions": self.conditions,
                "lmi": self.lmi, "monte_carlo": self.monte_carlo,
                "schedule_fact": self.schedule_fact, "reasons": self.reasons,
                "parameters": self.parameters, "timings": self.timings, "trace": self.trace,
                "report": self.report, "parts": self.parts}

    @classmethod
    def _from_record(cls, record: dict, reader) -> TriggerCertificate:
        """Rebuild, refusing a certificate whose verdict does not follow from its own
        evidence: CERTIFIED needs a proof and no failed condition, REFUTED a confirmed
        counterexample; a proof's rate must be its LMI's, its ``P`` symmetric positive
        semidefinite and of the ``n`` of the parameters."""
        verdict = reader.field(record, "verdict", str)
        if verdict not in VERDICTS:
            raise reader.error(f"data.verdict={verdict!r}: expected one of "
                               + ", ".join(VERDICTS))
        vals = {k: reader.field(record, k, t) for k, t in _CERT_FIELDS.items()}
        vals["parts"] = reader.field(record, "parts", dict) if "parts" in record else {}
        report = reader.field(record, "report", (str, type(None)))
        failed = [c.get("name") for c in vals["conditions"]
                  if isinstance(c, dict) and c.get("holds") is False]
        proof, cex = vals["proof"], vals["counterexample"]
        if verdict == "CERTIFIED" and (proof is None or failed):
            raise reader.error("data.verdict is CERTIFIED but " + (
                "there is no proof" if proof is None else f"the conditions {failed} fail")
                + ": the file was edited")
        if verdict == "REFUTED" and not (cex and cex.get("confirmed") is True):
            raise reader.error("data.verdict is REFUTED without a confirmed counterexample: "
                               "the file was edited")
        if proof is not None:
            lm = proof.get("lmi")
            rate = proof.get("decay_rate")
            if isinstance(lm, dict) and rate is not None and lm.get("decay_rate") != rate:
                raise reader.error(f"data.proof.decay_rate = {rate!r} is not its LMI's "
                                   f"({lm.get('decay_rate')!r}): the file was edited")
            p = proof.get("lyapunov_matrix")
            if p is not None:
                n = vals["parameters"].get("n")
                if n is not None and p.shape[1] != n:
                    raise reader.error(f"array 'proof.lyapunov_matrix' is {p.shape[1]} x "
                                       f"{p.shape[2]} but parameters.n = {n}")
                scale = max(float(np.abs(p).max(initial=0.0)), 1e-300)
                if np.abs(p - p.transpose(0, 2, 1)).max(initial=0.0) > 1e-9 * scale or \
                        min(np.linalg.eigvalsh(0.5 * (m + m.T)).min() for m in p) < -1e-8 * scale:
                    raise reader.error("array 'proof.lyapunov_matrix' is not symmetric "
                                       "positive semidefinite: not a Lyapunov matrix")
        return cls(verdict=verdict, **vals, report=report)

    def summary(self) -> dict:
        """Scalars: verdict, claim, each part's verdict, certified rates, tau_max, Monte Carlo
        counts and worst observed rates, the counterexample, the total time."""
        mc = self.monte_carlo or {}
        proof = self.proof or {}
        sf = self.schedule_fact or {}
        cex = self.counterexample or {}
        worst = mc.get("worst_rate") or {}
        return _plain({
            "verdict": self.verdict, "claim": self.claim.get("claim"),
            **{f"{k}_verdict": p.get("verdict") for k, p in (self.parts or {}).items()},
            "subject": self.claim.get("subject"),
            "certified_rate": proof.get("decay_rate"),
            "min_interval": (proof.get("min_interval") or {}).get("value"),
            "schedule_rate": sf.get("decay_rate"),
            "schedule_certified": sf.get("certified"),
            "tau_max": sf.get("tau_max_max"),
            "conditions_failed": sum(c.get("holds") is False for c in self.conditions),
            "mc_runs": mc.get("runs", 0), "mc_runs_with_increase": mc.get("runs_with_increase", 0),
            "mc_worst_rate": worst.get("rule"),
            "mc_worst_schedule_rate": worst.get("schedule"),
            "counterexample": cex.get("path"),
            "first_increase_time": cex.get("first_increase_time"),
            "time_s": self.timings.get("total")})

    def _rows(self):
        """The Monte Carlo runs, one row per run (observed decay rates as ``rate_<P>``)."""
        out = []
        for r in (self.monte_carlo or {}).get("rows", []):
            if not r:
                continue
            row = {k: v for k, v in r.items() if not isinstance(v, dict)}
            row.update({f"rate_{k}": v for k, v in (r.get("rates") or {}).items()})
            out.append(row)
        return out

    def table(self) -> str:
        """A readable report: verdict, claim, conditions, LMI margins, Monte Carlo."""
        rows = [f"verdict: {self.verdict}",
                f"claim:   {self.claim.get('statement', self.claim.get('claim'))}"]
        rows.append(f"{'condition':<32} {'holds':<6} {'value':>11} {'bound':>11}  source")
        for c in self.conditions:
            h = {True: "yes", False: "NO", None: "info"}[c.get("holds")]
            rows.append(f"{c['name'][:32]:<32} {h:<6} {_fmt(c.get('value')):>11} "
                        f"{_fmt(c.get('bound')):>11}  {c.get('source') or c.get('detail')}")
        for key in ("rule", "schedule"):
            cert = (self.lmi or {}).get(key)
            if cert:
                m = ", ".join(f"{k}={_fmt(v)}" for k, v in cert.get("margins", {}).items())
                rows.append(f"LMI ({key}): {'verified' if cert['verified'] else 'not verified'}"
                            f" [{cert['status']}], rate {_fmt(cert['decay_rate'])} 1/s, "
                            f"{cert['size'].get('rows')} rows / {cert['size'].get('lmis')} LMIs, "
                            f"{_fmt(cert['time_s'])} s; margins: {m}")
        if self.schedule_fact:
            rows.append(f"schedule (not the rule): {self.schedule_fact.get('statement')}")
        mc = self.monte_carlo or {}
        if mc.get("runs"):
            rows.append(f"Monte Carlo (falsification): {mc['runs']} runs, V increased in "
                        f"{mc['runs_with_increase']}, Zeno in {mc['zeno']}, converged in "
                        f"{mc['converged']}, {_fmt(mc['time_s'])} s")
        for kind, p in (self.parts or {}).items():
            rows.append(f"part {kind:<12} {p.get('verdict'):<9} {p.get('statement')}")
        if self.counterexample:
            c = self.counterexample
            if c.get("part", "monotone") == "monotone":
                what = (f"V rises from t = {_fmt(c.get('first_increase_time'))} s by "
                        f"{_fmt(c.get('first_increase_size'))} (relative); engine "
                        f"{c.get('lyapunov_increases')} increases, audit "
                        f"{c.get('audit_increases')}")
            else:
                what = (f"its {c.get('part')} part fails from t = "
                        f"{_fmt(c.get('first_violation_time'))} s (worst relative excess "
                        f"{_fmt(c.get('worst'))}; engine {c.get('engine_violations')}, audit "
                        f"{c.get('audit_violations')} violations)")
            cause = c.get("cause")
            if cause is not None:
                what += (f"; cause: {cause} (tau_min held {100 * c.get('held_by_clamp', 0):.0f} % "
                         "of its events)")
            rows.append(f"counterexample: {c.get('path') or '(not saved)'}: {what} (replay: "
                        "optform run FILE)")
        for r in self.reasons:
            rows.append(f"- {r}")
        return "\n".join(rows)

    __str__ = table

    def plot(self, ax=None, **kw):
        """Three panels drawn from the certificate's own data: ``V`` over the
        counterexample (or the first Monte Carlo run), the inter-event times, and the
        Monte Carlo runs against the certificate (each run's observed decay rate of
        ``e^T P e`` beside the certified rate; without a rate, each run's ``max V / V(0)``
        beside 1).

        Parameters
        ----------
        ax : Axes or sequence of up to 3 Axes, optional
            Where to draw (one axis: ``V`` only); default a new figure.
        **kw
            Passed to the ``V`` curve.

        Returns
        -------
        matplotlib Figure
        """
        import matplotlib

        if ax is None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        tr = self.trace or {}
        if ax is None:
            fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
        else:
            axes = list(ax) if isinstance(ax, list | tuple | np.ndarray) else [ax]
            fig = axes[0].figure
        t = np.asarray(tr.get("t", []), float)
        v = np.asarray(tr.get("V", []), float)
        a0 = axes[0]
        if t.size:
            a0.semilogy(t, np.maximum(v, 1e-300), **kw)
            fi = (self.counterexample or {}).get("first_increase_time")
            if fi is not None:
                a0.axvline(_num(fi), color="C3", ls="--", lw=1, label="first V increase")
                a0.legend(loc="best")
        else:
            a0.text(0.5, 0.5, "no trace stored", ha="center", va="center",
                    transform=a0.transAxes)
        a0.set_xlabel("time t (s)")
        a0.set_ylabel(tr.get("label", "V(t)"))
        a0.set_title(f"{self.verdict}: {self.claim.get('subject', '')} ({tr.get('source', '')})",
                     fontsize=9)
        if len(axes) > 1:
            a1 = axes[1]
            et = np.asarray(tr.get("event_t", []), float)
            ei = np.asarray(tr.get("event_interval", []), float)
            if et.size:
                a1.semilogy(et, np.maximum(ei, 1e-12), ".", ms=2)
            a1.set_xlabel("time t (s)")
            a1.set_ylabel("inter-event time (s)")
            a1.set_title("intervals between a vehicle's surfacings", fontsize=9)
        if len(axes) > 2:
            self._plot_monte_carlo(axes[2])
        fig.tight_layout()
        return fig

    def _plot_monte_carlo(self, ax):
        rows = [r for r in (self.monte_carlo or {}).get("rows", []) if r and "error" not in r]
        certified = {"rule": (self.proof or {}).get("decay_rate"),
                     "schedule": (self.schedule_fact or {}).get("decay_rate")}
        keys = [k for k in ("rule", "schedule") if any(k in (r.get("rates") or {}) for r in rows)]
        ax.set_xlabel("Monte Carlo run")
        if keys:
            for c, key in enumerate(keys):
                runs = [(k, r["rates"][key]) for k, r in enumerate(rows) if key in r["rates"]]
                x, y = np.array(runs, float).T
                y = np.where(np.isfinite(y), y, np.nan)
                ax.plot(x, y, "o", ms=4, color=f"C{c}", label=f"observed, P of the {key} LMI")
                if certified.get(key) is not None:
                    ax.axhline(certified[key], color=f"C{c}", ls="--", lw=1,
                               label=f"certified rate ({key}) {certified[key]:.3g} 1/s")
            ax.set_ylabel("decay rate of e^T P e (1/s)")
            ax.set_title("Monte Carlo against the certified rate", fontsize=9)
            ax.legend(fontsize=7, loc="best")
        elif rows and all("max_ratio" in r for r in rows):
            ratio = np.array([r["max_ratio"] for r in rows], float)
            ax.semilogy(np.arange(ratio.size), np.maximum(ratio, 1e-300), "o", ms=4)
            ax.axhline(1.0, color="k", ls=":", lw=1, label="V(0)")
            ax.set_ylabel("max V(t) / V(0)")
            ax.set_title("Monte Carlo runs (falsification only)", fontsize=9)
            ax.legend(fontsize=7, loc="best")
        else:
            ax.text(0.5, 0.5, "no Monte Carlo runs", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_ylabel("decay rate of e^T P e (1/s)")
            ax.set_title("Monte Carlo", fontsize=9)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int | float | np.floating | np.integer):
        return f"{float(v):.4g}"
    return str(v)


# ====================================================================== set-up
def _setup(topology, law, pinning, formation, gain, dim):
    """``(Scenario template, LoopData, matrices)`` for the certified closed loop."""
    from ..comm import LoopData
    from ..graphs import as_topology
    from ..sim import Scenario

    if isinstance(topology, Scenario):
        sc = topology.resolved()
        topo = sc.topology
        # the formation at t = 0, held stationary: the rules' claims assume a stationary
        # formation (or surfacing at every path break); the law's M is that of these points
        offsets = np.asarray(sc.formation.points, dtype=float)
        law_obj = sc.law
        gain = sc.gain
        pinning = sc.pinning
        dim = offsets.shape[1]
    else:
        topo = as_topology(topology)
        if isinstance(dim, bool) or dim not in (1, 2, 3):
            raise InvalidParameterError(f"dim={describe(dim)} is invalid: expected 1, 2 or 3")
        offsets = (np.zeros((topo.n, dim)) if formation is None
                   else np.asarray(formation, dtype=float).reshape(topo.n, -1))
        dim = offsets.shape[1]
        law_obj = law
    gain = check_positive("gain", gain)
    probe = Scenario(topology=topo, formation=offsets, initial=offsets, law=law_obj, gain=gain,
                     pinning=pinning, horizon=1.0)
    mats = probe.law.matrices(probe.topology, probe.formation.points, probe.pinning)
    return probe, LoopData(tuple(mats), gain), mats


#: Work a Monte Carlo of ``certify_trigger`` may be estimated at before it is refused
#: (vehicle-seconds simulated: ``trials x (N x horizon + MONTE_CARLO_RUN_OVERHEAD)``;
#: override ``allow_large=True`` / ``--allow-large``). One vehicle-second of a
#: self-triggered run costs about 30 us here, a run about 5 ms besides: 1e7 is about
#: five minutes; the default certify (20 runs of 4 vehicles over 20 s) is 5600.
MONTE_CARLO_WORK_LIMIT = 1e7
#: the cost of one run besides its vehicle-seconds (5 ms / 30 us), in vehicle-seconds
MONTE_CARLO_RUN_OVERHEAD = 200.0
#: ``K g horizon`` (``g`` the largest row sum of ``|M|``) above which the loop's time
#: scale ``1 / (K g)`` is below float64's resolution of the horizon (1e-12 relative)
TIME_SCALE_LIMIT = 1e12


def check_certify_work(trials: int, n: int, horizon: float, allow_large: bool) -> float:
    """The Monte Carlo's work estimate (vehicle-seconds); :class:`SizeLimitError` above
    :data:`MONTE_CARLO_WORK_LIMIT` unless ``allow_large``, before anything runs."""
    from .._validation import check_limit

    work = float(trials) * (float(n) * float(horizon) + MONTE_CARLO_RUN_OVERHEAD)
    check_limit("work", work, MONTE_CARLO_WORK_LIMIT, "vehicle-seconds",
                f"certify: trials={trials} Monte Carlo runs of N = {n} vehicles over "
                f"horizon = {horizon:g} s", allow_large, limit_name="MONTE_CARLO_WORK_LIMIT",
                where="optform.analysis._certify")
    return work


#: floating-point operations of a dense eigen-solve (about ``10 N^3``) above which
#: ``certify_schedule`` refuses it (N about 2700; a minute here); override ``allow_large``
DENSE_EIGEN_WORK = 2e11


def check_dense_work(n: int, what: str, allow_large: bool) -> None:
    """Refuse a dense ``(N, N)`` eigen-solve above :data:`DENSE_EIGEN_WORK` flop (or its
    ``3 x 8 N^2`` bytes above ``MEMORY_LIMIT``) unless ``allow_large``."""
    from .._limits import MEMORY_LIMIT
    from .._validation import check_limit

    check_limit("memory", 24.0 * n * n, MEMORY_LIMIT, "bytes", f"{what}, a dense eigen-solve "
                f"of N = {n}", allow_large, limit_name="MEMORY_LIMIT")
    check_limit("work", 10.0 * float(n) ** 3, DENSE_EIGEN_WORK, "flop", f"{what}, a dense "
                f"eigen-solve of N = {n}", allow_large, limit_name="DENSE_EIGEN_WORK",
                where="optform.analysis._certify")


def _check_entry(probe, loop, trials, horizon, allow_large) -> None:
    """What ``certify_trigger`` refuses before any work: one unpinned vehicle, a time
    scale float64 cannot resolve, a Monte Carlo above its work limit."""
    n = probe.topology.n
    if n == 1 and not np.any(np.asarray(probe.pinning) > 0):
        raise InvalidParameterError(
            "topology has n=1 vehicle and pinning=0: one unpinned vehicle has M = 0 (no "
            "neighbour, no pinning), so a self-triggered rule has nothing to trigger on; "
            "expected pinning > 0 or at least 2 vehicles")
    g = max(float(abs(m).sum(axis=1).max()) for m in loop.matrices)
    scale = loop.gain * g * float(horizon)
    if not scale <= TIME_SCALE_LIMIT:
        raise InvalidParameterError(
            f"gain={loop.gain:g} is invalid here: K g horizon = {scale:.3g} (g = {g:.3g}, the "
            f"largest row sum of |M|) exceeds {TIME_SCALE_LIMIT:g}: the loop's time scale "
            f"1/(K g) is below what float64 resolves over a {float(horizon):g} s horizon; "
            "expected a smaller gain (or rescale the time unit)")
    check_certify_work(trials, n, horizon, allow_large)


def _pinned(probe) -> bool:
    """Random formation offsets per run: only where they leave ``M`` unchanged (the
    displacement law with pinning; the other laws' ``M`` depends on the formation)."""
    p = probe.pinning
    return (probe.law.name == "displacement" and p is not None
            and bool(np.any(np.asarray(p, dtype=float) > 0)))


def _build_rule(rule, params):
    from ..comm import TriggerRule, trigger_rule

    given = {k: v for k, v in params.items() if v is not None}
    if isinstance(rule, TriggerRule):
        if given:
            raise InvalidParameterError(
                f"{', '.join(sorted(given))} given with a rule object: set them on the rule "
                f"({type(rule).__name__}(...)) instead")
        return rule
    if not isinstance(rule, str):
        raise InvalidParameterError(
            f"rule={describe(rule)} is invalid: expected a rule name or an "
            "optform.comm.TriggerRule")
    return trigger_rule(rule, **given)


def _scenario(probe, rule, x0, offsets, horizon, name, samples=201):
    from ..sim import Scenario

    return Scenario(topology=probe.topology, formation=offsets, initial=offsets + x0,
                    law=probe.law, gain=probe.gain, pinning=probe.pinning, communication=rule,
                    horizon=horizon, samples=samples, name=name)


# ====================================================================== Monte Carlo
def _mc_row(sc, p_list, claim_kind):
    from ..sim import simulate
    from ._counterexample import lyapunov_rate, replay

    res = simulate(sc, progress=False)
    st = replay(sc, res)
    audit = res.stats.get("audit") or {}
    parts = {k: {"violations": int(v["violations"]), "first_violation": v["first_violation"],
                 "worst": v["worst"], "checked": int(v["checked"]), "vehicle": v["vehicle"]}
             for k, v in audit.items()}
    violated = any(v["violations"] > 0 for v in parts.values())
    row = {"surfacings": int(res.stats["surfacings"]),
           "engine_increases": int(res.stats.get("lyapunov_increases", 0)),
           "increases": st.increases, "first_increase": st.first_increase,
           "max_rate": st.max_rate, "max_ratio": st.max_ratio,
           "V_ratio": st.V_end / st.V0 if st.V0 > 0 else 0.0,
           "deadlock": res.stats.get("deadlock"), "min_interval": res.stats.get("min_interval"),
           "horizon_reached": res.stats.get("horizon_reached"), "violated": bool(violated),
           "parts": parts, "rates": {k: lyapunov_rate(res, p) for k, p in p_list.items()}}
    return row


def _mc_task(payload):
    """Worker entry (picklable): ``(scenario_dict, p_list, claim_kind)`` -> row."""
    from ..sim import Scenario

    spec, p_list, claim_kind = payload
    try:
        return _mc_row(Scenario.from_dict(spec, source="certify"), p_list, claim_kind)
    except OptformError as exc:  # a failed case is data
        return {"error": f"{type(exc).__name__}: {exc}"}


def _monte_carlo(probe, rule, trials, horizon, gen, p_list, claim_kind, executor, workers,
                 progress, label):
    n, dim = probe.topology.n, probe.formation.offsets.shape[1]
    pinned = _pinned(probe)
    scen, inits = [], []
    base = np.asarray(probe.formation.offsets, dtype=float)
    for k in range(int(trials)):
        x0 = gen.uniform(-5.0, 5.0, size=(n, dim))
        off = gen.uniform(-3.0, 3.0, size=(n, dim)) if pinned else base
        scen.append(_scenario(probe, rule, x0, off, horizon, f"{label}_trial{k}"))
        inits.append((x0, off))
    t0 = time.perf_counter()
    name = executor
    if executor == "auto":
        name = "processes" if n >= PARALLEL_N and trials > 1 else "serial"
    rows: list = [None] * len(scen)
    if name == "serial":
        for k, sc in enumerate(scen):
            rows[k] = _mc_row(sc, p_list, claim_kind)
            if progress:
                print(f"[certify] Monte Carlo run {k + 1}/{len(scen)}", file=sys.stderr)
    else:
        from ..sweep import executor_from_name

        ex = executor_from_name(name, workers=workers)
        tasks = [(sc.to_dict(), p_list, claim_kind) for sc in scen]
        for k, ok, value in ex.map(_mc_task, tasks):
            rows[k] = value if ok else {"error": str(value)}
            if progress:
                print(f"[certify] Monte Carlo run {k + 1}/{len(scen)} done", file=sys.stderr)
    return scen, inits, rows, name, time.perf_counter() - t0


def _mc_summary(rows, trials, seed, horizon, executor, elapsed, tol=1e-4):
    good = [r for r in rows if r and "error" not in r]
    part_runs: dict = {}
    for r in good:
        for k, v in (r.get("parts") or {}).items():
            part_runs.setdefault(k, 0)
            part_runs[k] += v["violations"] > 0
    worst: dict = {}
    for r in good:
        for k, v in r["rates"].items():
            worst[k] = min(worst.get(k, np.inf), v)
    mins = [r["min_interval"] for r in good if r.get("min_interval") is not None]
    return {"runs": len(rows), "seed": seed, "horizon": horizon, "executor": executor,
            "failed_runs": len(rows) - len(good),
            "runs_with_increase": sum(r["increases"] > 0 for r in good),
            "runs_above_V0": sum(r["max_ratio"] > 1.0 + 1e-9 for r in good),
            "zeno": sum(r["deadlock"] is not None for r in good),
            "runs_violating_part": part_runs,
            "converged": sum(r["V_ratio"] <= tol for r in good),
            "worst_rate": worst, "min_interval": min(mins) if mins else None,
            "surfacings": int(sum(r["surfacings"] for r in good)), "time_s": elapsed,
            "rows": [{k: v for k, v in r.items()} for r in rows]}


# ====================================================================== traces
def _trace(sc, res, source, q=None):
    """Plot data: the claimed V on the samples and every inter-event time."""
    import scipy.sparse as sp

    err = np.asarray(res.positions - res.references)
    if q is None:
        mats = sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)
        q = [0.5 * (sp.csr_array(m) + sp.csr_array(m).T) for m in mats]
    v = np.zeros(res.t.size)
    for k in range(err.shape[2]):
        qk = sp.csr_array(q[min(k, len(q) - 1)])
        v += 0.5 * np.einsum("ti,ti->t", err[:, :, k], (qk @ err[:, :, k].T).T)
    step = max(1, res.t.size // TRACE_POINTS)
    ev = res.events
    keep = np.isfinite(ev.interval)
    et, ei, evh = ev.time[keep], ev.interval[keep], ev.vehicle[keep]
    estep = max(1, et.size // (2 * TRACE_POINTS))
    return {"t": res.t[::step], "V": v[::step], "event_t": et[::estep],
            "event_interval": ei[::estep], "event_vehicle": evh[::estep], "source": source,
            "label": "V = 1/2 sum e^T M e"}


# ====================================================================== rule certificate
def _claim_kind(claim) -> str:
    """What the adversarial search can falsify: "V" (any increase of V) or "W" (V above
    V(0): W = V + sum eta >= V, W(0) = V(0)); "" where the monotone part allows V to rise
    (a dead band's offset: the Monte Carlo audits it, the search does not)."""
    c = claim.claim
    if "outside the ball" in c:
        return ""
    if c.startswith("V non-increasing"):
        return "V"
    if c.startswith("W non-increasing"):
        return "W"
    return ""


#: verdicts from the strongest to the weakest (the overall verdict is the weakest part's)
_STRENGTH = {"CERTIFIED": 2, "UNKNOWN": 1, "REFUTED": 0}
#: a counterexample's cause is the clamp when more than this fraction of its events were
#: held by tau_min
CLAMP_CAUSE_FRACTION = 0.5


def _statement(rule, claim) -> str:
    s = f"{type(rule).__name__} ({rule.rule_name}): {claim.claim}, {claim.lyapunov}"
    if claim.ball:
        s += f"; ball: {claim.ball}"
    return s


def certify_trigger(topology, rule="dfj", *, law="displacement", pinning=0.0, formation=None,
                    gain: float = 1.0, dim: int = 1, a=None, sigma=None, epsilon=None,
                    tau_min=None, tau_max=None, trials: int = 20, horizon: float = 20.0,
                    search: bool = True, search_evals: int = 60, search_time: float = 2.0,
                    lmi: bool = True, rng=0, executor: str = "auto", workers=None, out=None,
                    progress: bool = False, allow_large: bool = False) -> TriggerCertificate:
    """Answer for a self-triggered rule's own claim with CERTIFIED, REFUTED or UNKNOWN.

    Parameters
    ----------
    topology : Topology, anything :func:`optform.graphs.as_topology` takes, or Scenario
        A :class:`~optform.Scenario` gives topology, law, gain, pinning and formation
        offsets (the arguments of the same name are then ignored) and, if ``rule`` is
        None, its communication model.
    rule : str or TriggerRule
        A name of :data:`optform.comm.TRIGGER_RULES` or a rule object.
    law, pinning, formation, gain, dim :
        The closed loop (``pinning`` 0: consensus; > 0: random offsets per run).
    a, sigma, epsilon, tau_min, tau_max :
        Rule parameters (with a rule name; None keeps the rule's default).
    trials, horizon :
        Seeded Monte Carlo (falsification only): runs and their length (s).
    search, search_evals, search_time :
        Adversarial search for a counterexample when no proof applies.
    lmi : bool
        Solve the LMI certificates (rule rate and schedule fact; needs cvxpy).
    rng : int, Generator or None
        Seed of the Monte Carlo and the search.
    executor : {"auto", "serial", "processes", "dask"} or executor object
        Where the Monte Carlo runs (:mod:`optform.sweep`); "auto": worker processes from
        ``PARALLEL_N`` vehicles on.
    out : path, optional
        Folder for the JSON report and the counterexample TOML.
    progress : bool
        Progress lines on stderr.
    allow_large : bool
        Run even when the Monte Carlo's work estimate (:func:`check_certify_work`) exceeds
        :data:`MONTE_CARLO_WORK_LIMIT`.

    Returns
    -------
    TriggerCertificate

    Raises
    ------
    InvalidParameterError
        A parameter of the wrong type or range (the message names it), one unpinned
        vehicle (``M = 0``: nothing to trigger on), a gain whose time scale
        ``1 / (K g)`` the horizon cannot resolve in float64.
    SizeLimitError
        The Monte Carlo's work estimate above :data:`MONTE_CARLO_WORK_LIMIT` (unless
        ``allow_large``), before anything runs.

    Examples
    --------
    >>> from optform.graphs import named
    >>> certify_trigger(named("path", 4), rule="dfj", trials=2, horizon=5.0,
    ...                 lmi=False).verdict
    'CERTIFIED'
    """
    t_start = time.perf_counter()
    from ..sim import Scenario

    timings: dict = {}
    if isinstance(topology, Scenario) and rule is None:
        rule = topology.communication
    rule = _build_rule(rule if rule is not None else "dfj",
                       {"a": a, "sigma": sigma, "epsilon": epsilon, "tau_min": tau_min,
                        "tau_max": tau_max})
    horizon = check_positive("horizon", horizon)
    for name, val in (("trials", trials), ("search_evals", search_evals)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 0:
            raise InvalidParameterError(f"{name}={describe(val)} is invalid: expected an "
                                        "integer >= 0")
    search_time = check_positive("search_time", search_time)
    for name, val in (("search", search), ("lmi", lmi), ("progress", progress),
                      ("allow_large", allow_large)):
        check_bool(name, val)
    if workers is not None:
        check_int("workers", workers, minimum=1)
    if not isinstance(executor, str) or executor != "auto":
        from ..sweep import executor_from_name

        executor_from_name(executor, workers=workers)  # validates the name now
    gen = make_rng(rng)
    seed = rng if isinstance(rng, int) else None
    probe, loop, mats = _setup(topology, law, pinning, formation, gain, dim)
    n = probe.topology.n
    _check_entry(probe, loop, trials, horizon, allow_large)
    label = f"certify_{probe.topology.name}_{rule.rule_name}"
    claim = rule.guarantee()
    kind = _claim_kind(claim)
    reasons: list = []
    # ---------------------------------------------------------------- conditions
    t0 = time.perf_counter()
    conds = [c.to_dict() for c in rule.conditions(loop)]
    const_ok = True
    # an empty interval [tau_min, tau_max] (tau_min above an "auto" tau_max) is bad input
    tmin, tmax = rule.clamp.resolve(n, loop.diag, loop.gain)
    try:
        rule.constants(loop)
    except InvalidParameterError as exc:
        const_ok = False
        tmin = tmax = None
        conds.append({"name": "rule accepts parameters", "holds": False, "value": None,
                      "bound": None, "relation": "", "source": rule.source, "detail": str(exc),
                      "vehicle": None})
    failed = [c for c in conds if c["holds"] is False]
    proof_ok = bool(claim.proven and not failed and const_ok)
    timings["conditions"] = time.perf_counter() - t0
    # ---------------------------------------------------------------- schedule fact
    t0 = time.perf_counter()
    sched_cert = None
    sampling = "broadcast" if rule.control_from_broadcast else "hub"
    sf = {"certified": False, "decay_rate": None, "tau_max_max": None}
    if const_ok:
        suff = 1.0 / (loop.gain * loop.diag)
        sf.update(tau_min=tmin, tau_max=tmax, sufficient_bound=suff,
                  sufficient_met=bool(np.all(tmax < suff)),
                  tau_max_max=float(np.max(tmax)), sampling=sampling)
        if not np.all(np.isfinite(tmax)):
            sf["statement"] = ("tau_max = inf: the clamp alone guarantees nothing (the rule's "
                               "own proof, if any, must)")
        elif lmi:
            sched_cert = _lmi_call("schedule", lambda: _async(loop, tmax, sampling), reasons)
            if sched_cert is not None:
                sf["lmi"] = sched_cert.to_dict(matrices=False)
                sf["certified"] = sched_cert.verified
                sf["decay_rate"] = sched_cert.decay_rate if sched_cert.verified else None
                sf["statement"] = (
                    f"any rule whose intervals stay in the clamp converges: "
                    f"e^T P e decays at rate >= {sched_cert.decay_rate:.4g} 1/s "
                    f"(input-delay LMI, {sampling} sampling, verified)"
                    if sched_cert.verified else
                    f"the LMI did not certify the clamp ({sched_cert.status})")
                if sf["sufficient_met"]:
                    sf["statement"] += "; tau_max_i < 1/(K M_ii) also makes any rule converge"
        else:
            sf["statement"] = ("tau_max_i < 1/(K M_ii): any rule converges with this clamp "
                               "(a fact about the schedule)" if sf["sufficient_met"] else
                               "the sufficient bound tau_max_i < 1/(K M_ii) is not met")
    timings["schedule_lmi"] = time.perf_counter() - t0
    # ---------------------------------------------------------------- rule rate LMI
    t0 = time.perf_counter()
    rule_cert = None
    if proof_ok and lmi:
        qc = rule.quadratic_condition(loop)
        if qc is not None:
            rule_cert = _lmi_call("rule", lambda: _trigger(loop, qc), reasons)
        else:
            reasons.append("no LMI rate: the rule keeps no homogeneous quadratic condition "
                           "(dynamic rule or dead band)")
    timings["rule_lmi"] = time.perf_counter() - t0
    # ---------------------------------------------------------------- Monte Carlo
    p_list = {}
    if rule_cert is not None and rule_cert.verified:
        p_list["rule"] = rule_cert.lyapunov
    if sched_cert is not None and sched_cert.verified:
        p_list["schedule"] = sched_cert.lyapunov
    mc = {"runs": 0, "worst_rate": {}}
    scen, inits, rows = [], [], []
    t0 = time.perf_counter()
    simulable = const_ok and loop.symmetric
    if simulable and trials:
        scen, inits, rows, exname, el = _monte_carlo(probe, rule, trials, horizon, gen, p_list,
                                                     kind, executor, workers, progress, label)
        mc = _mc_summary(rows, trials, seed, horizon, exname, el)
    elif not loop.symmetric:
        reasons.append("M is not symmetric (a directed graph, or a law whose M is not "
                       "symmetric): V = 1/2 e^T M e is not a "
                       "Lyapunov function there, the claim is not defined; no Monte Carlo")
    timings["monte_carlo"] = time.perf_counter() - t0
    # ---------------------------------------------------------------- verdict
    t0 = time.perf_counter()
    ctx = {"probe": probe, "rule": rule, "rows": rows, "inits": inits, "scen": scen,
           "horizon": horizon, "gen": gen, "evals": search_evals, "budget": search_time,
           "loop": loop, "kind": kind, "label": label, "out": out, "search": search,
           "simulable": simulable, "const_ok": const_ok, "failed": failed, "mc": mc,
           "claim": claim}
    parts = {p.kind: _part_verdict(p, ctx) for p in claim.parts}
    verdict = min((pv["verdict"] for pv in parts.values()), key=_STRENGTH.get,
                  default="UNKNOWN")
    cex = None
    for kind_p in ("monotone", "ball", "min_interval"):
        pv = parts.get(kind_p)
        if pv is not None and pv["verdict"] == "REFUTED":
            cex = pv.pop("_cex")
            break
    if cex is None:  # a contradiction that did not confirm, or a part's search result
        for pv in parts.values():
            if pv.get("_cex") is not None:
                cex = pv["_cex"]
                break
    for pv in parts.values():
        pv.pop("_cex", None)
    proof = None
    if verdict == "CERTIFIED":
        proof = _proof(rule, claim, conds, rule_cert, loop, mc)
    reasons = _verdict_reasons(parts, verdict, claim, rule, failed, reasons, mc)
    timings["verdict"] = time.perf_counter() - t0
    trace = None
    if cex is not None and cex.get("result") is not None:
        trace = _trace(cex["scenario"], cex["result"], "counterexample")
    elif rows and scen and rows[0] and "error" not in rows[0]:
        from ..sim import simulate

        trace = _trace(scen[0], simulate(scen[0], progress=False), "Monte Carlo run 0")
    if cex is not None:
        cex = {k: v for k, v in cex.items() if k not in ("result", "scenario")}
    params = {"topology": probe.topology.name, "n": n, "directed": probe.topology.directed,
              "rule": rule.rule_name, "rule_parameters": rule.describe(),
              "law": probe.law.name, "pinning": probe.pinning, "gain": loop.gain,
              "dim": int(probe.formation.offsets.shape[1]), "trials": int(trials),
              "horizon": horizon, "seed": seed, "lmi": bool(lmi), "search": bool(search)}
    claim_d = dict(claim.to_dict(), subject=f"rule {rule.rule_name!r}",
                   statement=_statement(rule, claim))
    timings["total"] = time.perf_counter() - t_start
    cert = TriggerCertificate(
        verdict=verdict, claim=claim_d, proof=proof, counterexample=cex, conditions=conds,
        lmi={"rule": None if rule_cert is None else rule_cert.to_dict(matrices=False),
             "schedule": None if sched_cert is None else sched_cert.to_dict(matrices=False)},
        monte_carlo=mc, schedule_fact=sf, reasons=reasons, parameters=params, timings=timings,
        trace=trace, parts=parts)
    return _write(cert, out, label)


_PART_NAMES = {"monotone": "the monotone function", "ball": "the dead band's ball",
               "min_interval": "the minimum interval"}


def _part_verdict(part, ctx) -> dict:
    """CERTIFIED / REFUTED / UNKNOWN for one part of a guarantee (see certify_trigger)."""
    kind = part.kind
    rows, scen, mc = ctx["rows"], ctx["scen"], ctx["mc"]
    out = {"verdict": "UNKNOWN", "statement": part.statement, "proven": bool(part.proven),
           "source": part.source, "reasons": [], "runs": int(mc.get("runs", 0)),
           "runs_violating": 0, "counterexample": None, "_cex": None}
    bad = [k for k, r in enumerate(rows)
           if r and "error" not in r and (r.get("parts") or {}).get(kind, {}).get("violations")]
    checked = sum((r.get("parts") or {}).get(kind, {}).get("checked", 0)
                  for r in rows if r and "error" not in r)
    out["runs_violating"] = len(bad)
    out["checks"] = int(checked)
    proven = bool(part.proven and not ctx["failed"] and ctx["const_ok"])
    if bad:
        k = bad[0]
        r = rows[k]["parts"][kind]
        cex = _confirm(scen[k], ctx["out"],
                       ctx["label"] if kind == "monotone" else f"{ctx['label']}_{kind}",
                       f"# counterexample to the {kind} part of rule "
                       f"{ctx['rule'].rule_name!r}: {part.statement} (optform certify)",
                       part=kind)
        cex["monte_carlo_run"] = k
        if not _adopt(out, cex, ctx, kind,
                      f"fails in {len(bad)} of {mc.get('runs', 0)} Monte Carlo runs; run {k}, "
                      f"confirmed by replaying its file: first at t = {r['first_violation']:.6g}"
                      f" s, worst relative excess {r['worst']:.4g}"
                      + (" (its proof is contradicted: a bug in the proof or the engine, "
                         "please report it with the counterexample file)" if proven else "")):
            out["reasons"].append(f"the engine saw it fail in Monte Carlo run {k}, but the "
                                  "replayed file did not confirm it")
        return out
    if kind == "monotone" and not proven and ctx["simulable"] and ctx["kind"] and (
            ctx["search"]):
        res = _search(ctx["probe"], ctx["rule"], rows, ctx["inits"], [], ctx["horizon"],
                      ctx["gen"], ctx["evals"], ctx["budget"], ctx["loop"], ctx["kind"],
                      ctx["label"])
        if res.found:
            cex = _confirm(res.scenario, ctx["out"], ctx["label"],
                           f"# counterexample to '{ctx['claim'].claim}' of rule "
                           f"{ctx['rule'].rule_name!r}: V increases (optform certify)")
            cex["search"] = res.to_dict()
            if not _adopt(out, cex, ctx, kind,
                          f"counterexample: V increases at t = {cex['first_increase_time']:.6g}"
                          f" s (exact engine: {cex['lyapunov_increases']} increases, audit: "
                          f"{cex['audit_increases']})"):
                out["reasons"].append("the search found an increase that the replayed file "
                                      "did not confirm")
            return out
        out["reasons"].append(
            f"no counterexample in {res.evaluations} adversarial runs ({res.time_s:.2g} s) and "
            f"{mc.get('runs', 0)} Monte Carlo runs; largest V'/(K r_max V) = "
            f"{res.history[-1] if res.history else float('nan'):.3g}")
    if proven:
        out["verdict"] = "CERTIFIED"
        out["reasons"].insert(0, f"proven ({part.source}); every condition of the proof holds")
        if mc.get("runs"):
            out["reasons"].append(f"audited in {mc['runs']} Monte Carlo runs ({checked} checks): "
                                  "no violation (falsification only)")
    elif not part.proven:
        out["reasons"].insert(0, f"no proof of this part: {part.source}")
    else:
        out["reasons"].insert(0, "its proof needs conditions that fail here")
    return out


#: what a part's verdict keeps of its counterexample
_CEX_KEYS = ("path", "first_violation_time", "worst", "engine_violations", "audit_violations",
             "held_by_clamp", "cause", "without_clamp", "monte_carlo_run")


def _adopt(out, cex, ctx, kind, reason) -> bool:
    """A part's counterexample: REFUTED with its cause when the replayed file confirms it
    (returns whether it did)."""
    out["_cex"] = cex
    if not cex["confirmed"]:
        return False
    _add_cause(cex, ctx, kind)
    out["verdict"] = "REFUTED"
    out["counterexample"] = {key: cex[key] for key in _CEX_KEYS if key in cex}
    out["reasons"].append(reason)
    return True


def _add_cause(cex, ctx, kind):
    """REFUTED names its cause: the fraction of the counterexample's events held by the
    clamp (tau_min), and, when the clamp held most of them, what the same start does
    without it (``cex["without_clamp"]``)."""
    res = cex.get("result")
    ev = res.events
    after = ev.time > 0
    held = float(np.mean(ev.clamp[after] == 1)) if np.any(after) else 0.0
    cex["held_by_clamp"] = held
    cex["cause"] = "clamp" if held > CLAMP_CAUSE_FRACTION else "condition"
    if cex["cause"] != "clamp":
        return
    import dataclasses

    from ..sim import simulate

    sc = cex["scenario"]
    rule = sc.communication
    free = dataclasses.replace(rule, clamp=dataclasses.replace(rule.clamp, tau_min=0.0))
    back = sc.replace(communication=free, name=sc.name + "_without_clamp")
    r2 = simulate(back, progress=False)
    aud = (r2.stats.get("audit") or {}).get(kind) or {}
    acc = r2.stats.get("accumulation")
    first = aud.get("first_violation")
    out = {"tau_min": 0.0, "part": kind, "violations": int(aud.get("violations") or 0),
           "first_violation": first, "accumulation": acc,
           "lyapunov_increases": r2.stats.get("lyapunov_increases"),
           "horizon_reached": r2.stats.get("horizon_reached"),
           "surfacings": int(r2.stats.get("surfacings") or 0)}
    if first is not None:
        out["outcome"] = "violation"
        out["statement"] = (f"without tau_min the {kind} part fails too, first at t = "
                            f"{first:.6g} s")
    elif acc is not None:
        out["outcome"] = "accumulation"
        out["statement"] = (f"without tau_min the rule reaches an accumulation of events at "
                            f"t* = {acc['time']:.6g} s ({acc['cause']}, vehicles "
                            f"{acc['vehicles']}) with no violation of the {kind} part before it")
    else:
        out["outcome"] = "holds"
        out["statement"] = (f"without tau_min the {kind} part holds on this start up to "
                            f"t = {r2.stats.get('horizon_reached'):.6g} s")
    cex["without_clamp"] = out


def _verdict_reasons(parts, verdict, claim, rule, failed, reasons, mc):
    """The certificate's reasons: the verdict's, then each part's, then what was tried."""
    lines = []
    refuted = [k for k, p in parts.items() if p["verdict"] == "REFUTED"]
    for k in refuted:
        cx = parts[k].get("counterexample") or {}
        cause = cx.get("cause")
        line = f"{_PART_NAMES.get(k, k)} is REFUTED: {parts[k]['reasons'][0]}"
        if cause == "clamp":
            line += (f"; the clamp tau_min held {100 * cx['held_by_clamp']:.0f} % of its events, "
                     "so what is refuted is the condition together with the clamp")
            wc = cx.get("without_clamp")
            if wc:
                line += f"; {wc['statement']}"
        elif cause == "condition":
            line += (f"; the clamp held {100 * cx['held_by_clamp']:.0f} % of its events: what is "
                     "refuted is the rule itself, not its clamp")
        lines.append(line)
    for k, p in parts.items():
        if k in refuted:
            continue
        lines.append(f"{_PART_NAMES.get(k, k)}: {p['verdict']} ({'; '.join(p['reasons'])})")
    if not claim.proven and not refuted:
        lines.append(f"no proof of the claim for {rule.rule_name!r}: {claim.source}")
    for c in failed:
        lines.append(f"condition {c['name']!r} fails: {c.get('detail') or c['source']}")
    if verdict != "CERTIFIED" and not refuted:
        lines.append("overall UNKNOWN: the weakest part's verdict")
    if mc.get("zeno") and "min_interval" not in parts:
        lines.append(f"note: {mc['zeno']} of {mc['runs']} Monte Carlo runs stopped at an "
                     "accumulation of events (Zeno): the claim holds up to that time but "
                     "includes no minimum inter-event time; a dead band (epsilon > 0) gives one")
    return lines + list(reasons)


def _async(loop, tmax, sampling):
    from ._trigger_lmi import asynchronous_lmi

    return asynchronous_lmi(loop, tmax, sampling=sampling, rate=True,
                            rate_steps=6 if loop.n <= 20 else 4)


def _trigger(loop, qc):
    from ._trigger_lmi import trigger_lmi

    return trigger_lmi(loop, qc, rate=True, rate_steps=8 if loop.n <= 20 else 5)


def _lmi_call(what, fn, reasons):
    """Run an LMI certificate; a missing cvxpy or a solver crash is a reason, not an error."""
    try:
        return fn()
    except ImportError as exc:
        reasons.append(f"LMI ({what}) not solved: {exc} (install cvxpy and clarabel)")
    except InvalidParameterError as exc:
        reasons.append(f"LMI ({what}) not posed: {exc}")
    return None


def _proof(rule, claim, conds, rule_cert, loop, mc):
    used = [{"name": c["name"], "value": c["value"], "bound": c["bound"],
             "relation": c["relation"], "source": c["source"]}
            for c in conds if c["holds"] is True]
    method = ["closed-form"]
    lm = None
    rate = None
    p = None
    if rule_cert is not None:
        lm = rule_cert.to_dict(matrices=False)
        if rule_cert.verified:
            method.append("lmi")
            rate = rule_cert.decay_rate
            p = [np.asarray(m).tolist() for m in rule_cert.lyapunov]
    mi = {"value": None, "formula": claim.min_interval, "source": claim.source}
    if hasattr(rule, "minimum_interval") and claim.min_interval:
        h = np.asarray(rule.minimum_interval(loop, 1.0), dtype=float)
        mi.update(value=float(h.min()), for_V0=1.0,
                  note="per unit V(0); scales as 1/sqrt(V(0))")
    return {"method": method, "conditions": used, "lmi": lm, "decay_rate": rate,
            "lyapunov_matrix": p, "lyapunov": claim.lyapunov, "min_interval": mi,
            "source": claim.source}


def _search(probe, rule, rows, inits, bad_runs, horizon, gen, evals, budget, loop, kind,
            label):
    from ._counterexample import search as _adversarial

    n, dim = probe.topology.n, probe.formation.offsets.shape[1]
    seeds = []
    order = sorted(range(len(rows)), key=lambda k: -(rows[k] or {}).get("max_rate", -np.inf)
                   if rows[k] and "error" not in rows[k] else np.inf)
    for k in ([bad_runs[0]] if bad_runs else []) + order[:2]:
        if k < len(inits):
            seeds.append((f"Monte Carlo run {k}", inits[k][0]))
    m = np.asarray(loop.matrices[0].toarray(), dtype=float)
    w, v = np.linalg.eigh(0.5 * (m + m.T))
    for j in (-1, -2):
        seeds.append((f"mode of lambda = {w[j]:.4g} (fastest)", 5.0 * np.repeat(
            v[:, j][:, None], dim, axis=1) / max(np.abs(v[:, j]).max(), 1e-300)))
    pinned = _pinned(probe)
    h = min(horizon, 10.0)

    def make(x0, off):
        return _scenario(probe, rule, x0, off, h, f"{label}_search", samples=2)

    return _adversarial(make, n, dim, seeds=seeds, pinned=pinned,
                        offsets=probe.formation.offsets, rng=gen, max_evals=evals,
                        time_budget=budget, refine=4 if bad_runs else 8)


def _confirm(sc, out, label, header, part="monotone"):
    from ._counterexample import confirm

    path = None if out is None else Path(out) / f"{label}_counterexample.toml"
    sc = sc.replace(name=f"{label}_counterexample", samples=401)
    return confirm(sc, path, header, part=part)


def _write(cert, out, label):
    if out is None:
        return cert
    p = Path(out) / f"{label}.json"
    cert = TriggerCertificate(**{**cert.__dict__, "report": str(p)})
    cert.save(p)
    return cert


# ====================================================================== schedules
def certify_schedule(topology, tau_max, *, kind: str = "individual", tau_min: float = 0.0,
                     law="displacement", pinning=1.0, formation=None, gain: float = 1.0,
                     dim: int = 1, sampling: str = "hub", trials: int = 20,
                     horizon: float = 20.0, search: bool = True, rng=0, out=None,
                     progress: bool = False, allow_large: bool = False) -> TriggerCertificate:
    """Certify that every surfacing schedule in a box converges, or refute it.

    The claim: with ``kind="individual"`` every schedule in which vehicle ``i``'s
    intervals stay in ``(0, tau_max_i]`` (arbitrary offsets and interleavings), with
    ``kind="periodic"`` every synchronous schedule (all vehicles together) with
    intervals in ``(0, tau_max]``, converges exponentially: ``e^T P e`` decays at a rate
    ``alpha``. CERTIFIED from the verified LMI (:func:`asynchronous_lmi`,
    :func:`synchronous_lmi`); REFUTED from a schedule in the box whose exact monodromy
    (:func:`optform.analysis.periods_stability`) has spectral radius >= 1, replayed
    with the exact engine; UNKNOWN otherwise (with the solver's status). ``tau_min``
    (s, one value or one per vehicle, default 0) is the shortest interval of the box,
    reported as the certificate's minimum interval.

    Raises
    ------
    InvalidParameterError
        ``tau_min`` negative or not a number, or above ``tau_max`` (an empty interval; the
        period with ``kind="periodic"``), naming the values.

    Examples
    --------
    >>> import numpy as np
    >>> from optform.graphs import named
    >>> cert = certify_schedule(named("ring", 6), 0.39, kind="periodic", trials=2)
    >>> cert.verdict   # 2/(K lambda_max) = 0.4 with pinning ones
    'CERTIFIED'
    """
    from ..comm import CommonPeriod, IndividualPeriods

    t_start = time.perf_counter()
    check_choice("kind", kind, ("individual", "periodic"))
    gen = make_rng(rng)
    seed = rng if isinstance(rng, int) else None
    probe, loop, mats = _setup(topology, law, pinning, formation, gain, dim)
    n = probe.topology.n
    check_certify_work(trials, n, check_positive("horizon", horizon),
                       check_bool("allow_large", allow_large))
    check_dense_work(n, "certify_schedule: the exact common period", allow_large)
    from ._trigger_lmi import _check_box

    tmax = _check_box("tau_max", tau_max, n)  # 1 or N values > 0, inf allowed
    if kind == "periodic" and np.ptp(tmax) > 0:
        raise InvalidParameterError("tau_max must be one value with kind='periodic'")
    tmin = _check_interval(tau_min, tmax, kind)
    label = f"certify_{probe.topology.name}_{kind}"
    reasons: list = []
    timings: dict = {}
    t0 = time.perf_counter()
    from ._trigger_lmi import asynchronous_lmi, synchronous_lmi

    try:
        cert = (synchronous_lmi(loop, tmax, rate=True) if kind == "periodic"
                else asynchronous_lmi(loop, tmax, sampling=sampling, rate=True))
    except ImportError as exc:
        cert = None
        reasons.append(f"LMI not solved: {exc}")
    timings["lmi"] = time.perf_counter() - t0
    exact = _exact_period(mats, loop.gain)
    statement = (f"every schedule with vehicle i's intervals in (0, tau_max_i] (any offsets "
                 f"and interleavings, {sampling} sampling) converges exponentially"
                 if kind == "individual" else
                 "every synchronous schedule with intervals in (0, tau_max] converges "
                 "exponentially")
    claim = {"claim": "exponential convergence", "lyapunov": "V_P = e^T P e (from the LMI)",
             "assumptions": ["stationary formation", "extrapolated records (hub model)"
                             if sampling == "hub" else "broadcast states"],
             "source": "input-delay LMI (Fridman 2010)" if kind == "individual" else
             "polytopic jump-map LMI", "ball": None, "min_interval": None, "proven": None,
             "subject": f"{kind} schedule, tau_max up to {float(np.max(tmax)):.4g} s",
             "statement": statement}
    # ---------------------------------------------------------------- refutation
    t0 = time.perf_counter()
    cex = None
    verdict = "UNKNOWN"
    if cert is not None and cert.verified:
        verdict = "CERTIFIED"
        reasons.append(f"LMI verified: margins {cert.margins}")
    else:
        if cert is not None:
            reasons.append(f"LMI not verified: {cert.status}")
        if search and np.all(np.isfinite(tmax)):
            bad = _unstable_periods(probe, tmax, kind, gen, exact)
            if bad is not None:
                per, off, x0, rho = bad
                model = (CommonPeriod(float(per[0])) if kind == "periodic"
                         else IndividualPeriods(tuple(per), tuple(off)))
                hz = float(max(horizon, 40 * np.max(per)))
                sc = _scenario(probe, model, x0, np.asarray(probe.formation.offsets), hz,
                               f"{label}_counterexample", samples=401)
                cex = _confirm_divergence(sc, out, label, rho)
                if cex["confirmed"]:
                    verdict = "REFUTED"
                    reasons.insert(0, f"the constant periods {np.round(per, 6).tolist()} "
                                   f"(offsets {np.round(off, 6).tolist()}) in the box have "
                                   f"monodromy spectral radius {rho:.6g} >= 1")
            else:
                reasons.append("no constant period vector of the box tried is unstable "
                               "(exact monodromy)")
    timings["search"] = time.perf_counter() - t0
    # ---------------------------------------------------------------- Monte Carlo
    t0 = time.perf_counter()
    rows = []
    p_list = {"schedule": cert.lyapunov} if cert is not None and cert.verified else {}
    if trials and np.all(np.isfinite(tmax)):
        for k in range(int(trials)):
            frac = gen.integers(1, 9, size=n) / 8.0      # commensurate periods in the box
            per = np.full(n, frac[0]) * tmax if kind == "periodic" else frac * tmax
            off = np.zeros(n) if kind == "periodic" else gen.integers(0, 8, size=n) / 8.0 * per
            model = (CommonPeriod(float(per[0])) if kind == "periodic"
                     else IndividualPeriods(tuple(per), tuple(off)))
            x0 = gen.uniform(-5.0, 5.0, size=probe.formation.offsets.shape)
            sc = _scenario(probe, model, x0, np.asarray(probe.formation.offsets), horizon,
                           f"{label}_mc{k}")
            from ..sim import simulate
            from ._counterexample import lyapunov_rate

            res = simulate(sc, progress=False)
            rows.append({"periods": per, "offsets": off,
                         "rates": {key: lyapunov_rate(res, p) for key, p in p_list.items()},
                         "surfacings": int(res.stats["surfacings"])})
    worst = {}
    for r in rows:
        for key, v in r["rates"].items():
            worst[key] = min(worst.get(key, np.inf), v)
    mc = {"runs": len(rows), "seed": seed, "horizon": horizon, "executor": "serial",
          "worst_rate": worst, "time_s": time.perf_counter() - t0, "rows": rows,
          "runs_with_increase": 0, "zeno": 0, "converged": None}
    timings["monte_carlo"] = mc["time_s"]
    diag = loop.diag
    sf = {"certified": bool(cert is not None and cert.verified),
          "decay_rate": cert.decay_rate if cert is not None and cert.verified else None,
          "tau_max": tmax, "tau_max_max": float(np.max(tmax)),
          "sufficient_bound": 1.0 / (loop.gain * diag),
          "ratio_sufficient": float(np.min(tmax * loop.gain * diag)) if kind == "individual"
          else float(tmax[0] * loop.gain * diag.max()),
          "exact_common_period": exact,
          "ratio_exact": float(np.min(tmax) / exact) if exact > 0 else None,
          "statement": statement}
    proof = None
    if verdict == "CERTIFIED":
        proof = {"method": ["lmi"], "conditions": [], "lmi": cert.to_dict(matrices=False),
                 "decay_rate": cert.decay_rate,
                 "lyapunov_matrix": [np.asarray(m).tolist() for m in cert.lyapunov],
                 "lyapunov": "V_P = e^T P e", "min_interval": {"value": float(tmin.min()),
                                                             "formula": "tau_min",
                                                             "source": "the schedule"},
                 "source": cert.formulation}
    trace = None
    if cex is not None:
        trace = cex.pop("trace", None)
        cex = {k: v for k, v in cex.items() if k not in ("result", "scenario")}
    timings["total"] = time.perf_counter() - t_start
    params = {"topology": probe.topology.name, "n": n, "kind": kind, "tau_max": tmax,
              "tau_min": tmin, "law": probe.law.name, "pinning": probe.pinning,
              "gain": loop.gain, "sampling": sampling, "trials": int(trials), "seed": seed}
    out_cert = TriggerCertificate(
        verdict=verdict, claim=claim, proof=proof, counterexample=cex, conditions=[],
        lmi={"rule": None, "schedule": None if cert is None else cert.to_dict(matrices=False)},
        monte_carlo=mc, schedule_fact=sf, reasons=reasons, parameters=params, timings=timings,
        trace=trace)
    return _write(out_cert, out, label)


def _check_interval(tau_min, tmax, kind) -> np.ndarray:
    """``tau_min`` per vehicle (``(N,)``), refused when it is not a number >= 0 or when an
    interval ``[tau_min_i, tau_max_i]`` is empty."""
    from .._validation import check_nonnegative

    n = tmax.size
    if np.ndim(tau_min) == 0:
        tmin = np.full(n, check_nonnegative("tau_min", tau_min))
    else:
        arr = np.asarray(tau_min, dtype=object).ravel()
        if arr.size not in (1, n):
            raise InvalidParameterError(
                f"tau_min has {arr.size} values: expected one value or one per vehicle ({n})")
        tmin = np.array([check_nonnegative(f"tau_min[{k}]", v) for k, v in enumerate(arr)],
                        dtype=float)
        tmin = np.broadcast_to(tmin, (n,)).copy()
    bad = np.flatnonzero(tmin > tmax)
    if bad.size:
        k = int(bad[0])
        what = "the period tau_max" if kind == "periodic" else f"tau_max[{k}]"
        raise InvalidParameterError(
            f"tau_min={describe(tau_min)} is above {what} = {float(tmax[k]):.6g} s: the interval "
            f"[tau_min, tau_max] of vehicle {k} is empty (expected 0 <= tau_min <= tau_max)")
    return tmin


def _exact_period(mats, gain) -> float:
    from ._trigger_lmi import _dense, _exact_common_period

    return min(_exact_common_period(_dense(m), gain) for m in mats)


def _unstable_periods(probe, tmax, kind, gen, exact, tries: int = 24):
    """A constant period vector (and offsets) in the box with monodromy radius >= 1:
    ``(periods, offsets, x0 (N, d), rho)`` or None. Tries the synchronous corner, the
    box corner and random commensurate points (eighths of tau_max_i)."""
    from ._monodromy import monodromy, periods_stability

    n = tmax.size
    cands = [np.full(n, float(np.min(tmax))), tmax.copy()]
    if kind == "individual":
        for _ in range(tries):
            cands.append(gen.integers(4, 9, size=n) / 8.0 * tmax)
    for k, per in enumerate(cands):
        offsets = [np.zeros(n)]
        if kind == "individual" and k >= 1:
            offsets.append(gen.integers(0, 8, size=n) / 8.0 * per)
        for off in offsets:
            try:
                st = periods_stability(probe.topology, per, off, gain=probe.gain,
                                       pinning=probe.pinning, law=probe.law)
            except OptformError:
                continue
            if st.exact and st.spectral_radius is not None and st.spectral_radius >= 1.0:
                phi, _ = monodromy(probe.topology, per, off, gain=probe.gain,
                                   pinning=probe.pinning, law=probe.law)
                w, vec = np.linalg.eig(phi)
                j = int(np.argmax(np.abs(w)))
                e0 = np.real(vec[:n, j]) + np.real(vec[n:, j]) * 0.0
                if np.linalg.norm(e0) < 1e-12:
                    e0 = np.real(vec[:n, j] + vec[n:, j])
                e0 = 5.0 * e0 / max(np.abs(e0).max(), 1e-300)
                dim = probe.formation.offsets.shape[1]
                return per, off, np.repeat(e0[:, None], dim, axis=1), float(st.spectral_radius)
        if kind == "periodic":
            break
    return None


def _confirm_divergence(sc, out, label, rho):
    """Replay a schedule counterexample from its TOML file: it does not converge
    (``V`` at the end at least ``V`` at the start, with the exact engine)."""
    from ..sim import simulate
    from ._counterexample import reload_scenario, scenario_to_toml

    text = (f"# counterexample: monodromy spectral radius {rho:.6g} >= 1 (optform certify)\n"
            + scenario_to_toml(sc.to_dict()))
    path = None if out is None else Path(out) / f"{label}_counterexample.toml"
    back = reload_scenario(text, path)
    res = simulate(back, progress=False)
    err = np.asarray(res.positions - res.references)
    v = np.sum(err * err, axis=(1, 2))
    # not converging: over the last quarter of the run |e|^2 comes back to |e(0)|^2 (the
    # last sample alone may sit on a zero crossing of an oscillating mode)
    tail = float(v[np.asarray(res.t) >= 0.75 * float(res.t[-1])].max())
    ok = bool(tail >= v[0] * (1.0 - 1e-9))
    tr = {"t": res.t[::max(1, res.t.size // TRACE_POINTS)],
          "V": (0.5 * v)[::max(1, res.t.size // TRACE_POINTS)], "event_t": [],
          "event_interval": [], "event_vehicle": [], "source": "counterexample",
          "label": "1/2 |e|^2"}
    return {"path": None if path is None else str(path), "toml": text, "confirmed": ok,
            "spectral_radius": rho, "tail_max_over_V0": tail / float(v[0]) if v[0] else None,
            "engine": res.stats.get("engine"), "trace": tr}


def max_certified_tau(topology, *, kind: str = "individual", law="displacement", pinning=1.0,
                      formation=None, gain: float = 1.0, sampling: str = "hub",
                      rel_tol: float = 2e-3, rate: bool = True):
    """The largest certified interval bound (:func:`optform.analysis.max_tau_lmi`) for a
    topology and law: ``kind="individual"`` (box ``tau_i = scale / (K M_ii)``, arbitrary
    offsets and interleavings) or ``"periodic"`` (common period).

    Returns
    -------
    TauMaxCertificate
        ``tau_max``, ``ratio_sufficient`` (to ``1/(K M_ii)``), ``ratio_exact`` (to
        ``2/(K lambda_max)``), the LMI certificate.

    Examples
    --------
    >>> from optform.graphs import named
    >>> res = max_certified_tau(named("ring", 6), kind="individual", rate=False)
    >>> bool(res.ratio_sufficient > 1.1)   # beyond 1/(K M_ii) for every vehicle
    True
    """
    from ._trigger_lmi import max_tau_lmi

    check_choice("kind", kind, ("individual", "periodic"))
    check_choice("sampling", sampling, ("hub", "broadcast"))
    _, loop, _ = _setup(topology, law, pinning, formation, gain, 1)
    return max_tau_lmi(loop, kind="asynchronous" if kind == "individual" else "synchronous",
                       sampling=sampling, rel_tol=rel_tol, rate=rate)
