"""Scenarios: what to simulate, validated once, from Python or from TOML files.

A TOML scenario (all tables optional but ``topology`` and ``formation``)::

    name = "fig07"
    horizon = 20.0          # s
    gain = 0.5              # K
    samples = 401
    seed = 0

    [topology]
    name = "figure3"        # or name = "ring", n = 6; or n = 3, edges = [[0, 1], [1, 2]]

    [formation]
    law = "transformed"     # "displacement" (default), "transformed", "weighted"
    offsets = [1, 2, 3, 4, 5]   # or shape = "diamond", radius = 2.0
    pinning = 1.0           # scalar or one per vehicle
    [formation.path]
    kind = "stationary"     # "circle", "ellipse", "sawtooth", "sine"

    [initial]
    positions = [2, 4, 6, 8, 10]   # or random = {low = 0.0, high = 10.0}

    [communication]
    model = "periodic"      # "continuous", "periodic", "individual", or a registered rule
    period = 0.3

Every value is read strictly: unknown keys, integers given as floats (``samples =
2.9``), booleans given as strings (``directed = "false"``), names that are not safe file
names (``name = "../x"``) and tables given as strings (``topology = "ring"``) raise
:class:`~optform.errors.ScenarioError` naming the file, the key, the value and what was
expected. Laws, paths, shapes, topologies and communication models are looked up in
their registries (:data:`optform.formation.LAWS`, ...).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import parse_toml, read_text, with_position
from .._validation import (
    Table,
    as_float_array,
    as_positions,
    check_choice,
    check_int,
    check_name,
    check_positive,
    check_seed,
    describe,
    make_rng,
)
from ..comm import CommunicationModel, Continuous, model_from_dict
from ..errors import (
    DisconnectedGraphError,
    FormationError,
    InvalidParameterError,
    OptformError,
    ScenarioError,
    ShapeMismatchError,
    SizeLimitError,
)
from ..formation import PATHS, SHAPES, Formation, FormationLaw, law_from_name, path_from_dict
from ..graphs import Topology, as_topology, topology_from_dict

__all__ = ["Scenario", "load_scenario"]

ENGINES = ("auto", "compiled", "reference")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated simulation scenario.

    Parameters
    ----------
    topology : Topology, networkx graph or (N, N) adjacency
        Anything :func:`optform.graphs.as_topology` takes (a networkx ``Graph`` or
        ``DiGraph``, a dense or ``scipy.sparse`` adjacency matrix); kept as a
        :class:`~optform.graphs.Topology`.
    formation : Formation or array_like
        Desired formation (an array is taken as stationary offsets).
    initial : (N,) or (N, d) array_like
        Initial positions of the reference vehicles.
    law : str or FormationLaw
        ``"displacement"`` (default), ``"transformed"`` ([P] eq 21) or ``"weighted"`` (eq 44).
    gain : float
        ``K > 0``.
    pinning : float or (N,) array_like, optional
        ``a0`` ([P] eq 17); default ones, zeros for the weighted law.
    communication : CommunicationModel
        Default :class:`~optform.comm.Continuous`.
    horizon : float
        Simulated time (s).
    samples : int
        Points of the uniform sample grid.
    seed : int, optional
        Recorded in results; used by random parts of the scenario.
    assignment : dict, optional
        Optimal slot assignment at t = 0 ([P] eq 56): keys of
        :func:`optform.assignment.assign` (``cost``, ``objective``, ``method``).
    vehicles : dict, optional
        Vehicle layer (unicycles tracking the references; docs/corrections.md, D4).
    engine : {"auto", "compiled", "reference"}
    """

    topology: Topology
    formation: Formation
    initial: np.ndarray
    law: FormationLaw | str = "displacement"
    gain: float = 1.0
    pinning: np.ndarray | float | None = None
    communication: CommunicationModel = field(default_factory=Continuous)
    horizon: float = 10.0
    samples: int = 401
    seed: int | None = None
    name: str = "scenario"
    assignment: dict | None = None
    vehicles: dict | None = None
    engine: str = "auto"

    def __post_init__(self):
        # a networkx graph or an adjacency matrix (dense or scipy.sparse) is accepted
        # wherever a topology is (optform.graphs.as_topology: the one coercion)
        object.__setattr__(self, "topology", as_topology(self.topology))
        n = self.topology.n
        form = self.formation if isinstance(self.formation, Formation) else Formation(
            self.formation)
        if form.n != n:
            raise ShapeMismatchError(
                f"formation has {form.n} vehicles but topology has {n}: expected the same")
        object.__setattr__(self, "formation", form)
        x0 = as_positions("initial", self.initial, n)
        if x0.shape[1] != form.dim:
            raise ShapeMismatchError(
                f"initial has {x0.shape[1]} axes but the formation has {form.dim}")
        object.__setattr__(self, "initial", x0)
        law = law_from_name(self.law)
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "gain", check_positive("gain", self.gain))
        object.__setattr__(self, "horizon", check_positive("horizon", self.horizon))
        object.__setattr__(self, "samples", check_int("samples", self.samples, minimum=2))
        object.__setattr__(self, "seed", check_seed("seed", self.seed))
        check_name("name", self.name)
        check_choice("engine", self.engine, ENGINES)
        for key in ("assignment", "vehicles"):
            value = getattr(self, key)
            if value is not None and not isinstance(value, dict):
                raise InvalidParameterError(
                    f"{key}={describe(value)} is invalid: expected a dict (a table) or None")
        if self.assignment is not None:  # its keys are assign()'s, checked before any run
            _check_assignment(self.assignment, where=None)
        if not isinstance(self.communication, CommunicationModel):
            raise InvalidParameterError(
                f"communication={describe(self.communication)} is invalid: expected a "
                "communication model (optform.comm.Continuous(), CommonPeriod(tau), ...)")
        pin = self.pinning
        if pin is None:
            pin = 1.0 if law.default_pinned else 0.0
        pin = as_float_array("pinning", pin, ndim=(0, 1), allow_inf=True)
        pin = np.broadcast_to(pin, (n,)).copy() if pin.ndim == 0 else pin
        if pin.shape != (n,):
            raise ShapeMismatchError(f"pinning has length {pin.size}: expected one per vehicle ({n})")
        if np.any(~np.isfinite(pin)) or np.any(pin < 0):
            raise InvalidParameterError(
                f"pinning={pin.tolist()} is invalid: expected finite values >= 0")
        object.__setattr__(self, "pinning", pin)
        if law.uses_direction and not form.is_stationary:
            raise FormationError(
                f"law={law.name!r} builds its matrix from a fixed formation direction c and "
                "needs a stationary formation: use law='displacement' for moving formations")
        if np.any(pin > 0):
            self.topology.check_pinning(pin)
        elif not self.topology.is_connected():
            raise DisconnectedGraphError(
                f"topology {self.topology.name!r} is not connected (no directed spanning tree) "
                "and no vehicle is pinned: the vehicles cannot agree on a formation")
        self.communication.validate(n)
        _check_degenerate_fleet(self)

    # ------------------------------------------------------------------ derived
    @property
    def n(self) -> int:
        return self.topology.n

    def resolved(self) -> Scenario:
        """The scenario after the optimal slot assignment (if any) at t = 0 ([P] eq 56)."""
        if not self.assignment:
            return self
        from ..assignment import permute_formation

        opts = dict(self.assignment)
        slots = permute_formation(self.initial, self.formation.points, **opts)
        center = np.asarray(self.formation.path.center(0.0), dtype=float)
        form = Formation(slots - center, self.formation.path)
        return dataclasses.replace(self, formation=form, assignment=None)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ dict / TOML
    def to_dict(self) -> dict:
        """Description with the layout of the TOML files; :meth:`from_dict` reads it back.

        Arrays are kept as numpy arrays (cheap for large N); ``json.dumps`` with
        ``default=ndarray.tolist`` (as :meth:`Result.save` does) makes it JSON."""
        topo = self.topology
        edges = topo.edges
        tdict = {"n": topo.n, "edges": edges, "directed": topo.directed, "name": topo.name}
        a = topo.adjacency_sparse
        if edges.size and not np.all(a.data == 1.0):
            tdict["weights"] = np.asarray(a[edges[:, 0], edges[:, 1]]).ravel()
        path = self.formation.path
        pdict = {"kind": _path_kind(path)}
        for f in dataclasses.fields(path):
            if not f.init:
                continue
            val = getattr(path, f.name)
            if callable(val):
                pdict["serialisable"] = False
                continue
            pdict[f.name] = val.tolist() if isinstance(val, np.ndarray) else (
                list(val) if isinstance(val, tuple) else val)
        return {
            "name": self.name, "horizon": self.horizon, "gain": self.gain,
            "samples": int(self.samples), "seed": self.seed, "engine": self.engine,
            "topology": tdict,
            "formation": {"law": self.law.name, "offsets": self.formation.offsets,
                          "pinning": self.pinning, "path": pdict},
            "initial": {"positions": self.initial},
            "communication": self.communication.describe(),
            "assignment": self.assignment, "vehicles": self.vehicles,
        }

    @classmethod
    def from_dict(cls, spec: dict, *, source: str = "scenario",
                  allow_large: bool = False) -> Scenario:
        """Build from a dictionary with the layout of the TOML files (module docstring).

        ``allow_large`` lifts the size limits of the topology
        (:data:`optform._limits.VEHICLE_LIMIT`).

        Raises
        ------
        ScenarioError
            Any invalid key or value; the message starts with ``source`` (the file)
            and names the key.
        SizeLimitError
            A topology above the size limits (unless ``allow_large``), before it is built.
        """
        try:
            return _from_dict(spec, allow_large)
        except SizeLimitError as exc:
            text = str(exc)
            raise exc.reworded(text if text.startswith(f"{source}: ") else f"{source}: {text}") \
                from None
        except OptformError as exc:
            text = str(exc)
            raise ScenarioError(text if text.startswith(f"{source}: ") else f"{source}: {text}") \
                from exc


def _check_degenerate_fleet(sc: Scenario) -> None:
    """One unpinned vehicle has ``M = 0``: nothing couples it to anything, so the closed
    loop is ``x' = x_f'`` (continuous and sampled communication simulate that exactly).
    A self-triggered rule has nothing to trigger on (its thresholds divide by ``M``):
    refused with a clear error rather than a run of meaningless events."""
    from ..comm import TriggerRule

    if sc.n == 1 and not np.any(sc.pinning > 0) and isinstance(sc.communication, TriggerRule):
        raise InvalidParameterError(
            f"communication={type(sc.communication).__name__} is invalid for one unpinned "
            "vehicle: with no neighbour and no pinning M = 0 and a self-triggered rule has "
            "nothing to trigger on; expected pinning > 0, more vehicles, or continuous or "
            "periodic communication")


def _path_kind(path) -> str:
    try:
        return PATHS.name_of(path)
    except OptformError:  # a user's own path: written as its class name, not readable back
        return type(path).__name__


_TOP_KEYS = {"name", "horizon", "gain", "samples", "seed", "engine", "topology", "formation",
             "initial", "communication", "assignment", "vehicles"}
_FORMATION_KEYS = {"law", "offsets", "shape", "pinning", "path"}


def _formation(f: Table, n: int) -> Formation:
    if "offsets" in f and "shape" in f:
        raise ScenarioError("formation gives both offsets and shape: expected one of them")
    extra = {k: v for k, v in f.data.items() if k not in _FORMATION_KEYS}
    if "shape" in f:
        offsets = SHAPES.create(f.str("shape"), extra, where="formation", n=n)
    else:
        if extra:
            key = sorted(extra)[0]
            raise ScenarioError(f"formation.{key} is not a known key: expected one of "
                                + ", ".join(sorted(_FORMATION_KEYS))
                                + " (or the parameters of a shape)")
        if "offsets" not in f:
            raise ScenarioError("formation needs offsets or shape")
        offsets = f.array("offsets", ndim=(1, 2))
    path = path_from_dict(f.get("path")) if "path" in f else None
    off = np.asarray(offsets, dtype=float)
    off = off[:, None] if off.ndim == 1 else off
    if path is not None and path.dim != off.shape[1]:
        raise ScenarioError(
            f"formation.path has {path.dim} axes but the offsets have {off.shape[1]} columns")
    return Formation(offsets, path)


_INITIAL_KEYS = {"positions", "random"}


def _initial(init: Table, n: int, dim: int, rng):
    Table(init.data, init.where, _INITIAL_KEYS)  # an unknown key is refused, not ignored
    if "positions" in init and "random" in init:
        raise ScenarioError("initial gives both positions and random: expected one of them")
    if "positions" in init:
        return init.array("positions", ndim=(1, 2))
    if "random" in init:
        r = init.table("random", {"low", "high"})
        low, high = r.real("low", 0.0), r.real("high", 1.0)
        if not high > low:
            raise ScenarioError(
                f"initial.random has low={low!r} and high={high!r}: expected low < high")
        if not np.isfinite(high - low):
            raise ScenarioError(
                f"initial.random has low={low!r} and high={high!r}: the width high - low "
                "overflows float64: expected a range narrower than 1.8e308")
        return rng.uniform(low, high, size=(n, dim))
    raise ScenarioError("initial needs positions or random")


def _check_assignment(spec, where: str | None):
    """The assignment options, checked against :func:`optform.assignment.assign` (its
    keyword arguments, each of its type): ``ScenarioError`` naming ``where.key`` for a
    table, ``InvalidParameterError`` for the Python argument."""
    from .._registry import check_parameters
    from ..assignment import assign

    check_parameters(assign, dict(spec), where=where if where is not None else None,
                     what="optform.assignment.assign", exclude={"positions", "slots"})


def _assignment(spec):
    """The ``[assignment]`` table, checked against :func:`optform.assignment.assign`."""
    if spec is None:
        return None
    Table(spec, "assignment")
    _check_assignment(spec, where="assignment")
    return dict(spec)


def _vehicles(spec):
    """The ``[vehicles]`` table, checked (model, controller, keys) before any run."""
    if spec is None:
        return None
    Table(spec, "vehicles")
    from ..tracking import check_vehicles

    check_vehicles(dict(spec), "vehicles")
    return dict(spec)


def _from_dict(spec, allow_large: bool = False) -> Scenario:
    top = Table(spec, "", _TOP_KEYS)
    for key in ("topology", "formation"):
        if key not in top:
            raise ScenarioError(f"the [{key}] table is missing")
    seed = top.seed("seed", None)
    rng = make_rng(seed)
    topo = topology_from_dict(top.get("topology"), where="topology", seed=seed,
                              allow_large=allow_large)
    n = topo.n
    f = top.table("formation")
    formation = _formation(f, n)
    law = f.str("law", "displacement")
    pinning = f.array("pinning", None, ndim=(0, 1), allow_inf=True) if "pinning" in f else None
    x0 = _initial(top.table("initial", default={}), n, formation.dim, rng)
    comm_spec = top.get("communication", {"model": "continuous"})
    comm = model_from_dict(comm_spec, where="communication")
    return Scenario(
        topology=topo, formation=formation, initial=x0, law=law,
        gain=top.number("gain", 1.0), pinning=pinning, communication=comm,
        horizon=top.number("horizon", 10.0), samples=top.int("samples", 401, minimum=2),
        seed=seed, name=top.name("name", "scenario"),
        assignment=_assignment(top.get("assignment")),
        vehicles=_vehicles(top.get("vehicles")),
        engine=top.choice("engine", ENGINES, "auto"))


def load_scenario(path, *, allow_large: bool = False) -> Scenario:
    """Read a TOML scenario file (see the module docstring for the layout).

    Parameters
    ----------
    path : str or path-like
        A regular file (a folder, a FIFO or a device is refused before it is opened) of
        at most :data:`optform._limits.INPUT_BYTES_LIMIT` bytes.
    allow_large : bool
        Read a larger file, and build a topology above the size limits.

    Raises
    ------
    ScenarioError
        For a missing file, a file that is not a regular file, not UTF-8 text or not
        TOML (with the line and column), nested too deeply, unknown keys or invalid
        values; the message names the file and the key.
    SizeLimitError
        A file or a topology above the size limits (unless ``allow_large``).
    """
    p = Path(path)
    text = read_text(p, "scenario file", allow_large=allow_large)
    spec = parse_toml(text, str(path))
    try:
        return Scenario.from_dict(spec, source=str(path), allow_large=allow_large)
    except OptformError as exc:  # the line and column of the key the message names
        raise exc.reworded(with_position(str(exc), str(path), text, spec, "TOML")) from None
