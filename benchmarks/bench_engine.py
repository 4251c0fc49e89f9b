"""Engine benchmark (issue 2): the exact event-driven engine against fixed-step
Euler (dense and sparse) and scipy's solve_ivp on the same sampled-data system.

System: a ring of N vehicles (1-D, displacement law ``M = L + I``, stationary
formation ``x_f,i = i``), individual surfacing periods drawn on a 0.01 s tick grid
in [0.5, 1.5] s with random offsets in [0, 1.5] s (seeded), every vehicle also
surfaces at t = 0. ``K = 0.9 / (tau_max max_i M_ii)`` so ``tau_i < 1/(K n_i)``.

Peers (timed side by side, interleaved, BLAS/OpenMP pinned to one thread with
threadpoolctl via ``benchmarks._runner.single_thread``):

* ``compiled``   optform.simulate(engine="compiled") (numba kernel), warmed up;
* ``reference``  optform.simulate(engine="reference") (plain Python heap loop);
* ``euler-dense`` / ``euler-sparse``  x += dt u, dt = 1e-3, held u updated at the
  surfacing steps (all surfacing times lie on the step grid: 0.01 = 10 dt) from
  ``-K M (x - x_f)`` with a dense ndarray or a scipy.sparse CSR ``M``;
* ``solve_ivp``  RK45 (rtol 1e-10, atol 1e-12) between consecutive surfacing
  times with the held controls as a constant right-hand side.

The exact solution is the compiled engine's events table; it is cross-checked
against the reference loop (N <= 512), against an independent numpy event loop
(benchmarks/_exact_reference.py, every N) and, for a common period, against the
recursion ``e_{k+1} = (I - tau K M) e_k``. Errors are max |x - x_exact| over 11
times in [0, horizon].

Then the throughput target: >= 5e5 vehicle surfacings per second at N = 1e4 with
degree <= 6 (ring, and a circulant graph of degree 6), exact trajectories:
``stats["surfacings"]`` (deployment at t = 0 not counted) over the wall time of
the whole ``simulate`` call (Result included), after a numba warm-up. A
cProfile breakdown of one such call follows.

Run::

    PYTHONPATH=. python benchmarks/bench_engine.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import optform  # noqa: E402
from benchmarks._exact_reference import (  # noqa: E402
    common_period_recursion,
    event_loop,
    positions_from_events,
    tick_timetable,
)
from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.comm import CommonPeriod, IndividualPeriods  # noqa: E402
from optform.graphs import Topology, ring  # noqa: E402

UNIT = 0.01          # s per tick
DT = 1e-3            # Euler step
STEPS_PER_TICK = 10  # UNIT / DT
TARGET = 5e5         # surfacings per second at N = 1e4


# ---------------------------------------------------------------------- problem
def circulant(n: int, reach: int = 3) -> Topology:
    """Ring with chords to the ``reach`` nearest on each side (degree ``2 reach``)."""
    i = np.arange(n)
    edges = np.concatenate([np.column_stack([i, (i + r) % n]) for r in range(1, reach + 1)])
    return Topology.from_edges(n, edges, name=f"circulant{n}r{reach}")


class Problem:
    """One benchmark instance: scenario plus the raw data the peers need."""

    def __init__(self, n: int, horizon: float, seed: int = 0, topology: Topology | None = None,
                 samples: int = 401):
        rng = np.random.default_rng(seed)
        self.n, self.horizon = n, horizon
        self.topology = topology if topology is not None else ring(n)
        self.per_ticks = rng.integers(50, 151, n)           # 0.50 .. 1.50 s
        self.off_ticks = rng.integers(0, 151, n)            # 0.00 .. 1.50 s
        self.m = sp.csr_array(self.topology.laplacian(sparse=True) + sp.identity(n))
        self.gain = 0.9 / (self.per_ticks.max() * UNIT * self.m.diagonal().max())
        self.xf = np.arange(n, dtype=float)
        self.x0 = self.xf + rng.normal(0.0, 1.0, n)
        self.hor_ticks = int(round(horizon / UNIT))
        self.scenario = optform.Scenario(
            topology=self.topology, formation=self.xf, initial=self.x0, law="displacement",
            gain=self.gain,
            communication=IndividualPeriods(tuple(self.per_ticks * UNIT),
                                            tuple(self.off_ticks * UNIT)),
            horizon=horizon, samples=samples, seed=seed, name=f"bench{n}")
        self.ticks, self.vehicles = tick_timetable(self.per_ticks, self.off_ticks,
                                                   self.hor_ticks)
        self.t_eval = np.linspace(0.0, horizon, 11)

    # ------------------------------------------------------------ optform peers
    def run_optform(self, engine: str):
        return optform.simulate(self.scenario, engine=engine, progress=False)

    def eval_result(self, res):
        ev = res.events
        return positions_from_events(ev.time, ev.vehicle, ev.position, ev.velocity,
                                     self.x0, self.t_eval)

    # ------------------------------------------------------------ Euler
    def _surfacing_steps(self):
        """Per step index: the vehicles whose held velocity is updated there."""
        bounds = np.flatnonzero(np.r_[True, self.ticks[1:] != self.ticks[:-1], True])
        return {int(self.ticks[bounds[g]]) * STEPS_PER_TICK: self.vehicles[bounds[g]:bounds[g + 1]]
                for g in range(bounds.size - 1)}

    def run_euler(self, dense: bool):
        m = self.m.toarray() if dense else self.m
        upd = self._surfacing_steps()
        eval_steps = {int(round(t / DT)): r for r, t in enumerate(self.t_eval)}
        out = np.empty((self.t_eval.size, self.n))
        x = self.x0.copy()
        u = np.zeros(self.n)
        n_steps = int(round(self.horizon / DT))
        for s in range(n_steps + 1):
            if s in eval_steps:
                out[eval_steps[s]] = x
            grp = upd.get(s)
            if grp is not None:
                v = -self.gain * (m @ (x - self.xf))
                u[grp] = v[grp]
            if s < n_steps:
                x += DT * u
        return out

    # ------------------------------------------------------------ solve_ivp
    def run_ivp(self):
        bounds = np.flatnonzero(np.r_[True, self.ticks[1:] != self.ticks[:-1], True])
        groups = {int(self.ticks[bounds[g]]): self.vehicles[bounds[g]:bounds[g + 1]]
                  for g in range(bounds.size - 1)}
        evals = {int(round(t / UNIT)): r for r, t in enumerate(self.t_eval)}
        stops = sorted(set(groups) | set(evals))
        x = self.x0.copy()
        u = np.zeros(self.n)
        out = np.empty((self.t_eval.size, self.n))
        for a, tick in enumerate(stops):
            if tick in evals:
                out[evals[tick]] = x
            grp = groups.get(tick)
            if grp is not None:
                u[grp] = -self.gain * (self.m[grp] @ (x - self.xf))
            if a + 1 < len(stops):
                held = u.copy()
                sol = solve_ivp(lambda t, y, h=held: h, (tick * UNIT, stops[a + 1] * UNIT), x,
                                method="RK45", rtol=1e-10, atol=1e-12)
                x = sol.y[:, -1].copy()
        return out

    # ------------------------------------------------------------ independent exact
    def run_independent(self):
        t, v, xx, uu = event_loop(self.m, self.gain, self.x0, self.xf, self.ticks,
                                  self.vehicles, UNIT)
        return positions_from_events(t, v, xx, uu, self.x0, self.t_eval)


# ---------------------------------------------------------------------- sections
def common_period_check(n=64, tau=0.3, steps=30):
    """Compiled and reference engines against e_{k+1} = (I - tau K M) e_k."""
    pb = Problem(n, 1.0)
    sc = pb.scenario.replace(communication=CommonPeriod(tau), horizon=tau * steps)
    e = common_period_recursion(pb.m, pb.gain, tau, pb.x0 - pb.xf, steps)
    tk = np.arange(steps + 1) * tau
    rows = []
    for engine in ("compiled", "reference"):
        res = optform.simulate(sc, engine=engine, progress=False)
        got = res.positions_at(tk)[:, :, 0] - pb.xf
        rows.append({"engine": engine, "N": n, "tau": tau, "steps": steps,
                     "max_abs_err_vs_recursion": float(np.max(np.abs(got - e)))})
    return rows


def side_by_side(sizes, horizon, repeat, ref_max_n, dense_max_n):
    rows = []
    for n in sizes:
        pb = Problem(n, horizon)
        res = pb.run_optform("compiled")
        exact = pb.eval_result(res)
        surf = res.stats["surfacings"]
        cases = {"compiled": lambda pb=pb: pb.run_optform("compiled")}
        outputs = {"compiled": exact}
        if n <= ref_max_n:
            cases["reference"] = lambda pb=pb: pb.run_optform("reference")
            outputs["reference"] = pb.eval_result(pb.run_optform("reference"))
        if n <= dense_max_n:
            cases["euler-dense"] = lambda pb=pb: pb.run_euler(True)
            outputs["euler-dense"] = pb.run_euler(True)
        cases["euler-sparse"] = lambda pb=pb: pb.run_euler(False)
        outputs["euler-sparse"] = pb.run_euler(False)
        cases["solve_ivp"] = pb.run_ivp
        outputs["solve_ivp"] = pb.run_ivp()
        cases["numpy-events"] = pb.run_independent
        outputs["numpy-events"] = pb.run_independent()
        timing = compare(cases, repeat=repeat, baseline="compiled", warmup=False)
        for r in timing:
            err = float(np.max(np.abs(outputs[r["case"]] - exact)))
            rows.append({"N": n, "case": r["case"], "median_s": r["median_s"],
                         "ratio_to_compiled": r["ratio"], "surfacings": surf,
                         "surf_per_s": surf / r["median_s"], "max_err_vs_exact": err})
        print(f"[bench_engine] N={n} done", file=sys.stderr)
    return rows


def throughput(n, horizons, repeat, graphs=("ring", "circulant6")):
    rows = []
    for gname in graphs:
        topo = ring(n) if gname == "ring" else circulant(n, 3)
        for h in horizons:
            pb = Problem(n, h, topology=topo)
            pb.run_optform("compiled")  # warm (numba compile is cached, this warms caches)
            walls, inner, surf = [], [], None
            for _ in range(repeat):
                t0 = time.perf_counter()
                res = pb.run_optform("compiled")
                walls.append(time.perf_counter() - t0)
                inner.append(res.stats["wall_time_s"])
                surf = res.stats["surfacings"]
            w = statistics.median(walls)
            rows.append({"graph": gname, "N": n, "max_degree": int(np.max(topo.degrees)),
                         "horizon_s": h, "surfacings": surf, "samples_T": int(res.t.size),
                         "simulate_s": w, "stats_wall_s": statistics.median(inner),
                         "surf_per_s": surf / w,
                         "surf_per_s_stats_wall": surf / statistics.median(inner),
                         "target_met": bool(surf / w >= TARGET)})
    return rows


PROFILE_KEYS = {
    "timetable: as_ticks (Fraction per value)": ("_surfacing.py", "as_ticks"),
    "timetable: _timetable (numpy)": ("_models.py", "_timetable"),
    "EngineState.__init__": ("_state.py", "__init__"),
    "kernel run_timetable (numba)": ("_kernel.py", "run_timetable"),
    "_run_compiled total (kernel + setup + sample grid)": ("_engine.py", "_run_compiled"),
    "Formation.positions (references at samples)": ("_formation.py", "positions"),
    "Lyapunov V at samples (engine.py genexpr)": ("_engine.py", "<genexpr>"),
    "Result.build (stats, exact trajectory)": ("_result.py", "build"),
    "simulate total": ("_engine.py", "simulate"),
}


def profile_breakdown(n, horizon, topology=None):
    pb = Problem(n, horizon, topology=topology)
    pb.run_optform("compiled")
    prof = cProfile.Profile()
    prof.enable()
    res = pb.run_optform("compiled")
    prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    rows = []
    for label, (fname, func) in PROFILE_KEYS.items():
        cum = sum(v[3] for k, v in st.stats.items() if k[0].endswith(fname) and k[2] == func)
        rows.append({"part": label, "cumtime_s": cum})
    total = rows[-1]["cumtime_s"]
    for r in rows:
        r["share"] = r["cumtime_s"] / total if total else float("nan")
    rows.append({"part": f"(N={n}, horizon={horizon}, surfacings={res.stats['surfacings']}, "
                         f"samples T={res.t.size}; cProfile overhead included)",
                 "cumtime_s": float("nan"), "share": float("nan")})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run (< 1 min)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    args = ap.parse_args(argv)
    if args.quick:
        sizes, horizon, repeat = (4, 64, 512), 3.0, 2
        tp_horizons, tp_repeat = (5.0, 20.0), 2
        graphs = ("circulant6",)
        ref_max_n, dense_max_n = 64, 512
    else:
        sizes, horizon, repeat = (4, 64, 512, 4096), 5.0, 5
        tp_horizons, tp_repeat = (5.0, 20.0, 100.0), 3
        graphs = ("ring", "circulant6")
        ref_max_n, dense_max_n = 512, 4096
    out = {}
    t_start = time.perf_counter()
    with single_thread():
        # numba compile (cached on disk) outside every timing
        optform.simulate(Problem(8, 2.0).scenario, engine="compiled", progress=False)
        out["common_period_check"] = common_period_check()
        out["side_by_side"] = side_by_side(sizes, horizon, repeat, ref_max_n, dense_max_n)
        out["throughput"] = throughput(10_000, tp_horizons, tp_repeat, graphs)
        out["profile"] = profile_breakdown(10_000, tp_horizons[-1], circulant(10_000, 3))
    out["meta"] = {"quick": args.quick, "blas_threads": 1, "horizon_side_by_side": horizon,
                   "repeat": repeat, "target_surf_per_s": TARGET,
                   "target_met": all(r["target_met"] for r in out["throughput"]),
                   "elapsed_s": time.perf_counter() - t_start}
    if args.json:
        print(json.dumps(out, default=float))
        return 0
    print("BLAS/OpenMP pinned to 1 thread (threadpoolctl). Ring, 1-D, displacement law, "
          f"individual periods in [0.5, 1.5] s on a {UNIT} s grid, horizon {horizon} s.")
    print_table(out["common_period_check"],
                title="common period: engine vs e_{k+1} = (I - tau K M) e_k")
    print_table(out["side_by_side"], title="side by side (median of "
                f"{repeat}; error vs the compiled engine's exact trajectory)")
    print_table(out["throughput"],
                title=f"throughput at N = 1e4 (target {TARGET:.0e} surfacings/s)")
    print_table(out["profile"], title="where the time goes (one compiled simulate, cProfile)")
    print(f"\ntarget met: {out['meta']['target_met']}; elapsed {out['meta']['elapsed_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
