"""dask.distributed executor: LocalCluster, a scheduler address, a killed worker, no answer."""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
import time

import pytest
from _sweep_helpers import base_scenario, read_rows, slow_design_toml

import optform.sweep as sw
from optform.errors import InvalidParameterError

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.dask


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_scheduler_that_does_not_answer_fails_within_the_timeout(tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    d = sw.Design(base=base_scenario(), parameters={"gain": [1.0]})
    t0 = time.monotonic()
    with pytest.raises(InvalidParameterError,
                       match=rf"scheduler='{address}' did not answer within 2 s"):
        sw.run(d, tmp_path / "x.sqlite", executor="dask", scheduler=address, timeout=2,
               progress=False)
    assert time.monotonic() - t0 < 15


@pytest.fixture(scope="module")
def cluster():
    import warnings

    with warnings.catch_warnings():  # another cluster may hold port 8787: any port will do
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, silence_logs=50)
    yield c
    c.close()


def test_dask_matches_serial(tmp_path, cluster):
    d = sw.Design(base=base_scenario(horizon=5.0),
                  parameters={"communication.period": [0.3, 0.45, -1.0]}, seeds=2)
    sw.run(d, tmp_path / "s.sqlite", progress=False)
    s = sw.run(d, tmp_path / "d.sqlite", executor="dask", scheduler=cluster.scheduler_address,
               batch=2, progress=False)
    assert (s.ok, s.failed, s.executor) == (4, 2, "dask")
    with sw.ResultStore(tmp_path / "s.sqlite") as a, sw.ResultStore(tmp_path / "d.sqlite") as b:
        ra = {r["key"]: (r["status"], r["stats"]) for r in a.rows()}
        rb = {r["key"]: (r["status"], r["stats"]) for r in b.rows()}
    assert ra.keys() == rb.keys()
    for k, (status, stats) in ra.items():
        assert rb[k][0] == status
        if status == "ok":
            assert rb[k][1]["surfacings"] == stats["surfacings"]
            assert rb[k][1]["final_error"] == stats["final_error"]


def test_a_killed_dask_worker_loses_nothing(tmp_path, cluster):
    design = sw.load_design(slow_design_toml(tmp_path / "d.toml", seeds=5))
    db = tmp_path / "k.sqlite"
    client = distributed.Client(cluster)
    pids = client.run(os.getpid)  # {worker address: pid}
    client.close()
    killed = []

    def killer():
        t0 = time.monotonic()
        while len(read_rows(db)) < 3 and time.monotonic() - t0 < 60:
            time.sleep(0.02)
        pid = next(iter(pids.values()))
        os.kill(pid, signal.SIGKILL)  # the nanny restarts it; its tasks are rescheduled
        killed.append(pid)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    s = sw.run(design, db, executor="dask", scheduler=cluster.scheduler_address, batch=1,
               progress=False)
    t.join(5)
    assert killed
    n = len(design.cases())
    assert (s.ok, s.failed, s.lost) == (n, 0, 0)
    rows = read_rows(db)
    assert sorted(r[0] for r in rows) == sorted(c.key for c in design.cases())
    assert all(r[1] == "ok" and json.loads(r[2])["surfacings"] > 0 for r in rows)


@pytest.mark.slow
def test_local_cluster_started_by_run(tmp_path):
    d = sw.Design(base=base_scenario(horizon=5.0), parameters={"gain": [0.5, 1.0]}, seeds=2)
    s = sw.run(d, tmp_path / "l.sqlite", executor="dask", workers=2, progress=False)
    assert (s.ok, s.workers) == (4, 2)
