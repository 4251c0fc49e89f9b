"""Self-triggered surfacing rules ([P] 4.3-4.4), one frozen class per rule.

=================  ==============  =========  ======================================
name (TOML/CLI)    class           listening  claim (proven where the source proves it)
=================  ==============  =========  ======================================
``dfj``            DFJ             yes        V = 1/2 e^T M e non-increasing (DFJ 2012)
``dynamic_dfj``    DynamicDFJ      yes        W = V + sum eta non-increasing (Girard; Yi et al.)
``zdrift``         ZDrift          yes        V non-increasing (exact identity)
``hub``            HubPromise      no         V non-increasing; min interval with a dead band
``relative``       Relative        no         V non-increasing, not proven (measured)
``paper``          PaperRule       no         V non-increasing as [P] claims; not proven
``corrected``      CorrectedRule   no         V non-increasing, not proven (eq 43 fixed)
=================  ==============  =========  ======================================

Every rule takes ``sigma``, a dead band ``epsilon`` and a :class:`Clamp`;
:func:`trigger_rule` builds one from its name (scenario files, command line).
"""

from __future__ import annotations

from ..._registry import Registry, check_parameters
from ..._validation import describe
from ...errors import InvalidParameterError
from ._base import (
    PART_KINDS,
    Condition,
    Guarantee,
    GuaranteePart,
    LoopData,
    QuadraticCondition,
    RuleData,
    TriggerRule,
)
from ._clamp import (
    CLAMP_BREAK,
    CLAMP_MAX,
    CLAMP_MIN,
    CLAMP_NONE,
    TAU_MAX_FACTOR,
    TAU_MIN_FRACTION,
    Clamp,
)
from ._dfj import DFJ, DynamicDFJ
from ._drift import Relative, ZDrift
from ._hub import HubPromise
from ._kernels import DEADBAND_HYSTERESIS
from ._paper import CorrectedRule, PaperRule

__all__ = [
    "TriggerRule", "Guarantee", "GuaranteePart", "PART_KINDS", "Condition", "LoopData",
    "RuleData", "QuadraticCondition", "Clamp",
    "DFJ", "DynamicDFJ", "ZDrift", "HubPromise", "Relative", "PaperRule", "CorrectedRule",
    "TRIGGER_RULES", "trigger_rule", "self_triggered", "CLAMP_NONE", "CLAMP_MIN", "CLAMP_MAX",
    "CLAMP_BREAK", "TAU_MAX_FACTOR", "TAU_MIN_FRACTION", "DEADBAND_HYSTERESIS",
]

#: rule classes by their scenario/CLI name (each declares it as ``rule_name``)
TRIGGER_RULES = Registry("trigger rule", attribute="rule_name", key="rule")
for _rule in (DFJ, DynamicDFJ, ZDrift, HubPromise, Relative, PaperRule, CorrectedRule):
    TRIGGER_RULES.register(_rule)

_CLAMP_KEYS = ("tau_min", "tau_max", "at_path_breaks")


def trigger_rule(rule: str = "dfj", **params) -> TriggerRule:
    """Build a rule from its name (:data:`TRIGGER_RULES`) and parameters (the
    scenario-file form), strictly: a key that is not a parameter, or a value of the wrong
    type (``sigma = "0.5"``, ``at_path_breaks = "false"``), is refused.

    ``tau_min``, ``tau_max`` and ``at_path_breaks`` go to the rule's :class:`Clamp`
    (keys left out keep the rule's default clamp); lists become tuples.

    Raises
    ------
    UnknownNameError
        An unknown rule.
    InvalidParameterError
        An unknown key, a value of the wrong type, or a value the rule refuses.

    Examples
    --------
    >>> rule = trigger_rule("dfj", sigma=0.4, tau_max=2.0)
    >>> type(rule).__name__, rule.sigma, rule.clamp.tau_max
    ('DFJ', 0.4, 2.0)
    >>> trigger_rule("paper", equation=49).kernel.__name__
    'paper49_kernel'
    """
    cls = TRIGGER_RULES.get(rule, where="rule")
    fields = cls.__dataclass_fields__
    allowed = sorted([k for k in fields if k != "clamp"] + list(_CLAMP_KEYS))
    for key, val in params.items():
        if key not in allowed:
            raise InvalidParameterError(
                f"{key}={describe(val)} is not a parameter of rule {rule!r}: expected one of "
                + ", ".join(allowed))
    what = f"trigger rule {rule!r}"
    clamp_kw = check_parameters(Clamp, {k: v for k, v in params.items() if k in _CLAMP_KEYS},
                                where=None, what=what)
    kw = check_parameters(cls, {k: v for k, v in params.items() if k not in _CLAMP_KEYS},
                          where=None, what=what, exclude={"clamp"})
    if clamp_kw:
        default = fields["clamp"].default_factory()
        base = {k: getattr(default, k) for k in _CLAMP_KEYS}
        base.update(clamp_kw)
        kw["clamp"] = Clamp(**base)
    return cls(**kw)


def self_triggered(rule: str = "dfj", **params) -> TriggerRule:
    """``[communication] model = "self_triggered"``: ``rule`` names the class
    (:func:`trigger_rule`)."""
    return trigger_rule(rule, **params)
