"""Start-up time of the ``optform`` command line beside the interpreter itself.

Each case is a fresh interpreter (``subprocess``), timed side by side, interleaved
round by round, median of the rounds:

* ``python -c pass``: the interpreter's own start-up (the baseline of the ratios);
* ``import optform``: the package (its simulation names are imported on first use);
* ``optform --help``: what the console script runs (``optform.cli.main(["--help"])``);
* ``optform margins --help``: a subcommand's help (same parser);
* ``import optform.analysis, optform.sweep``: what building the parser used to import
  (python-control, scipy.signal, cvxpy, CasADi, matplotlib through them), for scale.

Target (issue 13): ``optform --help`` under 0.4 s. Run::

    PYTHONPATH=. python benchmarks/bench_cli.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._runner import compare, print_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 0.4
HEAVY = ("numpy", "scipy", "cvxpy", "casadi", "control", "matplotlib", "numba")

CASES = {
    "python -c pass": "pass",
    "import optform": "import optform",
    "optform --help": "import sys; from optform.cli import main; sys.exit(main(['--help']))",
    "optform margins --help":
        "import sys; from optform.cli import main; sys.exit(main(['margins', '--help']))",
    # every name of optform.analysis (which loads them on first use since issue 25)
    "import optform.analysis, optform.sweep (old parser)":
        "from optform.analysis import *; import optform.sweep",
}


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _runner(code: str):
    env = _env()

    def run():
        subprocess.run([sys.executable, "-c", code], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    return run


def heavy_modules_of_help() -> list[str]:
    """Heavy modules loaded by building the parser (should be none)."""
    code = ("import sys, json; from optform.cli import build_parser; build_parser(); "
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], env=_env(), check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 rounds instead of 11")
    ap.add_argument("--json", action="store_true", help="one JSON document")
    args = ap.parse_args()
    rows = compare({name: _runner(code) for name, code in CASES.items()},
                   repeat=3 if args.quick else 11, baseline="python -c pass")
    help_s = next(r["median_s"] for r in rows if r["case"] == "optform --help")
    meta = {"target_s": TARGET_S, "help_median_s": help_s, "target_met": help_s < TARGET_S,
            "heavy_modules_imported_by_help": heavy_modules_of_help(),
            "python": sys.version.split()[0]}
    if args.json:
        print(json.dumps({"rows": rows, "meta": meta}))
        return 0
    print_table(rows, title="optform start-up, fresh interpreter per call (median seconds)")
    print(f"\noptform --help: {help_s:.3f} s (target < {TARGET_S} s: "
          f"{'met' if meta['target_met'] else 'NOT met'}); heavy modules imported by the "
          f"parser: {meta['heavy_modules_imported_by_help'] or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
