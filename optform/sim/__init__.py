"""The exact event-driven engine, scenarios and results (docs/corrections.md, D7)."""

from ._engine import simulate
from ._precompile import loops_cached, precompile
from ._result import STATS_SCHEMA, EventTable, Result
from ._scenario import Scenario, load_scenario
from ._state import EngineState
from ._vcheck import guarantee_audit, lyapunov_audit

__all__ = ["simulate", "Scenario", "load_scenario", "Result", "EventTable", "EngineState",
           "lyapunov_audit", "guarantee_audit", "STATS_SCHEMA", "precompile", "loops_cached"]
