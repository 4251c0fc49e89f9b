"""Communication models and the information hub ([P] 1.1, 4.3-4.4; SPEC 3-4).

Continuous, common-period and individual-period surfacing live here, with the
last-surfacing formula that corrects [P] eqs 1-2; self-triggered rules plug into
the same :class:`SampledModel` interface.
"""

from ._models import (
    CLAMP_MAX,
    CLAMP_MIN,
    CLAMP_NONE,
    MODEL_REGISTRY,
    CommonPeriod,
    CommunicationModel,
    Continuous,
    IndividualPeriods,
    SampledModel,
    Schedule,
    check_interval_bounds,
    model_from_dict,
    register_model,
)
from ._self_triggered import RULES, SelfTriggered, next_trigger_time, trigger_lyapunov_audit
from ._surfacing import as_ticks, knowledge_times, last_surfacing_time, paper_known_time

__all__ = [
    "CommunicationModel", "Continuous", "SampledModel", "CommonPeriod", "IndividualPeriods",
    "Schedule", "CLAMP_NONE", "CLAMP_MIN", "CLAMP_MAX", "MODEL_REGISTRY", "register_model",
    "model_from_dict", "check_interval_bounds", "last_surfacing_time", "knowledge_times",
    "paper_known_time", "as_ticks", "next_trigger_time", "SelfTriggered", "RULES",
    "trigger_lyapunov_audit",
]
