"""The ``optform`` command line: demo, run, study, margins, certify, sweep, bench.

Every subcommand takes ``--json`` (one JSON document on stdout), ``--out DIR``
(where files go) and ``--debug`` (tracebacks). Building the parser imports only the
standard library and ``optform._cli_args``, which holds every subcommand's
arguments; a command's implementation is imported when it runs, so
``optform --help`` stays fast.

Exit codes (``optform._cli_args.EXIT_CODES``): 0 success, 1 a negative verdict,
2 a user error, 3 certify UNKNOWN, 70 an internal error, 130 interrupted, 141 stdout
closed by its reader (quietly). :func:`main` catches every
exception and classifies it (:func:`exit_code_for`): a user error prints one line,
``optform CMD: error: ...``; anything else prints one line asking to report it.

JSON conventions: whatever a command prints on stdout under ``--json`` is collected
and written as exactly one document; several documents are wrapped as
``{"documents": [...]}``, text that is not JSON goes to stderr, and non-finite numbers
(not valid JSON) are written as the strings ``"nan"``, ``"inf"`` and ``"-inf"``
(``float()`` reads them back). On an error the document is
``{"error": {"type", "message", "exit_code"}}``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import io
import json
import os
import sys
import time
import traceback
from pathlib import Path

from . import __version__
from ._cli_args import (
    COMMANDS,
    EXIT_CODES,
    SWEEP_STUDIES,
    SWEEP_STUDY_OPTIONS,
    HelpFormatter,
    bench_names,
    benchmarks_dir,
    checkout_root,
    default_out,
)

__all__ = ["main", "build_parser", "exit_code_for", "study_names", "resolve_study",
           "run_study", "repo_root", "to_json"]

EXIT_OK, EXIT_NEGATIVE, EXIT_USAGE, EXIT_UNKNOWN, EXIT_INTERNAL = 0, 1, 2, 3, 70
EXIT_INTERRUPTED = 130

#: optional modules -> the extra of pyproject.toml that installs them
OPTIONAL_MODULES = {"lap": "bench", "ortools": "bench", "dask": "dask", "distributed": "dask",
                    "pandas": "pandas", "sphinx": "docs", "numpydoc": "docs"}


def repo_root() -> Path | None:
    """The source checkout holding ``optform/``, ``studies/`` and ``benchmarks/``, or
    None when optform is installed from a wheel."""
    return checkout_root()


# ------------------------------------------------------------------ JSON
def to_json(obj) -> str:
    """One valid JSON document (RFC 8259) for ``obj``: numpy values as plain Python,
    NaN and infinities as the strings ``"nan"``, ``"inf"``, ``"-inf"``."""
    from ._io import json_default

    plain = json.loads(json.dumps(obj, default=json_default))
    return json.dumps(_finite(plain), indent=2, allow_nan=False)


def _finite(obj):
    """Non-finite floats as strings: the one convention, :func:`optform._io.json_ready`."""
    from ._io import json_ready

    return json_ready(obj)


def split_json(text: str) -> tuple[list, str]:
    """The JSON documents in ``text`` (NaN and Infinity accepted) and the other text."""
    dec = json.JSONDecoder()
    docs, rest, i, n = [], [], 0, len(text)
    while i < n:
        while i < n and text[i].isspace():
            i += 1
        if i >= n:
            break
        if text[i] in "{[":
            try:
                obj, j = dec.raw_decode(text, i)
            except json.JSONDecodeError:
                pass
            else:
                docs.append(obj)
                i = j
                continue
        j = text.find("\n", i)
        j = n if j < 0 else j + 1
        rest.append(text[i:j])
        i = j
    return docs, "".join(rest)


def _one_document(docs: list):
    if len(docs) == 1:
        return docs[0]
    return {"documents": docs}


# ------------------------------------------------------------------ studies
def _studies_package():
    """``optform.studies`` when installed (wheel or editable); otherwise the checkout's
    ``studies/`` folder imported as the top-level package ``studies``."""
    from .errors import UnknownNameError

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

    pkg = _studies_package()
    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


def resolve_study(name: str) -> str:
    """The study ``name`` names: itself, or the one study it is a prefix of.

    Raises
    ------
    UnknownNameError
        No study has that name or prefix, or several do (the candidates are listed).
    """
    from .errors import UnknownNameError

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

    pkg = _studies_package()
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
    """
    from .errors import InvalidParameterError

    full = resolve_study(name)
    pkg = _studies_package()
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


def _default_out(args, sub: str) -> Path:
    return default_out(args.command, args.out) or Path("optform-out") / sub


def cmd_study(args) -> int:
    """``optform study``: list, run one (name or prefix), or run all."""
    from .errors import InvalidParameterError, UnknownNameError

    if args.list:
        names = study_names()
        rows = {n: _study_title(n) for n in names}
        if args.json:
            print(json.dumps({"studies": [{"name": n, "title": t} for n, t in rows.items()]}))
        else:
            width = max(map(len, names))
            print("\n".join(f"{n.ljust(width)}  {t}" for n, t in rows.items()))
        return EXIT_OK
    if args.name is None:
        raise UnknownNameError("study: give a study name, a unique prefix of one, or 'all' "
                               "(optform study --list shows them)")
    out = _default_out(args, "studies")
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
    if args.json:
        print(to_json(results))
    else:
        for n, r in results.items():
            print(f"{n}: {'FAILED ' + r['error'] if 'error' in r else 'ok'}")
        print(f"outputs in {out}")
    return EXIT_NEGATIVE if failed else EXIT_OK


# ------------------------------------------------------------------ run
def cmd_run(args) -> int:
    """``optform run FILE``: simulate, save the result and (unless --no-plot) a PNG."""
    from . import load_scenario, simulate
    from ._io import output_path

    allow_large = bool(getattr(args, "allow_large", False))
    scenario = load_scenario(args.file, allow_large=allow_large)
    out = _default_out(args, "runs")
    stem = output_path(out, scenario.name)  # inside --out, checked before the run
    for suffix in (".npz", ".json", ".png"):  # a symbolic link planted in --out included
        output_path(out, scenario.name, suffix)
    result = simulate(scenario, progress=not args.json, allow_large=allow_large)
    big = not args.json and _large_result(result)
    t0 = time.perf_counter()
    if big:
        print(f"[run] saving {big} to {stem}.npz and .json ...", file=sys.stderr)
    path = result.save(stem)
    if big:
        print(f"[run] saved in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    png = None
    if args.plot:
        if big:
            print("[run] drawing the summary figure (--no-plot skips it) ...", file=sys.stderr)
        fig = _summary_figure(result)
        png = output_path(out, scenario.name, ".png")
        fig.savefig(png, dpi=110, bbox_inches="tight")
    summary = result.summary()
    if args.json:
        print(to_json({"scenario": scenario.name, "summary": summary, "result": str(path),
                       "plot": None if png is None else str(png)}))
    else:
        text = "\n".join(f"{k:>20}: {v}" for k, v in summary.items())
        print(f"{scenario.name}\n{text}\nresult: {path}" + (f"\nplot: {png}" if png else ""))
    return EXIT_OK


def _large_result(result) -> str:
    """A description of ``result``'s size when it is above ``PROGRESS_RESULT_ENTRIES``
    (:mod:`optform.sim._guards`), else ""."""
    from .sim._guards import PROGRESS_RESULT_ENTRIES, human_bytes

    entries = 3 * result.positions.size + len(result.events) * (5 + 2 * result.dim)
    if entries <= PROGRESS_RESULT_ENTRIES:
        return ""
    return (f"{human_bytes(8 * entries)} ({result.t.size} samples x {result.n} vehicles, "
            f"{len(result.events)} events)")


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
def cmd_demo(args) -> int:
    """``optform demo``: the headline scenario of ``optform.studies._demo``."""
    pkg = _studies_package()
    module = importlib.import_module(f"{pkg.__name__}._demo")
    summary = module.main(out_dir=_default_out(args, "demo"), quick=args.quick,
                          as_json=args.json)
    if args.json:
        print(to_json(summary))
    return EXIT_OK


# ------------------------------------------------------------------ bench
def _missing_optional(script: Path) -> list[tuple[str, str | None]]:
    """Optional modules the script imports (anywhere) that are not installed."""
    import ast
    import importlib.util

    tree = ast.parse(script.read_text(encoding="utf-8"))
    wanted = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            wanted |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            wanted.add(node.module.split(".")[0])
    return [(m, OPTIONAL_MODULES[m]) for m in sorted(wanted & set(OPTIONAL_MODULES))
            if importlib.util.find_spec(m) is None]


def cmd_bench(args) -> int:
    """``optform bench NAME``: run ``benchmarks/bench_NAME.py`` of the checkout.

    The script runs in a child process (its stderr passes through). Under ``--json``
    its stdout is collected into one document ``{"benchmark", "argv", "exit_code",
    "documents"}``; with ``--out DIR`` that document (or the text) is also written to
    ``DIR/bench_NAME.json`` (``.txt``).
    """
    import subprocess

    from .errors import UnknownNameError

    folder = benchmarks_dir()
    if folder is None:
        raise UnknownNameError(
            "optform bench needs a source checkout: the benchmarks compare optform with peer "
            "packages and are not installed with it. Clone the repository, run "
            "pip install -e '.[bench]' there and call optform bench NAME from it")
    names = bench_names()
    if args.name not in names:
        raise UnknownNameError(
            f"benchmark={args.name!r} is not known: expected one of {', '.join(names)}")
    script = folder / f"bench_{args.name}.py"
    missing = _missing_optional(script)
    if missing:
        extras = sorted({e for _, e in missing if e})
        hint = f"pip install 'optform[{','.join(extras)}]'" if extras else "pip install " + \
            " ".join(m for m, _ in missing)
        raise UnknownNameError(
            f"benchmark {args.name!r} needs {', '.join(m for m, _ in missing)}, not installed: "
            f"{hint}")
    argv = [sys.executable, str(script), *(["--quick"] if args.quick else []),
            *(["--json"] if args.json else []), *args.extra]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(folder.parent), *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.run(argv, stdout=subprocess.PIPE, text=True, env=env, check=False)
    out = proc.stdout
    if args.json:
        docs, rest = split_json(out)
        if rest.strip():
            sys.stderr.write(rest)
        payload = {"benchmark": args.name, "argv": argv[1:], "exit_code": proc.returncode,
                   "documents": docs}
        text = to_json(payload)
        print(text)
    else:
        text = out
        sys.stdout.write(out)
    if args.out is not None:
        dest = Path(args.out)
        dest.mkdir(parents=True, exist_ok=True)
        f = dest / f"bench_{args.name}.{'json' if args.json else 'txt'}"
        f.write_text(text if text.endswith("\n") else text + "\n")
        print(f"[bench] output written to {f}", file=sys.stderr)
    return proc.returncode


# ------------------------------------------------------------------ parser
def _epilog(examples) -> str:
    return "examples:\n" + "\n".join(f"  {e}" for e in examples)


def _top_epilog() -> str:
    import textwrap

    codes = "\n".join(textwrap.fill(v, 88, initial_indent=f"  {k:>2}  ", subsequent_indent=" " * 6)
                      for k, v in EXIT_CODES.items())
    return (
        "examples:\n  optform demo\n  optform study --list\n  optform study fig01 --quick\n"
        "  optform run examples/fig07.toml --out runs\n"
        "  optform margins ring --n 10 --gain 0.5 --json\n\n"
        "every command takes --json (one JSON document on stdout; NaN and infinities are "
        "written as\nthe strings \"nan\", \"inf\", \"-inf\"), --out DIR and --debug.\n\n"
        f"exit codes:\n{codes}\n")


class UsageError(Exception):
    """An argument the parser refused: ``prog`` (``optform margins``) and the message."""

    def __init__(self, prog: str, message: str, usage: str):
        super().__init__(message)
        self.prog, self.message, self.usage = prog, message, usage


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`UsageError` (instead of printing
    and exiting), so that :func:`main` reports them like every other error: one line on
    stderr, and under ``--json`` one JSON error document on stdout."""

    def error(self, message):
        raise UsageError(self.prog, message, self.format_usage())


def build_parser() -> argparse.ArgumentParser:
    """The ``optform`` argument parser (standard library only: fast)."""
    import textwrap

    common = Parser(add_help=False)
    common.add_argument("--json", action="store_true",
                        help="one JSON document on stdout (progress stays on stderr)")
    common.add_argument("--out", type=Path, default=None,
                        help="folder for output files (default: a folder in ./optform-out)")
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an error")
    p = Parser(
        prog="optform", formatter_class=HelpFormatter, epilog=_top_epilog(),
        description="Communication-dependent control of multi-vehicle formations: reproduces\n"
                    "and corrects [P], 'Communication Dependent Control of Multi-Vehicle "
                    "Formations'.")
    p.add_argument("--version", action="version", version=f"optform {__version__}")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, cmd in COMMANDS.items():
        sp = sub.add_parser(name, parents=[common], help=cmd.help,
                            description=textwrap.fill(cmd.description, 88),
                            epilog=_epilog(cmd.examples), formatter_class=HelpFormatter)
        cmd.configure(sp)
        sp.set_defaults(target=cmd.target, accepts_extra=name == "bench")
    return p


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    for action in parser._actions:  # noqa: SLF001 - argparse keeps subparsers here
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            return action.choices[name]
    raise KeyError(name)  # pragma: no cover


# ------------------------------------------------------------------ classification
def exit_code_for(exc: BaseException) -> int:
    """The exit code for an exception that escaped a command.

    2 for user errors: every :class:`optform.errors.OptformError` (a refused input or
    parameter, raised with a message naming it); any :class:`OSError` (a file or folder
    that is missing, unreadable or not what was expected, an address that does not
    answer); input that is not valid UTF-8, TOML or JSON; and a module that is not
    installed (an optional dependency: the message names the extra to install; or a
    broken installation). 70 for anything else, including a missing ``optform.*``
    module: a bug.
    """
    import tomllib

    from .errors import OptformError

    if isinstance(exc, ModuleNotFoundError):
        return EXIT_INTERNAL if (exc.name or "optform").split(".")[0] == "optform" else EXIT_USAGE
    if isinstance(exc, OptformError | OSError | UnicodeDecodeError | json.JSONDecodeError
                  | tomllib.TOMLDecodeError):
        return EXIT_USAGE
    return EXIT_INTERNAL


def _message(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "(no message)"
    if isinstance(exc, ModuleNotFoundError) and exit_code_for(exc) == EXIT_USAGE:
        top = (exc.name or "").split(".")[0]
        if top in OPTIONAL_MODULES:
            extra = OPTIONAL_MODULES[top]
            how = f"pip install 'optform[{extra}]'" if extra else f"pip install {top}"
            return f"this needs the optional dependency {top!r}, not installed: {how}"
        return (f"optform's dependency {top!r} is not installed: reinstall optform "
                "(pip install optform) or install it")
    return f"{type(exc).__name__}: {text}"


def check_out_dir(out) -> None:
    """Refuse ``--out`` up front (before any computation) when it cannot be a folder we
    write into: an existing file, a path under a folder that is not writable, or a
    folder holding a symbolic link that leads outside it (a file written through it
    would land outside ``--out``).

    Raises
    ------
    InvalidParameterError
    """
    from .errors import InvalidParameterError

    if out is None:
        return
    p = Path(out)
    if p.is_dir():
        _refuse_escaping_links(p)
    if p.exists() and not p.is_dir():
        raise InvalidParameterError(f"--out={str(out)!r} is a file: expected a folder")
    parent = p
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InvalidParameterError(
            f"--out={str(out)!r} is invalid: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidParameterError(
            f"--out={str(out)!r} is not writable: no permission to write in {str(parent)!r}")


def _refuse_escaping_links(folder: Path) -> None:
    """Refuse a symbolic link inside ``folder`` (at any depth; linked folders are not
    entered) whose target resolves outside it."""
    from .errors import InvalidParameterError

    root = folder.resolve()
    for top, dirs, files in os.walk(folder):
        for name in dirs + files:
            entry = Path(top) / name
            if entry.is_symlink() and not entry.resolve().is_relative_to(root):
                raise InvalidParameterError(
                    f"--out={str(folder)!r} holds a symbolic link {str(entry)!r} that leads "
                    f"outside it, to {str(entry.resolve())!r}: a file written there would "
                    "land outside --out; remove the link")


def _run_command(args) -> int:
    check_out_dir(default_out(args.command, getattr(args, "out", None)))
    module, _, func = args.target.partition(":")
    rc = getattr(importlib.import_module(module), func)(args)
    return EXIT_OK if rc is None else int(rc)


def _wants_json(argv) -> bool:
    """``--json`` among the arguments (before a ``--``), for errors raised before parsing
    succeeded."""
    for a in (sys.argv[1:] if argv is None else list(argv)):
        if a == "--":
            return False
        if a == "--json":
            return True
    return False


EXIT_PIPE = 141  # 128 + SIGPIPE: what a shell reports for a writer whose reader left


def _stdout_closed() -> int:
    """Stdout's reader has gone (``optform ... | head -1``): point file descriptor 1 at
    the null device, so that nothing more (not even the final flush) fails, and return
    the conventional status, quietly."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    return EXIT_PIPE


def main(argv=None) -> int:
    """Entry point of the ``optform`` console script; returns the exit code.

    A closed stdout (a reader such as ``head`` that stops early) ends the command
    quietly with status 141; under ``--json`` every error, argument errors included,
    is one JSON document on stdout."""
    try:
        rc = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except BrokenPipeError:
        return _stdout_closed()


def _usage_error(exc: UsageError, as_json: bool) -> int:
    """One line on stderr (``optform CMD: error: ...``, pointing at ``--help`` for the
    usage) and, under ``--json``, the error document on stdout."""
    print(f"{exc.prog}: error: {exc.message} ({exc.prog} --help shows the options)",
          file=sys.stderr)
    if as_json:
        print(json.dumps({"error": {"type": "UsageError", "message": exc.message,
                                    "exit_code": EXIT_USAGE}}, indent=2))
    return EXIT_USAGE


def _main(argv) -> int:
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra and not args.accepts_extra:
            _subparser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    except UsageError as exc:
        return _usage_error(exc, _wants_json(argv))
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.extra = extra
    args.debug = getattr(args, "debug", False)
    as_json = bool(getattr(args, "json", False))
    if not as_json:
        rc, _ = _execute(args)
        return rc
    captured = io.StringIO()
    with _fd1_captured() as foreign, contextlib.redirect_stdout(captured):
        rc, error = _execute(args)
    # output written to file descriptor 1 behind Python's back (C libraries, child
    # processes) is not ours to put in the document: it goes to stderr
    text = foreign.read() if foreign is not None else ""
    if text.strip():
        sys.stderr.write(text if text.endswith("\n") else text + "\n")
    docs, rest = split_json(captured.getvalue())
    if rest.strip():
        sys.stderr.write(rest if rest.endswith("\n") else rest + "\n")
    if error is not None:
        doc = {"error": {"type": type(error).__name__, "message": _message(error),
                         "exit_code": rc}}
    elif rc == EXIT_INTERRUPTED and not docs:
        doc = {"error": {"type": "KeyboardInterrupt", "message": f"optform {args.command} "
                         "was interrupted before it finished", "exit_code": rc}}
    elif docs:
        doc = _one_document(docs)
    else:
        doc = {"exit_code": rc}
    print(json.dumps(_finite(doc), indent=2, allow_nan=False))
    return rc


def _execute(args) -> tuple[int, BaseException | None]:
    """Run the command; the exit code and the exception it raised (or None), with the
    one-line message already on stderr."""
    try:
        with _one_line_warnings(args.command):
            return _run_command(args), None
    except KeyboardInterrupt:
        print(f"optform {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED, None
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(f"optform {args.command}: {exc.code}", file=sys.stderr)
        return (exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)), None
    except BrokenPipeError:  # e.g. `optform study --list | head -1`
        return _stdout_closed(), None
    except Exception as exc:  # noqa: BLE001 - every command's errors are classified here
        rc = exit_code_for(exc)
        if args.debug:
            traceback.print_exc()
        if rc == EXIT_USAGE:
            print(f"optform {args.command}: error: {_message(exc)}", file=sys.stderr)
        else:
            print(f"optform {args.command}: internal error: {_message(exc)} -- this is a "
                  f"bug in optform {__version__}; please report it with the command line"
                  + ("" if args.debug else " and the traceback that --debug shows"),
                  file=sys.stderr)
        return rc, exc


@contextlib.contextmanager
def _one_line_warnings(command: str):
    """Warnings of a command as one line on stderr, ``optform CMD: warning: Category:
    message`` (the message names the scenario and the margin; the file and line of
    optform's source that issued it, and that source line, are not the user's concern)."""
    import warnings

    def one_line(message, category, filename, lineno, line=None):
        text = " ".join(str(message).split())
        return f"optform {command}: warning: {category.__name__}: {text}\n"

    saved = warnings.formatwarning  # (how warnings are shown; a recorder still records them)
    warnings.formatwarning = one_line
    try:
        yield
    finally:
        warnings.formatwarning = saved


@contextlib.contextmanager
def _fd1_captured():
    """Point file descriptor 1 at a temporary file for the duration (``--json``), so
    that C libraries and child processes cannot break the JSON document; yields a text
    reader of what they wrote (None where fd 1 cannot be duplicated)."""
    import tempfile

    try:
        sys.__stdout__.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        yield None
        return
    sink = tempfile.TemporaryFile(mode="w+b")
    os.dup2(sink.fileno(), 1)
    reader = io.StringIO()
    try:
        yield reader
    finally:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            sys.__stdout__.flush()
        os.dup2(saved, 1)
        os.close(saved)
        sink.seek(0)
        reader.write(sink.read().decode("utf-8", errors="replace"))
        reader.seek(0)
        sink.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
