"""Reading input files, shared by scenarios, topologies, designs, results and the CLI:
regular files only, bounded in size and structure, with messages that name the file,
the line and the column (plain-data conversions and the JSON encoder are
:mod:`optform._json`)."""

from __future__ import annotations

import os
import re
import stat
import tomllib
from pathlib import Path

from .errors import InvalidParameterError, ScenarioError

__all__ = ["read_toml", "read_text", "read_json", "read_bytes", "check_regular", "open_regular",
           "parse_toml",
           "parse_json", "check_structure", "decode_text", "line_column", "with_position",
           "output_path"]

# ====================================================================================
# Reading input files (issue 23): only regular files, never more than INPUT_BYTES_LIMIT
# bytes, nesting and integer literals bounded before a parser sees them, and messages
# that name the file, the line and the column, never the file's content.
# ====================================================================================
def _kind_of(mode: int) -> str | None:
    """What a file that is not a regular file is (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _subject(path, what: str, label: str | None) -> str:
    return label if label is not None else f"{what} {str(path)!r}"


def check_regular(path, what: str = "file", error=ScenarioError, *,
                  label: str | None = None) -> os.stat_result:
    """The ``os.stat`` of ``path`` (symbolic links followed) if it is a regular file;
    ``error`` naming the file otherwise: missing, a folder, a FIFO, a device or a socket
    is refused before it is opened, so that reading never blocks (a FIFO) or never ends
    (``/dev/zero``). Messages start with ``label`` (default ``what 'path'``)."""
    subject = _subject(path, what, label)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{subject} does not exist") from None
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or type(exc).__name__
        raise error(f"{subject} cannot be read: {why}") from None
    kind = _kind_of(st.st_mode)
    if kind is not None:
        raise error(f"{subject} is {kind}: expected a regular file")
    return st


def open_regular(path, what: str = "file", error=ScenarioError, *,
                 label: str | None = None):
    """``path`` opened for binary reading if it is a regular file (:func:`check_regular`
    before opening; opened without blocking and checked again through the descriptor,
    so a file swapped for a FIFO in between is refused, not waited on)."""
    subject = _subject(path, what, label)
    check_regular(path, what, error, label=label)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"{subject} cannot be read: {exc.strerror or exc}") from None
    try:
        kind = _kind_of(os.fstat(fd).st_mode)
        if kind is not None:
            raise error(f"{subject} is {kind}: expected a regular file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path, what: str = "file", error=ScenarioError, *, allow_large: bool = False,
               limit: int | None = None, label: str | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (default
    :data:`optform._limits.INPUT_BYTES_LIMIT`).

    The file is checked (:func:`check_regular`) and its size compared with the limit
    before it is opened; it is then opened without blocking, checked again through the
    open descriptor (a file swapped for a FIFO in between is refused) and read up to
    the limit (a file that grows while it is read is refused too).

    Raises
    ------
    error
        (``ScenarioError`` by default) a missing file, a folder, a FIFO, a device, a
        socket, a file that cannot be read.
    SizeLimitError
        A file above the limit (unless ``allow_large``): the message names its size, the
        limit and the override.
    """
    from ._limits import INPUT_BYTES_LIMIT
    from ._validation import check_limit

    limit = INPUT_BYTES_LIMIT if limit is None else int(limit)
    st = check_regular(path, what, error, label=label)
    detail = _subject(path, what, label)
    check_limit("bytes", st.st_size, limit, "bytes", detail, allow_large,
                limit_name="INPUT_BYTES_LIMIT", hint="pass allow_large=True (command line: "
                "--allow-large) to read it anyway")
    with open_regular(path, what, error, label=label) as fh:
        chunks, total, cap = [], 0, (limit if not allow_large else None)
        try:
            while True:
                chunk = fh.read(1 << 20)
                if not chunk:
                    break
                chunks.append(chunk)
                total += len(chunk)
                if cap is not None and total > cap:
                    check_limit("bytes", total, cap, "bytes", detail + " (growing while read)",
                                False, limit_name="INPUT_BYTES_LIMIT")
        except OSError as exc:
            raise error(f"{detail} cannot be read: {exc.strerror or exc}") from None
    return b"".join(chunks)


def line_column(text: str, index: int) -> tuple[int, int]:
    """The 1-based line and column of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def decode_text(data: bytes, source: str, expected: str, error=ScenarioError) -> str:
    """``data`` as UTF-8 text (a byte-order mark is skipped); ``error`` naming the file
    and the line and column of the first byte that is not UTF-8 (not the byte)."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(f"{source} is not a text file: line {line}, column {col} (byte "
                    f"{exc.start}) is not UTF-8: expected {expected}") from None


def read_text(path, what: str = "file", error=ScenarioError, *,
              allow_large: bool = False) -> str:
    """The UTF-8 text of a regular file (:func:`read_bytes`); ``error`` naming the file
    when it is missing, not a regular file, unreadable or not UTF-8 text."""
    data = read_bytes(path, what, error, allow_large=allow_large)
    return decode_text(data, str(path), f"a text {what}", error)


# strings and comments (an unterminated one runs to the end of its line, or of the text
# for a multi-line string: each character is scanned once, so the scan is linear)
_TOML_BLANKS = re.compile(r'"""(?:[^"\\]|\\.?|"(?!""))*+(?:"""|\Z)|\'\'\'(?:[^\']|\'(?!\'\'))*+(?:\'\'\'|\Z)'
                          r'|"(?:[^"\\\n]|\\[^\n]?)*+(?:"|$)|\'[^\'\n]*+(?:\'|$)|#[^\n]*+', re.S | re.M)
_JSON_BLANKS = re.compile(r'"(?:[^"\\\n]|\\[^\n]?)*+(?:"|$)', re.M)
_LONG_DIGITS = re.compile(r"[0-9][0-9_]{%d,}")


def _blank(match: re.Match) -> str:
    """A string or comment replaced by spaces (its newlines kept: lines stay in place)."""
    return re.sub(r"[^\n]", " ", match.group(0))


def _too_deep(skeleton: str, limit: int) -> int | None:
    """Index of the first ``[`` or ``{`` of ``skeleton`` (strings and comments blanked)
    opened at a depth above ``limit``, or None."""
    import numpy as np

    raw = np.frombuffer(skeleton.encode("ascii", "replace"), dtype=np.uint8)
    if raw.size == 0:
        return None
    step = (np.isin(raw, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(raw, (ord("]"), ord("}"))).astype(np.int64))
    depth = np.cumsum(step)
    over = np.flatnonzero(depth > limit)
    return int(over[0]) if over.size else None


def _long_integer(skeleton: str, digits: int) -> int | None:
    """Index of the first integer literal of more than ``digits`` digits (not the
    fraction or the exponent of a float), or None."""
    for m in re.finditer(_LONG_DIGITS.pattern % digits, skeleton):
        i, j = m.start(), m.end()
        k = i - 1
        if k >= 0 and skeleton[k] in "+-":
            k -= 1
        before = skeleton[k] if k >= 0 else " "
        after = skeleton[j] if j < len(skeleton) else " "
        if before in ".eE" or before.isalnum() or before == "_" or after in ".eE":
            continue  # a float's fraction or exponent, or part of a name
        if len(m.group(0).replace("_", "")) > digits:
            return i
    return None


def check_structure(text: str, source: str, syntax: str, error=ScenarioError) -> None:
    """Refuse, before a parser recurses or converts, a TOML or JSON document nested
    deeper than :data:`optform._limits.NESTING_LIMIT` or with an integer literal of more
    than :data:`optform._limits.INTEGER_DIGITS_LIMIT` digits; the message names the file,
    the line and the column."""
    from ._limits import INTEGER_DIGITS_LIMIT, NESTING_LIMIT

    blanks = _TOML_BLANKS if syntax == "TOML" else _JSON_BLANKS
    skeleton = blanks.sub(_blank, text)
    at = _too_deep(skeleton, NESTING_LIMIT)
    if at is not None:
        line, col = line_column(text, at)
        raise error(f"{source}: line {line}, column {col}: arrays or tables nested deeper than "
                    f"NESTING_LIMIT = {NESTING_LIMIT} levels (optform._limits): expected a "
                    f"{syntax} document of at most {NESTING_LIMIT} levels")
    at = _long_integer(skeleton, INTEGER_DIGITS_LIMIT)
    if at is not None:
        line, col = line_column(text, at)
        raise error(f"{source}: line {line}, column {col}: an integer of more than "
                    f"INTEGER_DIGITS_LIMIT = {INTEGER_DIGITS_LIMIT} digits (optform._limits): "
                    "expected an integer of int64 range")


def _depth(obj) -> int:
    """Nesting depth of parsed lists and dictionaries (iterative: any depth)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict):
            children = node.values()
        elif isinstance(node, list):
            children = node
        else:
            continue
        deepest = max(deepest, d)
        stack.extend((c, d + 1) for c in children if isinstance(c, dict | list))
    return deepest


def _dotted_line(text: str, limit: int) -> tuple[int, int]:
    """Line and column of the first key (a table header or a dotted key) of more than
    ``limit`` parts, for the message of a document nested through dotted keys."""
    skeleton = _TOML_BLANKS.sub(_blank, text)
    offset = 0
    for k, line in enumerate(skeleton.split("\n"), 1):
        key = line.split("=", 1)[0]
        if key.count(".") >= limit - 1:
            return k, len(line) - len(line.lstrip()) + 1
        offset += len(line) + 1
    return 1, 1


def parse_toml(text: str, source: str, error=ScenarioError) -> dict:
    """Parse TOML text strictly: :func:`check_structure` first, then ``tomllib``;
    ``error`` naming ``source`` with TOML's line and column."""
    from ._limits import NESTING_LIMIT

    check_structure(text, source, "TOML", error)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source} is not valid TOML: {exc}") from None
    except (RecursionError, ValueError) as exc:  # pragma: no cover - check_structure bounds both
        raise error(f"{source} is not valid TOML ({type(exc).__name__})") from None
    if _depth(data) > NESTING_LIMIT:  # dotted keys nest tables without brackets
        line, col = _dotted_line(text, NESTING_LIMIT)
        raise error(f"{source}: line {line}, column {col}: tables nested deeper than "
                    f"NESTING_LIMIT = {NESTING_LIMIT} levels (optform._limits)")
    return data


def parse_json(text: str, source: str, error=ScenarioError):
    """Parse JSON text strictly: :func:`check_structure` first, then ``json``; bare
    ``NaN`` and ``Infinity`` (not JSON) are refused; ``error`` naming ``source`` with the
    line and column."""
    import json

    check_structure(text, source, "JSON", error)

    def constant(name):
        raise ValueError(name)

    try:
        return json.loads(text, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise error(f"{source}: line {exc.lineno}, column {exc.colno}: not valid JSON "
                    f"({exc.msg})") from None
    except ValueError as exc:
        raise error(f"{source} contains the bare constant {exc}, which is not JSON "
                    "(non-finite numbers are the strings 'nan', 'inf', '-inf')") from None
    except RecursionError:  # pragma: no cover - check_structure bounds the depth
        raise error(f"{source} is nested too deeply") from None


_KEY_PATH = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*(?:\.[A-Za-z_][A-Za-z0-9_-]*)*)(?=[=\[ :]|$)")


def _toml_key(skeleton: str, target: list[str]) -> tuple[int, int] | None:
    """Line and column of the key ``target`` (its parts) in TOML text whose strings and
    comments are blanked: a ``key = value`` line under its table header, a dotted key,
    a key of an inline table on that line, or the table's header itself."""
    table: list[str] = []
    for k, line in enumerate(skeleton.split("\n"), 1):
        body = line.strip()
        indent = len(line) - len(line.lstrip()) + 1
        if body.startswith("["):
            inner = body.strip("[]").strip()
            table = [part.strip() for part in inner.split(".")]
            if table == target:
                return k, indent
            continue
        if "=" not in body:
            continue
        key, _, value = body.partition("=")
        full = table + [part.strip() for part in key.split(".")]
        if full == target:
            return k, indent
        if len(full) < len(target) and target[:len(full)] == full:
            col = len(line) - len(value)  # inside the inline table of this line
            for part in target[len(full):]:
                m = re.search(r"(?<![\w-])" + re.escape(part) + r"\s*=", line[col:])
                if m is None:
                    return k, indent
                col += m.start()
            return k, col + 1
    return None


def _json_key(skeleton_text: str, target: list[str]) -> tuple[int, int] | None:
    """Line and column of the key ``target`` in JSON text: each part searched as
    ``"part":`` after the previous one."""
    at = 0
    for part in target:
        m = re.compile(r'"' + re.escape(part) + r'"\s*:').search(skeleton_text, at)
        if m is None:
            return None
        at = m.start()
    return line_column(skeleton_text, at)


def with_position(message: str, source: str, text: str, document, syntax: str) -> str:
    """``message`` (``"<source>: key.path=... is invalid"``) with the line and column of
    its key in ``text`` after the source, when the message starts with a key path of
    ``document`` that can be found: ``"<source>: line 7, column 1: key.path=..."``. Other
    messages are returned unchanged."""
    head = f"{source}: "
    if not message.startswith(head) or not isinstance(document, dict):
        return message
    rest = message[len(head):]
    if rest.startswith("line "):
        return message
    m = _KEY_PATH.match(rest)
    if m is None:
        return message
    target = m.group(1).split(".")
    if target[0] not in document:
        return message
    if syntax == "TOML":
        pos = _toml_key(_TOML_BLANKS.sub(_blank, text), target)
    else:
        pos = _json_key(text, target)
    if pos is None:
        return message
    return f"{head}line {pos[0]}, column {pos[1]}: {rest}"


def read_toml(path, what: str = "file", error=ScenarioError, *,
              allow_large: bool = False) -> dict:
    """Parse a TOML file (:func:`read_text`, :func:`parse_toml`); ``error`` naming the
    file for a missing file, a file that is not a regular file, a binary file or invalid
    TOML (with TOML's line and column)."""
    text = read_text(path, what, error, allow_large=allow_large)
    return parse_toml(text, str(path), error)


def read_json(path, what: str = "file", error=ScenarioError, *, allow_large: bool = False):
    """Parse a JSON file (:func:`read_text`, :func:`parse_json`)."""
    text = read_text(path, what, error, allow_large=allow_large)
    return parse_json(text, str(path), error)


def output_path(folder, name: str, suffix: str = "") -> Path:
    """``folder / (name + suffix)``, refused unless it stays inside ``folder``.

    ``name`` must be a safe name (:func:`optform._validation.check_name`: no path
    separator, no ``..``, no control character); the resolved path is checked to lie
    inside the resolved ``folder`` as well (symbolic links included).

    Raises
    ------
    InvalidParameterError
    """
    from ._validation import check_name

    check_name("name", name)
    base = Path(folder)
    target = base / f"{name}{suffix}"
    root = base.resolve()
    if not target.resolve().is_relative_to(root):
        raise InvalidParameterError(
            f"name={name!r} is invalid: {str(target)!r} resolves outside the output folder "
            f"{str(root)!r}")
    return target
