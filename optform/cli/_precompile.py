"""``optform precompile``: :func:`optform._install.precompile_installation`, reported."""

from __future__ import annotations

import os

from .._install import precompile_installation
from ._args import EXIT_NEGATIVE, EXIT_OK
from ._render import Outcome

__all__ = ["command"]


def _where(cache: dict) -> str:
    where = cache.get("writes")
    if not where:
        return f"not cached: {cache.get('why', '')}"
    if cache.get("kind") == "installation":  # one __pycache__ per package folder
        where = os.path.join(os.path.dirname(os.path.dirname(where)), "**", "__pycache__")
    else:  # numba's per-source-folder subfolders are under it
        where = os.path.dirname(where)
    return f"cache ({cache.get('kind')}): {where}" + (f"; {cache['why']}" if cache.get("why")
                                                     else "")


def command(args) -> Outcome:
    """``optform precompile``: compile, then say what was compiled and where the cache is.

    Exit status 0 when every job ran and the code is cached; 1 when a job failed or no
    folder could be written (the code then compiles on first use, in every process
    without a cache).
    """
    report = precompile_installation(workers=args.workers)
    done = (f"compiled {report.compiled} function(s)" if report.compiled
            else "nothing to compile: the cache held everything")
    text = (f"{done}; {report.jobs} short runs in {report.workers} process(es), "
            f"{report.wall:.1f} s wall, {report.cpu:.1f} s of CPU\n{_where(report.cache)}")
    failed = report.failed or not report.cache.get("writes")
    return Outcome(document=report.to_dict(), text=text,
                   exit_code=EXIT_NEGATIVE if failed else EXIT_OK,
                   messages=tuple(f"optform precompile: failed: {line}"
                                  for line in report.failed))
