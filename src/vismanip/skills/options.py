"""Skill options: one way for every skill to take its keyword options (``--set KEY=VALUE``).

A skill's options are the fields of its frozen config dataclass. :func:`apply_options` checks
the names against those fields and names an unknown one together with the valid ones, so that
``vismanip bench ... --set foo=1`` says the same thing for every skill; a value whose type does
not fit a plain field (bool, int, float, str, or one of them or None) is refused with the type
expected (``--set nonlinear=maybe``); the values are then checked by the config's own
``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

import numpy as np

__all__ = ["apply_options", "option_names"]

C = TypeVar("C")


def option_names(config_type: type) -> list[str]:
    """The option names of a skill config dataclass, sorted."""
    return sorted(f.name for f in dataclasses.fields(config_type))


def apply_options(skill_name: str, config: C, options: dict[str, Any]) -> C:
    """``config`` with ``options`` replaced; an unknown name raises a ValueError naming the skill.

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Gains:
    ...     lambda_: float = 1.0
    >>> apply_options("demo", Gains(), {"lambda_": 2.0})
    Gains(lambda_=2.0)
    >>> apply_options("demo", Gains(), {"lamda": 2.0})
    Traceback (most recent call last):
    ...
    ValueError: demo: unknown option 'lamda'; options: lambda_
    >>> apply_options("demo", Gains(), {"lambda_": "fast"})
    Traceback (most recent call last):
    ...
    ValueError: demo: option 'lambda_': expected a number, got 'fast'
    """
    if not options:
        return config
    known = option_names(type(config))
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"{skill_name}: unknown option {unknown[0]!r}; options: {', '.join(known) or '(none)'}")
    try:
        hints = typing.get_type_hints(type(config))
    except (NameError, TypeError):  # annotations that cannot be resolved: leave the values to the config
        hints = {}
    for name, value in options.items():
        _check_type(skill_name, name, hints.get(name), value)
    return dataclasses.replace(config, **options)


#: the plain field types whose values are checked, with how the expectation is written
_PLAIN = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def _fits(kind: type, value: Any) -> bool:
    if kind is bool:
        return isinstance(value, (bool, np.bool_))
    if isinstance(value, (bool, np.bool_)):
        return False  # true/false is not a number
    if kind is float:
        return isinstance(value, (int, float, np.integer, np.floating))
    if kind is int:
        return isinstance(value, (int, np.integer))
    return isinstance(value, kind)


def _check_type(skill_name: str, name: str, hint: Any, value: Any) -> None:
    """A ValueError when ``value`` does not fit a plain field type ``hint``; other types
    (dataclasses, Literal, tuples) are left to the config's own checks."""
    allowed = typing.get_args(hint) if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union else (hint,)
    kinds = [a for a in allowed if a is not type(None)]
    if not kinds or any(k not in _PLAIN for k in kinds):
        return
    if (value is None and type(None) in allowed) or any(_fits(k, value) for k in kinds):
        return
    expected = " or ".join([_PLAIN[k] for k in kinds] + (["none"] if type(None) in allowed else []))
    raise ValueError(f"{skill_name}: option {name!r}: expected {expected}, got {value!r}")
