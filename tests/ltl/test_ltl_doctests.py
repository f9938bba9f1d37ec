"""The `>>>` examples in the ltl_torchrl.ltl docstrings run and stay true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["", ".formula", ".parser", ".semantics", ".progression", ".diagrams", ".automaton",
           ".equivalence", ".tokens", ".sampling", ".symbols", ".edits", ".simplify", ".mining"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module("ltl_torchrl.ltl" + name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
