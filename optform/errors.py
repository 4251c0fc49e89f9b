"""Exceptions and warnings of optform.

Every error subclasses a built-in exception, so a caller may catch either the
specific optform class or the built-in one (``except ValueError`` keeps
working), following python-control's ``ControlDimension(ValueError)``.

Messages name the argument, the offending value and what was expected, e.g.::

    InvalidParameterError: gain=-0.5 is invalid: expected a positive finite number
"""

from __future__ import annotations

__all__ = [
    "OptformError",
    "InvalidParameterError",
    "InvalidTypeError",
    "ShapeMismatchError",
    "NonFiniteError",
    "GraphError",
    "DisconnectedGraphError",
    "FormationError",
    "SingularFormationError",
    "ScenarioError",
    "ResultFileError",
    "UnknownNameError",
    "SolverError",
    "InfeasibleError",
    "SimulationError",
    "ZenoError",
    "OptformWarning",
    "NonNormalWarning",
    "ClampWarning",
    "NumericalError",
    "SizeLimitError",
    "MarginWarning",
]


class OptformError(Exception):
    """Base class of every optform exception."""

    def reworded(self, message: str) -> OptformError:
        """The same error (its class and its attributes: ``estimate``, ``partial``, ...)
        with another message, e.g. with the file that held the bad value in front."""
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.args = (message,)
        return new


class InvalidParameterError(OptformError, ValueError):
    """A scalar or array parameter has an invalid value (sign, range, type of value)."""


class InvalidTypeError(OptformError, TypeError):
    """An array has entries of a type that cannot be used (strings, objects, complex,
    timedelta or longdouble where real float64 numbers are needed), as scipy raises TypeError."""


class ShapeMismatchError(OptformError, ValueError):
    """Arrays whose lengths or shapes must agree do not."""


class NonFiniteError(OptformError, ValueError):
    """An array that must be finite contains NaN or infinity."""


class GraphError(OptformError, ValueError):
    """A graph is malformed (self loops, negative weights, bad node indices)."""


class DisconnectedGraphError(GraphError):
    """A result needs connectivity (or a directed spanning tree, or a pinned node in
    every component) that the graph does not have."""


class FormationError(OptformError, ValueError):
    """A formation is invalid for the chosen law."""


class SingularFormationError(FormationError):
    """The transformed law needs R = diag(c) invertible: a formation coordinate is zero."""


class ScenarioError(OptformError, ValueError):
    """A scenario (dictionary or TOML file) is invalid; the message names the key."""


class ResultFileError(OptformError, ValueError):
    """A saved result (``save``/``load`` of the result protocol, :mod:`optform._results`)
    is missing, truncated, not an optform file, of another kind or format version, or
    inconsistent with itself; the message names the file and what is wrong."""


class UnknownNameError(OptformError, ValueError):
    """A name (law, rule, topology, method, solver, study) is not one of the known ones."""


class SolverError(OptformError, RuntimeError):
    """A numerical solver failed or returned a status that is not optimal."""


class InfeasibleError(OptformError, ValueError):
    """An optimisation problem has no feasible point (e.g. an assignment whose
    forbidden pairs leave no complete matching)."""


class SimulationError(OptformError, RuntimeError):
    """A simulation could not continue."""


class ZenoError(SimulationError):
    """A trigger rule re-triggers with zero inter-event time (Zeno behaviour / deadlock)."""


class OptformWarning(UserWarning):
    """Base class of every optform warning."""


class NonNormalWarning(OptformWarning):
    """The closed loop is strongly non-normal (large kappa(R)): expect transient growth."""


class ClampWarning(OptformWarning):
    """A trigger interval clamp [tau_min, tau_max] acted."""


class NumericalError(SimulationError):
    """A run's state became non-finite, or so large that its square overflows (``|x|`` or
    ``|u|`` above :data:`optform.sim._guards.STATE_LIMIT`).

    The message names the time and the vehicle. Nothing computed before the failure is
    lost: ``events`` holds the events table up to and including the failing event (its
    last rows show the values that overflowed) and ``partial`` a :class:`~optform.Result`
    of the run up to the failure (samples before ``time``), where the engine could build
    them (else None).

    Attributes
    ----------
    time : float
        Simulated time (s) at which the state was found non-finite.
    vehicle : int
        The vehicle whose position or velocity it was (array index, 0-based).
    events : EventTable or None
    partial : Result or None
    """

    def __init__(self, message: str, *, time: float, vehicle: int, events=None,
                 partial=None):
        super().__init__(message)
        self.time = float(time)
        self.vehicle = int(vehicle)
        self.events = events
        self.partial = partial


class SizeLimitError(OptformError, ValueError):
    """A run or an analysis would exceed a documented size limit (memory, work, eigen-solve
    size; :mod:`optform.sim._guards`). The message names the estimate, the limit and the
    override (``allow_large=True``, or ``--allow-large`` on the command line).

    Attributes
    ----------
    estimate : float
        The estimated memory (bytes), work (floating-point operations) or size.
    limit : float
        The documented limit it exceeds.
    quantity : str
        What was estimated (``"memory"``, ``"work"``, ``"vehicles"`` or ``"events"``).
    partial : Result or None
        For a limit reached while running (the events table of a self-triggered rule,
        whose events are not known in advance): the run up to that point.
    """

    def __init__(self, message: str, *, estimate: float, limit: float, quantity: str,
                 partial=None):
        super().__init__(message)
        self.estimate = float(estimate)
        self.limit = float(limit)
        self.quantity = str(quantity)
        self.partial = partial


class MarginWarning(OptformWarning):
    """The parameters of a run lie outside a stability margin the toolkit can compute
    (e.g. a common period above ``tau* = 2/(K lambda_max)``), or outside a sufficient
    condition (then stability is "not certified", which is not "unstable")."""
