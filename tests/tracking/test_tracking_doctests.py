"""The docstring examples of optform.tracking are checked, so they cannot rot."""

from __future__ import annotations

import doctest

import pytest

import optform.tracking as tracking
from optform.tracking import _controllers, _pipeline, _spec, _unicycle


@pytest.mark.parametrize("module", [tracking, _unicycle, _controllers, _pipeline, _spec],
                         ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0
