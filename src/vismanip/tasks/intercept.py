"""Task kind "intercept": the thrown-cup interception of papers/004 (Haselirad's thesis).

Scenario ``kinect-intercept`` (``bench/scenarios/kinect-intercept.toml``) uses it. The
``[task_options]`` table is :class:`InterceptOptions`.

Throws (:func:`sample_cup_throw`)
---------------------------------
The thesis' experiment (Ch. IV): "the cup is held out of the Kinect's view angle. Then it is
thrown within the working volume by an operator", 25 times, with the velocities of Table 7.
A throw here is built as follows:

1. a reference state inside the working volume (shrunk by ``volume_margin_m``): a position
   uniform in the box and a velocity whose components are independent normals with the
   standard deviations of Table 7's columns (zero mean: the thesis finds the directions
   symmetric), each truncated at ``component_max_mps`` and the speed kept in
   ``speed_range_mps`` (``velocity_source = "table7"``: one of Table 7's 25 velocities
   instead). A velocity is kept when some of ``geometry_batches`` x ``batch`` random positions
   makes a valid throw with it (steps 2-5), else a new one is drawn;
2. the path through that state is integrated backwards and forwards with the lab's own
   discrete flight (gravity and the cup's air drag, the semi-implicit Euler step MuJoCo makes
   for a free body with an applied force; the backward step is its exact inverse), so the
   simulated cup follows it to round-off;
3. the cup "enters the view" at the last time before the reference where it becomes
   *detectable*: its centre inside the image by ``detect_margin_px`` plus its own image
   radius and its depth inside the Kinect's range shrunk by ``detect_depth_margin_m``; it
   must then stay detectable for two frames (both methods need a second frame);
4. the thesis' condition for an interception to be possible at all ("the object is inside
   the determined working volume ... after the predefined time interval", Ch. IV): the cup is
   inside the volume (by the margin) from one reaction interval after the arrival of the
   first frame whose depth image shows it (the camera's own clock: the launch is at
   ``pre_launch_s``, the frames at their scheduled times) for ``window_extra_s``
   (``require_inside_after_reaction``), and the arm can be at the cup's position by then
   (``require_reach_after_reaction``): "there is only one way to surely say that the
   interception will happen and that is when the object is inside the determined working
   volume and the boundary limits of the end-effector after the predefined time interval"
   (Ch. IV). The thesis draws those boundaries as the box ``a t^2 / 2`` of Table 6's
   accelerations (:func:`reachable_volume`); here they are the lab arm's own: from rest at its
   start posture, the time-optimal joint profiles to the analytic IK's solution
   (:func:`~vismanip.planning.interception.time_to_reach`) take at most the reaction interval.
   With these off a throw only has to cross the volume (the thesis' "operator error" cases
   included); every throw records whether it met each part (``feasible``, ``reachable``);
6. ``require_clear_of_resting_arm``: the cup's whole flight, to ``after_target_s`` past the
   check window, keeps clear (its size plus ``arm_clearance_m``) of the arm resting at its
   start posture. A throw that the paddle at home meets anyway tests nothing: without this
   condition an arm that never moves "intercepts" about half of the throws (the ``hold``
   skill: 105/200), because the points the arm can reach in 0.1 s lie around the paddle's
   rest position. The throw records it (``clear_of_resting_arm``);
5. the launch is ``launch_lead_s`` (uniform in the interval: a random phase of the camera
   clock) before the entry, from a point out of sight (the whole cup outside the image, or
   wholly nearer or farther than the depth range), the cup undetectable until the entry,
   above the floor and clear of the arm (at its start posture) until then. Before the launch (``pre_launch_s``) the cup is parked out of
   sight: the armed system sees the empty scene.

Candidates are drawn in batches and the first that passes is taken, so a throw is a
deterministic function of the trial's random generator. The accepted velocities are the
sampled ones *conditioned on the set-up admitting them*: a cup flying along y faster than the
volume is deep cannot be seen and still be in the volume 0.1 s later, whatever the operator
does. :func:`throw_statistics` reports the accepted spread; every throw records whether it
met step 4 (``feasible``), also when step 4 is not required.

Lab-rendered blur study (:func:`blur_study`)
-------------------------------------------
The cup placed in the lab at a known state (speed and direction in the image plane), one frame
of the scenario's camera rendered exactly as in an episode (sub-frame accumulation, depth
noise), the depth detector and the blur estimator run on it and compared with the truth.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_interval, check_nonnegative, check_positive, check_range, check_vector, from_dict
from ..errors import ConfigError
from ..robot.kinematics import fk, link_capsules
from ..robot.models import get_robot
from ..robot.models.crs_catalyst5 import WorkingVolume, crs_working_volume
from ..planning.interception import time_to_reach
from ..sim.camera import capture_schedule, intrinsics_of
from ..sim.intercept_task import CupThrow, InterceptTask, ThrownCupConfig, backdrop_hook, cup_hook, volume_hook
from ..sim.scene import PADDLE_RADIUS_M, PADDLE_THICKNESS_M, camera_mount_T
from ..spatial import inv_T
from ..vision.self_filter import distance_to_capsules

__all__ = [
    "TABLE7_VELOCITIES_MPS",
    "InterceptOptions",
    "options_of",
    "scene_hooks",
    "make_task",
    "skill_extras",
    "sample_cup_throw",
    "working_volume_of",
    "detection_camera",
    "throw_statistics",
    "intercept_breakdown",
    "BlurStudyRow",
    "blur_study",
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


def _table7_std() -> tuple[float, float, float]:
    # RMS about zero (the thesis: the directions are symmetric)
    return tuple(float(x) for x in np.sqrt(np.mean(TABLE7_VELOCITIES_MPS**2, axis=0)))


@dataclass(frozen=True)
class InterceptOptions:
    """``[task_options]`` of an "intercept" scenario (see module doc).

    cup : the thrown cup (:class:`~vismanip.sim.intercept_task.ThrownCupConfig`).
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
    velocity_std_mps: tuple[float, float, float] = field(default_factory=_table7_std)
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


def scene_hooks(scenario) -> list:
    """The cup, the working volume (a hidden site), the backdrop, an observer view of the arm."""
    opt = options_of(scenario)
    vol = working_volume_of(scenario)
    hooks = [cup_hook(opt.cup), volume_hook(vol)]
    if opt.backdrop:
        hooks.append(backdrop_hook((vol.center[0], opt.backdrop_y_m, 1.5), (0.0, -1.0, 0.0), (8.0, 3.0)))
    hooks.append(_observer_hook((1.55, -1.35, 1.15), (0.35, 0.05, 0.45)))
    return hooks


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


def _random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def sample_cup_throw(scenario, rng: np.random.Generator, options: InterceptOptions | None = None) -> tuple[CupThrow, dict[str, Any]]:
    """A throw of the scenario (module doc). Returns the throw and the generator's diagnostics
    (acceptance rate, entry time, the check window)."""
    opt = options or options_of(scenario)
    vol = working_volume_of(scenario)
    cam_cfg = detection_camera(scenario)
    cam: PinholeCamera = intrinsics_of(cam_cfg)
    T_cam_world = inv_T(camera_mount_T(cam_cfg))
    R_cw, t_cw = T_cam_world[:3, :3], T_cam_world[:3, 3]
    dt = scenario.physics.timestep_s
    g = np.asarray(scenario.physics.gravity, dtype=float)
    k = opt.cup.drag_k
    L = cam_cfg.latency_s
    frame = 1.0 / cam_cfg.rate_hz
    r_max = 0.5 * math.hypot(opt.cup.height_m, 2 * opt.cup.top_radius_m)  # half the largest extent
    r_min = opt.cup.bottom_radius_m  # the least half extent (the bottom, end-on)
    z_lo = cam_cfg.depth_range_m[0] + opt.detect_depth_margin_m
    z_hi = cam_cfg.depth_range_m[1] - opt.detect_depth_margin_m
    lo_box = vol.lower + opt.volume_margin_m
    hi_box = vol.upper - opt.volume_margin_m
    if np.any(lo_box >= hi_box):
        raise ConfigError(f"task_options.volume_margin_m: {opt.volume_margin_m} m leaves nothing of the working volume")
    i_win0 = int(round((L + opt.reaction_s) / dt))  # entry -> start of the check window, steps
    i_win1 = int(round((L + opt.reaction_s + frame + opt.window_extra_s) / dt))  # entry -> its end
    i_two = int(math.ceil((2 * frame + cam_cfg.exposure_s) / dt))  # detectable for two frames
    i_lead_max = int(math.ceil(opt.launch_lead_s[1] / dt))
    # the reference state lies in the check window of its entry: the entry is i_win0..i_win1
    # steps before it; the path is kept from the earliest launch to the window's latest end
    n_back = i_win1 + i_lead_max + 2
    n_fwd = i_win1 - i_win0 + 2
    std = np.asarray(opt.velocity_std_mps, dtype=float)
    tried = 0
    seg_a, seg_b, seg_r = _arm_capsules(scenario)
    robot = get_robot(scenario.robot.name)
    q_start = robot.q_home if scenario.robot.q_start is None else np.asarray(scenario.robot.q_start, dtype=float)
    if opt.require_reach_after_reaction and not opt.require_inside_after_reaction:
        raise ConfigError("task_options.require_reach_after_reaction needs require_inside_after_reaction = true")
    clear_m = r_max + opt.arm_clearance_m

    def evaluate(P: np.ndarray, lead: np.ndarray):
        """Steps 3-5 of the module doc on paths P (N, T, 3), index n_back = the reference."""
        N = P.shape[0]
        rows = np.arange(N)
        pc = P @ R_cw.T + t_cw
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = cam.fx * pc[..., 0] / z + cam.cx
            w = cam.fy * pc[..., 1] / z + cam.cy
            r_px = cam.fx * r_min / z + opt.detect_margin_px
            R_px = cam.fx * r_max / z + 1.0
        # detectable: the whole cup (at least its least extent) in the image, inside the depth range
        det = (z >= z_lo) & (z <= z_hi) & (u >= r_px) & (u <= cam.width - 1 - r_px) & (w >= r_px) & (w <= cam.height - 1 - r_px)
        # out of sight ("held out of the Kinect's view angle"): wholly outside the image, or
        # wholly nearer or farther than the depth range (no depth return at all)
        out_img = (z <= 0.05) | (u < -R_px) | (u > cam.width - 1 + R_px) | (w < -R_px) | (w > cam.height - 1 + R_px)
        hidden = out_img | (z + r_max < cam_cfg.depth_range_m[0]) | (z - r_max > cam_cfg.depth_range_m[1])
        inside = np.all((P >= lo_box) & (P <= hi_box), axis=-1)
        low = P[..., 2] < 0.1

        def csum(a):
            return np.concatenate([np.zeros((N, 1), int), np.cumsum(a, axis=1)], axis=1)

        cd, ci, cl = csum(det), csum(inside), csum(low)
        T = P.shape[1]
        # the entry: the last rise of the detectable flag at or before the reference
        rise = np.zeros_like(det)
        rise[:, 1:] = det[:, 1:] & ~det[:, :-1]
        rr = rise[:, : n_back + 1][:, ::-1]
        has = rr.any(axis=1)
        ie = n_back - np.argmax(rr, axis=1)
        il = ie - np.round(lead / dt).astype(int)
        ok = has & (ie >= n_back - i_win1) & (ie <= n_back - i_win0) & (il >= 0)
        ie_c = np.clip(ie, 0, T - 1)
        il_c = np.clip(il, 0, T - 1)
        two = np.clip(ie + i_two + 1, 0, T)
        ok &= (ie + i_two + 1 <= T) & (cd[rows, two] - cd[rows, ie_c] == two - ie_c)  # seen for two frames
        ok &= cd[rows, ie_c] - cd[rows, il_c] == 0  # not detectable before the entry
        ok &= hidden[rows, il_c]  # launched from out of sight
        w1 = np.clip(ie + i_win1 + 1, 0, T)
        ok &= cl[rows, w1] - cl[rows, il_c] == 0  # above the floor

        # the thesis' condition (step 4), kept per candidate (the throw's "feasible" flag): inside
        # the volume from one reaction interval after the first frame that shows the cup (the
        # camera's own clock) for ``window_extra_s``
        d0, d1 = deadline_window(ie, il)
        feasible = (d0 >= 0) & (d1 <= T) & (ci[rows, np.clip(d1, 0, T)] - ci[rows, np.clip(d0, 0, T)] == d1 - d0)
        if opt.require_inside_after_reaction:
            ok &= feasible
        else:
            ok &= ci[:, -1] - ci[rows, ie_c] > 0
        # clear of the arm (at its start posture, where it is until the first frame) from the
        # launch to the entry (checked last: only for the candidates still in)
        idx = np.nonzero(ok)[0]
        if idx.size:
            near = _near_capsules(P[idx], seg_a, seg_b, seg_r + clear_m)
            cn = np.concatenate([np.zeros((idx.size, 1), int), np.cumsum(near, axis=1)], axis=1)
            j = np.arange(idx.size)
            ok[idx] &= cn[j, ie_c[idx]] - cn[j, il_c[idx]] == 0
        return ok, ie, il, feasible

    tt = (np.arange(n_back + n_fwd + 1) - n_back) * dt
    # the camera's clock (sim/camera.py): the physics step of each capture's depth image and
    # when each frame arrives; the launch is at step ``s_launch``
    s_launch = int(round(opt.pre_launch_s / dt))
    n_frames = int(math.ceil((opt.pre_launch_s + opt.launch_lead_s[1] + 2 * frame) * cam_cfg.rate_hz)) + 2
    sched = [capture_schedule(cam_cfg, dt, kk) for kk in range(n_frames)]
    depth_steps = np.array([sc[2] for sc in sched])
    arrival_steps = np.array([int(round((sc[0] + L) / dt)) for sc in sched])
    i_react = int(round(opt.reaction_s / dt))
    n_tail = int(round(opt.after_target_s / dt))
    i_extra = int(round(opt.window_extra_s / dt))

    def deadline_window(ie: np.ndarray, il: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Path indices [d0, d1) of the check: from the deadline of the first frame whose depth
        image shows the cup (entry at path index ``ie``, launch at ``il``) for window_extra_s."""
        abs_entry = s_launch + ie - il
        kstar = np.clip(np.searchsorted(depth_steps, abs_entry, side="left"), 0, n_frames - 1)
        d0 = il + arrival_steps[kstar] + i_react - s_launch
        return d0, d0 + i_extra + 1

    def _try_geometry(v_one: np.ndarray):
        """One batch of reference positions for the velocity ``v_one``: the first valid throw
        (paths, its index, entry and launch steps, the step-4 and step-6 flags, the deadline's
        path index) or None."""
        nonlocal tried
        N = opt.batch
        p_ref = lo_box + rng.random((N, 3)) * (hi_box - lo_box)
        lead = rng.uniform(*opt.launch_lead_s, size=N)
        tried += N
        # screening with the drag-free parabola in closed form (all candidates, all steps at
        # once); the candidates that pass are integrated exactly and checked again
        P0 = p_ref[:, None, :] + v_one[None, None, :] * tt[None, :, None] + 0.5 * g[None, None, :] * (tt * tt)[None, :, None]
        cand = np.nonzero(evaluate(P0, lead)[0])[0]
        if cand.size == 0:
            return None
        p_sub, lead_sub = p_ref[cand], lead[cand]
        M = cand.size
        P = np.empty((M, n_back + n_fwd + 1, 3))
        V = np.empty_like(P)
        P[:, n_back], V[:, n_back] = p_sub, v_one
        p, v = p_sub, np.repeat(v_one[None, :], M, axis=0)
        for i in range(n_back - 1, -1, -1):
            p, v = _step_backward(p, v, g, k, dt)
            P[:, i], V[:, i] = p, v
        p, v = p_sub, np.repeat(v_one[None, :], M, axis=0)
        for i in range(n_back + 1, n_back + n_fwd + 1):
            p, v = _step_forward(p, v, g, k, dt)
            P[:, i], V[:, i] = p, v
        ok, ie, il, feasible = evaluate(P, lead_sub)
        good = np.nonzero(ok)[0]
        d0s = deadline_window(ie, il)[0]
        for c in good[:64]:
            c = int(c)
            d0 = int(d0s[c])
            # the rest of the thesis' condition: "inside ... the boundary limits of the
            # end-effector after the predefined time interval" - the arm, at rest at its start
            # posture until the first frame arrives, can be there by then
            t_reach = time_to_reach(robot, q_start, None, P[c, min(d0, P.shape[1] - 1)])[0] if feasible[c] else math.inf
            reachable = bool(feasible[c]) and t_reach <= opt.reaction_s
            if opt.require_reach_after_reaction and not reachable:
                continue
            # the flight on, past the check window, for ``after_target_s``: does it meet the
            # arm where it rests? (such a throw is intercepted by an arm that does not move)
            p, v = P[c, -1:], V[c, -1:]
            tail = []
            for _ in range(n_tail):
                p, v = _step_forward(p, v, g, k, dt)
                tail.append(p[0])
            path = np.concatenate([P[c, int(il[c]) :], np.array(tail)])[None]
            clear = not _near_capsules(path, seg_a, seg_b, seg_r + clear_m).any()
            if opt.require_clear_of_resting_arm and not clear:
                continue
            return P, V, c, int(ie[c]), int(il[c]), bool(feasible[c]), reachable, clear, d0
        return None

    batches = 0
    velocities_rejected = 0
    while batches < opt.max_batches:
        # one velocity, then up to ``geometry_batches`` batches of positions for it: a velocity
        # is rejected only when none of them makes it a valid throw, so the accepted velocities
        # follow the sampled spread wherever the set-up allows them at all (rather than in
        # proportion to how many geometries do, which favours the easy, slow throws)
        row = -1
        while True:
            if opt.velocity_source == "table7":
                row = int(rng.integers(len(TABLE7_VELOCITIES_MPS)))
                # Table 7 lists what the system measured when it saw the cup; the reference state
                # lies about one latency + reaction interval later, so gravity has acted on it
                # (drag ignored in this shift: a few cm/s)
                v_one = TABLE7_VELOCITIES_MPS[row].astype(float) + g * (L + opt.reaction_s)
                break
            v_one = rng.normal(size=3) * std
            sp = float(np.linalg.norm(v_one))
            if np.max(np.abs(v_one)) <= opt.component_max_mps and opt.speed_range_mps[0] <= sp <= opt.speed_range_mps[1]:
                break
        found = None
        for _ in range(opt.geometry_batches):
            if batches >= opt.max_batches:
                break
            batches += 1
            found = _try_geometry(v_one)
            if found is not None:
                break
        if found is None:
            velocities_rejected += 1
            continue
        P, V, c, ie_, il_, feasible, reachable, clear, d0 = found
        quat = _random_quaternions(rng, 1)[0]
        axis = rng.normal(size=3)
        omega = axis / np.linalg.norm(axis) * rng.uniform(0.0, opt.spin_max_radps)
        t_entry = (ie_ - il_) * dt
        t0 = round(opt.pre_launch_s / dt) * dt  # launch on a physics step
        throw = CupThrow(
            launch_position_m=tuple(float(x) for x in P[c, il_]),
            launch_velocity_mps=tuple(float(x) for x in V[c, il_]),
            launch_quat_wxyz=tuple(float(x) for x in quat),
            launch_omega_radps=tuple(float(x) for x in omega),
            launch_time_s=float(t0),
            t_entry_s=float(t0 + t_entry),
            t_target_s=float(t0 + (d0 - il_) * dt),
            velocity_at_entry_mps=tuple(float(x) for x in V[c, ie_]),
            feasible=feasible,
            reachable=reachable,
            clear_of_resting_arm=clear,
            table7_row=row,
        )
        info = {
            "candidates_tried": tried,
            "velocities_rejected": velocities_rejected,
            "window_s": [t0 + (d0 - il_) * dt, t0 + (d0 - il_ + i_extra) * dt],
        }
        return throw, info
    raise RuntimeError(
        f"sample_cup_throw: no throw met the conditions in {tried} candidates ({velocities_rejected} velocities "
        "rejected); loosen task_options (velocity_std_mps, volume_margin_m, require_reach_after_reaction, "
        "require_inside_after_reaction)"
    )


def make_task(scenario, rng: np.random.Generator) -> InterceptTask:
    """One interception episode: a throw of :func:`sample_cup_throw` scored by
    :class:`~vismanip.sim.intercept_task.InterceptTask`."""
    opt = options_of(scenario)
    throw, _ = sample_cup_throw(scenario, rng, opt)
    frame = 1.0 / detection_camera(scenario).rate_hz
    duration = throw.t_target_s + frame + opt.after_target_s
    return InterceptTask(throw, working_volume_of(scenario), opt.cup, duration_s=duration, tail_s=opt.tail_s)


def skill_extras(scenario, task) -> dict:
    """What the interception skills may know about the set-up (no truth): the working volume,
    the predefined interval, the detection camera's name and the object's nominal size."""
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


def _spread(V: np.ndarray) -> dict[str, Any]:
    """RMS about zero and largest magnitude of each component of the velocities V (N, 3), m/s,
    beside Table 7's."""
    return {
        "rms_mps": np.sqrt(np.mean(V**2, axis=0)).tolist(),
        "abs_max_mps": np.max(np.abs(V), axis=0).tolist(),
        "table7_rms_mps": list(_table7_std()),
        "table7_abs_max_mps": np.max(np.abs(TABLE7_VELOCITIES_MPS), axis=0).tolist(),
        "table7_successful_rms_mps": np.sqrt(np.mean(TABLE7_VELOCITIES_MPS[TABLE7_SUCCESS] ** 2, axis=0)).tolist(),
    }


def throw_statistics(throws: list[CupThrow]) -> dict[str, Any]:
    """Spread of the velocity at entry of accepted throws against Table 7's (m/s)."""
    V = np.array([t.velocity_at_entry_mps for t in throws])
    speed = np.linalg.norm(V, axis=1)
    return {
        "n": len(throws),
        **_spread(V),
        "speed_median_mps": float(np.median(speed)),
        "speed_range_mps": [float(np.min(speed)), float(np.max(speed))],
    }


def intercept_breakdown(per_trial: list[dict[str, Any]]) -> dict[str, Any]:
    """Outcomes of an interception campaign split by the throws' own properties: the thesis'
    condition (``feasible``: inside the volume one reaction interval after the first frame;
    ``reachable``: and where the arm can be by then), the accepted velocity spread, and, for
    throws with Table 7's velocities, the outcome per row beside the thesis' own.

    Parameters
    ----------
    per_trial : the ``per_trial`` entries of :meth:`CampaignResult.as_dict` (``task`` holds the
        throw, ``success`` the outcome).
    """
    def rate(sel: list[dict[str, Any]]) -> dict[str, Any]:
        k = sum(bool(t["success"]) for t in sel)
        return {"trials": len(sel), "successes": k, "success_rate": k / len(sel) if sel else None}

    out: dict[str, Any] = {"all": rate(per_trial)}
    for key in ("feasible", "reachable", "clear_of_resting_arm"):
        known = [t for t in per_trial if t["task"].get(key) is not None]
        if known:
            out[key] = rate([t for t in known if t["task"][key]])
            out[f"not_{key}"] = rate([t for t in known if not t["task"][key]])
    V = np.array([t["task"]["velocity_at_entry_mps"] for t in per_trial if "velocity_at_entry_mps" in t["task"]], dtype=float)
    if V.size:
        out["velocity_spread"] = _spread(V)
    rows = [t for t in per_trial if t["task"].get("table7_row", -1) >= 0]
    if rows:
        per_row = []
        for r in range(len(TABLE7_VELOCITIES_MPS)):
            sel = [t for t in rows if t["task"]["table7_row"] == r]
            per_row.append({"row": r + 1, "velocity_mps": TABLE7_VELOCITIES_MPS[r].tolist(), "thesis_success": bool(TABLE7_SUCCESS[r]), **rate(sel)})
        out["table7_rows"] = per_row
        ok = [p for p in per_row if p["trials"]]
        out["table7_row_mean_success_rate"] = float(np.mean([p["success_rate"] for p in ok])) if ok else None
        out["thesis_success_rate"] = float(TABLE7_SUCCESS.mean())
    return out


# ---------------------------------------------------------------------------- blur study
@dataclass(frozen=True)
class BlurStudyRow:
    """One lab-rendered frame of :func:`blur_study`.

    speed_mps, direction_deg : the truth in the image plane (direction from the image's u axis
        towards v), m/s and degrees; depth_m : the cup's depth.
    speed_error : estimated in-plane speed / true in-plane speed - 1 (eq. 17; NaN on failure).
    speed_error_lin : the same with eq. 22 (theta = 0).
    direction_error_deg : angle between the estimated and the true motion axis.
    theta_deg : eqs. 14-15's angle used.
    regime, reason : the estimator's regime, or its failure reason.
    """

    speed_mps: float
    direction_deg: float
    depth_m: float
    speed_error: float
    speed_error_lin: float
    direction_error_deg: float
    theta_deg: float
    regime: str
    reason: str
    uv_px: tuple[float, float] = (float("nan"), float("nan"))
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def blur_study(
    scenario,
    speeds_mps=(2.0, 3.0, 4.0, 5.0, 6.0, 7.0),
    directions_deg=tuple(range(0, 360, 30)),
    depth_range_m=(0.95, 1.6),
    seed: int = 0,
    spin_max_radps: float = 0.0,
    theta_mode: str = "edges",
    world=None,
    depth_to_center_m: float | None = None,
) -> list[BlurStudyRow]:
    """Render the cup in the lab at known velocities and measure the blur estimator's error.

    For each (speed, direction) the cup is placed (random orientation, at a random depth and
    image position in the part of the image the arm does not cover) so that at the first
    frame's mid-exposure it moves with that velocity parallel to the image plane; the frame is
    rendered by the lab's camera (sub-frame accumulation, noise), the background depth is an
    empty-scene frame, and :func:`~vismanip.vision.depth_blobs.detect_depth_blob` and
    :func:`~vismanip.vision.motion_blur.blur_velocity` run on it.
    """
    from ..bench.campaign import build_world
    from ..sim.intercept_task import render_cup_frame
    from ..skills.intercept import lab_blur_config
    from ..vision.depth_blobs import detect_depth_blob
    from ..vision.motion_blur import blur_velocity

    cam_cfg = detection_camera(scenario)
    cam = intrinsics_of(cam_cfg)
    T_world_cam = camera_mount_T(cam_cfg)
    R_wc = T_world_cam[:3, :3]
    own = world is None
    world = world or build_world(scenario)
    g = np.asarray(scenario.physics.gravity, dtype=float)

    def first_frame(p0, v0, quat, omega):
        return render_cup_frame(world, cam_cfg.name, p0, v0, quat, omega, np.random.default_rng(int(rng.integers(2**31))))

    rng = np.random.default_rng(seed)
    # empty scene: the background depth
    bg = first_frame(np.array([3.0, -3.0, 0.5]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3)).depth_m
    cfg = lab_blur_config(cam_cfg, theta_mode=theta_mode)
    if depth_to_center_m is None:
        depth_to_center_m = options_of(scenario).cup.mean_radius_m
    t_c = cam_cfg.start_s + cam_cfg.exposure_s / 2.0
    rows: list[BlurStudyRow] = []
    for speed in speeds_mps:
        for ddeg in directions_deg:
            z = rng.uniform(*depth_range_m)
            u = rng.uniform(0.50 * cam.width, 0.88 * cam.width)
            v = rng.uniform(0.15 * cam.height, 0.55 * cam.height)
            p_cam = np.array([(u - cam.cx) * z / cam.fx, (v - cam.cy) * z / cam.fy, z])
            psi = math.radians(ddeg)
            v_cam = speed * np.array([math.cos(psi), math.sin(psi), 0.0])
            p_mid = T_world_cam[:3, :3] @ p_cam + T_world_cam[:3, 3]
            v_mid = R_wc @ v_cam
            # state at t = 0 so that the (drag-free) cup is at (p_mid, v_mid) at mid-exposure
            p0 = p_mid - v_mid * t_c + 0.5 * g * t_c * t_c
            v0 = v_mid - g * t_c
            ax = rng.normal(size=3)
            omega = ax / np.linalg.norm(ax) * rng.uniform(0.0, spin_max_radps)
            quat = _random_quaternions(rng, 1)[0]
            f = first_frame(p0, v0, quat, omega)
            nan = float("nan")
            extra = {"uv_px": (float(u), float(v)), "quat_wxyz": tuple(float(x) for x in quat)}
            det = detect_depth_blob(
                f.depth_m, cam, background_m=bg, margin_m=0.1, min_depth_m=cam_cfg.depth_range_m[0], max_depth_m=cam_cfg.depth_range_m[1]
            )
            if not det.success:
                rows.append(BlurStudyRow(speed, ddeg, z, nan, nan, nan, nan, "", det.reason, **extra))
                continue
            blob = det.blob
            if depth_to_center_m:
                # the camera reads the near surface; the silhouette (whose image motion the blur
                # measures) lies about one radius deeper (as in skills.intercept)
                z_c = blob.z_m + depth_to_center_m
                blob = replace(blob, z_m=z_c, p_cam=blob.p_cam * (z_c / blob.z_m))
            bv = blur_velocity(f.rgb, f.depth_m, blob, cam, cam_cfg.exposure_s, cfg, rng=rng)
            if not bv.success:
                rows.append(BlurStudyRow(speed, ddeg, z, nan, nan, nan, nan, bv.estimate.regime, bv.reason, **extra))
                continue
            e = bv.estimate.direction_uv
            c = abs(float(e @ [math.cos(psi), math.sin(psi)]))
            rows.append(
                BlurStudyRow(
                    speed, ddeg, z,
                    float(np.linalg.norm(bv.v_cam[:2]) / speed - 1.0),
                    float(bv.speed_lin_mps / speed - 1.0),
                    math.degrees(math.acos(min(1.0, c))),
                    math.degrees(bv.theta_rad),
                    bv.estimate.regime,
                    bv.reason,
                    **extra,
                )
            )
    if own:
        world.close()
    return rows
