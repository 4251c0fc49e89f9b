"""Communication models and the information hub ([P] 1.1, 4.3-4.4).

Continuous, common-period and individual-period surfacing live here, with the
last-surfacing formula that corrects [P] eqs 1-2; the self-triggered rules
(one frozen class per rule: :class:`DFJ`, :class:`DynamicDFJ`, :class:`ZDrift`,
:class:`HubPromise`, :class:`Relative`, :class:`PaperRule`,
:class:`CorrectedRule`) are :class:`SampledModel` strategies too, with a shared
:class:`Clamp`.

Each name is imported from its module on first use (:mod:`optform._lazy`): the
trigger rules (and numba, which compiles their kernels) load when a rule is first
asked for, not with the periodic models.
"""

from __future__ import annotations

from .._lazy import lazy_names
from ._models import COMMUNICATION_MODELS

COMMUNICATION_MODELS.register_lazy("self_triggered", "optform.comm._rules:self_triggered")

#: module of this package -> the public names it defines (``__all__`` in this order)
_MODULES = {
    "_models": ("CommunicationModel", "Continuous", "SampledModel", "CommonPeriod",
                "IndividualPeriods", "PeriodicWithBreaks", "Schedule", "COMMUNICATION_MODELS",
                "MODEL_REGISTRY", "register_model", "model_from_dict"),
    "_surfacing": ("last_surfacing_time", "knowledge_times", "paper_known_time", "as_ticks"),
    "_trigger": ("next_trigger_time",),
    "_rules": ("TriggerRule", "Guarantee", "GuaranteePart", "PART_KINDS", "Condition",
               "LoopData", "Clamp",
               "QuadraticCondition", "DFJ", "DynamicDFJ", "ZDrift", "HubPromise", "Relative",
               "PaperRule", "CorrectedRule", "TRIGGER_RULES", "trigger_rule", "self_triggered",
               "CLAMP_NONE", "CLAMP_MIN", "CLAMP_MAX", "CLAMP_BREAK", "TAU_MAX_FACTOR",
               "TAU_MIN_FRACTION", "DEADBAND_HYSTERESIS"),
}
__getattr__, __dir__, __all__ = lazy_names(__name__, _MODULES, globals())
