"""Scenarios: TOML files that describe a lab, a distribution of throws and a default skill.

A scenario is a shipped name (``vismanip/bench/scenarios/<name>.toml``) or the path of a
user's TOML file. Loading validates every field and names the field, the expected and the
received value in its error. The tables are those of the config dataclasses:

``[robot]`` :class:`~vismanip.sim.config.RobotConfig`, ``[physics]``
:class:`~vismanip.sim.config.PhysicsConfig`, ``[drive]``, ``[ball]``, ``[cup]``,
``[[cameras]]`` (a list of :class:`~vismanip.sim.config.CameraConfig`), ``[throw]``
:class:`~vismanip.tasks.catch.ThrowDistribution`, ``[episode]``
:class:`~vismanip.tasks.catch.EpisodeConfig` (the catching kinds' trials), and ``task`` with
``[task_options]``: the task kind (:mod:`vismanip.tasks`) and its options.

A scenario may start from another: ``extends = "kinect-intercept"`` (a shipped name, or a
path relative to the file) takes that scenario's tables and lets the file change them. Tables
merge key by key; the entries of an array of tables (``[[cameras]]``) merge by position when
both files have the same number of them, else the file's array replaces the base's; any other
value replaces the base's. ``name`` and ``description`` are never inherited.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..config import from_dict, load_toml
from ..errors import ConfigError
from ..sim.calibration import CALIBRATION_MODES
from ..sim.config import (
    BallConfig,
    CameraConfig,
    CupConfig,
    DriveConfig,
    PhysicsConfig,
    RenderConfig,
    RobotConfig,
)
from ..tasks import TaskKind, get_task_kind, task_kind_names
from ..tasks.catch import EpisodeConfig, ThrowDistribution

__all__ = ["Scenario", "load_scenario", "scenario_names", "task_kind"]


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario (see module doc)."""

    name: str
    description: str = ""
    default_skill: str = "oracle"
    task: str = "catch"
    task_options: dict[str, Any] = field(default_factory=dict)
    robot: RobotConfig = field(default_factory=RobotConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    ball: BallConfig = field(default_factory=BallConfig)
    cup: CupConfig = field(default_factory=CupConfig)
    cameras: tuple[CameraConfig, ...] = ()
    throw: ThrowDistribution = field(default_factory=ThrowDistribution)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    # what skills are told of cameras and drag: "exact" (the truth) or "procedure" (what the lab's
    # calibration procedure measures, sim/calibration.py)
    calibration: str = "exact"

    def __post_init__(self) -> None:
        if self.calibration not in CALIBRATION_MODES:
            raise ConfigError(f"calibration: expected 'exact' or 'procedure', got {self.calibration!r}")
        if self.task not in task_kind_names():
            raise ConfigError(f"task: expected one of {task_kind_names()}, got {self.task!r}")
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise ConfigError(f"cameras: camera names must be unique, got {names}")
        if "observer" in names:
            raise ConfigError("cameras: the name 'observer' is reserved for the outside view")
        for cam in self.cameras:
            ratio = 1.0 / (cam.rate_hz * self.physics.timestep_s)
            if ratio < 1.0:
                raise ConfigError(
                    f"cameras[{cam.name}].rate_hz: {cam.rate_hz} Hz is faster than the physics rate "
                    f"({1.0 / self.physics.timestep_s:.0f} Hz)"
                )


def _scenario_dir():
    return resources.files("vismanip.bench") / "scenarios"


def scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(p.name[: -len(".toml")] for p in _scenario_dir().iterdir() if p.name.endswith(".toml"))


def _merge(base: Any, over: Any) -> Any:
    """``over`` on top of ``base`` (module doc: tables by key, arrays of tables by position)."""
    if isinstance(base, dict) and isinstance(over, dict):
        out = dict(base)
        for k, v in over.items():
            out[k] = _merge(base[k], v) if k in base else v
        return out
    if (
        isinstance(base, list) and isinstance(over, list) and len(base) == len(over)
        and all(isinstance(x, dict) for x in base + over)
    ):
        return [_merge(b, o) for b, o in zip(base, over)]
    return over


def _resolve_extends(data: dict[str, Any], where: str, here: Path | None, seen: tuple[str, ...] = ()) -> dict[str, Any]:
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(f"scenario {where}: extends: expected a scenario name or path (a string), got {parent!r}")
    if parent in seen:
        raise ConfigError(f"scenario {where}: extends: a cycle through {' -> '.join(seen + (parent,))}")
    base_data, base_where, base_here = _read_scenario(parent, here)
    base_data = _resolve_extends(base_data, base_where, base_here, seen + (parent,))
    base_data.pop("name", None)
    base_data.pop("description", None)
    return _merge(base_data, data)


def _read_scenario(name_or_path: str | Path, here: Path | None = None) -> tuple[dict[str, Any], str, Path | None]:
    """The raw TOML of a shipped scenario or a file (relative paths first against ``here``)."""
    p = Path(name_or_path)
    if here is not None and not p.is_absolute() and (here / p).exists():
        p = here / p
    if p.suffix == ".toml" or p.exists():
        return load_toml(p), str(p), p.parent
    res = _scenario_dir() / f"{name_or_path}.toml"
    if not res.is_file():
        raise ConfigError(
            f"unknown scenario {str(name_or_path)!r}: not a file and not a shipped scenario "
            f"({', '.join(scenario_names())})"
        )
    with resources.as_file(res) as path:
        return load_toml(path), str(name_or_path), None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a user's TOML file by path (module doc: ``extends``)."""
    p = Path(name_or_path)
    data, where, here = _read_scenario(name_or_path)
    data = _resolve_extends(data, where, here, (str(name_or_path),))
    data.setdefault("name", p.stem if p.suffix == ".toml" else str(name_or_path))
    try:
        return from_dict(Scenario, data)
    except ConfigError as exc:
        raise ConfigError(f"scenario {where}: {exc}") from None


def task_kind(scenario: Scenario) -> TaskKind:
    """The :class:`~vismanip.tasks.TaskKind` of the scenario (``task = "..."``)."""
    return get_task_kind(scenario.task)
