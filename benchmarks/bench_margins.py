"""Benchmark: ``optform.analysis.margins`` with dense and sparse eigensolvers.

Ring and random geometric graphs at N in {10, 100, 1000, 10^4}; the law is the
displacement law with the default pinning (ones). Dense = LAPACK ``eigh``
(driver ``evd``) on ``L + A0``; sparse = ARPACK shift-invert above the
Gershgorin bound (``lambda_max``) and below zero (bottom, ``lambda_2``). Dense is
skipped at N = 10^4 (a dense ``eigh`` at N = 4096 took 14.6 s here; 10^4 is
~15x more work). Target: under 5 s at N = 10^4.

A second table times the sparse path with non-uniform pinning (every 5th vehicle
pinned), where the bottom eigenvalue needs its own shift-invert solve.

BLAS and OpenMP pools are pinned to one thread (threadpoolctl, via
``benchmarks/_runner.single_thread``). Topologies are built outside the timing.

Run: ``python benchmarks/bench_margins.py [--quick] [--json]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _runner import compare, print_table, single_thread  # noqa: E402

from optform.analysis import margins  # noqa: E402
from optform.graphs import random_geometric, ring  # noqa: E402

DENSE_MAX = 1000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 1000, one round")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    sizes = [10, 100, 1000] if args.quick else [10, 100, 1000, 10_000]
    repeat = 1 if args.quick else 3
    rows, rows_pin = [], []
    with single_thread():
        for family, build in (("ring", ring), ("rgg", lambda n: random_geometric(n, rng=1))):
            for n in sizes:
                g = build(n)
                cases = {"sparse": lambda g=g: margins(g, gain=1.0, method="sparse")}
                if n <= DENSE_MAX:
                    cases["dense"] = lambda g=g: margins(g, gain=1.0, method="dense")
                res = compare(cases, repeat=repeat, baseline="sparse", warmup=n <= 1000)
                ref = margins(g, gain=1.0, method="sparse")
                for r in res:
                    rows.append({"family": family, "n": n, **r,
                                 "lambda_max": ref.lambda_max, "tau_star": ref.max_sampling_period})
                if n == sizes[-1]:
                    pin = np.zeros(n)
                    pin[::5] = 1.0
                    res = compare({"sparse, a0 on every 5th": lambda g=g, pin=pin: margins(
                        g, gain=1.0, pinning=pin, method="sparse")}, repeat=1, warmup=False)
                    rows_pin += [{"family": family, "n": n, **r} for r in res]
                print(f"[bench_margins] {family} N={n} done", file=sys.stderr)
    print_table(rows, title="margins: dense vs sparse eigensolvers (default pinning)",
                as_json=args.json)
    print_table(rows_pin, title="margins: sparse, non-uniform pinning", as_json=args.json)
    worst = max(r["median_s"] for r in rows if r["n"] == sizes[-1] and r["case"] == "sparse")
    if not args.quick:
        print(f"\ntarget: sparse margins under 5 s at N = 10^4: worst {worst:.3g} s "
              f"({'met' if worst < 5 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
