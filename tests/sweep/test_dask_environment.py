"""The dask executor's LocalClusters: workers without MALLOC_TRIM_THRESHOLD_ (dask sets
it for every worker; any value switches glibc's dynamic mmap threshold off, 1.3x slower
cases here), and the caller's environment as it was (dask's nanny writes into it)."""

import os

import pytest

pytest.importorskip("distributed")

from optform.sweep import Dask, local_cluster  # noqa: E402
from optform.sweep._executors import MALLOC_VARIABLE  # noqa: E402


def _env(name):
    return os.environ.get(name)


def test_local_cluster_workers_and_the_callers_environment(monkeypatch):
    import distributed

    monkeypatch.setenv(MALLOC_VARIABLE, "4096")  # the caller's own setting is kept
    monkeypatch.delenv("PYTHONHASHSEED", raising=False)
    before = dict(os.environ)
    with local_cluster(1) as cluster:
        assert dict(os.environ) == before  # the nanny's pre-spawn-environ did not stay
        with distributed.Client(cluster) as client:
            got = client.run(lambda: (os.environ.get(MALLOC_VARIABLE),
                                      os.environ.get("OMP_NUM_THREADS")))
    assert dict(os.environ) == before
    ((value, omp),) = got.values()
    assert value is None  # workers run with glibc's default malloc
    assert omp == "1"  # the rest of dask's pre-spawn environment stands


def test_the_executor_leaves_the_environment_as_it_was(monkeypatch):
    monkeypatch.delenv(MALLOC_VARIABLE, raising=False)
    before = dict(os.environ)
    out = list(Dask(workers=1).map(_env, [MALLOC_VARIABLE, "PYTHONHASHSEED"]))
    assert dict(os.environ) == before
    values = {k: v for k, ok, v in out}
    assert values[0] is None and values[1] == "6640"  # a worker's environment, not ours


@pytest.mark.slow
def test_a_warm_cluster_with_dasks_default_is_reported(capsys):
    import distributed

    saved = dict(os.environ)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as cluster:
        client, _ = Dask(scheduler=cluster.scheduler_address).connect()
        client.close()
    assert "MALLOC_TRIM_THRESHOLD_" in capsys.readouterr().err
    os.environ.clear()  # what that cluster's nanny left in ours
    os.environ.update(saved)
