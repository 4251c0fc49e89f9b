"""Sweep designs: a base scenario, parameters over dotted paths, seeds -> cases (SPEC 8).

A design file is TOML::

    [sweep]
    name = "period-vs-gain"
    method = "grid"          # "grid" (default), "random" or "lhs" (Latin hypercube)
    samples = 20             # points drawn by "random" / "lhs"
    rng = 0                  # seed of the random / lhs draw
    seeds = 10               # 10 -> seeds 0..9; or a list [3, 7]; default [base seed or 0]
    save_results = false     # also write each case's Result (npz) next to the database

    [base]                   # a scenario, same layout as a scenario file
    horizon = 20.0
    ...                      # (or: [sweep] base = "scenario.toml", relative to the design)

    [parameters]
    "communication.period" = [0.1, 0.2, 0.4]              # explicit values
    gain = { low = 0.2, high = 1.0, num = 5 }             # grid: num points (log = true: geometric)
    "topology.name" = ["ring", "path", "star"]

A parameter is a dotted path into the scenario dict (``"gain"``,
``"communication.period"``, ``"initial.positions.2"`` for a list item). Its
values are a list, or a range table ``{low, high}`` with ``num`` (grid) and
optional ``log`` / ``integer``; "random" and "lhs" draw ranges continuously
(log-uniform with ``log = true``) and lists as categories. Unknown names raise
:class:`~optform.errors.ScenarioError` naming the parameter.

Each case is the base dict with the values set and ``seed`` set; its key is
the SHA-256 of the canonical JSON of that dict, so the same case gets the same
key in every design, process and run.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import read_toml, to_plain
from .._validation import describe, make_rng
from ..errors import InvalidParameterError, OptformError, ScenarioError

__all__ = ["Parameter", "Case", "Design", "load_design", "case_key", "set_path", "get_path"]

METHODS = ("grid", "random", "lhs")
_RANGE_KEYS = {"low", "high", "num", "log", "integer"}
_SWEEP_KEYS = {"name", "method", "samples", "rng", "seeds", "save_results", "base"}


# ------------------------------------------------------------------ dotted paths
def _split(path: str) -> list[str]:
    if not isinstance(path, str) or not path or any(not p for p in path.split(".")):
        raise ScenarioError(f"parameter {path!r} is not a dotted path like 'communication.period'")
    return path.split(".")


def get_path(spec: dict, path: str):
    """Value at a dotted path (``KeyError`` naming the path if it is absent)."""
    node = spec
    for part in _split(path):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            raise KeyError(path)
    return node


def set_path(spec: dict, path: str, value) -> dict:
    """Set ``value`` at a dotted path in ``spec`` (in place; missing tables are created).

    Raises
    ------
    ScenarioError
        If the path runs through a value that is not a table or a list, or indexes
        past the end of a list.
    """
    parts = _split(path)
    node = spec
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[:depth]) or "the scenario"
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(
                    f"parameter {path!r}: {where} is a list of {len(node)} items, "
                    f"{part!r} is not an index into it")
            idx = int(part)
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ScenarioError(
                f"parameter {path!r}: {where} is {describe(node)}, not a table; "
                f"there is no {part!r} inside it")
    return spec


def case_key(scenario: dict, seed) -> str:
    """Stable key of a case: SHA-256 (first 20 hex digits) of the canonical JSON of the
    scenario dict with ``seed`` set.

    >>> case_key({"gain": 1.0}, 3) == case_key({"gain": 1.0, "seed": 3}, 3)
    True
    """
    spec = dict(to_plain(scenario))
    spec["seed"] = to_plain(seed)
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


# ------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class Parameter:
    """One swept parameter: a dotted path and either explicit ``values`` or a range.

    Parameters
    ----------
    path : str
        Dotted path into the scenario dict, e.g. ``"communication.period"``.
    values : tuple, optional
        Explicit values (grid points, or categories for random / lhs designs).
    low, high : float, optional
        Range bounds (``low <= high``).
    num : int, optional
        Grid points across the range (needed by grid designs).
    log : bool
        Geometric spacing / log-uniform draws (needs ``0 < low``).
    integer : bool
        Round drawn or spaced values to integers.
    """

    path: str
    values: tuple | None = None
    low: float | None = None
    high: float | None = None
    num: int | None = None
    log: bool = False
    integer: bool = False

    def __post_init__(self):
        _split(self.path)
        if self.values is not None:
            vals = tuple(to_plain(list(self.values)))
            if not vals:
                raise InvalidParameterError(
                    f"parameter {self.path!r} has an empty list of values: expected at least one")
            object.__setattr__(self, "values", vals)
            return
        if self.low is None or self.high is None:
            raise InvalidParameterError(
                f"parameter {self.path!r} needs a list of values or a range with low and high")
        for name in ("low", "high"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InvalidParameterError(
                    f"parameter {self.path!r}: {name}={describe(v)} is invalid: expected a "
                    "finite number")
        if self.low > self.high:
            raise InvalidParameterError(
                f"parameter {self.path!r} has an empty range low={self.low!r} > "
                f"high={self.high!r}: expected low <= high")
        if self.log and self.low <= 0:
            raise InvalidParameterError(
                f"parameter {self.path!r}: log=true needs low > 0, got low={self.low!r}")
        if self.num is not None and (isinstance(self.num, bool) or not isinstance(self.num, int)
                                     or self.num < 1):
            raise InvalidParameterError(
                f"parameter {self.path!r}: num={describe(self.num)} is invalid: expected an "
                "integer >= 1")
        if self.integer and math.floor(self.high) < math.ceil(self.low):
            raise InvalidParameterError(
                f"parameter {self.path!r} has an empty integer range [{self.low}, {self.high}]")

    @classmethod
    def from_spec(cls, path: str, spec) -> Parameter:
        """From a design entry: a list of values or a range table."""
        if isinstance(spec, list | tuple):
            return cls(path, values=tuple(spec))
        if isinstance(spec, dict):
            unknown = set(spec) - _RANGE_KEYS
            if unknown:
                raise ScenarioError(
                    f"parameters.{path}.{sorted(unknown)[0]} is not a known key: expected one of "
                    + ", ".join(sorted(_RANGE_KEYS)))
            return cls(path, low=spec.get("low"), high=spec.get("high"), num=spec.get("num"),
                       log=bool(spec.get("log", False)), integer=bool(spec.get("integer", False)))
        return cls(path, values=(spec,))

    @property
    def is_range(self) -> bool:
        return self.values is None

    def _cast(self, x: float):
        return int(round(x)) if self.integer else float(x)

    def grid(self) -> tuple:
        """Grid points (explicit values, or ``num`` points spanning the range)."""
        if not self.is_range:
            return self.values
        if self.num is None:
            if self.low == self.high:
                return (self._cast(self.low),)
            raise InvalidParameterError(
                f"parameter {self.path!r} is a range without num: a grid design needs num "
                "(points across [low, high]), or use method = 'random' / 'lhs'")
        pts = (np.geomspace if self.log else np.linspace)(self.low, self.high, self.num)
        out = []
        for p in pts:
            v = self._cast(p)
            if v not in out:
                out.append(v)
        return tuple(out)

    def from_unit(self, u: float):
        """Map ``u`` in [0, 1) to a value (inverse CDF of the uniform / log-uniform
        range, or the category ``floor(u * len(values))``)."""
        if not self.is_range:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.integer:
            lo, hi = math.ceil(self.low), math.floor(self.high)
            return int(min(lo + math.floor(u * (hi - lo + 1)), hi))
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high)
                                                           - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


# ------------------------------------------------------------------ cases and designs
@dataclass(frozen=True)
class Case:
    """One case of a sweep: its key, seed, parameter values and full scenario dict."""

    key: str
    seed: int | None
    params: dict
    scenario: dict = field(repr=False)


def _seeds(spec) -> tuple:
    if isinstance(spec, bool):
        raise InvalidParameterError(f"seeds={spec!r} is invalid: expected a count or a list")
    if isinstance(spec, int | np.integer):
        if spec < 1:
            raise InvalidParameterError(
                f"seeds={spec!r} is an empty range: expected a count >= 1 or a list of seeds")
        return tuple(range(int(spec)))
    if isinstance(spec, list | tuple):
        if not spec:
            raise InvalidParameterError("seeds=[] is empty: expected at least one seed")
        for s in spec:
            if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
                raise InvalidParameterError(
                    f"seeds contains {describe(s)}: expected integers >= 0")
        return tuple(int(s) for s in spec)
    raise InvalidParameterError(f"seeds={describe(spec)} is invalid: expected a count or a list")


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for key, val in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(val, dict) and not ({"low", "high"} & set(val)):
            out.extend(_flatten(val, path))
        else:
            out.append((path, val))
    return out


@dataclass(frozen=True, eq=False)
class Design:
    """A sweep design: base scenario dict, parameters, method and seeds.

    Parameters
    ----------
    base : dict
        Scenario dict (layout of :func:`optform.load_scenario` files).
    parameters : sequence of Parameter, or dict path -> list / range table
    method : {"grid", "random", "lhs"}
        Full grid (Cartesian product), independent uniform draws, or a Latin
        hypercube (each parameter's range cut into ``samples`` strata, one draw
        per stratum, strata shuffled independently per parameter).
    samples : int
        Points drawn by "random" / "lhs" (ignored by "grid").
    seeds : int or sequence of int
        Every parameter point runs once per seed (the scenario's ``seed``).
    rng : Generator, int or None
        Randomness of the random / lhs draw (record an int to make it repeatable).
    name : str
        Recorded in every database row (column ``sweep``).
    save_results : bool
        Also save each case's :class:`~optform.Result` as ``<key>.npz``.

    Examples
    --------
    >>> d = Design(base={"topology": {"name": "ring", "n": 4},
    ...                  "formation": {"offsets": [0, 1, 2, 3]},
    ...                  "initial": {"positions": [3, 1, 0, 2]},
    ...                  "communication": {"model": "periodic", "period": 0.1}},
    ...            parameters={"gain": [0.5, 1.0], "communication.period": [0.1, 0.2]},
    ...            seeds=2)
    >>> len(d.cases())
    8
    """

    base: dict
    parameters: tuple = ()
    method: str = "grid"
    samples: int | None = None
    seeds: tuple | int | None = None
    rng: object = 0
    name: str = "sweep"
    save_results: bool = False

    def __post_init__(self):
        if not isinstance(self.base, dict):
            raise ScenarioError(f"base={describe(self.base)} is invalid: expected a scenario dict")
        base = copy.deepcopy(to_plain(self.base))
        object.__setattr__(self, "base", base)
        params = self.parameters
        if isinstance(params, dict):
            params = tuple(Parameter.from_spec(p, v) for p, v in _flatten(params))
        params = tuple(params)
        for p in params:
            if not isinstance(p, Parameter):
                raise InvalidParameterError(
                    f"parameters contains {describe(p)}: expected optform.sweep.Parameter")
        paths = [p.path for p in params]
        dup = {p for p in paths if paths.count(p) > 1}
        if dup:
            raise ScenarioError(f"parameter {sorted(dup)[0]!r} is given twice")
        if "seed" in paths:
            raise ScenarioError("parameter 'seed' is set by seeds = ..., not by [parameters]")
        object.__setattr__(self, "parameters", params)
        if self.method not in METHODS:
            raise InvalidParameterError(
                f"method={self.method!r} is not known: expected one of "
                + ", ".join(map(repr, METHODS)))
        if self.method != "grid":
            if isinstance(self.samples, bool) or not isinstance(self.samples, int) \
                    or self.samples < 1:
                raise InvalidParameterError(
                    f"samples={describe(self.samples)} is invalid: a {self.method!r} design "
                    "needs samples = an integer >= 1")
        seeds = self.seeds
        if seeds is None:
            s = base.get("seed")
            seeds = (int(s) if s is not None else 0,)
        object.__setattr__(self, "seeds", _seeds(seeds))
        if not isinstance(self.name, str) or not self.name:
            raise InvalidParameterError(f"name={describe(self.name)} is invalid: expected text")
        self._check_names()
        # grid points now, so that an empty / incomplete range fails at construction
        if self.method == "grid":
            for p in params:
                p.grid()

    # -------------------------------------------------------------- validation
    def _check_names(self):
        """Every parameter must name a key the scenario reader knows.

        The base with every parameter set to a first value is read by
        :meth:`optform.Scenario.from_dict`; an unknown-key error that names a
        parameter becomes an error naming that parameter. Invalid *values* are
        left to the cases (recorded as failed rows), since they may depend on the
        combination and the seed.
        """
        from ..sim import Scenario

        absent = []
        for p in self.parameters:
            try:
                get_path(self.base, p.path)
            except KeyError:
                absent.append(p)
        if not absent:
            return
        trial = copy.deepcopy(self.base)
        for p in self.parameters:
            set_path(trial, p.path, copy.deepcopy(p.values[0] if not p.is_range
                                                  else p.from_unit(0.5)))
        try:
            Scenario.from_dict(trial, source="design")
        except ScenarioError as exc:
            msg = str(exc)
            if "not a known key" not in msg and "not a parameter" not in msg:
                return
            for p in absent:
                if p.path in msg:
                    raise ScenarioError(
                        f"parameter {p.path!r} does not exist in the scenario: {msg}") from None
            for p in absent:
                if p.path.split(".")[-1] in msg:
                    raise ScenarioError(
                        f"parameter {p.path!r} does not exist in the scenario: {msg}") from None
        except OptformError:
            # the names exist; this value may be invalid for this base (a failed case later)
            return

    # -------------------------------------------------------------- cases
    def points(self) -> list[dict]:
        """Parameter points (dicts path -> value), without seeds, in a fixed order."""
        if not self.parameters:
            return [{}]
        paths = [p.path for p in self.parameters]
        if self.method == "grid":
            return [dict(zip(paths, combo, strict=True))
                    for combo in itertools.product(*(p.grid() for p in self.parameters))]
        gen = make_rng(self.rng)
        m, k = int(self.samples), len(self.parameters)
        if self.method == "random":
            u = gen.random((m, k))
        else:  # Latin hypercube: one draw in each of m strata per parameter
            u = (np.stack([gen.permutation(m) for _ in range(k)], axis=1)
                 + gen.random((m, k))) / m
        return [{p.path: p.from_unit(float(u[i, j])) for j, p in enumerate(self.parameters)}
                for i in range(m)]

    def cases(self) -> list[Case]:
        """All cases: every point for every seed; duplicates (same key) kept once."""
        out, seen = [], set()
        for point in self.points():
            for seed in self.seeds:
                spec = copy.deepcopy(self.base)
                for path, value in point.items():
                    set_path(spec, path, copy.deepcopy(value))
                spec["seed"] = seed
                key = case_key(spec, seed)
                if key in seen:
                    continue
                seen.add(key)
                out.append(Case(key=key, seed=seed, params=dict(point), scenario=spec))
        return out

    def __len__(self) -> int:
        return len(self.cases())

    # -------------------------------------------------------------- reading
    @classmethod
    def from_dict(cls, spec: dict, *, root: Path | None = None, source: str = "design"):
        """From the TOML layout of the module docstring (``root``: folder for ``base = file``)."""
        if not isinstance(spec, dict):
            raise ScenarioError(f"{source}: expected a table, got {describe(spec)}")
        for key in spec:
            if key not in {"sweep", "base", "parameters"}:
                raise ScenarioError(
                    f"{source}: {key} is not a known key: expected sweep, base, parameters")
        sw = dict(spec.get("sweep", {}))
        for key in sw:
            if key not in _SWEEP_KEYS:
                raise ScenarioError(f"{source}: sweep.{key} is not a known key: expected one of "
                                    + ", ".join(sorted(_SWEEP_KEYS)))
        base = spec.get("base")
        if isinstance(sw.get("base"), str):
            if base is not None:
                raise ScenarioError(f"{source}: give [base] or sweep.base = FILE, not both")
            p = Path(sw["base"])
            p = (root / p) if (root is not None and not p.is_absolute()) else p
            if not p.is_file():
                raise ScenarioError(f"{source}: sweep.base={sw['base']!r} is not a file")
            base = tomllib.loads(p.read_text())
        if base is None:
            raise ScenarioError(f"{source}: the [base] table (or sweep.base = FILE) is missing")
        return cls(base=base, parameters=spec.get("parameters", {}),
                   method=sw.get("method", "grid"), samples=sw.get("samples"),
                   seeds=sw.get("seeds"), rng=sw.get("rng", 0), name=sw.get("name", "sweep"),
                   save_results=bool(sw.get("save_results", False)))

    def to_dict(self) -> dict:
        """The TOML-layout dict that :meth:`from_dict` reads back."""
        params = {}
        for p in self.parameters:
            if p.is_range:
                params[p.path] = {k: v for k, v in (("low", p.low), ("high", p.high),
                                                    ("num", p.num), ("log", p.log),
                                                    ("integer", p.integer)) if v is not None}
            else:
                params[p.path] = list(p.values)
        rng = self.rng if isinstance(self.rng, int) else None
        return {"sweep": {"name": self.name, "method": self.method, "samples": self.samples,
                          "seeds": list(self.seeds), "rng": rng,
                          "save_results": self.save_results},
                "base": copy.deepcopy(self.base), "parameters": params}


def load_design(path) -> Design:
    """Read a TOML design file (layout in the module docstring).

    Raises
    ------
    ScenarioError
        Missing file, invalid TOML, unknown keys or parameters (named).
    """
    p = Path(path)
    spec = read_toml(p)
    return Design.from_dict(spec, root=p.parent, source=p.name)
