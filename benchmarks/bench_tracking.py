"""Closed-loop tracking: N = 6 unicycles for 60 s at 100 Hz, per controller.

Run::

    python benchmarks/bench_tracking.py            # full: 60 s simulated, 5 rounds
    python benchmarks/bench_tracking.py --quick    # 10 s simulated, 2 rounds
    python benchmarks/bench_tracking.py --json

Cases (same reference, model and start for all):

* ``hand_position`` / ``kanayama``: the library path, ``track()``, which compiles
  law + saturation + RK4 into one CasADi step and runs the whole horizon as a
  single ``mapaccum`` call. The time includes sampling the Python reference
  callable at all 6001 instants.
* ``hand_position_stepwise``: the same compiled step called once per step from
  Python (a peer showing what the fused loop saves; still no symbol building).
* ``nmpc``: ``NMPC(horizon=10, dt=0.1)``, i.e. re-solved at 10 Hz with a 1 s
  look-ahead while the vehicles are integrated at 100 Hz (the control is held
  between solves). It runs once (not interleaved) because one run takes tens of
  seconds; the solve time per re-solve (6 per-vehicle ipopt NLPs) is reported.
  A shorter horizon than the test's ``horizon=20`` is used to keep the run short.

Target: under 2 s per 60 s run for the closed-form laws. BLAS/OpenMP pools are
pinned to one thread (threadpoolctl, via ``benchmarks._runner.single_thread``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._runner import compare, print_table, single_thread  # noqa: E402
from optform.tracking import NMPC, HandPosition, Kanayama, Unicycle, track  # noqa: E402
from optform.tracking._pipeline import (  # noqa: E402
    _REF_ROWS,
    _closed_loop_step,
    _sample_reference,
    _turn_rates,
)

N = 6
DT = 0.01
ANG = 2 * np.pi * np.arange(N) / N
OFFSETS = 2.0 * np.column_stack([np.cos(ANG), np.sin(ANG)])  # hexagon


def reference(t):
    """Hexagon whose centre moves along a sine path (a time-varying formation)."""
    c = np.array([0.5 * t, 2.0 * np.sin(0.2 * t)])
    cv = np.array([0.5, 0.4 * np.cos(0.2 * t)])
    return c + OFFSETS, np.tile(cv, (N, 1))


X0 = np.column_stack([np.random.default_rng(0).normal(size=(N, 2)) * 3.0, np.zeros(N)])
MODEL = Unicycle(s_min=0.0, s_max=1.5, omega_max=1.0)


def stepwise(controller, t_end):
    """Per-step loop over the compiled closed-loop step (peer of the fused mapaccum)."""
    steps = int(round(t_end / DT))
    times = DT * np.arange(steps + 1)
    pos, vel, acc = _sample_reference(reference, times, N)
    speed = np.hypot(vel[..., 0], vel[..., 1])
    heading = np.arctan2(vel[..., 1], vel[..., 0])
    turn = _turn_rates(vel, acc, DT)
    ref = np.concatenate([pos, vel, speed[..., None], heading[..., None], turn[..., None]], 2)
    ref = ref.transpose(0, 2, 1)  # (T, 7, N)
    assert ref.shape[1] == _REF_ROWS
    step = _closed_loop_step(controller, N, 1)
    lim = MODEL.limits(N)
    x = X0.T.copy()
    states = np.empty((steps + 1, 3, N))
    for k in range(steps + 1):
        states[k] = x
        x = np.asarray(step(x, ref[k], lim, DT)[0])
    return states


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 s simulated, 2 rounds")
    ap.add_argument("--json", action="store_true", help="machine-readable output")
    args = ap.parse_args(argv)
    t_end = 10.0 if args.quick else 60.0
    repeat = 2 if args.quick else 5
    hand, kan = HandPosition(look_ahead=0.2, gain=1.0), Kanayama()
    with single_thread():
        cases = {
            "hand_position": lambda: track(reference, X0, MODEL, hand, t_end=t_end, dt=DT),
            "kanayama": lambda: track(reference, X0, MODEL, kan, t_end=t_end, dt=DT),
            "hand_position_stepwise": lambda: stepwise(hand, t_end),
        }
        rows = compare(cases, repeat=repeat, baseline="hand_position")
        # check the peer computes the same trajectory as the library path
        fused = track(reference, X0, MODEL, hand, t_end=t_end, dt=DT).states
        peer = stepwise(hand, t_end).transpose(0, 2, 1)
        same = float(np.abs(fused - peer).max())
        for r in rows:
            r["steps"] = int(round(t_end / DT))
            r["target_s"] = 2.0 * t_end / 60.0 if r["case"] != "hand_position_stepwise" else ""
        nmpc = NMPC(horizon=10, dt=0.1)
        track(reference, X0, MODEL, nmpc, t_end=0.2, dt=DT)  # build and compile once
        t0 = time.perf_counter()
        res = track(reference, X0, MODEL, nmpc, t_end=t_end, dt=DT)
        wall = time.perf_counter() - t0
    st = res.stats
    rows.append({"case": "nmpc (H=10, dt=0.1, 10 Hz re-solve)", "median_s": wall, "min_s": wall,
                 "ratio": wall / rows[0]["median_s"], "steps": int(round(t_end / DT)),
                 "target_s": ""})
    nmpc_rows = [{
        "solves": st["nmpc_solves"],
        "solve_ms_mean (6 vehicles)": 1e3 * st["nmpc_solve_time_mean_s"],
        "solve_ms_max": 1e3 * st["nmpc_solve_time_max_s"],
        "per_vehicle_ms_mean": 1e3 * st["nmpc_solve_time_per_vehicle_mean_s"],
        "ipopt_iter_mean": st["nmpc_iterations_mean"],
        "failures": st["nmpc_failures"],
        "rms_error_after_20s": float(np.mean(res.rms_error(min(20.0, t_end / 2)))),
    }]
    title = f"tracking closed loop, N={N}, {t_end:g} s at {1 / DT:g} Hz (single BLAS thread)"
    print_table(rows, title=title, as_json=args.json)
    print_table(nmpc_rows, title="NMPC solve time per re-solve", as_json=args.json)
    if not args.json:
        print(f"\nstepwise peer vs fused: max state difference {same:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
