"""The ``>>>`` examples in the docstrings of the lab's modules run as written."""

import doctest
import importlib

import pytest

MODULES = ["vismanip.sim.camera", "vismanip.sim.toss_scene"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
    assert result.attempted > 0
