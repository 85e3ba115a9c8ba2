"""The ``aerial-bar`` task kind: a multirotor with an arm grasps a bar and lifts it off its
supports (papers/000, "Aerial Visual Manipulation", the ARCAS bar-grasp experiment; Lippiello
et al., RA-L 2016).

The lab is its own world (:class:`vismanip.sim.aerial.AerialWorld`: the RotorS Pelican with
the OpenManipulator-X hung under it, its geometric autopilot, wind gusts, the bar in two
cradles): the kind builds it (:meth:`AerialBarKind.make_world`) and the ordinary runner drives
it. A trial draws the vehicle's start around the bar (behind it along its axis, at a distance,
a lateral offset, a height and a heading error) and the wind (a mean force in a random
horizontal direction and Gauss-Markov gusts, :class:`~vismanip.sim.aerial_scene.WindConfig`).

Success (the issue's and the experiment's): the gripper closes around the bar (both fingers
touch it) and lifts it at least ``lift_m`` (5 cm) above its resting height, held for
``hold_s``, without the vehicle (hub, arms, rotors) ever touching anything.

What skills are told (``SkillContext.extras``): ``"bar"`` - the target's model as a user would
give it: the marker centres in the bar frame (m, rows in marker order), the marker names (their
colours, in that order) and the bar's diameter; ``"T_bar_grasp"`` - where the grasp centre
(the ee frame) must be, in the bar frame (the jaws across the bar, approach from above);
``"T_body_base"`` comes from the world.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import check_interval, check_positive, check_range
from ..sim.aerial import AerialWorld
from ..sim.aerial_scene import HAND, ONBOARD, AerialConfig, BarConfig, WindConfig
from ..spatial import make_T, rotz
from .base import OutcomeKind, TaskKind, TaskOutcome

__all__ = ["AerialBarOptions", "AerialOutcome", "AerialBarTask", "AerialBarKind", "MARKER_NAMES", "T_BAR_GRASP"]

#: the bar's markers, in ``BarConfig.marker_xy_m`` order, by colour (sim.aerial_scene.MARKER_RGBA)
MARKER_NAMES = ("red", "green", "blue", "yellow")
#: the grasp: the ee frame (OMX: x the approach, y across the jaws) at the bar's axis midpoint,
#: approaching from above (ee x = -bar z) with the jaws across the bar (ee y = bar x)
T_BAR_GRASP = make_T(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class AerialBarOptions:
    """The ``[task_options]`` of an ``aerial-bar`` scenario.

    Attributes
    ----------
    duration_s : the episode's bound, s.
    start_distance_m : (lo, hi) the vehicle's start behind the bar along its axis (horizontal
        distance of the body origin from the bar's middle), m.
    start_lateral_m : (lo, hi) its offset across the bar, m.
    start_height_m : (lo, hi) its height above the bar's axis, m.
    start_yaw_deg : (lo, hi) its heading error from the approach along the bar, degrees.
    wind_mean_n : (lo, hi) magnitude of the steady wind force, N, in a horizontal direction
        drawn uniformly per trial.
    gust_sigma_n : the gusts' horizontal standard deviation per axis, N.
    gust_time_constant_s : their correlation time, s.
    lift_m : the lift that counts, m (above the resting height of the bar's axis).
    hold_s : how long the bar must stay lifted, s.
    record_every_s : period of the recorded attitude and CoG offsets (metrics, plots), s.
    """

    duration_s: float = 40.0
    start_distance_m: tuple[float, float] = (0.6, 0.9)
    start_lateral_m: tuple[float, float] = (-0.2, 0.2)
    start_height_m: tuple[float, float] = (0.45, 0.6)
    start_yaw_deg: tuple[float, float] = (-15.0, 15.0)
    wind_mean_n: tuple[float, float] = (0.0, 0.3)
    gust_sigma_n: float = 0.3
    gust_time_constant_s: float = 0.5
    lift_m: float = 0.05
    hold_s: float = 0.5
    record_every_s: float = 0.02

    def __post_init__(self) -> None:
        check_positive("task_options.duration_s", self.duration_s)
        check_interval("task_options.start_distance_m", self.start_distance_m, 0.0)
        check_interval("task_options.start_lateral_m", self.start_lateral_m)
        check_interval("task_options.start_height_m", self.start_height_m, 0.0)
        check_interval("task_options.start_yaw_deg", self.start_yaw_deg)
        check_interval("task_options.wind_mean_n", self.wind_mean_n, 0.0)
        check_range("task_options.gust_sigma_n", self.gust_sigma_n, 0.0, 100.0)
        check_positive("task_options.gust_time_constant_s", self.gust_time_constant_s)
        check_positive("task_options.lift_m", self.lift_m)
        check_range("task_options.hold_s", self.hold_s, 0.0, 10.0)
        check_positive("task_options.record_every_s", self.record_every_s)


class AerialOutcome(OutcomeKind):
    """What can happen in an ``aerial-bar`` episode."""

    LIFTED = "bar lifted"
    VEHICLE_TOUCHED = "the vehicle touched the {detail}"
    NOT_LIFTED = "bar not lifted ({detail})"
    SKILL_GAVE_UP = "the skill gave up"


class AerialBarTask:
    """One trial: the vehicle's start and the wind (module doc)."""

    def __init__(self, options: AerialBarOptions, bar: BarConfig, start_m: np.ndarray, yaw: float,
                 wind: WindConfig, wind_seed: int) -> None:
        self.options, self.bar = options, bar
        self.start_m, self.yaw, self.wind, self.wind_seed = start_m, yaw, wind, wind_seed
        self.duration_s = options.duration_s
        self.ended_by = "time"

    def reset(self, world: AerialWorld, rng: np.random.Generator) -> None:
        world.place(self.start_m, yaw=self.yaw, seed=self.wind_seed, wind=self.wind)
        self.every = max(1, int(round(self.options.record_every_s / world.dt)))
        self.touched: str | None = None
        self.max_lift = 0.0
        self.lifted_since: float | None = None
        self.closed_at: float | None = None
        self.grasp_offset: float | None = None
        self.t_s: list[float] = []
        self.tilt_deg: list[float] = []
        self.cog_offset_m: list[float] = []
        self._record(world)

    def _record(self, world: AerialWorld) -> None:
        T = world.T_world_vehicle()
        self.t_s.append(world.time)
        self.tilt_deg.append(math.degrees(math.acos(float(np.clip(T[2, 2], -1.0, 1.0)))))
        self.cog_offset_m.append(float(np.linalg.norm(world.arm_cog_offset_m())))

    def after_step(self, world: AerialWorld) -> bool:
        if world.step_count % self.every == 0:
            self._record(world)
        contacts = world.vehicle_contacts()
        if contacts:
            self.touched = contacts[0][1] or "scene"
            self.ended_by = "the vehicle touched something"
            return True
        if self.closed_at is None and world.arm_state().gripper < 0.5 and world.gripper_command() < 0.5:
            self.closed_at = world.time
            T_bar_ee = np.linalg.inv(world.T_world_bar()) @ world.T_world_ee()
            self.grasp_offset = float(np.linalg.norm(T_bar_ee[:3, 3] - T_BAR_GRASP[:3, 3]))
        lift = world.bar_lift_m()
        self.max_lift = max(self.max_lift, lift)
        held = len(world.bar_finger_contacts()) == 2
        if lift >= self.options.lift_m and held:
            self.lifted_since = world.time if self.lifted_since is None else self.lifted_since
            if world.time - self.lifted_since >= self.options.hold_s:
                self.ended_by = "the bar was lifted and held"
                return True
        else:
            self.lifted_since = None
        return False

    def outcome(self, world: AerialWorld, skill_report: dict[str, Any]) -> TaskOutcome:
        tilt, cog = np.array(self.tilt_deg), np.array(self.cog_offset_m)
        metrics = {
            "lift_m": self.max_lift,
            "grasp_offset_m": self.grasp_offset,
            "t_close_s": self.closed_at,
            "max_tilt_deg": float(tilt.max()),
            "rms_tilt_deg": float(np.sqrt(np.mean(tilt**2))),
            "max_cog_offset_m": float(cog.max()),
            "mean_cog_offset_m": float(cog.mean()),
            "series": {"t_s": self.t_s, "tilt_deg": self.tilt_deg, "cog_offset_m": self.cog_offset_m},
        }
        if self.touched is not None:
            return TaskOutcome(False, AerialOutcome.VEHICLE_TOUCHED, self.touched, metrics)
        if self.ended_by == "the bar was lifted and held":
            return TaskOutcome(True, AerialOutcome.LIFTED, metrics=metrics)
        reason = skill_report.get("failure_reason")
        if reason:
            return TaskOutcome(False, AerialOutcome.SKILL_GAVE_UP, str(reason), metrics)
        detail = f"{self.max_lift * 100:.1f} cm, {len(world.bar_finger_contacts())} fingers on it"
        return TaskOutcome(False, AerialOutcome.NOT_LIFTED, detail, metrics)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": "aerial-bar", "start_m": [float(x) for x in self.start_m], "yaw_rad": float(self.yaw),
                "wind_mean_n": list(self.wind.mean_force_n), "gust_sigma_n": self.wind.gust_sigma_n}


class AerialBarKind(TaskKind):
    """The ``aerial-bar`` kind (module doc)."""

    name = "aerial-bar"
    description = "a multirotor with an arm grasps a bar on two supports and lifts it (papers/000, ARCAS)"
    options_type = AerialBarOptions
    error_metric, error_label = "grasp_offset_m", "grasp offset"

    def make_world(self, scenario) -> AerialWorld:
        """The aerial lab of ``scenario``: its physics step and control rate, its cameras
        ("onboard", mount "vehicle"; "hand", mount "hand") with their latency and noise."""
        sizes = {c.name: c for c in scenario.cameras}
        onboard, hand = ONBOARD, HAND
        if "onboard" in sizes:
            c = sizes["onboard"]
            onboard = dataclasses.replace(ONBOARD, width=c.width, height=c.height, fovy_deg=c.fovy_deg)
        if "hand" in sizes:
            c = sizes["hand"]
            hand = dataclasses.replace(HAND, width=c.width, height=c.height, fovy_deg=c.fovy_deg)
        config = AerialConfig(timestep_s=scenario.physics.timestep_s, onboard=onboard, hand=hand)
        return AerialWorld(config, cameras=scenario.cameras, servo_rate_hz=scenario.physics.control_rate_hz)

    def sample(self, scenario, rng: np.random.Generator) -> AerialBarTask:
        o: AerialBarOptions = self.options(scenario)
        bar = BarConfig()
        R = rotz(math.radians(bar.yaw_deg))
        d = rng.uniform(*o.start_distance_m)
        lat = rng.uniform(*o.start_lateral_m)
        h = rng.uniform(*o.start_height_m)
        yaw_err = math.radians(rng.uniform(*o.start_yaw_deg))
        # behind the bar along its axis (-y of the bar frame), facing along +y
        start = np.asarray(bar.center_m) + R @ np.array([lat, -d, h])
        yaw = math.radians(bar.yaw_deg) + math.pi / 2 + yaw_err
        f, phi = rng.uniform(*o.wind_mean_n), rng.uniform(0.0, 2.0 * math.pi)
        wind = WindConfig(mean_force_n=(f * math.cos(phi), f * math.sin(phi), 0.0), gust_sigma_n=o.gust_sigma_n,
                          gust_time_constant_s=o.gust_time_constant_s)
        return AerialBarTask(o, bar, start, yaw, wind, int(rng.integers(2**31)))

    def skill_extras(self, scenario, task: AerialBarTask) -> dict[str, Any]:
        b = task.bar
        return {"bar": {"marker_points_bar": b.marker_points_bar.tolist(), "marker_names": list(MARKER_NAMES),
                        "diameter_m": b.diameter_m},
                "T_bar_grasp": T_BAR_GRASP.copy()}

    def trial_metrics(self, scenario, episode) -> dict[str, Any]:
        r = episode.skill_report
        return {k: r[k] for k in ("t_converged_s", "final_image_error_px") if k in r}

    def summary(self, per_trial_metrics: list[dict[str, Any]]) -> dict[str, Any] | None:
        def med(key):
            v = [m[key] for m in per_trial_metrics if m.get(key) is not None]
            return float(np.median(v)) if v else None

        return {k: med(k) for k in ("t_converged_s", "final_image_error_px", "max_tilt_deg", "max_cog_offset_m",
                                    "mean_cog_offset_m", "grasp_offset_m")}
