"""Task kind ``catch``: a ball thrown at the arm, caught in the cup on its end effector.

The catching task of the monocular catcher (lecture 000, "3D Monocular Robotic Ball
Catching") and the lab's ``standard`` scenario. A trial is a throw drawn from the scenario's
``[throw]`` table (:class:`ThrowDistribution`, :func:`sample_throw`): an arrival point uniform in
a sphere in front of the arm, a flight time, a launch point; the launch velocity is solved
with air drag so that the ball passes the arrival point at the flight time. The episode task
(:class:`CatchTask`) launches the ball, watches the ball against the cup every physics step
and scores the catch physically (the ball at rest inside the cup at the end).

The kind's own analysis (:meth:`CatchKind.trial_metrics`, :meth:`CatchKind.summary`): the
catch-point prediction error of a skill that reports its estimates, against time before
arrival and its Cramér-Rao bound (:mod:`vismanip.tasks.catch_prediction`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import unique
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import check_interval, check_nonnegative, check_positive, check_vector
from ..estimation.ballistics import BallisticModel, drag_constant
from ..planning.throw import solve_launch_velocity
from ..runtime import ReportKey
from ..sim.world import World
from .base import OutcomeKind, TaskKind, TaskOutcome

if TYPE_CHECKING:  # pragma: no cover
    from ..bench.scenario import Scenario
    from ..sim.runner import EpisodeResult

__all__ = [
    "CatchOutcome", "Throw", "EpisodeConfig", "CatchTask", "ThrowDistribution", "sample_throw", "CatchKind",
]


@unique
class CatchOutcome(OutcomeKind):
    """What happened to the ball (:meth:`CatchTask.outcome`)."""

    CAUGHT = "caught"
    NOT_AT_REST = "not at rest"
    BOUNCED_OUT = "bounced out"
    HIT_RIM = "hit rim"
    MISSED = "missed"
    SKILL_GAVE_UP = "the skill gave up"  # a miss with the skill's own reason: lost, unreachable, ...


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
    unreachable, no estimate: :attr:`CatchOutcome.SKILL_GAVE_UP`).
    """

    def __init__(
        self, throw: Throw, episode: EpisodeConfig | None = None, record_truth: bool = True, end_on_floor: bool = True
    ) -> None:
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
        success, detail = False, ""
        if inside and v_rel < self.episode.rest_speed_mps:
            success, kind = True, CatchOutcome.CAUGHT
        elif inside:
            kind = CatchOutcome.NOT_AT_REST
        elif self.entered:
            kind = CatchOutcome.BOUNCED_OUT
        elif self.rim_error is not None and self.rim_error < cup.inner_radius_m + cup.wall_thickness_m + self.ball_r:
            kind = CatchOutcome.HIT_RIM
        elif skill_report.get(ReportKey.FAILURE_REASON):
            kind, detail = CatchOutcome.SKILL_GAVE_UP, str(skill_report[ReportKey.FAILURE_REASON])
        else:
            kind = CatchOutcome.MISSED
        if self.rim_error is not None:
            err, err_kind = self.rim_error, "rim crossing"
        elif math.isfinite(self.closest):
            err, err_kind = self.closest, "closest approach"
        else:
            err, err_kind = None, "none"
        metrics: dict[str, Any] = {"catch_error_m": err, "catch_error_kind": err_kind, "relative_speed_mps": v_rel}
        if self.record_truth:
            metrics["truth"] = {"t_s": self.truth_t, "ball_m": self.truth_p}
        return TaskOutcome(success=success, kind=kind, detail=detail, metrics=metrics)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": "catch", **self.throw.as_dict()}


@dataclass(frozen=True)
class ThrowDistribution:
    """Where throws start and end (a scenario's ``[throw]`` table).

    arrival_center_m, arrival_radius_m : arrival points uniform in this sphere, m.
    flight_time_s : flight time from launch to arrival, uniform in [min, max], s.
    launch_x_m, launch_y_m, launch_z_m : launch point, each uniform in [min, max], m.
    """

    arrival_center_m: tuple[float, float, float] = (0.55, 0.0, 0.55)
    arrival_radius_m: float = 0.20
    flight_time_s: tuple[float, float] = (0.8, 1.1)
    launch_x_m: tuple[float, float] = (3.0, 4.0)
    launch_y_m: tuple[float, float] = (-0.5, 0.5)
    launch_z_m: tuple[float, float] = (1.0, 1.6)

    def __post_init__(self) -> None:
        check_vector("throw.arrival_center_m", self.arrival_center_m, 3)
        check_nonnegative("throw.arrival_radius_m", self.arrival_radius_m)
        check_interval("throw.flight_time_s", self.flight_time_s, 0.05, 10.0)
        check_interval("throw.launch_x_m", self.launch_x_m)
        check_interval("throw.launch_y_m", self.launch_y_m)
        check_interval("throw.launch_z_m", self.launch_z_m, 0.0)


def sample_throw(scenario: Scenario, rng: np.random.Generator) -> Throw:
    """A random throw of the scenario's distribution, its launch velocity solved with drag."""
    d = scenario.throw
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    r = d.arrival_radius_m * rng.random() ** (1.0 / 3.0)  # uniform in the ball's volume
    arrival = np.asarray(d.arrival_center_m) + r * u
    dt = scenario.physics.timestep_s
    T = round(rng.uniform(*d.flight_time_s) / dt) * dt  # a whole number of physics steps
    launch = np.array([rng.uniform(*d.launch_x_m), rng.uniform(*d.launch_y_m), rng.uniform(*d.launch_z_m)])
    b = scenario.ball
    # the lab integrates with RK4 at the physics step (drag held over a step), which follows
    # the continuous model to well under a millimetre (tests/sim/test_ball_flight.py)
    model = BallisticModel(drag_constant(b.radius_m, b.mass_kg, b.drag_coefficient, b.air_density), scenario.physics.gravity)
    sol = solve_launch_velocity(model, launch, arrival, T, tol_m=1e-6)
    if not sol.success:  # pragma: no cover - the shooting converges for every sane throw
        raise RuntimeError(f"throw solver failed: {sol.reason}")
    if not all(math.isfinite(v) for v in sol.v0):
        raise RuntimeError("throw solver returned a non-finite velocity")
    return Throw(
        launch_position_m=tuple(launch), launch_velocity_mps=tuple(float(v) for v in sol.v0),
        arrival_position_m=tuple(arrival), flight_time_s=float(T),
    )


def catch_prediction_metrics(scenario: Scenario, episode: EpisodeResult) -> dict[str, Any]:
    """The prediction error of a catching episode against time before arrival, with its bound
    (:func:`vismanip.tasks.catch_prediction.analyse_catch_episode`); {} without a hand camera."""
    from ..sim.camera import intrinsics_of
    from .catch_prediction import analyse_catch_episode

    hand = [c for c in scenario.cameras if c.mount == "hand"]
    if not hand:
        return {}
    b = scenario.ball
    use_radius = bool(episode.skill_report.get(ReportKey.USE_RADIUS, False))
    return analyse_catch_episode(
        episode, intrinsics_of(hand[0]), hand[0].name, b.radius_m,
        drag_constant(b.radius_m, b.mass_kg, b.drag_coefficient, b.air_density), scenario.physics.gravity, use_radius,
    )


class CatchKind(TaskKind):
    """Task kind ``catch`` (see module doc): no ``[task_options]``; the ``[throw]`` and
    ``[episode]`` tables of the scenario say what a trial is."""

    name = "catch"
    description = "a ball thrown at the arm, caught in the cup on its end effector"

    def sample(self, scenario: Scenario, rng: np.random.Generator) -> CatchTask:
        return CatchTask(sample_throw(scenario, rng), scenario.episode)

    def trial_metrics(self, scenario: Scenario, episode: EpisodeResult) -> dict[str, Any]:
        if not episode.skill_report.get(ReportKey.PREDICTIONS):
            return {}
        return {"prediction": catch_prediction_metrics(scenario, episode)}

    def summary(self, per_trial_metrics: list[dict[str, Any]]) -> dict[str, Any] | None:
        from .catch_prediction import summarise_predictions

        if not any("prediction" in m for m in per_trial_metrics):
            return {"prediction": None}
        return {"prediction": summarise_predictions(per_trial_metrics)}
