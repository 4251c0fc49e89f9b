"""Sphinx extension of the optform docs: pages generated from the code.

* ``cli.md``: the output of ``optform --help`` and of every subcommand's ``--help``
  (the parser is the one source of the options, exit codes and examples);
* ``gallery.md``: every study's figure (PNG from the folder ``optform_gallery``) with
  its docstring, which says where the result agrees with [P] and where it does not.

Both are written into ``docs/_generated/`` when the builder starts. A study without
a PNG is a warning (an error under ``-W``) when the gallery folder exists; without
the folder the page says how to make the figures.
"""

from __future__ import annotations

import ast
import os
import shutil
from pathlib import Path

from sphinx.util import logging

logger = logging.getLogger(__name__)


def _help_pages(out: Path) -> None:
    import contextlib
    import io

    from optform.cli import build_parser
    from optform.cli._args import COMMANDS

    os.environ["COLUMNS"] = "88"  # argparse wraps to the terminal: make the page stable
    parser = build_parser()
    lines = ["# Command line", "",
             "Generated from `optform --help` and each command's `--help`.", ""]
    for argv, title in [([], "optform"), *(([name], f"optform {name}") for name in COMMANDS)]:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
            parser.parse_args([*argv, "--help"])
        lines += [f"## {title}", "", "```text", buf.getvalue().rstrip(), "```", ""]
    (out / "cli.md").write_text("\n".join(lines))


def _gallery(app, out: Path) -> None:
    from optform.cli import study_names
    from optform.cli._study import studies_package

    folder = Path(app.config.optform_gallery)
    pkg = studies_package()
    images = out / "gallery"
    images.mkdir(exist_ok=True)
    # Markdown, not reST: the studies' docstrings are prose with |x| and * that reST reads
    # as substitutions and emphasis
    text = ["# Gallery of the studies", "",
            "Each study reproduces a figure of [P] (*Communication Dependent Control of "
            "Multi-Vehicle Formations*) or goes beyond it; run one with "
            "`optform study NAME`. The figures below come from `optform study all --quick` "
            "(short horizons); the numbers in the text are those of the full runs. "
            "[The corrections of [P]](../corrections.md) list what differs from the paper.",
            ""]
    if not folder.is_dir():
        text += [":::{note}", f"The figures are not built. Run `optform study all --quick "
                 f"--out {folder}` and build the documentation again.", ":::", ""]
    for name in study_names():
        source = Path(pkg.__path__[0]) / f"{name}.py"
        doc = ast.get_docstring(ast.parse(source.read_text(encoding="utf-8"))) or ""
        title, _, body = doc.partition("\n")
        text += [f"(gallery-{name})=", f"## {name}", "", f"*{title.strip()}*", ""]
        png = folder / f"{name}.png"
        if png.is_file():
            shutil.copy2(png, images / png.name)
            text += [f"![{name}](gallery/{png.name})", ""]
        elif folder.is_dir():
            logger.warning("gallery: %s has no figure in %s", name, folder)
        text += [body.strip(), ""]
    (out / "gallery.md").write_text("\n".join(text) + "\n")


def _generate(app) -> None:
    out = Path(app.srcdir) / "_generated"
    out.mkdir(exist_ok=True)
    _help_pages(out)
    _gallery(app, out)


def setup(app):
    app.add_config_value("optform_gallery", "", "env")
    app.connect("builder-inited", _generate)
    return {"version": "1", "parallel_read_safe": True}
