"""Scenarios: what to simulate, validated once, from Python or from TOML files (SPEC 8).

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

Unknown keys raise :class:`~optform.errors.ScenarioError` naming the key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import read_toml
from .._validation import as_positions, check_choice, check_positive, describe, make_rng
from ..comm import CommunicationModel, Continuous, model_from_dict
from ..errors import (
    DisconnectedGraphError,
    FormationError,
    InvalidParameterError,
    OptformError,
    ScenarioError,
    ShapeMismatchError,
)
from ..formation import Formation, FormationLaw, law_from_name, path_from_dict
from ..formation import _shapes as shapes
from ..graphs import Topology, named

__all__ = ["Scenario", "load_scenario"]

ENGINES = ("auto", "compiled", "reference")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated simulation scenario.

    Parameters
    ----------
    topology : Topology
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
        Vehicle layer (unicycles tracking the references, SPEC 5).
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
        if not isinstance(self.topology, Topology):
            raise InvalidParameterError(
                f"topology={describe(self.topology)} is invalid: expected an optform Topology")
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
        if isinstance(self.samples, bool) or not isinstance(self.samples, int | np.integer) \
                or self.samples < 2:
            raise InvalidParameterError(
                f"samples={describe(self.samples)} is invalid: expected an integer >= 2")
        check_choice("engine", self.engine, ENGINES)
        if not isinstance(self.communication, CommunicationModel):
            raise InvalidParameterError(
                f"communication={describe(self.communication)} is invalid: expected a "
                "communication model (optform.comm.Continuous(), CommonPeriod(tau), ...)")
        pin = self.pinning
        if pin is None:
            pin = 1.0 if law.default_pinned else 0.0
        pin = np.broadcast_to(np.asarray(pin, dtype=float), (n,)).copy() if np.ndim(pin) == 0 \
            else np.asarray(pin, dtype=float)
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
    def from_dict(cls, spec: dict, *, source: str = "scenario") -> Scenario:
        """Build from a dictionary with the layout of the TOML files (module docstring)."""
        try:
            return _from_dict(spec, source)
        except ScenarioError:
            raise
        except OptformError as exc:
            raise ScenarioError(f"{source}: {exc}") from exc


def _path_kind(path) -> str:
    return {"Stationary": "stationary", "Circle": "circle", "Ellipse": "ellipse",
            "Sawtooth": "sawtooth", "Sine": "sine", "MovingTarget": "moving_target"}.get(
        type(path).__name__, type(path).__name__)


_TOP_KEYS = {"name", "horizon", "gain", "samples", "seed", "engine", "topology", "formation",
             "initial", "communication", "assignment", "vehicles"}


def _check_keys(table: dict, allowed: set, where: str):
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table, got {describe(table)}")
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"{where}{'.' if where else ''}{key} is not a known key: expected one of "
                + ", ".join(sorted(allowed)))


def _from_dict(spec: dict, source: str) -> Scenario:
    _check_keys(spec, _TOP_KEYS, "")
    for key in ("topology", "formation"):
        if key not in spec:
            raise ScenarioError(f"{source}: the [{key}] table is missing")
    rng = make_rng(spec.get("seed"))
    # topology
    t = dict(spec["topology"])
    _check_keys(t, {"name", "n", "edges", "directed", "weights", "adjacency", "radius", "k",
                    "seed"}, "topology")
    if "edges" in t:
        if "n" not in t:
            raise ScenarioError("topology.n is required with topology.edges")
        topo = Topology.from_edges(int(t["n"]), t["edges"], directed=bool(t.get("directed", False)),
                                   weights=t.get("weights"), name=t.get("name", "custom"))
    elif "adjacency" in t:
        topo = Topology.from_adjacency(t["adjacency"], directed=t.get("directed"))
    elif "name" in t:
        kw = {k: t[k] for k in ("radius", "k") if k in t}
        if t["name"] in ("random_geometric", "rgg", "k_nearest", "knn"):
            kw["rng"] = t.get("seed", spec.get("seed"))
        try:
            topo = named(t["name"], t.get("n"), **kw)
        except OptformError as exc:
            raise ScenarioError(f"topology: {exc}") from exc
    else:
        raise ScenarioError("topology needs name (and n), edges (and n) or adjacency")
    n = topo.n
    # formation
    f = dict(spec["formation"])
    _check_keys(f, {"law", "offsets", "shape", "radius", "spacing", "pinning", "path"},
                "formation")
    if "offsets" in f:
        offsets = f["offsets"]
    elif "shape" in f:
        shape = f["shape"]
        radius = f.get("radius", 1.0)
        builders = {"line": lambda: shapes.line(n, f.get("spacing", 1.0)),
                    "polygon": lambda: shapes.polygon(n, radius),
                    "diamond": lambda: shapes.diamond(radius),
                    "hexagon": lambda: shapes.hexagon(radius)}
        if shape not in builders:
            raise ScenarioError(f"formation.shape={shape!r} is not known: expected one of "
                                + ", ".join(map(repr, builders)))
        offsets = builders[shape]()
    else:
        raise ScenarioError("formation needs offsets or shape")
    path = path_from_dict(f["path"]) if "path" in f else None
    if path is not None and path.dim != np.atleast_2d(np.asarray(offsets, float).T).shape[0]:
        off = np.asarray(offsets, dtype=float)
        off = off[:, None] if off.ndim == 1 else off
        if path.dim != off.shape[1]:
            raise ScenarioError(
                f"formation.path has {path.dim} axes but offsets has {off.shape[1]} columns")
    formation = Formation(offsets, path)
    # initial
    init = dict(spec.get("initial", {}))
    _check_keys(init, {"positions", "random"}, "initial")
    if "positions" in init:
        x0 = init["positions"]
    elif "random" in init:
        r = dict(init["random"])
        _check_keys(r, {"low", "high"}, "initial.random")
        x0 = rng.uniform(r.get("low", 0.0), r.get("high", 1.0), size=(n, formation.dim))
    else:
        raise ScenarioError("initial needs positions or random")
    comm_spec = dict(spec.get("communication", {"model": "continuous"}))
    comm = model_from_dict(comm_spec, where="communication")
    return Scenario(
        topology=topo, formation=formation, initial=x0, law=f.get("law", "displacement"),
        gain=spec.get("gain", 1.0), pinning=f.get("pinning"), communication=comm,
        horizon=spec.get("horizon", 10.0), samples=int(spec.get("samples", 401)),
        seed=spec.get("seed"), name=spec.get("name", "scenario"),
        assignment=spec.get("assignment"), vehicles=spec.get("vehicles"),
        engine=spec.get("engine", "auto"))


def load_scenario(path) -> Scenario:
    """Read a TOML scenario file (see the module docstring for the layout).

    Raises
    ------
    ScenarioError
        For a missing file, invalid TOML, unknown keys (named) or invalid values.
    """
    p = Path(path)
    spec = read_toml(p)
    return Scenario.from_dict(spec, source=p.name)
