"""The result protocol: one base class, :class:`ResultRecord`, for every result object.

Every result of optform (:class:`~optform.sim.Result`,
:class:`~optform.tracking.TrackingResult`, :class:`~optform.analysis.Margins`,
:class:`~optform.analysis.MarginCheck`, :class:`~optform.analysis.PeriodsStability`,
:class:`~optform.analysis.TriggerCertificate`, :class:`~optform.analysis.LMICertificate`,
:class:`~optform.analysis.TauMaxCertificate`, :class:`~optform.analysis.ScheduleComparison`,
:class:`~optform.assignment.AssignmentResult`, :class:`~optform.assignment.LSAPResult`,
:class:`~optform.assignment.AuctionResult`, :class:`~optform.assignment.DistributedResult`,
:class:`~optform.sweep.SweepSummary`) answers the same calls:

=========================  ================================================================
``to_dict()``              everything, JSON-ready: stable keys, arrays as (nested) lists,
                           NaN and infinities as the strings ``"nan"``, ``"inf"``, ``"-inf"``
                           (the convention of every ``--json`` output,
                           :func:`optform._json.json_ready`)
``to_json(indent=2)``      ``to_dict()`` as one JSON document, written by :func:`to_json`: the
                           one JSON encoder of optform, which every ``--json`` output and
                           every study's ``.json`` file use too
``summary()``              the headline numbers: a flat ``dict`` of scalars (int, float,
                           bool, str or None)
``plot(ax=None, **kw)``    a matplotlib picture of the result, drawn from its own data
                           (headless-safe); returns the axes, or the figure when it draws
                           several
``save(path)``             the file format below; returns the path of the JSON file
``load(path)``             classmethod: reads it back and refuses anything else with
                           :class:`~optform.errors.ResultFileError`
``to_pandas()``            a ``pandas.DataFrame`` of the result's rows (pandas is optional:
                           ``pip install 'optform[pandas]'``); one row of ``summary()``
                           where a result has no natural rows
=========================  ================================================================

numpy arrays held by a result are read-only (``arr.flags.writeable`` is False) from
construction and after :meth:`~ResultRecord.load`. :func:`load_result` reads any saved
result, whatever its kind.

File format (``format_version`` 1)
----------------------------------
``result.save("out/run")`` (or ``"out/run.json"``, ``"out/run.npz"``) writes
``out/run.json``::

    {
     "format": "optform",               # always this string
     "kind": "Result",                  # the class name; load refuses another kind
     "format_version": 1,               # FORMAT_VERSION; load refuses another
     "optform_version": "0.1.0",        # the optform that wrote the file
     "arrays": {                        # null when the result has no arrays
      "t": {"shape": [401], "dtype": "<f8", "sha256": "9f2c..."},
      "events.time": {"shape": [88], "dtype": "<f8", "sha256": "..."}
     },
     "nonfinite": [["stats", "min_interval"]],   # where a "nan"/"inf"/"-inf" string
                                                 # stands for a float
     "data": {...}                      # to_dict() without the arrays listed above
    }

and, when ``arrays`` is not null, ``out/run.npz`` beside it (the zip of ``.npy`` files
that ``numpy.savez`` writes and ``numpy.load`` reads; deflated up to
:data:`COMPRESS_LIMIT` bytes; no pickled objects), one entry per key of ``arrays``. A dotted key such as
``events.time`` is the entry ``time`` of ``data["events"]``, and a nested result (a
:class:`~optform.sim.Result`'s ``tracking``) keeps its arrays under its key as a prefix
(``tracking.states``). Both files are written to a temporary name and renamed, the JSON
last, so an interrupted save never leaves a half-written file under the final name.

:meth:`ResultRecord.load` refuses, with a :class:`~optform.errors.ResultFileError` that
names the file and what is wrong: a missing, empty, truncated, binary or non-JSON file;
a JSON document without the header, of another ``format``, ``kind`` or
``format_version``; a missing or unreadable ``.npz``; arrays missing, unexpected, of
another dtype or shape than the class declares (:class:`ArraySpec`), or whose bytes do
not match the checksum recorded in the JSON; missing or mistyped keys of ``data``; and
whatever check of its own a class makes (a :class:`~optform.sim.Result` replays its
first events with the engine).

Implementing the protocol
-------------------------
A result class subclasses :class:`ResultRecord` (a frozen dataclass works) and writes

* ``_record(self) -> dict``: its complete content, keys in a stable order; values may be
  numpy arrays, plain Python, nested dictionaries, or another :class:`ResultRecord`
  under a key listed in ``NESTED``;
* ``_from_record(cls, record, reader)``: the inverse, from the same dictionary with the
  arrays put back (read-only) and the non-finite floats restored. Read keys with
  ``reader.field(record, key, types)`` and raise ``reader.error("what is wrong")``;
  ``reader.dims`` maps the symbolic dimensions of ``ARRAYS`` to their sizes;
* ``ARRAYS``: ``{dotted key: ArraySpec(dtype, shape)}``, the arrays kept in the ``.npz``;
* ``summary()`` and ``plot(ax=None, **kw)``; optionally ``_rows()`` for ``to_pandas``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import math
import os
import secrets
import zipfile
import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ._json import json_ready, restore_nonfinite, to_json
from ._validation import describe
from .errors import InvalidParameterError, ResultFileError

__all__ = ["FORMAT", "FORMAT_VERSION", "ArraySpec", "ResultRecord", "axes_for", "frozen",
           "load_result", "result_paths", "to_json"]

#: the ``format`` of every file optform writes for a result
FORMAT = "optform"
#: the version of the layout above; :meth:`ResultRecord.load` reads exactly this one
FORMAT_VERSION = 1
#: header keys of format version 1
_HEADER_KEYS = ("format", "kind", "format_version", "optform_version", "arrays", "nonfinite",
                "data")
#: formats of optform before the result protocol (read by nothing: re-run to regenerate)
_LEGACY_FORMATS = ("optform-result", "optform.tracking.TrackingResult/1")
#: the built-in kinds: the module that defines each (imported by :func:`load_result` on
#: demand) and its public name (for messages)
_KINDS = {"Result": ("optform.sim._result", "optform.Result"),
          "TrackingResult": ("optform.tracking._pipeline", "optform.tracking.TrackingResult"),
          "Margins": ("optform.analysis._margins", "optform.analysis.Margins"),
          "MarginCheck": ("optform.analysis._check", "optform.analysis.MarginCheck"),
          "PeriodsStability": ("optform.analysis._monodromy",
                               "optform.analysis.PeriodsStability"),
          "TriggerCertificate": ("optform.analysis._certify",
                                 "optform.analysis.TriggerCertificate"),
          "LMICertificate": ("optform.analysis._trigger_lmi", "optform.analysis.LMICertificate"),
          "TauMaxCertificate": ("optform.analysis._trigger_lmi",
                                "optform.analysis.TauMaxCertificate"),
          "ScheduleComparison": ("optform.analysis._savings",
                                 "optform.analysis.ScheduleComparison"),
          "AssignmentResult": ("optform.assignment._vehicle",
                               "optform.assignment.AssignmentResult"),
          "LSAPResult": ("optform.assignment._lsap", "optform.assignment.LSAPResult"),
          "AuctionResult": ("optform.assignment._auction", "optform.assignment.AuctionResult"),
          "DistributedResult": ("optform.assignment._distributed",
                                "optform.assignment.DistributedResult"),
          "SweepSummary": ("optform.sweep._run", "optform.sweep.SweepSummary")}
#: JSON documents above this many characters are written without indentation
_INDENT_LIMIT = 200_000
#: arrays up to this many bytes in total are deflated (zlib level 1: ~3x smaller for
#: trajectories, at ~30 MB/s); above it they are stored as they are (~1 GB/s), so that
#: saving a large run never takes longer than running it
COMPRESS_LIMIT = 64 * 2**20


@dataclass(frozen=True)
class ArraySpec:
    """What one stored array must be: a numpy ``dtype`` name (exactly) and a ``shape``
    of integers and symbolic names (a name is bound by the first array that uses it and
    every other use must agree, e.g. ``("T", "N", "d")``). ``optional`` arrays may be
    None (then not stored), or lie in a part of the record that is None (``trace.t``
    with ``trace`` None)."""

    dtype: str
    shape: tuple
    optional: bool = False


def frozen(a, dtype=None) -> np.ndarray:
    """``a`` as a read-only numpy array (of ``dtype`` if given; no copy when it already
    is one: the caller's array becomes read-only too)."""
    arr = np.asarray(a) if dtype is None else np.asarray(a, dtype=dtype)
    if arr.flags.writeable:
        arr.setflags(write=False)
    return arr


def axes_for(ax=None, figsize=(6.4, 4.0)):
    """``ax``, or the axes of a new figure (the Agg backend when no display is set, so
    that ``plot()`` of every result works headless)."""
    if ax is not None:
        return ax
    import matplotlib

    if not os.environ.get("DISPLAY") and matplotlib.get_backend().lower() not in (
            "agg", "pdf", "svg"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=figsize)[1]


def result_paths(path) -> tuple[Path, Path]:
    """``(json_path, npz_path)`` of a saved result named ``path``: a suffix ``.json`` or
    ``.npz`` is replaced, any other name gets both appended (``run.v2`` gives
    ``run.v2.json`` and ``run.v2.npz``)."""
    p = Path(path)
    base = p.with_suffix("") if p.suffix in (".json", ".npz") else p
    if not base.name or base.name in (".", ".."):
        raise InvalidParameterError(f"path={str(path)!r} is invalid: expected a file name "
                                    "such as 'out/run' or 'out/run.json'")
    return base.with_name(base.name + ".json"), base.with_name(base.name + ".npz")


def _digest(a: np.ndarray) -> str:
    """sha256 of the array's bytes (C order)."""
    return hashlib.sha256(np.ascontiguousarray(a).reshape(-1).view(np.uint8)).hexdigest()


def _atomic_write(path: Path, write) -> None:
    """``write(file)`` to a temporary file beside ``path``, then rename it to ``path``
    (the file gets the permissions of any file the user creates: the umask's)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _write_npz(f, arrays: dict) -> None:
    """An ``.npz`` (what ``numpy.savez`` writes, so ``numpy.load`` reads it), deflated at
    level 1 up to :data:`COMPRESS_LIMIT` bytes, stored above."""
    small = sum(a.nbytes for a in arrays.values()) <= COMPRESS_LIMIT
    mode = zipfile.ZIP_DEFLATED if small else zipfile.ZIP_STORED
    with zipfile.ZipFile(f, "w", compression=mode, compresslevel=1 if small else None,
                         allowZip64=True) as zf:
        for name, a in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as entry:
                np.lib.format.write_array(entry, a, allow_pickle=False)


def _type_names(types) -> str:
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             dict: "an object", list: "a list", type(None): "null"}
    return " or ".join(names.get(t, t.__name__) for t in types)


class _Reader:
    """What :meth:`ResultRecord.load` hands to ``_from_record``: the file (for messages),
    the load options, the bound dimensions, and typed access to the record's keys."""

    def __init__(self, path: Path, options: dict, dims: dict | None = None):
        self.path = path
        self.options = options
        self.dims = {} if dims is None else dims

    def error(self, what: str, path: Path | None = None) -> ResultFileError:
        """The error to raise: ``ResultFileError("<file>: <what>")``."""
        return ResultFileError(f"{path or self.path}: {what}")

    def field(self, mapping, key: str, types, where: str = "data"):
        """``mapping[key]``, refused unless it is one of ``types`` (python types; ``float``
        accepts an integer and returns a float, ``int`` refuses booleans and floats)."""
        types = types if isinstance(types, tuple) else (types,)
        if not isinstance(mapping, dict):
            raise self.error(f"{where} is {describe(mapping)}: expected an object")
        if key not in mapping:
            raise self.error(f"{where}.{key} is missing")
        value = mapping[key]
        for t in types:
            if isinstance(value, bool) and t is not bool:
                continue
            if t is float and isinstance(value, int | float):
                return float(value)
            if isinstance(value, t):
                return value
        raise self.error(f"{where}.{key} is {describe(value)}: expected {_type_names(types)}")

    # -- header and arrays ------------------------------------------------------------
    def header(self, kind: str | None) -> dict:
        from ._io import check_structure, read_bytes

        path = self.path
        if not os.path.lexists(path):
            raise self.error("no such file (expected the .json written by save())")
        allow_large = self.options.get("allow_large", False)

        raw = read_bytes(path, "result file", ResultFileError, allow_large=allow_large,
                         label=f"{path}:")
        if not raw.strip():
            raise self.error("is empty: expected the JSON document written by save()")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw.count(b"\n", 0, exc.start) + 1
            raise self.error(f"is not a text file (line {line}, byte {exc.start} is not UTF-8): "
                             "expected the JSON document written by save()") from None
        check_structure(text, str(path), "JSON", ResultFileError)

        def constant(name):
            raise ValueError(name)

        try:
            head = json.loads(text, parse_constant=constant)
        except json.JSONDecodeError as exc:
            raise self.error(f"is not valid JSON ({exc.msg} at line {exc.lineno}, column "
                             f"{exc.colno}): truncated, or not written by optform") from None
        except ValueError as exc:
            raise self.error(f"contains the bare constant {exc}, which optform never writes "
                             "(non-finite numbers are the strings 'nan', 'inf', '-inf')") from None
        if not isinstance(head, dict):
            raise self.error(f"holds a JSON {type(head).__name__}, not an optform result "
                             "(expected an object with the keys " + ", ".join(_HEADER_KEYS) + ")")
        fmt = head.get("format")
        if fmt in _LEGACY_FORMATS:
            raise self.error(f"was written by an older optform (format {fmt!r}), which this "
                             "version does not read: run the scenario again to save it anew")
        if fmt != FORMAT:
            raise self.error("is not an optform result file: " + (
                "no 'format' key" if "format" not in head else
                f"format={describe(fmt)}, expected {FORMAT!r}"))
        if "format_version" not in head:
            raise self.error("has no format_version: expected format_version "
                             f"{FORMAT_VERSION}")
        ver = head["format_version"]
        if isinstance(ver, bool) or not isinstance(ver, int):
            raise self.error(f"format_version={describe(ver)}: expected the integer "
                             f"{FORMAT_VERSION}")
        if ver != FORMAT_VERSION:
            newer = " (written by a newer optform: upgrade to read it)" if ver > FORMAT_VERSION \
                else ""
            raise self.error(f"format_version={ver} is not supported: this optform reads "
                             f"format_version {FORMAT_VERSION}{newer}")
        got = head.get("kind")
        if not isinstance(got, str) or not got:
            raise self.error(f"kind={describe(got)}: expected the name of a result class")
        if kind is not None and got != kind:
            raise self.error(f"holds a {got}, not a {kind}: read it with "
                             f"{_load_hint(got)} (or optform.load_result)")
        unknown = sorted(set(head) - set(_HEADER_KEYS))
        if unknown:
            raise self.error(f"has unexpected header keys {unknown}: expected only "
                             + ", ".join(_HEADER_KEYS))
        for key in _HEADER_KEYS:
            if key not in head:
                raise self.error(f"has no {key!r} key")
        self.field(head, "optform_version", str, where="header")
        self.field(head, "data", dict, where="header")
        self.field(head, "arrays", (dict, type(None)), where="header")
        paths = self.field(head, "nonfinite", list, where="header")
        try:
            restore_nonfinite(head["data"], paths)
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            raise self.error(f"its 'nonfinite' list does not match its data: {exc}") from None
        return head

    def arrays(self, npz: Path, manifest: dict | None) -> dict:
        """The arrays of the ``.npz`` beside the JSON, each checked against the manifest
        (shape, dtype, checksum). Sizes come first: the manifest's total is compared with
        ``MEMORY_LIMIT`` (``allow_large=True`` lifts it), and each entry's own ``.npy``
        header (and the zip's record of its size) with the manifest, before any array is
        read: a file that declares a huge array is refused without allocating it."""
        if manifest is None:
            return {}
        from ._io import open_regular
        from ._limits import MEMORY_LIMIT
        from ._validation import check_limit

        declared = {}
        for name, entry in manifest.items():
            where = f"arrays[{name!r}]"
            shape = self.field(entry, "shape", list, where)
            dtype = self.field(entry, "dtype", str, where)
            self.field(entry, "sha256", str, where)
            if not all(isinstance(k, int) and not isinstance(k, bool) and k >= 0
                       for k in shape):
                raise self.error(f"{where}.shape is {describe(shape)}: expected sizes >= 0")
            try:
                dt = np.dtype(dtype)
            except (TypeError, ValueError):
                raise self.error(f"{where}.dtype is {describe(dtype)}: expected a numpy "
                                 "dtype") from None
            if dt.hasobject or dt.kind not in "biufc":
                raise self.error(f"{where}.dtype is {describe(dtype)}: expected numbers or "
                                 "booleans (objects are never loaded)")
            declared[name] = (tuple(shape), dt, math.prod(shape) * dt.itemsize)
        check_limit("memory", sum(v[2] for v in declared.values()), MEMORY_LIMIT, "bytes",
                    f"{self.path}: its arrays", self.options.get("allow_large", False),
                    limit_name="MEMORY_LIMIT", hint="pass allow_large=True to load it anyway")
        if not os.path.lexists(npz):
            raise self.error(f"its arrays file {npz.name} is missing (save() writes it beside "
                             "the .json; copy both files together)")
        out = {}
        try:
            with open_regular(npz, "arrays file", ResultFileError, label=f"{npz}:") as fh, \
                    zipfile.ZipFile(fh) as zf:
                members = {n.removesuffix(".npy"): n for n in zf.namelist()}
                missing = sorted(set(manifest) - set(members))
                extra = sorted(set(members) - set(manifest))
                if missing:
                    raise self.error(f"lacks the arrays {missing} listed in {self.path.name}",
                                     npz)
                if extra:
                    raise self.error(f"holds arrays {extra} that {self.path.name} does not "
                                     "list", npz)
                for name in manifest:
                    out[name] = self._member(zf, members[name], name, declared[name], npz)
        except ResultFileError:
            raise
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error,
                SyntaxError) as exc:
            raise self.error(f"cannot be read ({type(exc).__name__}): truncated, or not "
                             "written by optform", npz) from None
        for name, a in out.items():
            entry = manifest[name]
            if _digest(a) != entry["sha256"]:
                raise self.error(f"array {name!r} does not match its checksum in "
                                 f"{self.path.name}: the .npz was modified or belongs to "
                                 "another result", npz)
        return out

    def _member(self, zf, member: str, name: str, declared, npz: Path) -> np.ndarray:
        """One array of the ``.npz``: its ``.npy`` header (and the zip's record of its
        size) must agree with the manifest before its data is read."""
        fmt = np.lib.format
        shape, dtype, nbytes = declared
        info = zf.getinfo(member)
        with zf.open(info) as f:
            version = fmt.read_magic(f)
            if version == (1, 0):
                got_shape, _, got_dtype = fmt.read_array_header_1_0(f, max_header_size=10000)
            else:
                got_shape, _, got_dtype = fmt.read_array_header_2_0(f, max_header_size=10000)
            header_end = f.tell()
        if tuple(got_shape) != shape or got_dtype.str != dtype.str:
            raise self.error(
                f"array {name!r} is {got_dtype.str} of shape {list(got_shape)} but "
                f"{self.path.name} says {dtype.str} of shape {list(shape)}: the files do not "
                "belong together", npz)
        if info.file_size != header_end + nbytes:
            raise self.error(f"array {name!r}: the zip records {info.file_size} bytes but its "
                             f"header declares {header_end + nbytes}: truncated or edited", npz)
        with zf.open(info) as f:
            return fmt.read_array(f, allow_pickle=False)

    def check_array(self, name: str, a: np.ndarray, spec: ArraySpec, dims: dict, bound: dict):
        want = np.dtype(spec.dtype)
        if a.dtype != want:
            raise self.error(f"array {name!r} has dtype {a.dtype}: expected {want}")
        if a.ndim != len(spec.shape):
            raise self.error(f"array {name!r} has shape {a.shape}: expected {len(spec.shape)} "
                             f"dimensions {tuple(spec.shape)}")
        for size, dim in zip(a.shape, spec.shape, strict=True):
            if isinstance(dim, int):
                if size != dim:
                    raise self.error(f"array {name!r} has shape {a.shape}: expected "
                                     f"{tuple(spec.shape)}")
            elif dim not in dims:
                dims[dim], bound[dim] = size, name
            elif dims[dim] != size:
                raise self.error(
                    f"array {name!r} has shape {a.shape}: expected {tuple(spec.shape)} with "
                    f"{dim} = {dims[dim]} (from array {bound[dim]!r})")


def _load_hint(kind: str) -> str:
    if kind in _KINDS:
        return f"{_KINDS[kind][1]}.load"
    cls = ResultRecord._registry.get(kind)
    return f"{cls.__module__}.{kind}.load" if cls is not None else f"{kind}.load"


def _walk(record: dict, key: str, reader: _Reader | None = None):
    """The dictionary holding dotted ``key`` and the last part of the key."""
    *parents, leaf = key.split(".")
    node = record
    for p in parents:
        child = node.get(p) if isinstance(node, dict) else None
        if not isinstance(child, dict):
            if reader is not None:
                raise reader.error(f"data.{p} is {describe(child)}: expected an object")
            raise KeyError(key)
        node = child
    return node, leaf


def _absent_parent(record: dict, key: str) -> bool:
    """Some part of dotted ``key`` above its leaf is None (e.g. ``trace`` for
    ``trace.t`` when a result has no trace)."""
    node = record
    for p in key.split(".")[:-1]:
        node = node.get(p) if isinstance(node, dict) else None
        if node is None:
            return True
    return False


def _copy_dicts(obj):
    if isinstance(obj, dict):
        return {k: _copy_dicts(v) for k, v in obj.items()}
    return obj


def _expand(obj):
    """Nested results as their ``to_dict()``."""
    if isinstance(obj, ResultRecord):
        return obj.to_dict()
    if isinstance(obj, dict):
        return {k: _expand(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_expand(v) for v in obj]
    return obj


def _pretty(obj, indent: str = "") -> str:
    """JSON with one key per line and lists of scalars on one line (valid JSON, same
    content as ``json.dumps``)."""
    inner = indent + " "
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(k)}: {_pretty(v, inner)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(obj, list) and any(isinstance(v, dict | list) for v in obj):
        return "[\n" + ",\n".join(inner + _pretty(v, inner) for v in obj) + "\n" + indent + "]"
    return json.dumps(obj, allow_nan=False)


def _pandas():
    try:
        import pandas as pd
    except ImportError as exc:
        raise ImportError("to_pandas needs pandas, which is not installed: "
                          "pip install 'optform[pandas]' (or pip install pandas)") from exc
    return pd


class ResultRecord(ABC):
    """Base of every optform result: the protocol of the module docstring.

    Subclasses implement ``_record``, ``_from_record``, ``summary`` and ``plot``, declare
    ``ARRAYS`` (and ``NESTED``), and inherit ``to_dict``, ``to_json``, ``to_pandas``,
    ``save`` and ``load``.
    """

    #: arrays kept in the ``.npz``: dotted key of ``_record()`` -> spec
    ARRAYS: ClassVar[dict[str, ArraySpec]] = {}
    #: keys of ``_record()`` that hold another result: key -> "module:Class"
    NESTED: ClassVar[dict[str, str]] = {}
    #: the ``kind`` written in the header (the class name; named so that a result may
    #: have a field ``kind`` of its own)
    record_kind: ClassVar[str] = "ResultRecord"
    _registry: ClassVar[dict[str, type]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "record_kind" not in cls.__dict__:
            cls.record_kind = cls.__name__
        ResultRecord._registry[cls.record_kind] = cls

    # -- what subclasses write ----------------------------------------------------------
    @abstractmethod
    def _record(self) -> dict:
        """The complete content (see the module docstring)."""

    @classmethod
    @abstractmethod
    def _from_record(cls, record: dict, reader: _Reader):
        """Rebuild from :meth:`_record`'s dictionary (arrays in place, read-only)."""

    @abstractmethod
    def summary(self) -> dict:
        """Headline numbers: a flat dictionary of scalars."""

    @abstractmethod
    def plot(self, ax=None, **kwargs):
        """A matplotlib picture of the result; returns the axes (or figure)."""

    def _rows(self, *args, **kwargs):
        """Rows for :meth:`to_pandas` (a list of dicts or a dict of columns)."""
        if args or kwargs:
            raise InvalidParameterError(
                f"{type(self).__name__}.to_pandas() takes no arguments: it has one row, its "
                "summary()")
        return [self.summary()]

    # -- the protocol -------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Everything, JSON-ready: stable keys, arrays as lists, NaN and infinities as the
        strings "nan", "inf", "-inf"."""
        return json_ready(_expand(self._record()))

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as one valid JSON document (RFC 8259), written by the one
        encoder (:func:`optform.results.to_json`)."""
        return to_json(self.to_dict(), indent=indent)

    def to_pandas(self, *args, **kwargs):
        """A ``pandas.DataFrame`` of the result's rows (pandas is optional).

        Raises
        ------
        ImportError
            pandas is not installed (the message names the extra ``optform[pandas]``).
        """
        pd = _pandas()
        return pd.DataFrame(self._rows(*args, **kwargs))

    def _split(self) -> tuple[dict, dict]:
        """``(data, arrays)``: the record without its arrays, and the arrays by key."""
        record = _copy_dicts(self._record())
        arrays = {}
        for key, spec in self.ARRAYS.items():
            try:
                parent, leaf = _walk(record, key)
            except KeyError:
                if spec.optional:  # an optional array inside an absent (None) part
                    continue
                raise RuntimeError(f"{type(self).__name__}._record() has no array {key!r}") \
                    from None
            value = parent.pop(leaf, None)
            if value is None:
                if not spec.optional:
                    raise RuntimeError(f"{type(self).__name__}._record() has no array {key!r}")
                parent[leaf] = None
                continue
            arrays[key] = np.ascontiguousarray(value)
        for key in self.NESTED:
            value = record.get(key)
            if isinstance(value, ResultRecord):
                sub, sub_arrays = value._split()
                record[key] = sub
                arrays.update({f"{key}.{k}": a for k, a in sub_arrays.items()})
        return record, arrays

    def save(self, path) -> Path:
        """Write ``<path>.json`` (and ``<path>.npz`` for the arrays); returns the JSON path.

        The layout is the module docstring's; :meth:`load` reads it back. Folders are
        created as needed.

        Raises
        ------
        InvalidParameterError
            ``path`` is a folder or has no file name.
        ResultFileError
            The files cannot be written (a folder that cannot be created, no permission,
            a read-only or virtual file system such as ``/proc``).
        """
        from . import __version__

        json_path, npz_path = result_paths(path)
        if Path(path).is_dir():
            raise InvalidParameterError(f"path={str(path)!r} is a folder: expected a file "
                                        "name in it, e.g. " + repr(str(Path(path) / "run")))
        data, arrays = self._split()
        nonfinite: list = []
        data = json_ready(data, nonfinite)
        manifest = None
        if arrays:
            manifest = {k: {"shape": list(a.shape), "dtype": a.dtype.str, "sha256": _digest(a)}
                        for k, a in arrays.items()}
        header = {"format": FORMAT, "kind": self.record_kind, "format_version": FORMAT_VERSION,
                  "optform_version": __version__, "arrays": manifest,
                  "nonfinite": nonfinite, "data": data}
        text = json.dumps(header, allow_nan=False, separators=(",", ":"))
        if len(text) <= _INDENT_LIMIT:
            text = _pretty(header)
        try:
            json_path.parent.mkdir(parents=True, exist_ok=True)
            if arrays:
                _atomic_write(npz_path, lambda f: _write_npz(f, arrays))
            _atomic_write(json_path, lambda f: f.write((text + "\n").encode("utf-8")))
        except OSError as exc:
            raise ResultFileError(f"{json_path}: cannot be written ({exc.strerror or exc}): "
                                  "expected a path in a writable folder") from None
        return json_path

    @classmethod
    def load(cls, path, **options):
        """Read a result written by :meth:`save` (``path`` with or without ``.json``).

        Only regular files are read (a FIFO, a device or a folder is refused before it is
        opened). ``allow_large=True`` lifts the size limits: the JSON's
        :data:`~optform._limits.INPUT_BYTES_LIMIT` and the arrays'
        :data:`~optform._limits.MEMORY_LIMIT` (their sizes are read from the headers
        before any array is).

        Raises
        ------
        ResultFileError
            The file is missing, not a regular file, empty, truncated, not JSON (or nested
            deeper than ``NESTING_LIMIT``), of another kind or format version, its arrays
            are missing, mistyped, of the wrong shape (their headers are checked before
            their data is read) or do not match their checksums, or it fails the class's
            own consistency checks.
        SizeLimitError
            The JSON or the arrays it declares are above the size limits (unless
            ``allow_large``), before they are read.
        """
        json_path, npz_path = result_paths(path)
        _check_options(options)
        reader = _Reader(json_path, options)
        head = reader.header(cls.record_kind)
        arrays = reader.arrays(npz_path, head["arrays"])
        result = cls._restore(head["data"], arrays, reader, "")
        if arrays:
            raise reader.error(f"holds arrays {sorted(arrays)} that a {cls.record_kind} does not have")
        return result

    @classmethod
    def _restore(cls, data: dict, arrays: dict, reader: _Reader, prefix: str):
        if not isinstance(data, dict):
            raise reader.error(f"data{'.' + prefix[:-1] if prefix else ''} is "
                               f"{describe(data)}: expected an object")
        dims: dict = {}
        bound: dict = {}
        for key, spec in cls.ARRAYS.items():
            name = prefix + key
            if spec.optional and name not in arrays and _absent_parent(data, key):
                continue  # an optional array inside an absent (None) part of the record
            parent, leaf = _walk(data, key, reader)
            a = arrays.pop(name, None)
            if a is None:
                if not spec.optional:
                    raise reader.error(f"array {name!r} is missing")
                parent[leaf] = None
                continue
            reader.check_array(name, a, spec, dims, bound)
            parent[leaf] = frozen(a)
        for key, target in cls.NESTED.items():
            sub = data.get(key)
            if sub is not None:
                module, _, name = target.partition(":")
                sub_cls = getattr(importlib.import_module(module), name)
                data[key] = sub_cls._restore(sub, arrays, reader, f"{prefix}{key}.")
        sub_reader = _Reader(reader.path, reader.options, dims)
        try:
            return cls._from_record(data, sub_reader)
        except ResultFileError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise reader.error(f"is not a consistent {cls.record_kind} ({type(exc).__name__}: "
                               f"{exc})") from exc


def _check_options(options: dict) -> None:
    """The load options every kind shares are booleans (``verify``, ``allow_large``)."""
    from ._validation import check_bool

    for key in ("verify", "allow_large"):
        if key in options:
            check_bool(key, options[key])


def load_result(path, **options) -> Any:
    """Read any saved result (its class is the ``kind`` in the file's header).

    Raises
    ------
    ResultFileError
        As :meth:`ResultRecord.load`; also for a kind this optform does not know.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from optform.analysis import margins
    >>> from optform.graphs import ring
    >>> path = margins(ring(4), gain=0.5).save(pathlib.Path(tempfile.mkdtemp()) / "m")
    >>> load_result(path).max_sampling_period
    0.8
    """
    json_path, _ = result_paths(path)
    _check_options(options)
    kind = _Reader(json_path, options).header(None)["kind"]
    cls = ResultRecord._registry.get(kind)
    if cls is None and kind in _KINDS:
        importlib.import_module(_KINDS[kind][0])
        cls = ResultRecord._registry.get(kind)
    if cls is None:
        raise ResultFileError(f"{json_path}: kind={kind!r} is not a result class this optform "
                              "knows (" + ", ".join(sorted(_KINDS)) + ")")
    return cls.load(path, **options)
