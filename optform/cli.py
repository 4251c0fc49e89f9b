"""The ``optform`` command line: demo, run, study, margins, certify, sweep, bench.

Every subcommand takes ``--json`` (machine-readable output on stdout) and
``--out DIR`` (where files go). Commands owned by a subpackage live in its
``_cli`` module (``configure(parser)``, ``run(args) -> int``); building the parser
imports them (about 2 s, mostly cvxpy and CasADi).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import runpy
import sys
import time
from pathlib import Path

from ._io import json_default

__all__ = ["main", "repo_root", "study_names", "run_study"]

_DELEGATED = {
    "margins": ("optform.analysis._cli", "stability margins of a topology and law"),
    "certify": ("optform.analysis._certify_cli", "certify self-triggered rule parameters"),
    "sweep": ("optform.sweep._cli", "run a parameter sweep into SQLite"),
}


def repo_root() -> Path:
    """The checkout holding ``optform/``, ``studies/`` and ``benchmarks/``."""
    return Path(__file__).resolve().parents[1]


def _default_out(args, sub: str) -> Path:
    base = Path(args.out) if args.out is not None else Path("optform-out")
    return base if args.out is not None else base / sub


def _emit(args, payload: dict, text: str) -> None:
    if args.json:
        print(json.dumps(payload, indent=2, default=json_default))
    else:
        print(text)


# ------------------------------------------------------------------ studies
def study_names() -> list[str]:
    """Names of the studies in ``studies/`` (file stems, without private modules)."""
    folder = repo_root() / "studies"
    return sorted(p.stem for p in folder.glob("*.py") if not p.stem.startswith("_"))


def run_study(name: str, out_dir, quick: bool = False) -> dict:
    """Import ``studies/<name>.py`` and call its ``main(out_dir, quick)``."""
    from .errors import UnknownNameError

    names = study_names()
    if name not in names:
        raise UnknownNameError(
            f"study={name!r} is not known: expected one of {', '.join(names)} or 'all'")
    root = str(repo_root())
    if root not in sys.path:
        sys.path.insert(0, root)
    module = importlib.import_module(f"studies.{name}")
    return module.main(out_dir=out_dir, quick=quick)


def _cmd_study(args) -> int:
    out = _default_out(args, "studies")
    names = study_names() if args.name == "all" else [args.name]
    results, failed = {}, []
    for k, name in enumerate(names, 1):
        t0 = time.perf_counter()
        print(f"[{k}/{len(names)}] study {name} ...", file=sys.stderr, flush=True)
        try:
            results[name] = run_study(name, out, quick=args.quick)
            print(f"[{k}/{len(names)}] study {name} done in {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - report every failing study, keep going
            if args.name != "all":
                raise
            failed.append(name)
            results[name] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"[{k}/{len(names)}] study {name} FAILED: {exc}", file=sys.stderr)
    lines = [f"{n}: {'FAILED ' + r['error'] if 'error' in r else 'ok'}" for n, r in results.items()]
    _emit(args, results, "\n".join(lines) + f"\noutputs in {out}")
    return 1 if failed else 0


# ------------------------------------------------------------------ run
def _cmd_run(args) -> int:
    from . import load_scenario, simulate

    scenario = load_scenario(args.file)
    result = simulate(scenario, progress=not args.json)
    out = _default_out(args, "runs")
    path = result.save(out / scenario.name)
    fig = _summary_figure(result)
    png = out / f"{scenario.name}.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    summary = result.summary()
    text = "\n".join(f"{k:>20}: {v}" for k, v in summary.items())
    _emit(args, {"scenario": scenario.name, "summary": summary, "result": str(path),
                 "plot": str(png)}, f"{scenario.name}\n{text}\nresult: {path}\nplot: {png}")
    return 0


def _summary_figure(result):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    result.plot("trajectories", ax=axes[0], axis=None if result.dim > 1 else 0)
    result.plot("error", ax=axes[1])
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ demo
def _cmd_demo(args) -> int:
    out = _default_out(args, "demo")
    root = str(repo_root())
    if root not in sys.path:
        sys.path.insert(0, root)
    module = importlib.import_module("studies._demo")
    summary = module.main(out_dir=out, quick=args.quick, as_json=args.json)
    if args.json:
        print(json.dumps(summary, indent=2, default=json_default))
    return 0


# ------------------------------------------------------------------ bench
def _cmd_bench(args) -> int:
    from .errors import UnknownNameError

    folder = repo_root() / "benchmarks"
    names = sorted(p.stem.removeprefix("bench_") for p in folder.glob("bench_*.py"))
    if args.name not in names:
        raise UnknownNameError(
            f"benchmark={args.name!r} is not known: expected one of {', '.join(names)}")
    argv = [str(folder / f"bench_{args.name}.py")] + (["--quick"] if args.quick else []) + (
        ["--json"] if args.json else []) + list(args.extra)
    old = sys.argv
    sys.argv = argv
    sys.path.insert(0, str(folder))
    try:
        runpy.run_path(argv[0], run_name="__main__")
    except SystemExit as exc:
        return int(exc.code or 0)
    finally:
        sys.argv = old
        sys.path.remove(str(folder))
    return 0


# ------------------------------------------------------------------ parser
def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    common.add_argument("--out", type=Path, default=None, help="folder for output files")
    p = argparse.ArgumentParser(
        prog="optform",
        description="Communication-dependent control of multi-vehicle formations.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"optform {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", parents=[common], help="the paper's headline scenario")
    d.add_argument("--quick", action="store_true", help="shorter horizon")
    d.set_defaults(func=_cmd_demo)
    r = sub.add_parser("run", parents=[common], help="simulate a TOML scenario file")
    r.add_argument("file", type=Path)
    r.set_defaults(func=_cmd_run)
    s = sub.add_parser("study", parents=[common], help="reproduce a figure of the paper")
    s.add_argument("name", help="study name or 'all'")
    s.add_argument("--quick", action="store_true", help="short horizons (smoke test)")
    s.set_defaults(func=_cmd_study)
    for name, (module, helptext) in _DELEGATED.items():
        sp = sub.add_parser(name, parents=[common], help=helptext)
        if importlib.util.find_spec(module) is not None:
            importlib.import_module(module).configure(sp)
        sp.set_defaults(func=_delegate(module))
    b = sub.add_parser("bench", parents=[common], help="run a benchmark script")
    b.add_argument("name", help="engine, trigger, assignment, margins, tracking, sweep")
    b.add_argument("--quick", action="store_true")
    b.add_argument("extra", nargs=argparse.REMAINDER, help="arguments for the script")
    b.set_defaults(func=_cmd_bench)
    return p


def _delegate(module_name: str):
    def run(args):
        return importlib.import_module(module_name).run(args)

    return run


def main(argv=None) -> int:
    """Entry point of the ``optform`` console script."""
    from .errors import OptformError

    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except OptformError as exc:
        print(f"optform {args.command}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
