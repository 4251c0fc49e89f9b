"""The compiled self-triggered loop of a source tree on the cases of ``bench_trigger.bench_sim``
(same rules, graphs and starts), for side-by-side comparisons of two checkouts.

Run: ``python benchmarks/bench_trigger_vs.py TREE`` (TREE: the root of a checkout, whose
``optform`` is imported) prints one JSON object, case -> events after the deployment per
CPU second of the whole ``simulate`` call (best of k; CPU time, so that the other jobs of a
shared machine move it less than wall time). Alternate two trees in turn and take the
median of the per-pair ratios (``benchmarks/README.md``, issue 21).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

#: (N, horizon s, repetitions): the sizes of bench_sim, shorter horizons at N >= 100
CASES = [(4, 30.0, 15), (100, 5.0, 3), (10_000, 0.1, 2)]


def main(root: Path) -> dict:
    sys.path.insert(0, str(root))
    sys.path.insert(0, str(root / "benchmarks"))
    from bench_trigger import SIM_RULES, _circulant

    import optform
    from benchmarks._runner import single_thread
    from optform.graphs import named

    if not optform.__file__.startswith(str(root)):
        raise SystemExit(f"optform was imported from {optform.__file__}, not from {root}")
    out = {}
    with single_thread():
        for n, horizon, reps in CASES:
            topo = named("ring", n) if n <= 4 else _circulant(n)
            x0 = np.random.default_rng(1).uniform(-5, 5, n)
            for name, factory in SIM_RULES.items():
                sc = optform.Scenario(topology=topo, formation=np.zeros(n), pinning=0.0,
                                      initial=x0, horizon=horizon, samples=51,
                                      communication=factory())
                optform.simulate(sc.replace(horizon=min(horizon, 0.02)), progress=False,
                                 engine="compiled")  # compile or load the loop
                best = np.inf
                for _ in range(reps):
                    t0 = time.process_time()
                    res = optform.simulate(sc, progress=False, engine="compiled")
                    best = min(best, time.process_time() - t0)
                out[f"{name}/{n}"] = (len(res.events) - n) / best
    return out


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]).resolve())))
