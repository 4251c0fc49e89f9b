"""Shared helpers of the sweep tests: small scenario dicts and design files."""

from __future__ import annotations

import sqlite3
import sys
import textwrap
from pathlib import Path

PYTHON = sys.executable
ROOT = Path(__file__).resolve().parents[2]


def base_scenario(n: int = 4, period: float = 0.3, horizon: float = 5.0, **extra) -> dict:
    """A ring of n vehicles on a common period (fast: a few ms per run)."""
    spec = {"horizon": horizon, "gain": 0.5, "samples": 51,
            "topology": {"name": "ring", "n": n},
            "formation": {"offsets": list(range(n))},
            "initial": {"random": {"low": 0.0, "high": 10.0}},
            "communication": {"model": "periodic", "period": period}}
    spec.update(extra)
    return spec


def slow_design_toml(path: Path, *, name: str = "slow", cases_per_seed: int = 4,
                     seeds: int = 6, horizon: float = 25.0) -> Path:
    """A design whose cases take ~0.05-0.1 s each (10 vehicles, 2e5+ surfacings)."""
    periods = ", ".join(str(0.001 + 0.0001 * k) for k in range(cases_per_seed))
    path.write_text(textwrap.dedent(f"""
        [sweep]
        name = "{name}"
        seeds = {seeds}

        [base]
        name = "{name}"
        horizon = {horizon}
        gain = 0.5
        samples = 51
        [base.topology]
        name = "ring"
        n = 10
        [base.formation]
        offsets = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
        [base.initial.random]
        low = 0.0
        high = 10.0
        [base.communication]
        model = "periodic"
        period = 0.001

        [parameters]
        "communication.period" = [{periods}]
        """))
    return path


def read_rows(db: Path) -> list[tuple]:
    """(key, status, stats) rows read with a plain read-only sqlite3 connection."""
    if not Path(db).exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute("SELECT key, status, stats FROM cases").fetchall()
    except sqlite3.OperationalError:
        return []
    finally:
        con.close()


def sweep_command(design: Path, db: Path, *extra: str) -> list[str]:
    code = ("import sys, optform.sweep as sw; "
            "a = sys.argv[1:]; "
            "sw.run(a[0], a[1], executor=a[2], workers=int(a[3]), batch=int(a[4]), "
            "progress=False)")
    return [PYTHON, "-c", code, str(design), str(db), *extra]


def child_env() -> dict:
    """Environment for child interpreters that can import this checkout."""
    import os

    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e
