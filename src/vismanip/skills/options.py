"""Skill options: one way for every skill to take its keyword options (``--set KEY=VALUE``).

A skill's options are the fields of its frozen config dataclass. :func:`apply_options` checks
the names against those fields and names an unknown one together with the valid ones, so that
``vismanip bench ... --set foo=1`` says the same thing for every skill; the values are then
checked by the config's own ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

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
    """
    if not options:
        return config
    known = option_names(type(config))
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"{skill_name}: unknown option {unknown[0]!r}; options: {', '.join(known) or '(none)'}")
    return dataclasses.replace(config, **options)
