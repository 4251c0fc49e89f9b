"""Fault tests: SIGKILL mid-sweep, a worker process killed, concurrent writers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time

import pytest
from _sweep_helpers import child_env, read_rows, slow_design_toml, sweep_command

import optform.sweep as sw


def _wait_rows(db, n, proc=None, limit=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        rows = read_rows(db)
        if len(rows) >= n:
            return rows
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"sweep ended early ({proc.returncode}): {err[-2000:]}")
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} rows after {limit} s")


def _check_complete(db, design):
    """Every case of the design exactly once, every row complete and decodable."""
    keys = [c.key for c in design.cases()]
    rows = read_rows(db)
    stored = [r[0] for r in rows]
    assert sorted(stored) == sorted(keys)  # no case missing, none twice
    for _key, status, stats in rows:
        assert status == "ok"
        s = json.loads(stats)
        assert s["surfacings"] > 0 and s["final_error"] >= 0
    with sw.ResultStore(db) as st:
        assert st.integrity_check() == "ok"


@pytest.mark.parametrize("executor, workers", [
    pytest.param("serial", 1, marks=pytest.mark.slow), ("processes", 2)])
def test_sigkill_mid_sweep_then_rerun_stores_every_case_once(tmp_path, executor, workers):
    design_file = slow_design_toml(tmp_path / "d.toml")
    design = sw.load_design(design_file)
    db = tmp_path / "k.sqlite"
    proc = subprocess.Popen(sweep_command(design_file, db, executor, str(workers), "1"),
                            env=child_env(), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_rows(db, 3, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool, mid-sweep
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    before = read_rows(db)
    assert 3 <= len(before) < len(design.cases()), "the kill did not land mid-sweep"
    summary = sw.run(design, db, executor="serial", progress=False)
    assert summary.skipped == len({r[0] for r in before})
    assert summary.ran == len(design.cases()) - summary.skipped
    _check_complete(db, design)


def test_a_raising_case_is_recorded_while_the_others_finish(tmp_path):
    from _sweep_helpers import base_scenario

    d = sw.Design(base=base_scenario(), parameters={"communication.period": [0.3, -1.0, 0.5],
                                                    "gain": [0.5, 1.0]}, seeds=2)
    s = sw.run(d, tmp_path / "f.sqlite", executor="processes", workers=2, batch=3,
               progress=False)
    assert (s.ok, s.failed, s.lost) == (8, 4, 0)
    with sw.ResultStore(tmp_path / "f.sqlite") as st:
        for r in st.rows():
            bad = r["params"]["communication.period"] < 0
            assert r["status"] == ("failed" if bad else "ok")
            if bad:
                assert "period=-1.0 is invalid" in r["error"]
                assert "Traceback" in r["traceback"]


def test_a_killed_pool_worker_loses_nothing(tmp_path):
    psutil = pytest.importorskip("psutil")
    design = sw.load_design(slow_design_toml(tmp_path / "d.toml", seeds=4))
    db = tmp_path / "w.sqlite"
    killed = []

    def killer():
        _wait_rows(db, 2)
        me = psutil.Process()
        for _ in range(200):
            kids = [c for c in me.children() if c.is_running()]
            if kids:
                os.kill(kids[0].pid, signal.SIGKILL)
                killed.append(kids[0].pid)
                return
            time.sleep(0.01)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    s = sw.run(design, db, executor="processes", workers=2, batch=1, progress=False)
    t.join(5)
    assert killed, "no worker was killed"
    assert (s.ok, s.failed, s.lost) == (len(design.cases()), 0, 0)
    _check_complete(db, design)


def test_two_sweeps_write_to_one_database_concurrently(tmp_path):
    a_file = slow_design_toml(tmp_path / "a.toml", name="a", seeds=3)
    b_file = slow_design_toml(tmp_path / "b.toml", name="b", seeds=2, cases_per_seed=3)
    db = tmp_path / "shared.sqlite"
    procs = [subprocess.Popen(sweep_command(f, db, "serial", "1", "1"), env=child_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for f in (a_file, b_file, a_file)]  # the third runs design a a second time
    outs = [p.communicate(timeout=240) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err[-2000:]
    a, b = sw.load_design(a_file), sw.load_design(b_file)
    keys = [r[0] for r in read_rows(db)]
    assert len(keys) == len(set(keys))
    assert set(keys) == {c.key for c in a.cases()} | {c.key for c in b.cases()}
    with sw.ResultStore(db) as st:
        assert st.integrity_check() == "ok"
        assert st.counts("a") == {"ok": len(a.cases()), "failed": 0}
        assert st.counts("b") == {"ok": len(b.cases()), "failed": 0}
        fa = [r["finished_at"] for r in st.rows(sweep="a")]
        fb = [r["finished_at"] for r in st.rows(sweep="b")]
    assert min(fb) < max(fa) and min(fa) < max(fb), "the sweeps did not overlap in time"
