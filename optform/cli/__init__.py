"""The ``optform`` command line: demo, run, study, margins, certify, sweep, precompile, bench.

Every subcommand takes ``--json`` (one JSON document on stdout), ``--out DIR`` (where
files go) and ``--debug`` (tracebacks). Building the parser imports the standard
library and :mod:`optform.cli._args` only, which holds every subcommand's arguments; a
command's module is imported when it runs, so ``optform --help`` stays fast.

A command is thin: it calls optform's public API, receives result records and returns
an :class:`Outcome` (the JSON document built from the records' ``to_dict()``, the text
built from their summaries and tables, the exit code, lines for stderr), which one
renderer writes (:mod:`optform.cli._render`). Nothing captures or re-parses what a
command prints: progress goes to stderr, and under ``--json`` stdout carries the one
document only (whatever else writes to stdout meanwhile is sent to stderr).

Exit codes (:data:`EXIT_CODES`): 0 success, 1 a negative verdict, 2 a user error, 3
certify UNKNOWN, 70 an internal error, 130 interrupted, 141 stdout closed by its reader
(quietly). :func:`main` catches every exception and classifies it
(:func:`exit_code_for`): a user error prints one line, ``optform CMD: error: ...``;
anything else prints one line asking to report it.

JSON conventions: exactly one document on stdout, written by optform's one encoder
(:func:`to_json`): non-finite numbers (not valid JSON) are the strings ``"nan"``,
``"inf"`` and ``"-inf"`` (``float()`` reads them back). On an error the document is
``{"error": {"type", "message", "exit_code"}}``.

Modules: ``_args`` (arguments, exit codes), ``_main`` (parsing, dispatch,
classification), ``_render`` (:class:`Outcome`, text and JSON), and one per command:
``_demo``, ``_run``, ``_study``, ``_margins``, ``_certify``, ``_sweep``, ``_precompile``,
``_bench``.
"""

from __future__ import annotations

from .._lazy import lazy_names

#: module of this package -> the public names it defines (``__all__`` in this order);
#: each is imported on first use, so that ``optform --help`` imports the parser only
_MODULES = {
    "_main": ("main", "build_parser", "exit_code_for", "repo_root"),
    "_study": ("study_names", "resolve_study", "run_study"),
    "_render": ("Outcome", "to_json"),  # to_json: optform's one encoder (optform._json)
    "_args": ("EXIT_CODES",),
}
__getattr__, __dir__, __all__ = lazy_names(__name__, _MODULES, globals())
