"""numba's ``njit`` with optform's on-disk cache: where compiled code is kept, and saying so.

Every compiled function of optform is made by :func:`njit` (``@njit(cache=True, ...)``
exactly as numba's). numba compiles a function on its first call and, with
``cache=True``, keeps the machine code on disk; this module decides where, with
numba's own cache locators (:mod:`numba.core.caching`) tried in this order:

1. ``NUMBA_CACHE_DIR`` when it is set (numba's ``UserProvidedCacheLocator``);
   otherwise the ``__pycache__`` folder next to the sources (numba's
   ``InTreeCacheLocator``), then the user cache folder (numba's
   ``UserWideCacheLocator``: ``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``);
2. a private folder in the temporary directory (``optform-numba-<uid>``, mode 700,
   refused unless this user owns it);
3. no cache: numba compiles again in every process.

Compiled code is *read* from every one of these folders that holds it, the
installation's own ``__pycache__`` first, even when it is read-only: so an
installation that its owner filled (``optform precompile``) serves every user of a
shared or read-only environment. New code is *written* to the first folder that
is writable, chosen when the first function is compiled. A folder that cannot be
written or a cache file that cannot be read is never an error: the function is
then compiled (and, where possible, cached) instead.

The first compilation in a process says so once on stderr (:func:`compile_notice`):
what is compiled, about how long it takes (:data:`COMPILE_ESTIMATES`), and where the
cache goes; when that is not the installation's folder, the same line says why.

Importing this module imports numba (an ImportError without it, which callers that
have a pure-Python path catch).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import stat
import sys
import tempfile
import threading
from dataclasses import dataclass

import numba
from numba import njit as _numba_njit
from numba.core import caching as _caching
from numba.core import config as _numba_config
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    IndexDataCacheFile,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)


def _numba_class(name: str):
    """A class of :mod:`numba.core.caching` by its name in this numba (the locators are
    public since numba 0.6x; before, their names start with an underscore)."""
    for n in (name, "_" + name):
        if hasattr(_caching, n):
            return getattr(_caching, n)
    raise RuntimeError(f"numba {numba.__version__} has no {name} in numba.core.caching: "
                       "optform needs numba >= 0.59")


InTreeCacheLocator = _numba_class("InTreeCacheLocator")
UserProvidedCacheLocator = _numba_class("UserProvidedCacheLocator")
UserWideCacheLocator = _numba_class("UserWideCacheLocator")

__all__ = ["njit", "CompileCost", "COMPILE_ESTIMATES", "estimate", "compile_notice",
           "compiled_count", "silence_notice", "cache_report", "is_cached", "cache_folders"]

@dataclass(frozen=True)
class CompileCost:
    """What numba compiles for one kind of optform code, and the CPU seconds it takes.

    Attributes
    ----------
    what : str
        What it is, as the notice says it.
    first : float
        CPU seconds for the first one a process compiles (with the helpers it shares
        with the others of its kind).
    further : float or None
        CPU seconds for each further one of the kind in the same process (None: as
        much as the first; 0: the same code, loaded from the cache).
    """

    what: str
    first: float
    further: float | None = None

    def seconds(self, count: int = 1, processes: int = 1) -> float:
        """CPU seconds for ``count`` of the kind compiled in ``processes`` processes."""
        firsts = min(max(count, 0), max(processes, 1))
        each = self.first if self.further is None else self.further
        return firsts * self.first + (count - firsts) * each


#: What numba compiles, by the module of the function compiled first (the one a Python
#: call enters; it compiles what it calls), with its cost: CPU seconds measured by
#: ``benchmarks/bench_coldstart.py --profile`` (cold ``optform demo``, ``run`` and
#: ``certify``; the machine of ``benchmarks/README.md``, 2 shared cores). Only the
#: notice uses them.
COMPILE_ESTIMATES: dict[str, CompileCost] = {
    "optform.sim._kernel_triggered": CompileCost("the event loop of a self-triggered rule",
                                                 12.5, 5.5),
    "optform.sim._kernel": CompileCost("the event loop of a sampling timetable", 1.2),
    "optform.assignment": CompileCost("the assignment solver", 7.0, 0.0),
    "optform.analysis._counterexample": CompileCost("certify's replay of a run", 0.7),
    "optform.sim._vcheck": CompileCost("the Lyapunov check", 0.5),
    "optform.comm._trigger": CompileCost("the trigger-time solver", 0.5),
}
#: cost for a module not in :data:`COMPILE_ESTIMATES`
DEFAULT_ESTIMATE = CompileCost("compiled code", 5.0)


def estimate(module: str) -> CompileCost:
    """The :class:`CompileCost` of the code of ``module`` (its package's, else the default)."""
    for prefix, value in COMPILE_ESTIMATES.items():
        if module == prefix or module.startswith(prefix + "."):
            return value
    return DEFAULT_ESTIMATE


_lock = threading.Lock()
_said = False  # the notice is printed once per process (a fork inherits it)
_compiled = 0  # optform functions numba compiled in this process (cache misses)
_writer: dict[str, object] = {}  # install folder -> chosen writable locator class (or None)
_why: dict[str, str] = {}  # install folder -> why the installation's folder is not used


def njit(*args, **kwargs):
    """:func:`numba.njit`, with ``cache=True`` kept in optform's cache (module docstring).

    Parameters
    ----------
    *args, **kwargs
        As :func:`numba.njit` (``@njit``, ``@njit(cache=True, nogil=True)``, ...).

    Returns
    -------
    numba Dispatcher, or a decorator that makes one
    """
    cache = bool(kwargs.pop("cache", False))

    def wrap(fn):
        disp = _numba_njit(**kwargs)(fn)
        if cache and hasattr(disp, "py_func"):  # NUMBA_DISABLE_JIT returns ``fn`` itself
            disp._cache = _Cache(disp.py_func)  # noqa: SLF001 - numba's enable_caching() does this
        return disp

    if args and callable(args[0]) and len(args) == 1:
        return wrap(args[0])
    if args:
        raise TypeError("optform._jit.njit takes no signature: numba compiles on first call "
                        f"(got {args!r})")
    return wrap


# ------------------------------------------------------------------ locators
def _temp_candidate() -> str:
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return os.path.join(tempfile.gettempdir(), f"optform-numba-{uid}")


def _temp_root(create: bool = True) -> str | None:
    """This user's private folder in the temporary directory (created mode 700 when
    ``create``); None when it is missing, or is not a folder this user owns that others
    cannot write (a cache is code that is loaded: a shared folder could plant some)."""
    root = _temp_candidate()
    if create:
        try:
            os.mkdir(root, 0o700)
        except FileExistsError:
            pass
        except OSError:
            return None
    try:
        st = os.lstat(root)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != os.getuid()) \
            or st.st_mode & 0o022:
        return None
    return root


class TempDirCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba cache locator for this user's private folder of the temporary directory
    (:func:`_temp_root`); read only when that folder is safe, created only to write."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = os.path.join(_temp_candidate(), self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self):
        return self._cache_path

    def ensure_cache_path(self):
        if _temp_root(create=True) is None:
            raise PermissionError(f"{_temp_candidate()} is not a private folder of this user")
        super().ensure_cache_path()

    def readable(self) -> bool:
        return _temp_root(create=False) is not None


#: where compiled code may be, in the order it is read; the first writable one is written
def _locator_classes() -> list:
    head = [UserProvidedCacheLocator] if _numba_config.CACHE_DIR else [InTreeCacheLocator,
                                                                       UserWideCacheLocator]
    return [*head, TempDirCacheLocator]


_LABEL = {UserProvidedCacheLocator: "NUMBA_CACHE_DIR", InTreeCacheLocator: "installation",
          UserWideCacheLocator: "user cache", TempDirCacheLocator: "temporary"}


class _IndexDataFile(IndexDataCacheFile):
    """numba's index + data files, safe for several processes writing at once.

    numba numbers a function's data files in the order they are added: two processes
    adding different specialisations of one function at the same time can pick the
    same number, and the index then names the other process's machine code. Here a
    data file is named by a hash of its key (different keys never share a file), it
    is written before the index names it, and the index is read, updated and
    replaced under a lock file where the platform has one (an entry lost otherwise
    only means compiling again, never loading the wrong code).
    """

    def save(self, key, data):
        digest = hashlib.sha256(pickle.dumps(key, protocol=4)).hexdigest()[:16]
        name = f"{self._index_name[:-4]}.{digest}.nbc"
        self._save_data(name, data)
        with self._locked():
            overloads = self._load_index()
            overloads[key] = name
            self._save_index(overloads)

    @contextlib.contextmanager
    def _locked(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: numba's own atomic replace only
            yield
            return
        with open(os.path.join(self._cache_path, self._index_name + ".lock"), "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


def _writable(locator) -> bool:
    try:
        locator.ensure_cache_path()  # numba's own test: create the folder, write a file in it
    except OSError:
        return False
    return True


class _SourceLocator(InTreeCacheLocator):
    """The installation's folder, whether or not it is writable (the file names and
    numba's warnings come from it; :class:`_Cache` decides where to read and write)."""

    @classmethod
    def from_function(cls, py_func, py_file):
        return cls(py_func, py_file)


class _Impl(CompileResultCacheImpl):
    """numba's serialisation of compile results, with :class:`_SourceLocator`."""

    _locator_classes = [_SourceLocator]


class _Cache(FunctionCache):
    """A numba function cache that reads from every folder of :func:`_locator_classes`
    holding the function and writes to the first writable one (chosen on the first
    save of the process for each source folder)."""

    def __init__(self, py_func):  # noqa: D107 - not numba's: no locator is required here
        self._name = repr(py_func)
        self._py_func = py_func
        self._impl = _Impl(py_func)
        self._py_file = self._impl.locator._py_file  # noqa: SLF001
        self._folder = os.path.dirname(os.path.abspath(self._py_file))
        self._locators = [cls(py_func, self._py_file) for cls in _locator_classes()]
        try:
            self._stamp = self._locators[0].get_source_stamp()
        except OSError:  # no source file (frozen, zipped): nothing can be cached
            self._stamp = None
        self._files = [_IndexDataFile(cache_path=loc.get_cache_path(),
                                          filename_base=self._impl.filename_base,
                                          source_stamp=self._stamp)
                       if loc.get_cache_path() is not None else None
                       for loc in self._locators]
        self._cache_file = self._files[0]
        self._cache_path = self._locators[0].get_cache_path()
        self.enable()

    # -- numba's Cache interface
    @property
    def cache_path(self):
        w = self._writer()
        return None if w is None else self._locators[w].get_cache_path()

    def load_overload(self, sig, target_context):
        global _compiled
        target_context.refresh()
        data = self._load(sig, target_context)
        if data is None and self._enabled:  # numba compiles it now
            with _lock:
                _compiled += 1
            compile_notice(self._py_func, self)
        return data

    def _load(self, sig, target_context):
        if not self._enabled or self._stamp is None:
            return None
        key = self._index_key(sig, target_context.codegen())
        for loc, f in zip(self._locators, self._files, strict=True):
            if f is None or not getattr(loc, "readable", lambda: True)():
                continue
            try:
                data = f.load(key)
                if data is not None:
                    return self._impl.rebuild(target_context, data)
            except Exception:  # noqa: BLE001 - an unreadable or foreign entry: compile instead
                continue
        return None

    def save_overload(self, sig, data):
        if not self._enabled or self._stamp is None or not self._impl.check_cachable(data):
            return
        w = self._writer()
        if w is None:
            return
        try:
            key = self._index_key(sig, data.codegen)
            self._files[w].save(key, self._impl.reduce(data))
        except OSError as exc:  # disk full, a folder made read-only meanwhile: not cached
            with _lock:
                _writer[self._folder] = None
                _why[self._folder] = f"writing {self._locators[w].get_cache_path()} failed ({exc})"
            _say(f"optform: compiled code is not cached: {_why[self._folder]}")

    def flush(self):
        w = self._writer()
        if w is not None:
            self._files[w].flush()

    # -- where to write
    def _writer(self) -> int | None:
        """Index of the locator written to (None: no cache), chosen once per folder."""
        with _lock:
            if self._folder not in _writer:
                _writer[self._folder] = _choose(self._locators, self._folder)
            chosen = _writer[self._folder]
        for i, loc in enumerate(self._locators):
            if type(loc) is chosen:
                return i if _writable(loc) else None
        return None

    def location(self) -> tuple[str | None, str]:
        """(folder written to or None, why it is not the default one; "" when it is)."""
        path = self.cache_path
        return path, _why.get(self._folder, "")

    def written_kind(self) -> str | None:
        """The kind of folder written to (:data:`_LABEL`), None without one."""
        w = self._writer()
        return None if w is None else _LABEL.get(type(self._locators[w]))


def _choose(locators, folder):
    """The class of the first writable locator; records why the preferred one is not."""
    tried = []
    for loc in locators:
        path = loc.get_cache_path()
        if path is not None and _writable(loc):
            if tried:
                _why[folder] = ("not writable: " + ", ".join(tried))
            return type(loc)
        tried.append(path if not isinstance(loc, TempDirCacheLocator) else _temp_candidate())
    _why[folder] = "no writable folder: tried " + ", ".join(tried)
    return None


# ------------------------------------------------------------------ saying it
def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed stderr is not a reason to fail a run
        pass


def where_text(cache) -> str:
    """Where ``cache`` (an optform numba cache) writes, as the notice says it."""
    path, why = cache.location()
    if path is None:
        return (f"not cached ({why}): every process compiles it again; set NUMBA_CACHE_DIR to "
                "a writable folder, or let whoever installed optform run `optform precompile`")
    if why:
        return (f"cached in {path} ({why}; `optform precompile`, run by whoever installed "
                "optform, fills the installation's cache for every user)")
    return f"cached in {path} for the next runs"


def compile_notice(py_func=None, cache=None, *, what: str | None = None,
                   seconds: float | None = None) -> bool:
    """Say once per process, on stderr, that numba is about to compile.

    Parameters
    ----------
    py_func : function, optional
        The Python function about to be compiled (its module gives the estimate).
    cache : optform numba cache, optional
        Where it writes is named (``dispatcher._cache`` of a function :func:`njit`
        made with ``cache=True``).
    what : str, optional
        What is compiled (default: from :data:`COMPILE_ESTIMATES`).
    seconds : float, optional
        CPU seconds expected (default: from :data:`COMPILE_ESTIMATES`).

    Returns
    -------
    bool
        True when this call printed the line, False when it was already said.
    """
    global _said
    with _lock:
        if _said:
            return False
        _said = True
    more = ""
    if what is None or seconds is None:
        cost = estimate(getattr(py_func, "__module__", "") or "")
        what = cost.what if what is None else what
        seconds = cost.first if seconds is None else seconds
        if cost.further:
            more = f", {cost.further:.0f} s more for each other one"
    where = where_text(cache) if cache is not None else "not cached"
    _say(f"optform: numba compiles {what} on first use (about {seconds:.0f} s of CPU{more}); "
         f"{where}")
    return True


def compiled_count() -> int:
    """How many optform functions (specialisations) numba compiled in this process
    because no cache held them."""
    return _compiled


def silence_notice(done: bool = True) -> bool:
    """Mark the notice as said (``done=True``: e.g. before forking workers, which
    then do not say it again) or not yet said (``done=False``); returns the previous
    state, to restore it."""
    global _said
    with _lock:
        before, _said = _said, bool(done)
    return before


# ------------------------------------------------------------------ asking the cache
def _cache_of(dispatcher):
    c = getattr(dispatcher, "_cache", None)
    return c if isinstance(c, _Cache) else None


def is_cached(dispatcher) -> bool:
    """Whether some folder holds compiled code of ``dispatcher`` for this machine (its
    index is current and has an entry for this CPU and numba version)."""
    c = _cache_of(dispatcher)
    if c is None or c._stamp is None:  # noqa: SLF001
        return False
    magic = dispatcher.targetctx.codegen().magic_tuple()
    for loc, f in zip(c._locators, c._files, strict=True):  # noqa: SLF001
        if f is None or not getattr(loc, "readable", lambda: True)():
            continue
        try:
            index = f._load_index()  # noqa: SLF001 - numba's index: {key: data file}
        except Exception:  # noqa: BLE001 - unreadable: not cached
            continue
        if any(k[1] == magic for k in index):
            return True
    return False


def cache_folders(dispatcher) -> list[tuple[str, str]]:
    """The folders ``dispatcher``'s cache reads from, in order, as (kind, path)."""
    c = _cache_of(dispatcher)
    if c is None:
        return []
    return [(_LABEL.get(type(loc), type(loc).__name__), loc.get_cache_path())
            for loc in c._locators if loc.get_cache_path() is not None]  # noqa: SLF001


def cache_report(dispatcher) -> dict:
    """Where ``dispatcher`` is read from and written to: ``{"reads": [(kind, path)],
    "writes": path or None, "kind": kind of that folder (``"installation"``, ``"user
    cache"``, ``"temporary"``, ``"NUMBA_CACHE_DIR"``) or None, "why": reason the
    installation's folder is not written ("" when it is)}``."""
    c = _cache_of(dispatcher)
    if c is None:
        return {"reads": [], "writes": None, "kind": None, "why": "not a cached optform function"}
    path, why = c.location()
    return {"reads": cache_folders(dispatcher), "writes": path, "kind": c.written_kind(),
            "why": why}
