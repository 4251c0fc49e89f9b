"""certify_trigger's Monte Carlo on every executor gives the rows of the serial run
(the executors' ``map``; a regression: the sweep's case protocol was called with a
function and crashed with a TypeError)."""

import pytest

from optform.analysis import certify_trigger
from optform.graphs import named


def _rows(executor):
    cert = certify_trigger(named("path", 4), rule="dfj", executor=executor,
                           workers=None if executor == "serial" else 2,  # serial takes none
                           trials=4, horizon=5.0, lmi=False, search=False, rng=3)
    mc = cert.monte_carlo
    assert mc["executor"] == executor and mc["failed_runs"] == 0 and mc["runs"] == 4
    return cert, [(r["surfacings"], r["increases"], r["V_ratio"]) for r in mc["rows"]]


@pytest.mark.parametrize("executor", ["processes", pytest.param("dask", marks=pytest.mark.slow)])
def test_parallel_monte_carlo_equals_serial(executor):
    if executor == "dask":
        pytest.importorskip("distributed")
    serial, rows = _rows("serial")
    par, prows = _rows(executor)
    assert prows == rows and par.verdict == serial.verdict == "CERTIFIED"


def test_zeno_runs_are_reported_when_the_claim_has_no_minimum_interval():
    cert, _ = _rows("serial")
    zeno = cert.monte_carlo["zeno"]
    assert any("accumulation of events" in r for r in cert.reasons) == (zeno > 0)
