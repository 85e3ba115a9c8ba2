"""The ``>>>`` examples in the docstrings of the core and algorithm modules run and pass.

Every module of the core (spatial, types, config, skills.options) and of the algorithm
packages is collected with :func:`pkgutil.walk_packages` and run through
:func:`doctest.testmod`: one test per module, so a failing example names its module. A module
without examples passes. A last test counts the examples, so that a change that hides them
(a broken walk, a renamed package) cannot pass silently.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

CORE_MODULES = ("vismanip.spatial", "vismanip.types", "vismanip.config", "vismanip.skills.options")
ALGORITHM_PACKAGES = (
    "vismanip.camera",
    "vismanip.vision",
    "vismanip.features",
    "vismanip.servo",
    "vismanip.estimation",
    "vismanip.robot",
    "vismanip.planning",
)
OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
# 247 examples when this floor was set, less a margin for refactors that merge or drop a few;
# raise it when you add many
MIN_EXAMPLES = 220


def _module_names() -> list[str]:
    names = list(CORE_MODULES)
    for pkg_name in ALGORITHM_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        names.append(pkg_name)
        # a subpackage that fails to import is kept (walk_packages would skip it silently): its
        # test then fails with the import error
        broken: list[str] = []
        found = [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg_name}.", onerror=broken.append)]
        names += sorted(set(found) | set(broken))
    return names


MODULES = _module_names()


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=OPTIONS, verbose=False, report=True)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} docstring examples failed (see the output above)"


def test_there_are_docstring_examples() -> None:
    finder = doctest.DocTestFinder()
    total = sum(len(t.examples) for name in MODULES for t in finder.find(importlib.import_module(name)))
    assert total >= MIN_EXAMPLES, f"only {total} docstring examples in {len(MODULES)} modules (expected >= {MIN_EXAMPLES})"
