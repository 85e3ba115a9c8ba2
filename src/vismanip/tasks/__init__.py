"""Task kinds: one module per kind, one line per kind in the registry below.

A scenario names its kind (``task = "intercept"``); :func:`get_task_kind` returns the
:class:`~vismanip.tasks.base.TaskKind` that samples its trials, adds its scene objects, tells
skills what they may know, and scores the episodes. The registry is explicit:
:data:`TASK_KINDS` lists the shipped kinds (module imported on first use), and a user's package
adds its own through the entry-point group ``vismanip.tasks``::

    [project.entry-points."vismanip.tasks"]
    my-kind = "my_package.my_kind:MyKind"

or, in a running program, :func:`register_task_kind`. docs/DESIGN.md shows a whole new kind.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from .. import sim as _sim  # noqa: F401  (sets MUJOCO_GL before a task kind imports MuJoCo)
from ..errors import ConfigError
from .base import OutcomeKind, TaskKind, TaskOutcome

__all__ = [
    "TASK_KINDS", "ENTRY_POINT_GROUP", "TaskKind", "TaskOutcome", "OutcomeKind",
    "get_task_kind", "task_kind_names", "register_task_kind", "registered_task_kinds",
]

#: the shipped task kinds: name -> "module:Class"
TASK_KINDS: dict[str, str] = {
    "catch": "vismanip.tasks.catch:CatchKind",
    "stereo-catch": "vismanip.tasks.stereo_catch:StereoCatchKind",
    "intercept": "vismanip.tasks.intercept:InterceptKind",
    "toss": "vismanip.tasks.toss:TossKind",
    "grasp": "vismanip.tasks.grasp:GraspKind",
    "aerial-bar": "vismanip.tasks.aerial:AerialBarKind",
}
ENTRY_POINT_GROUP = "vismanip.tasks"

_registered: dict[str, str | type[TaskKind]] = {}
_instances: dict[str, TaskKind] = {}


def _table() -> dict[str, str | type[TaskKind]]:
    table: dict[str, str | type[TaskKind]] = dict(TASK_KINDS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        table.setdefault(ep.name, ep.value)
    table.update(_registered)
    return table


def task_kind_names() -> list[str]:
    """The names of every known task kind (shipped, from entry points, registered)."""
    return sorted(_table())


def register_task_kind(name: str, kind: str | type[TaskKind]) -> None:
    """Add (or replace) task kind ``name``: a :class:`TaskKind` subclass or ``"module:Class"``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"register_task_kind: expected a non-empty name, got {name!r}")
    _registered[name] = kind
    _instances.pop(name, None)


def registered_task_kinds() -> dict[str, str | type[TaskKind]]:
    """The kinds :func:`register_task_kind` added in this process (a campaign's worker processes
    register them again; a class must be importable by its module there, a ``"module:Class"``
    string always is)."""
    return dict(_registered)


def get_task_kind(name: str) -> TaskKind:
    """The task kind called ``name`` (a ConfigError lists the known ones)."""
    if name in _instances:
        return _instances[name]
    table = _table()
    if name not in table:
        raise ConfigError(f"task: expected one of {sorted(table)}, got {name!r}")
    target = table[name]
    if isinstance(target, str):
        module, _, cls_name = target.partition(":")
        cls = getattr(importlib.import_module(module), cls_name)
    else:
        cls = target
    if not (isinstance(cls, type) and issubclass(cls, TaskKind)):
        raise ConfigError(f"task kind {name!r}: {target!r} is not a TaskKind subclass")
    _instances[name] = cls()
    return _instances[name]
