"""Argument definitions of every ``optform`` subcommand, and the exit codes, kept light.

Building the parser (``optform --help``, and every command before it runs) imports
this module and the standard library only: no numpy, cvxpy, CasADi, python-control
or matplotlib. A command's implementation is imported when the command runs
(:data:`COMMANDS` names it as ``"module:function"``).

The choice lists below repeat names that the registries define (laws, trigger rules,
executors, topologies: :mod:`optform._registry`) because importing the modules that fill
the registries costs seconds; ``tests/cli/test_cli_args.py`` checks that both agree. The
argument types (``positive_int``, ``positive_int_list``, ``float_list``, ...) are strict:
``--n 3.7``, ``--sweep-n 10.7`` or ``--families ,`` are refused before anything runs.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from .._limits import DEFAULT_CASE_TIMEOUT, DEFAULT_MAX_CASES

__all__ = ["COMMANDS", "Command", "EXIT_CODES", "HelpFormatter", "LAWS", "TRIGGER_RULES",
           "MARGIN_FAMILIES", "TOPOLOGIES", "EXECUTORS", "EIGEN_METHODS", "OPTIONAL_MODULES"]

#: formation laws (the registry optform.formation.LAWS)
LAWS = ("displacement", "transformed", "weighted")
#: self-triggered rules (the names of optform.comm.TRIGGER_RULES)
TRIGGER_RULES = ("dfj", "dynamic_dfj", "zdrift", "hub", "relative", "paper", "corrected")
#: named topologies (optform.graphs.NAMES)
TOPOLOGIES = ("complete", "cycle", "figure3", "grid", "k_nearest", "knn", "path",
              "random_geometric", "rgg", "ring", "star")
#: families of ``optform margins --sweep-n``
MARGIN_FAMILIES = ("ring", "path", "star", "complete", "rgg")
#: sweep executors (optform.sweep.EXECUTORS)
EXECUTORS = ("serial", "processes", "dask")
#: eigen-solvers of ``optform margins --method``
EIGEN_METHODS = ("auto", "dense", "sparse")

#: folder of each command's outputs without ``--out`` (under ``./optform-out``); bench
#: writes nothing without ``--out``
DEFAULT_OUT_DIRS = {"demo": "demo", "run": "runs", "study": "studies", "margins": "margins",
                    "certify": "certify", "sweep": "sweeps"}


def default_out(command: str, out=None) -> Path | None:
    """The folder a command writes into: ``--out``, else ``./optform-out/<its folder>``
    (:data:`DEFAULT_OUT_DIRS`; None for a command that writes nothing without ``--out``)."""
    if out is not None:
        return Path(out)
    sub = DEFAULT_OUT_DIRS.get(command)
    return None if sub is None else Path("optform-out") / sub


#: Exit codes of every command (also in ``optform --help`` and the README).
EXIT_CODES = {
    0: "success",
    1: "a negative verdict: certify REFUTED, a sweep with failed cases, a margins --check "
       "disagreement, a study that failed under 'study all'",
    2: "user error: invalid arguments, an input file that is missing, unreadable or "
       "invalid, a parameter refused by optform.errors, a dependency not installed",
    3: "certify UNKNOWN: neither a proof nor a counterexample",
    70: "internal error (a bug in optform): a one-line message asks you to report it; "
        "--debug shows the traceback",
    130: "interrupted (Ctrl-C): what finished is stored (optform sweep: rerun to resume)",
    141: "stdout was closed by its reader (optform ... | head -1): stopped quietly",
}
EXIT_OK, EXIT_NEGATIVE, EXIT_USAGE, EXIT_UNKNOWN, EXIT_INTERNAL = 0, 1, 2, 3, 70
EXIT_INTERRUPTED = 130
EXIT_PIPE = 141  # 128 + SIGPIPE: what a shell reports for a writer whose reader left

#: optional modules -> the extra of pyproject.toml that installs them (the message of a
#: missing one, and ``optform bench``'s check of a script's imports)
OPTIONAL_MODULES = {"lap": "bench", "ortools": "bench", "dask": "dask", "distributed": "dask",
                    "pandas": "pandas", "sphinx": "docs", "numpydoc": "docs"}


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the line breaks of descriptions and epilogs; shows defaults that are set."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("%(default)" not in text and action.default not in (None, False, argparse.SUPPRESS)
                and action.option_strings and action.nargs != 0):
            text += " (default: %(default)s)"
        return text


def _csv(values) -> str:
    return ", ".join(values)


# ------------------------------------------------------------------ strict argument types
# argparse calls these on the text of an option; an ArgumentTypeError becomes the one-line
# usage error ``optform CMD: error: argument --X: ...`` (exit code 2).
def _number(text: str, *, finite: bool = True) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if value != value or (finite and value in (float("inf"), float("-inf"))):
        raise argparse.ArgumentTypeError(
            f"{text!r} is invalid: expected a {'finite ' if finite else ''}number (not NaN)")
    return value


def finite_float(text: str) -> float:
    """A finite number (``nan`` and ``inf`` refused)."""
    return _number(text)


def float_or_inf(text: str) -> float:
    """A number, ``inf`` allowed, ``nan`` refused."""
    return _number(text, finite=False)


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an integer: expected an integer >= {minimum}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected an integer >= {minimum}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (``3.7`` and ``0`` refused)."""
    return _integer(text, 1)


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    return _integer(text, 0)


def _items(text: str, what: str) -> list[str]:
    items = [t.strip() for t in text.replace(";", ",").split(",")]
    if not any(items):
        raise argparse.ArgumentTypeError(f"{text!r} is empty: expected a comma list of {what}")
    if not all(items):
        raise argparse.ArgumentTypeError(f"{text!r} has an empty item: expected a comma list of "
                                         f"{what}")
    return items


def positive_int_list(text: str) -> list[int]:
    """A comma list of integers >= 1 (``10,100``; ``10.7`` refused)."""
    out = []
    for item in _items(text, "integers >= 1"):
        try:
            out.append(positive_int(item))
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"in {text!r}: {exc}") from None
    return out


def float_list(text: str) -> list[float]:
    """A comma list of finite numbers (``1,2.5,3``)."""
    out = []
    for item in _items(text, "numbers"):
        try:
            out.append(finite_float(item))
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"in {text!r}: {exc}") from None
    return out


def choice_list(choices):
    """A type for a comma list of names, each one of ``choices``."""
    def parse(text: str) -> list[str]:
        items = _items(text, "names from " + _csv(choices))
        for item in items:
            if item not in choices:
                raise argparse.ArgumentTypeError(
                    f"{item!r} is not known: expected a comma list from {_csv(choices)}")
        return items

    parse.__name__ = "choice_list"
    return parse


# ------------------------------------------------------------------ light commands
def configure_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="a 30 s horizon instead of 60 s")


def configure_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path, help="TOML scenario file (see examples/*.toml)")
    p.add_argument("--no-plot", dest="plot", action="store_false",
                   help="save the result only, do not draw the PNG")
    p.add_argument("--allow-large", dest="allow_large", action="store_true",
                   help="run even above the documented size limits: the input file's "
                        "size and its topology's (optform._limits), the run's memory and "
                        "work (optform.sim._guards); refused by default, before allocating")


#: the studies whose ``main`` takes ``SWEEP_STUDY_OPTIONS`` (run into a resumable database)
SWEEP_STUDIES = ("comm_savings", "sweep_topology_atlas", "sweep_trigger_tradeoff")
#: options of ``optform study`` that only those studies take
SWEEP_STUDY_OPTIONS = ("resume", "seeds", "executor", "workers")


def configure_study(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="?", default=None,
                   help="study name, or a unique prefix of one (fig01), or 'all'")
    p.add_argument("--list", action="store_true", help="list the studies and exit")
    p.add_argument("--quick", action="store_true", help="short horizons (smoke test)")
    sweep = p.add_argument_group(f"sweep-backed studies ({', '.join(SWEEP_STUDIES)})")
    sweep.add_argument("--resume", action="store_true",
                       help="continue the study's database in OUT (stored cases are "
                       "skipped); without it the study starts afresh")
    sweep.add_argument("--seeds", type=positive_int, default=None,
                       help="seeds per cell (default: the study's, 50 for the atlases)")
    sweep.add_argument("--executor", choices=EXECUTORS, default=None,
                       help="where the cases run (default serial)")
    sweep.add_argument("--workers", type=positive_int, default=None,
                       help="processes / LocalCluster workers (default: CPU count)")


def configure_precompile(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=positive_int, default=None,
                   help="processes compiling at once (default: CPU count)")


def configure_bench(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="benchmark: " + _csv(bench_names() or ("(needs a checkout)",)))
    p.add_argument("--quick", action="store_true", help="the script's short run")
    # any other option (e.g. --sizes 8,32) is handed to the script


# ------------------------------------------------------------------ delegated commands
def configure_margins(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``optform margins`` (run by :mod:`optform.cli._margins`)."""
    parser.add_argument("topology", nargs="?", default="ring",
                        help="topology name (" + _csv(TOPOLOGIES) + ") or a file (.json with "
                             "the keys of a scenario's [topology] table: n and edges, "
                             "adjacency, or name and n; .npy or .csv adjacency)")
    parser.add_argument("--n", type=positive_int, default=10,
                        help="number of vehicles (named topologies)")
    parser.add_argument("--gain", type=finite_float, default=1.0, help="gain K > 0")
    parser.add_argument("--law", default="displacement", choices=LAWS, help="formation law")
    parser.add_argument("--pinning", default=None,
                        help="'ones', 'zeros' or a comma list of a0_k (default: the law's)")
    parser.add_argument("--formation", type=float_list, default=None,
                        help="comma list x_f (one axis), needed by transformed/weighted")
    parser.add_argument("--method", default="auto", choices=EIGEN_METHODS,
                        help="eigen-solver")
    parser.add_argument("--check", action="store_true",
                        help="simulate at 0.98x and 1.02x of each margin")
    parser.add_argument("--periods", type=float_list, default=None,
                        help="comma list of individual surfacing periods: monodromy test")
    parser.add_argument("--offsets", type=float_list, default=None,
                        help="comma list of surfacing offsets")
    parser.add_argument("--sweep-n", dest="sweep_n", type=positive_int_list, default=None,
                        help="comma list of N: lambda_2 and tau* over N for --families")
    parser.add_argument("--families", type=choice_list(MARGIN_FAMILIES),
                        default=",".join(MARGIN_FAMILIES),  # argparse applies the type
                        help="comma list of families for --sweep-n, from: "
                             + _csv(MARGIN_FAMILIES))
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="seed (random geometric, check)")
    parser.add_argument("--allow-large", dest="allow_large", action="store_true",
                        help="read a topology file above the input size limit, build a "
                             "topology above VEHICLE_LIMIT (optform._limits), and run the "
                             "sparse eigen-solve above optform.sim._guards.EIGEN_LIMIT "
                             "(rings, paths, complete graphs, stars and grids need no "
                             "eigen-solve at any N)")
    parser.add_argument("--no-plot", dest="plot", action="store_false",
                        help="do not write the PNG")


#: epilog of ``optform certify --help``: what the verdicts mean and their exit codes
CERTIFY_EPILOG = """\
verdicts and exit codes:
  0  CERTIFIED  backed by a proof: the rule's closed-form conditions (each with its
                source) and/or an LMI certificate re-checked with numpy
  1  REFUTED    backed by a counterexample: a TOML scenario (under --out) on which the
                claim fails, confirmed by the exact engine; replay it with `optform run`
  3  UNKNOWN    neither; the reasons say what failed and what was tried
  2  usage error (invalid arguments or parameters)
The Monte Carlo is falsification only. What the clamp [tau_min, tau_max] alone
guarantees is reported separately, as a fact about the schedule."""


def configure_certify(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``optform certify`` (run by :mod:`optform.cli._certify`)."""
    parser.epilog = ((parser.epilog + "\n\n") if parser.epilog else "") + CERTIFY_EPILOG
    parser.add_argument("--topology", default="path",
                        help="named topology (" + _csv(TOPOLOGIES) + ") or a file (.json with "
                             "n/edges/directed or adjacency, .npy, .csv adjacency)")
    parser.add_argument("--n", type=positive_int, default=None,
                        help="vehicles of a named topology (default 4; figure3 has 5)")
    parser.add_argument("--rule", default="dfj", choices=TRIGGER_RULES,
                        help="self-triggered rule whose claim is certified or refuted")
    parser.add_argument("--schedule", default=None, choices=("periodic", "individual"),
                        help="certify a sampling schedule instead of a rule: every common "
                             "period (periodic) or every individual interval (any offsets "
                             "and interleavings) up to --tau-max")
    parser.add_argument("--max-tau", action="store_true",
                        help="with --schedule: the largest certified tau_max (bisection) and "
                             "its ratios to 1/(K M_ii) and 2/(K lambda_max)")
    parser.add_argument("--a", type=finite_float, default=None, help="Young constant a (rule default)")
    parser.add_argument("--sigma", type=finite_float, default=None,
                        help="trigger margin in (0, 1) (rule default)")
    parser.add_argument("--epsilon", type=finite_float, default=None, help="dead band >= 0")
    parser.add_argument("--tau-min", type=finite_float, default=None, help="shortest interval (s)")
    parser.add_argument("--tau-max", type=float_or_inf, default=None,
                        help="longest interval (s; 'inf' allowed; default: the rule's clamp)")
    parser.add_argument("--gain", type=finite_float, default=1.0, help="K")
    parser.add_argument("--pinning", type=finite_float, default=None,
                        help="a0 of every vehicle (0: consensus; > 0: random formations); "
                             "default 0 for a rule, 1 for a schedule")
    parser.add_argument("--dim", type=int, default=1, choices=(1, 2), help="dimension")
    parser.add_argument("--trials", type=nonnegative_int, default=20,
                        help="Monte Carlo runs (falsification only)")
    parser.add_argument("--horizon", type=finite_float, default=20.0, help="run length (s)")
    parser.add_argument("--no-lmi", dest="lmi", action="store_false",
                        help="skip the LMI certificates (no cvxpy needed)")
    parser.add_argument("--no-search", dest="search", action="store_false",
                        help="no adversarial search for a counterexample")
    parser.add_argument("--executor", default="auto", choices=("auto",) + EXECUTORS,
                        help="where the Monte Carlo runs")
    parser.add_argument("--workers", type=positive_int, default=None, help="worker processes")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the Monte Carlo and search")
    parser.add_argument("--allow-large", dest="allow_large", action="store_true",
                        help="run even above the documented size and work limits (topology "
                             "size, the Monte Carlo's work estimate)")


SWEEP_EXIT_STATUS = """exit status:
  0  every case of the design is stored as ok
  1  some case failed (raised, crashed, timed out), has no row, or the sweep was
     interrupted (dask scheduler lost): what finished is stored, rerun to resume
  2  user error: bad design file or arguments, unusable database, too many cases
  130  interrupted (Ctrl-C): what finished is stored, rerun to resume"""


def _seconds(text: str) -> float:
    """``--case-timeout``: seconds > 0, or ``inf`` / ``none`` for no limit."""
    if text.strip().lower() in ("inf", "none", "infinity"):
        return math.inf
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected seconds > 0 or 'inf'")
    return x


def _finite_seconds(text: str) -> float:
    x = _seconds(text)
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected finite seconds > 0")
    return x


def _count(text: str) -> int:
    """An integer >= 1, also written as ``1e7`` (an integral value)."""
    try:
        n = int(text)
    except ValueError:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not math.isfinite(x) or x != int(x):
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        n = int(x)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected an integer >= 1")
    return n


def configure_sweep(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``optform sweep`` (run by :mod:`optform.cli._sweep`)."""
    parser.formatter_class = HelpFormatter  # keeps the exit-status table's lines
    parser.epilog = (parser.epilog + "\n\n" if parser.epilog else "") + SWEEP_EXIT_STATUS
    parser.add_argument("file", type=Path, help="TOML sweep design ([sweep], [base], "
                        "[parameters]; see examples/sweep_gain.toml)")
    parser.add_argument("--db", type=Path, default=None,
                        help="SQLite results file inside OUT (a relative path is taken "
                        "inside OUT; default OUT/<design name>.sqlite); a rerun skips "
                        "finished cases; designs may share one")
    parser.add_argument("--executor", choices=EXECUTORS,
                        default="serial", help="where cases run (default serial)")
    parser.add_argument("--workers", type=_count, default=None,
                        help="processes / LocalCluster workers (default: CPU count)")
    parser.add_argument("--scheduler", default=None,
                        help="address of a running dask scheduler (implies --executor dask)")
    parser.add_argument("--timeout", type=_finite_seconds, default=10.0,
                        help="seconds to wait for the dask scheduler, at the start and "
                        "after losing it mid-sweep (default 10)")
    parser.add_argument("--case-timeout", type=_seconds, default=None, metavar="SECONDS",
                        help="kill a case still running after this long and store it as "
                        "failed ('inf': no limit; default: the design's case_timeout, else "
                        f"{DEFAULT_CASE_TIMEOUT:g}); needs cases in child processes "
                        "(--isolate, or the processes / dask executors)")
    parser.add_argument("--isolate", action=argparse.BooleanOptionalAction, default=None,
                        help="run each case in a child process, so a crash or a timeout "
                        "costs that case only (default: no for serial, always for "
                        "processes, yes for dask)")
    parser.add_argument("--max-cases", type=_count, default=None,
                        help=f"refuse designs with more cases (default {DEFAULT_MAX_CASES})")
    parser.add_argument("--batch", type=_count, default=None,
                        help="cases per task (default: about 8 tasks per worker)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the cases stored as failed (crashed and timed-out "
                        "ones included; without it they are skipped)")
    parser.add_argument("--csv", type=Path, default=None,
                        help="also export this sweep's rows to this CSV file inside OUT "
                        "(a relative path is taken inside OUT)")
    parser.add_argument("--allow-outside", dest="allow_outside", action="store_true",
                        help="let --db and --csv name files outside OUT (relative paths are "
                        "then taken from the current folder)")
    parser.add_argument("--allow-large", dest="allow_large", action="store_true",
                        help="read a design or base scenario above the input size limit "
                        "(optform._limits.INPUT_BYTES_LIMIT)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


# ------------------------------------------------------------------ the table
@dataclass(frozen=True)
class Command:
    """One subcommand: its help line, description, examples and where it runs.

    Attributes
    ----------
    help : str
        One line for ``optform --help``.
    description : str
        The subcommand's ``--help`` text.
    examples : tuple of str
        Shown in the epilog of the subcommand's ``--help``.
    configure : callable
        ``configure(parser)`` adds the arguments (light: standard library only).
    target : str
        ``"module:function"``, imported when the command runs; ``function(args)``
        returns an :class:`optform.cli.Outcome` (what to show, and the exit code).
    """

    help: str
    description: str
    examples: tuple[str, ...]
    configure: object
    target: str


COMMANDS: dict[str, Command] = {
    "demo": Command(
        "the paper's headline scenario (diamond on a sawtooth, [P] Fig 16)",
        "Assignment at t = 0, self-triggered references and unicycles chasing them; "
        "prints a summary and writes the plots.",
        ("optform demo", "optform demo --quick --out /tmp/demo --json"),
        configure_demo, "optform.cli._demo:command"),
    "run": Command(
        "simulate a TOML scenario file, save the result and a plot",
        "Simulates the scenario event to event and writes OUT/<name>.npz, "
        "OUT/<name>.json and OUT/<name>.png.",
        ("optform run examples/fig07.toml", "optform run examples/fig01_periodic.toml "
         "--out runs --json"),
        configure_run, "optform.cli._run:command"),
    "study": Command(
        "reproduce a figure of [P] (or an audit beyond it)",
        "Runs a study: it writes OUT/<name>.png and OUT/<name>.json and says where the "
        "result agrees with [P] and where it does not.",
        ("optform study --list", "optform study fig01 --quick", "optform study all --quick "
         "--out /tmp/studies"),
        configure_study, "optform.cli._study:command"),
    "margins": Command(
        "stability margins of a topology and law",
        "lambda_2, lambda_max, convergence rate, the largest common sampling period tau* "
        "and the delay margin d*; --check simulates on both sides of each margin.",
        ("optform margins ring --n 10 --gain 0.5",
         "optform margins figure3 --law transformed --formation 1,2,3,4,5 --check",
         "optform margins examples/graph.json --json",
         "optform margins --sweep-n 10,100,1000 --families ring,path",
         "optform margins ring --n 5 --periods 3,4,5,3,4 --offsets 0,1,2,0,0"),
        configure_margins, "optform.cli._margins:command"),
    "certify": Command(
        "certify or refute a self-triggered rule's claim (or a sampling schedule)",
        "Answers for the rule's own claim (V non-increasing, ...) with CERTIFIED (a proof: "
        "the rule's conditions and LMI certificates), REFUTED (a counterexample saved as a "
        "TOML scenario that `optform run` replays) or UNKNOWN.",
        ("optform certify --rule dfj --topology path --n 4",
         "optform certify --rule paper --topology path --n 4 --out cert",
         "optform certify --rule hub --topology ring --n 10 --json",
         "optform certify --schedule individual --max-tau --topology star --n 6"),
        configure_certify, "optform.cli._certify:command"),
    "sweep": Command(
        "run a parameter sweep into SQLite",
        "Expands a grid, random or Latin-hypercube design into cases and stores one row "
        "per finished case; a rerun skips the finished ones.",
        ("optform sweep examples/sweep_gain.toml",
         "optform sweep examples/sweep_gain.toml --executor processes --workers 2 "
         "--csv gain.csv"),
        configure_sweep, "optform.cli._sweep:command"),
    "precompile": Command(
        "compile optform's numba code into the cache now (for shared installs)",
        "Compiles, in parallel, everything the other commands compile on first use (the "
        "event loops of every communication model and trigger rule, certify's replay, the "
        "assignment solvers) into numba's cache: for whoever installs optform for others. "
        "Run it as the owner of the installation after installing: every user then reads "
        "the installation's cache, even a read-only one. Prints what was compiled and where "
        "the cache is; exit status 1 when a job failed or no cache folder was writable.",
        ("optform precompile", "optform precompile --workers 4 --json"),
        configure_precompile, "optform.cli._precompile:command"),
    "bench": Command(
        "run a benchmark script (needs a source checkout)",
        "Times optform beside its peers. The benchmarks live in the repository's "
        "benchmarks/ folder and are not installed with the package. Options the command "
        "does not know are handed to the script; with --out DIR its output is also saved "
        "as DIR/bench_NAME.txt (.json with --json).",
        ("optform bench margins --quick", "optform bench engine --quick --json",
         "optform bench assignment --sizes 8,32 --out bench-out"),
        configure_bench, "optform.cli._bench:command"),
}


def bench_names() -> list[str]:
    """Names of the benchmark scripts of the checkout (empty when installed from a wheel)."""
    folder = benchmarks_dir()
    if folder is None:
        return []
    return sorted(p.stem.removeprefix("bench_") for p in folder.glob("bench_*.py"))


def checkout_root() -> Path | None:
    """The source checkout this optform runs from, or None (installed from a wheel).

    A checkout is the folder above the ``optform`` package when it holds the project's
    ``pyproject.toml`` (a plain or editable source tree).
    """
    root = Path(__file__).resolve().parents[2]
    pyproject = root / "pyproject.toml"
    try:
        if pyproject.is_file() and 'name = "optform"' in pyproject.read_text():
            return root
    except OSError:
        return None
    return None


def benchmarks_dir() -> Path | None:
    """The checkout's ``benchmarks/`` folder, or None."""
    root = checkout_root()
    if root is None or not (root / "benchmarks").is_dir():
        return None
    return root / "benchmarks"
