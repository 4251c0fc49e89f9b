"""Topology construction is strict (issue 14 item 1): the constructors, the generators,
tables (a scenario's [topology], a JSON object) and topology files refuse every malformed
input with an optform error that names the argument or key; nothing is reshaped or
truncated."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp

from optform.errors import (
    GraphError,
    InvalidParameterError,
    NonFiniteError,
    OptformError,
    ScenarioError,
    ShapeMismatchError,
    UnknownNameError,
)
from optform.graphs import (
    Topology,
    grid,
    k_nearest,
    load_topology,
    named,
    random_geometric,
    topology_from_dict,
)

NAN = float("nan")


# ------------------------------------------------------------------ constructors
@pytest.mark.parametrize("call, exc, names", [
    (lambda: Topology.from_edges(4, [(0, 1, 2, 3)]), GraphError, "edges[0]=(0, 1, 2, 3)"),
    (lambda: Topology.from_edges(4, [[0, 1, 2, 3], [1, 2, 3, 0]]), GraphError, "edges[0]"),
    (lambda: Topology.from_edges(4, [(0, 1, 2)]), GraphError, "edges[0]"),
    (lambda: Topology.from_edges(4, np.array([[0, 1, 2], [1, 2, 3]])), GraphError,
     "edges has shape (2, 3)"),
    (lambda: Topology.from_edges(4, [[0.5, 1.9], [1, 2]]), GraphError, "edges[0]=[0.5, 1.9]"),
    (lambda: Topology.from_edges(4, [(0, NAN)]), GraphError, "edges[0]"),
    (lambda: Topology.from_edges(4, np.array([[0.0, NAN]])), GraphError, "edges[0]"),
    (lambda: Topology.from_edges(4, [(0, 4)]), GraphError, "edges[0]=(0, 4)"),
    (lambda: Topology.from_edges(4, [(-1, 2)]), GraphError, "edges[0]=(-1, 2)"),
    (lambda: Topology.from_edges(4, [("0", "1")]), GraphError, "edges[0][0]='0'"),
    (lambda: Topology.from_edges(4, [(True, 1)]), GraphError, "edges[0][0]=True"),
    (lambda: Topology.from_edges(4, 5), GraphError, "edges=5"),
    (lambda: Topology.from_edges(4, "01"), GraphError, "edges='01'"),
    (lambda: Topology.from_edges(4, [(1, 1)]), GraphError, "self loop"),
    (lambda: Topology.from_edges(4, [(0, 1), (1, 0)]), GraphError, "listed twice"),
    (lambda: Topology.from_edges(3.7, [(0, 1)]), InvalidParameterError, "n=3.7"),
    (lambda: Topology.from_edges(4.0, [(0, 1)]), InvalidParameterError, "n=4.0"),
    (lambda: Topology.from_edges(True, [(0, 1)]), InvalidParameterError, "n=True"),
    (lambda: Topology.from_edges(0, []), InvalidParameterError, "n=0"),
    (lambda: Topology.from_edges(4, [(0, 1)], directed="false"), InvalidParameterError,
     "directed='false'"),
    (lambda: Topology.from_edges(4, [(0, 1)], weights=[-1.0]), GraphError, "weights[0]=-1.0"),
    (lambda: Topology.from_edges(4, [(0, 1)], weights=["2"]), GraphError, "weights[0]='2'"),
    (lambda: Topology.from_edges(4, [(0, 1)], weights=[NAN]), GraphError, "weights"),
    (lambda: Topology.from_edges(4, [(0, 1)], weights=[1.0, 2.0]), GraphError,
     "weights has length 2"),
    (lambda: Topology.from_edges(4, [(0, 1)], name=5), InvalidParameterError, "name=5"),
    (lambda: Topology.from_adjacency([[0, 1, 0], [1, 0, 1]]), ShapeMismatchError,
     "adjacency (list) has shape (2, 3)"),
    (lambda: Topology.from_adjacency(sp.csr_array(np.ones((2, 3)))), ShapeMismatchError,
     "adjacency"),
    (lambda: Topology.from_adjacency([[0, 1], [1]]), ShapeMismatchError,
     "adjacency (list) is not a rectangular array"),
    (lambda: Topology.from_adjacency([[0, "1"], ["1", 0]]), GraphError, "non-numeric"),
    (lambda: Topology.from_adjacency([[0, NAN], [NAN, 0]]), NonFiniteError, "adjacency[0, 1]"),
    (lambda: Topology.from_adjacency([[0, -1], [-1, 0]]), GraphError, "negative weight"),
    (lambda: Topology.from_adjacency([[1, 1], [1, 0]]), GraphError, "self loop"),
    (lambda: Topology.from_adjacency([[0, 1], [0, 0]], directed="no"), InvalidParameterError,
     "directed='no'"),
    (lambda: Topology.from_adjacency("ring"), GraphError, "adjacency='ring'"),
    (lambda: Topology.from_adjacency(np.zeros((0, 0))), ShapeMismatchError, "adjacency"),
    (lambda: Topology(sp.csr_array(np.zeros((2, 2))), directed="yes"), InvalidParameterError,
     "directed='yes'"),
])
def test_constructors_refuse_malformed_input(call, exc, names):
    with pytest.raises(exc) as info:
        call()
    assert names in str(info.value), str(info.value)


def test_whole_float_edges_are_read_exactly():
    a = Topology.from_edges(4, np.array([[0.0, 1.0], [1.0, 2.0]]))
    b = Topology.from_edges(4, [(0, 1), (1, 2)])
    assert (a.adjacency == b.adjacency).all()
    assert Topology.from_edges(3, []).edges.shape == (0, 2)
    assert Topology.from_adjacency(np.array([[False, True], [True, False]])).n == 2


# ------------------------------------------------------------------ generators
@pytest.mark.parametrize("call, exc, names", [
    (lambda: named("ring", 3.7), InvalidParameterError, "n=3.7"),
    (lambda: named("ring", "4"), InvalidParameterError, "n='4'"),
    (lambda: named("ring", 2), InvalidParameterError, "n=2"),
    (lambda: named("ring", 4, radius=1.0), InvalidParameterError,
     "radius is not a parameter of topology 'ring'"),
    (lambda: named("rgg", 10, rng=-1), InvalidParameterError, "rng=-1"),
    (lambda: named("rgg", 10, radius="0.5"), InvalidParameterError, "radius='0.5'"),
    (lambda: named("knn", 5, k=2.5), InvalidParameterError, "k=2.5"),
    (lambda: named("knn", 5, k=5), InvalidParameterError, "k=5"),
    (lambda: named("hypercube", 4), UnknownNameError, "name='hypercube' is not known"),
    (lambda: named(["ring"], 4), UnknownNameError, "name=['ring'] is not known"),
    (lambda: named("figure3", 4), InvalidParameterError, "n=4"),
    (lambda: named("path"), InvalidParameterError, "n=None"),
    (lambda: random_geometric(10, dim=2.5), InvalidParameterError, "dim=2.5"),
    (lambda: random_geometric(10, connected="yes"), InvalidParameterError, "connected='yes'"),
    (lambda: random_geometric(10, max_tries=0), InvalidParameterError, "max_tries=0"),
    (lambda: k_nearest(4, 2, points=[[0, 0], [1, 1]]), InvalidParameterError, "points has 2 rows"),
    (lambda: grid(2.5), InvalidParameterError, "rows=2.5"),
    (lambda: grid(2, 0), InvalidParameterError, "cols=0"),
])
def test_generators_check_their_arguments(call, exc, names):
    with pytest.raises(exc) as info:
        call()
    assert names in str(info.value), str(info.value)


# ------------------------------------------------------------------ tables
@pytest.mark.parametrize("spec, exc, names", [
    ("ring", ScenarioError, "topology='ring' is invalid: expected a table"),
    ({"name": "ring", "n": 3.7}, ScenarioError, "topology.n=3.7"),
    ({"name": "ring", "n": "four"}, ScenarioError, "topology.n='four'"),
    ({"name": "ring", "n": 4, "directed": False}, ScenarioError, "topology.directed"),
    ({"n": 4, "edges": 5}, GraphError, "topology.edges=5"),
    ({"n": 4, "edges": [[0.5, 1.9]]}, GraphError, "topology.edges[0]=[0.5, 1.9]"),
    ({"n": 4, "edges": [[0, 1]], "directed": "false"}, ScenarioError,
     "topology.directed='false'"),
    ({"n": 4, "edges": [[0, 1]], "radius": 1.0}, ScenarioError,
     "topology.radius is not a known key"),
    ({"edges": [[0, 1]]}, ScenarioError, "topology.n is missing"),
    ({"n": 4, "edges": [[0, 1]], "adjacency": [[0]]}, ScenarioError, "both edges and adjacency"),
    ({"adjacency": [[0, 1], [1, 0]], "n": 3}, ScenarioError, "topology.n=3 disagrees"),
    ({"adjacency": [[0, 1], [1]]}, ShapeMismatchError, "topology.adjacency"),
    ({"name": "rgg", "n": 10, "seed": -1}, ScenarioError, "topology.seed=-1"),
    ({"name": "rgg", "n": 10, "seed": 2.5}, ScenarioError, "topology.seed=2.5"),
    ({"name": "path", "n": 4, "seed": 1}, ScenarioError, "topology.seed is not a parameter"),
    ({"name": "figure9"}, UnknownNameError, "topology.name='figure9'"),
    ({}, ScenarioError, "topology needs name"),
    ({"n": 4, "edges": [[0, 1]], "name": "a/b"}, ScenarioError, "topology.name='a/b'"),
])
def test_tables_refuse_malformed_values(spec, exc, names):
    with pytest.raises(exc) as info:
        topology_from_dict(spec)
    assert names in str(info.value), str(info.value)


def test_tables_build_the_same_graphs_as_the_constructors():
    assert (topology_from_dict({"name": "cycle", "n": 5}).adjacency == named("ring", 5).adjacency
            ).all()
    g = topology_from_dict({"n": 3, "edges": [[0, 1], [1, 2]], "directed": True,
                            "weights": [2, 3]})
    assert g.directed and g.adjacency.tolist() == [[0, 2, 0], [0, 0, 3], [0, 0, 0]]
    a = topology_from_dict({"name": "rgg", "n": 12}, seed=4)
    b = topology_from_dict({"name": "rgg", "n": 12, "seed": 4})
    assert (a.adjacency == b.adjacency).all()


# ------------------------------------------------------------------ files
def _write(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


@pytest.mark.parametrize("name, data, names", [
    ("bin.json", b"\x00\xff\xfe\x89PNG", "not a text file"),
    ("bad.json", '{"n": 3, "edges": [[0, 1],', "not valid JSON"),
    ("empty.json", "", "not valid JSON"),
    ("list.json", "[[0, 1], [1, 0]]", "expected a JSON object"),
    ("keys.json", '{"vertices": 3}', "vertices"),
    ("directed.json", '{"n": 4, "edges": [[0, 1], [1, 2], [2, 3]], "directed": "false"}',
     "directed='false'"),
    ("n.json", '{"n": 3.5, "edges": [[0, 1]]}', "n=3.5"),
    ("pairs.json", '{"n": 4, "edges": [[0, 1, 2, 3], [1, 2, 3, 0]]}', "edges[0]=[0, 1, 2, 3]"),
    ("nan.json", '{"n": 4, "edges": [[0, NaN]]}', "bare constant NaN, which is not JSON"),
    ("ragged.csv", "0,1\n1\n", "line 2 has 1 entries but line 1 has 2"),
    ("text.csv", "0,1\n1,x\n", "line 2, column 3 (entry 2): not a number"),
    ("empty.csv", "# nothing\n", "the file is empty"),
    ("bin.csv", b"\x00\xff\xfe", "not a text file"),
    ("square.csv", "0 1 0\n1 0 1\n", "has shape (2, 3)"),
    ("bin.npy", b"\x00\xff\xfe\x89PNG", "not a numpy .npy file"),
])
def test_malformed_files_name_the_file(tmp_path, name, data, names):
    p = _write(tmp_path, name, data)
    with pytest.raises(OptformError) as info:
        load_topology(p)
    message = str(info.value)
    assert str(p) in message and names in message, message


def test_npy_files_refuse_pickles_and_archives(tmp_path):
    obj = tmp_path / "obj.npy"
    np.save(obj, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(GraphError, match=r"obj.npy: the array has dtype \|O: expected real "
                       "numbers"):  # refused from the header: the pickle is never loaded
        load_topology(obj)
    ragged = tmp_path / "vec.npy"
    np.save(ragged, np.arange(3.0))
    with pytest.raises(GraphError, match=r"vec.npy: the array has shape \(3,\): expected a "
                       r"square \(N, N\)"):
        load_topology(ragged)


def test_folders_and_missing_files(tmp_path):
    with pytest.raises(GraphError, match="is a folder"):
        load_topology(tmp_path)
    with pytest.raises(GraphError, match="does not exist"):
        load_topology(tmp_path / "nope.json")


def test_good_files_of_every_format_agree(tmp_path):
    ring = named("ring", 5)
    js = _write(tmp_path, "r.json", json.dumps({"n": 5, "edges": ring.edges.tolist()}))
    gen = _write(tmp_path, "g.json", json.dumps({"name": "ring", "n": 5}))
    csv = _write(tmp_path, "r.csv", "\n".join(",".join(f"{v:g}" for v in row)
                                              for row in ring.adjacency))
    txt = _write(tmp_path, "r.txt", "# ring of 5\n" + "\n".join(" ".join(f"{v:g}" for v in row)
                                                                for row in ring.adjacency))
    npy = tmp_path / "r.npy"
    np.save(npy, ring.adjacency)
    for f in (js, gen, csv, txt, npy):
        g = load_topology(f)
        assert (g.adjacency == ring.adjacency).all() and not g.directed, f
    assert load_topology(js).name == "r"
