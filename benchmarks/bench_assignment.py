"""Assignment solvers side by side (issues 4, 15, 24): optform against scipy, lap and OR-Tools.

Run from the repository root::

    python benchmarks/bench_assignment.py             # the issue-24 grid and every section
    python benchmarks/bench_assignment.py --quick     # N = 64, 256, 2 seeds, 3 rounds
    python benchmarks/bench_assignment.py --sections matrix --sizes 1024 --families uniform
    python benchmarks/bench_assignment.py --sections bottleneck --json

Sections (``--sections``, default all):

``matrix``
    The issue-24 grid (``--families``, default: uniform, 2-D Euclidean points,
    2-D squared Euclidean points, clustered points, all-equal, integer ties
    0..9, duplicated points, rank one; at N = 256, 1024, 2048; more families
    with ``--families``) solved by the peers (scipy ``linear_sum_assignment``,
    ``lap.lapjv``, OR-Tools ``SimpleLinearSumAssignment`` on costs rounded to
    integers up to 1e7, dummy rows when rectangular) and by optform's
    ``linear_sum_assignment`` (``method="auto"``, the default: validation,
    normalisation, solve and certificate included). Each seed is timed in
    ``--repeat`` rounds (default 7), every case once per round, interleaved in
    this process (a sample repeats a call until it lasts 0.05 s); a peer
    slower than 4x the fastest peer in the warm-up round is timed in 3 rounds
    only (its ratio is far from deciding anything). Per
    (family, N): the median over seeds of each solver's median time,
    ``auto`` = optform / fastest peer (target <= 1.0), ``seed swing`` =
    largest / smallest of optform's per-seed ratios to the fastest peer and
    ``auto swing`` of optform's own per-seed times (a dispatch that swings
    changes back end between seeds; target < 10), the back ends used,
    ``cert %`` = the certificate of an exact answer (as auto runs it) as a
    share of auto's time, fallbacks, the largest gap to scipy's total
    (relative) and a verdict.
``memory``
    Extra peak resident memory of one solve in a fresh subprocess (Linux:
    the peak is reset to the current resident set through
    ``/proc/self/clear_refs`` once the matrix is built and the solver warm,
    then ``VmHWM`` minus that), every family of the grid at N = 2048.
``bottleneck``
    ``assign(objective="bottleneck")`` against ``assign(objective="sum")`` on
    the same points at N = 2000: uniform, clustered (8 tight clusters of
    vehicles, slots spread), duplicated, separated sets, a grid, points on a
    line, a line embedded in 2-D; Euclidean and squared costs. Target: within 3x.
``knn``
    The same k-nearest graph optform's sparse method starts from, given to
    ``lap.lapmod`` and to scipy's ``min_weight_full_bipartite_matching``
    (both exact on the graph only: their gap to the dense optimum is shown),
    each in a guarded subprocess with a timeout.
``first``
    First call in a fresh process (imports, numba cache load, solve) at one size.
``lp``
    ``method="lp"``: first solve, re-solve of the kept model (fresh, basis
    discarded), re-solve through cvxpy, and ``scipy.optimize.linprog(method=
    "highs")`` on the same LP; and two threads solving at once with the HiGHS
    lock against without it (the unlocked run in a guarded subprocess).

BLAS pools are pinned to one thread (benchmarks/_runner.single_thread).
``lap`` and ``ortools`` are optional (``pip install optform[bench]``): when one
is missing, one line says so and its columns are skipped.
"""

# ruff: noqa: B023  (the timed closures run inside the iteration that defines them)
from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.optimize import linear_sum_assignment as scipy_lsa  # noqa: E402
from scipy.spatial.distance import cdist  # noqa: E402

from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.assignment import (  # noqa: E402
    AssignmentLP,
    assign,
    linear_sum_assignment,
    solve_lsap,
)

try:
    import lap  # noqa: E402
except ImportError:  # pragma: no cover - optional peer
    lap = None
try:
    from ortools.graph.python import linear_sum_assignment as _ola  # noqa: E402
except ImportError:  # pragma: no cover - optional peer
    _ola = None

TARGET = 1.0
#: The issue-24 grid: these families at these sizes.
GRID_FAMILIES = ("uniform", "points-2d", "points-2d-sq", "clustered", "all-equal",
                 "integers-0-9", "duplicated", "rank-1")
GRID_SIZES = (256, 1024, 2048)
FAMILIES = GRID_FAMILIES + ("points-3d", "separated", "integers-0-3", "grid", "rectangular",
                            "scaled-1e-9", "offset-1e8")
#: A peer slower than this many times the fastest in the warm-up round gets SLOW_ROUNDS.
SLOW_FACTOR = 4.0
SLOW_ROUNDS = 3


# --------------------------------------------------------------------------- instances
def instance(family, n, seed):
    """``(cost matrix, (p, g, cost) or None)`` of a family; points seeded, in the unit cube."""
    rng = np.random.default_rng(seed * 7919 + n)
    pts = None
    if family == "uniform":
        c = rng.random((n, n))
    elif family in ("points-2d", "points-2d-sq", "points-3d", "scaled-1e-9", "offset-1e8"):
        d = 3 if family == "points-3d" else 2
        p, g = rng.random((n, d)), rng.random((n, d))
        kind = "sqeuclidean" if family == "points-2d-sq" else "euclidean"
        c = cdist(p, g, kind)
        if family == "scaled-1e-9":
            p, g, c = p * 1e-9, g * 1e-9, c * 1e-9
        if family == "offset-1e8":
            c = c + 1e8  # a matrix-only family
        else:
            pts = (p, g, kind)
    elif family == "clustered":
        # vehicles in 8 tight clusters, slots uniform (squared distances): OR-Tools' case
        cen = rng.random((8, 2)) * 10
        p = cen[rng.integers(0, 8, n)] + rng.normal(size=(n, 2)) * 0.05
        g = rng.random((n, 2)) * 10
        c, pts = cdist(p, g, "sqeuclidean"), (p, g, "sqeuclidean")
    elif family == "separated":
        p = rng.normal(size=(n, 2)) * 0.1
        g = rng.normal(size=(n, 2)) * 0.1 + [10.0, 0.0]
        c, pts = cdist(p, g), (p, g, "euclidean")
    elif family == "all-equal":
        c = np.full((n, n), 3.0)
    elif family == "integers-0-3":
        c = rng.integers(0, 4, (n, n)).astype(float)
    elif family == "integers-0-9":
        c = rng.integers(0, 10, (n, n)).astype(float)
    elif family == "duplicated":
        p = np.repeat(rng.random((n // 4 + 1, 2)), 4, axis=0)[:n]
        g = rng.random((n, 2))
        c, pts = cdist(p, g), (p, g, "euclidean")
    elif family == "grid":
        k = int(math.ceil(math.sqrt(n)))
        lat = np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2)[:n].astype(float)
        p, g = lat, lat + 0.5
        c, pts = cdist(p, g), (p, g, "euclidean")
    elif family == "rank-1":
        c = np.outer(rng.random(n), rng.random(n))
    elif family == "rectangular":
        p, g = rng.random((n, 2)), rng.random((n + n // 8, 2))
        c, pts = cdist(p, g), (p, g, "euclidean")
    else:
        raise SystemExit(f"unknown family {family!r}: expected one of {', '.join(FAMILIES)}")
    return c, pts


# --------------------------------------------------------------------------- peers
def ortools_lsa(c):
    """OR-Tools on costs rounded to integers in [0, 1e7]; dummy rows (cost 0) if rectangular."""
    n, m = c.shape
    lo, hi = float(c.min()), float(c.max())
    scale = 1e7 / max(hi - lo, 1e-300)
    ci = np.rint((c - lo) * scale).astype(np.int64)
    if n < m:
        ci = np.vstack([ci, np.zeros((m - n, m), np.int64)])
    k = ci.shape[0]
    a = _ola.SimpleLinearSumAssignment()
    a.add_arcs_with_cost(np.repeat(np.arange(k), m), np.tile(np.arange(m), k), ci.ravel())
    status = a.solve()
    if status != a.OPTIMAL:
        raise RuntimeError(f"OR-Tools status {status}")
    return np.array([a.right_mate(i) for i in range(n)])


def lapjv(c):
    n, m = c.shape
    return lap.lapjv(c, extend_cost=n != m)[1][:n]


def peers():
    out = {"scipy": lambda c: scipy_lsa(c)[1]}
    if lap is not None:
        out["lap.lapjv"] = lapjv
    if _ola is not None:
        out["ortools"] = ortools_lsa
    return out


def missing_peers_line():
    miss = [name for name, mod in (("lap", lap), ("ortools", _ola)) if mod is None]
    if miss:
        return (f"peers missing: {', '.join(miss)} (pip install optform[bench]); "
                "their columns are skipped")
    return ""


def total(c, col):
    n = c.shape[0]
    return math.fsum(c[np.arange(n), col].tolist())


def looped(fn, reps):
    if reps == 1:
        return fn

    def run():
        out = None
        for _ in range(reps):
            out = fn()
        return out
    return run


# --------------------------------------------------------------------------- verdicts
def verdict(ratio):
    if not np.isfinite(ratio):
        return "no peer"
    return "met" if ratio <= TARGET else f"missed ({ratio:.2f}x)"


# --------------------------------------------------------------------------- section: matrix
#: Each timed sample repeats a call until it lasts at least this long (s): on a shared
#: machine a single call of a few ms is at the mercy of one preemption.
SAMPLE_S = 0.05


def timed_rounds(cases, repeat):
    """Interleaved rounds: every case once per round (a sample repeats its call to last
    SAMPLE_S); a peer slower than SLOW_FACTOR x the fastest peer in the warm-up round runs
    SLOW_ROUNDS rounds only ("auto" always runs all). Returns {name: [s per call, ...]}."""
    warm = {}
    for name, fn in cases.items():
        t0 = time.perf_counter()
        fn()
        warm[name] = time.perf_counter() - t0
    fastest = min(w for name, w in warm.items() if name != "auto")
    reps = {name: max(1, math.ceil(SAMPLE_S / max(w, 1e-7))) for name, w in warm.items()}
    times = {name: [] for name in cases}
    for r in range(repeat):
        for name, fn in cases.items():
            if r >= SLOW_ROUNDS and name != "auto" and warm[name] > SLOW_FACTOR * fastest:
                continue
            t0 = time.perf_counter()
            for _ in range(reps[name]):
                fn()
            times[name].append((time.perf_counter() - t0) / reps[name])
    return times


def certificate_seconds(c):
    """Seconds of the certificate of an exact dense answer with its duals, as auto runs it
    (the exact shortcut for ties, else the float64 scan, compensated where undecided)."""
    from optform.assignment._certify import certify
    from optform.assignment._normalize import normalise
    from optform.assignment._sparse import exact_dense

    prob = normalise(c)
    col4row, u, v = exact_dense(prob)
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        certify(prob, col4row, u, v)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def matrix_rows(sizes, families, seeds, repeat):
    rows = []
    peer_fns = peers()
    for n in sizes:
        for fam in families:
            per = {}
            ratios, fallbacks, vias, gaps, certs = [], 0, set(), {}, []
            for seed in seeds:
                c, _ = instance(fam, n, seed)
                if c.shape[0] > c.shape[1]:
                    c = c.T
                res = solve_lsap(c)  # the default method: auto
                fallbacks += bool(res.fallback)
                vias.add(res.method if res.verification in ("float64", "none")
                         else f"{res.method}({res.verification})")
                outs = {}

                def keep(name, fn):
                    def run():
                        out = fn()
                        outs[name] = out
                        return out
                    return run

                cases = {name: keep(name, lambda fn=fn: fn(c)) for name, fn in peer_fns.items()}
                cases["auto"] = keep("auto", lambda: linear_sum_assignment(c)[1])
                with single_thread():
                    times = timed_rounds(cases, repeat)
                    certs.append(certificate_seconds(c))
                med = {k: statistics.median(v) for k, v in times.items()}
                for k, v in med.items():
                    per.setdefault(k, []).append(v)
                best_seed = min((k for k in med if k != "auto"), key=lambda k: med[k],
                                default=None)
                if best_seed:
                    ratios.append(med["auto"] / med[best_seed])
                ref = total(c, np.asarray(outs["scipy"]))
                for name, col in outs.items():
                    col = np.asarray(col)
                    ok = np.unique(col).size == col.size
                    gap = (total(c, col) - ref) / max(abs(ref), 1e-300) if ok else float("nan")
                    gaps[name] = max(gaps.get(name, 0.0), gap)
            med = {k: statistics.median(v) for k, v in per.items()}
            peer_names = [k for k in peer_fns if k in med]
            best = min(peer_names, key=lambda k: med[k]) if peer_names else None
            ratio = med["auto"] / med[best] if best else float("nan")
            row = {"N": n, "family": fam, "fastest peer": best or "-",
                   "peer s": med[best] if best else float("nan")}
            for k in ("scipy", "lap.lapjv", "ortools"):
                row[k] = med[k] / med[best] if k in med and best else ""
            row["auto"] = ratio
            row["auto s"] = med["auto"]
            row["seed swing"] = max(ratios) / min(ratios) if ratios else float("nan")
            row["auto swing"] = max(per["auto"]) / min(per["auto"])
            row["via"] = "/".join(sorted(vias))
            row["cert %"] = 100.0 * statistics.median(certs) / med["auto"]
            row["fallbacks"] = f"{fallbacks}/{len(seeds)}"
            row["gap auto"] = gaps.get("auto", float("nan"))
            row["verdict"] = verdict(ratio)
            rows.append(row)
            print(f"# done matrix N={n} {fam}: auto {ratio:.3g}x {best}", file=sys.stderr,
                  flush=True)
    return rows


# --------------------------------------------------------------------------- guarded subprocesses
_CHILD_HEADER = textwrap.dedent("""
    import sys, time, json, resource
    sys.path.insert(0, {root!r})
    import numpy as np
""")


def run_guarded(code, timeout):
    """Run ``code`` in a fresh interpreter; its last stdout line is JSON. ``None`` on timeout."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    try:
        out = subprocess.run([sys.executable, "-c", _CHILD_HEADER.format(root=str(ROOT)) + code],
                             capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return None
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or [f"exit {out.returncode}"])[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def knn_rows(sizes, families, timeout):
    from optform.assignment._normalize import normalise
    from optform.assignment._sparse import _csr, first_graph

    rows = []
    for n in sizes:
        for fam in families:
            c, _ = instance(fam, n, 0)
            if c.shape[0] != c.shape[1]:
                continue  # lapmod needs a square problem
            prob = normalise(c)
            keys, r, cols, indptr = _csr(first_graph(prob, 16), n, n)
            ref = total(c, scipy_lsa(c)[1])
            t0 = time.perf_counter()
            res = solve_lsap(c, method="sparse")
            t_opt = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as tmp:
                f = pathlib.Path(tmp) / "g.npz"
                np.savez(f, indptr=indptr, cols=cols, data=c[r, cols], n=n)
                common = f"z = np.load({str(f)!r}); n = int(z['n']); indptr, cols, data = " \
                         "z['indptr'], z['cols'], z['data']\n"
                lapmod_code = common + textwrap.dedent("""
                    import lap
                    t0 = time.perf_counter()
                    _, x, _ = lap.lapmod(n, data, indptr, cols)
                    print(json.dumps({"s": time.perf_counter() - t0, "col": x.tolist()}))
                """)
                mwfbm_code = common + textwrap.dedent("""
                    from scipy.sparse import csr_array
                    from scipy.sparse.csgraph import min_weight_full_bipartite_matching
                    g = csr_array((data + 1e-300, cols, indptr), shape=(n, n))
                    t0 = time.perf_counter()
                    r, c = min_weight_full_bipartite_matching(g)
                    x = np.empty(n, int); x[r] = c
                    print(json.dumps({"s": time.perf_counter() - t0, "col": x.tolist()}))
                """)
                out = {}
                for name, code in (("lap.lapmod", lapmod_code), ("scipy mwfbm", mwfbm_code)):
                    if name == "lap.lapmod" and lap is None:
                        out[name] = "lap missing"
                        continue
                    got = run_guarded(code, timeout)
                    if got is None:
                        out[name] = f"timeout > {timeout} s"
                    elif "error" in got:
                        out[name] = "error: " + got["error"][:60]
                    else:
                        gap = (total(c, np.asarray(got["col"])) - ref) / abs(ref)
                        out[name] = f"{got['s']:.4g} s, gap {gap:.2e}"
            rows.append({"N": n, "family": fam, "graph pairs": int(keys.size),
                         "optform sparse (certified)": f"{t_opt:.4g} s, gap "
                         f"{(total(c, res.col_ind) - ref) / abs(ref):.2e}",
                         "lap.lapmod (graph only)": out["lap.lapmod"],
                         "scipy mwfbm (graph only)": out["scipy mwfbm"]})
            print(f"# done knn N={n} {fam}", file=sys.stderr, flush=True)
    return rows


def memory_rows(n, families, timeout):
    rows = []
    solvers = {"scipy": "from scipy.optimize import linear_sum_assignment as f\nrun = lambda c: f(c)",
               "optform auto": "from optform.assignment import solve_lsap\n"
                               "run = lambda c: solve_lsap(c, method='auto')"}
    if lap is not None:
        solvers["lap.lapjv"] = ("import lap\n"
                                "run = lambda c: lap.lapjv(c, extend_cost=c.shape[0] != c.shape[1])")
    if _ola is not None:
        solvers["ortools"] = "from benchmarks.bench_assignment import ortools_lsa as run"
    for fam in families:
        row = {"N": n, "family": fam, "matrix MiB": n * n * 8 / 2 ** 20}
        for name, setup in solvers.items():
            code = setup + textwrap.dedent(f"""
                from benchmarks.bench_assignment import instance
                run(instance({fam!r}, 40, 1)[0])          # compile / warm up on a small one
                c = instance({fam!r}, {n}, 0)[0]
                c = c.T.copy() if c.shape[0] > c.shape[1] else c
                def kib(key):
                    for line in open("/proc/self/status"):
                        if line.startswith(key):
                            return int(line.split()[1])
                open("/proc/self/clear_refs", "w").write("5")  # peak RSS := current RSS
                before = kib("VmRSS")
                run(c)
                print(json.dumps({{"mib": (kib("VmHWM") - before) / 1024}}))
            """)
            got = run_guarded(code, timeout)
            row[name] = ("timeout" if got is None else got.get("error", None) or got["mib"])
        rows.append(row)
        print(f"# done memory N={n} {fam}", file=sys.stderr, flush=True)
    return rows


def first_call_rows(n, timeout):
    rows = []
    for name, code in (
            ("scipy", "from scipy.optimize import linear_sum_assignment as f"),
            ("optform auto", "from optform.assignment import linear_sum_assignment as g\n"
                             "f = lambda c: g(c, method='auto')")):
        full = textwrap.dedent(f"""
            t0 = time.perf_counter()
            {code.replace(chr(10), chr(10) + '            ')}
            t1 = time.perf_counter()
            c = np.random.default_rng(0).random(({n}, {n}))
            t2 = time.perf_counter()
            f(c)
            t3 = time.perf_counter()
            f(c)
            t4 = time.perf_counter()
            print(json.dumps({{"import": t1 - t0, "first": t3 - t2, "second": t4 - t3}}))
        """)
        got = run_guarded(full, timeout)
        rows.append({"N": n, "solver": name, **(got or {"error": "timeout"})})
    return rows


# --------------------------------------------------------------------------- bottleneck
BOTTLENECK_LAYOUTS = ("2-D uniform", "clustered", "duplicated", "separated", "grid", "line",
                      "line (2-D, y = 0)")


def layout_points(layout, n, seed=0):
    """``(vehicles, slots)`` of a bottleneck layout (the matrix families' point sets)."""
    rng = np.random.default_rng(seed * 7919 + n)
    if layout == "2-D uniform":
        return rng.random((n, 2)), rng.random((n, 2))
    if layout == "line":
        return rng.random(n), rng.random(n)
    if layout == "line (2-D, y = 0)":
        return (np.stack([rng.random(n), np.zeros(n)], 1),
                np.stack([rng.random(n), np.zeros(n)], 1))
    fam = {"clustered": "clustered", "duplicated": "duplicated", "separated": "separated",
           "grid": "grid"}[layout]
    _, (p, g, _) = instance(fam, n, seed)
    return p, g


def bottleneck_rows(sizes, repeat, layouts=BOTTLENECK_LAYOUTS):
    rows = []
    for n in sizes:
        for layout in layouts:
            p, g = layout_points(layout, n)
            for cost in ("euclidean", "sqeuclidean"):
                cases = {"sum": lambda: assign(p, g, cost=cost),
                         "bottleneck": lambda: assign(p, g, cost=cost, objective="bottleneck")}
                reps = max(1, int(2e3 / n))
                with single_thread():
                    res = compare({k: looped(f, reps) for k, f in cases.items()}, repeat=repeat)
                med = {x["case"]: x["median_s"] / reps for x in res}
                b = cases["bottleneck"]()
                s_ = cases["sum"]()
                rows.append({"N": n, "points": layout, "cost": cost, "sum s": med["sum"],
                             "bottleneck s": med["bottleneck"],
                             "ratio": med["bottleneck"] / med["sum"],
                             "target (3x)": "met" if med["bottleneck"] <= 3 * med["sum"]
                             else "missed",
                             "longest": b.longest, "sum's longest": s_.longest,
                             "via": b.method + "/" + str(b.stats.get("tiebreak_method", "-")),
                             "certified": b.certified})
                print(f"# done bottleneck N={n} {layout} {cost}", file=sys.stderr, flush=True)
    return rows


# --------------------------------------------------------------------------- LP
def _linprog(c):
    import scipy.sparse as sp
    from scipy.optimize import linprog

    n = c.shape[0]
    e = n * n
    ar = np.arange(e)
    a = sp.vstack([sp.csr_array((np.ones(e), (np.repeat(np.arange(n), n), ar)), shape=(n, e)),
                   sp.csr_array((np.ones(e), (np.tile(np.arange(n), n), ar)), shape=(n, e))])
    return linprog(c.ravel(), A_eq=a, b_eq=np.ones(2 * n), bounds=(0, None), method="highs")


def lp_rows(sizes, repeat):
    rows = []
    for n in sizes:
        rng = np.random.default_rng(n)
        g = rng.random((n, 2))
        costs = [cdist(rng.random((n, 2)), g) for _ in range(repeat + 1)]
        lp = AssignmentLP(n, n)  # resolve="highspy": persistent model, fresh solves
        t0 = time.perf_counter()
        lp.solve(costs[0])
        first = time.perf_counter() - t0
        lpc = AssignmentLP(n, n, resolve="cvxpy")
        lpc.solve(costs[0])
        t_hs, t_cv, t_new, t_lp = [], [], [], []
        for c in costs[1:]:
            for store, fn in ((t_hs, lambda: lp.solve(c)), (t_cv, lambda: lpc.solve(c)),
                              (t_new, lambda: AssignmentLP(n, n).solve(c)),
                              (t_lp, lambda: _linprog(c))):
                t = time.perf_counter()
                fn()
                store.append(time.perf_counter() - t)
        hs, cv, new, lpg = (statistics.median(x) for x in (t_hs, t_cv, t_new, t_lp))
        rows.append({"N": n, "first solve s": first, "re-solve (kept model) s": hs,
                     "re-solve via cvxpy s": cv, "fresh AssignmentLP s": new, "linprog highs s": lpg,
                     "re-solve / fresh": hs / new, "re-solve / linprog": hs / lpg,
                     "never slower than fresh": "met" if hs <= new else "missed"})
        print(f"# done LP N={n}", file=sys.stderr, flush=True)
    return rows


def lp_thread_rows(n, calls, timeout):
    """Two threads x ``calls`` LP solves: HiGHS lock (default) against no lock (guarded)."""
    code = textwrap.dedent(f"""
        import threading, contextlib
        import optform.assignment._lp as L
        from optform.assignment import linear_sum_assignment
        if {{lock}} == 0:
            L.HIGHS_LOCK = contextlib.nullcontext()
        rng = np.random.default_rng(1)
        mats = [rng.random(({n}, {n})) for _ in range(4)]
        linear_sum_assignment(mats[0], method="lp")
        bad = []
        def work(k):
            for t in range({calls}):
                c = mats[(k + t) % 4]
                r, col = linear_sum_assignment(c, method="lp")
                from scipy.optimize import linear_sum_assignment as s
                if abs(c[r, col].sum() - c[s(c)].sum()) > 1e-9: bad.append(1)
        ths = [threading.Thread(target=work, args=(k,)) for k in range(2)]
        t0 = time.perf_counter()
        [t.start() for t in ths]; [t.join() for t in ths]
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        work(0); work(1)
        serial = time.perf_counter() - t0
        print(json.dumps({{"threads s": wall, "serial s": serial, "wrong": len(bad)}}))
    """)
    rows = []
    for name, flag in (("HiGHS lock (default)", 1), ("no lock", 0)):
        got = run_guarded(code.replace("{lock}", str(flag)), timeout)
        rows.append({"N": n, "solves": 2 * calls, "variant": name,
                     **(got or {"threads s": "timeout"})})
    return rows


# --------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="N = 64, 256, 2 seeds, 3 rounds; short sections")
    ap.add_argument("--json", action="store_true", help="print JSON rows")
    ap.add_argument("--sizes", default=None, help="comma-separated N for the matrix section")
    ap.add_argument("--families", default=None,
                    help="comma-separated families: " + ", ".join(FAMILIES))
    ap.add_argument("--seeds", type=int, default=None, help="seeds per (family, N)")
    ap.add_argument("--repeat", type=int, default=None, help="timed rounds per seed")
    ap.add_argument("--sections", default="matrix,memory,bottleneck,knn,first,lp")
    ap.add_argument("--timeout", type=float, default=60.0, help="guarded subprocess timeout, s")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    note = missing_peers_line()
    if note:
        print(note, file=sys.stderr)
    sections = set(args.sections.split(","))
    if args.quick:
        sizes, seeds, repeat = [64, 256], 2, 3
        knn_sizes, mem_n, b_sizes, lp_sizes = [64, 256], 256, [400], [64]
    else:
        sizes, seeds, repeat = list(GRID_SIZES), 3, 7
        knn_sizes, mem_n, b_sizes, lp_sizes = [64, 1024], 2048, [2000], [64, 256, 512]
    if args.sizes:
        sizes = [int(x) for x in args.sizes.split(",")]
    if args.seeds:
        seeds = args.seeds
    if args.repeat:
        repeat = args.repeat
    families = args.families.split(",") if args.families else list(GRID_FAMILIES)
    for fam in families:
        if fam not in FAMILIES:
            raise SystemExit(f"unknown family {fam!r}: expected one of {', '.join(FAMILIES)}")
    # compile the numba kernels outside the timings
    for fam in families:
        c, pts = instance(fam, 300, 99)
        for method in ("auto", "sparse", "auction"):
            solve_lsap(c, method=method)
        solve_lsap(c[:, :299])
        if pts is not None:
            assign(pts[0], pts[1], cost=pts[2])
            assign(pts[0], pts[1], cost=pts[2], objective="bottleneck")
    out = []
    if "matrix" in sections:
        rows = matrix_rows(sizes, families, list(range(seeds)), repeat)
        out.append(("matrix families: seconds of the fastest peer, others as ratios to it", rows))
    if "memory" in sections:
        rows = memory_rows(mem_n, families, args.timeout * 10)
        out.append(("extra peak RSS of one solve (MiB), fresh subprocess", rows))
    if "bottleneck" in sections:
        out.append(("bottleneck vs sum objective, assign from points (s)",
                    bottleneck_rows(b_sizes, repeat)))
    if "knn" in sections:
        rows = knn_rows(knn_sizes, [f for f in families if f in ("uniform", "points-2d", "clustered",
                                                               "duplicated", "rank-1")], args.timeout)
        out.append(("the same k-nearest graph given to lap.lapmod and scipy's "
                    "min_weight_full_bipartite_matching (guarded subprocesses)", rows))
    if "first" in sections:
        out.append(("first call in a fresh process (s)", first_call_rows(1024, args.timeout)))
    if "lp" in sections:
        out.append(("method='lp': re-solve of the kept model vs fresh solves and linprog (s)",
                    lp_rows(lp_sizes, 2 if args.quick else 3)))
        out.append(("method='lp' from two threads at once",
                    lp_thread_rows(48, 20, args.timeout * 5)))
    for title, rows in out:
        print_table(rows, title=title, as_json=args.json)
    if note and not args.json:
        print("\n" + note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
