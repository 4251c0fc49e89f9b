"""The ``optform`` command: parse the arguments, run the command, classify what escapes.

:func:`main` builds the parser (standard library only: the arguments are
:mod:`optform.cli._args`), imports the module of the chosen command and calls it; the
command returns an :class:`~optform.cli.Outcome`, which :func:`optform.cli._render.render`
writes as text or as the one ``--json`` document. Every exception is classified here
(:func:`exit_code_for`): a user error prints one line, ``optform CMD: error: ...``;
anything else prints one line asking to report it; under ``--json`` both are an error
document ``{"error": {"type", "message", "exit_code"}}`` on stdout.

Under ``--json`` stdout carries that document and nothing else: while the command runs,
whatever else writes to stdout (a stray ``print``, a C library's banner, a child
process) is sent to stderr (:func:`_stdout_to_stderr`). A closed stdout (``optform ...
| head -1``) ends the command quietly with status 141.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import sys
import traceback
from pathlib import Path

from .. import __version__
from ..errors import InvalidParameterError, OptformError
from ._args import (
    COMMANDS,
    EXIT_CODES,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_PIPE,
    EXIT_USAGE,
    OPTIONAL_MODULES,
    HelpFormatter,
    checkout_root,
    default_out,
)
from ._render import Outcome, error_outcome, render

__all__ = ["main", "build_parser", "exit_code_for", "check_out_dir", "repo_root"]


def repo_root() -> Path | None:
    """The source checkout holding ``optform/``, ``studies/`` and ``benchmarks/``, or
    None when optform is installed from a wheel."""
    return checkout_root()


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
    import tomllib  # (the standard library's; ~2 ms that optform --help need not pay)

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
    root = folder.resolve()
    for top, dirs, files in os.walk(folder):
        for name in dirs + files:
            entry = Path(top) / name
            if entry.is_symlink() and not entry.resolve().is_relative_to(root):
                raise InvalidParameterError(
                    f"--out={str(folder)!r} holds a symbolic link {str(entry)!r} that leads "
                    f"outside it, to {str(entry.resolve())!r}: a file written there would "
                    "land outside --out; remove the link")


def _run_command(args) -> Outcome:
    check_out_dir(default_out(args.command, getattr(args, "out", None)))
    module, _, func = args.target.partition(":")
    outcome = getattr(importlib.import_module(module), func)(args)
    if not isinstance(outcome, Outcome):
        raise TypeError(f"optform {args.command} returned {type(outcome).__name__}: expected "
                        "an optform.cli.Outcome")
    return outcome


def _wants_json(argv) -> bool:
    """``--json`` among the arguments (before a ``--``), for errors raised before parsing
    succeeded."""
    for a in (sys.argv[1:] if argv is None else list(argv)):
        if a == "--":
            return False
        if a == "--json":
            return True
    return False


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


def _usage_error(exc: UsageError) -> Outcome:
    """One line on stderr (``optform CMD: error: ...``, pointing at ``--help`` for the
    usage) and, under ``--json``, the error document."""
    return error_outcome("UsageError", exc.message, EXIT_USAGE,
                         f"{exc.prog}: error: {exc.message} ({exc.prog} --help shows the "
                         "options)")


def _main(argv) -> int:
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra and not args.accepts_extra:
            _subparser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    except UsageError as exc:
        return render(_usage_error(exc), _wants_json(argv))
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.extra = extra
    args.debug = getattr(args, "debug", False)
    as_json = bool(getattr(args, "json", False))
    return render(_execute(args, as_json), as_json)


def _execute(args, as_json: bool) -> Outcome:
    """Run the command: its outcome, or the outcome of the exception it raised (the
    one-line message, and the traceback under ``--debug``)."""
    command = args.command
    try:
        with _one_line_warnings(command), _stdout_to_stderr(as_json):
            return _run_command(args)
    except KeyboardInterrupt:
        return error_outcome("KeyboardInterrupt", f"optform {command} was interrupted before "
                             "it finished", EXIT_INTERRUPTED, f"optform {command}: interrupted")
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        return Outcome(exit_code=rc, messages=(f"optform {command}: {exc.code}",)
                       if isinstance(exc.code, str) else ())
    except BrokenPipeError:  # e.g. `optform study --list | head -1`: main ends quietly
        raise
    except Exception as exc:  # noqa: BLE001 - every command's errors are classified here
        rc = exit_code_for(exc)
        if args.debug:
            traceback.print_exc()
        if rc == EXIT_USAGE:
            line = f"optform {command}: error: {_message(exc)}"
        else:
            line = (f"optform {command}: internal error: {_message(exc)} -- this is a bug in "
                    f"optform {__version__}; please report it with the command line"
                    + ("" if args.debug else " and the traceback that --debug shows"))
        return error_outcome(type(exc).__name__, _message(exc), rc, line)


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
def _stdout_to_stderr(active: bool):
    """Under ``--json`` (``active``), send to stderr whatever writes to stdout while the
    command runs: Python's ``sys.stdout`` and file descriptor 1 (C libraries, child
    processes), so that stdout carries the one document :func:`render` writes after.
    Nothing is captured or parsed; where fd 1 cannot be duplicated only ``sys.stdout``
    is redirected."""
    if not active:
        yield
        return
    stdout = sys.stdout
    saved = None
    try:
        stdout.flush()
        sys.__stdout__.flush()
        saved = os.dup(1)
        os.dup2(2, 1)
    except (OSError, ValueError, AttributeError):
        saved = None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            stdout.flush()
            sys.__stdout__.flush()
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)
