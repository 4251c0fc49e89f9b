"""Sweep executors side by side: serial, local processes, dask.distributed, and a plain
``multiprocessing.Pool`` running the same batches of the same task function.

200 cases of about 50 ms (8 vehicles on a ring, common period ~1 ms over 50 s,
~4e5 surfacings each), 2 workers, the same batch size for every parallel peer.
Every peer is timed end to end as a user sees it: pool / cluster start-up,
running, and (for optform's executors) writing each row to a fresh SQLite file;
the plain Pool only collects the rows in memory. "dask (running cluster)" uses a
LocalCluster started once outside the timing, via its scheduler address: one
started as optform starts its own (``optform.sweep.local_cluster``: the workers
without ``MALLOC_TRIM_THRESHOLD_``), one as dask starts it by default (the variable
at dask's 65536, which switches glibc's dynamic mmap threshold off); "fork workers"
starts the per-sweep LocalCluster with ``Dask(start_method="fork")`` instead of
dask's default "spawn". ``--malloc`` times the cause alone: the same cases run
serially in fresh processes, with the variable unset and at several values,
interleaved, with their minor page faults.

Isolation (issue 14): "processes" runs every case in supervised child
processes (one pickled row per case over a socket); "serial, isolated" runs
them in one child process, next to the in-process "serial"; dask runs each
task's cases in a child of the worker by default, next to a run with
``Dask(isolate=False)``. ``--horizon 2`` makes cases about 2 ms, where the
per-case overhead shows most. Next to wall time, the CPU seconds of this process
and its reaped children (``cpu_s``) measure the work itself, which the load of
a shared machine hardly changes; for the running dask clusters, those of their
workers and the workers' reaped children (read in the workers before and after);
not available for the clusters started per sweep.

BLAS/OpenMP are pinned to one thread (threadpoolctl in this process, and the
``*_NUM_THREADS`` variables for the worker processes, set before numpy loads).

    python benchmarks/bench_sweep.py            # 200 cases, 3 rounds
    python benchmarks/bench_sweep.py --quick    # 40 cases, 1 round
    python benchmarks/bench_sweep.py --malloc   # the cause: MALLOC_TRIM_THRESHOLD_
    python benchmarks/bench_sweep.py --horizon 2 --cases 1000   # tiny cases
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import multiprocessing as mp  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.sweep import (  # noqa: E402
    Dask,
    Design,
    Serial,
    auto_batch,
    local_cluster,
    run,
    run_batch,
)
from optform.sweep._executors import MALLOC_VARIABLE, _CallerEnvironment  # noqa: E402


def design(n_cases: int, horizon: float = 50.0) -> Design:
    seeds = 10
    periods = [round(0.0009 + 0.0002 * k / max(n_cases // seeds - 1, 1), 7)
               for k in range(n_cases // seeds)]
    base = {"name": "bench", "horizon": horizon, "gain": 0.5, "samples": 51,
            "topology": {"name": "ring", "n": 8}, "formation": {"offsets": list(range(8))},
            "initial": {"random": {"low": 0.0, "high": 10.0}},
            "communication": {"model": "periodic", "period": 0.001}}
    return Design(base=base, parameters={"communication.period": periods}, seeds=seeds,
                  name="bench")


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 cases, 1 round")
    ap.add_argument("--cases", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--horizon", type=float, default=50.0,
                    help="seconds simulated per case (50: about 46 ms of work)")
    ap.add_argument("--no-dask", action="store_true", help="skip the dask peers")
    ap.add_argument("--only", action="append", default=None, metavar="WORDS",
                    help="run only the peers whose name contains WORDS (repeatable; the "
                    "Pool baseline always runs)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--malloc", action="store_true",
                    help=f"time the cases serially in fresh processes per {MALLOC_VARIABLE}")
    args = ap.parse_args(argv)
    if args.malloc:
        return malloc_rounds(args.cases or (40 if args.quick else 200),
                             args.repeat or (1 if args.quick else 3), args.horizon, args.json)
    n_cases = args.cases or (40 if args.quick else 200)
    repeat = args.repeat or (1 if args.quick else 3)
    d = design(n_cases, args.horizon)
    cases = d.cases()
    workers = args.workers
    batch = args.batch or auto_batch(len(cases), workers)
    tasks = [[(c.key, c.scenario, None) for c in cases[i:i + batch]]
             for i in range(0, len(cases), batch)]
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    counter = itertools.count()

    def fresh_db() -> Path:
        return tmp / f"run{next(counter)}.sqlite"

    def pool():
        with mp.get_context("fork").Pool(workers) as p:
            rows = [r for out in p.imap_unordered(run_batch, tasks) for r in out]
        if len(rows) != len(cases) or any(r["status"] != "ok" for r in rows):
            raise RuntimeError("the Pool baseline lost or failed cases")

    def sweep(**kw):
        def fn():
            s = run(d, fresh_db(), batch=batch, progress=False, **kw)
            if s.ok != len(cases):
                raise RuntimeError(f"{kw}: {s}")
        return fn

    cpu_times: dict[str, list[float]] = {}
    clients: dict = {}

    def cpu_now() -> float:
        a, b = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime

    def worker_cpu(client) -> float:
        def used():
            a, b = (resource.getrusage(w) for w in (resource.RUSAGE_SELF,
                                                    resource.RUSAGE_CHILDREN))
            return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
        return sum(client.run(used).values())

    def with_worker_cpu(name, fn, cluster):
        """CPU of a running cluster's workers and their reaped children (the isolated
        cases), read in the workers before and after."""
        import distributed

        def g():
            if cluster.scheduler_address not in clients:  # once, in the warm-up round
                clients[cluster.scheduler_address] = distributed.Client(
                    cluster.scheduler_address)
            client = clients[cluster.scheduler_address]
            c0 = worker_cpu(client)
            fn()
            cpu_times.setdefault(name, []).append(worker_cpu(client) - c0)
        return g

    def with_cpu(name, fn):
        def g():
            c0 = cpu_now()
            fn()
            cpu_times.setdefault(name, []).append(cpu_now() - c0)
        return g

    with single_thread():
        peers = {
            "serial": sweep(executor="serial"),
            "serial, isolated (one child process)": sweep(executor=Serial(isolate=True)),
            "multiprocessing.Pool": pool,
            "processes": sweep(executor="processes", workers=workers),
        }
        cluster = default = None
        if not args.no_dask:
            import distributed

            cluster = local_cluster(workers)  # as optform starts one
            with _CallerEnvironment():  # as dask starts one (its nanny writes into ours)
                default = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                                   processes=True, dashboard_address=None,
                                                   silence_logs=40)
            peers |= {
                "dask LocalCluster (started per sweep)": sweep(executor="dask",
                                                               workers=workers),
                "dask LocalCluster, fork workers (per sweep)": sweep(
                    executor=Dask(workers=workers, start_method="fork")),
                "dask (running LocalCluster)": sweep(executor="dask",
                                                     scheduler=cluster.scheduler_address),
                "dask (running LocalCluster), isolate=False": sweep(
                    executor=Dask(scheduler=cluster.scheduler_address, isolate=False)),
                f"dask (running LocalCluster, dask's {MALLOC_VARIABLE}=65536)": sweep(
                    executor="dask", scheduler=default.scheduler_address),
            }
        local = ("serial", "serial, isolated (one child process)", "multiprocessing.Pool",
                 "processes")
        if args.only:
            peers = {k: f for k, f in peers.items()
                     if k == "multiprocessing.Pool" or any(w in k for w in args.only)}
        warm = {} if args.no_dask else {
            "dask (running LocalCluster)": cluster,
            "dask (running LocalCluster), isolate=False": cluster,
            f"dask (running LocalCluster, dask's {MALLOC_VARIABLE}=65536)": default}
        peers = {k: with_cpu(k, f) if k in local else
                 (with_worker_cpu(k, f, warm[k]) if k in warm else f)
                 for k, f in peers.items()}
        try:
            rows = compare(peers, repeat=repeat, baseline="multiprocessing.Pool")
        finally:
            for client in clients.values():
                client.close()
            for c in (cluster, default):
                if c is not None:
                    with _CallerEnvironment():
                        c.close()
    serial = next((r["median_s"] for r in rows if r["case"] == "serial"), float("nan"))
    cpu = {k: statistics.median(v[1:] if len(v) > 1 else v) for k, v in cpu_times.items()}
    for r in rows:
        r["speedup_vs_serial"] = serial / r["median_s"]
        r["cases_per_s"] = len(cases) / r["median_s"]
        r["cpu_s"] = cpu.get(r["case"], float("nan"))
        r["cpu_ms_per_case"] = r["cpu_s"] / len(cases) * 1e3
    print_table(rows, title=f"sweep executors: {len(cases)} cases, {workers} workers, "
                f"batch {batch}, {repeat} rounds (ratio = time / Pool time)",
                as_json=args.json)
    return rows


_CHILD = r"""
import resource, sys, time
sys.path.insert(0, {root!r})
from benchmarks.bench_sweep import design
from optform.sweep import run_batch
tasks = [(c.key, c.scenario, None) for c in design({cases}, {horizon}).cases()]
run_batch(tasks[:5])  # imports and the compiled engine, outside the timing
r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
rows = run_batch(tasks)
t1, r1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
assert all(r["status"] == "ok" for r in rows)
print(t1 - t0, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime,
      r1.ru_minflt - r0.ru_minflt, r1.ru_maxrss)
"""
#: the settings --malloc compares: unset (glibc's default, dynamic thresholds), dask's
#: default, and larger thresholds (still fixed: any value switches the dynamic mmap
#: threshold off)
MALLOC_SETTINGS = {"unset (glibc default)": None, "65536 (dask's default)": "65536",
                   "1 MiB": str(2**20), "16 MiB": str(2**24), "128 MiB": str(2**27)}


def malloc_rounds(n_cases: int, repeat: int, horizon: float, as_json: bool) -> list[dict]:
    """The same cases run serially in a fresh process per setting of the variable,
    interleaved ``repeat`` times; medians of wall, CPU, minor page faults and peak RSS."""
    import subprocess

    root = str(Path(__file__).resolve().parents[1])
    code = _CHILD.format(root=root, cases=n_cases, horizon=horizon)
    got: dict = {k: [] for k in MALLOC_SETTINGS}
    for _ in range(repeat):
        for name, value in MALLOC_SETTINGS.items():
            env = {k: v for k, v in os.environ.items() if k != MALLOC_VARIABLE}
            if value is not None:
                env[MALLOC_VARIABLE] = value
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True)
            got[name].append([float(x) for x in out.stdout.split()])
    base = statistics.median(r[0] for r in got["unset (glibc default)"])
    rows = []
    for name, runs in got.items():
        wall = statistics.median(r[0] for r in runs)
        rows.append({"case": f"{MALLOC_VARIABLE} {name}", "median_s": wall,
                     "ratio": wall / base, "cpu_s": statistics.median(r[1] for r in runs),
                     "minor_faults": statistics.median(r[2] for r in runs),
                     "max_rss_mb": statistics.median(r[3] for r in runs) / 1024})
    print_table(rows, title=f"{n_cases} cases serially in a fresh process, {repeat} rounds "
                f"interleaved (ratio = time / unset)", as_json=as_json)
    return rows


if __name__ == "__main__":
    main()
