"""optform.sim.precompile: short copies of scenarios run in worker processes, only for
what no cache holds; a failure there is not an error (the scenario compiles later in
this process). optform precompile: the jobs cover every cached loop."""

import numpy as np

import optform
from optform import _jit
from optform.comm import DFJ, CommonPeriod, Continuous
from optform.graphs import named
from optform.sim import _precompile, loops_cached, precompile


def _sc(comm, horizon=5.0):
    return optform.Scenario(topology=named("ring", 4), formation=np.zeros(4),
                            initial=[3.0, -1.0, 2.0, 0.5], communication=comm, horizon=horizon)


def test_precompile_leaves_the_runs_unchanged():
    sc = _sc(DFJ())
    before = optform.simulate(sc, progress=False)  # compiled (or loaded) here: now cached
    assert loops_cached([sc]) and loops_cached()
    wall = precompile([sc, _sc(CommonPeriod(0.3))], workers=2, horizon=0.5)
    assert wall > 0
    after = optform.simulate(sc, progress=False)
    np.testing.assert_array_equal(before.events.time, after.events.time)
    assert precompile([]) >= 0.0


def test_only_what_no_cache_holds_is_run(monkeypatch):
    ran = []
    monkeypatch.setattr(_precompile, "run_in_workers", lambda fn, specs, w: ran.append(specs))
    cached = _sc(DFJ())
    optform.simulate(cached, progress=False)
    precompile([cached, _sc(Continuous())])  # a cached loop; a model with no loop
    assert ran == []
    monkeypatch.setattr(_precompile, "loops_cached", lambda scs: False)
    precompile([cached], horizon=0.5)
    assert len(ran) == 1 and ran[0][0]["horizon"] == 0.5 and ran[0][0]["samples"] == 11


def _boom(spec):
    raise RuntimeError("worker failed")


def test_a_failing_worker_is_not_an_error(monkeypatch):
    monkeypatch.setattr(_precompile, "short_run", _boom)  # fork: the children see it too
    monkeypatch.setattr(_precompile, "loops_cached", lambda scs: False)
    outcomes, wall, cpu = _precompile.run_in_workers(_precompile.short_run, [{}], 1)
    assert isinstance(outcomes[0], RuntimeError) and wall > 0 and cpu >= 0
    assert precompile([_sc(DFJ())], workers=1) > 0


def test_the_workers_do_not_repeat_the_notice(monkeypatch, capfd):
    said = _jit.silence_notice(False)
    try:
        outcomes, _, _ = _precompile.run_in_workers(_jit.compile_notice, [None], 1)
        assert outcomes == [False]  # the worker found it said already
        assert _jit.compile_notice(what="x", seconds=1.0) is True
        assert _jit.compile_notice(what="y", seconds=1.0) is False  # once per process
    finally:
        _jit.silence_notice(said)
    err = capfd.readouterr().err
    assert err.count("optform: numba compiles x") == 1 and "compiles y" not in err


def test_installation_jobs_cover_every_cached_loop():
    """``optform precompile`` runs one scenario per loop numba caches: a rule added
    with its own compiled loop is covered without editing the job list."""
    from optform import _install
    from optform.sim._kernel_triggered import CACHED_LOOPS

    jobs = _install.installation_jobs()
    loops = {f for kind, spec in jobs if kind == "scenario"
             for f in _install._entries(kind, spec)}
    assert set(CACHED_LOOPS.values()) | {optform.sim._kernel.run_timetable} == loops
    assert {kind for kind, _ in jobs} == {"scenario", "certify", "assignment"}


def test_bad_arguments_are_refused_before_anything_runs():
    import pytest

    from optform.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="workers"):
        precompile([_sc(DFJ())], workers=0)
    with pytest.raises(InvalidParameterError, match="horizon"):
        precompile([], horizon=-1.0)
