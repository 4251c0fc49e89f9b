"""``optform certify``: CERTIFIED / REFUTED / UNKNOWN for a self-triggered rule's claim
(or a sampling schedule), with exit codes 0 / 1 / 3 (2: usage error)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .._io import output_path
from ..analysis import certify_schedule, certify_trigger, max_certified_tau
from ..errors import InvalidParameterError
from ..graphs import named
from ._args import EXIT_OK, EXIT_UNKNOWN, default_out
from ._margins import load_topology
from ._render import Outcome

__all__ = ["command"]


def command(args: argparse.Namespace) -> Outcome:
    """Certify, write the report and any counterexample under ``--out``; the outcome is
    the certificate (a table, or its ``to_dict()`` without the trace) and the verdict's
    exit code."""
    if args.topology == "figure3" and args.n is not None:
        named("figure3", args.n)  # refuses any n but 5 with the family's own message
    allow_large = bool(getattr(args, "allow_large", False))
    _refuse_unused(args)
    topo = load_topology(args.topology, 4 if args.n is None else args.n, args.seed,
                         allow_large=allow_large)
    out = default_out("certify", getattr(args, "out", None))
    _check_outputs(out, topo, args)
    as_json = getattr(args, "json", False)
    if args.schedule is not None:
        pinning = 1.0 if args.pinning is None else args.pinning
        if args.max_tau:
            res = max_certified_tau(topo, kind=args.schedule, pinning=pinning, gain=args.gain)
            c = res.certificate
            text = "\n".join([
                f"largest certified tau_max, {args.schedule} surfacing on {topo.name} "
                f"(n={topo.n}, K={args.gain:g}, pinning={pinning:g}):",
                f"  tau_max = {[round(float(v), 6) for v in res.tau_max]}",
                f"  ratio to 1/(K M_ii): {res.ratio_sufficient:.4f}   ratio to "
                f"2/(K lambda_max): {res.ratio_exact:.4f}",
                f"  LMI {'verified' if c.verified else 'NOT verified'} [{c.status}], "
                f"rate {c.decay_rate:.4g} 1/s, {c.size.get('rows')} rows, {c.time_s:.2f} s"])
            return Outcome(document=res.to_dict(), text=text,
                           exit_code=EXIT_OK if c.verified else EXIT_UNKNOWN)
        if args.tau_max is None or not math.isfinite(args.tau_max):
            raise InvalidParameterError(
                f"--tau-max={args.tau_max!r} is invalid with --schedule: expected a finite "
                "interval bound (s), or --max-tau")
        extra = {} if args.tau_min is None else {"tau_min": args.tau_min}
        cert = certify_schedule(topo, args.tau_max, kind=args.schedule, pinning=pinning,
                                gain=args.gain, dim=args.dim, trials=args.trials,
                                horizon=args.horizon, search=args.search, rng=args.seed,
                                out=out, progress=not as_json, allow_large=allow_large,
                                **extra)
    else:
        cert = certify_trigger(topo, rule=args.rule, a=args.a, sigma=args.sigma,
                               epsilon=args.epsilon, tau_min=args.tau_min,
                               tau_max=args.tau_max, gain=args.gain,
                               pinning=0.0 if args.pinning is None else args.pinning,
                               dim=args.dim, trials=args.trials, horizon=args.horizon,
                               lmi=args.lmi, search=args.search, rng=args.seed,
                               executor=args.executor, workers=args.workers, out=out,
                               progress=False, allow_large=allow_large)
    text = (f"certify {cert.claim.get('subject')} on {topo.name} (n={topo.n})\n"
            f"{cert.table()}\nreport: {cert.report}")
    return Outcome(document=lambda: _document(cert), text=text, exit_code=cert.exit_code)


def _document(cert) -> dict:
    """The certificate's ``to_dict()`` without its trace (the run's arrays, in the
    report's ``.npz``)."""
    doc = cert.to_dict()
    doc.pop("trace", None)
    return doc


#: options of a rule's certificate that a schedule's certificate does not use
_RULE_ONLY = ("a", "sigma", "epsilon")


def _refuse_unused(args) -> None:
    """Refuse options the chosen certificate would ignore (they would be silently
    dropped otherwise)."""
    if args.max_tau and args.schedule is None:
        raise InvalidParameterError("--max-tau needs --schedule periodic or individual")
    if args.schedule is not None:
        given = [f"--{k.replace('_', '-')}" for k in _RULE_ONLY if getattr(args, k) is not None]
        if not args.lmi:
            given.append("--no-lmi")
        if args.executor != "auto" or args.workers is not None:
            given.append("--executor/--workers")
        if given:
            raise InvalidParameterError(
                f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} to a rule's "
                f"certificate (--rule), not to --schedule {args.schedule}: expected "
                f"{'it' if len(given) == 1 else 'them'} without --schedule")
        if args.max_tau:
            unused = [flag for flag, used in (
                ("--tau-max", args.tau_max is not None), ("--tau-min", args.tau_min is not None),
                ("--no-search", not args.search)) if used]
            if unused:
                raise InvalidParameterError(
                    f"{', '.join(unused)} {'does' if len(unused) == 1 else 'do'} not apply to "
                    "--max-tau, which finds the largest certified tau_max by bisection: "
                    f"expected {'it' if len(unused) == 1 else 'them'} without --max-tau")


def _check_outputs(out: Path, topo, args) -> None:
    """The report (``.json``, ``.npz``) and the counterexample (``.toml``) that certify
    writes, checked inside ``--out`` before any work (a name that is not a safe file
    name, or a symbolic link planted under one of these names, is refused)."""
    if args.max_tau:
        return  # prints only
    label = f"certify_{topo.name}_{args.schedule if args.schedule is not None else args.rule}"
    for name, suffix in ((label, ".json"), (label, ".npz"), (f"{label}_counterexample", ".toml")):
        output_path(out, name, suffix)
