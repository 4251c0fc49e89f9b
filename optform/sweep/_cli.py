"""``optform sweep FILE``: run a TOML sweep design into SQLite, optionally export CSV."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._design import load_design
from ._run import run as run_sweep
from ._store import ResultStore

__all__ = ["configure", "run"]

DEFAULT_OUT = Path("optform-out") / "sweeps"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``optform sweep``."""
    parser.add_argument("file", type=Path, help="TOML sweep design ([sweep], [base], "
                        "[parameters])")
    parser.add_argument("--db", type=Path, default=None,
                        help="SQLite results file (default OUT/<design name>.sqlite); "
                        "a rerun skips finished cases")
    parser.add_argument("--executor", choices=("serial", "processes", "dask"),
                        default="serial", help="where cases run (default serial)")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes / LocalCluster workers (default: CPU count)")
    parser.add_argument("--scheduler", default=None,
                        help="address of a running dask scheduler (implies --executor dask)")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for the dask scheduler (default 10)")
    parser.add_argument("--batch", type=int, default=None,
                        help="cases per task (default: about 8 tasks per worker)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the cases stored as failed")
    parser.add_argument("--csv", type=Path, default=None,
                        help="also export this sweep's rows to this CSV file")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the sweep; print a summary table (or JSON with --json). Exit code 0 if every
    case of the design is stored as ok, 1 if some failed."""
    design = load_design(args.file)
    out = getattr(args, "out", None)
    db = args.db if args.db is not None else (Path(out) if out else DEFAULT_OUT) / \
        f"{design.name}.sqlite"
    executor = "dask" if args.scheduler else args.executor
    summary = run_sweep(design, db, executor=executor, workers=args.workers,
                        batch=args.batch, scheduler=args.scheduler,
                        retry_failed=args.retry_failed, progress=not args.quiet,
                        timeout=args.timeout)
    info = summary.to_dict()
    if args.csv is not None:
        with ResultStore(db) as store:
            info["csv"] = str(store.to_csv(args.csv, sweep=design.name))
    if getattr(args, "json", False):
        print(json.dumps(info, default=str))
    else:
        width = max(len(k) for k in info)
        for k, v in info.items():
            if isinstance(v, float):
                v = f"{v:.4g}"
            print(f"{k.ljust(width)}  {v}")
    return 0 if info["stored"].get("failed", 0) == 0 else 1
