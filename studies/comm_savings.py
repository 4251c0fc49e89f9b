"""Communication savings across the topology atlas, as fronts of surfacings against error.

What [P] promises: self-triggered surfacing needs fewer surfacings than a schedule for
the same precision. What this study measures, cell by cell: for every seed, the fronts
of :func:`optform.analysis.compare_schedules` (every rule of
:data:`optform.analysis.DEFAULT_RULES` that is registered over ``ATLAS_GRID``, the
common period and individual periods over their periods at 8 phase offsets, and the
oracle when one is registered), under one information model; and from them, per rule
family,

* the saving ``S_schedule(e) / S_rule(e)`` of the rule's CERTIFIED front against the
  best schedule front: its median over the error range both cover (over ``log e``) and
  its value at the three named levels (0.5 %, 1 % and 5 % of the formation's radius);
* the oracle ratio ``S_rule(e) / S_oracle(e)`` (the price of not listening).

Cells (``cells()``): ring, path, star, complete and random geometric graphs of
N = 4, 10, 50 and [P]'s Fig 3 graph (N = 5; the random graph drawn once per cell, seed
0, so that a cell is one closed loop and one set of verdicts), times three classes
(``CLASSES``), all 2-D polygons of radius R = 2 m, displacement law, every vehicle
pinned (M = L + I), K = 0.5, 30 s, error over [T/3, T]:

* ``uniform``: a uniform transient, x0 ~ U(-5, 5)^2 per seed, stationary formation;
* ``sawtooth``: the same on [P] Fig 16's sawtooth (0.5 m/s, amplitude 4 m, 10 s legs)
  under the information model ``"turns"`` (every scheme surfaces at the turns);
* ``displaced``: a local disturbance: the formation converged, one vehicle (``seed mod
  N``) displaced by R in a direction drawn per seed.

Every (cell, seed) is one task of an executor (``serial``, ``processes`` or ``dask``,
:mod:`optform.sweep`), stored as one row of ``comm_savings.sqlite`` as it finishes
(:class:`optform.sweep.ResultStore`); ``resume=True`` skips the rows already stored,
so a killed run loses nothing finished. Verdicts come from
:func:`optform.analysis.certify_trigger`, once per cell (the first seed computes them
in this process; the other seeds reuse them: a verdict depends on the closed loop and
the rule, not on the initial state).

Measured: not yet at 50 seeds with fronts. The former atlas (each rule against
schedules tuned to its own error, ``optform`` before the fronts) is superseded: its
criterion hinged on where a schedule's samples fell against the turns. ``estimate()``
gives the cost of the full run from the quick one.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import optform
from optform.analysis import (
    EPSILON_FRACTION,
    CommonPeriodFamily,
    IndividualPeriodsFamily,
    RuleFamily,
    compare_schedules,
    default_rule_families,
)
from optform.formation import Formation, Sawtooth, polygon
from optform.graphs import named

from ._common import plt, prepare_out, write_outputs
from ._sweep_common import write_csv

NAME = "comm_savings"
GAIN = 0.5
RADIUS = 2.0
HORIZON = 30.0
LEG = 10.0
GRAPHS = ("ring", "path", "star", "complete", "random_geometric")
SIZES = (4, 10, 50)
CLASSES = ("uniform", "sawtooth", "displaced")
#: the rules' grid in the atlas: sigma, dead bands in units of 1 % of R (0: none) and kappa
#: (the promise rule): fewer points than the demo's, the same span of errors
ATLAS_EPSILON_FACTORS = (0.0, 1 / 16, 1 / 4, 1.0, 4.0)
ATLAS_GRID = {"sigma": (0.5, 0.9),
              "epsilon": tuple(f * EPSILON_FRACTION * RADIUS for f in ATLAS_EPSILON_FACTORS),
              "kappa": (1.0, 2.0, 4.0)}
#: schedule families of the atlas: 12 periods, refined 4 rounds where the error jumps 2x
FAMILIES = (CommonPeriodFamily(count=12, refine=4), IndividualPeriodsFamily(count=12, refine=4))
#: (graph, N) -> {rule: reason}: grid points left out (without a dead band the hub rule on
#: the complete graph of 50 takes 143 s a run and 2.6 million surfacings)
EXCLUDED = {("complete", 50): {"hub": "no dead band: one run 143 s, 2.6 million surfacings"}}
#: certify_trigger's options per rule point (its proof decides; 2 Monte Carlo runs falsify)
CERTIFY = {"trials": 2, "horizon": 15.0, "rng": 0}
#: the information model of the moving class
MODEL = {"uniform": "turns", "sawtooth": "turns", "displaced": "turns"}


def cells(quick: bool = False) -> list[tuple[str, int, str]]:
    """``(graph, N, class)`` of every cell (quick: 4 small cells for CI)."""
    if quick:
        return [("ring", 4, "uniform"), ("ring", 4, "displaced"), ("star", 5, "uniform"),
                ("path", 4, "sawtooth")]
    graphs = [(g, n) for g in GRAPHS for n in SIZES] + [("figure3", 5)]
    return [(g, n, c) for g, n in graphs for c in CLASSES]


def plan(quick: bool) -> dict:
    """What the study runs."""
    return {"cells": cells(quick), "seeds": 2 if quick else 50,
            "horizon": 12.0 if quick else HORIZON, "leg": 5.0 if quick else LEG}


def cell_name(graph: str, n: int, kind: str) -> str:
    return f"{graph}{n}_{kind}"


def cell_scenario(graph: str, n: int, kind: str, seed: int, horizon: float = HORIZON,
                  leg: float = LEG) -> optform.Scenario:
    """The scenario of one cell and seed (see the module docstring)."""
    topo = named(graph) if graph == "figure3" else (
        named(graph, n, rng=0) if graph == "random_geometric" else named(graph, n))
    n = topo.n
    path = Sawtooth(speed=0.5, amplitude=4.0, leg=leg) if kind == "sawtooth" else None
    form = Formation(polygon(n, RADIUS), path)
    rng = np.random.default_rng(seed)
    if kind == "displaced":
        x0 = form.positions(0.0).copy()
        angle = rng.uniform(0.0, 2 * math.pi)
        x0[seed % n] += RADIUS * np.array([math.cos(angle), math.sin(angle)])
    else:
        x0 = rng.uniform(-5.0, 5.0, (n, 2))
    return optform.Scenario(topology=topo, formation=form, initial=x0, gain=GAIN,
                            horizon=horizon, samples=int(5 * horizon) + 1, seed=seed,
                            name=f"{NAME}_{cell_name(graph, n, kind)}_s{seed}")


def rule_families(graph: str, n: int) -> list:
    """The rule families of a cell (``EXCLUDED`` grid points left out)."""
    out = []
    for fam in default_rule_families():
        grid = dict(ATLAS_GRID)
        if fam.rule in EXCLUDED.get((graph, n), {}):
            grid["epsilon"] = tuple(e for e in grid["epsilon"] if e > 0)
        out.append(RuleFamily(fam.rule, grid=grid))
    return out


def _seed(item) -> tuple[dict, dict]:
    """One (cell, seed): its comparison reduced to the savings per rule family, and the
    verdict cache it used (``item = (graph, n, kind, seed, horizon, leg, verdicts)``)."""
    graph, n, kind, seed, horizon, leg, verdicts = item
    t0 = time.perf_counter()
    sc = cell_scenario(graph, n, kind, seed, horizon, leg)
    cmp = compare_schedules(sc, rules=rule_families(graph, n), baselines=FAMILIES,
                            information_model=MODEL[kind], certify_options=CERTIFY,
                            verdicts=verdicts, keep_results=False)
    fams = {}
    for s in cmp.savings():
        if s["front"] != "certified" or s["against"] != "best schedule":
            continue
        fams[s["rule"]] = {k: s[k] for k in ("kind", "listening", "error_range", "median",
                                              "min", "max", "below_fraction", "levels",
                                              "oracle_ratio")}
    stats = {"cell": cell_name(graph, sc.n, kind), "graph": graph, "n": int(sc.n),
             "kind": kind, "families": fams, "headline": cmp.headline(), "levels": cmp.levels,
             "rule_points": len(cmp.rule_rows()), "schedule_points": len(cmp.schedule_rows()),
             "certified_points": sum(r.verdict == "CERTIFIED" for r in cmp.rule_rows()),
             "simulations": cmp.scenario["simulations"], "notes": list(cmp.notes)}
    row = {"key": f"{NAME}:{stats['cell']}:s{seed}", "sweep": NAME, "seed": seed,
           "params": {"cell": stats["cell"]}, "status": "ok", "stats": stats,
           "wall_time_s": time.perf_counter() - t0}
    return row, verdicts


def seed_row(item) -> dict:
    """One (cell, seed) as a store row (an executor task; see :func:`_seed`)."""
    return _seed(item)[0]


def run_atlas(out: Path, p: dict, seeds: list[int], resume: bool, executor, workers,
              log) -> dict:
    """Every (cell, seed) not yet stored, into ``out/comm_savings.sqlite``."""
    from optform.sweep import ResultStore, executor_from_name

    db = out / f"{NAME}.sqlite"
    if not resume:
        for suffix in ("", "-wal", "-shm"):
            f = Path(str(db) + suffix)
            if f.exists():
                f.unlink()
    ex = executor_from_name(executor or "serial", workers=workers)
    t0 = time.perf_counter()
    ran = 0
    with ResultStore(db) as st:
        done = st.keys("ok", sweep=NAME)
        todo = []
        for g, n, kind in p["cells"]:
            cell = cell_name(g, named(g).n if g == "figure3" else n, kind)
            missing = [s for s in seeds if f"{NAME}:{cell}:s{s}" not in done]
            if not missing:
                continue
            verdicts = st.get_meta(f"verdicts:{cell}")
            if verdicts is None:  # the first seed certifies every rule point, here
                row, verdicts = _seed((g, n, kind, missing[0], p["horizon"], p["leg"], {}))
                st.record(row)
                st.set_meta(f"verdicts:{cell}", verdicts)
                ran += 1
                missing = missing[1:]
            todo += [(g, n, kind, s, p["horizon"], p["leg"], verdicts) for s in missing]
        for _, ok, value in ex.map(seed_row, todo):
            if not ok:
                raise RuntimeError(f"{NAME}: a case failed: {value}")
            st.record(value)
            ran += 1
            if ran % 25 == 0:
                log(f"[{NAME}] {ran} (cell, seed) runs, {time.perf_counter() - t0:.0f} s")
        rows = st.rows(sweep=NAME)
    return {"ran": ran, "stored": len(rows), "rows": rows, "db": str(db),
            "executor": getattr(ex, "name", str(ex)), "wall_time_s": time.perf_counter() - t0}


def _band(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "median": None, "p10": None, "p90": None}
    return {"n": int(v.size), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90))}


def aggregate(rows: list[dict], by: tuple = ("cell",)) -> list[dict]:
    """Per group and rule family: the median (10-90 %) over the (cell, seed) rows of the
    per-seed median saving, of the saving at each named level and of the oracle ratio."""
    groups: dict = {}
    for r in rows:
        st = r["stats"]
        for fam, s in st["families"].items():
            groups.setdefault(tuple(st[b] for b in by) + (fam,), []).append((st, s))
    out = []
    for key in sorted(groups):
        items = groups[key]
        d = dict(zip((*by, "rule"), key, strict=True))
        d["listening"] = items[0][1]["listening"]
        d["seeds"] = len(items)
        d["overlap"] = sum(s["median"] is not None for _, s in items)
        d["saving"] = _band(s["median"] for _, s in items)
        names = list(items[0][0]["levels"])
        d["at_levels"] = {k: _band(s["levels"].get(k) for _, s in items) for k in names}
        d["oracle_ratio"] = _band(s["oracle_ratio"] for _, s in items)
        out.append(d)
    return out


def estimate(rows: list[dict], full: dict | None = None) -> dict:
    """The cost of the full atlas from stored rows: the median wall time of a (cell, seed)
    per (graph, N) where one was run, else a power law ``a N^b`` fitted to every row
    (linear in N from one size), times the full plan's seeds. An estimate: it is only as
    good as the cells run (on this machine one seed of the complete graph of 50 costs
    about 50 times one of the ring of 50: the hub rule's events cost O(N) each)."""
    full = full or plan(False)
    by_gn: dict = {}
    by_n: dict = {}
    for r in rows:
        st = r["stats"]
        by_gn.setdefault((st["graph"], st["n"]), []).append(float(r["wall_time_s"]))
        by_n.setdefault(st["n"], []).append(float(r["wall_time_s"]))
    if not by_n:
        return {"cpu_hours": None, "text": "no rows"}
    ns = sorted(by_n)
    med = {n: float(np.median(by_n[n])) for n in ns}
    if len(ns) >= 2:
        b, loga = np.polyfit(np.log(ns), np.log([med[n] for n in ns]), 1)
        fit = lambda n: float(math.exp(loga) * n ** b)  # noqa: E731
    else:
        b = None
        fit = lambda n: med[ns[0]] * n / ns[0]  # noqa: E731 - linear in N, a guess
    total, measured = 0.0, 0
    for g, n, _ in full["cells"]:
        n = 5 if g == "figure3" else n
        if (g, n) in by_gn:
            total += float(np.median(by_gn[(g, n)])) * full["seeds"]
            measured += 1
        else:
            total += fit(n) * full["seeds"]
    return {"rows": len(full["cells"]) * full["seeds"], "cpu_hours": total / 3600.0,
            "cells_measured": measured, "cells": len(full["cells"]),
            "seconds_by_n": med, "exponent": None if b is None else float(b),
            "text": "median per (graph, N) where run, else a power law in N"}


def main(out_dir="optform-out/studies", quick: bool = False, seeds: int | None = None,
         resume: bool = False, executor=None, workers=None) -> dict:
    """Run the atlas (resumable) and write ``comm_savings.{png,json,csv}`` and
    ``comm_savings_cases.csv``."""
    t0 = time.perf_counter()
    out = prepare_out(out_dir)
    p = plan(quick)
    seed_list = list(range(seeds or p["seeds"]))
    log = (lambda m: None) if quick else (lambda m: print(m, file=sys.stderr, flush=True))
    run = run_atlas(out, p, seed_list, resume, executor, workers, log)
    keys = {f"{NAME}:{cell_name(g, 5 if g == 'figure3' else n, k)}:s{s}"
            for g, n, k in p["cells"] for s in seed_list}
    rows = [r for r in run.pop("rows") if r["key"] in keys]
    by_cell = aggregate(rows, ("cell", "graph", "n", "kind"))
    by_class = aggregate(rows, ("kind",))
    flat = []
    for r in rows:
        st = r["stats"]
        for fam, s in st["families"].items():
            flat.append({"cell": st["cell"], "graph": st["graph"], "n": st["n"],
                         "kind": st["kind"], "seed": r["seed"], "rule": fam,
                         "listening": s["listening"], "saving_median": s["median"],
                         "saving_min": s["min"], "saving_max": s["max"],
                         "below_fraction": s["below_fraction"],
                         "oracle_ratio": s["oracle_ratio"],
                         **{f"saving_at_{k}": v for k, v in s["levels"].items()},
                         "wall_time_s": r["wall_time_s"]})
    write_csv(flat, out / f"{NAME}_cases.csv")
    write_csv([{**{k: v for k, v in d.items() if k not in ("saving", "at_levels",
                                                           "oracle_ratio")},
                **{f"saving_{k}": v for k, v in d["saving"].items()},
                **{f"oracle_ratio_{k}": v for k, v in d["oracle_ratio"].items()}}
               for d in by_cell], out / f"{NAME}.csv")
    fig = _figure(by_class, by_cell)
    return write_outputs(NAME, out, {
        "plan": {"cells": [list(c) for c in p["cells"]], "seeds": len(seed_list),
                 "horizon": p["horizon"], "grid": ATLAS_GRID, "certify": CERTIFY,
                 "excluded": {f"{g}{n}": v for (g, n), v in EXCLUDED.items()},
                 "information_model": MODEL},
        "run": run, "by_class": by_class, "by_cell": by_cell,
        "estimate": estimate(rows), "wall_time_s": time.perf_counter() - t0}, fig)


def _figure(by_class, by_cell):
    """Median saving (10-90 % over seeds) of every rule family per class."""
    kinds = sorted({d["kind"] for d in by_class})
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.2 * len(kinds), 3.8), squeeze=False,
                             layout="constrained")
    for ax, kind in zip(axes[0], kinds, strict=True):
        ds = [d for d in by_class if d["kind"] == kind and d["saving"]["median"] is not None]
        y = np.arange(len(ds))
        med = [d["saving"]["median"] for d in ds]
        lo = [d["saving"]["median"] - d["saving"]["p10"] for d in ds]
        hi = [d["saving"]["p90"] - d["saving"]["median"] for d in ds]
        ax.errorbar(med, y, xerr=[lo, hi], fmt="o", color="k", capsize=3)
        ax.axvline(1.0, color="0.5", ls=":")
        ax.set_yticks(y)
        ax.set_yticklabels([f"{d['rule']} ({'listens' if d['listening'] else 'no listening'})"
                            for d in ds], fontsize=8)
        ax.set_xscale("log")
        ax.set_xlabel("saving x = best schedule / rule (certified front), median over e")
        ax.set_title(f"{kind}: median and 10-90 % over cells and seeds", fontsize=9)
    return fig
