"""Communication savings across the topology atlas: trigger rules against tuned schedules.

What [P] promises: self-triggered surfacing needs fewer surfacings than a
schedule for the same precision. What this study measures, beyond [P]: for every
rule of :mod:`optform.comm` (DFJ, its dynamic variant, the hub rule and the
z-drift rule, each without and with the dead band ``EPSILON_FRACTION`` of the
formation's radius; default clamps: no tau_min, no tau_max, surfacing at the
path's breaks) the ratio

    surfacings of the rule / surfacings of the best baseline at equal error

on ring, path, star, complete and random geometric graphs of N = 4, 10, 50 and
[P]'s Fig 3 graph (N = 5); 1-D stationary formations (a line, spacing 1 m),
2-D stationary ones (a polygon of radius 2 m) and 2-D ones on [P] Fig 16's
sawtooth (speed 0.5 m/s, amplitude 4 m; legs of 10 s, so that a 30 s run has two
turns inside it); displacement law with every vehicle pinned (M = L + I),
K = 0.5, x0 ~ U(-5, 5) per seed (the random graphs drawn per seed too), 30 s, 50
seeds per cell. Listeners count as surfacings (under [P]'s premise a listener
must surface). The sawtooth is planar: there is no 1-D moving formation.

Baselines: the common period, the common period that also surfaces at the
path's breaks (sawtooth only) and individual periods ``tau_i = s/(K M_ii)``
(irregular graphs only: on a regular one they are the common period), each
scanned over its range (``GRID`` geometric values from 0.03 tau* to 0.995 tau*,
``tau* = 2/(K lambda_max)`` exact, and 0.03 <= s <= 1.99, plus the values that
divide the 15 s legs) and tuned per seed and per rule to that rule's error. The
best baseline is the family member with the fewest surfacings that meets it.

Equal error here is :class:`optform.analysis.FinalErrorCriterion`: the error at
the horizon |e(T)| and the settling time (after which |e| <= 1e-3 |e(0)| to the
end), both read from the run statistics a sweep stores. It is weaker than the
demo's criterion (mean and peak after the transient) on the sawtooth, in the
baselines' favour: a turn counts only through those two numbers. The scan has no
bisection (each case is one sweep case), so the tuned baseline is the best grid
value; ``ratio_bound`` (rule / surfacings of the next grid value, which fails)
brackets what a finer search could find.

Every case runs through ``optform.sweep`` into ``comm_savings.sqlite``
(``resume=True`` continues a killed run: stored cases are skipped). Verdicts
come from :func:`optform.analysis.certify_trigger` (through
:func:`optform.analysis.rule_verdict`), per rule and graph at N = 10. The
``tau_min`` / ``tau_max`` panel reruns the dead-band rules on ring and star
graphs of 10 with six clamps (tau_max in {inf, a, 4a}, tau_min in {0, 0.01 a,
0.1 a}, a = 0.99/(K M_ii)) against the same baselines, so that no conclusion
rests on a default. One rule is not run over every seed (``EXCLUDED``): the hub
rule without a dead band on the complete graph of 50 (one run 143 s and 2.6
million surfacings, against about 20,000 for a tuned common period); it gets a
3-seed spot check on the sawtooth (JSON ``spot_checks``: 132x the best baseline).

Measured (``main()``, 50 seeds: 1544 designs, 173,753 cases, 3.0 h of case CPU
time on two loaded cores, run across sessions with ``resume=True``, i.e.
``optform study comm_savings --executor processes --resume``; resuming a finished
run takes about 1 min). Ratio = rule / best baseline at equal error, median
(10-90 %) over graphs, sizes, formations and seeds:

* Only the dead-band z-drift rule (``zdrift eps``, a listening rule: neighbours
  surface too, and are counted) needs fewer surfacings than the best tuned schedule:
  0.82 (0.53-1.76) overall; 0.71 on 2-D stationary formations, 0.82 on the sawtooth,
  0.98 on 1-D; it saves in 69 % of the cases and by 2x in 7.7 %. The saving grows
  with N (0.89 at N = 4, 0.82 at 10, 0.72 at 50) and is largest on the complete graph
  (0.57, 2x in 39 % of the cases). It does not pay on stars: 1.8 (1.3-2.9), never
  below 1, where individual periods ``tau_i = s/(K M_ii)`` let the leaves surface
  rarely.
* Every DFJ-family and hub-model rule loses: dynamic DFJ 1.84 (1.24-8.4) and 1.79
  with a dead band, DFJ with a dead band 2.8 (1.9-10), the hub rule with a dead band
  3.2 (1.7-20); without a dead band DFJ 8.9 and the hub rule 6.6. They lose more as N
  grows (hub with dead band 2.1 at N = 4, 14 at N = 50; DFJ with dead band 2.5 and
  6.9). Without a dead band the runs stop at an accumulation of events (Zeno) in 18 %
  (DFJ), 32 % (hub) and 33 % (z-drift) of the cases, all of them on the 1-D
  formations (the engine detects it; these runs have no error to compare). Rules
  that need no listening pay for it: each vehicle must bound what its neighbours may
  do while it is down.
* The z-drift rule without a dead band, when it does not stop, reaches a smaller
  error than any scanned period (496 of its 1610 comparable runs are censored:
  the ratio is then an upper bound); its median 1.56 is a mixture of those wins
  and of losses near 1.7.
* No conclusion rests on the clamp default (ring and star of 10): a tau_max of
  a = 0.99/(K M_ii) makes every rule worse (z-drift with dead band 1.10 -> 4.1, DFJ
  with dead band 2.65 -> 6.7, hub with dead band 2.83 -> 3.9), tau_max = 4a lies
  between (1.75, 2.72, 3.02), and a tau_min of 0.01a-0.1a changes little (at most
  3.9 -> 3.6, the hub rule at 0.1a).
* Verdicts: every rule with its default clamp is CERTIFIED (its claim, V or W
  non-increasing) on every graph of 10 and on Fig 3's graph, and so are the tau_max
  variants (54 CERTIFIED); with tau_min > 0 the verdict is UNKNOWN (9): the proofs
  need tau_min = 0, because a vehicle held down past its condition voids them, and
  the dead band's minimum interval depends on V(0), so no tau_min > 0 is below it
  for every initial state.

So triggering pays here only with listening and a dead band, by 18 % at the
median; the 2.6x of ``optform demo`` ([P] Fig 16) is a property of that
scenario (a long leg on which the idle fleet stays down), not of the atlas.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

import optform
from optform.analysis import (
    CommonPeriodFamily,
    FinalErrorCriterion,
    IndividualPeriodsFamily,
    PeriodicWithBreaksFamily,
    Tuning,
    default_epsilon,
    rule_verdict,
    scan_values,
    schedule_context,
    select_tuned,
)
from optform.comm import TAU_MAX_FACTOR, trigger_rule
from optform.sweep import Design, ResultStore, run

from ._common import plt, prepare_out, write_outputs
from ._sweep_common import write_csv

NAME = "comm_savings"
GAIN = 0.5
SIGMA = 0.5
GRAPHS = ("ring", "path", "star", "complete", "random_geometric")
SIZES = (4, 10, 50)
KINDS = ("1d", "2d", "sawtooth")
RULE_NAMES = ("dfj", "dynamic_dfj", "hub", "zdrift")
#: (graph, N) -> rules not run over every seed, and why (one run, seed 1, 2-D sawtooth, 30 s):
#: "3 seeds" in the reason means a spot check on SPOT_SEEDS of the sawtooth, else not run
EXCLUDED = {("complete", 50): {
    "hub": "one run 143 s, 2.6 million surfacings (seed 1, 2-D sawtooth); 3 seeds only"}}
#: seeds of the spot check of the rules EXCLUDED with a spot check (2-D sawtooth only)
SPOT_SEEDS = (0, 1, 2)
#: clamp variants of the tau_min / tau_max panel, in units of a = 0.99/(K M_ii)
CLAMPS = {"tau_min 0, tau_max inf (default)": (0.0, None),
          "tau_min 0, tau_max a": (0.0, 1.0),
          "tau_min 0, tau_max 4a": (0.0, 4.0),
          "tau_min 0.01a, tau_max a": (0.01, 1.0),
          "tau_min 0.1a, tau_max a": (0.1, 1.0),
          "tau_min 0.01a, tau_max inf": (0.01, None)}
SENSITIVITY_RULES = ("dfj eps", "hub eps", "zdrift eps")
CRITERION = FinalErrorCriterion()
#: what the study reads of each stored case
_FIELDS = ("key", "status", "surfacings", "broadcasts", "listens", "final_error",
           "initial_error", "convergence_time", "zeno", "lyapunov_increases")


def plan(quick: bool) -> dict:
    """What the study runs (quick: a few seconds for CI)."""
    if quick:
        return {"graphs": [("ring", 4), ("path", 4)], "kinds": ("2d", "sawtooth"),
                "horizon": 12.0, "leg": 5.0, "grid": 5, "seeds": 2,
                "rules": ("dfj", "zdrift eps"), "sensitivity_graphs": [("ring", 4)],
                "sensitivity_kinds": ("2d",), "sensitivity_rules": ("zdrift eps",),
                "clamps": list(CLAMPS)[:2], "verdict_n": 4, "certify": {"trials": 1,
                                                                        "horizon": 4.0}}
    graphs = [(g, n) for g in GRAPHS for n in SIZES] + [("figure3", 5)]
    rules = tuple(r for name in RULE_NAMES for r in (name, f"{name} eps"))
    return {"graphs": graphs, "kinds": KINDS, "horizon": 30.0, "leg": 10.0, "grid": 28,
            "seeds": 50, "rules": rules, "sensitivity_graphs": [("ring", 10), ("star", 10)],
            "sensitivity_kinds": ("2d", "sawtooth"), "sensitivity_rules": SENSITIVITY_RULES,
            "clamps": list(CLAMPS), "verdict_n": 10,
            "certify": {"trials": 5, "horizon": 15.0, "rng": 0}}


def base_scenario(graph: str, n: int, kind: str, horizon: float, leg: float) -> dict:
    """One cell of the atlas as a scenario dict (communication set per scheme)."""
    topo = {"name": graph} if graph == "figure3" else {"name": graph, "n": n}
    if kind == "1d":
        form = {"law": "displacement", "shape": "line", "spacing": 1.0}
    else:
        form = {"law": "displacement", "shape": "polygon", "radius": 2.0}
    if kind == "sawtooth":
        form["path"] = {"kind": "sawtooth", "speed": 0.5, "amplitude": 4.0, "leg": leg}
    return {"name": NAME, "horizon": horizon, "gain": GAIN, "samples": int(5 * horizon) + 1,
            "topology": topo, "formation": form,
            "initial": {"random": {"low": -5.0, "high": 5.0}},
            "communication": {"model": "periodic", "period": 1.0}}


def rule_table(label: str, epsilon: float, clamp=None, diag=None) -> dict:
    """``[communication]`` of rule ``label`` ("dfj" or "dfj eps"), optionally with a clamp
    ``(tau_min, tau_max)`` in units of ``a_i = 0.99/(K M_ii)`` (``None``: no tau_max)."""
    name = label.split()[0]
    table = {"model": "self_triggered", "rule": name, "sigma": SIGMA}
    if label.endswith(" eps"):
        table["epsilon"] = float(epsilon)
    if clamp is not None:
        lo, hi = clamp
        a = TAU_MAX_FACTOR / (GAIN * np.asarray(diag, dtype=float))
        if hi is not None:  # left out: the rule's default, no tau_max
            table["tau_max"] = [float(x) for x in hi * a]
        table["tau_min"] = [float(x) for x in lo * a]
    return table


def _families(kind: str, regular: bool):
    fams = [CommonPeriodFamily()]
    if kind == "sawtooth":
        fams.append(PeriodicWithBreaksFamily())
    if not regular:
        fams.append(IndividualPeriodsFamily())
    return fams


def _cell_name(graph, n, kind):
    return f"{graph}{n}_{kind}"


def _safe(name: str) -> str:
    """A design name of the sweep's safe character set."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")[:100]


def _designs(p: dict, seeds: list[int]):
    """Every design of the study with what it holds: ``(meta, Design)``."""
    tuning = Tuning(grid=p["grid"], steps=0)
    out = []
    cells = [(g, n, k) for g, n in p["graphs"] for k in p["kinds"]]
    sens = {(g, n, k) for g, n in p["sensitivity_graphs"] for k in p["sensitivity_kinds"]}
    for g, n, kind in cells:
        base = base_scenario(g, n, kind, p["horizon"], p["leg"])
        cell = _cell_name(g, n, kind)
        per_seed = g == "random_geometric"  # the graph, so tau* and M_ii, differ per seed
        groups = [[s] for s in seeds] if per_seed else [list(seeds)]
        sc0 = optform.Scenario.from_dict({**base, "seed": seeds[0]})
        eps = default_epsilon(sc0)
        excluded = EXCLUDED.get((g, n), {})
        for rule in p["rules"]:
            meta = {"cell": cell, "graph": g, "n": n, "kind": kind, "scheme": rule,
                    "type": "rule", "clamp": "tau_min 0, tau_max inf (default)"}
            use = list(seeds)
            if rule in excluded:
                if "3 seeds" not in excluded[rule] or kind != "sawtooth":
                    continue
                use = [x for x in SPOT_SEEDS if x in seeds]
                meta["type"] = "spot"
            tag = "_spot" if meta["type"] == "spot" else ""
            out.append((meta, Design(base={**base, "communication": rule_table(rule, eps)},
                                     seeds=use, name=_safe(f"{NAME}_{cell}_{rule}{tag}"))))
        for group in groups:
            sc = optform.Scenario.from_dict({**base, "seed": group[0]})
            ctx = schedule_context(sc)
            regular = bool(np.ptp(ctx.loop.diag) == 0)
            if (g, n, kind) in sens and not per_seed:
                for rule in p["sensitivity_rules"]:
                    for label in p["clamps"]:
                        if CLAMPS[label] == (0.0, None):
                            continue  # the default: the rule's own design above
                        table = rule_table(rule, eps, CLAMPS[label], ctx.loop.diag)
                        meta = {"cell": cell, "graph": g, "n": n, "kind": kind, "scheme": rule,
                                "type": "sensitivity", "clamp": label}
                        out.append((meta, Design(base={**base, "communication": table},
                                                 seeds=list(seeds),
                                                 name=_safe(f"{NAME}_{cell}_{rule}_{label}"))))
            for fam in _families(kind, regular):
                values = scan_values(fam, ctx, tuning)
                tables = [fam.model(v, ctx).describe() for v in values]
                key = "periods" if fam.label == IndividualPeriodsFamily.label else "period"
                meta = {"cell": cell, "graph": g, "n": n, "kind": kind, "scheme": fam.label,
                        "type": "baseline", "values": values,
                        "by_param": {json.dumps(t[key]): v for t, v in zip(tables, values,
                                                                            strict=True)},
                        "path": f"communication.{key}"}
                tag = f"_s{group[0]}" if per_seed else ""
                out.append((meta, Design(
                    base={**base, "communication": tables[0]},
                    parameters={f"communication.{key}": [t[key] for t in tables]},
                    seeds=group, name=_safe(f"{NAME}_{cell}_{fam.label}{tag}"))))
    return out


def _rows(designs, store_records: dict) -> list[dict]:
    """One row per (cell, seed, rule, clamp): the rule's surfacings against each baseline
    family tuned to its error, and the best baseline."""
    rules, bases = {}, {}
    for meta, design in designs:
        for case in design.cases():
            rec = store_records.get(case.key)
            if meta["type"] == "baseline":
                v = meta["by_param"][json.dumps(case.params[meta["path"]])]
                slot = bases.setdefault((meta["cell"], case.seed, meta["scheme"]), {})
                ok = rec is not None and rec["status"] == "ok"
                slot[v] = (CRITERION.measure_stats(rec) if ok else None,
                           rec["surfacings"] if ok else math.inf)
            else:
                rules[(meta["cell"], case.seed, meta["scheme"], meta["clamp"])] = (meta, rec)
    rows = []
    for (cell, seed, scheme, clamp), (meta, rec) in rules.items():
        row = {"cell": cell, "graph": meta["graph"], "n": meta["n"], "kind": meta["kind"],
               "seed": seed, "rule": scheme, "clamp": clamp, "type": meta["type"]}
        if rec is None or rec["status"] != "ok":
            rows.append(row | {"status": "failed" if rec else "missing"})
            continue
        row |= {"status": "ok", "surfacings": rec["surfacings"], "broadcasts": rec["broadcasts"],
                "listens": rec["listens"], "final_error": rec["final_error"],
                "settling": rec["convergence_time"], "zeno": bool(rec.get("zeno")),
                "lyapunov_increases": rec.get("lyapunov_increases")}
        if row["zeno"]:
            rows.append(row)
            continue
        target = CRITERION.measure_stats(rec)
        best = None
        censored = []
        for (c, s, fam), tried in bases.items():
            if c != cell or s != seed:
                continue
            sel = select_tuned(tried, target, CRITERION)
            col = fam.replace(" ", "_").replace("+", "plus")
            if sel is None:  # even the smallest value misses: the family needs more, if any
                row[f"{col}_surfacings"] = None
                row[f"{col}_censored"] = True
                fewest_needed = tried[min(tried)][1]
                row[f"{col}_ratio"] = rec["surfacings"] / max(fewest_needed, 1)
                censored.append(fewest_needed)
                continue
            nxt = sel["bracket"][1]
            row[f"{col}_surfacings"] = sel["surfacings"]
            row[f"{col}_parameter"] = sel["best"]
            row[f"{col}_ratio"] = rec["surfacings"] / max(sel["surfacings"], 1)
            row[f"{col}_ratio_bound"] = (rec["surfacings"] / max(tried[nxt][1], 1)
                                         if nxt is not None else row[f"{col}_ratio"])
            if best is None or sel["surfacings"] < best[1]:
                best = (fam, sel["surfacings"], tried[nxt][1] if nxt is not None
                        else sel["surfacings"])
        if best is not None:
            row |= {"best_baseline": best[0], "best_surfacings": best[1],
                    "ratio": rec["surfacings"] / max(best[1], 1),
                    "ratio_bound": rec["surfacings"] / max(best[2], 1), "censored": False}
        elif censored:
            # no scanned member of any family meets the rule's error: a baseline would need
            # more surfacings than the smallest scanned period gives (if one exists at all),
            # so rule / that count is an upper bound of the ratio; counted as that bound
            bound = rec["surfacings"] / max(min(censored), 1)
            row |= {"best_baseline": None, "best_surfacings": min(censored), "ratio": bound,
                    "ratio_bound": bound, "censored": True}
        rows.append(row)
    return rows


def _band(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "median": None, "p10": None, "p90": None, "saves": None,
                "saves_2x": None}
    return {"n": int(v.size), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90)),
            "saves": float(np.mean(v < 1.0)), "saves_2x": float(np.mean(v <= 0.5))}


def _aggregate(rows, by) -> list[dict]:
    """Per group: the ratio's median and 10-90 % range (censored cases at their upper bound),
    the fraction of cases that save (ratio < 1) and save 2x, and how many runs were Zeno
    (stopped by the engine: no error to compare) or censored."""
    groups: dict = {}
    runs: dict = {}
    for r in rows:
        if r.get("status") != "ok":
            continue
        k = tuple(r[b] for b in by)
        runs.setdefault(k, []).append(r)
        if "ratio" in r:
            groups.setdefault(k, []).append(r)
    out = []
    for key in sorted(runs, key=lambda k: tuple(str(x) for x in k)):
        rs = groups.get(key, [])
        d = dict(zip(by, key, strict=True))
        d |= {"runs": len(runs[key]), "zeno": sum(r["zeno"] for r in runs[key]),
              "censored": sum(bool(r.get("censored")) for r in rs)}
        if not rs:
            d |= {f"ratio_{k}": v for k, v in _band([]).items()}
            out.append(d)
            continue
        d |= {f"ratio_{k}": v for k, v in _band(r["ratio"] for r in rs).items()}
        d |= {f"bound_{k}": v for k, v in _band(r["ratio_bound"] for r in rs).items()
              if k in ("median", "p10", "p90")}
        d["rule_surfacings_median"] = float(np.median([r["surfacings"] for r in rs]))
        d["baseline_surfacings_median"] = float(np.median([r["best_surfacings"] for r in rs]))
        out.append(d)
    return out


def _verdicts(p: dict) -> dict:
    """certify_trigger's verdict per rule and graph (N = ``verdict_n``, 2-D, stationary), and
    for the clamp variants on the first sensitivity graph."""
    out = {}

    def one(graph, n, rule, clamp=None):
        sc = optform.Scenario.from_dict(
            {**base_scenario(graph, n, "2d", p["horizon"], p["leg"]), "seed": 0})
        ctx = schedule_context(sc)
        table = rule_table(rule, default_epsilon(sc), clamp, ctx.loop.diag)
        v = rule_verdict(ctx, trigger_rule(**{k: x for k, x in table.items() if k != "model"}),
                         p["certify"])
        return {"verdict": v["verdict"], "detail": v["verdict_detail"]}

    for g in sorted({g for g, _ in p["graphs"]}):
        n = 5 if g == "figure3" else p["verdict_n"]
        for rule in p["rules"]:
            out[f"{rule} @ {g}{n}"] = one(g, n, rule)
    g, n = p["sensitivity_graphs"][0]
    for label in p["clamps"]:
        if CLAMPS[label] != (0.0, None):
            for rule in p["sensitivity_rules"]:
                out[f"{rule} [{label}] @ {g}{n}"] = one(g, n, rule, CLAMPS[label])
    return out


def main(out_dir="optform-out/studies", quick: bool = False, seeds: int | None = None,
         resume: bool = False, executor=None, workers=None) -> dict:
    """Run the atlas (one SQLite database, ``resume=True`` continues it) and write
    ``comm_savings.{png,json,csv}`` and ``comm_savings_cases.csv``."""
    t0 = time.perf_counter()
    out = prepare_out(out_dir)
    p = plan(quick)
    seed_list = list(range(seeds or p["seeds"]))
    db = out / f"{NAME}.sqlite"
    if not resume:
        for suffix in ("", "-wal", "-shm"):
            f = Path(str(db) + suffix)
            if f.exists():
                f.unlink()
    executor = executor or "serial"
    designs = _designs(p, seed_list)
    summaries = {"designs": len(designs), "cases": 0, "ran": 0, "failed": 0}
    records = {}
    with ResultStore(db) as st:  # opened (and integrity-checked) once for every design
        for k, (_meta, design) in enumerate(designs, 1):
            s = run(design, st, executor=executor, workers=workers, progress=False)
            summaries["cases"] += s.total
            summaries["ran"] += s.ran
            summaries["failed"] += s.failed
            if not quick and (k % 25 == 0 or k == len(designs)):
                print(f"[{NAME}] {k}/{len(designs)} designs, {summaries['ran']} cases run, "
                      f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        for _, design in designs:  # design by design: a few thousand rows decoded at a time
            for r in st.records(sweep=design.name):
                records[r["key"]] = {k: r.get(k) for k in _FIELDS}
    rows = _rows(designs, records)
    main_rows = [r for r in rows if r["type"] == "rule"]
    spot = _aggregate([r for r in rows if r["type"] == "spot"], ["rule", "graph", "n", "kind"])
    sens_rows = [r for r in rows if r["type"] == "sensitivity" or (r["type"] == "rule" and
        (r["graph"], r["n"]) in p["sensitivity_graphs"] and r["kind"] in p["sensitivity_kinds"]
        and r["rule"] in p["sensitivity_rules"])]
    by_rule = _aggregate(main_rows, ["rule"])
    by_rule_graph = _aggregate(main_rows, ["rule", "graph"])
    by_rule_kind = _aggregate(main_rows, ["rule", "kind"])
    by_rule_n = _aggregate(main_rows, ["rule", "n"])
    by_cell = _aggregate(main_rows, ["rule", "graph", "n", "kind"])
    by_clamp = _aggregate(sens_rows, ["rule", "clamp"])
    verdicts = _verdicts(p)
    best = min((r for r in by_rule if r.get("ratio_median") is not None),
               key=lambda r: r["ratio_median"], default=None)
    numbers = {
        "plan": {k: v for k, v in p.items() if k != "graphs"} | {
            "graphs": [f"{g}{n}" for g, n in p["graphs"]], "seeds": len(seed_list)},
        "criterion": CRITERION.to_dict(), "excluded": {f"{g}{n}": v for (g, n), v in
                                                        EXCLUDED.items()},
        "sweep": summaries, "verdicts": verdicts, "by_rule": by_rule,
        "by_rule_graph": by_rule_graph, "by_rule_kind": by_rule_kind, "by_rule_n": by_rule_n,
        "by_clamp": by_clamp, "spot_checks": spot, "headline": best, "wall_time_s": time.perf_counter() - t0,
    }
    numbers["csv"] = str(write_csv(by_cell, out / f"{NAME}.csv"))
    write_csv(rows, out / f"{NAME}_cases.csv")
    fig = _figure(p, by_rule_graph, by_rule_n, by_clamp, by_rule_kind, len(seed_list))
    return write_outputs(NAME, out, numbers, fig)


def _ratio_axis(ax):
    """Log scale with plain labels (0.1, 0.2, 0.5, 1, 2, ...) and the lines at 1 and 1/2."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    ax.set_yscale("log")
    ticks = [c * 10.0 ** k for k in range(-4, 5) for c in (1, 2, 5)]
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(0.5, color="k", lw=0.8, ls=":")


def _figure(p, by_rule_graph, by_rule_n, by_clamp, by_rule_kind, seeds):
    fig, axes = plt.subplots(2, 2, figsize=(15, 9.5))
    rules = list(p["rules"])
    colors = {r: plt.cm.tab10(i % 10) for i, r in enumerate(rules)}
    # (a) per rule and graph family
    ax = axes[0, 0]
    graphs = sorted({r["graph"] for r in by_rule_graph})
    width = 0.8 / max(len(graphs), 1)
    gcol = {g: plt.cm.Set2(i % 8) for i, g in enumerate(graphs)}
    for j, g in enumerate(graphs):
        for i, rule in enumerate(rules):
            row = next((r for r in by_rule_graph if r["rule"] == rule and r["graph"] == g), None)
            if row is None or row.get("ratio_median") is None:
                continue
            x = i - 0.4 + (j + 0.5) * width
            ax.errorbar([x], [row["ratio_median"]],
                        yerr=[[row["ratio_median"] - row["ratio_p10"]],
                              [row["ratio_p90"] - row["ratio_median"]]],
                        fmt="o", color=gcol[g], ms=4, capsize=2,
                        label=g if i == 0 or not ax.get_legend_handles_labels()[1].count(g)
                        else None)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    ax.legend(uniq.values(), uniq.keys(), fontsize=7, title="graph", title_fontsize=7)
    ax.set_xticks(range(len(rules)))
    ax.set_xticklabels(rules, rotation=30, ha="right", fontsize=8)
    _ratio_axis(ax)
    ax.set_xlabel("rule (eps: dead band of 1 % of the formation's radius)")
    ax.set_ylabel("surfacings rule / best baseline (median, 10-90 %)")
    ax.set_title(f"per rule and graph (all N and formations, {seeds} seeds)")
    # (b) against N
    ax = axes[0, 1]
    for rule in rules:
        rs = sorted((r for r in by_rule_n if r["rule"] == rule
                     and r.get("ratio_median") is not None),
                    key=lambda r: r["n"])
        if rs:
            ax.plot([r["n"] for r in rs], [r["ratio_median"] for r in rs], "o-",
                    color=colors[rule], label=rule)
    ax.set_xscale("log")
    sizes = sorted({r["n"] for r in by_rule_n})
    ax.set_xticks(sizes)
    ax.set_xticklabels([str(n) for n in sizes])
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    _ratio_axis(ax)
    ax.set_xlabel("vehicles N")
    ax.set_ylabel("surfacings rule / best baseline (median)")
    ax.set_title("against the fleet size (all graphs and formations)")
    ax.legend(fontsize=7, ncol=2)
    # (c) clamp sensitivity
    ax = axes[1, 0]
    clamps = list(p["clamps"])
    for rule in p["sensitivity_rules"]:
        xs, ys, lo, hi = [], [], [], []
        for i, c in enumerate(clamps):
            row = next((r for r in by_clamp if r["rule"] == rule and r["clamp"] == c), None)
            if row is None or row.get("ratio_median") is None:
                continue
            xs.append(i)
            ys.append(row["ratio_median"])
            lo.append(row["ratio_median"] - row["ratio_p10"])
            hi.append(row["ratio_p90"] - row["ratio_median"])
        if xs:
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o-", color=colors.get(rule, "k"), capsize=3,
                        label=rule)
    ax.set_xticks(range(len(clamps)))
    ax.set_xticklabels(clamps, rotation=20, ha="right", fontsize=7)
    _ratio_axis(ax)
    ax.set_xlabel("clamp (a = 0.99/(K M_ii))")
    ax.set_ylabel("surfacings rule / best baseline (median, 10-90 %)")
    where = ", ".join(f"{g}{n}" for g, n in p["sensitivity_graphs"])
    ax.set_title(f"tau_min / tau_max sensitivity ({where})")
    ax.legend(fontsize=7)
    # (d) where it pays
    ax = axes[1, 1]
    kinds = list(p["kinds"])
    width = 0.8 / max(len(rules), 1)
    for i, rule in enumerate(rules):
        vals = []
        for k in kinds:
            row = next((r for r in by_rule_kind if r["rule"] == rule and r["kind"] == k), None)
            vals.append(np.nan if row is None or row.get("ratio_saves") is None
                        else 100 * row["ratio_saves"])
        ax.bar(np.arange(len(kinds)) - 0.4 + (i + 0.5) * width, vals, width,
               color=colors[rule], label=rule)
    ax.set_xticks(range(len(kinds)))
    ax.set_xticklabels(["1-D stationary" if k == "1d" else "2-D stationary" if k == "2d"
                        else "2-D sawtooth" for k in kinds])
    ax.set_xlabel("formation")
    ax.set_ylabel("cases where the rule needs fewer surfacings (%)")
    ax.set_ylim(0, 100)
    ax.set_title("where triggering pays")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    res = main(quick=True)
    print(json.dumps(res["by_rule"], indent=1, default=str))
