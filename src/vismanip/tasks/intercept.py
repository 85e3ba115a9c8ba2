"""Task kind "intercept": the thrown-cup interception of papers/004 (Haselirad's thesis).

Scenario ``kinect-intercept`` (``bench/scenarios/kinect-intercept.toml``) uses it. The
``[task_options]`` table is :class:`InterceptOptions`; the scene objects (the cup, the
backdrop, the working-volume site) are :mod:`vismanip.sim.thrown_cup`'s; an episode is an
:class:`InterceptTask` (scoring in its docstring).

Throws (:func:`sample_cup_throw`)
---------------------------------
The thesis' experiment (Ch. IV): "the cup is held out of the Kinect's view angle. Then it is
thrown within the working volume by an operator", 25 times, with the velocities of Table 7.
A throw is built in these steps (the details and the thesis' words are in each helper):

1. a reference state inside the working volume (shrunk by ``volume_margin_m``): a velocity
   with Table 7's spread or one of its rows (:func:`_draw_velocity`), kept when some of
   ``geometry_batches`` x ``batch`` random positions makes a valid throw with it (steps 2-6,
   :func:`_try_geometry`), else a new one is drawn;
2. the path through that state in the lab's own discrete flight, integrated backwards and
   forwards (:func:`_flight_paths`), so the simulated cup follows it to round-off;
3. the cup "enters the view" at the last time before the reference where it becomes
   *detectable*, and stays so for two frames (:func:`_sight_flags`, :func:`_entry_and_launch`);
4. the thesis' condition for an interception to be possible at all: the cup is inside the
   volume one reaction interval after the first frame that shows it
   (``require_inside_after_reaction``, :func:`_inside_after_reaction`) and the arm can be
   there by then (``require_reach_after_reaction``, :func:`_reach_after_reaction`). With these
   off a throw only has to cross the volume (the thesis' "operator error" cases included);
5. the launch, ``launch_lead_s`` before the entry, from out of sight, the cup undetectable
   until the entry, above the floor and clear of the arm until then (:func:`_screen_paths`,
   :func:`_clear_until_entry`). Before the launch (``pre_launch_s``) the cup is parked out of
   sight: the armed system sees the empty scene;
6. ``require_clear_of_resting_arm``: the whole flight keeps clear of the arm resting at its
   start posture (:func:`_clear_of_resting_arm`).

Candidates are drawn in batches and the first that passes is taken, so a throw is a
deterministic function of the trial's random generator. The accepted velocities are the
sampled ones *conditioned on the set-up admitting them*: a cup flying along y faster than the
volume is deep cannot be seen and still be in the volume 0.1 s later, whatever the operator
does. :func:`~vismanip.bench.intercept_study.throw_statistics` reports the accepted spread;
every throw records whether it met steps 4 and 6 (``feasible``, ``reachable``,
``clear_of_resting_arm``), also when they are not required.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from enum import unique
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import (
    check_interval,
    check_nonnegative,
    check_positive,
    check_range,
    check_vector,
    from_dict,
)
from ..errors import ConfigError
from ..planning.interception import time_to_reach
from ..robot.kinematics import fk, link_capsules
from ..robot.models import get_robot
from ..robot.models.crs_catalyst5 import WorkingVolume, crs_working_volume
from ..runtime import ReportKey
from ..sim.camera import capture_schedule, intrinsics_of
from ..sim.scene import PADDLE_RADIUS_M, PADDLE_THICKNESS_M, camera_mount_T
from ..sim.thrown_cup import (
    CUP_BODY,
    CUP_GEOM,
    ThrownCupConfig,
    backdrop_hook,
    cup_hook,
    volume_hook,
)
from ..sim.world import World
from ..spatial import inv_T
from ..vision.self_filter import distance_to_capsules
from .base import OutcomeKind, TaskKind, TaskOutcome

if TYPE_CHECKING:  # pragma: no cover
    from ..bench.scenario import Scenario

__all__ = [
    "TABLE7_VELOCITIES_MPS",
    "TABLE7_SUCCESS",
    "InterceptOptions",
    "options_of",
    "sample_cup_throw",
    "working_volume_of",
    "detection_camera",
    "table7_std",
    "random_quaternions",
    "CupThrow",
    "InterceptTask",
    "InterceptOutcome",
    "InterceptKind",
]

log = logging.getLogger(__name__)

# papers/004, Table 7: (v_x, v_y, v_z) in m/s of the 25 throws (world frame) and the result.
TABLE7_VELOCITIES_MPS = np.array([
    [-2.1, -1.5, 4.12], [3.5, 3.5, 3.1], [3.01, -4.5, 2.5], [-1.45, -2.5, 2.3], [3.5, 2.1, -1.5],
    [-4.13, -7.3, -2.24], [3.12, 3.8, 1.1], [3.1, 4.5, 1.7], [-3.2, -0.26, -2.7], [-1.6, 0.71, 1.8],
    [-1.1, 1.2, 1.38], [2.3, -4.1, 2.12], [0.7, 7.4, -3.88], [-0.4, -1.73, 4.48], [1.4, -4.64, 2.33],
    [-2.81, 0.78, 1.27], [1.91, -1.37, -3.38], [2.61, 2.21, 2.56], [-2.7, -1.27, 0.34], [2.47, -0.101, 2.18],
    [-4.34, 1.12, -2.62], [-2.78, -2.34, 1.25], [-1.3, 1.54, 2.62], [-3.35, 3.12, -2.91], [-0.7, 7.13, 3.41],
])
TABLE7_SUCCESS = np.array([1, 1, 0, 1, 1, 0, 1, 1, 1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0], dtype=bool)


def table7_std() -> tuple[float, float, float]:
    # RMS about zero (the thesis: the directions are symmetric)
    return tuple(float(x) for x in np.sqrt(np.mean(TABLE7_VELOCITIES_MPS**2, axis=0)))


@dataclass(frozen=True)
class InterceptOptions:
    """``[task_options]`` of an "intercept" scenario (see module doc).

    cup : the thrown cup (:class:`~vismanip.sim.thrown_cup.ThrownCupConfig`).
    reaction_s : the thesis' predefined interval t, s (0.1); also told to the skills.
    velocity_std_mps : (3,) standard deviation of each world velocity component, m/s
        (default: Table 7's RMS, about (2.6, 3.6, 2.6)).
    component_max_mps : largest |component|, m/s.
    speed_range_mps : accepted speeds, m/s.
    volume_margin_m : the cup's centre must be this far inside the box in the check, m.
    require_inside_after_reaction : the thesis' condition (module doc, step 4).
    require_reach_after_reaction : and the arm can be there by then (module doc, step 4).
    require_clear_of_resting_arm : the cup's whole flight (to ``after_target_s`` past the check
        window) keeps clear of the arm at its start posture (module doc, step 6).
    velocity_source : "normal" (independent normal components with ``velocity_std_mps``) or
        "table7" (one of the 25 measured velocities of Table 7 at random, exactly).
    geometry_batches : batches of candidate positions tried for one velocity before that
        velocity is rejected (module doc, step 1).
    launch_lead_s : time from launch to the entry into the camera's view, s (uniform).
    pre_launch_s : the episode's first part, with the cup parked out of sight (the armed
        system sees the empty scene: its depth background), s.
    window_extra_s : the check window is this much longer than a frame period (a first frame
        that shows the cup still cut by the image border is not used), s.
    arm_clearance_m : from launch to entry the cup stays this far (beyond its own size) from
        the arm at its start posture, m.
    detect_margin_px : image-border margin of the detectable region, px.
    detect_depth_margin_m : depth-range margin of the detectable region, m.
    spin_max_radps : the cup's angular speed at launch is uniform up to this, rad/s.
    tail_s : the episode ends this long after the cup leaves the volume, s.
    after_target_s : and at the latest this long after the check window's end, s.
    backdrop : add the clean backdrop behind the working volume.
    backdrop_y_m : its distance along world y, m (beyond the depth range: no return).
    batch : candidates per batch; max_batches : batches before giving up.
    """

    cup: ThrownCupConfig = field(default_factory=ThrownCupConfig)
    reaction_s: float = 0.1
    velocity_std_mps: tuple[float, float, float] = field(default_factory=table7_std)
    component_max_mps: float = 7.5
    speed_range_mps: tuple[float, float] = (2.0, 9.0)
    volume_margin_m: float = 0.02
    require_inside_after_reaction: bool = True
    require_reach_after_reaction: bool = True
    require_clear_of_resting_arm: bool = True
    velocity_source: Literal["normal", "table7"] = "normal"
    geometry_batches: int = 8
    launch_lead_s: tuple[float, float] = (0.04, 0.04 + 1.0 / 30.0)
    pre_launch_s: float = 0.1
    window_extra_s: float = 0.01
    arm_clearance_m: float = 0.02
    detect_margin_px: float = 4.0
    detect_depth_margin_m: float = 0.06
    spin_max_radps: float = 6.0
    tail_s: float = 0.05
    after_target_s: float = 0.15
    backdrop: bool = True
    backdrop_y_m: float = 3.6
    batch: int = 512
    max_batches: int = 4000

    def __post_init__(self) -> None:
        check_range("task_options.reaction_s", self.reaction_s, 0.01, 2.0)
        check_vector("task_options.velocity_std_mps", self.velocity_std_mps, 3)
        if any(s < 0 for s in self.velocity_std_mps):
            raise ConfigError(f"task_options.velocity_std_mps: expected values >= 0 m/s, got {list(self.velocity_std_mps)!r}")
        check_positive("task_options.component_max_mps", self.component_max_mps)
        check_interval("task_options.speed_range_mps", self.speed_range_mps, 0.0)
        check_nonnegative("task_options.volume_margin_m", self.volume_margin_m)
        check_interval("task_options.launch_lead_s", self.launch_lead_s, 0.0, 2.0)
        check_range("task_options.pre_launch_s", self.pre_launch_s, 0.0, 2.0)
        check_range("task_options.window_extra_s", self.window_extra_s, 0.0, 0.5)
        check_nonnegative("task_options.arm_clearance_m", self.arm_clearance_m)
        check_nonnegative("task_options.detect_margin_px", self.detect_margin_px)
        check_nonnegative("task_options.detect_depth_margin_m", self.detect_depth_margin_m)
        check_nonnegative("task_options.spin_max_radps", self.spin_max_radps)
        check_nonnegative("task_options.tail_s", self.tail_s)
        check_nonnegative("task_options.after_target_s", self.after_target_s)
        check_positive("task_options.backdrop_y_m", self.backdrop_y_m)
        if self.velocity_source not in ("normal", "table7"):
            raise ConfigError(f"task_options.velocity_source: expected 'normal' or 'table7', got {self.velocity_source!r}")
        if not isinstance(self.geometry_batches, int) or self.geometry_batches < 1:
            raise ConfigError(f"task_options.geometry_batches: expected an integer >= 1, got {self.geometry_batches!r}")
        if not isinstance(self.batch, int) or self.batch < 1 or not isinstance(self.max_batches, int) or self.max_batches < 1:
            raise ConfigError(f"task_options.batch / max_batches: expected integers >= 1, got {self.batch!r}, {self.max_batches!r}")


def options_of(scenario) -> InterceptOptions:
    """The scenario's :class:`InterceptOptions` (validated)."""
    try:
        return from_dict(InterceptOptions, dict(scenario.task_options), "task_options")
    except ConfigError as exc:
        raise ConfigError(f"scenario {scenario.name}: {exc}") from None


def working_volume_of(scenario) -> WorkingVolume:
    """The thesis' working volume of the scenario's arm (world frame: base at the world origin
    turned by the base yaw)."""
    robot = get_robot(scenario.robot.name)
    vol = crs_working_volume(robot)
    T = np.eye(4)
    c, s = math.cos(math.radians(scenario.robot.base_yaw_deg)), math.sin(math.radians(scenario.robot.base_yaw_deg))
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = scenario.robot.base_position_m
    if abs(scenario.robot.base_yaw_deg) > 1e-9:
        raise ConfigError("intercept: the working volume is an axis-aligned box; robot.base_yaw_deg must be 0")
    return WorkingVolume(center=(T @ np.append(vol.center, 1.0))[:3], size=vol.size)


def detection_camera(scenario):
    """The scenario's RGB-D camera config (the first world camera with depth)."""
    for cam in scenario.cameras:
        if cam.mount == "world" and cam.depth:
            return cam
    raise ConfigError(f"scenario {scenario.name}: the intercept task needs a world camera with depth = true")


# ---------------------------------------------------------------------------- scene
def _observer_hook(eye, target):
    def hook(spec) -> None:
        from ..spatial import T_CAM_MJCAM, R_to_quat_wxyz, look_at_R, make_T

        cam = spec.camera("observer")
        if cam is None:  # pragma: no cover - the lab always adds it
            return
        e = np.asarray(eye, dtype=float)
        T = make_T(look_at_R(e, np.asarray(target, dtype=float)), e) @ T_CAM_MJCAM
        cam.pos = T[:3, 3].tolist()
        cam.quat = R_to_quat_wxyz(T[:3, :3]).tolist()
        cam.fovy = 45.0

    return hook


# ---------------------------------------------------------------------------- what a trial is
@dataclass(frozen=True)
class CupThrow:
    """One throw of the cup: its state at launch (t = 0) and what the generator aimed at.

    launch_position_m, launch_velocity_mps : world frame, m and m/s.
    launch_time_s : when the cup is thrown (before it, it is parked out of sight: the system is
        armed and sees the empty scene, Ch. IV); the other times are counted from t = 0.
    launch_quat_wxyz : orientation of the cup at launch.
    launch_omega_radps : angular velocity, rad/s (world frame).
    t_entry_s : when the cup becomes detectable by the camera (in the image, in depth range).
    t_target_s : the time the generator used for its check that the cup is inside the
        working volume one reaction interval after the first frame (:func:`sample_cup_throw`).
    velocity_at_entry_mps : the cup's velocity at ``t_entry_s`` (the Table 7 quantity).
    feasible : whether the cup is inside the working volume one reaction interval after its
        first frame whatever the camera clock's phase (the thesis' condition for an
        interception to be possible; None: not checked).
    reachable : whether, besides, the arm (from rest at its start posture) can be at the cup's
        position by then (the rest of the thesis' condition; None: not checked).
    clear_of_resting_arm : whether the cup's flight keeps clear of the arm at its start posture
        (an arm that does not move would not touch it; None: not checked).
    table7_row : the row of the thesis' Table 7 whose velocity the throw has (0-based), or -1.
    """

    launch_position_m: tuple[float, float, float]
    launch_velocity_mps: tuple[float, float, float]
    launch_quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    launch_omega_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    launch_time_s: float = 0.0
    t_entry_s: float = float("nan")
    t_target_s: float = float("nan")
    velocity_at_entry_mps: tuple[float, float, float] = (float("nan"),) * 3
    feasible: bool | None = None
    reachable: bool | None = None
    clear_of_resting_arm: bool | None = None
    table7_row: int = -1

    def as_dict(self) -> dict[str, Any]:
        return {
            "launch_position_m": list(self.launch_position_m),
            "launch_velocity_mps": list(self.launch_velocity_mps),
            "launch_quat_wxyz": list(self.launch_quat_wxyz),
            "launch_omega_radps": list(self.launch_omega_radps),
            "launch_time_s": self.launch_time_s,
            "t_entry_s": self.t_entry_s,
            "t_target_s": self.t_target_s,
            "velocity_at_entry_mps": list(self.velocity_at_entry_mps),
            "feasible": self.feasible,
            "reachable": self.reachable,
            "clear_of_resting_arm": self.clear_of_resting_arm,
            "table7_row": self.table7_row,
        }


@unique
class InterceptOutcome(OutcomeKind):
    """What happened to the thrown cup (:meth:`InterceptTask.outcome`)."""

    INTERCEPTED = "intercepted"
    NEVER_ENTERED = "never entered the working volume"
    HIT_OUTSIDE = "hit outside the working volume"
    MISSED = "missed"
    SKILL_GAVE_UP = "the skill gave up"  # a miss with the skill's own reason: not detected, unreachable, ...


# ---------------------------------------------------------------------------- throws
def _step_forward(p: np.ndarray, v: np.ndarray, g: np.ndarray, k: float, dt: float):
    """One step of the lab's flight (semi-implicit Euler, drag at the step's start velocity)."""
    a = g - k * np.linalg.norm(v, axis=-1, keepdims=True) * v
    v1 = v + dt * a
    return p + dt * v1, v1


def _step_backward(p1: np.ndarray, v1: np.ndarray, g: np.ndarray, k: float, dt: float):
    """The exact inverse of :func:`_step_forward` (fixed point on v: ``v = v1 - dt a(v)``)."""
    p = p1 - dt * v1
    v = v1 - dt * g
    for _ in range(6):
        v = v1 - dt * (g - k * np.linalg.norm(v, axis=-1, keepdims=True) * v)
    return p, v


def _arm_capsules(scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arm at its start posture as capsules: segment ends (K, 3), (K, 3) and radii (K,),
    world frame, m (the pedestal, each link from its joint to the next, the paddle)."""
    robot = get_robot(scenario.robot.name)
    q = robot.q_home if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float)
    T_wb = np.eye(4)
    T_wb[:3, 3] = scenario.robot.base_position_m
    T_we = T_wb @ fk(robot, q)
    caps = [(T_wb[:3, 3], T_wb[:3, 3] + [0, 0, robot.base_height], robot.base_radius)]
    caps += link_capsules(robot, q, T_wb)
    # the paddle: its disc along the tool axis, its thickness and 1 mm
    caps.append((T_we[:3, 3], T_we[:3, 3] + T_we[:3, 2] * (PADDLE_THICKNESS_M + 0.001), PADDLE_RADIUS_M))
    a, b, r = zip(*caps)
    return np.array(a), np.array(b), np.array(r)


def _near_capsules(P: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(N, T) whether points P (N, T, 3) are within r of any segment a-b (m)."""
    return distance_to_capsules(P.reshape(-1, 3), list(zip(a, b, r))).reshape(P.shape[:2]) < 0.0


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class _Sight:
    """What the detection camera sees of the cup (steps 3 and 5): the camera, its world ->
    camera transform, the cup's least / largest half extent (m) and the detectable depths (the
    Kinect's range shrunk by ``detect_depth_margin_m``, m)."""

    cam: PinholeCamera
    cam_cfg: Any
    R_cw: np.ndarray
    t_cw: np.ndarray
    r_min: float
    r_max: float
    z_lo: float
    z_hi: float


@dataclass(frozen=True, eq=False)
class _CameraClock:
    """The camera's clock (sim/camera.py) for step 4's deadline: the physics step of each
    capture's depth image and the step at which each frame arrives (its latency on), the launch
    step, and the reaction interval and ``window_extra_s`` in steps."""

    s_launch: int
    n_frames: int
    depth_steps: np.ndarray
    arrival_steps: np.ndarray
    i_react: int
    i_extra: int


@dataclass(frozen=True, eq=False)
class _ThrowSetup:
    """The per-scenario constants of :func:`sample_cup_throw`.

    opt : the options; dt, g, k, L : the physics step (s), gravity (m/s^2), the cup's drag
    factor (1/m) and the camera's latency (s). lo_box, hi_box : the working volume shrunk by
    ``volume_margin_m`` (m). std : step 1's velocity standard deviations (m/s).
    i_win0, i_win1, i_two : steps from the entry to the start / end of the check window and to
    two frames seen. n_back, n_fwd : a candidate's path runs ``n_back`` steps before the
    reference state (index ``n_back``) and ``n_fwd`` after it; tt : its times from the
    reference (s). n_tail : step 6's flight past the path's end, steps. seg_a, seg_b, seg_r,
    clear_m : the arm at its start posture as capsules and the cup's clearance from them (m);
    robot, q_start : the arm and that posture (step 4's reach).
    """

    opt: InterceptOptions
    dt: float
    g: np.ndarray
    k: float
    L: float
    lo_box: np.ndarray
    hi_box: np.ndarray
    std: np.ndarray
    i_win0: int
    i_win1: int
    i_two: int
    n_back: int
    n_fwd: int
    tt: np.ndarray
    n_tail: int
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_r: np.ndarray
    clear_m: float
    robot: Any
    q_start: np.ndarray
    sight: _Sight
    clock: _CameraClock


def _throw_setup(scenario, opt: InterceptOptions) -> _ThrowSetup:
    """The scenario's :class:`_ThrowSetup` (ConfigError on options that admit no throw)."""
    vol = working_volume_of(scenario)
    cam_cfg = detection_camera(scenario)
    cam: PinholeCamera = intrinsics_of(cam_cfg)
    T_cam_world = inv_T(camera_mount_T(cam_cfg))
    dt = scenario.physics.timestep_s
    L = cam_cfg.latency_s
    frame = 1.0 / cam_cfg.rate_hz
    r_max = 0.5 * math.hypot(opt.cup.height_m, 2 * opt.cup.top_radius_m)  # half the largest extent
    sight = _Sight(
        cam=cam,
        cam_cfg=cam_cfg,
        R_cw=T_cam_world[:3, :3],
        t_cw=T_cam_world[:3, 3],
        r_min=opt.cup.bottom_radius_m,  # the least half extent (the bottom, end-on)
        r_max=r_max,
        z_lo=cam_cfg.depth_range_m[0] + opt.detect_depth_margin_m,
        z_hi=cam_cfg.depth_range_m[1] - opt.detect_depth_margin_m,
    )
    lo_box = vol.lower + opt.volume_margin_m
    hi_box = vol.upper - opt.volume_margin_m
    if np.any(lo_box >= hi_box):
        raise ConfigError(f"task_options.volume_margin_m: {opt.volume_margin_m} m leaves nothing of the working volume")
    i_win0 = int(round((L + opt.reaction_s) / dt))  # entry -> start of the check window, steps
    i_win1 = int(round((L + opt.reaction_s + frame + opt.window_extra_s) / dt))  # entry -> its end
    i_lead_max = int(math.ceil(opt.launch_lead_s[1] / dt))
    # the reference state lies in the check window of its entry: the entry is i_win0..i_win1
    # steps before it; the path is kept from the earliest launch to the window's latest end
    n_back = i_win1 + i_lead_max + 2
    n_fwd = i_win1 - i_win0 + 2
    seg_a, seg_b, seg_r = _arm_capsules(scenario)
    robot = get_robot(scenario.robot.name)
    if opt.require_reach_after_reaction and not opt.require_inside_after_reaction:
        raise ConfigError("task_options.require_reach_after_reaction needs require_inside_after_reaction = true")
    # the camera's clock: the launch is at step ``s_launch``
    n_frames = int(math.ceil((opt.pre_launch_s + opt.launch_lead_s[1] + 2 * frame) * cam_cfg.rate_hz)) + 2
    sched = [capture_schedule(cam_cfg, dt, kk) for kk in range(n_frames)]
    clock = _CameraClock(
        s_launch=int(round(opt.pre_launch_s / dt)),
        n_frames=n_frames,
        depth_steps=np.array([sc[2] for sc in sched]),
        arrival_steps=np.array([int(round((sc[0] + L) / dt)) for sc in sched]),
        i_react=int(round(opt.reaction_s / dt)),
        i_extra=int(round(opt.window_extra_s / dt)),
    )
    return _ThrowSetup(
        opt=opt, dt=dt, g=np.asarray(scenario.physics.gravity, dtype=float), k=opt.cup.drag_k, L=L,
        lo_box=lo_box, hi_box=hi_box, std=np.asarray(opt.velocity_std_mps, dtype=float),
        i_win0=i_win0, i_win1=i_win1, i_two=int(math.ceil((2 * frame + cam_cfg.exposure_s) / dt)),
        n_back=n_back, n_fwd=n_fwd, tt=(np.arange(n_back + n_fwd + 1) - n_back) * dt,
        n_tail=int(round(opt.after_target_s / dt)),
        seg_a=seg_a, seg_b=seg_b, seg_r=seg_r, clear_m=r_max + opt.arm_clearance_m,
        robot=robot, q_start=robot.q_home if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float),
        sight=sight, clock=clock,
    )


def _csum(a: np.ndarray) -> np.ndarray:
    """(N, T + 1) running counts of the flags a (N, T), from 0: the flags in [i, j) number
    ``c[:, j] - c[:, i]``."""
    return np.concatenate([np.zeros((a.shape[0], 1), int), np.cumsum(a, axis=1)], axis=1)


def _draw_velocity(s: _ThrowSetup, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """Step 1's velocity (m/s) and the Table 7 row it is (-1 for ``velocity_source = "normal"``):
    independent normal components with the standard deviations of Table 7's columns (zero
    mean: the thesis finds the directions symmetric), redrawn until each is within
    ``component_max_mps`` and the speed in ``speed_range_mps``; ``velocity_source = "table7"``:
    one of Table 7's 25 velocities at random instead."""
    opt = s.opt
    row = -1
    while True:
        if opt.velocity_source == "table7":
            row = int(rng.integers(len(TABLE7_VELOCITIES_MPS)))
            # Table 7 lists what the system measured when it saw the cup; the reference state
            # lies about one latency + reaction interval later, so gravity has acted on it
            # (drag ignored in this shift: a few cm/s)
            v_one = TABLE7_VELOCITIES_MPS[row].astype(float) + s.g * (s.L + opt.reaction_s)
            return v_one, row
        v_one = rng.normal(size=3) * s.std
        sp = float(np.linalg.norm(v_one))
        if np.max(np.abs(v_one)) <= opt.component_max_mps and opt.speed_range_mps[0] <= sp <= opt.speed_range_mps[1]:
            return v_one, row


def _drag_free_paths(s: _ThrowSetup, p_ref: np.ndarray, v_one: np.ndarray) -> np.ndarray:
    """Step 2 for screening: the drag-free parabolas (N, T, 3) through the reference states
    (p_ref (N, 3), v_one), in closed form for all candidates and steps at once."""
    tt, g = s.tt, s.g
    return p_ref[:, None, :] + v_one[None, None, :] * tt[None, :, None] + 0.5 * g[None, None, :] * (tt * tt)[None, :, None]


def _flight_paths(s: _ThrowSetup, p_sub: np.ndarray, v_one: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 2: positions and velocities (M, T, 3) of the lab's own discrete flight (gravity and
    the cup's air drag: the semi-implicit Euler step MuJoCo makes for a free body with an
    applied force, :func:`_step_forward`) through the reference states (p_sub (M, 3), v_one) at
    path index ``n_back``, integrated backwards with its exact inverse (:func:`_step_backward`)
    and forwards, so that the simulated cup follows it to round-off."""
    M = p_sub.shape[0]
    P = np.empty((M, s.n_back + s.n_fwd + 1, 3))
    V = np.empty_like(P)
    P[:, s.n_back], V[:, s.n_back] = p_sub, v_one
    p, v = p_sub, np.repeat(v_one[None, :], M, axis=0)
    for i in range(s.n_back - 1, -1, -1):
        p, v = _step_backward(p, v, s.g, s.k, s.dt)
        P[:, i], V[:, i] = p, v
    p, v = p_sub, np.repeat(v_one[None, :], M, axis=0)
    for i in range(s.n_back + 1, s.n_back + s.n_fwd + 1):
        p, v = _step_forward(p, v, s.g, s.k, s.dt)
        P[:, i], V[:, i] = p, v
    return P, V


def _sight_flags(sight: _Sight, P: np.ndarray, margin_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, T) flags of the positions P (N, T, 3): *detectable* (step 3: the cup's centre inside
    the image by ``margin_px`` plus its own image radius, its depth inside the detectable
    range) and *out of sight* (step 5, "held out of the Kinect's view angle": the whole cup
    outside the image, or wholly nearer or farther than the depth range, no depth return)."""
    cam, cfg, r_min, r_max = sight.cam, sight.cam_cfg, sight.r_min, sight.r_max
    pc = P @ sight.R_cw.T + sight.t_cw
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = cam.fx * pc[..., 0] / z + cam.cx
        w = cam.fy * pc[..., 1] / z + cam.cy
        r_px = cam.fx * r_min / z + margin_px
        R_px = cam.fx * r_max / z + 1.0
    det = (z >= sight.z_lo) & (z <= sight.z_hi) & (u >= r_px) & (u <= cam.width - 1 - r_px) & (w >= r_px) & (w <= cam.height - 1 - r_px)
    out_img = (z <= 0.05) | (u < -R_px) | (u > cam.width - 1 + R_px) | (w < -R_px) | (w > cam.height - 1 + R_px)
    hidden = out_img | (z + r_max < cfg.depth_range_m[0]) | (z - r_max > cfg.depth_range_m[1])
    return det, hidden


def _entry_and_launch(s: _ThrowSetup, det: np.ndarray, lead: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 3's entry, the last rise of the detectable flags det (N, T) at or before the
    reference, and step 5's launch, ``lead`` (N,) s before it: their path indices and whether
    the entry exists, puts the reference in its check window and the launch on the path."""
    rise = np.zeros_like(det)
    rise[:, 1:] = det[:, 1:] & ~det[:, :-1]
    rr = rise[:, : s.n_back + 1][:, ::-1]
    has = rr.any(axis=1)
    ie = s.n_back - np.argmax(rr, axis=1)
    il = ie - np.round(lead / s.dt).astype(int)
    ok = has & (ie >= s.n_back - s.i_win1) & (ie <= s.n_back - s.i_win0) & (il >= 0)
    return ie, il, ok


def _deadline_window(s: _ThrowSetup, ie: np.ndarray, il: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 4's check: path indices [d0, d1) from the deadline of the first frame whose depth
    image shows the cup (entry at path index ``ie``, launch at ``il``; the camera's own clock:
    the launch is at ``pre_launch_s``, the frames at their scheduled times) - its arrival plus
    the reaction interval - for ``window_extra_s``."""
    ck = s.clock
    abs_entry = ck.s_launch + ie - il
    kstar = np.clip(np.searchsorted(ck.depth_steps, abs_entry, side="left"), 0, ck.n_frames - 1)
    d0 = il + ck.arrival_steps[kstar] + ck.i_react - ck.s_launch
    return d0, d0 + ck.i_extra + 1


def _inside_after_reaction(s: _ThrowSetup, ci: np.ndarray, ie: np.ndarray, il: np.ndarray) -> np.ndarray:
    """Step 4, the thesis' condition for an interception to be possible at all ("the object is
    inside the determined working volume ... after the predefined time interval", Ch. IV): (N,)
    whether the cup is inside the volume (by the margin) over :func:`_deadline_window`, from
    the running counts ci (N, T + 1) of its inside flags (the throw's ``feasible``)."""
    T = ci.shape[1] - 1
    rows = np.arange(ci.shape[0])
    d0, d1 = _deadline_window(s, ie, il)
    return (d0 >= 0) & (d1 <= T) & (ci[rows, np.clip(d1, 0, T)] - ci[rows, np.clip(d0, 0, T)] == d1 - d0)


def _clear_until_entry(s: _ThrowSetup, P: np.ndarray, ok: np.ndarray, ie_c: np.ndarray, il_c: np.ndarray) -> None:
    """Step 5: clears ``ok`` (N,) in place for the candidates (checked last: only those still in)
    whose path P (N, T, 3) comes near the arm at its start posture (where it is until the first
    frame) from the launch ``il_c`` to the entry ``ie_c``."""
    idx = np.nonzero(ok)[0]
    if idx.size:
        near = _near_capsules(P[idx], s.seg_a, s.seg_b, s.seg_r + s.clear_m)
        cn = _csum(near)
        j = np.arange(idx.size)
        ok[idx] &= cn[j, ie_c[idx]] - cn[j, il_c[idx]] == 0


def _screen_paths(s: _ThrowSetup, P: np.ndarray, lead: np.ndarray):
    """Steps 3-5 on paths P (N, T, 3) (index ``n_back``: the reference state) with launch leads
    ``lead`` (N,), s: which pass, their entry and launch path indices, step 4's flag."""
    N = P.shape[0]
    rows = np.arange(N)
    det, hidden = _sight_flags(s.sight, P, s.opt.detect_margin_px)
    inside = np.all((P >= s.lo_box) & (P <= s.hi_box), axis=-1)
    low = P[..., 2] < 0.1
    cd, ci, cl = _csum(det), _csum(inside), _csum(low)
    T = P.shape[1]
    ie, il, ok = _entry_and_launch(s, det, lead)
    ie_c = np.clip(ie, 0, T - 1)
    il_c = np.clip(il, 0, T - 1)
    two = np.clip(ie + s.i_two + 1, 0, T)
    ok &= (ie + s.i_two + 1 <= T) & (cd[rows, two] - cd[rows, ie_c] == two - ie_c)  # step 3: seen for two frames
    ok &= cd[rows, ie_c] - cd[rows, il_c] == 0  # step 5: not detectable before the entry
    ok &= hidden[rows, il_c]  # step 5: launched from out of sight
    w1 = np.clip(ie + s.i_win1 + 1, 0, T)
    ok &= cl[rows, w1] - cl[rows, il_c] == 0  # step 5: above the floor
    feasible = _inside_after_reaction(s, ci, ie, il)  # step 4, kept per candidate
    if s.opt.require_inside_after_reaction:
        ok &= feasible
    else:
        ok &= ci[:, -1] - ci[rows, ie_c] > 0  # the volume crossed after the entry
    _clear_until_entry(s, P, ok, ie_c, il_c)
    return ok, ie, il, feasible


def _reach_after_reaction(s: _ThrowSetup, path: np.ndarray, d0: int, feasible: bool) -> bool:
    """The rest of step 4's condition: "there is only one way to surely say that the
    interception will happen and that is when the object is inside the determined working
    volume and the boundary limits of the end-effector after the predefined time interval"
    (Ch. IV). The thesis draws those boundaries as the box ``a t^2 / 2`` of Table 6's
    accelerations (:func:`~vismanip.planning.interception.reachable_volume`); here they are the
    lab arm's own: from rest at its start posture (where it is until the first frame arrives),
    the time-optimal joint profiles to the analytic IK's solution for the cup's position at the
    deadline (path index ``d0``) take at most the reaction interval
    (:func:`~vismanip.planning.interception.time_to_reach`).
    Only for a ``feasible`` candidate (else False)."""
    t_reach = time_to_reach(s.robot, s.q_start, None, path[min(d0, path.shape[0] - 1)])[0] if feasible else math.inf
    return feasible and t_reach <= s.opt.reaction_s


def _clear_of_resting_arm(s: _ThrowSetup, path: np.ndarray, vel: np.ndarray, il: int) -> bool:
    """Step 6: whether the cup's whole flight from the launch (path index ``il`` of path, vel
    (T, 3)), continued ``after_target_s`` past the path's end, keeps clear (its size plus
    ``arm_clearance_m``) of the arm resting at its start posture. A throw that the paddle at
    home meets anyway tests nothing: without this condition an arm that never moves
    "intercepts" about half of the throws (the ``hold`` skill: 105/200), because the points
    the arm can reach in 0.1 s lie around the paddle's rest position."""
    p, v = path[-1:], vel[-1:]
    tail = []
    for _ in range(s.n_tail):
        p, v = _step_forward(p, v, s.g, s.k, s.dt)
        tail.append(p[0])
    flight = np.concatenate([path[il:], np.array(tail)])[None]
    return not _near_capsules(flight, s.seg_a, s.seg_b, s.seg_r + s.clear_m).any()


@dataclass(frozen=True, eq=False)
class _Candidate:
    """The valid throw one batch found: its path and velocities (T, 3), path indices of the
    entry, the launch and step 4's deadline, and the flags of steps 4 and 6."""

    path: np.ndarray
    vel: np.ndarray
    ie: int
    il: int
    d0: int
    feasible: bool
    reachable: bool
    clear: bool


def _try_geometry(s: _ThrowSetup, rng: np.random.Generator, v_one: np.ndarray) -> _Candidate | None:
    """One batch of step 1's reference positions (uniform in the shrunk volume) with step 5's
    launch leads (uniform in ``launch_lead_s``: a random phase of the camera clock) for the
    velocity ``v_one``: the first valid throw, or None. The drag-free parabolas screen all
    candidates at once; those that pass are integrated exactly and checked again."""
    opt = s.opt
    N = opt.batch
    p_ref = s.lo_box + rng.random((N, 3)) * (s.hi_box - s.lo_box)
    lead = rng.uniform(*opt.launch_lead_s, size=N)
    cand = np.nonzero(_screen_paths(s, _drag_free_paths(s, p_ref, v_one), lead)[0])[0]
    if cand.size == 0:
        return None
    P, V = _flight_paths(s, p_ref[cand], v_one)
    ok, ie, il, feasible = _screen_paths(s, P, lead[cand])
    good = np.nonzero(ok)[0]
    d0s = _deadline_window(s, ie, il)[0]
    for c in good[:64]:
        c = int(c)
        d0 = int(d0s[c])
        reachable = _reach_after_reaction(s, P[c], d0, bool(feasible[c]))
        if opt.require_reach_after_reaction and not reachable:
            continue
        clear = _clear_of_resting_arm(s, P[c], V[c], int(il[c]))
        if opt.require_clear_of_resting_arm and not clear:
            continue
        return _Candidate(path=P[c], vel=V[c], ie=int(ie[c]), il=int(il[c]), d0=d0, feasible=bool(feasible[c]), reachable=reachable, clear=clear)
    return None


def _build_throw(s: _ThrowSetup, rng: np.random.Generator, found: _Candidate, row: int) -> tuple[CupThrow, list[float]]:
    """The :class:`CupThrow` of a valid candidate (a random orientation and spin drawn for it; the
    launch on a physics step ``pre_launch_s`` in) and its check window (s)."""
    quat = random_quaternions(rng, 1)[0]
    axis = rng.normal(size=3)
    omega = axis / np.linalg.norm(axis) * rng.uniform(0.0, s.opt.spin_max_radps)
    dt, ie_, il_, d0 = s.dt, found.ie, found.il, found.d0
    t_entry = (ie_ - il_) * dt
    t0 = round(s.opt.pre_launch_s / dt) * dt  # launch on a physics step
    throw = CupThrow(
        launch_position_m=tuple(float(x) for x in found.path[il_]),
        launch_velocity_mps=tuple(float(x) for x in found.vel[il_]),
        launch_quat_wxyz=tuple(float(x) for x in quat),
        launch_omega_radps=tuple(float(x) for x in omega),
        launch_time_s=float(t0),
        t_entry_s=float(t0 + t_entry),
        t_target_s=float(t0 + (d0 - il_) * dt),
        velocity_at_entry_mps=tuple(float(x) for x in found.vel[ie_]),
        feasible=found.feasible,
        reachable=found.reachable,
        clear_of_resting_arm=found.clear,
        table7_row=row,
    )
    return throw, [t0 + (d0 - il_) * dt, t0 + (d0 - il_ + s.clock.i_extra) * dt]


def sample_cup_throw(scenario, rng: np.random.Generator, options: InterceptOptions | None = None) -> tuple[CupThrow, dict[str, Any]]:
    """A throw of the scenario (module doc, steps 1-6). Returns the throw and the generator's
    diagnostics (candidates tried, velocities rejected, the check window)."""
    opt = options or options_of(scenario)
    s = _throw_setup(scenario, opt)
    tried = 0
    batches = 0
    velocities_rejected = 0
    while batches < opt.max_batches:
        # one velocity, then up to ``geometry_batches`` batches of positions for it: a velocity
        # is rejected only when none of them makes it a valid throw, so the accepted velocities
        # follow the sampled spread wherever the set-up allows them at all (rather than in
        # proportion to how many geometries do, which favours the easy, slow throws)
        v_one, row = _draw_velocity(s, rng)
        found = None
        for _ in range(opt.geometry_batches):
            if batches >= opt.max_batches:
                break
            batches += 1
            found = _try_geometry(s, rng, v_one)
            tried += opt.batch
            if found is not None:
                break
        if found is None:
            velocities_rejected += 1
            continue
        throw, window_s = _build_throw(s, rng, found, row)
        info = {"candidates_tried": tried, "velocities_rejected": velocities_rejected, "window_s": window_s}
        return throw, info
    raise RuntimeError(
        f"sample_cup_throw: no throw met the conditions in {tried} candidates ({velocities_rejected} velocities "
        "rejected); loosen task_options (velocity_std_mps, volume_margin_m, require_reach_after_reaction, "
        "require_inside_after_reaction)"
    )


# ---------------------------------------------------------------------------- the episode
class InterceptTask:
    """Throw the cup; success when the paddle touches it inside the working volume.

    Every physics step the task applies the cup's air drag ``F = -1/2 rho Cd A |v| v`` (the lab
    applies drag only to its ball), reads MuJoCo's contacts and scores (:class:`InterceptOutcome`):

    - success ("intercepted"): a contact between the paddle geom and the cup while the cup's
      centre is inside the working volume (Ch. III-IV: "the robot's working volume ... the
      end-effector is at the centre of this volume");
    - "hit outside the working volume": the paddle touched the cup, but only outside the box
      (before it entered, knocking it away, or after it left);
    - "never entered the working volume": the cup's centre was never inside the box and the
      paddle never touched it, so no interception was possible (the thesis' "operator
      error", Ch. IV);
    - "missed" (or the skill's own ``failure_reason``: "not detected", "unreachable", ...).

    Metrics: contact time, miss distance (the least paddle-to-cup surface distance while the
    cup was inside the volume, from ``mj_geomDistance``), time inside the volume, and the error
    of the skill's first velocity estimate against the true velocity at its capture time.

    Parameters
    ----------
    throw : the launch state.
    volume : the working volume (world frame).
    cup : the cup's configuration (for the drag).
    duration_s : the episode's length, s.
    tail_s : the episode ends this long after the cup left the volume (or the interception).
    contact_tolerance_m : a paddle-cup pair counts as a contact at signed distance <= this, m.
    """

    def __init__(
        self,
        throw: CupThrow,
        volume: WorkingVolume,
        cup: ThrownCupConfig | None = None,
        duration_s: float = 0.6,
        tail_s: float = 0.05,
        contact_tolerance_m: float = 0.0,
        record_truth: bool = True,
    ) -> None:
        check_positive("InterceptTask.duration_s", duration_s)
        self.throw = throw
        self.volume = volume
        self.cup = cup or ThrownCupConfig()
        self.duration_s = float(duration_s)
        self.tail_s = float(tail_s)
        self.contact_tolerance_m = float(contact_tolerance_m)
        self.record_truth = record_truth
        self.ended_by = "time"

    # ------------------------------------------------------------------ setup
    def _ids(self, world: World) -> None:
        m = world.model
        self.body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, CUP_BODY)
        if self.body < 0:
            raise ValueError(f"InterceptTask: the scene has no body {CUP_BODY!r} (add vismanip.sim.thrown_cup.cup_hook)")
        jnt = m.body_jntadr[self.body]
        self.qadr = int(m.jnt_qposadr[jnt])
        self.dadr = int(m.jnt_dofadr[jnt])
        self.cup_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.body and m.geom_contype[g] != 0}
        self.shell = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, CUP_GEOM)
        self.paddle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "paddle")
        if self.paddle < 0:
            raise ValueError("InterceptTask: the scene has no paddle (robot.tool must be 'paddle')")
        arm_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in world.scene.link_body_names}
        arm_bodies.add(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base"))
        self.arm_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in arm_bodies and g != self.paddle}
        self._fromto = np.zeros(6)

    PARK_M = (0.0, 40.0, 1.0)  # far behind the backdrop: out of every camera's sight

    def _park(self, world: World) -> None:
        d = world.data
        d.qpos[self.qadr : self.qadr + 3] = self.PARK_M
        d.qpos[self.qadr + 3 : self.qadr + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[self.dadr : self.dadr + 6] = 0.0
        d.xfrc_applied[self.body, :] = 0.0

    def _launch(self, world: World) -> None:
        d = world.data
        th = self.throw
        d.qpos[self.qadr : self.qadr + 3] = th.launch_position_m
        q = np.asarray(th.launch_quat_wxyz, dtype=float)
        d.qpos[self.qadr + 3 : self.qadr + 7] = q / np.linalg.norm(q)
        d.qvel[self.dadr : self.dadr + 3] = th.launch_velocity_mps
        # free-joint angular velocity is in the body frame
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, d.qpos[self.qadr + 3 : self.qadr + 7])
        d.qvel[self.dadr + 3 : self.dadr + 6] = R.reshape(3, 3).T @ np.asarray(th.launch_omega_radps, dtype=float)
        mujoco.mj_forward(world.model, d)
        self._apply_drag(world)
        self.launched = True

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._ids(world)
        self._drag_c = 0.5 * self.cup.air_density * self.cup.drag_coefficient * self.cup.area_m2
        self._launch_step = int(round(self.throw.launch_time_s / world.dt))
        self.launched = False
        if self._launch_step <= 0:
            self._launch(world)
        else:
            self._park(world)
            mujoco.mj_forward(world.model, world.data)
        self.ended_by = "time"
        self.inside_steps = 0
        self.entered_t: float | None = None
        self.exited_t: float | None = None
        self.contact_t: float | None = None
        self.contact_p: np.ndarray | None = None
        self.contact_outside_t: float | None = None
        self.arm_contact_t: float | None = None
        self.miss_inside = math.inf
        self.miss_any = math.inf
        self.truth_t: list[float] = []
        self.truth_p: list[list[float]] = []
        self.truth_v: list[list[float]] = []
        self._record(world)

    def state(self, world: World) -> tuple[np.ndarray, np.ndarray]:
        """True cup position (3,) (body origin: the centre of the frustum) and velocity (3,),
        world frame, m and m/s."""
        d = world.data
        return d.qpos[self.qadr : self.qadr + 3].copy(), d.qvel[self.dadr : self.dadr + 3].copy()

    def _apply_drag(self, world: World) -> None:
        v = world.data.qvel[self.dadr : self.dadr + 3]
        world.data.xfrc_applied[self.body, :3] = -self._drag_c * np.linalg.norm(v) * v

    def _record(self, world: World) -> None:
        if self.record_truth:
            p, v = self.state(world)
            self.truth_t.append(world.time)
            self.truth_p.append(p.tolist())
            self.truth_v.append(v.tolist())

    # ------------------------------------------------------------------ per step
    def after_step(self, world: World) -> bool:
        d, m = world.data, world.model
        if not self.launched:
            if world.step_count >= self._launch_step:
                self._launch(world)  # the state of this step; physics moves it from the next
            else:
                self._park(world)
                mujoco.mj_forward(m, d)
            self._record(world)
            return False
        self._apply_drag(world)  # the force acts during the next step
        self._record(world)
        p, _ = self.state(world)
        t = world.time
        inside = bool(self.volume.contains(p))
        if inside:
            self.inside_steps += 1
            if self.entered_t is None:
                self.entered_t = t
        elif self.entered_t is not None and self.exited_t is None:
            self.exited_t = t
        # surface distance paddle-cup (signed; negative when they overlap)
        dist = mujoco.mj_geomDistance(m, d, self.paddle, self.shell, 0.5, self._fromto)
        if dist < 0.5:
            self.miss_any = min(self.miss_any, dist)
            if inside:
                self.miss_inside = min(self.miss_inside, dist)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self.cup_geoms or g2 in self.cup_geoms:
                other = g2 if g1 in self.cup_geoms else g1
                if c.dist > self.contact_tolerance_m:
                    continue
                if other == self.paddle:
                    if inside and self.contact_t is None:
                        self.contact_t = t
                        self.contact_p = p.copy()
                    elif not inside and self.contact_outside_t is None:
                        self.contact_outside_t = t
                elif other in self.arm_geoms and self.arm_contact_t is None:
                    self.arm_contact_t = t
        if self.contact_t is not None:
            self.ended_by = "interception"
            return True
        if p[2] < 0.02:
            self.ended_by = "floor"
            return True
        if self.exited_t is not None and t > self.exited_t + self.tail_s and not inside:
            self.ended_by = "left volume"
            return True
        return False

    # ------------------------------------------------------------------ scoring
    def truth_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """True position and velocity at ``t_s`` (linear interpolation of the per-step record)."""
        if not self.truth_t:
            raise ValueError("InterceptTask.truth_at: no truth recorded (record_truth=False)")
        ts = np.asarray(self.truth_t)
        P = np.asarray(self.truth_p)
        V = np.asarray(self.truth_v)
        p = np.array([np.interp(t_s, ts, P[:, k]) for k in range(3)])
        v = np.array([np.interp(t_s, ts, V[:, k]) for k in range(3)])
        return p, v

    def _estimate_errors(self, report: dict[str, Any]) -> dict[str, Any]:
        """Errors of the skill's first velocity estimate (``report["first_estimate"]``: t_s,
        p_world, v_world, and which world axes it measured) against the truth."""
        est = report.get(ReportKey.FIRST_ESTIMATE)
        out: dict[str, Any] = {}
        if not est or not self.truth_t:
            return out
        t = float(est["t_s"])
        p_true, v_true = self.truth_at(t)
        v = np.asarray(est["v_world"], dtype=float)
        p = np.asarray(est["p_world"], dtype=float)
        known = np.asarray(est.get("axes_known", [True, True, True]), dtype=bool)
        out["first_estimate_t_s"] = t
        out["v_true_mps"] = v_true.tolist()
        out["v_est_mps"] = v.tolist()
        out["v_error_mps"] = float(np.linalg.norm(v - v_true))
        if known.any():
            vt, ve = v_true[known], v[known]
            out["v_error_measured_axes_mps"] = float(np.linalg.norm(ve - vt))
            nt = float(np.linalg.norm(vt))
            out["speed_error_measured_axes"] = float(np.linalg.norm(ve) / nt - 1.0) if nt > 0 else None
        out["p_error_m"] = float(np.linalg.norm(p - p_true))
        return out

    def outcome(self, world: World, skill_report: dict[str, Any]) -> TaskOutcome:
        dt = world.dt
        success = self.contact_t is not None
        detail = ""
        if success:
            kind = InterceptOutcome.INTERCEPTED
        elif self.contact_outside_t is not None:  # also a cup knocked away before it could enter
            kind = InterceptOutcome.HIT_OUTSIDE
        elif self.entered_t is None:
            kind = InterceptOutcome.NEVER_ENTERED
        elif skill_report.get(ReportKey.FAILURE_REASON):
            kind, detail = InterceptOutcome.SKILL_GAVE_UP, str(skill_report[ReportKey.FAILURE_REASON])
        else:
            kind = InterceptOutcome.MISSED
        if math.isfinite(self.miss_inside):
            miss, miss_kind = max(0.0, self.miss_inside), "paddle-cup distance inside the volume"
        elif math.isfinite(self.miss_any):
            miss, miss_kind = max(0.0, self.miss_any), "paddle-cup distance (cup never inside the volume)"
        else:
            miss, miss_kind = None, "none (farther than 0.5 m)"
        metrics: dict[str, Any] = {
            "catch_error_m": miss,
            "catch_error_kind": miss_kind,
            "miss_distance_m": miss,
            "contact_time_s": self.contact_t,
            "contact_position_m": None if self.contact_p is None else self.contact_p.tolist(),
            "entered_volume": self.entered_t is not None,
            "entered_volume_t_s": self.entered_t,
            "time_in_volume_s": self.inside_steps * dt,
            "paddle_contact_outside_t_s": self.contact_outside_t,
            "hit_before_entering": self.contact_outside_t is not None and (self.entered_t is None or self.contact_outside_t < self.entered_t),
            "arm_contact_t_s": self.arm_contact_t,
        }
        metrics.update(self._estimate_errors(skill_report))
        if self.record_truth:
            step = 5
            metrics["truth"] = {"t_s": self.truth_t[::step], "cup_m": self.truth_p[::step]}
        return TaskOutcome(success=success, kind=kind, detail=detail, metrics=metrics)

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": "intercept",
            **self.throw.as_dict(),
            "volume_center_m": self.volume.center.tolist(),
            "volume_size_m": self.volume.size.tolist(),
        }


class InterceptKind(TaskKind):
    """Task kind ``intercept`` (see module doc); ``[task_options]`` is :class:`InterceptOptions`."""

    name = "intercept"
    description = "a thrown cup intercepted by the CRS arm seen by one RGB-D camera (papers/004)"
    options_type = InterceptOptions
    error_metric = "miss_distance_m"
    error_label = "miss distance"

    def options(self, scenario: Scenario) -> InterceptOptions:
        return options_of(scenario)

    def scene_hooks(self, scenario: Scenario) -> list:
        """The cup, the working volume (a hidden site), the backdrop, an observer view of the arm."""
        opt = options_of(scenario)
        vol = working_volume_of(scenario)
        hooks = [cup_hook(opt.cup), volume_hook(vol)]
        if opt.backdrop:
            hooks.append(backdrop_hook((vol.center[0], opt.backdrop_y_m, 1.5), (0.0, -1.0, 0.0), (8.0, 3.0)))
        hooks.append(_observer_hook((1.55, -1.35, 1.15), (0.35, 0.05, 0.45)))
        return hooks

    def sample(self, scenario: Scenario, rng: np.random.Generator) -> InterceptTask:
        """One interception episode: a throw of :func:`sample_cup_throw` scored by
        :class:`InterceptTask`."""
        opt = options_of(scenario)
        throw, _ = sample_cup_throw(scenario, rng, opt)
        frame = 1.0 / detection_camera(scenario).rate_hz
        duration = throw.t_target_s + frame + opt.after_target_s
        return InterceptTask(throw, working_volume_of(scenario), opt.cup, duration_s=duration, tail_s=opt.tail_s)

    def skill_extras(self, scenario: Scenario, task: InterceptTask) -> dict[str, Any]:
        """What the interception skills may know about the set-up (no truth): the working
        volume, the predefined interval, the detection camera's name and the object's size."""
        opt = options_of(scenario)
        vol = working_volume_of(scenario)
        cam = detection_camera(scenario)
        return {
            "working_volume_center_m": vol.center.tolist(),
            "working_volume_size_m": vol.size.tolist(),
            "reaction_s": opt.reaction_s,
            "camera": cam.name,
            "exposure_s": cam.exposure_s,
            # the lab renders the depth image at the sub-frame nearest mid-exposure (sim/camera.py)
            "depth_exposure_fraction": 0.5,
            "depth_noise_coeff": cam.depth_noise_coeff,
            "depth_range_m": list(cam.depth_range_m),
            "object_radius_m": opt.cup.mean_radius_m,
        }
