"""``optform demo``: the headline scenario of the studies' ``_demo`` module."""

from __future__ import annotations

import importlib

from ._args import default_out
from ._render import Outcome
from ._study import studies_package

__all__ = ["command"]


def command(args) -> Outcome:
    """``optform demo``: run the demo; its numbers are the JSON document.

    The demo prints its own tables on stdout without ``--json`` (they are the study's
    output when it runs as a script too); the outcome has no text of its own.
    """
    module = importlib.import_module(f"{studies_package().__name__}._demo")
    summary = module.main(out_dir=default_out("demo", args.out), quick=args.quick,
                          as_json=args.json)
    return Outcome(document=summary)
