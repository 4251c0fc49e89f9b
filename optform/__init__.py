"""optform: communication-dependent control of multi-vehicle formations.

The chain is ``Scenario -> simulate -> Result -> plots / metrics``::

    >>> import optform
    >>> from optform.graphs import named
    >>> from optform.comm import CommonPeriod
    >>> sc = optform.Scenario(topology=named("figure3"), formation=[1, 2, 3, 4, 5],
    ...                       initial=[2, 4, 6, 8, 10], law="transformed", gain=0.5,
    ...                       communication=CommonPeriod(0.3), horizon=20.0)
    >>> res = optform.simulate(sc, progress=False)
    >>> res.stats["final_error"] < 1e-2
    True
"""

__version__ = "0.1.0"

from .sim import EventTable, Result, Scenario, load_scenario, simulate  # noqa: E402

__all__ = ["__version__", "Scenario", "simulate", "load_scenario", "Result", "EventTable"]
