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
"""

from ._certify import TriggerCertificate, certify_schedule, certify_trigger, max_certified_tau
from ._check import MarginCheck, SideCheck
from ._closed_loop import ClosedLoop, closed_loop
from ._delay import simulate_delay
from ._lyapunov import (
    LyapunovCertificate,
    deflated_matrix,
    lyapunov_certificate,
    sampled_closed_loop,
)
from ._margins import Margins, delay_limit, margins, sampling_period_limit
from ._monodromy import (
    PeriodsStability,
    max_stable_gain,
    monodromy,
    periods_stability,
    sufficient_periods,
)
from ._savings import (
    DEFAULT_RULES,
    EPSILON_FACTORS,
    EPSILON_FRACTION,
    KAPPAS,
    LEVEL_FRACTIONS,
    ORACLE,
    PHASES,
    SETTLE_FRACTION,
    SIGMAS,
    CommonPeriodFamily,
    ErrorCriterion,
    Front,
    IndividualPeriodsFamily,
    InformationModel,
    RuleFamily,
    ScheduleComparison,
    SchemeRow,
    compare_schedules,
    default_baselines,
    default_epsilon,
    default_grid,
    default_levels,
    default_rule_families,
    front_saving,
    pareto_front,
    rule_label,
    rule_verdict,
    schedule_context,
)
from ._sdp import SDPCertificate, certified_rate, sdp_decay_rate
from ._symbolic import (
    SphereExtremum,
    SymbolicLyapunov,
    certify_decrease,
    quadratic_form_extremum,
    sphere_extremum,
    symbolic_lyapunov,
)
from ._trigger_lmi import (
    LMICertificate,
    TauMaxCertificate,
    asynchronous_lmi,
    max_tau_lmi,
    synchronous_lmi,
    trigger_lmi,
)

__all__ = [
    "margins", "Margins", "MarginCheck", "SideCheck", "ClosedLoop", "closed_loop",
    "sampling_period_limit", "delay_limit", "simulate_delay",
    "monodromy", "periods_stability", "max_stable_gain", "sufficient_periods", "PeriodsStability",
    "lyapunov_certificate", "LyapunovCertificate", "deflated_matrix", "sampled_closed_loop",
    "sdp_decay_rate", "SDPCertificate", "certified_rate",
    "symbolic_lyapunov", "SymbolicLyapunov", "sphere_extremum", "SphereExtremum",
    "certify_decrease", "quadratic_form_extremum",
    "certify_trigger", "certify_schedule", "max_certified_tau", "TriggerCertificate",
    "asynchronous_lmi", "synchronous_lmi", "trigger_lmi", "max_tau_lmi", "LMICertificate",
    "TauMaxCertificate",
    "compare_schedules", "ScheduleComparison", "SchemeRow", "ErrorCriterion", "InformationModel",
    "RuleFamily", "CommonPeriodFamily", "IndividualPeriodsFamily", "Front", "pareto_front",
    "front_saving", "default_grid", "default_levels", "default_rule_families",
    "default_baselines", "default_epsilon", "rule_label", "schedule_context", "rule_verdict",
    "EPSILON_FRACTION", "SETTLE_FRACTION", "PHASES", "SIGMAS", "EPSILON_FACTORS", "KAPPAS",
    "LEVEL_FRACTIONS", "DEFAULT_RULES", "ORACLE",
]

# public so that tests and users need no private module (issue 13 item 6)
from ._check import check_margins  # noqa: E402
from ._counterexample import scenario_to_toml  # noqa: E402

__all__ += ["scenario_to_toml", "check_margins"]
