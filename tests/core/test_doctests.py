"""The examples in the docstrings of the core's small functions run (scikit-image style doctests)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["celproxy.core.view", "celproxy.core.images", "celproxy.core.sampling", "celproxy.core.checks",
           "celproxy.commands.options"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    res = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0, f"{name} has no examples"
    assert res.failed == 0
