"""Shared by the sweep studies: run a design into a study database, aggregate with
confidence bands, write the CSV files."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from optform.sweep import ResultStore, run

__all__ = ["run_study_sweep", "summarise", "write_csv", "band"]

Z95 = 1.959963984540054  # standard normal 97.5 % quantile


def run_study_sweep(design, out: Path, name: str, *, quick: bool, resume: bool,
                    executor=None, workers=None):
    """Run ``design`` into ``out/<name>.sqlite`` (fresh unless ``resume``); return the
    summary and the records of this sweep, and write ``out/<name>_cases.csv``."""
    db = out / f"{name}.sqlite"
    if not resume:
        for suffix in ("", "-wal", "-shm"):
            p = Path(str(db) + suffix)
            if p.exists():
                p.unlink()
    if executor is None:
        executor = "serial" if quick else "processes"
    summary = run(design, db, executor=executor, workers=workers, progress=not quick)
    keys = {c.key for c in design.cases()}
    with ResultStore(db) as st:
        # only this design's cases (a resumed database may hold others of the same name)
        recs = [r for r in st.records(sweep=design.name) if r["key"] in keys]
    write_csv(recs, out / f"{name}_cases.csv")
    return summary, recs


def band(values) -> dict:
    """Mean with a 95 % normal confidence interval of the mean, median and 10-90 % range
    of the finite values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": None, "ci_low": None, "ci_high": None, "median": None,
                "p10": None, "p90": None}
    half = Z95 * v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else 0.0
    return {"n": int(v.size), "mean": float(v.mean()), "ci_low": float(v.mean() - half),
            "ci_high": float(v.mean() + half), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90))}


def summarise(recs: list[dict], by: list[str], metrics: list[str],
              converged: str = "convergence_time") -> list[dict]:
    """One row per distinct value of the ``by`` columns: counts, and ``band`` of each
    metric (columns ``<metric>_mean``, ``_ci_low``, ``_ci_high``, ...); ``converged``
    counts the ok cases whose column ``converged`` is not None."""
    groups: dict = {}
    for r in recs:
        groups.setdefault(tuple(r.get(b) for b in by), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple((x is None, x) for x in k)):
        rows = groups[key]
        ok = [r for r in rows if r["status"] == "ok"]
        row = dict(zip(by, key, strict=True))
        row |= {"cases": len(rows), "ok": len(ok), "failed": len(rows) - len(ok),
                "zeno": sum(bool(r.get("zeno")) for r in ok),
                "converged": sum(r.get(converged) is not None for r in ok),
                "lyapunov_increased": sum(bool(r.get("lyapunov_increased")) for r in ok)}
        for m in metrics:
            for k, v in band(r.get(m) for r in ok).items():
                row[f"{m}_{k}"] = v
        out.append(row)
    return out


def write_csv(rows: list[dict], path: Path) -> Path:
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    with Path(path).open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: "" if r.get(c) is None else r.get(c) for c in cols})
    return Path(path)
