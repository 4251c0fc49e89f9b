"""``optform demo``: the fronts of [P] Fig 16 and two uneven-activity classes, the
headline, its files, its JSON and a table a control researcher reads at a glance."""

import json
import math

import pytest

from optform.analysis import ScheduleComparison, pareto_front

demo = pytest.importorskip("studies._demo")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return out, demo.main(out, quick=True, as_json=True)


def _comparisons(numbers) -> dict:
    return {name: ScheduleComparison.load(c["comparison_file"])
            for name, c in numbers["classes"].items()}


def test_files_and_the_json(quick):
    out, numbers = quick
    for name in ("demo.png", "demo.json", "demo_fig16.gif", "demo_fronts.png"):
        assert (out / name).is_file(), name

    def refuse(name):
        raise AssertionError(f"{name} in the demo's JSON")

    doc = json.loads((out / "demo.json").read_text(), parse_constant=refuse)
    assert list(doc["classes"]) == list(demo.CLASSES)
    assert doc["information_model"]["name"] == demo.INFORMATION_MODEL
    assert "turns" in doc["information_model"]["text"]
    assert set(doc["headline"]) == {"rule", "listening", "verdict", "saving_median",
                                    "saving_range"}
    assert doc["fronts"] == doc["classes"][demo.HEADLINE_CLASS]["fronts"]
    assert doc["tracking"]["limits_respected"] is True


def test_the_headline_follows_from_the_stored_rows(quick):
    _, numbers = quick
    cmps = _comparisons(numbers)
    cmp = cmps[demo.HEADLINE_CLASS]
    head = numbers["headline"]
    assert head == json.loads(json.dumps(cmp.headline()))
    assert head["listening"] is False and head["verdict"] == "CERTIFIED"
    lo, hi = head["saving_range"]
    assert lo <= head["saving_median"] <= hi
    # the best certified rule without listening: no other such family saves more
    for s in cmp.savings():
        if (s["kind"] == "rule" and s["listening"] is False and s["front"] == "certified"
                and s["against"] == "best schedule" and s["median"] is not None):
            assert s["median"] <= head["saving_median"]
    rows = {r.family: r for r in cmp.rule_rows()}
    assert rows[head["rule"]].listening is False
    # the text states the numbers and whether the 2x target is met
    assert f"{head['saving_median']:.2f}x" in numbers["headline_text"]
    assert ("is met" in numbers["headline_text"]) == (head["saving_median"] >= 2.0)


def test_every_front_in_the_json_is_a_pareto_front_of_certified_points(quick):
    _, numbers = quick
    for name, cmp in _comparisons(numbers).items():
        fronts = numbers["classes"][name]["fronts"]
        for fam, entry in fronts.items():
            for which in ("all", "certified"):
                if which not in entry:
                    continue
                f = entry[which]
                pool = [r for r in (cmp.schedule_rows() if fam == "best schedule" else
                                    [r for r in cmp.rows if r.family == fam])
                        if r.on_front and (which == "all" or r.verdict == "CERTIFIED")]
                keep = pareto_front([(r.surfacings, r.error) for r in pool])
                assert f["labels"] == [pool[k].label for k in keep], (name, fam, which)
                assert all(cmp.row(lab).verdict == "CERTIFIED" for lab in f["labels"]
                           if which == "certified")
        for r in cmp.rule_rows():
            assert r.verdict_source == "certify_trigger"
        for r in cmp.schedule_rows():
            assert r.verdict_source.startswith("schedule fact") and r.phases == 8


def test_the_unicycles_chase_the_design_point_of_the_headline_rule(quick):
    _, numbers = quick
    cmp = _comparisons(numbers)[demo.HEADLINE_CLASS]
    point = demo.design_point(cmp, numbers["headline"]["rule"])
    assert numbers["tracking"]["references"] == point.label
    front = cmp.front(numbers["headline"]["rule"], certified=True)
    level = cmp.levels["1 % R"]
    assert abs(math.log(point.error / level)) == min(abs(math.log(e / level))
                                                      for e in front.errors)


def test_the_table_says_its_units_and_explains_every_abbreviation(quick):
    _, numbers = quick
    cmps = _comparisons(numbers)
    text = demo.savings_table(cmps)
    head = next(line for line in text.splitlines() if line.startswith("class / rule"))
    assert "(m)" in head and "at 1 cm" in head and "at 2 cm" in head and "at 10 cm" in head
    legend = text.split("legend:")[1]
    for word in ("listens =", "common e range", "median", "below", "at <level>",
                 "/oracle", "R = 2 m"):
        assert word in legend, word
    assert "information model (every class): held velocity, every scheme surfaces" in text
    assert "holds still 25 s after each 15 s leg: turns at 15 s" in text
    for name in demo.CLASSES:
        assert name in text
    ft = demo.front_table(cmps[demo.HEADLINE_CLASS], numbers["headline"])
    assert "error e (m)" in ft and "longest dive (s)" in ft and "longest dive:" in ft


def test_the_classes_differ_where_their_activity_does(quick):
    _, numbers = quick
    cmps = _comparisons(numbers)
    fig16, displaced, dwell = (cmps[c] for c in demo.CLASSES)
    assert displaced.rule_rows()[0].initial_error == pytest.approx(demo.RADIUS)
    assert dwell.scenario["path"] == "Waypoints" and dwell.scenario["breaks"] == [15.0]
    assert fig16.scenario["breaks"] == [15.0, 30.0]
