"""Task kind "toss": the OpenManipulator-X tosses a ping-pong ball into a cup (report papers/003).

Scenario ``toss`` (``bench/scenarios/toss.toml``) uses it; its ``[task_options]`` table is
:class:`TossOptions`.

Each trial stands the cup on the floor at a random distance ``beyond_reach_m`` beyond the
arm's reach (from the base yaw axis to the cup's axis; uniform) and a random azimuth
``azimuth_deg`` (uniform, about the base's x axis), turned so that the tag on its side faces
the marker camera (the experimenter sets the cup up facing the webcam). The ball starts in the
closed gripper.

Campaigns: ``vismanip bench toss --trials 100`` runs the scenario's perception path (markers);
``--skill toss-pointcloud`` / ``toss-detector`` / ``toss-dragfree`` (or ``--skill toss --set
perception=pointcloud --set planner=drag-free``) choose another. The same seed places the same
cups for every skill, so paths and planners compare on the same cups.

The episode (:class:`TossTask`, whose docstring says how it is watched and scored) stands
the cup and puts the ball between the closed fingers; the skill perceives, plans and throws.

Scene hooks: the gripper (:func:`vismanip.sim.gripper.gripper_hook`), the cup with its tag
(:func:`vismanip.sim.toss_scene.cup_hook`) and the tag on the base
(:func:`vismanip.sim.toss_scene.base_marker_hook`).

Skill extras (``SkillContext.extras["toss"]``): what a real toss skill knows beforehand and
nothing else: the perception path and planner the scenario asks for, which camera is the
webcam and which the RGB-D camera, the cup's model (dimensions, where its tag sits on it), the
base tag (id, size, pose on the base), the height of the surface the cup stands on, the
workspace box to crop the point cloud to, and the gripper's release delay (a property of the
hand). Not the cup's position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import unique
from typing import Any

import mujoco
import numpy as np

from ..config import (
    check_choice,
    check_interval,
    check_nonnegative,
    check_positive,
    check_vector,
    from_dict,
)
from ..errors import ConfigError
from ..robot.models import get_robot
from ..robot.planar import PlanarArm
from ..runtime import ReportKey
from ..sim.gripper import GripperConfig, finger_geom_names, grasp_ball, gripper_hook
from ..sim.toss_scene import (
    MarkerConfig,
    T_world_cup,
    TossCupConfig,
    base_marker_hook,
    cup_geom_ids,
    cup_hook,
    set_cup_pose,
)
from ..sim.world import World
from ..spatial import make_T, rotz
from .base import OutcomeKind, TaskKind, TaskOutcome

__all__ = [
    "TossOptions", "options_of", "make_toss_task", "sample_cup_xy", "workspace_box", "cup_yaw_facing",
    "PERCEPTION_PATHS", "PLANNERS", "TossEpisode", "TossTask", "TossOutcome", "TossKind",
]

PERCEPTION_PATHS = ("markers", "detector", "pointcloud")
PLANNERS = ("drag", "drag-free")


@dataclass(frozen=True)
class TossOptions:
    """``[task_options]`` of a "toss" scenario (see module doc).

    beyond_reach_m : (min, max) distance of the cup's axis beyond the arm's reach, m.
    azimuth_deg : (min, max) azimuth of the cup about the base's z, from its x axis, degrees.
    support_height_m : height of the surface the cup stands on (world z), m.
    perception : the perception path skills use by default: "markers" (ArUco tags on the base
        and the cup, report sec. II.4), "detector" (cup box in the RGB image, eqs. 11-12) or
        "pointcloud" (RGB-D, sec. II.5).
    planner : "drag" (drag-aware release speed) or "drag-free" (report III.6.1 as written).
    cup : the cup (:class:`~vismanip.sim.toss_scene.TossCupConfig`; its ``restitution`` is the
        ball-cup restitution).
    base_marker : the tag on the base (id, size).
    base_marker_position_m : its centre in the base frame, m (lying flat, printed face up, its
        x axis along the base's x).
    marker_camera, rgbd_camera : names of the webcam and of the RGB-D camera in ``[[cameras]]``.
    gripper : the gripper (:class:`~vismanip.sim.gripper.GripperConfig`).
    gripper_delay_s : time from the open command to the ball leaving the fingers, s (measured
        for the lab's gripper: tests/sim/test_gripper.py); told to the skill.
    duration_s : longest episode, s.
    tail_s : the episode ends this long after the ball first touches the floor, s.
    workspace_margin_m : margin of the point-cloud workspace box around the cup region, m.
    """

    beyond_reach_m: tuple[float, float] = (0.1, 0.6)
    azimuth_deg: tuple[float, float] = (-30.0, 30.0)
    support_height_m: float = 0.0
    perception: str = "markers"
    planner: str = "drag"
    cup: TossCupConfig = field(default_factory=TossCupConfig)
    base_marker: MarkerConfig = field(default_factory=lambda: MarkerConfig(id=0, length_m=0.08))
    base_marker_position_m: tuple[float, float, float] = (-0.02, -0.12, 0.002)
    marker_camera: str = "webcam"
    rgbd_camera: str = "rgbd"
    gripper: GripperConfig = field(default_factory=GripperConfig)
    gripper_delay_s: float = 0.0005
    duration_s: float = 5.0
    tail_s: float = 0.5
    workspace_margin_m: float = 0.08

    def __post_init__(self) -> None:
        check_interval("task_options.beyond_reach_m", self.beyond_reach_m, 0.0, 5.0)
        check_interval("task_options.azimuth_deg", self.azimuth_deg, -180.0, 180.0)
        check_choice("task_options.perception", self.perception, PERCEPTION_PATHS)
        check_choice("task_options.planner", self.planner, PLANNERS)
        check_vector("task_options.base_marker_position_m", self.base_marker_position_m, 3)
        check_nonnegative("task_options.gripper_delay_s", self.gripper_delay_s)
        check_positive("task_options.duration_s", self.duration_s)
        check_nonnegative("task_options.tail_s", self.tail_s)
        check_nonnegative("task_options.workspace_margin_m", self.workspace_margin_m)
        if self.base_marker.id == self.cup.marker.id and self.base_marker.dictionary == self.cup.marker.dictionary:
            raise ConfigError(f"task_options.base_marker.id: the base and cup tags need different ids, both are {self.base_marker.id}")

    @property
    def T_base_marker(self) -> np.ndarray:
        """(4, 4) the base tag's OpenCV marker frame in the base frame (face up)."""
        return make_T(t=np.asarray(self.base_marker_position_m, dtype=float))


def options_of(scenario) -> TossOptions:
    """The validated :class:`TossOptions` of a "toss" scenario (cameras checked too)."""
    opts = from_dict(TossOptions, dict(scenario.task_options), "task_options")
    names = {c.name for c in scenario.cameras}
    for attr in ("marker_camera", "rgbd_camera"):
        name = getattr(opts, attr)
        if name not in names:
            raise ConfigError(f"task_options.{attr}: no camera {name!r} in [[cameras]] (have {sorted(names)})")
        cam = next(c for c in scenario.cameras if c.name == name)
        if cam.mount != "world":
            raise ConfigError(f"task_options.{attr}: camera {name!r} must be a world camera, got mount {cam.mount!r}")
    rgbd = next(c for c in scenario.cameras if c.name == opts.rgbd_camera)
    if not rgbd.depth:
        raise ConfigError(f"cameras[{rgbd.name}].depth: the RGB-D camera must render depth (depth = true)")
    if scenario.robot.tool != "gripper":
        raise ConfigError(f"robot.tool: a toss scenario needs tool = 'gripper', got {scenario.robot.tool!r}")
    if not scenario.ball.present:
        raise ConfigError("ball.present: a toss scenario needs the ball")
    if 2 * scenario.ball.radius_m > opts.gripper.stroke_m[1]:
        raise ConfigError(f"ball.radius_m: the ball ({scenario.ball.radius_m} m) does not fit the gripper's stroke {opts.gripper.stroke_m}")
    return opts


def _T_world_base(scenario) -> np.ndarray:
    rc = scenario.robot
    return make_T(rotz(math.radians(rc.base_yaw_deg)), rc.base_position_m)


def _arm(scenario) -> PlanarArm:
    return PlanarArm.from_spec(get_robot(scenario.robot.name))


def cup_yaw_facing(cup_xy: np.ndarray, camera_position: np.ndarray) -> float:
    """Yaw (rad) that turns the cup's tag (its +x) horizontally toward ``camera_position`` (3,)."""
    d = np.asarray(camera_position, dtype=float)[:2] - np.asarray(cup_xy, dtype=float)[:2]
    return float(math.atan2(d[1], d[0]))


def make_toss_task(scenario, cup_xy_world: np.ndarray, opts: TossOptions | None = None) -> TossTask:
    """The toss task with the cup's base centre at ``cup_xy_world`` (2,) m on the support."""
    opts = opts or options_of(scenario)
    cam = next(c for c in scenario.cameras if c.name == opts.marker_camera)
    from ..sim.scene import camera_mount_T

    p_cam = camera_mount_T(cam)[:3, 3]
    xy = np.asarray(cup_xy_world, dtype=float)
    if xy.shape != (2,):
        raise ValueError(f"cup_xy_world: expected (x, y) in m, got shape {xy.shape}")
    ep = TossEpisode(
        cup_xy_m=(float(xy[0]), float(xy[1])),
        cup_yaw_rad=cup_yaw_facing(xy, p_cam),
        support_height_m=opts.support_height_m,
        duration_s=opts.duration_s,
        tail_s=opts.tail_s,
    )
    return TossTask(ep, opts.cup, opts.gripper, _T_world_base(scenario))


def sample_cup_xy(scenario, rng: np.random.Generator, opts: TossOptions | None = None) -> np.ndarray:
    """A random cup position (2,) world m: ``beyond_reach_m`` beyond the reach, ``azimuth_deg``."""
    opts = opts or options_of(scenario)
    arm = _arm(scenario)
    T = _T_world_base(scenario)
    d = arm.reach + rng.uniform(*opts.beyond_reach_m)
    az = math.radians(rng.uniform(*opts.azimuth_deg))
    p_base = np.asarray(arm.p_shoulder_base) + d * np.array([math.cos(az), math.sin(az), 0.0])
    return (T[:3, :3] @ p_base + T[:3, 3])[:2]


def workspace_box(scenario, opts: TossOptions | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World box (lo (3,), hi (3,)) m holding every cup the scenario can place, with a margin."""
    opts = opts or options_of(scenario)
    arm = _arm(scenario)
    T = _T_world_base(scenario)
    m = opts.workspace_margin_m
    pts = []
    for d in np.linspace(arm.reach + opts.beyond_reach_m[0], arm.reach + opts.beyond_reach_m[1], 5):
        for az in np.radians(np.linspace(*opts.azimuth_deg, 13)):
            p = np.asarray(arm.p_shoulder_base) + d * np.array([math.cos(az), math.sin(az), 0.0])
            pts.append(T[:3, :3] @ p + T[:3, 3])
    pts = np.array(pts)
    z0 = opts.support_height_m
    lo = np.array([pts[:, 0].min() - m, pts[:, 1].min() - m, z0 - 0.03])
    hi = np.array([pts[:, 0].max() + m, pts[:, 1].max() + m, z0 + opts.cup.height_m + 0.04])
    return lo, hi


@unique
class TossOutcome(OutcomeKind):
    """What happened to the tossed ball (:meth:`TossTask.outcome`)."""

    IN_CUP = "in the cup"
    BOUNCED_OUT = "entered, bounced out"
    SKILL_GAVE_UP = "the skill gave up"  # the skill's own reason (no cup found, ...)
    NO_DESCENT = "never came down through the rim plane"
    HIT_RIM = "hit the rim"
    TOUCHED_FIRST = "touched the {detail} first"
    WIDE = "wide"
    SHORT = "short"
    LONG = "long"


@dataclass(frozen=True)
class TossEpisode:
    """One episode's setup: cup base centre ``cup_xy_m`` (world, m) on the floor at
    ``support_height_m``, turned by ``cup_yaw_rad`` (its tag faces that direction).

    The episode ends ``tail_s`` after the ball first touches the floor, or once the ball has
    stayed inside the cup slower than ``settle_speed_mps`` for ``settle_s`` (too slow to jump
    out: leaving the 12 cm cup takes about 1.3 m/s upward), or at ``duration_s``.
    """

    cup_xy_m: tuple[float, float]
    cup_yaw_rad: float
    support_height_m: float = 0.0
    duration_s: float = 5.0
    tail_s: float = 0.5
    settle_speed_mps: float = 0.5
    settle_s: float = 0.3

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": "toss",
            "cup_xy_m": [float(v) for v in self.cup_xy_m],
            "cup_yaw_rad": float(self.cup_yaw_rad),
            "support_height_m": float(self.support_height_m),
        }


class TossTask:
    """The tossing episode.

    The episode stands the cup (:mod:`vismanip.sim.toss_scene`) at a given place on the floor,
    turned so that its tag faces the marker camera, and puts the ball between the closed fingers
    of the gripper (:func:`vismanip.sim.gripper.grasp_ball`). The skill perceives, plans and
    throws; the task watches every physics step:

    - the ball's contacts (MuJoCo's contact list): with the cup (wall, rim, bottom), with the
      floor, and with the finger pads (the last pad contact is the release);
    - the first downward crossing of the rim plane by the ball's centre.

    **Success** (the ball *enters* the cup): that crossing lies within ``rim_radius - ball_radius``
    of the cup axis and the ball has touched neither the cup nor the floor before it. **Stays in**
    (reported, not required): at the end the ball's centre is inside the cup. The episode ends
    ``tail_s`` after the ball first touches the floor outside the cup, when the ball has settled
    inside the cup (:class:`TossEpisode`), or at ``duration_s``.

    Metrics (JSON-friendly): where the ball came down relative to the cup centre, i.e. the
    crossing point, or the ball's centre at its first touch of the rim when it hit the rim first
    (``landing_kind``; ``landing_offset_m`` world x/y, ``landing_along_m`` / ``landing_across_m``
    along and across the horizontal direction
    from the arm's base to the cup, ``landing_error_m`` its distance from the axis, also as
    ``catch_error_m`` for the campaign tables), ``stayed_in``, the rim contact, the true cup, the
    ball's actual release state, and the perception errors when the skill reports an estimate
    (``cup_estimate_world`` (3,) the opening's centre: ``cup_position_error_mm`` horizontal and
    ``cup_position_error_3d_mm``; ``cup_pose_estimate_world`` (4, 4) of the cup frame: the
    point-cloud path's ``pose_position_error_mm`` and ``pose_axis_error_deg``).

    Parameters
    ----------
    episode : where the cup stands, and the episode's timing.
    cup : the cup's geometry (must be the one in the scene).
    gripper : the gripper's configuration (to place the ball).
    T_world_base : (4, 4) the arm's base (for the along/across split of the landing error).
    """

    def __init__(self, episode: TossEpisode, cup: TossCupConfig, gripper: GripperConfig | None = None,
                 T_world_base: np.ndarray | None = None) -> None:
        self.episode = episode
        self.cup = cup
        self.gripper = gripper or GripperConfig()
        self.T_world_base = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float)
        self.duration_s = episode.duration_s
        self.ended_by = "time"

    # ------------------------------------------------------------------ protocol
    def reset(self, world: World, rng: np.random.Generator) -> None:
        if world.ball_body < 0:
            raise ValueError("TossTask: the scene has no ball")
        e = self.episode
        set_cup_pose(world, e.cup_xy_m, e.cup_yaw_rad, e.support_height_m)
        grasp_ball(world, self.gripper)
        m = world.model
        self._ball_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball_geom")
        self._cup_geoms = cup_geom_ids(m)
        self._pads = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in finger_geom_names()}
        self._floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.T_cup = T_world_cup(world)
        self.rim_center = self.T_cup[:3, 3] + self.T_cup[:3, 2] * self.cup.height_m
        self.ball_r = world.parts.ball.radius_m
        self.first_cup_contact_t: float | None = None
        self.first_cup_contact_p: np.ndarray | None = None
        self.first_floor_contact_t: float | None = None
        self.last_pad_contact_t: float | None = 0.0
        self.release_state: tuple[float, np.ndarray, np.ndarray] | None = None
        self.crossing: np.ndarray | None = None
        self.crossing_t: float | None = None
        self.entered = False
        self.touched_before_crossing = ""
        self.max_height = -math.inf
        self._prev_p = world.ball_state()[0]
        self._prev_t = world.time
        self._rest_since: float | None = None
        self._inside_seen = False
        self.ended_by = "time"

    def _contacts(self, world: World) -> tuple[bool, bool, bool]:
        d = world.data
        cup = floor = pad = False
        bg = self._ball_geom
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == bg:
                other = c.geom2
            elif c.geom2 == bg:
                other = c.geom1
            else:
                continue
            if other in self._cup_geoms:
                cup = True
            elif other == self._floor:
                floor = True
            elif other in self._pads:
                pad = True
        return cup, floor, pad

    def _inside(self, p: np.ndarray) -> bool:
        rel = self.T_cup[:3, :3].T @ (p - self.T_cup[:3, 3])
        z = rel[2]
        if not self.cup.bottom_m <= z <= self.cup.height_m:
            return False
        return math.hypot(rel[0], rel[1]) < self.cup.inner_radius_at(z)

    def _over_cup_base(self, p: np.ndarray) -> bool:
        rel = self.T_cup[:3, :3].T @ (p - self.T_cup[:3, 3])
        return math.hypot(rel[0], rel[1]) < self.cup.outer_radius_at(0.0)

    def after_step(self, world: World) -> bool:
        t = world.time
        p, v = world.ball_state()
        cup, floor, pad = self._contacts(world)
        if pad:
            self.last_pad_contact_t = t
            self.release_state = None
        elif self.release_state is None and self.last_pad_contact_t is not None:
            self.release_state = (t, p.copy(), v.copy())  # first step without pad contact
        if cup and self.first_cup_contact_t is None:
            self.first_cup_contact_t = t
            self.first_cup_contact_p = p.copy()
        if floor and self.first_floor_contact_t is None and not self._over_cup_base(p):
            # (a ball pressed into the cup's thin bottom can reach the floor plane under it)
            self.first_floor_contact_t = t
        self.max_height = max(self.max_height, float(p[2]))
        # first downward crossing of the rim plane (the cup stands upright: the plane is
        # horizontal) by the free ball (not while the hand carries it)
        zr = self.rim_center[2]
        if self.crossing is None and self.release_state is not None and self._prev_p[2] > zr >= p[2]:
            f = (self._prev_p[2] - zr) / (self._prev_p[2] - p[2])
            self.crossing = self._prev_p + f * (p - self._prev_p)
            self.crossing_t = self._prev_t + f * (t - self._prev_t)
            radial = float(np.linalg.norm(self.crossing[:2] - self.rim_center[:2]))
            if self.first_cup_contact_t is not None:
                self.touched_before_crossing = "cup"
            elif self.first_floor_contact_t is not None:
                self.touched_before_crossing = "floor"
            self.entered = radial <= self.cup.rim_radius_m - self.ball_r and not self.touched_before_crossing
        self._prev_p = p
        self._prev_t = t
        inside = self._inside(p)
        self._inside_seen = self._inside_seen or inside
        e = self.episode
        if inside and float(np.linalg.norm(v)) < e.settle_speed_mps:
            self._rest_since = t if self._rest_since is None else self._rest_since
            if t - self._rest_since >= e.settle_s:
                self.ended_by = "settled in the cup"
                return True
        else:
            self._rest_since = None
        if self.first_floor_contact_t is not None and t - self.first_floor_contact_t >= e.tail_s:
            self.ended_by = "floor"
            return True
        return False

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome:
        p, v = world.ball_state()
        stayed = self._inside(p)
        c = self.rim_center
        metrics: dict[str, Any] = {
            "cup_true_world": c.tolist(),
            "stayed_in": bool(stayed),
            "entered": bool(self.entered),
            "touched_before_crossing": self.touched_before_crossing,
            "first_cup_contact_s": self.first_cup_contact_t,
            "ball_max_height_m": self.max_height,
        }
        u = c[:2] - self.T_world_base[:2, 3]
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        # where the ball came down: its centre's crossing of the rim plane, or, when it hit the
        # rim first (and then bounced anywhere), its centre at that first contact
        landing, kind = None, "none"
        if self.touched_before_crossing == "cup" and self.first_cup_contact_p is not None:
            landing, kind = self.first_cup_contact_p, "first rim contact"
        elif self.crossing is not None:
            landing, kind = self.crossing, "rim-plane crossing"
        if landing is not None:
            d = landing[:2] - c[:2]
            metrics.update(
                landing_offset_m=d.tolist(),
                landing_error_m=float(np.linalg.norm(d)),
                landing_along_m=float(d @ u),
                landing_across_m=float(u[0] * d[1] - u[1] * d[0]),
                landing_kind=kind,
                crossing_t_s=self.crossing_t,
            )
            metrics["catch_error_m"] = metrics["landing_error_m"]
            metrics["catch_error_kind"] = kind
        if self.release_state is not None and self.last_pad_contact_t:
            t_r, p_r, v_r = self.release_state
            metrics["release_actual"] = {"t_s": t_r, "p_world": p_r.tolist(), "v_world": v_r.tolist()}
            plan = skill_report.get(ReportKey.PLAN) or {}
            if plan.get("v_release_world") is not None:
                metrics["release_speed_error_mps"] = float(np.linalg.norm(v_r) - np.linalg.norm(plan["v_release_world"]))
                metrics["release_velocity_error_mps"] = float(np.linalg.norm(v_r - np.asarray(plan["v_release_world"])))
        self._perception_metrics(skill_report, metrics)
        kind, detail = self._outcome_kind(stayed, skill_report, metrics)
        return TaskOutcome(success=bool(self.entered), kind=kind, detail=detail, metrics=metrics)

    def _perception_metrics(self, report: dict[str, Any], metrics: dict[str, Any]) -> None:
        est = report.get(ReportKey.CUP_ESTIMATE_WORLD)
        if est is not None:
            e = np.asarray(est, dtype=float)
            metrics["cup_position_error_mm"] = float(np.linalg.norm(e[:2] - self.rim_center[:2]) * 1000.0)
            metrics["cup_position_error_3d_mm"] = float(np.linalg.norm(e - self.rim_center) * 1000.0)
        vis = report.get(ReportKey.CUP_VISION_WORLD)  # the vision's own 3-D rim centre (before the support-plane prior)
        if vis is not None:
            metrics["vision_position_error_3d_mm"] = float(np.linalg.norm(np.asarray(vis) - self.rim_center) * 1000.0)
        T = report.get(ReportKey.CUP_POSE_ESTIMATE_WORLD)
        if T is not None:
            T = np.asarray(T, dtype=float)
            if T.shape == (4, 4) and np.all(np.isfinite(T)):
                metrics["pose_position_error_mm"] = float(np.linalg.norm(T[:3, 3] - self.T_cup[:3, 3]) * 1000.0)
                cosang = float(np.clip(T[:3, 2] @ self.T_cup[:3, 2], -1.0, 1.0))
                metrics["pose_axis_error_deg"] = math.degrees(math.acos(cosang))

    def _outcome_kind(self, stayed: bool, report: dict[str, Any], metrics: dict[str, Any]) -> tuple[TossOutcome, str]:
        if self.entered:
            return (TossOutcome.IN_CUP if stayed else TossOutcome.BOUNCED_OUT), ""
        if report.get(ReportKey.FAILURE_REASON):
            return TossOutcome.SKILL_GAVE_UP, str(report[ReportKey.FAILURE_REASON])
        if self.crossing is None:
            return TossOutcome.NO_DESCENT, ""
        if self.touched_before_crossing == "cup":
            return TossOutcome.HIT_RIM, ""
        if self.touched_before_crossing:
            return TossOutcome.TOUCHED_FIRST, str(self.touched_before_crossing)
        along = metrics.get("landing_along_m", 0.0)
        if abs(metrics.get("landing_across_m", 0.0)) > abs(along):
            return TossOutcome.WIDE, ""
        return (TossOutcome.SHORT if along < 0 else TossOutcome.LONG), ""

    def as_dict(self) -> dict[str, Any]:
        return self.episode.as_dict()


class TossKind(TaskKind):
    """Task kind ``toss`` (see module doc); ``[task_options]`` is :class:`TossOptions`."""

    name = "toss"
    description = "the OpenManipulator-X tosses a ping-pong ball into a cup found by vision (papers/003)"
    options_type = TossOptions
    error_metric = "landing_error_m"
    error_label = "landing error"

    def options(self, scenario) -> TossOptions:
        return options_of(scenario)

    def scene_hooks(self, scenario) -> list:
        """Gripper, cup and base tag."""
        opts = options_of(scenario)
        robot = get_robot(scenario.robot.name)
        return [gripper_hook(robot, opts.gripper), cup_hook(opts.cup), base_marker_hook(opts.base_marker, opts.T_base_marker)]

    def sample(self, scenario, rng: np.random.Generator) -> TossTask:
        """A trial: the cup at a random place (module doc)."""
        opts = options_of(scenario)
        return make_toss_task(scenario, sample_cup_xy(scenario, rng, opts), opts)

    def skill_extras(self, scenario, task) -> dict[str, Any]:
        """What the toss skill knows beforehand (module doc); no cup position."""
        opts = options_of(scenario)
        cup = opts.cup
        lo, hi = workspace_box(scenario, opts)
        return {
            "toss": {
                "perception": opts.perception,
                "planner": opts.planner,
                "webcam": opts.marker_camera,
                "rgbd": opts.rgbd_camera,
                "support_height_m": opts.support_height_m,
                "gripper_delay_s": opts.gripper_delay_s,
                "cup": {
                    "rim_radius_m": cup.rim_radius_m,
                    "bottom_radius_m": cup.bottom_radius_m,
                    "height_m": cup.height_m,
                    "wall_m": cup.wall_m,
                    "outer_rim_radius_m": cup.outer_radius_at(cup.height_m),
                    "outer_bottom_radius_m": cup.outer_radius_at(0.0),
                    "rgba": list(cup.rgba),
                    "marker": {"dictionary": cup.marker.dictionary, "id": cup.marker.id, "length_m": cup.marker.length_m},
                    "T_cup_marker": cup.T_cup_marker.tolist(),
                },
                "base_marker": {
                    "dictionary": opts.base_marker.dictionary,
                    "id": opts.base_marker.id,
                    "length_m": opts.base_marker.length_m,
                    "T_base_marker": opts.T_base_marker.tolist(),
                },
                "workspace_lo_world": lo.tolist(),
                "workspace_hi_world": hi.tolist(),
            }
        }
