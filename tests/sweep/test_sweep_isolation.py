"""Cases in child processes: a segfault, a never-ending case or an exiting interpreter
costs its own case only, on every executor; reruns skip them instead of hanging."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from _sweep_helpers import (
    CRASH_GAIN,
    EXIT_GAIN,
    HANG_GAIN,
    NOISY_GAIN,
    SLOW_GAIN,
    base_scenario,
    child_env,
    fault_design_toml,
    faulty_sweep_command,
    install_faults,
    read_rows,
)

import optform.sweep as sw
from optform.sweep import Design, Processes, ResultStore, Serial, run
from optform.sweep._isolate import exit_description

GOOD = [0.3, 0.5, 1.0, 1.5]


def _design(gains, seeds=2, **kw):
    return Design(base=base_scenario(), parameters={"gain": list(gains)}, seeds=seeds,
                  name=kw.pop("name", "iso"), **kw)


def _by_gain(db, name="iso"):
    with ResultStore(db) as st:
        rows = st.rows(sweep=name)
    out: dict = {}
    for r in rows:
        out.setdefault(r["params"]["gain"], []).append(r)
    return out


def _assert_only(db, culprit, fragment, n_seeds=2):
    """The culprit's rows failed with ``fragment``; every other row is ok."""
    rows = _by_gain(db)
    for gain, rs in rows.items():
        assert len(rs) == n_seeds, (gain, len(rs))
        for r in rs:
            if gain == culprit:
                assert r["status"] == "failed" and fragment in r["error"], r["error"]
            else:
                assert r["status"] == "ok", (gain, r["error"])
                assert r["stats"]["surfacings"] == 4 * int(5.0 // 0.3)


@pytest.mark.parametrize("executor", [Processes(workers=2), Serial(isolate=True)],
                         ids=["processes", "serial-isolated"])
def test_a_segfaulting_case_fails_alone_with_its_signal(tmp_path, monkeypatch, executor):
    install_faults(monkeypatch)
    gains = [0.3, CRASH_GAIN, 0.5, 1.0]
    db = tmp_path / "c.sqlite"
    # batch 4: the crasher shares its batch with innocents before and after it
    s = run(_design(gains), db, executor=executor, batch=4, progress=False)
    assert (s.ok, s.failed, s.crashed, s.missing) == (6, 2, 2, 0)
    _assert_only(db, CRASH_GAIN, "killed by SIGSEGV")
    with ResultStore(db) as st:
        failed = st.rows(status="failed")
    assert all("2 of 2 attempts" in r["error"] for r in failed)  # run twice, alone
    if isinstance(executor, Processes) or executor.start_method in (None, "fork"):
        # the Python stack at the signal, from faulthandler in the case's process
        assert all("Python stack at the signal" in r["traceback"]
                   and "_sweep_helpers.py" in r["traceback"] for r in failed)


def test_a_case_that_exits_the_interpreter_is_named(tmp_path, monkeypatch):
    install_faults(monkeypatch)
    db = tmp_path / "e.sqlite"
    s = run(_design([0.3, EXIT_GAIN, 0.5]), db, executor=Processes(workers=2), batch=3,
            progress=False)
    assert (s.ok, s.failed) == (4, 2)
    _assert_only(db, EXIT_GAIN, "exited with status 3 without a result")


def test_a_never_ending_case_is_killed_at_its_timeout_and_skipped_on_rerun(tmp_path,
                                                                          monkeypatch):
    install_faults(monkeypatch)
    db = tmp_path / "h.sqlite"
    d = _design([0.3, HANG_GAIN, 0.5], seeds=1)
    t0 = time.monotonic()
    s = run(d, db, executor="processes", workers=2, batch=3, case_timeout=0.5, progress=False)
    assert time.monotonic() - t0 < 30
    assert (s.ok, s.failed, s.timed_out) == (2, 1, 1)
    _assert_only(db, HANG_GAIN, "CaseTimeout: still running after case_timeout=0.5 s",
                 n_seeds=1)
    # a rerun does not run it again (it would hang again) ...
    again = run(d, db, executor="processes", workers=2, case_timeout=0.5, progress=False)
    assert (again.ran, again.skipped, again.complete) == (0, 3, False)
    # ... unless asked to, and then it is stopped at its timeout again
    retry = run(d, db, executor=Serial(isolate=True), retry_failed=True, case_timeout=0.3,
                progress=False)
    assert (retry.ran, retry.timed_out) == (1, 1)
    with ResultStore(db) as st:
        (row,) = st.rows(status="failed")
    assert row["attempts"] == 2 and "case_timeout=0.3 s" in row["error"]


def test_the_design_case_timeout_applies_and_run_overrides_it(tmp_path, monkeypatch):
    install_faults(monkeypatch)
    d = _design([HANG_GAIN], seeds=1, case_timeout=0.3)
    s = run(d, tmp_path / "a.sqlite", executor=Serial(isolate=True), progress=False)
    assert (s.timed_out, s.case_timeout) == (1, 0.3)
    s = run(d, tmp_path / "b.sqlite", executor=Serial(isolate=True), case_timeout=0.2,
            progress=False)
    assert (s.timed_out, s.case_timeout) == (1, 0.2)


def test_a_killed_case_process_is_retried_not_blamed(tmp_path):
    # an outside SIGKILL of the process running a case: the case runs again and is ok
    design = _design([0.3, 0.5], seeds=3)
    killed = []

    import optform.sweep._isolate as iso

    real = iso.Supervisor._drain

    def drain_and_kill_once(self, s, out, queue, deaths):
        real(self, s, out, queue, deaths)
        if not killed and s.tasks is not None and s.runner is not None:
            os.kill(s.runner.pid, signal.SIGKILL)
            killed.append(s.runner.pid)

    iso.Supervisor._drain = drain_and_kill_once
    try:
        s = run(design, tmp_path / "k.sqlite", executor=Processes(workers=1), batch=6,
                progress=False)
    finally:
        iso.Supervisor._drain = real
    assert killed
    assert (s.ok, s.failed, s.crashed) == (6, 0, 0)


def test_case_output_does_not_reach_stdout(tmp_path, monkeypatch, capfd):
    # --json output on stdout stays parseable when cases print
    install_faults(monkeypatch)
    from test_sweep_cli import _parse, run_command

    f = fault_design_toml(tmp_path / "d.toml", [0.3, NOISY_GAIN])
    rc = run_command(_parse([str(f), "--db", str(tmp_path / "r.sqlite"), "--quiet",
                             "--executor", "processes", "--workers", "2"], as_json=True))
    cap = capfd.readouterr()
    assert rc == 0
    assert json.loads(cap.out)["ok"] == 2
    assert "NOISE FROM A CASE" in cap.err


def test_an_in_process_case_past_its_timeout_is_reported(tmp_path, monkeypatch, capsys):
    install_faults(monkeypatch)
    s = run(_design([SLOW_GAIN], seeds=1), tmp_path / "w.sqlite", case_timeout=0.2,
            progress=False)
    assert s.complete  # it was not stopped (it cannot be, in this process) ...
    err = capsys.readouterr().err
    assert "past case_timeout=0.2 s, in this process, where it cannot be stopped" in err
    assert "the rerun runs this case in a child process" in err  # ... but the user is told


def test_exit_descriptions():
    assert exit_description(-signal.SIGSEGV) == "killed by SIGSEGV"
    assert exit_description(-signal.SIGKILL) == "killed by SIGKILL"
    assert exit_description(3) == "exited with status 3 without a result"


# ------------------------------------------------------------------ in-process serial
@pytest.mark.slow
def test_serial_in_process_crash_is_recorded_on_the_rerun(tmp_path, monkeypatch):
    """Serial() runs cases in this process: a segfault ends the sweep (as it would end
    any Python program), but the rerun runs the case(s) it left in flight in a child
    process first: the culprit is stored failed with its signal, nothing else is."""
    gains = [0.3, 0.5, CRASH_GAIN, 1.0, 1.5]
    f = fault_design_toml(tmp_path / "d.toml", gains, name="iso", seeds=2)
    db = tmp_path / "s.sqlite"
    proc = subprocess.run(faulty_sweep_command(f, db), env=child_env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == -signal.SIGSEGV, proc.stderr[-2000:]
    before = read_rows(db)
    assert all(status == "ok" for _, status, _ in before)  # nothing blamed yet
    with ResultStore(db) as st:
        assert st.inflight(), "the crashed sweep left no case in flight"
    install_faults(monkeypatch)
    s = run(sw.load_design(f), db, progress=False)  # Serial() in this process again
    assert s.suspects >= 1 and s.crashed == 2 and s.missing == 0
    _assert_only(db, CRASH_GAIN, "killed by SIGSEGV")
    with ResultStore(db) as st:
        assert st.inflight() == []


@pytest.mark.slow
def test_serial_in_process_hang_is_stopped_on_the_rerun(tmp_path, monkeypatch):
    gains = [0.3, HANG_GAIN, 0.5]
    f = fault_design_toml(tmp_path / "d.toml", gains, name="iso", seeds=2)
    db = tmp_path / "s.sqlite"
    proc = subprocess.Popen(faulty_sweep_command(f, db), env=child_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hang_keys = {c.key for c in sw.load_design(f).cases() if c.params["gain"] == HANG_GAIN}
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:  # until it has taken a never-ending case
            if Path(db).exists():
                with ResultStore(db) as st:
                    if hang_keys & {k for k, _, _ in st.inflight()}:
                        break
            time.sleep(0.05)
        time.sleep(0.5)  # it is now stuck in the never-ending case
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGINT)  # the user gives up: Ctrl-C
        proc.communicate(timeout=30)
    install_faults(monkeypatch)
    t0 = time.monotonic()
    s = run(sw.load_design(f), db, case_timeout=0.5, progress=False)
    assert time.monotonic() - t0 < 30
    assert s.timed_out >= 1 and s.missing == 0
    rows = _by_gain(db)
    assert all(r["status"] == "ok" for g, rs in rows.items() if g != HANG_GAIN for r in rs)
    hang = rows[HANG_GAIN]
    assert any("CaseTimeout" in (r["error"] or "") for r in hang)


@pytest.mark.slow
def test_spawned_case_processes(tmp_path, monkeypatch):
    s = run(_design(GOOD, seeds=1), tmp_path / "p.sqlite",
            executor=Processes(workers=2, start_method="spawn"), progress=False)
    assert (s.ok, s.failed) == (4, 0)
