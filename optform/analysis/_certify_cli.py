"""``optform certify``: CERTIFIED / REFUTED / UNKNOWN for a self-triggered rule's claim
(or a sampling schedule), with exit codes 0 / 1 / 3 (2: usage error)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .._cli_args import configure_certify, default_out

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the command's arguments (defined in the light ``optform._cli_args``)."""
    configure_certify(parser)


def run(args: argparse.Namespace) -> int:
    """Certify, print a table (or one JSON document), write the report and any
    counterexample under ``--out``; return the verdict's exit code."""
    from ..cli import to_json
    from ..errors import InvalidParameterError
    from ._certify import EXIT_CODES, certify_schedule, certify_trigger, max_certified_tau
    from ._cli import load_topology

    if args.topology == "figure3" and args.n is not None:
        from ..graphs import named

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
            doc = res.to_dict()
            if as_json:
                print(to_json(doc))
            else:
                print(f"largest certified tau_max, {args.schedule} surfacing on {topo.name} "
                      f"(n={topo.n}, K={args.gain:g}, pinning={pinning:g}):")
                print(f"  tau_max = {[round(float(v), 6) for v in res.tau_max]}")
                print(f"  ratio to 1/(K M_ii): {res.ratio_sufficient:.4f}   ratio to "
                      f"2/(K lambda_max): {res.ratio_exact:.4f}")
                c = res.certificate
                print(f"  LMI {'verified' if c.verified else 'NOT verified'} [{c.status}], "
                      f"rate {c.decay_rate:.4g} 1/s, {c.size.get('rows')} rows, "
                      f"{c.time_s:.2f} s")
            return 0 if res.certificate.verified else EXIT_CODES["UNKNOWN"]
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
    if as_json:
        doc = cert.to_dict()
        doc.pop("trace", None)
        print(to_json(doc))
    else:
        print(f"certify {cert.claim.get('subject')} on {topo.name} (n={topo.n})")
        print(cert.table())
        print(f"report: {cert.report}")
    return cert.exit_code


#: options of a rule's certificate that a schedule's certificate does not use
_RULE_ONLY = ("a", "sigma", "epsilon")


def _refuse_unused(args) -> None:
    """Refuse options the chosen certificate would ignore (they would be silently
    dropped otherwise)."""
    from ..errors import InvalidParameterError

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
    from .._io import output_path

    if args.max_tau:
        return  # prints only
    label = f"certify_{topo.name}_{args.schedule if args.schedule is not None else args.rule}"
    for name, suffix in ((label, ".json"), (label, ".npz"), (f"{label}_counterexample", ".toml")):
        output_path(out, name, suffix)
