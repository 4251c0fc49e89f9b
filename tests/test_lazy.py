"""optform._lazy: a package's names load on first use, each from the module the
package lists; what a command does not use is not imported."""

import json
import subprocess
import sys

import pytest

import optform.analysis
import optform.comm
import optform.sim


@pytest.mark.parametrize("pkg", [optform.analysis, optform.comm, optform.sim])
def test_every_listed_name_is_the_object_of_its_module(pkg):
    import importlib

    for module, names in pkg._MODULES.items():
        mod = importlib.import_module(f"{pkg.__name__}.{module}")
        for name in names:
            assert getattr(pkg, name) is getattr(mod, name), (pkg.__name__, name)
    assert pkg.__all__ == [n for names in pkg._MODULES.values() for n in names]
    assert set(pkg.__all__) <= set(dir(pkg))
    with pytest.raises(AttributeError, match="has no attribute 'nonsense'"):
        pkg.nonsense  # noqa: B018
    with pytest.raises(AttributeError):
        pkg.__wrapped__  # noqa: B018 - what inspect and doctest probe for


def test_a_submodule_is_an_attribute_as_before():
    assert optform.sim._kernel.run_timetable is not None


def test_importing_the_packages_loads_no_heavy_module():
    """numba comes with the trigger rules and the engine, cvxpy with the LMIs: neither
    with ``import optform.analysis, optform.comm, optform.sim`` nor with margins."""
    code = ("import sys, json, optform.analysis, optform.comm, optform.sim\n"
            "a = [m for m in ('numba', 'cvxpy', 'casadi', 'optform.sim._engine') "
            "if m in sys.modules]\n"
            "optform.analysis.margins(optform.graphs.named('ring', 5))\n"
            "b = [m for m in ('numba', 'cvxpy', 'casadi') if m in sys.modules]\n"
            "optform.comm.DFJ()\n"
            "print(json.dumps([a, b, 'numba' in sys.modules]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert json.loads(proc.stdout) == [[], [], True]
