"""Fuzzing the command line with hostile scenario TOML and topology JSON (issue 23,
item 7).

Hypothesis builds documents from a valid scenario (or topology) by changing values to
values of other types and sizes (huge and negative integers, NaN and infinities,
strings where numbers or booleans belong, deep nesting, unknown keys, tables where
values belong) and by cutting or splicing the text. Each document runs through
``optform run FILE`` (``optform margins FILE``) in this process, and must

* exit with 0, 1, 2 or 3 (never 70, an internal error; never an exception),
* write nothing outside ``--out``,
* end within ``FUZZ_TIME_BOUND`` seconds.

``FUZZ_EXAMPLES`` documents of each kind are run (in the slow suite: ``pytest -m slow``).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from optform.cli import main

pytestmark = pytest.mark.slow

#: documents of each kind (scenario TOML, topology JSON) run per test
FUZZ_EXAMPLES = 1000
#: seconds one document may take (the largest valid values of the pools below run in
#: well under a second here; refusals take milliseconds)
FUZZ_TIME_BOUND = 20.0
#: the exit codes a command may give (optform.cli.EXIT_CODES without 70)
ALLOWED = {0, 1, 2, 3}

BASE_SCENARIO = {
    "name": "fuzz", "horizon": 1.0, "gain": 0.5, "samples": 11, "seed": 0,
    "topology": {"name": "ring", "n": 4},
    "formation": {"offsets": [0.0, 1.0, 2.0, 3.0], "pinning": 1.0},
    "initial": {"positions": [3.0, 1.0, 0.0, 2.0]},
    "communication": {"model": "periodic", "period": 0.2},
}
#: key paths a mutation may set (known keys, and a few that are not)
SCENARIO_PATHS = [
    ("name",), ("horizon",), ("gain",), ("samples",), ("seed",), ("engine",),
    ("topology",), ("topology", "name"), ("topology", "n"), ("topology", "edges"),
    ("topology", "directed"), ("topology", "adjacency"), ("topology", "weights"),
    ("topology", "radius"), ("topology", "k"), ("topology", "seed"),
    ("formation",), ("formation", "offsets"), ("formation", "shape"), ("formation", "law"),
    ("formation", "pinning"), ("formation", "radius"), ("formation", "path"),
    ("formation", "path", "kind"), ("formation", "path", "radius"),
    ("initial",), ("initial", "positions"), ("initial", "random"),
    ("initial", "random", "low"), ("initial", "random", "high"), ("initial", "colour"),
    ("communication",), ("communication", "model"), ("communication", "period"),
    ("communication", "periods"), ("communication", "offsets"),
    ("communication", "sigma"), ("communication", "extrapolate"), ("communication", "rule"),
    ("assignment",), ("assignment", "method"), ("assignment", "colour"),
    ("vehicles",), ("vehicles", "model"), ("unknown",),
]
#: valid variants of the base (communication models, laws, topologies), so that the fuzz
#: also runs every engine path
VARIANTS = [
    {},
    {"communication": {"model": "individual", "periods": [0.1, 0.2, 0.3, 0.4],
                       "offsets": [0.0, 0.05, 0.1, 0.0]}},
    {"communication": {"model": "self_triggered", "rule": "dfj", "sigma": 0.5}},
    {"communication": {"model": "self_triggered", "rule": "hub"}},
    {"communication": {"model": "continuous"}},
    {"topology": {"n": 4, "edges": [[0, 1], [1, 2], [2, 3]], "directed": True}},
    {"topology": {"name": "figure3"}, "formation": {"law": "transformed",
                                                    "offsets": [1.0, 2.0, 3.0, 4.0, 5.0]},
     "initial": {"random": {"low": 0.0, "high": 10.0}}},
    {"formation": {"shape": "diamond", "radius": 2.0, "pinning": 1.0},
     "initial": {"positions": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]}},
]
BASE_TOPOLOGY = {"n": 4, "edges": [[0, 1], [1, 2], [2, 3]]}
TOPOLOGY_KEYS = ["n", "edges", "adjacency", "directed", "weights", "name", "radius", "k",
                 "seed", "dim", "rows", "cols", "colour"]

_scalars = st.one_of(
    st.sampled_from([0, 1, 2, 3, 4, 5, 7, -1, 10**5, 10**12, 2**63 - 1, 10**30]),
    st.sampled_from([0.0, -0.0, 0.2, 1.0, 2.9, -1.5, 1e-300, 1e308, -1e308,
                     math.inf, -math.inf, math.nan]),
    st.sampled_from(["", "ring", "path", "figure3", "complete", "random_geometric",
                     "periodic", "individual", "self_triggered", "dfj", "continuous",
                     "diamond", "line",
                     "false", "true", "4", "nan", "../../x", "/abs", "a\nb", "x" * 200]),
    st.booleans(),
)


def _nested(depth):
    """A list nested ``depth`` deep (around the nesting limit of optform._limits)."""
    value: object = []
    for _ in range(depth):
        value = [value]
    return value


_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=6),
                            st.dictionaries(st.sampled_from(["a", "n", "low", "high", "kind",
                                                             "model", "name"]), inner,
                                            max_size=3)),
    max_leaves=12,
) | st.sampled_from([_nested(10), _nested(63), _nested(65), _nested(300)]) \
  | st.lists(st.lists(st.sampled_from([0, 1, 2, 3, 4, -1, 0.5]), min_size=2, max_size=2),
             max_size=8)


#: values that a valid document could hold at many keys (so that the fuzz also reaches
#: the code behind the checks: runs, margins, every communication model)
_plausible = st.one_of(
    st.sampled_from([2, 3, 4, 5, 6, 8, 0.05, 0.1, 0.3, 0.5, 1.0, 2.0, 5.0, True, False]),
    st.sampled_from(["ring", "path", "star", "complete", "grid", "figure3", "periodic",
                     "individual", "continuous", "self_triggered", "dfj", "hub", "paper",
                     "displacement", "transformed", "weighted", "line", "diamond",
                     "stationary", "circle", "sawtooth", "reference", "compiled"]),
    st.lists(st.sampled_from([0.0, 1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.4]), min_size=4,
             max_size=4),
    st.sampled_from([[[0, 1], [1, 2], [2, 3]], [[0, 1], [1, 2], [2, 3], [3, 0]],
                     [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]]]),
)
_any = st.one_of(_plausible, _values)


def _set(doc: dict, path: tuple, value) -> None:
    node = doc
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[path[-1]] = value


# ---------------------------------------------------------------- TOML writing
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON's escapes are TOML's)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml(doc: dict) -> str:
    """Top-level values as ``key = value`` lines, tables as ``[table]`` sections (their
    sub-tables inline)."""
    lines, tables = [], []
    for k, v in doc.items():
        (tables if isinstance(v, dict) else lines).append((k, v))
    out = [f"{k} = {_toml_value(v)}" for k, v in lines]
    for k, v in tables:
        out.append(f"[{k}]")
        out += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(out) + "\n"


def _splice(text: str, data) -> str:
    """Cut the text, or insert a fragment, at a position drawn by hypothesis."""
    kind = data.draw(st.sampled_from(["none", "none", "none", "cut", "insert"]))
    if kind == "none" or not text:
        return text
    at = data.draw(st.integers(0, len(text)))
    if kind == "cut":
        return text[:at]
    fragment = data.draw(st.sampled_from(["[", "{", "]", '"', "'''", "=", "\n[x]\n", "\x00",
                                          "#", "1" * 30, "[" * 70, "\ufeff", "\\"]))
    return text[:at] + fragment + text[at:]


# ---------------------------------------------------------------- running one document
@pytest.fixture(scope="module")
def warm():
    """Compile (or load from the cache) the engine's loops before anything is timed."""
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "s.toml"
        for model in ({"model": "periodic", "period": 0.2},
                      {"model": "self_triggered", "rule": "dfj"},
                      {"model": "individual", "periods": [0.1, 0.2, 0.3, 0.4]},
                      {"model": "continuous"}):
            f.write_text(_toml(dict(BASE_SCENARIO, communication=model)))
            assert _run(["run", str(f), "--out", str(Path(d) / "o"), "--no-plot"],
                        Path(d))[0] == 0
    return True


#: exit codes seen per kind of document (printed by the last test: how many documents
#: were accepted, refused, ...)
OUTCOMES: dict = {"s.toml": {}, "t.json": {}}


def _snapshot(root: Path, out: Path) -> set:
    return {(str(p), p.stat().st_size if p.is_file() else -1) for p in root.rglob("*")
            if not p.is_relative_to(out)}


def _run(argv, cwd: Path) -> tuple[int, float, str]:
    """Run one command in ``cwd``; (exit code, seconds, stderr)."""
    here = os.getcwd()
    err, out = io.StringIO(), io.StringIO()
    os.chdir(cwd)
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(argv)
    finally:
        os.chdir(here)
    return rc, time.perf_counter() - t0, err.getvalue()


def _check(argv_of, text: str, name: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        f = root / name
        f.write_text(text, encoding="utf-8", errors="surrogatepass")
        out = root / "out"
        before = _snapshot(root, out)
        rc, seconds, err = _run(argv_of(f, out), root)
        OUTCOMES[name][rc] = OUTCOMES[name].get(rc, 0) + 1
        assert rc in ALLOWED, (rc, err, text[:500])
        assert "internal error" not in err and "Traceback" not in err, err
        assert _snapshot(root, out) == before, "wrote outside --out"
        assert seconds < FUZZ_TIME_BOUND, (seconds, text[:500])


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_scenario_toml(warm, data):
    doc = json.loads(json.dumps(dict(BASE_SCENARIO, **data.draw(st.sampled_from(VARIANTS)))))
    for _ in range(data.draw(st.sampled_from([0, 0, 1, 1, 2, 3]))):
        _set(doc, data.draw(st.sampled_from(SCENARIO_PATHS)), data.draw(_any))
    try:
        text = _toml(doc)
    except TypeError:  # pragma: no cover - the strategies give TOML-writable values
        return
    text = _splice(text, data)
    _check(lambda f, out: ["run", str(f), "--out", str(out), "--no-plot"], text, "s.toml")


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_topology_json(warm, data):
    doc = json.loads(json.dumps(BASE_TOPOLOGY))
    if data.draw(st.booleans()):
        doc = {"name": data.draw(st.sampled_from(["ring", "path", "star", "complete", "grid",
                                                  "random_geometric", "k_nearest",
                                                  "figure3", "hexagon"])), "n": 5}
    for _ in range(data.draw(st.sampled_from([0, 0, 1, 1, 2, 3]))):
        doc[data.draw(st.sampled_from(TOPOLOGY_KEYS))] = data.draw(_any)
    text = json.dumps(doc, allow_nan=True)  # NaN/Infinity as Python writes them
    text = _splice(text, data)
    _check(lambda f, out: ["margins", str(f), "--out", str(out), "--no-plot"], text,
           "t.json")


def test_fuzz_outcomes_are_varied():
    """The fuzz reaches both sides: valid documents that run (0) and refused ones (2),
    ``FUZZ_EXAMPLES`` of each kind (run after the two fuzz tests)."""
    if not all(OUTCOMES.values()):
        pytest.skip("counts the documents of the two fuzz tests: run it after them")
    print("fuzz exit codes:", OUTCOMES)
    for kind, seen in OUTCOMES.items():
        assert sum(seen.values()) >= FUZZ_EXAMPLES, (kind, seen)
        assert seen.get(0, 0) >= 10 and seen.get(2, 0) >= 10, (kind, seen)
