"""The exact event-driven engine, scenarios and results (docs/corrections.md, D7).

Each name is imported from its module on first use (:mod:`optform._lazy`): building a
:class:`Scenario` or reading a :class:`Result` does not load the engine and its
compiled loops (numba, ``scipy.linalg``); :func:`simulate` does.
"""

from __future__ import annotations

from .._lazy import lazy_names

#: module of this package -> the public names it defines (``__all__`` in this order)
_MODULES = {
    "_engine": ("simulate",),
    "_scenario": ("Scenario", "load_scenario"),
    "_result": ("Result", "EventTable", "STATS_SCHEMA"),
    "_state": ("EngineState",),
    "_vcheck": ("lyapunov_audit", "guarantee_audit"),
    "_precompile": ("precompile", "loops_cached"),
}
__getattr__, __dir__, __all__ = lazy_names(__name__, _MODULES, globals())
