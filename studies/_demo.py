"""``optform demo``: the headline scenario with a printed summary and plots.

Until the vehicle layer and the self-triggered rules land this shows [P] Fig 7
(continuous communication) and Fig 1 (common period 0.3 s) side by side.
"""

from __future__ import annotations

import sys
import time

import optform
from studies._common import plt, prepare_out, write_outputs
from studies._paper_setups import fig1_scenario, fig7_scenario


def main(out_dir="optform-out/demo", quick: bool = False, as_json: bool = False) -> dict:
    out = prepare_out(out_dir)
    t0 = time.perf_counter()
    runs = {"continuous (Fig 7)": fig7_scenario(), "period 0.3 s (Fig 1)": fig1_scenario()}
    results = {k: optform.simulate(sc, progress=False) for k, sc in runs.items()}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, (label, res) in zip(axes[:2], results.items(), strict=True):
        res.plot("trajectories", ax=ax, title=label)
        res.plot("error", ax=axes[2], label=label)
    axes[2].legend()
    rows = {label: res.summary() for label, res in results.items()}
    numbers = write_outputs("demo", out, {"runs": rows}, fig)
    if not as_json:
        keys = ("surfacings", "initial_error", "final_error", "convergence_time", "engine")
        print(f"{'run':<24}" + "".join(f"{k:>18}" for k in keys))
        for label, row in rows.items():
            cells = "".join(f"{(f'{v:.4g}' if isinstance(v, float) else str(v)):>18}"
                            for v in (row[k] for k in keys))
            print(f"{label:<24}{cells}")
        print(f"plots and numbers in {out} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return numbers
