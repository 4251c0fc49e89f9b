"""Sweep designs: a base scenario, parameters over dotted paths, seeds -> cases.

A design file is TOML::

    [sweep]
    name = "period-vs-gain"  # letters, digits, _ - . (it names the database file)
    method = "grid"          # "grid" (default), "random" or "lhs" (Latin hypercube)
    samples = 20             # points drawn by "random" / "lhs"
    rng = 0                  # seed of the random / lhs draw
    seeds = 10               # 10 -> seeds 0..9; or a list [3, 7]; default [base seed or 0]
    save_results = false     # also write each case's Result (npz) next to the database
    case_timeout = 600.0     # s; a case still running then is killed and stored as failed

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

Every value is read strictly: counts must be TOML integers (``samples = 2.9`` and
``samples = "9"`` are refused, not truncated), switches TOML booleans
(``save_results = "false"`` is refused, not read as true), and the name is
restricted to a safe character set. ``sweep.base`` must name a ``.toml`` scenario
file that :func:`optform.load_scenario` accepts; nothing else is read. Errors name
the file, the key, the value and what was expected.

Each case is the base dict with the values set and ``seed`` set; its key is
the SHA-256 of the canonical JSON of that dict, so the same case gets the same
key in every design, process and run.

Designs are expanded lazily: :meth:`Design.count` counts the cases
arithmetically (the product of the grid sizes times the seeds), and
:meth:`Design.iter_cases` streams them, so a grid of 1e10 cases is refused in
microseconds instead of being built. Counts above :data:`DEFAULT_MAX_CASES`
are refused unless a larger ``max_cases`` is passed (``--max-cases``).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import read_toml
from .._json import json_default, to_plain
from .._limits import (  # defined where the CLI reads them
    DEFAULT_CASE_TIMEOUT,
    DEFAULT_MAX_CASES,
    INPUT_BYTES_LIMIT,
)
from .._validation import (
    check_bool,
    check_int,
    check_name,
    check_positive,
    describe,
    make_rng,
)
from ..errors import InvalidParameterError, OptformError, ScenarioError

__all__ = ["Parameter", "Case", "Design", "load_design", "case_key", "set_path", "get_path",
           "DEFAULT_MAX_CASES", "DEFAULT_CASE_TIMEOUT", "check_max_cases", "check_case_timeout"]

METHODS = ("grid", "random", "lhs")
_RANGE_KEYS = {"low", "high", "num", "log", "integer"}
_SWEEP_KEYS = {"name", "method", "samples", "rng", "seeds", "save_results", "base",
               "case_timeout"}

#: A design or base scenario file larger than this is refused before it is read (bytes;
#: the one limit of every input file).
MAX_FILE_BYTES = INPUT_BYTES_LIMIT


def check_max_cases(value) -> int:
    """``max_cases`` as an integer >= 1 (None: :data:`DEFAULT_MAX_CASES`)."""
    if value is None:
        return DEFAULT_MAX_CASES
    return check_int("max_cases", value, minimum=1)


def check_case_timeout(value, name: str = "case_timeout") -> float | None:
    """A case timeout in seconds (> 0, ``inf`` for none), or None for "not given"."""
    if value is None:
        return None
    return check_positive(name, value, allow_inf=True)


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


def _canonical(obj) -> str:
    return json.dumps(to_plain(obj), sort_keys=True, separators=(",", ":"), allow_nan=True,
                      default=json_default)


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
        Explicit values (grid points, or categories for random / lhs designs);
        repeated values count once.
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
        where = f"parameter {self.path!r}"
        if self.values is not None:
            vals = tuple(to_plain(list(self.values)))
            if not vals:
                raise InvalidParameterError(
                    f"{where} has an empty list of values: expected at least one")
            object.__setattr__(self, "values", vals)
            return
        if self.low is None or self.high is None:
            raise InvalidParameterError(
                f"{where} needs a list of values or a range with low and high")
        for name in ("low", "high"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InvalidParameterError(
                    f"{where}: {name}={describe(v)} is invalid: expected a finite number")
        for name in ("log", "integer"):
            try:
                check_bool(name, getattr(self, name))
            except InvalidParameterError as exc:
                raise InvalidParameterError(f"{where}: {exc}") from None
        if self.low > self.high:
            raise InvalidParameterError(
                f"{where} has an empty range low={self.low!r} > "
                f"high={self.high!r}: expected low <= high")
        if self.log and self.low <= 0:
            raise InvalidParameterError(
                f"{where}: log=true needs low > 0, got low={self.low!r}")
        if self.num is not None:
            try:
                check_int("num", self.num, minimum=1)
            except InvalidParameterError as exc:
                raise InvalidParameterError(f"{where}: {exc}") from None
        if self.integer and math.floor(self.high) < math.ceil(self.low):
            raise InvalidParameterError(
                f"{where} has an empty integer range [{self.low}, {self.high}]")

    @classmethod
    def from_spec(cls, path: str, spec) -> Parameter:
        """From a design entry: a list of values or a range table (types checked
        strictly: ``num`` an integer, ``log`` / ``integer`` booleans)."""
        if isinstance(spec, list | tuple):
            return cls(path, values=tuple(spec))
        if isinstance(spec, dict):
            unknown = set(spec) - _RANGE_KEYS
            if unknown:
                raise ScenarioError(
                    f"parameters.{path}.{sorted(unknown)[0]} is not a known key: expected one of "
                    + ", ".join(sorted(_RANGE_KEYS)))
            try:
                flags = {k: check_bool(k, spec[k]) for k in ("log", "integer") if k in spec}
                num = check_int("num", spec["num"], minimum=1) if "num" in spec else None
            except InvalidParameterError as exc:
                raise InvalidParameterError(f"parameters.{path}.{exc}") from None
            return cls(path, low=spec.get("low"), high=spec.get("high"), num=num, **flags)
        return cls(path, values=(spec,))

    @property
    def is_range(self) -> bool:
        return self.values is None

    def _cast(self, x: float):
        return int(round(x)) if self.integer else float(x)

    def _integer_step_below_half(self) -> bool:
        # num - 1 >= 2 (high - low): consecutive grid points are at most 0.5 apart, so
        # rounding them hits every integer from round(low) to round(high), no more
        return (self.integer and self.num is not None and self.num > 1
                and self.num - 1 >= 2 * (self.high - self.low))

    def size_bound(self) -> int:
        """Grid points, without building the grid: exact for value lists, single-point
        and fine integer ranges, otherwise ``num`` (an upper bound that is exact unless
        the range is so narrow that neighbouring points coincide)."""
        if not self.is_range:
            return len({_canonical(v) for v in self.values})
        if self.low == self.high:
            return 1
        if self.num is None:
            self._no_num()
        if self._integer_step_below_half():
            return int(round(self.high)) - int(round(self.low)) + 1
        return int(self.num)

    def _no_num(self):
        raise InvalidParameterError(
            f"parameter {self.path!r} is a range without num: a grid design needs num "
            "(points across [low, high]), or use method = 'random' / 'lhs'")

    def grid(self) -> tuple:
        """Grid points (explicit values without repeats, or ``num`` points spanning the
        range), in order. Builds ``size_bound()`` values: count first (see
        :meth:`Design.count`)."""
        return self._grid

    @functools.cached_property
    def _grid(self) -> tuple:
        if not self.is_range:
            out, seen = [], set()
            for v in self.values:
                c = _canonical(v)
                if c not in seen:
                    seen.add(c)
                    out.append(v)
            return tuple(out)
        if self.low == self.high:
            return (self._cast(self.low),)
        if self.num is None:
            self._no_num()
        if self._integer_step_below_half():
            return tuple(range(int(round(self.low)), int(round(self.high)) + 1))
        pts = (np.geomspace if self.log else np.linspace)(self.low, self.high, self.num)
        out = []
        for p in pts:
            v = self._cast(p)
            if not out or v != out[-1]:  # points are non-decreasing: repeats are adjacent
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


def _seeds(spec, name: str = "seeds") -> tuple:
    if isinstance(spec, list | tuple):
        if not spec:
            raise InvalidParameterError(f"{name}=[] is empty: expected at least one seed")
        out = []
        for i, s in enumerate(spec):
            try:
                s = check_int(f"{name}[{i}]", s, minimum=0)
            except InvalidParameterError as exc:
                raise InvalidParameterError(
                    f"{name} contains {describe(s)}: expected integers >= 0 ({exc})") from None
            if s not in out:
                out.append(s)
        return tuple(out)
    if isinstance(spec, bool) or not isinstance(spec, int | np.integer):
        raise InvalidParameterError(
            f"{name}={describe(spec)} is invalid: expected a count (integer >= 1) or a list "
            "of seeds")
    if spec < 1:
        raise InvalidParameterError(
            f"{name}={spec!r} is an empty range: expected a count >= 1 or a list of seeds")
    return tuple(range(int(spec)))


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, object]]:
    out = []
    for key, val in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(val, dict) and not ({"low", "high"} & set(val)):
            out.extend(_flatten(val, path))
        else:
            out.append((path, val))
    return out


def _check_rng(rng, name: str = "rng"):
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    return check_int(name, rng, minimum=0)


def _too_many(name: str, n: int, limit: int, detail: str) -> InvalidParameterError:
    return InvalidParameterError(
        f"design {name!r} has {n} cases ({detail}), above the limit "
        f"max_cases={limit}: expected at most {limit} cases; shrink the design, or pass a "
        f"larger max_cases (--max-cases {n}) if you mean it")


@dataclass(frozen=True, eq=False)
class Design:
    """A sweep design: base scenario dict, parameters, method and seeds.

    Parameters
    ----------
    base : dict
        Scenario dict (layout of :func:`optform.load_scenario` files).
    parameters : sequence of Parameter, or dict path -> list / range table
        No parameter path may lie inside another (``"communication"`` and
        ``"communication.period"`` would overwrite each other).
    method : {"grid", "random", "lhs"}
        Full grid (Cartesian product), independent uniform draws, or a Latin
        hypercube (each parameter's range cut into ``samples`` strata, one draw
        per stratum, strata shuffled independently per parameter).
    samples : int
        Points drawn by "random" / "lhs" (ignored by "grid").
    seeds : int or sequence of int
        Every parameter point runs once per seed (the scenario's ``seed``).
    rng : int, Generator or None
        Randomness of the random / lhs draw. An int makes the draw repeatable, which
        a sweep into a database needs (:func:`optform.sweep.run` refuses anything else
        for random / lhs designs, since a rerun could not find its cases again).
    name : str
        Names the design in the database (and the database file by default): 1 to
        100 letters, digits, ``_``, ``-`` or ``.``, starting with a letter or digit.
    save_results : bool
        Also save each case's :class:`~optform.Result` as ``<key>.npz``.
    case_timeout : float, optional
        Seconds a case may run before it is killed and stored as failed (``inf``: no
        limit); None leaves it to :func:`optform.sweep.run` (default
        :data:`DEFAULT_CASE_TIMEOUT`).

    Examples
    --------
    >>> d = Design(base={"topology": {"name": "ring", "n": 4},
    ...                  "formation": {"offsets": [0, 1, 2, 3]},
    ...                  "initial": {"positions": [3, 1, 0, 2]},
    ...                  "communication": {"model": "periodic", "period": 0.1}},
    ...            parameters={"gain": [0.5, 1.0], "communication.period": [0.1, 0.2]},
    ...            seeds=2)
    >>> d.count()
    8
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
    case_timeout: float | None = None

    def __post_init__(self):
        if not isinstance(self.base, dict):
            raise ScenarioError(f"base={describe(self.base)} is invalid: expected a scenario dict")
        base = copy.deepcopy(to_plain(self.base))
        object.__setattr__(self, "base", base)
        params = self.parameters
        if isinstance(params, dict):
            params = tuple(Parameter.from_spec(p, v) for p, v in _flatten(params))
        elif not isinstance(params, list | tuple):
            raise InvalidParameterError(
                f"parameters={describe(params)} is invalid: expected a dict path -> values, "
                "or a sequence of optform.sweep.Parameter")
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
        for a in paths:
            for b in paths:
                if b.startswith(a + "."):
                    raise ScenarioError(
                        f"parameter {b!r} lies inside parameter {a!r}: expected separate "
                        "paths (values set at both would overwrite each other); sweep one "
                        "or the other")
        object.__setattr__(self, "parameters", params)
        if self.method not in METHODS:
            raise InvalidParameterError(
                f"method={describe(self.method)} is not known: expected one of "
                + ", ".join(map(repr, METHODS)))
        if self.method != "grid" or self.samples is not None:
            try:
                check_int("samples", self.samples, minimum=1)
            except InvalidParameterError as exc:
                if self.method == "grid":
                    raise
                raise InvalidParameterError(
                    f"samples={describe(self.samples)} is invalid: a {self.method!r} design "
                    f"needs samples = an integer >= 1 ({exc})") from None
        seeds = self.seeds
        if seeds is None:
            s = base.get("seed")
            if s is None:
                seeds = (0,)
            else:
                seeds = (check_int("base.seed", s, minimum=0),)
        object.__setattr__(self, "seeds", _seeds(seeds))
        object.__setattr__(self, "rng", _check_rng(self.rng))
        check_name("name", self.name)
        check_bool("save_results", self.save_results)
        check_case_timeout(self.case_timeout)
        self._check_names()
        if self.method == "grid":
            for p in params:  # an incomplete range fails now, without building its grid
                p.size_bound()

    # -------------------------------------------------------------- validation
    def _check_names(self):
        """Every parameter must name a key the scenario reader knows.

        The base with every parameter set to a first value is read by
        :meth:`optform.Scenario.from_dict`; an unknown-key error that names a
        parameter becomes an error naming that parameter. Invalid *values* are
        accepted here and left to the cases (recorded as failed rows), since a
        value may be valid or not depending on the combination and the seed.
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
        except (OptformError, TypeError, ValueError, KeyError, IndexError):
            # the names exist; this value may be invalid for this base (a failed case later)
            return

    # -------------------------------------------------------------- counting
    def count(self, max_cases: int | None = None) -> int:
        """Number of cases, computed without building them.

        A grid has ``prod(grid sizes) * len(seeds)`` cases (repeated values count once,
        and no two parameter paths overlap, so no two grid cases are the same); a
        random / lhs design has ``distinct points * len(seeds)``.

        Raises
        ------
        InvalidParameterError
            If the count exceeds ``max_cases`` (default :data:`DEFAULT_MAX_CASES`); the
            message gives the count, the sizes and the override.
        """
        limit = check_max_cases(max_cases)
        seeds = len(self.seeds)
        if self.method != "grid":
            upper = int(self.samples) * seeds
            if upper > limit:
                raise _too_many(self.name, upper, limit,
                                f"samples {self.samples} x {seeds} seeds")
            return len(self._drawn_points) * seeds
        bounds = [p.size_bound() for p in self.parameters]
        upper = math.prod(bounds) * seeds
        if upper > limit:
            # a bound above the limit may still shrink (a range narrower than its
            # points); only grids of at most `limit` points are built to find out
            sizes = [len(p.grid()) if b <= limit else b for p, b in zip(self.parameters, bounds,
                                                                         strict=True)]
            exact = math.prod(sizes) * seeds
            if exact > limit:
                detail = " x ".join(f"{p.path} {s}" for p, s in zip(self.parameters, sizes,
                                                                     strict=True))
                raise _too_many(self.name, exact, limit,
                                f"{detail} x {seeds} seeds" if detail else f"{seeds} seeds")
        return math.prod(len(p.grid()) for p in self.parameters) * seeds

    def __len__(self) -> int:
        return self.count()

    # -------------------------------------------------------------- cases
    @functools.cached_property
    def _drawn_points(self) -> tuple:
        """The random / lhs points, drawn once per Design object (so counting and
        iterating see the same points even with a Generator as ``rng``), repeats
        removed."""
        gen = make_rng(self.rng)
        m, k = int(self.samples), len(self.parameters)
        if k == 0:
            return ({},)
        if self.method == "random":
            u = gen.random((m, k))
        else:  # Latin hypercube: one draw in each of m strata per parameter
            u = (np.stack([gen.permutation(m) for _ in range(k)], axis=1)
                 + gen.random((m, k))) / m
        out, seen = [], set()
        for i in range(m):
            pt = {p.path: p.from_unit(float(u[i, j])) for j, p in enumerate(self.parameters)}
            c = _canonical(pt)
            if c not in seen:
                seen.add(c)
                out.append(pt)
        return tuple(out)

    def iter_points(self) -> Iterator[dict]:
        """Parameter points (dicts path -> value), without seeds, in a fixed order,
        streamed (a grid is never built as a whole)."""
        if self.method != "grid":
            for pt in self._drawn_points:
                yield dict(pt)
            return
        if not self.parameters:
            yield {}
            return
        paths = [p.path for p in self.parameters]
        for combo in itertools.product(*(p.grid() for p in self.parameters)):
            yield dict(zip(paths, combo, strict=True))

    def points(self, max_cases: int | None = None) -> list[dict]:
        """All parameter points as a list (refused above ``max_cases`` cases)."""
        self.count(max_cases)
        return list(self.iter_points())

    def case_at(self, point: dict, seed: int) -> Case:
        """The case of one point and seed."""
        spec = copy.deepcopy(self.base)
        for path, value in point.items():
            set_path(spec, path, copy.deepcopy(value))
        spec["seed"] = seed
        return Case(key=case_key(spec, seed), seed=seed, params=dict(point), scenario=spec)

    def iter_cases(self) -> Iterator[Case]:
        """Every case, streamed: each point for each seed (:meth:`count` of them, all
        with distinct keys). Count first to refuse a design too large to run."""
        for point in self.iter_points():
            for seed in self.seeds:
                yield self.case_at(point, seed)

    def cases(self, max_cases: int | None = None) -> list[Case]:
        """All cases as a list (refused above ``max_cases``; stream large designs with
        :meth:`iter_cases`)."""
        self.count(max_cases)
        return list(self.iter_cases())

    # -------------------------------------------------------------- identity
    def identity(self) -> str:
        """SHA-256 (first 20 hex digits) of the canonical content that decides the
        cases and of the name: base, parameters, method, samples and rng (random / lhs),
        seeds, name. ``save_results`` and ``case_timeout`` change how cases run, not
        which, and are left out. A database refuses a second design under the same name with another
        identity."""
        spec = self.to_dict()
        unused = ("save_results", "case_timeout") + (("samples", "rng") if self.method == "grid"
                                                      else ())
        for k in unused:
            spec["sweep"].pop(k, None)
        return hashlib.sha256(_canonical(spec).encode()).hexdigest()[:20]

    # -------------------------------------------------------------- reading
    @classmethod
    def from_dict(cls, spec: dict, *, root: Path | None = None, source: str = "design"):
        """From the TOML layout of the module docstring (``root``: folder for ``base = file``).

        Raises
        ------
        ScenarioError
            Naming ``source``, the key, the value and what was expected.
        """
        if not isinstance(spec, dict):
            raise ScenarioError(f"{source}: expected a table, got {describe(spec)}")
        for key in spec:
            if key not in {"sweep", "base", "parameters"}:
                raise ScenarioError(
                    f"{source}: {key} is not a known key: expected sweep, base, parameters")
        sw = spec.get("sweep", {})
        if not isinstance(sw, dict):
            raise ScenarioError(f"{source}: sweep={describe(sw)} is invalid: expected a table "
                                "([sweep])")
        for key in sw:
            if key not in _SWEEP_KEYS:
                raise ScenarioError(f"{source}: sweep.{key} is not a known key: expected one of "
                                    + ", ".join(sorted(_SWEEP_KEYS)))
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            raise ScenarioError(f"{source}: parameters={describe(params)} is invalid: expected "
                                "a table ([parameters])")
        base = spec.get("base")
        if "base" in sw:
            if base is not None:
                raise ScenarioError(f"{source}: give [base] or sweep.base = FILE, not both")
            base = _read_base_file(sw["base"], root, source)
        if base is None:
            raise ScenarioError(f"{source}: the [base] table (or sweep.base = FILE) is missing")
        if not isinstance(base, dict):
            raise ScenarioError(f"{source}: base={describe(base)} is invalid: expected a table "
                                "([base], a scenario)")
        kw = {}
        try:
            kw["name"] = check_name("sweep.name", sw.get("name", "sweep"))
            kw["method"] = sw.get("method", "grid")
            if kw["method"] not in METHODS:
                raise InvalidParameterError(
                    f"sweep.method={describe(kw['method'])} is not known: expected one of "
                    + ", ".join(map(repr, METHODS)))
            if "samples" in sw:
                kw["samples"] = check_int("sweep.samples", sw["samples"], minimum=1)
            if "seeds" in sw:
                kw["seeds"] = _seeds(sw["seeds"], "sweep.seeds")
            if "rng" in sw:
                kw["rng"] = check_int("sweep.rng", sw["rng"], minimum=0)
            if "save_results" in sw:
                kw["save_results"] = check_bool("sweep.save_results", sw["save_results"])
            if "case_timeout" in sw:
                kw["case_timeout"] = check_case_timeout(sw["case_timeout"],
                                                        "sweep.case_timeout")
        except InvalidParameterError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
        try:
            return cls(base=base, parameters=params, **kw)
        except ScenarioError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
        except InvalidParameterError as exc:
            raise ScenarioError(f"{source}: {exc}") from None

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
        sweep = {"name": self.name, "method": self.method, "samples": self.samples,
                 "seeds": list(self.seeds), "rng": rng, "save_results": self.save_results}
        if self.case_timeout is not None:
            sweep["case_timeout"] = self.case_timeout
        return {"sweep": {k: v for k, v in sweep.items() if v is not None},
                "base": copy.deepcopy(self.base), "parameters": params}


def _read_base_file(value, root: Path | None, source: str) -> dict:
    """``sweep.base = FILE``: a ``.toml`` scenario file, relative to the design's folder,
    read as a scenario (anything else is refused before its content is used)."""
    key = f"{source}: sweep.base={describe(value)}"
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{key} is invalid: expected the path of a .toml scenario file")
    p = Path(value)
    p = (root / p) if (root is not None and not p.is_absolute()) else p
    if p.suffix.lower() != ".toml":
        raise ScenarioError(f"{key} is invalid: expected a .toml scenario file")

    def error(text):
        return ScenarioError(f"{key}: {text}")

    base = read_toml(p, "scenario file", error)
    from ..sim import Scenario

    try:
        Scenario.from_dict(base, source=p.name)
    except (OptformError, TypeError, ValueError, KeyError, IndexError) as exc:
        raise ScenarioError(f"{key} is not a valid scenario file: {type(exc).__name__}: "
                            f"{exc}") from None
    return base


def load_design(path, *, allow_large: bool = False) -> Design:
    """Read a TOML design file (layout in the module docstring).

    Parameters
    ----------
    path : str or path-like
        A regular file of at most :data:`optform._limits.INPUT_BYTES_LIMIT` bytes (a
        folder, a FIFO or a device is refused before it is opened).
    allow_large : bool
        Read it even above the size limit.

    Raises
    ------
    ScenarioError
        Missing file, file that is not a regular file or not UTF-8 TOML, nested too
        deeply, unknown keys, values of the wrong type, or unknown parameters (each
        named, with the file and, for TOML syntax, the line and column).
    SizeLimitError
        A file above the size limit (unless ``allow_large``).
    """
    from .._io import parse_toml, read_text, with_position

    p = Path(path)
    text = read_text(p, "design file", allow_large=allow_large)
    spec = parse_toml(text, str(p))
    try:
        return Design.from_dict(spec, root=p.parent, source=p.name)
    except OptformError as exc:  # the line and column of the key the message names
        raise exc.reworded(with_position(str(exc), p.name, text, spec, "TOML")) from None
