"""optform._jit: where numba's compiled code is kept, for read-only installations too.

The read-only cases run in child processes that really cannot write there: the
folders are made read-only with chmod and, when the tests run as root (who writes
anyway), the child loses the capabilities that let root ignore file permissions
(``prctl(PR_CAPBSET_DROP)`` before ``exec``). The fast tests compile a two-line
function in a throwaway module; the slow ones run ``optform`` itself from a
throwaway read-only copy of the package with a read-only ``HOME``.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PR_CAPBSET_DROP = 24
CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH = 1, 2


def _drop_root_override():
    """preexec_fn: a root child cannot bypass file permissions after exec."""
    if os.geteuid() != 0:
        return
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH):
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")


def _can_make_read_only(tmp_path) -> bool:
    probe = tmp_path / "probe"
    probe.mkdir()
    probe.chmod(0o555)
    try:
        r = subprocess.run(["sh", "-c", f"touch {probe}/x"], preexec_fn=_drop_root_override,
                           capture_output=True, check=False)
    except OSError:
        return False
    finally:
        probe.chmod(0o755)
    return r.returncode != 0


@pytest.fixture
def readonly(tmp_path):
    if not _can_make_read_only(tmp_path):
        pytest.skip("cannot make a folder read-only for a child process here")
    made = []

    def make(*paths):
        for p in paths:
            for q in [p, *Path(p).rglob("*")] if Path(p).is_dir() else [p]:
                if q.is_symlink():
                    continue
                q.chmod(q.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
            made.append(Path(p))

    yield make
    for p in made:  # let pytest remove tmp_path
        for q in [p, *p.rglob("*")] if p.is_dir() else [p]:
            if not q.is_symlink():
                q.chmod(q.stat().st_mode | stat.S_IWUSR)


def _env(tmp_path, pythonpath, home, tmpdir, **extra):
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("NUMBA_") and k not in ("XDG_CACHE_HOME", "PYTHONPATH")}
    env.update(PYTHONPATH=os.pathsep.join(map(str, pythonpath)), HOME=str(home),
               TMPDIR=str(tmpdir), **extra)
    return env


def _run(argv, env, cwd):
    return subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=900,
                          preexec_fn=_drop_root_override, check=False)


# ------------------------------------------------------------------ a tiny module
TINY = '''
from optform._jit import njit, compiled_count, cache_report


@njit(cache=True)
def twice(x):
    return 2 * x
'''
#: the temporary directory is TMPDIR even when it is read-only (Python would else pick /tmp)
PIN_TMP = "import os, tempfile; tempfile.tempdir = os.environ['TMPDIR']\n"
PROBE = (PIN_TMP + "import json, tiny; from optform import _jit\n"
         "v = tiny.twice(21)\n"
         "print(json.dumps({'value': v, 'compiled': _jit.compiled_count(),"
         " 'report': _jit.cache_report(tiny.twice)}))")


def _tiny_layout(tmp_path):
    """A package folder holding ``tiny.py``, a HOME and a TMPDIR, all writable."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "tiny.py").write_text(TINY)
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    tmp.mkdir()
    return site, home, tmp


def _probe(site, home, tmp, tmp_path):
    r = _run([sys.executable, "-c", PROBE], _env(tmp_path, [site, REPO], home, tmp), tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["value"] == 42
    return out, r.stderr


def test_a_writable_installation_caches_next_to_its_sources(tmp_path):
    site, home, tmp = _tiny_layout(tmp_path)
    out, err = _probe(site, home, tmp, tmp_path)
    assert out["compiled"] == 1 and out["report"]["kind"] == "installation"
    assert out["report"]["writes"] == str(site / "__pycache__")
    assert list((site / "__pycache__").glob("tiny.twice-*.nbi"))
    assert err.count("optform: numba compiles") == 1 and str(site / "__pycache__") in err
    again, err2 = _probe(site, home, tmp, tmp_path)
    assert again["compiled"] == 0 and "numba compiles" not in err2  # loaded, nothing said


def test_a_read_only_installation_reads_the_cache_it_holds(tmp_path, readonly):
    """The bug of issue 25: the installed cache was ignored when the folder was
    read-only, and everything compiled again into ~/.cache/numba."""
    site, home, tmp = _tiny_layout(tmp_path)
    _probe(site, home, tmp, tmp_path)  # filled while writable (``optform precompile``)
    readonly(site, home)
    out, err = _probe(site, home, tmp, tmp_path)
    assert out["compiled"] == 0 and "numba compiles" not in err
    assert not list(tmp.rglob("*.nb[ic]"))  # nothing written elsewhere


def test_read_only_installation_falls_back_to_the_user_cache(tmp_path, readonly):
    site, home, tmp = _tiny_layout(tmp_path)
    readonly(site)
    out, err = _probe(site, home, tmp, tmp_path)
    assert out["compiled"] == 1 and out["report"]["kind"] == "user cache"
    assert out["report"]["writes"].startswith(str(home / ".cache" / "numba"))
    assert "not writable: " + str(site / "__pycache__") in err
    again, err2 = _probe(site, home, tmp, tmp_path)
    assert again["compiled"] == 0 and "numba compiles" not in err2


def test_read_only_home_too_falls_back_to_a_private_temporary_folder(tmp_path, readonly):
    site, home, tmp = _tiny_layout(tmp_path)
    readonly(site, home)
    out, err = _probe(site, home, tmp, tmp_path)
    root = tmp / f"optform-numba-{os.getuid()}"
    assert out["compiled"] == 1 and out["report"]["kind"] == "temporary"
    assert out["report"]["writes"].startswith(str(root))
    assert stat.S_IMODE(root.stat().st_mode) == 0o700
    assert err.count("\n") == 1 and "numba compiles" in err and str(root) in err


def test_nothing_writable_compiles_without_a_cache_and_says_so(tmp_path, readonly):
    site, home, tmp = _tiny_layout(tmp_path)
    readonly(site, home, tmp)
    for _ in range(2):  # every process compiles again, and says so
        out, err = _probe(site, home, tmp, tmp_path)
        assert out["compiled"] == 1 and out["report"]["writes"] is None
        assert "not cached (no writable folder: tried " in err
        assert "every process compiles it again" in err


def test_a_temporary_folder_that_others_can_write_is_refused(tmp_path, monkeypatch):
    """A cache is code that is loaded: a folder someone else could fill is not used."""
    from optform import _jit

    monkeypatch.setattr(_jit.tempfile, "gettempdir", lambda: str(tmp_path))
    shared = tmp_path / f"optform-numba-{os.getuid()}"
    shared.mkdir(mode=0o777)
    shared.chmod(0o777)
    assert _jit._temp_root() is None
    shared.chmod(0o700)
    assert _jit._temp_root() == str(shared)


def test_concurrent_writers_never_name_each_others_code(tmp_path):
    """Two processes add different specialisations of one function at once. numba
    numbers a function's data files: both take number 1 and, when the first one's data
    lands last, the index names its machine code for the other's signature. optform's
    index file names each data file by its key: the same interleaving loads the right
    code (or nothing, and compiles)."""
    from numba.core.caching import IndexDataCacheFile

    from optform._jit import _IndexDataFile

    def interleave(cls, folder):
        folder.mkdir()
        a, b = (cls(str(folder), "f-1.py311", "stamp") for _ in range(2))
        a._load_index = b._load_index = dict  # both read the index before either wrote
        late = []
        a._save_data = lambda name, data: late.append((name, data))  # a's data lands last
        a.save(("sig-a",), "code of a")
        b.save(("sig-b",), "code of b")
        for name, data in late:
            cls._save_data(a, name, data)
        reader = cls(str(folder), "f-1.py311", "stamp")
        return reader.load(("sig-a",)), reader.load(("sig-b",))

    assert interleave(IndexDataCacheFile, tmp_path / "numba")[1] == "code of a"  # the hazard
    got_a, got_b = interleave(_IndexDataFile, tmp_path / "optform")
    assert (got_a, got_b) == (None, "code of b")  # a's entry is lost: compiled again
    assert len(list((tmp_path / "optform").glob("*.nbc"))) == 2


# ------------------------------------------------------------------ optform itself
def _optform_copy(tmp_path) -> Path:
    """A throwaway installation: the package copied without any cache."""
    site = tmp_path / "site"
    shutil.copytree(REPO / "optform", site / "optform",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return site


def _optform(site, home, tmp, tmp_path, *args):
    code = PIN_TMP + "import sys; from optform.cli import main; sys.exit(main(sys.argv[1:]))"
    return _run([sys.executable, "-c", code, *args], _env(tmp_path, [site], home, tmp),
                tmp_path)


@pytest.mark.slow
def test_optform_run_from_a_read_only_install_with_a_read_only_home(tmp_path, readonly):
    """Issue 25: this exited 70 ("cannot cache function '_emit_samples': no locator
    available"). Now: compiled into a private temporary folder, said in one line; with
    no writable folder at all, compiled without a cache."""
    site = _optform_copy(tmp_path)
    home, tmp, out = tmp_path / "home", tmp_path / "tmp", tmp_path / "out"
    for d in (home, tmp, out):
        d.mkdir()
    readonly(site, home)
    toml = str(REPO / "examples" / "fig01_periodic.toml")
    r = _optform(site, home, tmp, tmp_path, "run", toml, "--no-plot", "--out", str(out))
    assert r.returncode == 0, r.stderr
    notes = [ln for ln in r.stderr.splitlines() if ln.startswith("optform: ")]
    assert len(notes) == 1 and str(tmp / f"optform-numba-{os.getuid()}") in notes[0], r.stderr
    assert "not writable: " + str(site / "optform") in notes[0]
    r = _optform(site, home, tmp, tmp_path, "run", toml, "--no-plot", "--out", str(out / "b"))
    assert r.returncode == 0 and "numba compiles" not in r.stderr, r.stderr  # loaded from tmp
    tmp2 = tmp_path / "tmp2"  # a temporary directory that is read-only too
    tmp2.mkdir()
    readonly(tmp2)
    r = _optform(site, home, tmp2, tmp_path, "run", toml, "--no-plot", "--out", str(out / "c"))
    assert r.returncode == 0, r.stderr
    assert "not cached (no writable folder" in r.stderr


@pytest.mark.slow
def test_optform_precompile_fills_a_cache_every_user_of_a_read_only_install_reads(
        tmp_path, readonly):
    """Whoever installs runs ``optform precompile``; then, read-only, with a read-only
    HOME, run / certify / the demo compile nothing and say nothing."""
    site = _optform_copy(tmp_path)
    home, tmp, out = tmp_path / "home", tmp_path / "tmp", tmp_path / "out"
    for d in (home, tmp, out):
        d.mkdir()
    r = _optform(site, home, tmp, tmp_path, "precompile", "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["compiled"] > 0 and rep["failed"] == [] and rep["cache"]["kind"] == "installation"
    readonly(site, home)
    for args in (["run", str(REPO / "examples" / "self_triggered.toml"), "--no-plot"],
                 ["certify", "--rule", "dfj", "--topology", "path", "--n", "4", "--no-lmi"],
                 ["demo", "--quick"]):
        r = _optform(site, home, tmp, tmp_path, *args, "--out", str(out / args[0]))
        assert r.returncode in (0, 1, 3), r.stderr
        assert "optform: numba compiles" not in r.stderr, (args, r.stderr)
    assert not list(tmp.rglob("*.nb[ic]"))
