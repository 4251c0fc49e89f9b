"""The exact event-driven engine, scenarios and results (docs/corrections.md, D7).

Each name is imported from its module on first use (:func:`__getattr__`): building a
:class:`Scenario` or reading a :class:`Result` does not load the engine and its
compiled loops (numba, ``scipy.linalg``); :func:`simulate` does.
"""

from __future__ import annotations

import importlib

#: public name -> the module of this package that defines it
_EXPORTS = {
    "simulate": "_engine",
    "Scenario": "_scenario", "load_scenario": "_scenario",
    "Result": "_result", "EventTable": "_result", "STATS_SCHEMA": "_result",
    "EngineState": "_state",
    "lyapunov_audit": "_vcheck",
    "precompile": "_precompile", "loops_cached": "_precompile",
}

__all__ = ["simulate", "Scenario", "load_scenario", "Result", "EventTable", "EngineState",
           "lyapunov_audit", "STATS_SCHEMA", "precompile", "loops_cached"]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
