"""Help text for people: a command's module docstring without its reST markup, and the
defaults of its options (``vismanip COMMAND --help``).

Each command's ``register`` ends with ``finish_help(parser, __doc__)``. Kept free of heavy
imports: ``estimate-throw`` and the other commands without the lab load it too.
"""

from __future__ import annotations

import argparse
import re

__all__ = ["plain_text", "finish_help"]

_ROLE = re.compile(r":(?:mod|func|class|meth|data|attr|ref|doc):`(~?)([^`]+)`")


def plain_text(doc: str | None) -> str:
    """``doc`` with its reST markup turned into plain text: roles (``:mod:`a.b```) and inline
    literals (double backquotes) lose their markup, ``Example::`` ends with one colon.

    >>> print(plain_text("``vismanip catch``: see :func:`~vismanip.bench.run_campaign`. Example::"))
    vismanip catch: see run_campaign. Example:
    """
    if not doc:
        return ""
    text = _ROLE.sub(lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2), doc)
    text = re.sub(r"``([^`]+)``", r"\1", text)
    text = re.sub(r"(\S)::$", r"\1:", text, flags=re.MULTILINE)
    return re.sub(r"^\s*::$", "", text, flags=re.MULTILINE)


def _shows_default(action: argparse.Action) -> bool:
    d = action.default
    return (bool(action.option_strings) and action.help not in (None, argparse.SUPPRESS) and d is not None
            and d is not False and d != argparse.SUPPRESS and not (isinstance(d, (str, list, tuple)) and len(d) == 0))


def finish_help(parser: argparse.ArgumentParser, doc: str | None) -> None:
    """The parser's description from ``doc`` in plain text, and "(default X)" added to every
    option's help that has a default and does not say it already."""
    parser.description = plain_text(doc) or parser.description
    for action in parser._actions:
        if _shows_default(action) and "default" not in action.help:
            action.help = f"{action.help} (default %(default)s)"
