"""``optform certify``: analytic conditions and a seeded Monte Carlo for
self-triggered rule parameters (SPEC 7). Exit code 0 on PASS, 1 on FAIL."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the command's arguments."""
    parser.add_argument("--topology", default="path",
                        help="named topology: path, ring, star, complete, figure3 (default path)")
    parser.add_argument("--n", type=int, default=4, help="vehicles (default 4)")
    parser.add_argument("--rule", default="dfj",
                        help="dfj (default), relative, corrected, paper")
    parser.add_argument("--a", type=float, default=None, help="Young constant a (rule default)")
    parser.add_argument("--sigma", type=float, default=0.5, help="trigger margin in (0, 1)")
    parser.add_argument("--tau-min", type=float, default=None, help="shortest interval (s)")
    parser.add_argument("--tau-max", type=float, default=None,
                        help="longest interval (s; default 0.99/(K M_ii) per vehicle)")
    parser.add_argument("--gain", type=float, default=1.0, help="K")
    parser.add_argument("--pinning", type=float, default=0.0,
                        help="a0 of every vehicle (0: consensus; > 0: random formations)")
    parser.add_argument("--dim", type=int, default=1, choices=(1, 2))
    parser.add_argument("--trials", type=int, default=20, help="Monte Carlo runs")
    parser.add_argument("--horizon", type=float, default=30.0, help="run length (s)")
    parser.add_argument("--tol", type=float, default=1e-4, help="convergence: V_end <= tol V0")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    """Certify and print a PASS/FAIL table (or JSON); write the report under ``--out``."""
    from ..graphs import named
    from ._certify import certify_trigger

    topo = named(args.topology, args.n)
    out = getattr(args, "out", None) or Path("optform-out") / "certify"
    cert = certify_trigger(topo, rule=args.rule, a=args.a, sigma=args.sigma,
                           tau_min=args.tau_min, tau_max=args.tau_max, gain=args.gain,
                           pinning=args.pinning, dim=args.dim, trials=args.trials,
                           horizon=args.horizon, tol=args.tol, rng=args.seed, out=out,
                           progress=True)
    if getattr(args, "json", False):
        print(json.dumps(cert.to_dict(), indent=2, default=str))
    else:
        print(f"certify {args.rule} on {topo.name} (n={topo.n})")
        print(cert.table())
        print(f"report: {cert.report}")
    return 0 if cert.passed else 1
