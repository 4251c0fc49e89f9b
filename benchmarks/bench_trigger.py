"""Trigger-time roots and self-triggered simulation throughput (issue 3).

Run: ``python benchmarks/bench_trigger.py [--quick] [--json]``

* roots: :func:`optform.comm.next_trigger_time` on 1e6 random quadratics, next to a
  plain numpy version (the textbook ``(-B + sqrt(B^2 - 4AC)) / 2A`` with the same case
  masks; it loses the root to cancellation when ``|4AC| << B^2``). Target <= 50 ns/root.
* simulation: surfacings per second of the reference heap loop for the ``relative``
  and ``dfj`` rules on a ring, N in {4, 100, 10^4} (N = 10^4 on a short horizon).

BLAS/OpenMP pools are pinned to one thread (threadpoolctl) for every case.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import optform  # noqa: E402
from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.comm import SelfTriggered, next_trigger_time  # noqa: E402


def naive_roots(a, b, c):
    """Plain numpy: textbook root with the same case analysis (not cancellation-free)."""
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        lin = -c / b
        quad = (-b - np.sqrt(disc)) / (2 * a)
        quad = np.where(a > 0, (-b + np.sqrt(np.maximum(disc, 0))) / (2 * a), quad)
    r = np.where(a == 0, np.where(b > 0, lin, np.inf), quad)
    r = np.where((a < 0) & ((b <= 0) | (disc <= 0)), np.inf, r)
    return np.where(c > 0, 0.0, r)


def bench_roots(m, repeat):
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, m))
    rows = compare({"next_trigger_time": lambda: next_trigger_time(a, b, c),
                    "naive numpy": lambda: naive_roots(a, b, c)},
                   repeat=repeat, baseline="naive numpy")
    for r in rows:
        r["ns_per_root"] = r["median_s"] / m * 1e9
    return rows


def bench_sim(sizes, quick):
    rows = []
    for n in sizes:
        horizon = {4: 30.0, 100: 10.0}.get(n, 0.2 if quick else 0.5)
        if quick:
            horizon = min(horizon, 3.0)
        rng = np.random.default_rng(1)
        x0 = rng.uniform(-5, 5, n)
        for rule in ("relative", "dfj"):
            sc = optform.Scenario(topology=optform.graphs.named("ring", n),
                                  formation=np.zeros(n), pinning=0.0, initial=x0,
                                  horizon=horizon, samples=51,
                                  communication=SelfTriggered(rule))
            t0 = time.perf_counter()
            res = optform.simulate(sc, progress=False)
            wall = time.perf_counter() - t0
            rows.append({"name": f"{rule} ring N={n} (T={horizon:g} s)",
                         "surfacings": res.stats["surfacings"], "wall_s": wall,
                         "surfacings_per_s": res.stats["surfacings"] / wall})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with single_thread():
        m = 100_000 if args.quick else 1_000_000
        roots = bench_roots(m, 3 if args.quick else 7)
        print_table(roots, title=f"trigger roots, {m} quadratics", as_json=args.json)
        if not args.json:
            for r in roots:
                print(f"  {r['case']}: {r['ns_per_root']:.1f} ns/root")
        sizes = (4, 100, 10_000)
        sim = bench_sim(sizes, args.quick)
        if args.json:
            import json
            print(json.dumps(sim, indent=2))
        else:
            print("\nself-triggered throughput (reference heap loop)")
            for r in sim:
                print(f"  {r['name']:<34} {r['surfacings']:>8d} surfacings  "
                      f"{r['wall_s']:8.2f} s  {r['surfacings_per_s']:10.0f} /s")


if __name__ == "__main__":
    main()
