"""Communication models and the information hub ([P] 1.1, 4.3-4.4).

Continuous, common-period and individual-period surfacing live here, with the
last-surfacing formula that corrects [P] eqs 1-2; the self-triggered rules
(one frozen class per rule: :class:`DFJ`, :class:`DynamicDFJ`, :class:`ZDrift`,
:class:`HubPromise`, :class:`Relative`, :class:`PaperRule`,
:class:`CorrectedRule`) are :class:`SampledModel` strategies too, with a shared
:class:`Clamp`.
"""

from ._models import (
    COMMUNICATION_MODELS,
    MODEL_REGISTRY,
    CommonPeriod,
    CommunicationModel,
    Continuous,
    IndividualPeriods,
    PeriodicWithBreaks,
    SampledModel,
    Schedule,
    model_from_dict,
    register_model,
)
from ._rules import (
    CLAMP_BREAK,
    CLAMP_MAX,
    CLAMP_MIN,
    CLAMP_NONE,
    DEADBAND_HYSTERESIS,
    DFJ,
    PART_KINDS,
    TAU_MAX_FACTOR,
    TAU_MIN_FRACTION,
    TRIGGER_RULES,
    Clamp,
    Condition,
    CorrectedRule,
    DynamicDFJ,
    Guarantee,
    GuaranteePart,
    HubPromise,
    LoopData,
    PaperRule,
    QuadraticCondition,
    Relative,
    TriggerRule,
    ZDrift,
    self_triggered,
    trigger_rule,
)
from ._surfacing import as_ticks, knowledge_times, last_surfacing_time, paper_known_time
from ._trigger import next_trigger_time

COMMUNICATION_MODELS.register(self_triggered, name="self_triggered")

__all__ = [
    "CommunicationModel", "Continuous", "SampledModel", "CommonPeriod", "IndividualPeriods",
    "PeriodicWithBreaks", "Schedule", "COMMUNICATION_MODELS", "MODEL_REGISTRY", "register_model",
    "model_from_dict",
    "last_surfacing_time", "knowledge_times", "paper_known_time", "as_ticks",
    "next_trigger_time", "TriggerRule", "Guarantee", "GuaranteePart", "PART_KINDS", "Condition",
    "LoopData", "Clamp",
    "QuadraticCondition",
    "DFJ", "DynamicDFJ", "ZDrift", "HubPromise", "Relative", "PaperRule", "CorrectedRule",
    "TRIGGER_RULES", "trigger_rule", "self_triggered", "CLAMP_NONE", "CLAMP_MIN", "CLAMP_MAX", "CLAMP_BREAK",
    "TAU_MAX_FACTOR", "TAU_MIN_FRACTION", "DEADBAND_HYSTERESIS",
]
