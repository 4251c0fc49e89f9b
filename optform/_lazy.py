"""A package's public names, each imported from its module on first use (PEP 562).

A package ``__init__`` lists which of its modules defines which names and hands the
list to :func:`lazy_names`; importing the package then imports none of them, and
``package.name`` (or ``from package import name``) imports the one module that
defines ``name``. This keeps a command's start-up to what it uses: ``optform
margins`` loads neither numba nor the engine.
"""

from __future__ import annotations

import importlib
import importlib.util

__all__ = ["lazy_names"]


def lazy_names(package: str, modules: dict[str, tuple[str, ...]], namespace: dict):
    """``(__getattr__, __dir__, __all__)`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    modules : dict of str to tuple of str
        Each module of the package (``"_engine"``) and the public names it defines,
        in the order ``__all__`` lists them.
    namespace : dict
        The package's ``globals()``: a name, once imported, is stored there, so that
        :func:`__getattr__` runs once per name.

    Returns
    -------
    __getattr__ : callable
        ``__getattr__(name)``: the name imported from its module (or the submodule
        ``name``); AttributeError for anything else.
    __dir__ : callable
        The names the package has and will have.
    __all__ : list of str
    """
    exports = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name: str):
        if name in exports:
            value = getattr(importlib.import_module(f".{exports[name]}", package), name)
        elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}"):
            # a submodule, as an eager package had it: ``optform.sim._engine``
            value = importlib.import_module(f".{name}", package)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__, list(exports)
