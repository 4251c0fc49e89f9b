"""``optform run FILE``: simulate a TOML scenario, save the result and a summary figure."""

from __future__ import annotations

import sys
import time

from .. import load_scenario, simulate
from .._io import output_path
from .._limits import human_bytes
from ..sim._guards import PROGRESS_RESULT_ENTRIES
from ._args import default_out
from ._render import Outcome

__all__ = ["command"]


def command(args) -> Outcome:
    """``optform run FILE``: simulate, save the result and (unless --no-plot) a PNG."""
    allow_large = bool(getattr(args, "allow_large", False))
    scenario = load_scenario(args.file, allow_large=allow_large)
    out = default_out("run", args.out)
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
    text = "\n".join(f"{k:>20}: {v}" for k, v in summary.items())
    return Outcome(
        document={"scenario": scenario.name, "summary": summary, "result": str(path),
                  "plot": None if png is None else str(png)},
        text=f"{scenario.name}\n{text}\nresult: {path}" + (f"\nplot: {png}" if png else ""))


def _large_result(result) -> str:
    """A description of ``result``'s size when it is above ``PROGRESS_RESULT_ENTRIES``
    (:mod:`optform.sim._guards`), else ""."""
    entries = 3 * result.positions.size + len(result.events) * (5 + 2 * result.dim)
    if entries <= PROGRESS_RESULT_ENTRIES:
        return ""
    return (f"{human_bytes(8 * entries)} ({result.t.size} samples x {result.n} vehicles, "
            f"{len(result.events)} events)")


def _summary_figure(result):
    # matplotlib only when a figure is drawn (--no-plot runs without it)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    result.plot("trajectories", ax=axes[0], axis=None if result.dim > 1 else 0)
    result.plot("error", ax=axes[1])
    fig.tight_layout()
    return fig
