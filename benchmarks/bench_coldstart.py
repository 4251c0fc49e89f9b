"""Cold start (issue 25): what a new user waits for, per command, from a copy without caches.

For each command (``optform demo``, ``optform run examples/self_triggered.toml``,
``optform certify --rule dfj --topology path --n 4``, and ``optform precompile``, which
compiles everything the others do) the source tree (``optform/``,
``studies/``, ``examples/``, ``pyproject.toml``) is copied into a fresh temporary
folder without any ``__pycache__`` (so without numba's cache), and the command is run
there in a child process of this interpreter (``PYTHONPATH`` = the copy, numba's
cache variables removed, a fresh empty ``HOME``): once **cold** (numba compiles
everything it needs and writes the copy's cache), then ``--warm`` times **warm** (the
cache is loaded). Wall time is the child's; CPU is user + system of the child and of
every process it waited for (the demo compiles in worker processes), from
``resource.getrusage(RUSAGE_CHILDREN)``. Each command gets its own copy, so no command
is warmed by another.

``--profile`` also records every numba compilation of the cold runs (numba's
``numba:compile`` events, in the command's process and in its workers): per compiled
function the number of type specialisations and the CPU seconds each took, inclusive
(with the functions it compiles) and exclusive (without them). That is where a cold
start goes. With ``--serial`` the cold run is told there is one CPU, so the demo
compiles its loops in a single worker and every function compiles once (the figures
of one process; the wall time is then not the user's).

Run::

    python benchmarks/bench_coldstart.py [--quick] [--json] [--commands demo,run,certify]
        [--warm 3] [--profile [--serial]] [--size]

``--quick`` runs ``optform demo --quick`` (30 s horizon) and one warm run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPIED = ("optform", "studies", "examples", "pyproject.toml")

#: the commands timed: name -> argv after ``optform`` (run in the copy's folder)
COMMANDS = {
    "demo": ["demo", "--out", "out/demo"],
    "run": ["run", "examples/self_triggered.toml", "--out", "out/run"],
    "certify": ["certify", "--rule", "dfj", "--topology", "path", "--n", "4",
                "--out", "out/certify"],
    # what whoever installs for others runs once: everything the commands compile
    "precompile": ["precompile", "--out", "out/precompile"],
}


def fresh_copy(dest: Path) -> Path:
    """The source tree copied into ``dest`` without caches; returns ``dest``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info")
    for name in COPIED:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)
    return dest


def child_env(copy: Path, home: Path, profile: Path | None = None,
              serial: bool = False) -> dict:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("NUMBA_") and k not in ("PYTHONPATH", "XDG_CACHE_HOME")}
    env["PYTHONPATH"] = str(copy)
    env["HOME"] = str(home)
    if profile is not None:
        env["OPTFORM_BENCH_COMPILE_LOG"] = str(profile)
        if serial:
            env["OPTFORM_BENCH_ONE_CPU"] = "1"
    return env


def timed(argv: list[str], cwd: Path, env: dict) -> dict:
    """Run ``argv``; its wall time and the CPU of it and its descendants (s)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1, 3):  # 1 / 3: a verdict, not a failure
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}:\n{proc.stderr[-3000:]}")
    notices = [ln for ln in proc.stderr.splitlines() if ln.startswith("optform: ")]
    return {"wall": wall, "cpu": cpu, "exit": proc.returncode, "notices": notices}


def optform_argv(args: list[str], profile: bool) -> list[str]:
    if profile:
        return [sys.executable, str(Path(__file__).resolve()), "--child", *args]
    return [sys.executable, "-c", "import sys; from optform.cli import main; "
            "sys.exit(main(sys.argv[1:]))", *args]


def measure(name: str, argv: list[str], warm: int, profile: bool, serial: bool = False) -> dict:
    with tempfile.TemporaryDirectory(prefix="optform-coldstart-") as tmp:
        tmp = Path(tmp)
        copy = fresh_copy(tmp / "src")
        home = tmp / "home"
        home.mkdir()
        log = tmp / "compile.jsonl" if profile else None
        env = child_env(copy, home, log, serial)
        cold = timed(optform_argv(argv, profile), copy, env)
        env.pop("OPTFORM_BENCH_COMPILE_LOG", None)
        env.pop("OPTFORM_BENCH_ONE_CPU", None)
        warms = [timed(optform_argv(argv, False), copy, env) for _ in range(warm)]
        out = {"command": "optform " + " ".join(argv), "cold": cold,
               "cache_bytes": cache_size(copy),
               "warm": {"wall": statistics.median(w["wall"] for w in warms),
                        "cpu": statistics.median(w["cpu"] for w in warms),
                        "runs": len(warms),
                        "notices": sorted({n for w in warms for n in w["notices"]})}}
        if log is not None and log.exists():
            out["compiles"] = compile_table(log)
        return out


# ------------------------------------------------------------------ compile profile
def child(argv: list[str]) -> int:
    """Run ``optform ARGV`` here with numba's compile events logged (``--profile``)."""
    log_path = os.environ["OPTFORM_BENCH_COMPILE_LOG"]
    main_pid = os.getpid()  # forked workers inherit it, and have another pid
    from numba.core import event

    class Recorder(event.Listener):
        """One JSON line per compilation, written at its end (workers share the file)."""

        def __init__(self):
            self.stack = []

        def on_start(self, ev):
            self.stack.append((time.process_time(), time.perf_counter()))

        def on_end(self, ev):
            c0, w0 = self.stack.pop()
            d = ev.data["dispatcher"]
            py = getattr(d, "py_func", None)
            row = {"pid": os.getpid(), "main": os.getpid() == main_pid, "depth": len(self.stack),
                   "module": getattr(py, "__module__", "?"),
                   "function": getattr(py, "__qualname__", str(d)),
                   "args": str(ev.data.get("args")), "cpu": time.process_time() - c0,
                   "wall": time.perf_counter() - w0, "t_end": time.perf_counter()}
            with open(log_path, "a") as f:
                f.write(json.dumps(row) + "\n")

    event.register("numba:compile", Recorder())
    if os.environ.get("OPTFORM_BENCH_ONE_CPU"):
        # --serial: the demo's precompile then uses one worker, so each function
        # compiles once (what a single compiled loop would be folded from)
        os.cpu_count = lambda: 1
    from optform.cli import main

    return main(argv)


def compile_table(log: Path) -> dict:
    """Per compiled function: specialisations, inclusive / exclusive CPU seconds."""
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    # exclusive = inclusive minus the direct children (the rows of depth + 1 of the same
    # process that ended inside this one's interval)
    by_pid: dict[int, list] = {}
    for r in rows:
        by_pid.setdefault(r["pid"], []).append(r)
    for rs in by_pid.values():
        rs.sort(key=lambda r: r["t_end"])
        for i, r in enumerate(rs):
            start = r["t_end"] - r["wall"]
            kids = [c for c in rs[:i] if c["depth"] == r["depth"] + 1
                    and c["t_end"] - c["wall"] >= start - 1e-9]
            r["excl"] = r["cpu"] - sum(c["cpu"] for c in kids)
    table: dict[str, dict] = {}
    for r in rows:
        key = f"{r['module']}.{r['function']}"
        t = table.setdefault(key, {"specialisations": 0, "in_workers": 0, "cpu_inclusive": 0.0,
                                   "cpu_exclusive": 0.0, "top_level": 0, "each": [],
                                   "signatures": []})
        if r["args"] not in t["signatures"]:
            t["signatures"].append(r["args"])
        t["specialisations"] += 1
        t["in_workers"] += not r.get("main", True)
        t["cpu_exclusive"] += r["excl"]
        if r["depth"] == 0:
            t["top_level"] += 1
            t["cpu_inclusive"] += r["cpu"]
        t["each"].append(round(r["excl"], 2))
    total = sum(r["excl"] for r in rows)
    return {"total_cpu": total, "processes": len(by_pid),
            "functions": dict(sorted(table.items(), key=lambda kv: -kv[1]["cpu_exclusive"]))}


# ------------------------------------------------------------------ install size
def install_size() -> dict:
    """Disk used by optform's installation: the package and the closure of its required
    dependencies (extras excluded), from the installed distributions' file lists."""
    import re
    from importlib import metadata

    def norm(name):
        return re.sub(r"[-_.]+", "-", name).lower()

    dists = {norm(d.metadata["Name"]): d for d in metadata.distributions()}
    seen, todo = set(), ["optform"]
    while todo:
        name = norm(todo.pop())
        if name in seen or name not in dists:
            continue
        seen.add(name)
        for req in dists[name].requires or []:
            if "extra ==" in req:
                continue
            todo.append(re.split(r"[ ;<>=!~\[(]", req, maxsplit=1)[0])
    sizes = {}
    for name in sorted(seen):
        d = dists[name]
        total = 0
        for f in d.files or []:
            try:
                total += Path(d.locate_file(f)).stat().st_size
            except OSError:
                pass
        sizes[name] = total
    if "optform" in sizes:  # an editable install lists no package files: count the sources
        src = ROOT / "optform"
        sizes["optform"] = sum(p.stat().st_size for p in src.rglob("*.py"))
        studies = ROOT / "studies"
        sizes["optform"] += sum(p.stat().st_size for p in studies.rglob("*.py"))
    return {"bytes": sizes, "total": sum(sizes.values())}


def cache_size(copy: Path) -> int:
    """Bytes of numba's cache files under ``copy``."""
    return sum(p.stat().st_size for p in copy.rglob("*.nb[ic]"))


# ------------------------------------------------------------------ report
def report(results: dict) -> str:
    lines = ["| command | cold wall (s) | cold CPU (s) | warm wall (s) | warm CPU (s) |",
             "|---|---|---|---|---|"]
    for r in results.values():
        lines.append(f"| `{r['command']}` | {r['cold']['wall']:.1f} | {r['cold']['cpu']:.1f} | "
                     f"{r['warm']['wall']:.2f} | {r['warm']['cpu']:.2f} |")
    for name, r in results.items():
        lines.append("")
        lines.append(f"{name}, cold: " + (" / ".join(r["cold"]["notices"]) or "(no notice)"))
        if r["warm"]["notices"]:
            lines.append(f"{name}, warm (should be silent): " + " / ".join(r["warm"]["notices"]))
        comp = r.get("compiles")
        if comp:
            lines.append(f"{name}: numba compiled for {comp['total_cpu']:.1f} s of CPU in "
                         f"{comp['processes']} process(es)")
            lines.append("| function | specialisations (in workers) | top-level | "
                         "CPU exclusive (s) | CPU inclusive, top-level (s) |")
            lines.append("|---|---|---|---|---|")
            for fn, t in comp["functions"].items():
                if t["cpu_exclusive"] < 0.05 and t["cpu_inclusive"] < 0.05:
                    continue
                lines.append(f"| `{fn}` | {t['specialisations']} ({t['in_workers']}) | "
                             f"{t['top_level']} | {t['cpu_exclusive']:.2f} | "
                             f"{t['cpu_inclusive']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="demo --quick and one warm run")
    p.add_argument("--json", action="store_true")
    p.add_argument("--commands", default=",".join(COMMANDS),
                   help="comma list from " + ", ".join(COMMANDS))
    p.add_argument("--warm", type=int, default=None, help="warm runs (median; default 3)")
    p.add_argument("--profile", action="store_true",
                   help="record numba's compilations of the cold runs")
    p.add_argument("--serial", action="store_true",
                   help="with --profile: the cold run sees one CPU (the demo precompiles in "
                   "one worker), so each function compiles once")
    p.add_argument("--size", action="store_true",
                   help="only the install size (optform and its required dependencies)")
    p.add_argument("--child", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child is not None:
        return child(args.child)
    if args.size:
        size = install_size()
        if args.json:
            print(json.dumps(size, indent=2))
        else:
            for name, b in sorted(size["bytes"].items(), key=lambda kv: -kv[1]):
                print(f"{name:24s} {b / 1e6:8.1f} MB")
            print(f"{'total':24s} {size['total'] / 1e6:8.1f} MB ({len(size['bytes'])} "
                  "distributions)")
        return 0
    warm = args.warm if args.warm is not None else (1 if args.quick else 3)
    names = [n.strip() for n in args.commands.split(",") if n.strip()]
    unknown = [n for n in names if n not in COMMANDS]
    if unknown:
        p.error(f"--commands: {unknown} not known: expected some of {list(COMMANDS)}")
    results = {}
    for name in names:
        argv_ = list(COMMANDS[name]) + (["--quick"] if args.quick and name == "demo" else [])
        print(f"[coldstart] {name}: cold, then {warm} warm ...", file=sys.stderr, flush=True)
        results[name] = measure(name, argv_, warm, args.profile, args.serial)
        r = results[name]
        print(f"[coldstart] {name}: cold {r['cold']['wall']:.1f} s wall / {r['cold']['cpu']:.1f} s "
              f"CPU, warm {r['warm']['wall']:.2f} s / {r['warm']['cpu']:.2f} s", file=sys.stderr,
              flush=True)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    if args.json:
        print(json.dumps({"results": results, "cpus": os.cpu_count(), "loadavg": load},
                         indent=2))
    else:
        print(report(results))
        print(f"\n{os.cpu_count()} CPUs, load average at the end {load}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
