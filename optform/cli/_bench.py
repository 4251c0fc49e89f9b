"""``optform bench NAME``: run ``benchmarks/bench_NAME.py`` of the source checkout.

The script is another program: it runs in a child process (its stderr passes through)
and, under ``--json``, the JSON documents it prints are collected (:func:`split_json`)
into one document ``{"benchmark", "argv", "exit_code", "documents"}``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from .._json import to_json
from ..errors import UnknownNameError
from ._args import OPTIONAL_MODULES, bench_names, benchmarks_dir
from ._render import Outcome

__all__ = ["command", "split_json"]


def split_json(text: str) -> tuple[list, str]:
    """The JSON documents in ``text`` (NaN and Infinity accepted) and the other text."""
    dec = json.JSONDecoder()
    docs, rest, i, n = [], [], 0, len(text)
    while i < n:
        while i < n and text[i].isspace():
            i += 1
        if i >= n:
            break
        if text[i] in "{[":
            try:
                obj, j = dec.raw_decode(text, i)
            except json.JSONDecodeError:
                pass
            else:
                docs.append(obj)
                i = j
                continue
        j = text.find("\n", i)
        j = n if j < 0 else j + 1
        rest.append(text[i:j])
        i = j
    return docs, "".join(rest)


def _missing_optional(script: Path) -> list[tuple[str, str | None]]:
    """Optional modules the script imports (anywhere) that are not installed."""
    import ast
    import importlib.util

    tree = ast.parse(script.read_text(encoding="utf-8"))
    wanted = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            wanted |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            wanted.add(node.module.split(".")[0])
    return [(m, OPTIONAL_MODULES[m]) for m in sorted(wanted & set(OPTIONAL_MODULES))
            if importlib.util.find_spec(m) is None]


def command(args) -> Outcome:
    """``optform bench NAME``: run the script; its exit code is the command's.

    Under ``--json`` its stdout is collected into one document; with ``--out DIR`` that
    document (or the text) is also written to ``DIR/bench_NAME.json`` (``.txt``).
    """
    folder = benchmarks_dir()
    if folder is None:
        raise UnknownNameError(
            "optform bench needs a source checkout: the benchmarks compare optform with peer "
            "packages and are not installed with it. Clone the repository, run "
            "pip install -e '.[bench]' there and call optform bench NAME from it")
    names = bench_names()
    if args.name not in names:
        raise UnknownNameError(
            f"benchmark={args.name!r} is not known: expected one of {', '.join(names)}")
    script = folder / f"bench_{args.name}.py"
    missing = _missing_optional(script)
    if missing:
        extras = sorted({e for _, e in missing if e})
        hint = f"pip install 'optform[{','.join(extras)}]'" if extras else "pip install " + \
            " ".join(m for m, _ in missing)
        raise UnknownNameError(
            f"benchmark {args.name!r} needs {', '.join(m for m, _ in missing)}, not installed: "
            f"{hint}")
    argv = [sys.executable, str(script), *(["--quick"] if args.quick else []),
            *(["--json"] if args.json else []), *args.extra]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(folder.parent), *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.run(argv, stdout=subprocess.PIPE, text=True, env=env, check=False)
    out = proc.stdout
    document, messages = None, []
    if args.json:
        docs, rest = split_json(out)
        if rest.strip():
            sys.stderr.write(rest)
        document = {"benchmark": args.name, "argv": argv[1:], "exit_code": proc.returncode,
                    "documents": docs}
    if args.out is not None:
        dest = Path(args.out)
        dest.mkdir(parents=True, exist_ok=True)
        f = dest / f"bench_{args.name}.{'json' if args.json else 'txt'}"
        text = to_json(document) if args.json else out  # what stdout shows
        f.write_text(text if text.endswith("\n") else text + "\n")
        messages.append(f"[bench] output written to {f}")
    return Outcome(document=document, text=out, exit_code=proc.returncode,
                   messages=tuple(messages))
