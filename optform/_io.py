"""Plain-data conversions and file reading shared by results, scenarios, sweeps and the CLI."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from .errors import ScenarioError

__all__ = ["to_plain", "json_default", "read_toml"]


def to_plain(obj):
    """Recursively turn numpy arrays and scalars into plain Python (lists, int,
    float, bool); dict keys become strings. Other objects are returned as they are."""
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    return obj


def json_default(obj):
    """``default=`` for :func:`json.dumps`: numpy values as plain Python, anything
    else as its ``str``."""
    plain = to_plain(obj)
    return str(plain) if plain is obj else plain


def read_toml(path) -> dict:
    """Parse a TOML file; :class:`ScenarioError` for a missing file or invalid TOML."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"path={str(path)!r} does not exist or is not a file")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p.name} is not valid TOML: {exc}") from None
