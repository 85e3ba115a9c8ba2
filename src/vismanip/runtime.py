"""What skills and worlds exchange: frames, arm states, joint commands, the skill protocol.

A skill never reaches into the simulator. The runner (``vismanip.sim.runner``, or a hardware
adapter behind the same interface) calls :meth:`Skill.reset` once with a
:class:`SkillContext`, then :meth:`Skill.step` at the control rate with the current
:class:`ArmState` and the :class:`Frame` objects that *arrived* since the previous call, and
applies the returned :class:`JointCommand` through the arm's limits.

Ground truth (the real ball state) reaches a skill only through ``SkillContext.truth``, which
the runner fills only for skills whose class declares ``uses_truth = True`` (the oracle).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import (
    TYPE_CHECKING,
    Any,
    ClassVar,
    Literal,
    Protocol,
    runtime_checkable,
)

import numpy as np

from .camera.pinhole import PinholeCamera

if TYPE_CHECKING:  # pragma: no cover
    from .robot.spec import RobotSpec

__all__ = [
    "ArmState",
    "BallInfo",
    "BaseCommand",
    "BaseState",
    "CameraInfo",
    "Frame",
    "HandState",
    "JointCommand",
    "ReportKey",
    "Skill",
    "SkillContext",
    "StateHistory",
    "ToolInfo",
    "Truth",
    "User",
]


@dataclass(frozen=True)
class Frame:
    """One camera image, as the skill sees it.

    Attributes
    ----------
    camera_name : which camera took it (key of ``SkillContext.cameras``).
    index : running frame number of that camera (dropped frames leave gaps).
    t_capture_s : mid-exposure time, s.
    t_arrival_s : when the skill may use it (capture + latency), s.
    rgb : (H, W, 3) uint8, or None for a depth-only camera.
    depth_m : (H, W) float32 depth along the optical axis, m, NaN where invalid; or None.
    camera : intrinsics.
    T_world_cam : (4, 4) pose of the optical frame, known only for calibrated fixed cameras;
        None for eye-in-hand cameras (the skill uses forward kinematics and ``T_ee_cam``).
    """

    camera_name: str
    index: int
    t_capture_s: float
    t_arrival_s: float
    rgb: np.ndarray | None
    depth_m: np.ndarray | None
    camera: PinholeCamera
    T_world_cam: np.ndarray | None = None


@dataclass(frozen=True)
class HandState:
    """What a parallel-jaw hand measures: the jaw width (m), the grasp force per finger from its
    load cells (N), whether its optical barrier between the fingertips is interrupted, and
    whether it is in a force-controlled grasp (rather than a width move)."""

    width_m: float
    force_n: float
    beam_blocked: bool
    grasping: bool = False


@dataclass(frozen=True)
class BaseState:
    """What a floating base (a multirotor carrying the arm) measures of itself: its IMU and
    attitude filter. ``R_world_body`` (3, 3) is the attitude (world z up, heading included, as
    an attitude filter with a magnetometer gives it), ``omega_body`` (3,) the angular rate in
    the body frame, rad/s. The position is not measured (no GPS, no motion capture): a skill
    on a floating base sees the world through its cameras only."""

    R_world_body: np.ndarray
    omega_body: np.ndarray


@dataclass(frozen=True)
class ArmState:
    """Measured joint state at time ``t_s``: positions ``q`` (rad or m) and velocities ``qd``;
    ``hand`` is the hand's measurements where the arm carries one (None otherwise); ``base``
    what a floating base measures of itself (None for an arm on a fixed base)."""

    t_s: float
    q: np.ndarray
    qd: np.ndarray
    gripper: float | None = None
    hand: HandState | None = None
    base: BaseState | None = None


@dataclass(frozen=True)
class BaseCommand:
    """The references a floating base's autopilot takes (papers/000, "Aerial Visual
    Manipulation": the controlled part of the vehicle's motion). ``v_world`` (3,) is the
    vehicle's velocity, m/s, in the world-aligned frame (z up; the skill rotates its body-frame
    velocity with the measured attitude), ``yaw_rate`` (rad/s) its heading rate about the world
    z. Roll and pitch are the autopilot's: an underactuated vehicle tilts to accelerate."""

    v_world: np.ndarray
    yaw_rate: float = 0.0


@dataclass(frozen=True)
class JointCommand:
    """A command to the arm.

    ``qd`` alone: joint velocity command (rad/s). ``q`` alone: position set-point (rad), reached
    through the arm's limits. Both: ``q`` is the set-point and ``qd`` its velocity feed-forward
    (what an interpolating trajectory generator such as ruckig produces). ``gripper`` in [0, 1]
    is the opening (1 open). ``torque`` (N m) is a direct joint-torque command for
    torque-controlled skills (LQR); it bypasses the motion limits but not the torque limits.
    ``grip_force_n`` asks a force-controlled hand to grasp: close until its load cells measure
    this force per finger (N), then hold it (it overrides ``gripper``). ``base`` is the
    reference of a floating base's autopilot (:class:`BaseCommand`); None on a floating base
    means "hover where you are" (zero velocity).
    All None means "hold": decelerate to rest.
    """

    qd: np.ndarray | None = None
    q: np.ndarray | None = None
    gripper: float | None = None
    torque: np.ndarray | None = None
    grip_force_n: float | None = None
    base: BaseCommand | None = None

    @staticmethod
    def hold() -> JointCommand:
        return JointCommand()


@dataclass(frozen=True)
class CameraInfo:
    """What a skill is told about a camera beforehand.

    Attributes
    ----------
    name : camera name, as in :attr:`Frame.camera_name`.
    mount : "hand" (moves with the end effector), "world" (fixed), "link1" (turns with the
        arm's first joint: the panoramic camera of papers/001 Sec. II.A) or "vehicle" (fixed
        to a floating base's body: the onboard camera of an aerial manipulator).
    camera : intrinsics as the skill believes them (may be rough for uncalibrated setups).
    rate_hz : nominal frame rate, Hz.
    T_ee_cam : (4, 4) pose of the optical frame in the end-effector frame (hand cameras, from
        hand-eye calibration); None otherwise.
    T_world_cam : (4, 4) pose of a fixed camera if calibrated; None if unknown.
    panorama : for a panoramic camera, its :class:`vismanip.camera.panorama.PanoramaModel`
        (pixel <-> azimuth and elevation in its rig frame ``pano``, z up); ``camera`` then only
        carries the panorama's size. None otherwise.
    T_link1_cam : (4, 4) pose of a link1-mounted camera's frame (``pano`` for a panorama) in the
        arm's first link frame (from calibration; world pose = ``T_world_base @
        link_frames(robot, q)[0] @ T_link1_cam``); None otherwise.
    T_body_cam : (4, 4) pose of a vehicle-mounted camera's optical frame in the vehicle's body
        frame (from calibration); None otherwise.
    """

    name: str
    mount: Literal["hand", "world", "link1", "vehicle"]
    camera: PinholeCamera
    rate_hz: float
    T_ee_cam: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None
    panorama: Any = None
    T_link1_cam: np.ndarray | None = None
    T_body_cam: np.ndarray | None = None


@dataclass(frozen=True)
class BallInfo:
    """The known properties of the ball: radius (m), mass (kg), drag constant k (1/m) of the
    model ``a = g - k |v| v`` (``k = rho Cd A / (2 m)``)."""

    radius_m: float
    mass_kg: float
    drag_k: float


@dataclass(frozen=True)
class ToolInfo:
    """The catcher or tool on the end effector.

    ``T_ee_tool`` is the frame at the centre of the cup's opening (rim plane) with +z along the
    cup axis pointing *out* of the opening; ``inner_radius_m`` and ``depth_m`` describe the
    cup's inner volume; ``radius_m`` is the tool's outer radius where it has one (the paddle's
    disc); ``kind`` names the tool ("cup", "paddle", "gripper").
    """

    kind: str
    T_ee_tool: np.ndarray
    inner_radius_m: float = 0.0
    depth_m: float = 0.0
    radius_m: float = 0.0


class User(Protocol):
    """The person who tells the robot what to grasp (the SAM system's one or two clicks, papers/001
    Sec. II, III-A). On a robot it is a GUI; in the lab a simulated user clicks on the target."""

    def click(self, frame: Frame, n: int = 1) -> np.ndarray | None:
        """``n`` clicked pixels (n, 2) (u, v) on ``frame`` (n = 1: a point on the object; n = 2:
        the opposite corners of a box around it), or None when the person sees nothing to click."""
        ...


class Truth(Protocol):
    """Ground truth, available only to the bench and to oracle skills."""

    def ball_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ball position (3,) and velocity (3,) in the world frame, m and m/s."""
        ...


@dataclass
class SkillContext:
    """Everything a skill is told before an episode starts.

    Attributes
    ----------
    robot : the arm's kinematic specification (joint chain, limits, tool frame).
    T_world_base : (4, 4) pose of the arm's base in the world.
    control_period_s : period at which :meth:`Skill.step` is called, s.
    cameras : camera name -> :class:`CameraInfo`.
    ball : the thrown object's known properties, or None.
    tool : the end-effector tool, or None.
    gravity : (3,) gravity in the world frame, m/s^2.
    rng : random generator for skills that need randomness (seeded by the campaign).
    truth : ground truth; set only for skills with ``uses_truth = True``.
    extras : scenario-specific information (documented by the scenario).
    user : the person who points at the object to grasp (tasks with a user), or None.
    """

    robot: RobotSpec
    T_world_base: np.ndarray
    control_period_s: float
    cameras: dict[str, CameraInfo] = field(default_factory=dict)
    ball: BallInfo | None = None
    tool: ToolInfo | None = None
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    truth: Truth | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    user: User | None = None


class ReportKey(StrEnum):
    """The keys of a skill's :meth:`Skill.report` that another layer reads (tasks, campaigns,
    commands), named once here. A StrEnum: each key is its own string, so the report stays a
    plain JSON dict and ``report[ReportKey.FAILURE_REASON] == report["failure_reason"]``."""

    FAILURE_REASON = "failure_reason"  # why the skill gave up (a physical miss then carries it)
    # grasping
    FIRST_STAGE_END_S = "first_stage_end_s"  # when the first stage (object into the hand view) ended, s
    # what a skill saw, to draw on its camera frames in videos: a list of {"camera", "t_capture_s",
    # "kind": "click" | "box" | "points" | "line" | "conic", "data": ...} (viz/overlays.py)
    OVERLAYS = "overlays"
    APPROACH_ERROR = "approach_error"  # [[t_s, |e| (m)], ...] of a servoed approach (the paper's Fig. 10)
    # catching
    PREDICTIONS = "predictions"  # catch-point predictions against time (tasks/catch_prediction.py)
    DETECTED = "detected"  # the detections the predictions used
    T_CATCH_S = "t_catch_s"  # the planned catch time, s
    USE_RADIUS = "use_radius"  # whether the estimator used the apparent radius
    SERVO_ERROR_NORM = "servo_error_norm"  # |e_s| over the tracking phase
    COMPUTE_PER_FRAME_MS_MEDIAN = "compute_per_frame_ms_median"  # the skill's own compute per frame
    T_SERVO_S = "t_servo_s"  # catch-stereo: when the servo started
    T_FREEZE_S = "t_freeze_s"  # catch-stereo: when the target was frozen
    T_SWITCH_MODEL1_S = "t_switch_model1_s"  # catch-stereo: when each trajectory switched to model 1
    HISTORY = "history"  # catch-stereo: the image-plane history for its plots
    JACOBIAN = "jacobian"  # catch-stereo: the estimated Jacobian, to score against the truth
    # interception
    FIRST_ESTIMATE = "first_estimate"  # the first velocity estimate (t_s, p, v)
    BLUR = "blur"  # the motion-blur measurement of the first frame
    FIRST_DETECTION_FRAME = "first_detection_frame"
    PLANS = "plans"
    T_MOTION_START_S = "t_motion_start_s"
    T_FIRST_DETECTION_S = "t_first_detection_s"
    T_DEADLINE_S = "t_deadline_s"
    # tossing
    PERCEPTION = "perception"  # the perception path the toss used
    PLANNER = "planner"  # and its planner
    PLAN = "plan"
    TRACKING = "tracking"
    CUP_ESTIMATE_WORLD = "cup_estimate_world"
    CUP_VISION_WORLD = "cup_vision_world"
    CUP_POSE_ESTIMATE_WORLD = "cup_pose_estimate_world"


@runtime_checkable
class Skill(Protocol):
    """A manipulation skill: images and joint states in, joint commands out.

    Class attributes: ``name`` (registry key), ``uses_truth`` (True only for oracles) and,
    optionally, ``uses_cameras`` (False lets the runner skip rendering for a skill that never
    looks at images). A skill may also expose ``finished`` (True once it has given up and only
    holds still): the runner then ends the episode early.
    """

    name: ClassVar[str]
    uses_truth: ClassVar[bool]

    def reset(self, context: SkillContext) -> None:
        """Prepare for a new episode."""
        ...

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        """One control cycle: ``frames`` are those that arrived since the last call."""
        ...

    def report(self) -> dict[str, Any]:
        """JSON-serialisable diagnostics of the finished episode (estimates, errors, ...)."""
        ...


class StateHistory:
    """Recent arm states, to look up the joint positions at a frame's capture time.

    An eye-in-hand camera's pose at capture is ``T_world_ee(q(t_capture)) @ T_ee_cam``; on a
    real robot, as here, the skill keeps the joint-state log and interpolates it.
    """

    def __init__(self, maxlen: int = 2000) -> None:
        self._t: deque[float] = deque(maxlen=maxlen)
        self._q: deque[np.ndarray] = deque(maxlen=maxlen)
        self._qd: deque[np.ndarray] = deque(maxlen=maxlen)

    def append(self, state: ArmState) -> None:
        if self._t and state.t_s <= self._t[-1]:
            return
        self._t.append(float(state.t_s))
        self._q.append(np.asarray(state.q, dtype=float).copy())
        self._qd.append(np.asarray(state.qd, dtype=float).copy())

    def __len__(self) -> int:
        return len(self._t)

    def q_at(self, t_s: float) -> np.ndarray:
        """Joint positions at ``t_s``, linearly interpolated (extrapolated with qd at the ends)."""
        if not self._t:
            raise ValueError("StateHistory.q_at: the history is empty")
        ts = np.fromiter(self._t, dtype=float)
        i = int(np.searchsorted(ts, t_s))
        if i <= 0:
            return self._q[0] + self._qd[0] * (t_s - ts[0])
        if i >= len(ts):
            return self._q[-1] + self._qd[-1] * (t_s - ts[-1])
        w = (t_s - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1.0 - w) * self._q[i - 1] + w * self._q[i]
