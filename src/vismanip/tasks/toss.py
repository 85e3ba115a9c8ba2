"""Task kind "toss": the OpenManipulator-X tosses a ping-pong ball into a cup (report 003, issue 5).

Scenario ``toss`` (``bench/scenarios/toss.toml``) uses it; its ``[task_options]`` table is
:class:`TossOptions`.

Each trial stands the cup on the floor at a random distance ``beyond_reach_m`` beyond the
arm's reach (from the base yaw axis to the cup's axis; uniform) and a random azimuth
``azimuth_deg`` (uniform, about the base's x axis), turned so that the tag on its side faces
the marker camera (the experimenter sets the cup up facing the webcam). The ball starts in the
closed gripper. Scoring is :class:`vismanip.sim.toss_task.TossTask`.

Campaigns: ``vismanip bench toss --trials 100`` runs the scenario's perception path (markers);
``--skill toss-pointcloud`` / ``toss-detector`` / ``toss-dragfree`` (or ``--skill toss --set
perception=pointcloud --set planner=drag-free``) choose another. The same seed places the same
cups for every skill, so paths and planners compare on the same cups.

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
from typing import Any

import numpy as np

from ..config import check_choice, check_interval, check_nonnegative, check_positive, check_vector, from_dict
from ..errors import ConfigError
from ..robot.models import get_robot
from ..robot.planar import PlanarArm
from ..sim.gripper import GripperConfig, gripper_hook
from ..sim.toss_scene import MarkerConfig, TossCupConfig, base_marker_hook, cup_hook
from ..sim.toss_task import TossEpisode, TossTask
from ..spatial import make_T, rotz

__all__ = ["TossOptions", "options_of", "scene_hooks", "make_task", "make_toss_task", "skill_extras", "cup_yaw_facing",
           "PERCEPTION_PATHS", "PLANNERS"]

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


def scene_hooks(scenario) -> list:
    """Gripper, cup and base tag."""
    opts = options_of(scenario)
    robot = get_robot(scenario.robot.name)
    return [gripper_hook(robot, opts.gripper), cup_hook(opts.cup), base_marker_hook(opts.base_marker, opts.T_base_marker)]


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


def make_task(scenario, rng: np.random.Generator) -> TossTask:
    """A trial: the cup at a random place (module doc)."""
    opts = options_of(scenario)
    return make_toss_task(scenario, sample_cup_xy(scenario, rng, opts), opts)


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


def skill_extras(scenario, task) -> dict[str, Any]:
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
