"""Assignment solvers side by side (issue 4): scipy, lap, OR-Tools against optform.

Run from the repository root::

    python benchmarks/bench_assignment.py            # full: N = 8 ... 2048
    python benchmarks/bench_assignment.py --quick    # N = 8, 32, 128 (under a minute)
    python benchmarks/bench_assignment.py --json     # machine-readable rows

Instances: N vehicles and N slots uniform in the unit square (seeded), cost
Euclidean (eq 51) or squared. Peers get the dense cost matrix precomputed (the
``cdist`` row shows what building it costs); ``optform assign (points)``
starts from the points, so its time includes everything it does (k-d trees,
candidate graph, exact sparse solve, full dual certificate over all N^2 pairs).
OR-Tools needs integer costs: they are scaled to at most 1e7 and rounded
(timed), so its optimum can differ from the float optimum by the rounding
(the ``gap`` column). ``ratio`` is the median over the fastest peer's median
(peers: scipy, lap, OR-Tools). BLAS pools are pinned to one thread with
threadpoolctl (benchmarks/_runner.single_thread). Fast cases are timed over an
inner loop of calls so that microsecond medians are resolved.

A second table splits the LP (``method="lp"``) into build (cvxpy problem with
a Parameter cost and the sparse constraint matrix), cvxpy canonicalisation,
solver time, and the re-solve with a new cost, both through cvxpy's DPP path
and through the persistent highspy model.
"""

# ruff: noqa: B023  (the timed closures run inside the iteration that defines them)
from __future__ import annotations

import argparse
import pathlib
import sys
import time
import warnings

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.optimize import linear_sum_assignment as scipy_lsa  # noqa: E402
from scipy.spatial.distance import cdist  # noqa: E402

from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.assignment import AssignmentLP, assign, linear_sum_assignment  # noqa: E402

PEERS = ("scipy lsa", "lap.lapjv", "ortools LSA")


def _instance(n, seed, cost):
    rng = np.random.default_rng(seed)
    p, g = rng.random((n, 2)), rng.random((n, 2))
    return p, g, cdist(p, g, "sqeuclidean" if cost == "sqeuclidean" else "euclidean")


def _ortools(c):
    from ortools.graph.python import linear_sum_assignment as ola

    n = c.shape[0]
    scale = 1e7 / max(float(c.max()), 1e-300)
    ci = np.rint(c * scale).astype(np.int64).ravel()
    a = ola.SimpleLinearSumAssignment()
    a.add_arcs_with_cost(np.repeat(np.arange(n), n), np.tile(np.arange(n), n), ci)
    status = a.solve()
    if status != a.OPTIMAL:
        raise RuntimeError(f"OR-Tools status {status}")
    return np.array([a.right_mate(i) for i in range(n)])


def _linprog_sparse(c):
    import scipy.sparse as sp
    from scipy.optimize import linprog

    n = c.shape[0]
    e = n * n
    ar = np.arange(e)
    a = sp.vstack([sp.csr_array((np.ones(e), (np.repeat(np.arange(n), n), ar)), shape=(n, e)),
                   sp.csr_array((np.ones(e), (np.tile(np.arange(n), n), ar)), shape=(n, e))])
    res = linprog(c.ravel(), A_eq=a, b_eq=np.ones(2 * n), bounds=(0, None), method="highs")
    q = res.x.reshape(n, n)
    return q


def _looped(fn, reps):
    if reps == 1:
        return fn

    def run():
        for _ in range(reps):
            out = fn()
        return out
    return run


def solver_rows(sizes, costs, repeat, auction_max, lp_max, linprog_max):
    import lap

    rows = []
    for n in sizes:
        for cost in costs:
            p, g, c = _instance(n, 1000 + n, cost)
            _, c_opt = scipy_lsa(c)
            opt = c[np.arange(n), c_opt].sum()
            reps = max(1, int(2e5 / n**2))
            outputs = {}

            def keep(name, fn):
                def run():
                    out = fn()
                    outputs[name] = out
                    return out
                return run

            cases = {
                "scipy lsa": keep("scipy lsa", lambda: scipy_lsa(c)[1]),
                "lap.lapjv": keep("lap.lapjv", lambda: lap.lapjv(c)[1]),
                "ortools LSA": keep("ortools LSA", lambda: _ortools(c)),
                "optform auto (matrix)": keep(
                    "optform auto (matrix)", lambda: linear_sum_assignment(c, method="auto")[1]),
                "optform sparse (matrix)": keep(
                    "optform sparse (matrix)",
                    lambda: linear_sum_assignment(c, method="sparse")[1]),
                "optform assign (points)": keep(
                    "optform assign (points)", lambda: assign(p, g, cost=cost).slot_of),
                "cdist (matrix build)": lambda: cdist(p, g, cost),
            }
            if n <= auction_max:
                cases["optform auction"] = keep(
                    "optform auction", lambda: linear_sum_assignment(c, method="auction")[1])
            lps = {}
            if n <= lp_max:
                for solver in ("HIGHS", "CLARABEL"):
                    lp = AssignmentLP(n, n, solver=solver)
                    lp.solve(c)  # compile once; the timed calls are re-solves
                    lps[solver] = lp
                    name = f"optform lp {solver} re-solve"
                    cases[name] = keep(name, lambda lp=lp: lp.solve(c)[1])
            if n <= linprog_max:
                cases["scipy linprog highs (sparse LP)"] = keep(
                    "scipy linprog highs (sparse LP)", lambda: _linprog_sparse(c))
            timed = {k: (_looped(f, reps) if ("lp " not in k and "linprog" not in k) else f)
                     for k, f in cases.items()}
            r = repeat if n < 1024 else max(3, repeat // 2)
            with single_thread():
                res = compare(timed, repeat=r)
            peer_best = min(x["median_s"] for x in res if x["case"] in PEERS)
            for x in res:
                name = x["case"]
                per = reps if timed[name] is not cases[name] else 1
                med = x["median_s"] / per
                out = outputs.get(name)
                gap = integ = ""
                if out is not None:
                    out = np.asarray(out)
                    if out.ndim == 2:  # linprog returns Q
                        integ = float(np.abs(out - np.rint(out)).max())
                        col = out.argmax(axis=1)
                    else:
                        col = out
                        if name.startswith("optform lp"):
                            lp = lps[name.split()[2]]
                            integ = float(np.abs(lp.last_q - np.rint(lp.last_q)).max())
                        else:
                            integ = 0.0
                    perm = np.unique(col).size == n
                    gap = float(c[np.arange(n), col].sum() - opt) if perm else float("nan")
                rows.append({"N": n, "cost": cost, "case": name, "median_s": med,
                             "ratio_to_fastest_peer": (x["median_s"] / per) / (peer_best / reps),
                             "gap": gap, "max|Q-round(Q)|": integ})
            print(f"# done N={n} {cost}", file=sys.stderr, flush=True)
    return rows


def lp_rows(sizes, clarabel_max):
    rows = []
    for n in sizes:
        for solver in ("HIGHS", "CLARABEL"):
            if solver == "CLARABEL" and n > clarabel_max:
                continue
            p, g, c = _instance(n, 2000 + n, "euclidean")
            t0 = time.perf_counter()
            lp = AssignmentLP(n, n, solver=solver, resolve="cvxpy")
            build = time.perf_counter() - t0
            lp.solve(c)
            first = dict(lp.timings)
            rng = np.random.default_rng(n)
            cv = []
            k = 3 if n <= 128 else 1
            for _ in range(k):
                lp.solve(cdist(rng.random((n, 2)), g))
                cv.append(dict(lp.timings))
            row = {"N": n, "solver": solver, "build_s": build,
                   "canonicalise_s": first["compile"], "first_solver_s": first["solver"],
                   "resolve_cvxpy_s": float(np.median([t["total"] for t in cv])),
                   "cvxpy_outside_share": float(np.median([1 - t["solver"] / t["total"]
                                                           for t in cv]))}
            if solver == "HIGHS":
                hs = []
                lp2 = AssignmentLP(n, n, solver="HIGHS", resolve="highspy")
                lp2.solve(c)
                lp2.solve(c)  # loads the persistent model
                for _ in range(k):
                    lp2.solve(cdist(rng.random((n, 2)), g))
                    hs.append(dict(lp2.timings))
                row["resolve_highspy_s"] = float(np.median([t["total"] for t in hs]))
                row["highspy_outside_share"] = float(np.median([1 - t["solver"] / t["total"]
                                                                for t in hs]))
            else:
                row["resolve_highspy_s"] = ""
                row["highspy_outside_share"] = ""
            rows.append(row)
            print(f"# done LP N={n} {solver}", file=sys.stderr, flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 8, 32, 128 only (< 1 minute)")
    ap.add_argument("--json", action="store_true", help="print JSON rows")
    ap.add_argument("--sizes", default=None,
                    help="comma-separated N for the solver table only (skips the LP table)")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    # compile the numba kernels outside the timings
    pw, gw, cw = _instance(40, 0, "euclidean")
    linear_sum_assignment(cw, method="sparse")
    linear_sum_assignment(cw, method="auction")
    assign(pw, gw, method="sparse")
    if args.sizes:
        sizes = [int(x) for x in args.sizes.split(",")]
        rows = solver_rows(sizes, ["euclidean", "sqeuclidean"], 5, auction_max=1024,
                           lp_max=128, linprog_max=128)
        print_table(rows, title="assignment solvers (median seconds per solve)",
                    as_json=args.json)
        return 0
    if args.quick:
        sizes, repeat = [8, 32, 128], 3
        rows = solver_rows(sizes, ["euclidean", "sqeuclidean"], repeat, auction_max=128,
                           lp_max=32, linprog_max=32)
        lrows = lp_rows([8, 64], clarabel_max=64)
    else:
        sizes, repeat = [8, 32, 128, 512, 1024, 2048], 5
        rows = solver_rows(sizes, ["euclidean", "sqeuclidean"], repeat, auction_max=1024,
                           lp_max=128, linprog_max=128)
        lrows = lp_rows([8, 32, 64, 128, 256, 512], clarabel_max=256)
    print_table(rows, title="assignment solvers (median seconds per solve)", as_json=args.json)
    print_table(lrows, title="method='lp' phases (seconds)", as_json=args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
