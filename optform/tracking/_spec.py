"""Vehicle layer from a plain dictionary (the ``[vehicles]`` table of a scenario file).

Example TOML::

    [vehicles]
    s_min = 0.0
    s_max = 1.2          # scalar or one per vehicle
    omega_max = 1.5
    dt = 0.01
    offset = [-0.5, 0.0] # start offset from the reference (or initial_states = [[x, y, th], ...])

    [vehicles.controller]
    kind = "kanayama"    # "hand_position" | "kanayama" | "nmpc"
    kx = 1.0
    ky = 1.0
    kth = 2.0

A controller may also be given as a bare name (``controller = "nmpc"``).
NMPC keys: ``horizon``, ``dt`` (its re-solve interval), ``max_iter``,
``substeps`` and a ``weights`` table with the fields of :class:`NMPCWeights`.
"""

from __future__ import annotations

from ..errors import InvalidParameterError, ScenarioError, UnknownNameError
from ._controllers import NMPC, HandPosition, Kanayama
from ._pipeline import TrackingResult, track_kinematic
from ._unicycle import Unicycle

__all__ = ["CONTROLLERS", "controller_from_dict", "model_from_dict", "track_from_dict"]

CONTROLLERS = {"hand_position": HandPosition, "kanayama": Kanayama, "nmpc": NMPC}
_MODEL_KEYS = {"s_min", "s_max", "omega_max", "substeps"}
_RUN_KEYS = {"dt", "offset", "initial_states", "t_end", "controller", "model"}


def _build(cls, kwargs: dict, where: str):
    allowed = set(cls.__dataclass_fields__)
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key {unknown[0]!r}: expected one of "
            + ", ".join(sorted(allowed)))
    try:
        return cls(**kwargs)
    except (InvalidParameterError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from exc


def model_from_dict(spec: dict, where: str = "vehicles") -> Unicycle:
    """``Unicycle`` from the model keys of ``spec`` (other keys are ignored)."""
    kind = spec.get("model", "unicycle")
    if kind != "unicycle":
        raise UnknownNameError(f"{where}.model={kind!r} is not known: expected 'unicycle'")
    return _build(Unicycle, {k: v for k, v in spec.items() if k in _MODEL_KEYS}, where)


def controller_from_dict(spec, where: str = "vehicles.controller"):
    """A controller from a name or a table with ``kind`` and its parameters."""
    if isinstance(spec, str):
        spec = {"kind": spec}
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where}={spec!r} is invalid: expected a name or a table")
    spec = dict(spec)
    kind = spec.pop("kind", "hand_position")
    if kind not in CONTROLLERS:
        raise UnknownNameError(
            f"{where}.kind={kind!r} is not known: expected one of "
            + ", ".join(repr(k) for k in CONTROLLERS))
    return _build(CONTROLLERS[kind], spec, where)


def track_from_dict(reference, spec: dict | None, where: str = "vehicles") -> TrackingResult:
    """Run the vehicle layer described by ``spec`` on a kinematic reference.

    Parameters
    ----------
    reference : kinematic Result or callable
        As in :func:`track_kinematic`.
    spec : dict or None
        The ``[vehicles]`` table (module docstring); ``None`` uses all defaults.

    Examples
    --------
    >>> import numpy as np
    >>> line = lambda t: (np.array([[0.5 * t, 0.0]]), np.array([[0.5, 0.0]]))
    >>> res = track_from_dict(line, {"s_max": 1.0, "controller": "kanayama", "t_end": 2.0})
    >>> type(res.controller).__name__, res.states.shape
    ('Kanayama', (201, 1, 3))
    """
    spec = dict(spec or {})
    unknown = sorted(set(spec) - _MODEL_KEYS - _RUN_KEYS)
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key {unknown[0]!r}: expected one of "
            + ", ".join(sorted(_MODEL_KEYS | _RUN_KEYS)))
    model = model_from_dict(spec, where)
    controller = controller_from_dict(spec.get("controller", "hand_position"),
                                      f"{where}.controller")
    kwargs = {k: spec[k] for k in ("dt", "offset", "initial_states", "t_end") if k in spec}
    return track_kinematic(reference, model, controller, **kwargs)
