"""Stability margins, monodromy tests and Lyapunov certificates (docs/corrections.md, D6).

* :func:`closed_loop` / :class:`ClosedLoop`: a law (a name or any
  :class:`~optform.formation.FormationLaw`, a user's own included) on a topology
  (anything :func:`optform.graphs.as_topology` takes): its matrices, symmetric form,
  spectra and :meth:`ClosedLoop.to_statespace` (a python-control ``StateSpace``).
* :func:`margins`: ``lambda_2``, ``lambda_max``, convergence rate, the exact common
  sampling period ``tau*`` and uniform-delay margin ``d*`` of a law on a topology,
  optionally checked by simulation on both sides (``check=True``).
* :func:`periods_stability`, :func:`monodromy`, :func:`max_stable_gain`: individual
  surfacing periods (exact hyperperiod monodromy test where periods are
  commensurate, the sufficient ``tau_i < 1/(K M_ii)`` otherwise).
* :func:`lyapunov_certificate` (python-control ``lyap``/``dlyap``),
  :func:`sdp_decay_rate` (cvxpy + CLARABEL), :func:`symbolic_lyapunov` and
  :func:`sphere_extremum` (CasADi ``nlpsol``).
* :func:`certify_trigger`, :func:`certify_schedule`, :class:`TriggerCertificate`:
  three-valued verdicts (CERTIFIED by a proof, REFUTED by a replayable
  counterexample, UNKNOWN) for a self-triggered rule's claim or a sampling
  schedule; :func:`asynchronous_lmi`, :func:`synchronous_lmi`, :func:`trigger_lmi`,
  :func:`max_tau_lmi` / :func:`max_certified_tau`: LMI certificates (cvxpy +
  CLARABEL, re-checked with numpy) for asynchronous and synchronous sampling and for
  trigger conditions.
* :func:`compare_schedules`: fronts of surfacings against error for every rule over its
  parameters, every schedule over its periods (worst over phases) and the oracle, and
  the saving between them at equal error; each rule point's verdict from
  :func:`certify_trigger`.

Each name is imported from its module on first use (:mod:`optform._lazy`), so that a
command loads what it needs only: ``optform margins`` neither numba nor the engine,
``optform certify`` not CasADi.
"""

from __future__ import annotations

from .._lazy import lazy_names

#: module of this package -> the public names it defines (``__all__`` in this order)
_MODULES = {
    "_margins": ("margins", "Margins", "sampling_period_limit", "delay_limit"),
    "_check": ("MarginCheck", "SideCheck", "check_margins"),
    "_closed_loop": ("ClosedLoop", "closed_loop"),
    "_delay": ("simulate_delay",),
    "_monodromy": ("monodromy", "periods_stability", "max_stable_gain", "sufficient_periods",
                   "PeriodsStability"),
    "_lyapunov": ("lyapunov_certificate", "LyapunovCertificate", "deflated_matrix",
                  "sampled_closed_loop"),
    "_sdp": ("sdp_decay_rate", "SDPCertificate", "certified_rate"),
    "_symbolic": ("symbolic_lyapunov", "SymbolicLyapunov", "sphere_extremum", "SphereExtremum",
                  "certify_decrease", "quadratic_form_extremum"),
    "_certify": ("certify_trigger", "certify_schedule", "max_certified_tau", "TriggerCertificate"),
    "_trigger_lmi": ("asynchronous_lmi", "synchronous_lmi", "trigger_lmi", "max_tau_lmi",
                     "LMICertificate", "TauMaxCertificate"),
    "_savings": ("compare_schedules", "ScheduleComparison", "SchemeRow", "ErrorCriterion",
                 "InformationModel", "RuleFamily", "CommonPeriodFamily",
                 "IndividualPeriodsFamily", "Front", "pareto_front", "front_saving",
                 "default_grid", "default_levels", "default_rule_families",
                 "default_baselines", "default_epsilon", "rule_label", "schedule_context",
                 "rule_verdict", "EPSILON_FRACTION", "SETTLE_FRACTION", "PHASES", "SIGMAS",
                 "EPSILON_FACTORS", "KAPPAS", "LEVEL_FRACTIONS", "DEFAULT_RULES", "ORACLE"),
    # public so that tests and users need no private module (issue 13 item 6)
    "_counterexample": ("scenario_to_toml",),
}
__getattr__, __dir__, __all__ = lazy_names(__name__, _MODULES, globals())
