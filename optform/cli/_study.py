"""``optform study``: list the studies, run one (by name or unique prefix), or all.

The studies are ``optform.studies`` when installed (a wheel), else the checkout's
``studies/`` folder; each is a module whose ``main(out_dir, quick)`` writes its figure
and numbers and returns the numbers.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import time
import traceback
from pathlib import Path

from ..errors import InvalidParameterError, UnknownNameError
from ._args import EXIT_NEGATIVE, EXIT_OK, SWEEP_STUDIES, SWEEP_STUDY_OPTIONS, checkout_root, default_out
from ._render import Outcome

__all__ = ["command", "studies_package", "study_names", "resolve_study", "run_study"]


def studies_package():
    """``optform.studies`` when installed (wheel or editable); otherwise the checkout's
    ``studies/`` folder imported as the top-level package ``studies``."""
    try:
        return importlib.import_module("optform.studies")
    except ModuleNotFoundError as exc:
        if exc.name != "optform.studies":
            raise
    root = checkout_root()
    if root is not None and (root / "studies" / "__init__.py").is_file():
        if str(root) not in sys.path:
            sys.path.insert(0, str(root))
        return importlib.import_module("studies")
    raise UnknownNameError("no studies are installed: reinstall optform (pip install optform) "
                           "or run from a source checkout")


def study_names() -> list[str]:
    """Names of the studies (modules of ``optform.studies`` not starting with ``_``)."""
    import pkgutil

    pkg = studies_package()
    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


def resolve_study(name: str) -> str:
    """The study ``name`` names: itself, or the one study it is a prefix of.

    Raises
    ------
    UnknownNameError
        No study has that name or prefix, or several do (the candidates are listed).
    """
    names = study_names()
    if name in names:
        return name
    hits = [n for n in names if n.startswith(name)] if name else []
    if len(hits) == 1:
        return hits[0]
    if hits:
        raise UnknownNameError(f"study={name!r} is ambiguous: it begins {', '.join(hits)}")
    raise UnknownNameError(
        f"study={name!r} is not known: expected one of {', '.join(names)}, a unique prefix "
        "of one, or 'all'")


def _study_title(name: str) -> str:
    """First line of a study's docstring, read without importing it."""
    import ast

    pkg = studies_package()
    for folder in pkg.__path__:
        f = Path(folder) / f"{name}.py"
        if f.is_file():
            doc = ast.get_docstring(ast.parse(f.read_text(encoding="utf-8"))) or ""
            return doc.strip().splitlines()[0] if doc.strip() else ""
    return ""


def _given(options: dict) -> dict:
    """The study options actually given (None or False: not given)."""
    return {k: v for k, v in options.items() if v not in (None, False)}


def run_study(name: str, out_dir, quick: bool = False, **options) -> dict:
    """Run study ``name`` (full name or unique prefix): its ``main(out_dir, quick)``.

    ``options`` (``resume``, ``seeds``, ``executor``, ``workers``; None or False: not
    given) go to a sweep-backed study's ``main``; one that a study does not take is
    refused, naming the study and the option.

    Returns
    -------
    dict
        The study's numbers (what it writes to ``<out_dir>/<name>.json``).
    """
    full = resolve_study(name)
    pkg = studies_package()
    module = importlib.import_module(f"{pkg.__name__}.{full}")
    given = _given(options)
    unknown = sorted(set(given) - set(SWEEP_STUDY_OPTIONS))
    if unknown:
        raise InvalidParameterError(f"run_study: unknown option(s) {unknown}: expected "
                                    f"some of {list(SWEEP_STUDY_OPTIONS)}")
    takes = set(inspect.signature(module.main).parameters)
    refused = [k for k in given if k not in takes]
    if refused:
        flags = ", ".join("--" + k for k in refused)
        raise InvalidParameterError(
            f"study {full!r} is not a sweep and takes no {flags} (given: "
            + ", ".join(f"--{k}={given[k]}" for k in refused)
            + f"): expected it only for a sweep-backed study ({', '.join(SWEEP_STUDIES)})")
    return module.main(out_dir=out_dir, quick=quick, **given)


def _listing() -> Outcome:
    names = study_names()
    rows = {n: _study_title(n) for n in names}
    width = max(map(len, names))
    return Outcome(document={"studies": [{"name": n, "title": t} for n, t in rows.items()]},
                   text="\n".join(f"{n.ljust(width)}  {t}" for n, t in rows.items()))


def command(args) -> Outcome:
    """``optform study``: list, run one (name or prefix), or run all."""
    if args.list:
        return _listing()
    if args.name is None:
        raise UnknownNameError("study: give a study name, a unique prefix of one, or 'all' "
                               "(optform study --list shows them)")
    out = default_out("study", args.out)
    names = study_names() if args.name == "all" else [resolve_study(args.name)]
    study_options = {k: getattr(args, k, None) for k in SWEEP_STUDY_OPTIONS}
    if args.name == "all" and _given(study_options):
        raise InvalidParameterError(
            "study all: --resume, --seeds, --executor and --workers are for one "
            "sweep-backed study: expected a study name (optform study comm_savings --resume)")
    results, failed = {}, []
    for k, name in enumerate(names, 1):
        t0 = time.perf_counter()
        print(f"[{k}/{len(names)}] study {name} ...", file=sys.stderr, flush=True)
        try:
            results[name] = run_study(name, out, quick=args.quick, **study_options)
        except Exception as exc:  # noqa: BLE001 - 'all' reports every failing study
            if args.name != "all":
                raise
            failed.append(name)
            results[name] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"[{k}/{len(names)}] study {name} FAILED: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            if args.debug:
                traceback.print_exc()
        else:
            print(f"[{k}/{len(names)}] study {name} done in {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr)
    text = [f"{n}: {'FAILED ' + r['error'] if 'error' in r else 'ok'}" for n, r in results.items()]
    return Outcome(document=results, text="\n".join([*text, f"outputs in {out}"]),
                   exit_code=EXIT_NEGATIVE if failed else EXIT_OK)
