"""``optform margins``: stability margins of a named or file-given topology.

Examples::

    optform margins ring --n 10 --gain 0.5
    optform margins figure3 --law transformed --formation 1,2,3,4,5 --check
    optform margins graph.json --json
    optform margins --sweep-n 10,100,1000 --families ring,path,star,complete,rgg
    optform margins ring --n 5 --periods 3,4,5,3,4 --offsets 0,1,2,0,0
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from .._io import output_path
from .._validation import as_float_array
from ..analysis import margins, max_stable_gain, periods_stability
from ..errors import InvalidParameterError
from ..graphs import Topology, named
from ..graphs import load_topology as load_topology_file
from ._args import EXIT_NEGATIVE, default_out
from ._render import Outcome, fmt, table

__all__ = ["command", "load_topology"]

_FILE_SUFFIXES = (".json", ".npy", ".csv", ".txt")


def load_topology(spec: str, n: int | None, seed: int | None, *,
                  allow_large: bool = False) -> Topology:
    """A topology from a name (``optform.graphs.named``) or a file
    (:func:`optform.graphs.load_topology`: ``.json`` with the keys of a scenario's
    ``[topology]`` table, ``.npy`` or ``.csv``/``.txt`` adjacency).

    A ``spec`` that names an existing path (a file, or anything else that exists, which
    the reader then refuses), or ends in one of the file suffixes, is a file; anything
    else is a topology name. ``allow_large`` lifts the size limits
    (``--allow-large``).
    """
    path = Path(spec)
    if path.suffix.lower() in _FILE_SUFFIXES or os.path.lexists(path):
        return load_topology_file(path, allow_large=allow_large)
    name = "random_geometric" if spec == "rgg" else spec
    kwargs = {"rng": seed} if name in ("random_geometric", "k_nearest") else {}
    return named(name, None if name == "figure3" else n, allow_large=allow_large, **kwargs)


def _pinning(text, n):
    """``--pinning``: ``ones``, ``zeros`` or a comma list of ``a0_k >= 0``."""
    if text is None:
        return None
    if text == "ones":
        return np.ones(n)
    if text == "zeros":
        return np.zeros(n)
    try:
        values = [float(v) for v in text.replace(";", ",").split(",")]
    except ValueError:
        raise InvalidParameterError(
            f"--pinning={text!r} is invalid: expected 'ones', 'zeros' or a comma list of "
            "numbers a0_k >= 0") from None
    return as_float_array("--pinning", values, ndim=1)


def _out_dir(args) -> Path:
    out = default_out("margins", args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _draw_single(topology, m, ps, args, formation, pinning, out: Path) -> str:
    """The results' own plots: the margins (with the largest stable gain of the given
    individual periods marked), the simulation check and the periods' timeline."""
    # matplotlib only when a figure is drawn (--no-plot runs without it)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 1 + (m.check is not None) + (ps is not None)
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4.2), squeeze=False)
    axes = list(axes[0])
    marks = None
    if ps is not None:
        k_star, k_s = max_stable_gain(topology, args.periods, args.offsets,
                                      pinning=pinning, law=args.law, formation=formation)
        marks = {"K* individual periods": k_star, "sufficient K": k_s}
    m.plot(ax=axes.pop(0), marks=marks,
           title=f"margins of {topology.name} ({m.law} law, N = {m.n})")
    if m.check is not None:
        m.check.plot(ax=axes.pop(0))
    if ps is not None:
        ps.plot(ax=axes.pop(0))
    fig.tight_layout()
    path = output_path(out, f"margins_{topology.name}_{m.law}", ".png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def _sweep(args) -> Outcome:
    ns, fams = list(args.sweep_n), list(args.families)  # strict types of optform.cli._args
    rows = []
    t0 = time.perf_counter()
    for fam in fams:
        for n in ns:
            g = load_topology(fam, n, args.seed, allow_large=args.allow_large)
            m = margins(g, gain=args.gain, pinning=_pinning(args.pinning, n), method=args.method,
                        allow_large=args.allow_large)
            rows.append({"family": fam, "n": n, "lambda_2": m.lambda_2,
                         "lambda_max": m.lambda_max, "max_sampling_period": m.max_sampling_period,
                         "delay_margin": m.delay_margin,
                         "convergence_rate": m.convergence_rate})
            print(f"[margins] {fam} N={n} done ({time.perf_counter() - t0:.1f} s)",
                  file=sys.stderr)
    files = {}
    if args.plot:
        # matplotlib only when a figure is drawn (--no-plot runs without it)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        for fam in fams:
            rs = [r for r in rows if r["family"] == fam]
            x = [r["n"] for r in rs]
            a1.loglog(x, [max(r["lambda_2"], 1e-300) for r in rs], "o-", label=fam)
            a2.loglog(x, [r["max_sampling_period"] for r in rs], "o-", label=fam)
        a1.set_xlabel("N")
        a1.set_ylabel("lambda_2(L)")
        a2.set_xlabel("N")
        a2.set_ylabel(f"tau* at K = {args.gain:g} (s)")
        a1.legend(fontsize=8)
        a1.set_title("algebraic connectivity")
        a2.set_title("max common sampling period")
        fig.tight_layout()
        path = output_path(_out_dir(args), "margins_sweep", ".png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files["png"] = str(path)
    text = table(rows) + (f"\nplot: {files['png']}" if files else "")
    return Outcome(document={"sweep": rows, "files": files}, text=text)


def command(args: argparse.Namespace) -> Outcome:
    """``optform margins``: the margins of one topology (and of individual periods), or
    lambda_2 and tau* over N (``--sweep-n``); exit code 1 when ``--check`` disagrees."""
    if args.offsets is not None and args.periods is None:
        raise InvalidParameterError(
            f"--offsets={','.join(f'{v:g}' for v in args.offsets)} is given without --periods: "
            "expected --periods (the individual surfacing periods the offsets belong to)")
    if args.sweep_n is not None:
        unused = [flag for flag, given in (
            ("--check", args.check), ("--periods", args.periods is not None),
            ("--formation", args.formation is not None),
            ("--law", args.law != "displacement")) if given]
        if unused:
            raise InvalidParameterError(
                f"{', '.join(unused)} {'does' if len(unused) == 1 else 'do'} not apply to "
                "--sweep-n, which computes lambda_2 and "
                "tau* of the displacement law over N for --families: expected "
                f"{'it' if len(unused) == 1 else 'them'} without --sweep-n")
        return _sweep(args)
    g = load_topology(args.topology, args.n, args.seed, allow_large=args.allow_large)
    if args.plot:  # a name that cannot be a file name is refused before any work
        output_path(default_out("margins", args.out), f"margins_{g.name}_{args.law}", ".png")
    pinning = _pinning(args.pinning, g.n)
    formation = None if args.formation is None else np.asarray(args.formation)
    if args.check:
        print("[margins] simulating at 0.98x and 1.02x of each margin ...", file=sys.stderr)
    m = margins(g, gain=args.gain, pinning=pinning, law=args.law, formation=formation,
                check=args.check, method=args.method, rng=args.seed, allow_large=args.allow_large)
    payload = {"topology": g.name, **m.to_dict()}
    ps = None
    if args.periods is not None:
        ps = periods_stability(g, args.periods, args.offsets, gain=args.gain,
                               pinning=pinning, law=args.law, formation=formation)
        payload["periods"] = ps.to_dict()
    if args.plot:
        payload["files"] = {"png": _draw_single(g, m, ps, args, formation, pinning,
                                                _out_dir(args))}
    keys = ["lambda_2", "lambda_min", "lambda_max", "convergence_rate",
            "max_sampling_period", "delay_margin", "condition_number"]
    lines = [f"margins of {g!r}, law={m.law}, K={m.gain:g}",
             table([{"quantity": k, "value": getattr(m, k)} for k in keys])]
    lines += [f"- {note}" for note in m.notes]
    if ps is not None:
        p = ps.summary()
        lines.append(f"individual periods: exact={p['exact']} stable={p['stable']} "
                     f"rho={fmt(p['spectral_radius'])} sufficient={p['sufficient']} "
                     f"(sufficient gain {fmt(p['sufficient_gain'])})")
    if "files" in payload:
        lines.append(f"plot: {payload['files']['png']}")
    if args.check and m.check is not None and not m.check.agrees:
        return Outcome(document=payload, text="\n".join(lines), exit_code=EXIT_NEGATIVE,
                       messages=("optform margins: SIMULATION DISAGREES WITH A MARGIN: "
                                 + m.check.table(),))
    return Outcome(document=payload, text="\n".join(lines))
