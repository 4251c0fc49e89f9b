"""The README as a user meets it: every Python block runs as written, every file the
shell blocks name exists, and nothing points outside the repository."""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(lang: str) -> list[str]:
    """The README's fenced code blocks in language ``lang``."""
    return [body for kind, body in _FENCE.findall(README.read_text()) if kind == lang]


PYTHON = blocks("python")


def test_readme_has_the_blocks_this_test_runs():
    # the chain and the API tour (graphs, comm, triggers, certify, margins, assignment,
    # tracking, sweeps); the quick start, command line and docs shell blocks
    assert len(PYTHON) >= 8
    assert len(blocks("bash")) >= 3


@pytest.mark.parametrize("index", range(len(PYTHON)), ids=lambda i: f"block{i}")
def test_python_block_runs_as_written(index, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    code = compile(PYTHON[index], f"README.md python block {index}", "exec")
    try:
        exec(code, {"__name__": "__readme__"})  # noqa: S102 - the README's own code
    finally:
        plt.close("all")


def _path_tokens(text: str) -> set[str]:
    """Words of shell commands that name a file or folder of the repository."""
    found = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        for tok in shlex.split(line, posix=True) if line.strip() else []:
            if re.match(r"^(examples|docs|benchmarks|studies|tests|optform)/[\w./-]*$", tok) \
                    and "_build" not in tok:
                found.add(tok)
            elif tok in (".ci/run",):
                found.add(tok)
    return found


def test_shell_blocks_name_files_that_exist():
    names = set().union(*(_path_tokens(b) for b in blocks("bash")))
    names |= set(re.findall(r"`((?:examples|docs|benchmarks|studies)/[\w./-]+)`",
                            README.read_text()))
    names |= set(re.findall(r"\]\(((?:examples|docs|benchmarks)/[\w./-]*|LICENSE|CHANGELOG\.md)\)",
                            README.read_text()))
    assert "examples/fig07.toml" in names
    missing = sorted(n for n in names if not (ROOT / n).exists())
    assert not missing, f"README names files that do not exist: {missing}"


def test_quick_start_sets_up_runs_the_demo_and_the_tests():
    quick = blocks("bash")[0].strip().splitlines()
    assert len(quick) == 2
    assert "venv" in quick[0] and "pip install" in quick[0] and quick[0].endswith("optform demo")
    assert quick[1].endswith("-m pytest")


def test_exit_codes_table_matches_the_cli():
    from optform.cli import EXIT_CODES

    text = README.read_text()
    rows = dict(re.findall(r"^\| (\d+) \| (.+?) \|$", text, re.M))
    assert sorted(map(int, rows)) == sorted(EXIT_CODES)


_OUTSIDE = re.compile(r"\.\./shared|/work/shared|shared/paper|SPEC\.md")


@pytest.mark.parametrize("folder", ["README.md", "docs", "examples", "tests", "optform",
                                    "studies", "benchmarks", "pyproject.toml", ".ci"])
def test_nothing_points_outside_the_repository(folder):
    target = ROOT / folder
    files = [target] if target.is_file() else [
        p for p in target.rglob("*") if p.is_file() and not {"_build", "_generated"} & set(p.parts)
        and p.suffix in {".py", ".md", ".toml", ".rst", ".txt", ".json", ""}
        and p.name != Path(__file__).name]
    bad = [f"{p.relative_to(ROOT)}:{i}" for p in files
           for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
           if _OUTSIDE.search(line)]
    assert not bad, f"paths outside the repository: {bad}"


# "SPEC 3", "SPEC 7", "SPEC's rule": sections of a document users do not have
_SPEC_CITATION = re.compile(r"\bSPEC(?:\s*§?\s*\d|'s\b)")
#: "docs/corrections.md, C5", "docs/corrections.md, C1 and D6", "... C10-C14, D3"
_CORRECTIONS_CITATION = re.compile(
    r"docs/corrections\.md,\s+((?:[CD]\d+(?:-[CD]?\d+)?)(?:(?:,\s*|\s+and\s+)[CD]\d+(?:-[CD]?\d+)?)*)")
_CITING = ["README.md", "docs", "examples", "optform", "studies", "benchmarks", "tests"]


def _text_files(folder):
    target = ROOT / folder
    return [target] if target.is_file() else [
        p for p in target.rglob("*") if p.is_file() and not {"_build", "_generated"} & set(p.parts)
        and p.suffix in {".py", ".md", ".toml", ".rst", ".txt"}
        and p.name != Path(__file__).name]


def _sections_cited(text: str) -> set[str]:
    """Every section a text cites as ``docs/corrections.md, ...`` (ranges expanded)."""
    out = set()
    for group in _CORRECTIONS_CITATION.findall(" ".join(text.split())):
        for item in re.findall(r"[CD]\d+(?:-[CD]?\d+)?", group):
            a, _, b = item.partition("-")
            hi = int(b.lstrip("CD")) if b else int(a[1:])
            out |= {f"{a[0]}{i}" for i in range(int(a[1:]), hi + 1)}
    return out


def test_the_spec_citations_regex():
    for cited in ("(SPEC 3)", "SPEC 7: tau*", "(SPEC §2)", "SPEC's relative rule", "SPEC2"):
        assert _SPEC_CITATION.search(cited), cited
    for fine in ("SPECIAL 3", "a spec 3", "_SPEC_KEYS = 3", "SPECS"):
        assert not _SPEC_CITATION.search(fine), fine
    assert _sections_cited("see docs/corrections.md, C10-C12 and\n D3; and C99") == {
        "C10", "C11", "C12", "D3"}


@pytest.mark.parametrize("folder", _CITING)
def test_no_spec_section_is_cited(folder):
    # users have docs/corrections.md and [P], not the project's specification
    bad = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in _text_files(folder)
           for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
           if _SPEC_CITATION.search(line)]
    assert not bad, f"cite docs/corrections.md or [P] instead: {bad}"


@pytest.mark.parametrize("folder", _CITING)
def test_cited_correction_sections_exist(folder):
    secs = set(_sections())
    bad = {f"{p.relative_to(ROOT)}: {s}" for p in _text_files(folder)
           for s in _sections_cited(p.read_text(errors="replace")) - secs}
    assert not bad, sorted(bad)


def test_paper_cited_by_title():
    text = " ".join(README.read_text().split())
    assert "Communication Dependent Control of Multi-Vehicle Formations" in text
    assert os.path.exists(ROOT / "docs" / "corrections.md")


CORRECTIONS = ROOT / "docs" / "corrections.md"


def _sections() -> list[str]:
    return re.findall(r"^## ([CD]\d+) ", CORRECTIONS.read_text(), re.M)


def test_corrections_sections_are_numbered_in_order():
    # docstrings and the README cite these anchors: C1.. then D1.., no gaps, no repeats
    secs = _sections()
    cs = [int(s[1:]) for s in secs if s[0] == "C"]
    ds = [int(s[1:]) for s in secs if s[0] == "D"]
    assert cs == list(range(1, len(cs) + 1)) and ds == list(range(1, len(ds) + 1))
    assert secs == [f"C{i}" for i in cs] + [f"D{i}" for i in ds]


def test_cited_corrections_exist():
    secs = set(_sections())
    text = README.read_text()
    cited = set(re.findall(r"\b([CD]\d+)\b", text))
    for a, b in re.findall(r"\b([CD]\d+)-([CD]?\d+)\b", text):  # ranges such as C3-C8
        lo, hi = int(a[1:]), int(b.lstrip("CD"))
        cited |= {f"{a[0]}{i}" for i in range(lo, hi + 1)}
    assert cited and cited <= secs, sorted(cited - secs)


def test_corrections_name_existing_studies():
    from optform.cli import resolve_study, study_names

    named = set(re.findall(r"`optform study\s+([a-z]\w+)`", CORRECTIONS.read_text()))
    assert "audit_trigger_rules" in named  # a name broken across lines is found too
    assert all(resolve_study(n) in study_names() for n in named)
