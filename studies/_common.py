"""Helpers shared by the studies: output folder, headless matplotlib, JSON files.

Figures: vehicles are numbered 1..N in every label (see :mod:`optform.plot`);
:func:`capture_figures` hands the figures a study draws to a caller (the figure
test) without running the study twice.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from optform.results import to_json  # noqa: E402

__all__ = ["plt", "prepare_out", "write_outputs", "capture_figures", "CONTROLLER_COLORS"]

#: Colours of the tracking controllers in the studies' error plots: outside the first
#: colours of the cycle, which are the vehicles' (vehicle i is colour C(i-1)).
CONTROLLER_COLORS = {"hand_position": "C8", "kanayama": "C9", "nmpc": "C4"}

#: Dicts that :func:`write_outputs` adds ``name -> Figure`` to (see :func:`capture_figures`).
_CAPTURES: list[dict] = []


@contextlib.contextmanager
def capture_figures():
    """Collect the figures that :func:`write_outputs` saves inside the ``with`` block.

    Yields a dict ``name -> matplotlib Figure``, filled as studies write their
    outputs (the PNG is written as usual). The figures stay drawable after
    ``write_outputs`` closes them through pyplot; :func:`optform.plot.check_figure`
    gives them an Agg canvas again. Blocks nest; each sees the figures written
    inside it.

    Examples
    --------
    >>> from studies import fig02_surfacing_timeline as study   # doctest: +SKIP
    >>> with capture_figures() as figs:                          # doctest: +SKIP
    ...     study.main(out_dir="/tmp/out", quick=True)
    >>> figs["fig02_surfacing_timeline"]                         # doctest: +SKIP
    <Figure size 1200x380 with 3 Axes>
    """
    figs: dict = {}
    _CAPTURES.append(figs)
    try:
        yield figs
    finally:
        _CAPTURES.remove(figs)



def prepare_out(out_dir) -> Path:
    """Create and return the output folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_outputs(name: str, out_dir, numbers: dict, fig=None) -> dict:
    """Write ``<name>.png`` (if ``fig``) and ``<name>.json`` into ``out_dir``.

    Returns the numbers with the written paths added under ``"files"``.
    """
    out = prepare_out(out_dir)
    files = {}
    if fig is not None:
        png = out / f"{name}.png"
        fig.savefig(png, dpi=110, bbox_inches="tight")
        for figs in _CAPTURES:
            figs[name] = fig
        plt.close(fig)
        files["png"] = str(png)
    numbers = dict(numbers)
    numbers["files"] = files | {"json": str(out / f"{name}.json")}
    (out / f"{name}.json").write_text(to_json(numbers))
    return numbers
