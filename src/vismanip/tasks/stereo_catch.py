"""Task kind ``stereo-catch``: catching seen by two fixed, uncalibrated cameras.

Reference: Deguchi, Sakurai, Ushida, "A Goal Oriented Just-In-Time Visual Servoing for Ball
Catching Robot Arm" (papers/002). Sec. III: "Two cameras observed the scene from right and
left back"; 320x240 at 30 fps; coloured head and wrist of the arm read out of the images; for
Case 2 "for 1.0 [sec] before the ball was thrown, the arm was moved randomly".

What this module adds to the lab (scenario ``stereo-standard``):

- **Markers** (:meth:`StereoCatchKind.scene_hooks`, where their placement is argued): a red
  *head* sphere centred on the cup's opening and a magenta *wrist* sphere on the forearm,
  visual-only (no contact, no mass).
- **The throw with a delayed launch** (:class:`StereoCatchTask`): the throws of ``standard``
  (:func:`vismanip.tasks.catch.sample_throw`) leave the launch point ``launch_delay_s`` after the episode
  starts. Until then the ball is held at rest ``hold_offset_m`` above the launch point, out
  of the cameras' view; the 1.0 s of random excitation of Case 2 happens in that time. All
  skills get the same delayed throws (the comparison is on equal terms). Success is the
  lab's physical catch (:class:`~vismanip.tasks.catch.CatchTask`).
- **What skills are told** (:meth:`StereoCatchKind.skill_extras`): the colours of ball and markers; rough
  intrinsics of both cameras (focal lengths off by ``rough_focal_scale``, principal point at
  the image centre) under ``"rough_intrinsics"``; and, for the paper's Case 1 only, the true
  camera poses and intrinsics under ``"true_cameras_for_case1_reference"`` and the marker
  attachment (which link, where) under ``"true_markers_for_case1_reference"``. The cameras
  are ``calibrated = false``: ``Frame.T_world_cam`` and ``CameraInfo.T_world_cam`` are None.
- **Truth for the bench** (:func:`true_features`, :func:`true_feature_jacobian`): u of eq. 1
  and the true J at any joint position, which the task uses to score the Jacobian estimate
  a skill reports (``metrics["jacobian_error_after_excitation"]``, the relative Frobenius
  error ``|J_est - J_true|_F / |J_true|_F``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import (
    check_nonnegative,
    check_positive,
    check_range,
    check_vector,
    from_dict,
)
from ..errors import ConfigError
from ..features.stereo_points import (
    link_point_jacobian,
    project_stereo_features,
    stereo_feature_jacobian,
)
from ..robot.models import get_robot
from ..robot.spec import RobotSpec
from ..runtime import ReportKey
from ..sim.camera import intrinsics_of
from ..sim.markers import marker_sphere_hook
from ..sim.scene import camera_mount_T, cup_tool_info
from ..sim.world import World
from ..spatial import make_T, rotz
from .base import TaskKind, TaskOutcome
from .catch import CatchTask, EpisodeConfig, Throw, sample_throw

if TYPE_CHECKING:  # pragma: no cover
    from ..bench.scenario import Scenario

__all__ = [
    "StereoTaskOptions",
    "StereoCatchTask",
    "MarkerGeometry",
    "options_of",
    "marker_geometry",
    "camera_truth",
    "true_features",
    "true_feature_jacobian",
    "jacobian_relative_error",
    "StereoCatchKind",
]


@dataclass(frozen=True)
class StereoTaskOptions:
    """``[task_options]`` of a ``stereo-catch`` scenario.

    launch_delay_s : time from the episode start to the launch, s (Case 2's 1.0 s of random
        excitation happens before it).
    hold_offset_m : (3,) where the ball waits before the launch, relative to the launch
        point, m (out of the cameras' view).
    left_camera, right_camera : names of the two cameras in ``[[cameras]]``.
    head_radius_m, head_offset_m : head marker radius, and its centre's distance beyond the
        cup's rim plane along the cup axis (0: the centre of the opening), m.
    head_rgba, wrist_rgba : marker colours (RGBA in [0, 1]).
    wrist_link : 1-based number of the link body ("link4") that carries the wrist marker.
    wrist_fraction : where on that link's segment (joint to next joint) its centre is, in [0, 1].
    wrist_offset_m : (3,) added to that point, in the link's frame, m (a short stalk that
        lifts the marker above the link, out of the elbow's shadow in the cameras' views).
    wrist_radius_m : wrist marker radius, m.
    rough_focal_scale : the skill's rough focal lengths are the true ones times this.
    """

    launch_delay_s: float = 1.0
    hold_offset_m: tuple[float, float, float] = (0.0, 0.0, 10.0)
    left_camera: str = "left"
    right_camera: str = "right"
    head_radius_m: float = 0.075
    head_offset_m: float = 0.0
    head_rgba: tuple[float, float, float, float] = (0.9, 0.08, 0.08, 1.0)
    wrist_link: int = 4
    wrist_fraction: float = 0.7
    wrist_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.06)
    wrist_radius_m: float = 0.045
    wrist_rgba: tuple[float, float, float, float] = (0.85, 0.1, 0.85, 1.0)
    rough_focal_scale: float = 1.04

    def __post_init__(self) -> None:
        check_nonnegative("task_options.launch_delay_s", self.launch_delay_s)
        check_vector("task_options.hold_offset_m", self.hold_offset_m, 3)
        check_positive("task_options.head_radius_m", self.head_radius_m)
        check_vector("task_options.head_rgba", self.head_rgba, 4)
        check_vector("task_options.wrist_rgba", self.wrist_rgba, 4)
        if not isinstance(self.wrist_link, int) or self.wrist_link < 1:
            raise ConfigError(f"task_options.wrist_link: expected a link number >= 1, got {self.wrist_link!r}")
        check_range("task_options.wrist_fraction", self.wrist_fraction, 0.0, 1.0)
        check_vector("task_options.wrist_offset_m", self.wrist_offset_m, 3)
        check_positive("task_options.wrist_radius_m", self.wrist_radius_m)
        check_range("task_options.rough_focal_scale", self.rough_focal_scale, 0.5, 2.0)
        if self.left_camera == self.right_camera:
            raise ConfigError(f"task_options.left_camera/right_camera: expected two different cameras, got {self.left_camera!r} twice")


def options_of(scenario: Scenario) -> StereoTaskOptions:
    """The validated task options of a ``stereo-catch`` scenario (cameras and arm checked)."""
    opts = from_dict(StereoTaskOptions, dict(scenario.task_options), "task_options")
    names = [c.name for c in scenario.cameras]
    for cam in (opts.left_camera, opts.right_camera):
        if cam not in names:
            raise ConfigError(f"task_options: camera {cam!r} is not in [[cameras]] ({names})")
    if scenario.robot.tool != "cup":
        raise ConfigError(f"robot.tool: the stereo catching task needs the cup, got {scenario.robot.tool!r}")
    robot = get_robot(scenario.robot.name)
    if opts.wrist_link > robot.n:
        raise ConfigError(f"task_options.wrist_link: {robot.name} has links 1-{robot.n}, got {opts.wrist_link}")
    return opts


# ------------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class MarkerGeometry:
    """Where the markers are fixed: 0-based link index (``link_frames`` order; body
    ``link{index + 1}``) and the centre in that link's frame, m."""

    head_link: int
    head_p_link: np.ndarray
    wrist_link: int
    wrist_p_link: np.ndarray

    def as_dict(self) -> dict[str, Any]:
        return {
            "head": {"link_index": self.head_link, "p_link_m": self.head_p_link.tolist()},
            "wrist": {"link_index": self.wrist_link, "p_link_m": self.wrist_p_link.tolist()},
        }


def marker_geometry(scenario: Scenario, robot: RobotSpec | None = None) -> MarkerGeometry:
    """Marker attachment of a ``stereo-catch`` scenario (see module doc)."""
    opts = options_of(scenario)
    robot = robot or get_robot(scenario.robot.name)
    T_ee_tool, _ = cup_tool_info(scenario.cup)
    T_last_tool = robot.T_last_ee @ T_ee_tool
    p_head = (T_last_tool @ np.array([0.0, 0.0, opts.head_offset_m, 1.0]))[:3]
    i_w = opts.wrist_link - 1
    p_wrist = opts.wrist_fraction * np.asarray(robot.link_length(i_w), dtype=float) + np.asarray(opts.wrist_offset_m, dtype=float)
    return MarkerGeometry(head_link=robot.n - 1, head_p_link=p_head, wrist_link=i_w, wrist_p_link=p_wrist)


def _T_world_base(scenario: Scenario) -> np.ndarray:
    rc = scenario.robot
    return make_T(rotz(math.radians(rc.base_yaw_deg)), rc.base_position_m)


def camera_truth(scenario: Scenario) -> dict[str, tuple[np.ndarray, PinholeCamera]]:
    """``{name: (T_world_cam (4, 4), true intrinsics)}`` of the scenario's world cameras."""
    out = {}
    for cam in scenario.cameras:
        if cam.mount != "world":
            raise ConfigError(f"cameras[{cam.name}].mount: the stereo task needs fixed world cameras, got {cam.mount!r}")
        out[cam.name] = (camera_mount_T(cam), intrinsics_of(cam))
    return out


def _markers_world(scenario: Scenario, q: np.ndarray, robot: RobotSpec, geo: MarkerGeometry):
    T_wb = _T_world_base(scenario)
    R = T_wb[:3, :3]
    ph, Jh = link_point_jacobian(robot, q, geo.head_link, geo.head_p_link)
    pw, Jw = link_point_jacobian(robot, q, geo.wrist_link, geo.wrist_p_link)
    return R @ ph + T_wb[:3, 3], R @ Jh, R @ pw + T_wb[:3, 3], R @ Jw


def _true_cameras_and_markers(scenario: Scenario, q: np.ndarray):
    """The true (T_world_cam, intrinsics) of the left and right cameras, and the markers'
    world positions with their point Jacobians at ``q`` (:func:`_markers_world`)."""
    opts = options_of(scenario)
    robot = get_robot(scenario.robot.name)
    geo = marker_geometry(scenario, robot)
    cams = camera_truth(scenario)
    markers = _markers_world(scenario, np.asarray(q, dtype=float), robot, geo)
    return cams[opts.left_camera], cams[opts.right_camera], markers


def true_features(scenario: Scenario, q: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """True u (6,) of eq. 1 at joint positions ``q`` (n,) rad, px, and the full pixels of
    the markers ``{"head_L", "wrist_L", "head_R", "wrist_R"}`` (2,) each (projections of the
    marker centres with the true cameras)."""
    (TL, cL), (TR, cR), (ph, _, pw, _) = _true_cameras_and_markers(scenario, q)
    u = project_stereo_features(ph, pw, TL, cL, TR, cR)

    def proj(T, c, p):
        return c.project(T[:3, :3].T @ (p - T[:3, 3]))

    full = {"head_L": proj(TL, cL, ph), "wrist_L": proj(TL, cL, pw), "head_R": proj(TR, cR, ph), "wrist_R": proj(TR, cR, pw)}
    return u, full


def true_feature_jacobian(scenario: Scenario, q: np.ndarray) -> np.ndarray:
    """The true J = du/dtheta (6, n) px/rad at ``q`` (Case 1's Jacobian, eq. 3)."""
    (TL, cL), (TR, cR), (ph, Jh, pw, Jw) = _true_cameras_and_markers(scenario, q)
    return stereo_feature_jacobian(ph, Jh, pw, Jw, TL, cL, TR, cR)


def jacobian_relative_error(J_est: np.ndarray, J_true: np.ndarray) -> float:
    """``|J_est - J_true|_F / |J_true|_F`` (the relative Frobenius error of a Jacobian estimate)."""
    J_est, J_true = np.asarray(J_est, dtype=float), np.asarray(J_true, dtype=float)
    if J_est.shape != J_true.shape:
        raise ValueError(f"jacobian_relative_error: shapes differ, {J_est.shape} vs {J_true.shape}")
    return float(np.linalg.norm(J_est - J_true) / np.linalg.norm(J_true))


# ------------------------------------------------------------------------------- the task


class StereoCatchTask(CatchTask):
    """A :class:`CatchTask` whose throw starts ``launch_delay_s`` into the episode.

    Before the launch the ball is held at rest at ``launch + hold_offset_m`` (out of view);
    at ``t = launch_delay_s`` it is put at the launch point with the launch velocity, so the
    flight is the same discrete flight as in ``standard`` shifted by the delay (the nominal
    arrival is at ``launch_delay_s + flight_time_s``). Scoring is CatchTask's, counted from
    the launch on. If the skill reports a Jacobian estimate (``skill_report["jacobian"]`` with
    ``"after_excitation"``: ``{"J": (6, n), "q": (n,)}``), its relative Frobenius error against the
    true J at that q is added to the metrics.
    """

    def __init__(self, throw: Throw, scenario: Scenario, episode: EpisodeConfig | None = None, record_truth: bool = True) -> None:
        super().__init__(throw, episode, record_truth)
        self.scenario = scenario
        self.options = options_of(scenario)
        self.launch_delay_s = self.options.launch_delay_s
        self.duration_s = self.launch_delay_s + throw.flight_time_s + self.episode.tail_s
        self.hold_position_m = np.asarray(throw.launch_position_m) + np.asarray(self.options.hold_offset_m)

    def reset(self, world: World, rng: np.random.Generator) -> None:
        super().reset(world, rng)
        self.launched = False
        if self.launch_delay_s > 0:
            world.set_ball_state(self.hold_position_m, np.zeros(3))
        else:
            self.launched = True

    def after_step(self, world: World) -> bool:
        if not self.launched:
            if world.time < self.launch_delay_s - 0.5 * world.dt:
                world.set_ball_state(self.hold_position_m, np.zeros(3))
                return False
            # the physics step that ends at t = launch_delay_s: the ball leaves from here, as
            # it leaves at t = 0 in CatchTask
            world.set_ball_state(self.throw.launch_position_m, self.throw.launch_velocity_mps)
            self.launched = True
            return False
        return super().after_step(world)

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome:
        out = super().outcome(world, skill_report)
        metrics = dict(out.metrics)
        jac = skill_report.get(ReportKey.JACOBIAN) if isinstance(skill_report, dict) else None
        if isinstance(jac, dict) and isinstance(jac.get("after_excitation"), dict):
            ae = jac["after_excitation"]
            J_true = true_feature_jacobian(self.scenario, np.asarray(ae["q"], dtype=float))
            metrics["jacobian_error_after_excitation"] = jacobian_relative_error(np.asarray(ae["J"], dtype=float), J_true)
        return TaskOutcome(success=out.success, kind=out.kind, detail=out.detail, metrics=metrics)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": "stereo-catch", **self.throw.as_dict(), "launch_delay_s": self.launch_delay_s}


class StereoCatchKind(TaskKind):
    """Task kind ``stereo-catch`` (see module doc); ``[task_options]`` is :class:`StereoTaskOptions`."""

    name = "stereo-catch"
    description = "catching seen by two fixed, uncalibrated cameras (papers/002)"
    options_type = StereoTaskOptions

    def options(self, scenario: Scenario) -> StereoTaskOptions:
        return options_of(scenario)

    def sample(self, scenario: Scenario, rng: np.random.Generator) -> StereoCatchTask:
        """A throw of the scenario's distribution, launched after the delay."""
        return StereoCatchTask(sample_throw(scenario, rng), scenario, scenario.episode)

    def scene_hooks(self, scenario: Scenario) -> list:
        """The head and wrist markers: visual-only spheres (no contact, no mass).

        The *head* marker is a red sphere centred on the cup's opening (``head_offset_m`` = 0 along
        the cup axis) and larger than the cup's outer radius (7.5 cm against 6.7 cm): the cameras
        are behind the arm and see the cup from its side and back, so a smaller sphere there
        would be half hidden by the cup wall, and a sphere set beyond the rim (tried: 3.5-4.5 cm)
        puts the point the servo lays on the ball's path off the cup's axis by the offset times
        the sine of the angle between axis and path (15-25 deg while servoing: the median catch
        error went from 7 to 14 mm). The cup's body still hides the lowest rim of the sphere:
        its image centroid lies about 1.8 px (under 2 cm) from the projection of its centre at
        the ready pose, nearly constant. The ball passes through the sphere into the cup.
        The *wrist* marker (magenta) is on the forearm (``link4``, the body moved by the elbow
        joint), ``wrist_fraction`` of the way from the elbow to the wrist centre and lifted
        ``wrist_offset_m`` off the forearm's axis (seen from the left camera the forearm points
        away, and a marker on its axis is half hidden by the elbow: 0.25 px noise and a
        pose-dependent bias, which doubled the Jacobian estimate's error). Why link 4: eq. 5
        needs rank J = 6, i.e. the joints must be able to change the head-wrist distance. A wrist
        marker on link 7 (the cup's body) keeps that distance fixed, and one at the wrist centre
        or on links 5-6 on the axes of joints 5-6 also does when the head is on the axis of joint
        7 - rank 5 everywhere (tests/features/test_stereo_points.py, tests/tasks/test_stereo_catch.py).
        On the forearm it is changed by joints 5-7 through the Panda's wrist offsets: rank 6,
        with singular values of about 88, 60, 45, 19, 18 and 2.7 px/rad at the ready pose (the
        eps of eq. 6 matters). Colours: far in hue from the yellow-green ball, the blue cup and
        the grey arm.
        """
        opts = options_of(scenario)
        robot = get_robot(scenario.robot.name)
        geo = marker_geometry(scenario, robot)
        return [
            marker_sphere_hook(f"link{geo.head_link + 1}", geo.head_p_link, opts.head_radius_m, opts.head_rgba, "marker_head"),
            marker_sphere_hook(f"link{geo.wrist_link + 1}", geo.wrist_p_link, opts.wrist_radius_m, opts.wrist_rgba, "marker_wrist"),
        ]

    def skill_extras(self, scenario: Scenario, task: StereoCatchTask) -> dict[str, Any]:
        """What the stereo catchers are told (see module doc); ground truth only under keys that
        say it is Case 1's reference."""
        opts = options_of(scenario)
        cams = camera_truth(scenario)
        rough = {}
        for name, (_, K) in cams.items():
            s = opts.rough_focal_scale
            rough[name] = PinholeCamera(
                width=K.width, height=K.height, fx=K.fx * s, fy=K.fy * s, cx=(K.width - 1) / 2.0, cy=(K.height - 1) / 2.0
            )
        return {
            "stereo_cameras": {"left": opts.left_camera, "right": opts.right_camera},
            "colors_rgba": {"ball": tuple(scenario.ball.rgba), "head": tuple(opts.head_rgba), "wrist": tuple(opts.wrist_rgba)},
            "rough_intrinsics": rough,
            "true_cameras_for_case1_reference": {name: {"T_world_cam": T, "intrinsics": K} for name, (T, K) in cams.items()},
            "true_markers_for_case1_reference": marker_geometry(scenario).as_dict(),
        }
