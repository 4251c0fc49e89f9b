"""Shared side-by-side timing for the benchmark scripts.

Every benchmark times its peers in the same process, interleaved round by
round (so a burst of load on this noisy 2-core machine hits every peer alike),
and reports medians and ratios to a baseline. BLAS is pinned to one thread
with threadpoolctl: measured here, two BLAS threads made ``eigh(512)`` tens
of times slower under load.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

__all__ = ["compare", "print_table", "single_thread", "timeit_once"]


@contextmanager
def single_thread():
    """Limit BLAS/OpenMP pools to one thread for the duration of a benchmark."""
    with threadpool_limits(limits=1):
        yield


def timeit_once(fn: Callable[[], object]) -> tuple[float, object]:
    """Wall time of one call and its return value."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def compare(cases: dict[str, Callable[[], object]], *, repeat: int = 5,
            baseline: str | None = None, warmup: bool = True) -> list[dict]:
    """Time each case ``repeat`` times, interleaved; return rows with medians and ratios.

    Parameters
    ----------
    cases : dict name -> zero-argument callable
    repeat : int
        Rounds; each round calls every case once, in turn.
    baseline : str, optional
        Name of the case ratios are taken against (default: the fastest).
    """
    if warmup:
        for fn in cases.values():
            fn()
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeat):
        for name, fn in cases.items():
            dt, _ = timeit_once(fn)
            times[name].append(dt)
    med = {name: statistics.median(ts) for name, ts in times.items()}
    ref = med[baseline] if baseline is not None else min(med.values())
    return [
        {"case": name, "median_s": med[name], "min_s": min(times[name]),
         "ratio": med[name] / ref if ref > 0 else float("nan")}
        for name in cases
    ]


def print_table(rows: list[dict], *, title: str = "", file=None, as_json: bool = False) -> None:
    """Print rows (list of dicts with the same keys) as an aligned text table or JSON."""
    file = file or sys.stdout
    if as_json:
        print(json.dumps({"title": title, "rows": rows}, default=float), file=file)
        return
    if title:
        print(f"\n## {title}", file=file)
    if not rows:
        return
    keys = list(rows[0])

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    widths = {k: max(len(k), *(len(fmt(r.get(k, ""))) for r in rows)) for k in keys}
    print("  ".join(k.ljust(widths[k]) for k in keys), file=file)
    for r in rows:
        print("  ".join(fmt(r.get(k, "")).ljust(widths[k]) for k in keys), file=file)
