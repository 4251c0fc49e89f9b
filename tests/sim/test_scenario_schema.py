"""Scenario files are read strictly (issue 14 item 1): every bad value of the issue, and
more, is refused with a ScenarioError whose message names the file, the key, the value and
what was expected; nothing is truncated, reshaped or read as true by accident."""

from __future__ import annotations

import re
import textwrap

import numpy as np
import pytest

import optform
from optform.errors import ScenarioError

GOOD = textwrap.dedent("""\
    name = "good"
    horizon = 4.0
    gain = 0.5
    samples = 41
    seed = 3

    [topology]
    n = 4
    edges = [[0, 1], [1, 2], [2, 3]]

    [formation]
    offsets = [0, 1, 2, 3]
    pinning = 1.0

    [initial]
    positions = [3, 1, 0, 2]

    [communication]
    model = "periodic"
    period = 0.2
""")


def _load(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return optform.load_scenario(p)


def test_the_template_is_valid(tmp_path):
    sc = _load(tmp_path, GOOD)
    assert sc.samples == 41 and sc.seed == 3 and sc.topology.n == 4
    assert sc.topology.edges.tolist() == [[0, 1], [1, 2], [2, 3]]


def _swap(old, new):
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


# (text of the file, the key path and value the message must name)
BAD = {
    # integers must be integers
    "samples float": (_swap("samples = 41", "samples = 2.9"), "samples=2.9"),
    "samples integral float": (_swap("samples = 41", "samples = 41.0"), "samples=41.0"),
    "samples string": (_swap("samples = 41", 'samples = "many"'), "samples='many'"),
    "samples too few": (_swap("samples = 41", "samples = 1"), "samples=1"),
    "seed negative": (_swap("seed = 3", "seed = -1"), "seed=-1"),
    "seed float": (_swap("seed = 3", "seed = 1.5"), "seed=1.5"),
    "n float": (_swap("\nn = 4\n", "\nn = 3.7\n"), "topology.n=3.7"),
    "n string": (_swap("\nn = 4\n", '\nn = "four"\n'), "topology.n='four'"),
    # booleans must be booleans
    "directed string": (_swap("\nn = 4\n", '\nn = 4\ndirected = "false"\n'), "topology.directed='false'"),
    "directed int": (_swap("\nn = 4\n", "\nn = 4\ndirected = 0\n"), "topology.directed=0"),
    "extrapolate string": (_swap("period = 0.2", 'period = 0.2\nextrapolate = "false"'),
                           "communication.extrapolate='false'"),
    "at_path_breaks string": (_swap('model = "periodic"\nperiod = 0.2',
                                    'model = "self_triggered"\nrule = "dfj"\n'
                                    'at_path_breaks = "no"'),
                              "communication.at_path_breaks='no'"),
    # edges exactly (k, 2) integer pairs in range
    "edges fractional": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0.5, 1.9], [1, 2]]"),
                         "topology.edges[0]=[0.5, 1.9]"),
    "edges four columns": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0, 1, 2, 3], [1, 2, 3, 0]]"),
                           "topology.edges[0]=[0, 1, 2, 3]"),
    "edges three columns": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0, 1, 2], [1, 2, 3]]"),
                            "topology.edges[0]=[0, 1, 2]"),
    "edges flat": (_swap("[[0, 1], [1, 2], [2, 3]]", "[0, 1, 1, 2]"), "topology.edges[0]=0"),
    "edges nan": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0, 1], [nan, 2]]"),
                  "topology.edges[1]=[nan, 2.0]"),
    "edges out of range": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0, 1], [1, 9]]"),
                           "topology.edges[1]=(1, 9)"),
    "edges bool": (_swap("[[0, 1], [1, 2], [2, 3]]", "[[0, true]]"), "topology.edges[0][1]=True"),
    "edges scalar": (_swap("[[0, 1], [1, 2], [2, 3]]", "5"), "topology.edges=5"),
    "edges without n": (_swap("\nn = 4\n", "\n"), "topology.n is missing"),
    "weights string": (_swap("\nn = 4\n", '\nn = 4\nweights = ["a", 1, 1]\n'),
                       "topology.weights[0]='a'"),
    "weights negative": (_swap("\nn = 4\n", "\nn = 4\nweights = [1, -2, 1]\n"), "weights[1]=-2.0"),
    # wrong TOML types
    "topology string": ('topology = "ring"\n' + GOOD.split("[topology]")[0]
                        + "[formation]" + GOOD.split("[formation]")[1],
                        "topology='ring' is invalid: expected a table"),
    "adjacency ragged": (_swap("n = 4\nedges = [[0, 1], [1, 2], [2, 3]]",
                               "adjacency = [[0, 1, 0, 0], [1, 0], [0, 1, 0, 1], [0, 0, 1, 0]]"),
                         "topology.adjacency"),
    "adjacency not square": (_swap("n = 4\nedges = [[0, 1], [1, 2], [2, 3]]",
                                   "adjacency = [[0, 1, 0], [1, 0, 1]]"),
                             "topology.adjacency (list) has shape (2, 3)"),
    "generator parameter": (_swap("n = 4\nedges = [[0, 1], [1, 2], [2, 3]]",
                                  'name = "ring"\nn = 4\nradius = 1.0'),
                            "topology.radius is not a parameter of topology 'ring'"),
    "generator seed": (_swap("n = 4\nedges = [[0, 1], [1, 2], [2, 3]]",
                             'name = "ring"\nn = 4\nseed = 1'), "topology.seed"),
    "generator name": (_swap("n = 4\nedges = [[0, 1], [1, 2], [2, 3]]", 'name = 4\nn = 4'),
                       "topology.name=4"),
    # names are safe file names
    "name int": (_swap('name = "good"', "name = 5"), "name=5"),
    "name empty": (_swap('name = "good"', 'name = ""'), "name=''"),
    "name parent": (_swap('name = "good"', 'name = "../../x"'), "name='../../x'"),
    "name absolute": (_swap('name = "good"', 'name = "/abs/path/x"'), "name='/abs/path/x'"),
    "name newline": (_swap('name = "good"', 'name = "a\\nb"'), "name='a\\nb'"),
    "name dots": (_swap('name = "good"', 'name = "a..b"'), "name='a..b'"),
    "name backslash": (_swap('name = "good"', 'name = "a\\\\b"'), "name="),
    # numbers are numbers
    "gain string": (_swap("gain = 0.5", 'gain = "0.5"'), "gain='0.5'"),
    "gain bool": (_swap("gain = 0.5", "gain = true"), "gain=True"),
    "horizon table": (_swap("horizon = 4.0", "horizon = {value = 4}"), "horizon="),
    "engine": (_swap("seed = 3", 'seed = 3\nengine = "fast"'), "engine='fast'"),
    # formation
    "offsets scalar": (_swap("offsets = [0, 1, 2, 3]", "offsets = 3"), "formation.offsets"),
    "offsets string": (_swap("offsets = [0, 1, 2, 3]", 'offsets = ["0", 1, 2, 3]'),
                       "formation.offsets[0]='0'"),
    "offsets bool": (_swap("offsets = [0, 1, 2, 3]", "offsets = [true, 1, 2, 3]"),
                     "formation.offsets[0]=True"),
    "pinning string": (_swap("pinning = 1.0", 'pinning = "1"'), "formation.pinning='1'"),
    "law int": (_swap("pinning = 1.0", "pinning = 1.0\nlaw = 5"), "formation.law=5"),
    "law unknown": (_swap("pinning = 1.0", 'pinning = 1.0\nlaw = "magic"'),
                    "law='magic' is not known"),
    "shape unknown": (_swap("offsets = [0, 1, 2, 3]", 'shape = "star"'),
                      "formation.shape='star' is not known"),
    "shape parameter": (_swap("offsets = [0, 1, 2, 3]", 'shape = "diamond"\nspacing = 1.0'),
                        "formation.spacing is not a parameter of formation shape 'diamond'"),
    "shape value": (_swap("offsets = [0, 1, 2, 3]", 'shape = "polygon"\nradius = "2"'),
                    "formation.radius='2'"),
    "offsets and shape": (_swap("offsets = [0, 1, 2, 3]", 'offsets = [0, 1, 2, 3]\nshape = "line"'),
                          "formation gives both offsets and shape"),
    "unknown formation key": (_swap("pinning = 1.0", "pinning = 1.0\ncolour = 1"),
                              "formation.colour is not a known key"),
    "path kind": (_swap("pinning = 1.0", 'pinning = 1.0\n[formation.path]\nkind = "spiral"'),
                  "formation.path.kind='spiral' is not known"),
    "path value": (_swap("pinning = 1.0", 'pinning = 1.0\n[formation.path]\nkind = "stationary"\n'
                                          'point = ["a"]'), "formation.path.point[0]='a'"),
    "path not a table": (_swap("pinning = 1.0", 'pinning = 1.0\npath = 3'),
                         "formation.path=3 is invalid: expected a table"),
    # initial
    "positions string": (_swap("positions = [3, 1, 0, 2]", 'positions = [3, "1", 0, 2]'),
                         "initial.positions[1]='1'"),
    "random reversed": (_swap("positions = [3, 1, 0, 2]", "random = {low = 5, high = 1}"),
                        "initial.random has low=5.0 and high=1.0: expected low < high"),
    "random string": (_swap("positions = [3, 1, 0, 2]", 'random = {low = "a"}'),
                      "initial.random.low='a'"),
    "random not a table": (_swap("positions = [3, 1, 0, 2]", "random = 5"),
                           "initial.random=5 is invalid: expected a table"),
    "random unknown key": (_swap("positions = [3, 1, 0, 2]", "random = {lo = 1}"),
                           "initial.random.lo is not a known key"),
    "positions and random": (_swap("positions = [3, 1, 0, 2]",
                                   "positions = [3, 1, 0, 2]\nrandom = {low = 0}"),
                             "initial gives both positions and random"),
    # communication
    "model int": (_swap('model = "periodic"', "model = 5"), "communication.model=5"),
    "period string": (_swap("period = 0.2", 'period = "0.2"'), "communication.period='0.2'"),
    "rule unknown": (_swap('model = "periodic"\nperiod = 0.2',
                           'model = "self_triggered"\nrule = "dfjj"'), "rule='dfjj' is not known"),
    "rule parameter": (_swap('model = "periodic"\nperiod = 0.2',
                             'model = "self_triggered"\nrule = "hub"\nsigmaa = 0.3'),
                       "communication.sigmaa=0.3 is not a parameter of rule 'hub'"),
    "rule sigma string": (_swap('model = "periodic"\nperiod = 0.2',
                                'model = "self_triggered"\nrule = "dfj"\nsigma = "0.5"'),
                          "communication.sigma='0.5'"),
    "communication string": (_swap('[communication]\nmodel = "periodic"\nperiod = 0.2\n', "")
                             .replace('seed = 3', 'seed = 3\ncommunication = "periodic"'),
                             "communication='periodic' is invalid: expected a table"),
    # assignment and vehicles are checked when the file is read, not when the run starts
    "assignment key": (GOOD + '\n[assignment]\nmethd = "lp"\n',
                       "assignment.methd is not a parameter"),
    "assignment string": (_swap("seed = 3", 'seed = 3\nassignment = "lp"'),
                          "assignment='lp' is invalid: expected a table"),
    "vehicles controller": (GOOD + '\n[vehicles]\ncontroller = {kind = "pid"}\n',
                            "vehicles.controller.kind='pid' is not known"),
    "vehicles key": (GOOD + "\n[vehicles]\ns_maxx = 1.0\n", "vehicles.s_maxx is not a known key"),
    "vehicles value": (GOOD + '\n[vehicles]\nsubsteps = 1.5\n', "vehicles.substeps=1.5"),
    # structure
    "unknown top key": (_swap("gain = 0.5", "gain = 0.5\ngian = 1"), "gian is not a known key"),
    "missing formation": (GOOD.split("[formation]")[0] + "[initial]"
                          + GOOD.split("[initial]")[1], "the [formation] table is missing"),
}


@pytest.mark.parametrize("text, names", list(BAD.values()), ids=list(BAD))
def test_bad_values_are_refused_naming_the_file_and_the_key(tmp_path, text, names):
    with pytest.raises(ScenarioError) as info:
        _load(tmp_path, text, name="bad_case.toml")
    message = str(info.value)
    assert message.startswith(str(tmp_path / "bad_case.toml") + ": "), message
    assert names in message, message
    assert "\n" not in message.replace("\\n", "")


@pytest.mark.parametrize("data, match", [
    (b"\x00\xff\xfe\x89PNG\r\n\x1a\n", r"is not a text file: line 1, column 2 \(byte 1\) "
                                      "is not UTF-8"),
    (b'name = "x\n[topology\n', r"is not valid TOML"),
    (b"", r"the \[topology\] table is missing"),
])
def test_files_that_are_not_toml_scenarios(tmp_path, data, match):
    p = tmp_path / "f.toml"
    p.write_bytes(data)
    with pytest.raises(ScenarioError, match=match):
        optform.load_scenario(p)


def test_a_byte_order_mark_is_skipped(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert optform.load_scenario(p).name == "good"


def test_missing_files_and_folders(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        optform.load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="is a folder"):
        optform.load_scenario(tmp_path)


def test_from_dict_names_the_source_and_accepts_json_nulls():
    base = {"topology": {"name": "path", "n": 3}, "formation": {"offsets": [0, 1, 2]},
            "initial": {"positions": [2, 0, 1]}, "seed": None, "assignment": None,
            "vehicles": None}
    assert optform.Scenario.from_dict(base).seed is None
    with pytest.raises(ScenarioError, match=r"^case 7: samples=2\.5"):
        optform.Scenario.from_dict({**base, "samples": 2.5}, source="case 7")
    with pytest.raises(ScenarioError, match=r"^scenario: the document=\[1\] is invalid"):
        optform.Scenario.from_dict([1])


def test_whole_floats_in_edges_are_exact_and_accepted(tmp_path):
    sc = _load(tmp_path, _swap("[[0, 1], [1, 2], [2, 3]]", "[[0.0, 1.0], [1.0, 2.0], [2, 3]]"))
    assert sc.topology.edges.tolist() == [[0, 1], [1, 2], [2, 3]]


@pytest.mark.parametrize("extra", [
    '[formation.path]\nkind = "circle"\nradius = 2.0\nomega = 0.3',
    '[formation.path]\nkind = "ellipse"\na = 2.0\nb = 1.0\ncenter0 = [1.0, -1.0]',
    '[formation.path]\nkind = "sawtooth"\nspeed = 0.4\nleg = 5.0',
    '[formation.path]\nkind = "sine"\namplitude = 0.5',
    '[formation.path]\nkind = "moving_target"\ntimes = [0.0, 1.0, 3.0]\n'
    'points = [[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]]',
])
def test_paths_round_trip_through_to_dict(tmp_path, extra):
    text = _swap("offsets = [0, 1, 2, 3]\npinning = 1.0",
                 'shape = "diamond"\nradius = 1.5\n' + extra)
    text = text.replace("positions = [3, 1, 0, 2]", "random = {low = -2.0, high = 2.0}")
    sc = _load(tmp_path, text)
    again = optform.Scenario.from_dict(sc.to_dict())
    assert type(again.formation.path) is type(sc.formation.path)
    ts = np.linspace(0.0, 4.0, 9)
    np.testing.assert_array_equal(again.formation.path.center(ts), sc.formation.path.center(ts))
    np.testing.assert_array_equal(again.formation.path.velocity(ts),
                                  sc.formation.path.velocity(ts))
    np.testing.assert_array_equal(again.formation.offsets, sc.formation.offsets)
    np.testing.assert_array_equal(again.initial, sc.initial)


@pytest.mark.parametrize("rule", ["dfj", "dynamic_dfj", "zdrift", "hub", "relative", "paper",
                                  "corrected"])
def test_self_triggered_rules_round_trip(tmp_path, rule):
    sc = _load(tmp_path, _swap('model = "periodic"\nperiod = 0.2',
                               f'model = "self_triggered"\nrule = "{rule}"\ntau_max = 2.0'))
    assert sc.communication.rule_name == rule and sc.communication.clamp.tau_max == 2.0
    assert optform.Scenario.from_dict(sc.to_dict()).communication == sc.communication


def test_messages_quote_values_not_reprs_of_numpy():
    with pytest.raises(ScenarioError) as info:
        optform.Scenario.from_dict({"topology": {"n": 4, "edges": [[0.5, 1.9]]},
                                    "formation": {"offsets": [0, 1, 2, 3]},
                                    "initial": {"positions": [0, 1, 2, 3]}})
    assert not re.search(r"np\.(float|int)", str(info.value)), str(info.value)
