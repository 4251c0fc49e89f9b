"""Last-surfacing times and knowledge under individual periods ([P] eqs 1-2, Fig 2)."""

from fractions import Fraction

import numpy as np
import pytest

from optform.comm import (
    CommonPeriod,
    IndividualPeriods,
    as_ticks,
    knowledge_times,
    last_surfacing_time,
    paper_known_time,
)
from optform.errors import InvalidParameterError, ShapeMismatchError


def test_paper_eqs_1_2_always_give_zero():
    t = np.linspace(0, 50, 501)
    np.testing.assert_array_equal(paper_known_time(t, 3.0), 0.0)


def test_last_surfacing_time_brute_force():
    rng = np.random.default_rng(1)
    for _ in range(200):
        per, off = rng.integers(1, 9), rng.integers(0, 5)
        s = rng.integers(0, 60)
        times = [off + k * per for k in range(100) if off + k * per <= s]
        expected = max(times) if times else -np.inf
        assert last_surfacing_time(int(s), int(per), int(off)) == expected
        assert last_surfacing_time(float(s), float(per), float(off)) == expected


def test_fig2_knowledge_and_the_printed_periods():
    stated = knowledge_times(9, [3, 4, 5])
    np.testing.assert_array_equal(stated[0], [9, 8, 5])  # what periods (3, 4, 5) give
    swapped = knowledge_times(9, [4, 3, 5])
    np.testing.assert_array_equal(swapped[0, 1:], [6, 5])  # the printed V2(6), V3(5)


def test_exact_rational_knowledge():
    # with floats, 0.3 * floor(0.9 / 0.3) can land one period early
    k = knowledge_times(Fraction(9, 10), [0.3, 0.45])
    assert k[0, 0] == pytest.approx(0.9) and k[1, 1] == pytest.approx(0.9)


def test_as_ticks():
    ticks, unit = as_ticks([0.3, 0.45, 0.0, 0.15])
    assert unit == pytest.approx(0.15)
    np.testing.assert_array_equal(ticks, [2, 3, 0, 1])
    assert as_ticks([1.0, np.sqrt(2)]) is None


def test_timetable_matches_brute_force():
    m = IndividualPeriods((0.3, 0.5, 0.7), (0.0, 0.1, 0.25))
    times, veh = m.fixed_schedule(3, 3.0)
    for i, (p, o) in enumerate(zip(m.periods, m.offsets, strict=True)):
        mine = times[veh == i]
        ref = sorted({0.0} | {o + k * p for k in range(20) if 0 < o + k * p <= 3.0 + 1e-12})
        np.testing.assert_allclose(mine, ref, atol=1e-12)
    assert np.all(np.diff(times) >= 0)


@pytest.mark.parametrize("kwargs,exc,match", [
    ({"periods": (1.0, -0.5)}, InvalidParameterError, r"periods\[1\]"),
    ({"periods": (1.0, 0.5), "offsets": (0.0,)}, ShapeMismatchError, "offsets has length 1"),
    ({"periods": (1.0, 0.5), "offsets": (0.0, -1.0)}, InvalidParameterError, r"offsets\[1\]"),
])
def test_bad_periods(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        IndividualPeriods(**kwargs)


def test_bad_common_period():
    with pytest.raises(InvalidParameterError, match="period=-0.3"):
        CommonPeriod(-0.3)
    with pytest.raises(InvalidParameterError, match="period=0"):
        CommonPeriod(0)
