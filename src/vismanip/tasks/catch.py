"""Episode tasks: what is set up in the world, when an episode ends, and what counts as success.

The runner (:func:`vismanip.sim.runner.run_episode`) is task-agnostic: it steps physics,
renders and delivers frames and calls the skill; a :class:`Task` places the objects at the
start, watches every physics step, decides when the episode is over and scores it from the
physical state. :class:`CatchTask` is the catching task of the lab (issue 2); other tasks
(interception, tossing) implement the same protocol in their own modules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..config import check_nonnegative, check_positive
from .world import World

__all__ = ["Task", "TaskOutcome", "Throw", "EpisodeConfig", "CatchTask"]


@dataclass(frozen=True)
class TaskOutcome:
    """Physical outcome: ``success``, a ``reason`` word, and task metrics (JSON-friendly)."""

    success: bool
    reason: str
    metrics: dict[str, Any] = field(default_factory=dict)


class Task(Protocol):
    """One episode's setup and scoring.

    ``duration_s`` bounds the episode; ``reset`` puts the objects in place after the world is
    reset; ``after_step`` is called after every physics step and returns True to end the
    episode early (with :attr:`ended_by` saying why); ``outcome`` scores the final state
    (``skill_report`` lets a physical miss carry the skill's own reason, e.g. "lost").
    """

    duration_s: float
    ended_by: str

    def reset(self, world: World, rng: np.random.Generator) -> None: ...

    def after_step(self, world: World) -> bool: ...

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome: ...

    def as_dict(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Throw:
    """One throw: the ball leaves ``launch_position_m`` with ``launch_velocity_mps`` at t = 0 and,
    by construction of the velocity, passes ``arrival_position_m`` at ``flight_time_s``."""

    launch_position_m: tuple[float, float, float]
    launch_velocity_mps: tuple[float, float, float]
    arrival_position_m: tuple[float, float, float]
    flight_time_s: float

    def as_dict(self) -> dict[str, Any]:
        return {
            "launch_position_m": list(self.launch_position_m),
            "launch_velocity_mps": list(self.launch_velocity_mps),
            "arrival_position_m": list(self.arrival_position_m),
            "flight_time_s": self.flight_time_s,
        }


@dataclass(frozen=True)
class EpisodeConfig:
    """When a catching episode ends and what counts as a catch.

    tail_s : time after the nominal arrival at which the episode ends, s.
    rest_speed_mps : maximum ball speed relative to the cup for a catch, m/s.
    rim_search_radius_m : rim-plane crossings farther than this from the axis are ignored, m.
    """

    tail_s: float = 0.5
    rest_speed_mps: float = 0.2
    rim_search_radius_m: float = 0.5

    def __post_init__(self) -> None:
        check_nonnegative("episode.tail_s", self.tail_s)
        check_positive("episode.rest_speed_mps", self.rest_speed_mps)
        check_positive("episode.rim_search_radius_m", self.rim_search_radius_m)


class CatchTask:
    """Throw the ball; success when it rests in the cup at the end.

    The episode ends ``tail_s`` after the nominal arrival, or when the ball touches the floor.
    Success: the ball's centre inside the cup's inner volume and its speed relative to the cup
    below ``rest_speed_mps``. The catch error is the distance from the ball centre to the cup
    axis when the ball first crosses the rim plane going in (within ``rim_search_radius_m`` of
    the axis); when it never does, the closest approach of the ball centre to the centre of the
    opening is reported instead (``catch_error_kind``). Reasons: caught, not at rest, bounced
    out (it was inside), hit rim, missed (or the skill's own reason for a miss: lost,
    unreachable, no estimate).
    """

    def __init__(self, throw: Throw, episode: EpisodeConfig | None = None, record_truth: bool = True, end_on_floor: bool = True) -> None:
        self.throw = throw
        self.end_on_floor = end_on_floor
        self.episode = episode or EpisodeConfig()
        self.duration_s = throw.flight_time_s + self.episode.tail_s
        self.record_truth = record_truth
        self.ended_by = "time"

    def reset(self, world: World, rng: np.random.Generator) -> None:
        world.set_ball_state(self.throw.launch_position_m, self.throw.launch_velocity_mps)
        if world.parts.robot_config.tool != "cup":
            raise ValueError("CatchTask: the scene has no cup on the end effector (robot.tool must be 'cup')")
        self.cup = world.parts.cup
        self.ball_r = world.parts.ball.radius_m
        self.entered = False
        self.rim_error: float | None = None
        self.closest = math.inf
        self.prev_axial: float | None = None
        self.ended_by = "time"
        self.truth_t: list[float] = []
        self.truth_p: list[list[float]] = []
        self._k = 0

    def after_step(self, world: World) -> bool:
        p_ball, _ = world.ball_state()
        T_tool = world.T_world_tool()
        rel = T_tool[:3, :3].T @ (p_ball - T_tool[:3, 3])
        radial = math.hypot(rel[0], rel[1])
        axial = rel[2]
        self.closest = min(self.closest, float(np.linalg.norm(rel)))
        if radial < self.cup.inner_radius_m and -self.cup.inner_depth_m <= axial <= 0.0:
            self.entered = True
        if (
            self.prev_axial is not None and self.rim_error is None and self.prev_axial > 0.0 >= axial
            and radial < self.episode.rim_search_radius_m
        ):
            self.rim_error = radial
        self.prev_axial = axial
        if self.record_truth and self._k % 5 == 0:  # the true path at 200 Hz, for prediction errors
            self.truth_t.append(world.time)
            self.truth_p.append(p_ball.tolist())
        self._k += 1
        if self.end_on_floor and p_ball[2] <= self.ball_r + 0.002:
            self.ended_by = "floor"
            return True
        return False

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome:
        cup = self.cup
        p_ball, v_ball = world.ball_state()
        T_tool = world.T_world_tool()
        rel = T_tool[:3, :3].T @ (p_ball - T_tool[:3, 3])
        radial = math.hypot(rel[0], rel[1])
        inside = radial < cup.inner_radius_m and -cup.inner_depth_m <= rel[2] <= 0.0
        v_rel = float(np.linalg.norm(v_ball - world.point_velocity(world.tool_site, p_ball)))
        success = False
        if inside and v_rel < self.episode.rest_speed_mps:
            success, reason = True, "caught"
        elif inside:
            reason = "not at rest"
        elif self.entered:
            reason = "bounced out"
        elif self.rim_error is not None and self.rim_error < cup.inner_radius_m + cup.wall_thickness_m + self.ball_r:
            reason = "hit rim"
        else:
            reason = "missed"
        if not success and reason == "missed" and skill_report.get("failure_reason"):
            reason = str(skill_report["failure_reason"])
        if self.rim_error is not None:
            err, kind = self.rim_error, "rim crossing"
        elif math.isfinite(self.closest):
            err, kind = self.closest, "closest approach"
        else:
            err, kind = None, "none"
        metrics: dict[str, Any] = {"catch_error_m": err, "catch_error_kind": kind, "relative_speed_mps": v_rel}
        if self.record_truth:
            metrics["truth"] = {"t_s": self.truth_t, "ball_m": self.truth_p}
        return TaskOutcome(success, reason, metrics)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": "catch", **self.throw.as_dict()}
