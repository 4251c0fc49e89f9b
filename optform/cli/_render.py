"""What a command shows, in one place: the :class:`Outcome` a command returns, and
:func:`render`, which writes it as text or as the one JSON document of ``--json``.

A command calls the public API, receives its result records and builds an
:class:`Outcome` from them: the JSON document (from the records' ``to_dict()``), the
text a reader sees without ``--json`` (from their ``summary()`` and tables), the exit
code, and the lines for stderr (a verdict's explanation). Progress goes to stderr
while the command runs; stdout carries what :func:`render` writes and nothing else.
The JSON is written by the one encoder of optform, :func:`optform._json.to_json`
(non-finite numbers as the strings ``"nan"``, ``"inf"``, ``"-inf"``).

Standard library only (the error documents of ``optform --help``'s parser use it).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from .._json import to_json

__all__ = ["Outcome", "render", "error_outcome", "table", "key_values", "fmt"]


@dataclass(frozen=True)
class Outcome:
    """What a command hands back to be shown.

    Attributes
    ----------
    document : dict, callable or None
        The ``--json`` document (plain data, numpy values and non-finite floats
        allowed: the encoder converts them), or a function returning it (called only
        under ``--json``: a document that costs work to build). None:
        ``{"exit_code": ...}``.
    text : str or None
        What the command prints on stdout without ``--json`` (a final newline is
        added). None: nothing.
    exit_code : int
        The exit status (``optform.cli.EXIT_CODES``).
    messages : tuple of str
        Lines for stderr, in both modes (why the exit code is not 0, say).
    """

    document: dict | Callable[[], dict] | None = None
    text: str | None = None
    exit_code: int = 0
    messages: tuple[str, ...] = ()


def error_outcome(kind: str, message: str, exit_code: int, line: str | None = None) -> Outcome:
    """The outcome of a command that failed: the error document ``{"error": {"type",
    "message", "exit_code"}}`` and the one line for stderr (``line``)."""
    return Outcome(document={"error": {"type": kind, "message": message,
                                       "exit_code": exit_code}},
                   exit_code=exit_code, messages=() if line is None else (line,))


def render(outcome: Outcome, as_json: bool) -> int:
    """Write ``outcome`` (its document under ``--json``, else its text) on stdout and its
    messages on stderr; return its exit code."""
    if as_json:
        doc = outcome.document() if callable(outcome.document) else outcome.document
        sys.stdout.write(to_json({"exit_code": outcome.exit_code} if doc is None else doc)
                         + "\n")
    elif outcome.text:
        sys.stdout.write(outcome.text if outcome.text.endswith("\n") else outcome.text + "\n")
    for line in outcome.messages:
        print(line, file=sys.stderr)
    return outcome.exit_code


# ------------------------------------------------------------------ text
def fmt(v) -> str:
    """A value in a table: floats to 6 significant digits."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def table(rows: list[dict]) -> str:
    """Rows (dictionaries with the same keys) as aligned columns under their keys."""
    keys = list(rows[0])
    w = {k: max(len(k), *(len(fmt(r[k])) for r in rows)) for k in keys}
    lines = ["  ".join(k.ljust(w[k]) for k in keys)]
    lines += ["  ".join(fmt(r[k]).ljust(w[k]) for k in keys) for r in rows]
    return "\n".join(lines)


def key_values(info: dict) -> str:
    """One ``key  value`` line per entry, keys aligned, floats to 4 significant digits."""
    width = max(len(k) for k in info)
    lines = []
    for k, v in info.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        lines.append(f"{k.ljust(width)}  {v}")
    return "\n".join(lines)
