"""What both aerial grasp skills share: the phases of the bar grasp, the carried points, the
geometry of vehicle, arm and onboard camera, and the command to the autopilot and the arm.

The phases (papers/000's bar-grasp experiment; the text gives the task hierarchy, not the
sequencing, which follows the usual approach of aerial grasping: pre-grasp pose, descend,
close, lift):

1. ``approach`` - servo the grasp centre along a reference path to the pre-grasp pose,
   ``pregrasp_height_m`` above the grasp along the bar's z, until the image error of the
   carried points stays below ``converge_px`` for ``settle_s``;
2. ``descend`` - the target slides down to the grasp pose in ``descend_s``; then the same
   convergence test;

The reference path. With the whole approach as one step (the carried points at the pre-grasp
from the first image, 250-290 px away), the laws' linearisation holds nowhere near the start:
in development runs the vehicle climbed 0.6 m and yawed 45 deg before coming back, and the arm
hid the bar. As IBVS does for large displacements (Mezouar & Chaumette 2002, paths planned in
the image), the target pose starts at the gripper's pose relative to the bar in the first
image (IPPE and the arm's kinematics) and moves to the pre-grasp on a minimum-jerk profile
(position straight, orientation by slerp); the carried points' rate along the path is fed
forward (``e' = J xi + s_r_ref'``, so the laws take ``e + s_r_ref' / lambda``).
3. ``close`` - the gripper closes while the servo keeps the pose, for ``close_s``;
4. ``lift`` - the vehicle climbs at ``lift_speed_mps`` for ``lift_s`` (the arm holds), then
   ``hold`` - hover.

The carried points (the lecture's ``s_r``, "carried points kinematics s_r' = L_r q'") are the
bar's markers *as they will be when the gripper holds the bar at the phase's target pose*:
points fixed to the gripper, ``p_ee = T_ee_bar* p_bar``, projected into the onboard camera
through the arm's kinematics (``T_cam_body T_body_base fk(q)``). The camera and the arm's base
are both on the vehicle, so the carried points move with the joints only. When carried and
detected points coincide in the image the gripper is at the target pose; their RMS distance
in pixels is the image error both skills report (``final_image_error_px`` at the close).

Frames: ``body`` the vehicle (x forward, z up), ``base`` the arm's base, ``ee`` the grasp
centre, ``cam`` the onboard camera's optical frame, ``bar`` the target; ``level`` the body
frame turned back to level about its own origin (same heading, z up: ``R_world_level =
Rz(yaw)``, ``R_level_body`` the IMU's roll and pitch), and ``virtual`` the onboard camera as
it would be on a level vehicle (``T_level_virtual = T_body_cam``).

The virtual camera. The lecture's laws carry the roll and pitch rates ``omega_bar`` as a
measured disturbance of the image error (``L_omega_bar omega_bar``). In the lab, with the
autopilot's velocity loop (0.44 s rise) and the camera's 30-60 ms latency, that feed-forward
closes a loop of its own: the vehicle tilts to accelerate, the image swings with the tilt,
the servo answers the swing, and the episode oscillates (7 deg RMS tilt, no convergence, in
development runs without wind). The field's remedy for underactuated vehicles (Hamel & Mahony's
"virtual camera"; Ozawa & Chaumette 2011) is used: the detected points are turned into the
virtual camera with the attitude at their capture, so that the target's image moves with the
level frame's velocity and yaw rate only; the carried points hang from the tilted body, and
their dependence on the tilt rates is the ``omega_bar`` term of the laws (``L_omega_bar`` is
now the carried points', with the lecture's sign convention ``e' = J xi - L_omega_bar
omega_bar``). The controlled velocity ``v`` is the level frame's, sent as ``Rz(yaw) v``.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ...config import check_nonnegative, check_positive
from ...features.point import point_interaction_matrix
from ...robot.dynamics import center_of_mass
from ...robot.kinematics import fk, jacobian
from ...runtime import ArmState, BaseCommand, Frame, JointCommand, ReportKey, SkillContext
from ...spatial import inv_T, skew, transform_points, twist_transform
from ..options import apply_options
from .perception import BarMarkerTracker, BarObservation

__all__ = ["AerialGraspConfig", "AerialGraspSkill", "CarriedPoints", "LevelView", "REFERENCE_RATE_DT", "carried_points",
           "split_attitude"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AerialGraspConfig:
    """The phases and limits shared by the aerial skills (module doc); a skill's own gains
    extend it.

    Attributes
    ----------
    camera : the onboard camera's name.
    pregrasp_height_m : the pre-grasp pose's height above the grasp, m.
    descend_s : time for the target to slide from pre-grasp to grasp, s.
    converge_px : image error of the carried points below which the pose counts as reached, px
        (8 px is about 1 cm at the grasp, 0.4 m from the camera: the open jaws leave 22 mm
        on each side of the 30 mm bar), at the pre-grasp.
    grasp_converge_px : the same at the grasp, px (12 px, about 17 mm, is inside that margin;
        the fingers and the arm then hide part of the near markers, which biases their centroids).
    settle_s : how long it must stay below, s.
    approach_speed_mps, approach_min_s : the reference path to the pre-grasp (below) lasts
        its length over this speed, and at least this long, s.
    approach_timeout_s : give up when the pre-grasp is not reached by then, s.
    grasp_timeout_s : give up when the grasp is not reached this long after the descent, s.
    close_s : time to close the gripper while servoing, s.
    lift_speed_mps, lift_s : the climb after the close, m/s and s.
    lost_timeout_s : give up when the bar has not been seen for this long, s.
    v_max_mps, yaw_rate_max, qd_max : limits of the commanded vehicle speed (m/s), heading rate
        (rad/s) and joint rates (rad/s); a velocity beyond them is scaled down as a whole.
    joint_weight : the scale ``d`` of the joint rates in the hierarchy's pseudo-inverses
        (below): every task is solved for ``xi~ = D^-1 xi`` with ``D = diag(d I_n, I_3, 1)``.
    tilt_rate_feedforward : feed the measured roll and pitch rates through the laws'
        ``L_omega_bar omega_bar`` terms (the lecture's laws as written). Off by default: in the
        lab the feed-forward locks the approach into a limit cycle (the commanded velocity
        along the approach flips between +-v_max every 0.4 s, the image error stays above
        160 px; a development run on trial 0 of seed 0 without wind), because the vehicle's
        own tilting to follow the command is fed back into the command through the autopilot.
    record_errors : keep every task's error over time in the report (for plots; off in campaigns).

    Weighting. The lecture's laws use the plain pseudo-inverse, i.e. the minimum of
    ``|q'|^2 + |v|^2 + omega_z^2`` mixing rad/s and m/s. On the OMX under the Pelican this
    minimum reaches for the bar with the arm (0.3 m of lever per radian) and swings it up into
    the onboard camera's view; the vehicle hardly flies. Solving every task in ``xi~`` (the
    weighted pseudo-inverse ``D (J D)^+``, Whitney's weighted least norm) gives the vehicle
    the large motions and the arm the fine ones; the hierarchy's null-space structure is the
    same in the scaled coordinates.
    """

    camera: str = "onboard"
    pregrasp_height_m: float = 0.12
    descend_s: float = 2.0
    converge_px: float = 8.0
    grasp_converge_px: float = 12.0
    settle_s: float = 0.3
    approach_speed_mps: float = 0.1
    approach_min_s: float = 4.0
    approach_timeout_s: float = 30.0
    grasp_timeout_s: float = 6.0
    close_s: float = 1.0
    lift_speed_mps: float = 0.12
    lift_s: float = 1.5
    lost_timeout_s: float = 3.0
    v_max_mps: float = 0.3
    yaw_rate_max: float = 0.6
    qd_max: float = 1.5
    joint_weight: float = 0.3
    tilt_rate_feedforward: bool = False
    record_errors: bool = False

    def __post_init__(self) -> None:
        for name in ("descend_s", "converge_px", "grasp_converge_px", "approach_timeout_s", "grasp_timeout_s", "close_s", "lift_speed_mps",
                     "lift_s", "lost_timeout_s", "v_max_mps", "yaw_rate_max", "qd_max", "joint_weight",
                     "approach_speed_mps", "approach_min_s"):
            check_positive(name, getattr(self, name))
        for name in ("pregrasp_height_m", "settle_s"):
            check_nonnegative(name, getattr(self, name))


@dataclass(frozen=True)
class CarriedPoints:
    """The carried points in the onboard camera (module doc).

    p_cam : (N, 3) m; xy : (N, 2) normalised; L : (2N, n) ``s_r' = L q'`` (rows x_0, y_0, x_1, ...),
    or None when not asked for.
    """

    p_cam: np.ndarray
    xy: np.ndarray
    L: np.ndarray | None


def carried_points(robot, q: np.ndarray, T_cam_base: np.ndarray, T_ee_bar: np.ndarray, points_bar: np.ndarray,
                   with_jacobian: bool = True) -> CarriedPoints:
    """Project the points ``T_ee_bar p_bar`` fixed to the gripper (module doc); without
    ``with_jacobian``, ``L`` is None (the projections alone are wanted).

    ``L`` is the moving point's image Jacobian, ``x' = (1/Z) [[1, 0, -x], [0, 1, -y]] p_cam'``
    with ``p_cam' = R_cam_base J_v(q, p_ee) q'`` (the camera does not move with the joints).
    """
    p_ee = transform_points(T_ee_bar, points_bar)
    T_cam_ee = T_cam_base @ fk(robot, q)
    p_cam = transform_points(T_cam_ee, p_ee)
    Z = p_cam[:, 2]
    xy = p_cam[:, :2] / Z[:, None]
    if not with_jacobian:
        return CarriedPoints(p_cam=p_cam, xy=xy, L=None)
    R = T_cam_base[:3, :3]
    rows = []
    for i, p in enumerate(p_ee):
        Jv = R @ jacobian(robot, q, p)[:3]
        x, y = xy[i]
        rows.append(np.array([[1.0, 0.0, -x], [0.0, 1.0, -y]]) @ Jv / Z[i])
    return CarriedPoints(p_cam=p_cam, xy=xy, L=np.vstack(rows))


@dataclass(frozen=True)
class LevelView:
    """One control cycle's view in the virtual camera (module doc).

    xy_o : (N, 2) the target's points, normalised, virtual camera; Z_o : (N,) their depths, m.
    L_o : (2N, 6) their Jacobian with respect to the level frame's twist (v, omega), m/s and
        rad/s, level frame; the omega_x, omega_y columns are zero (the virtual camera does
        not roll or pitch).
    T_level_bar : (4, 4) the bar's pose in the level frame (at the frame's capture).
    carried : the carried points in the virtual camera (``L`` with respect to q').
    L_tilt : (2N, 2) the carried points' image rate per (omega_x, omega_y), rad/s.
    R_world_level : (3, 3) ``Rz(yaw)`` now.
    ref_rate : (2N,) the carried points' image rate due to the reference path alone, 1/s.
    T_level_base : (4, 4) the arm's base in the level frame now.
    """

    xy_o: np.ndarray
    Z_o: np.ndarray
    L_o: np.ndarray
    T_level_bar: np.ndarray
    carried: CarriedPoints
    L_tilt: np.ndarray
    R_world_level: np.ndarray
    ref_rate: np.ndarray
    T_level_base: np.ndarray


def split_attitude(R_world_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Rz(yaw), R_level_body)``: the heading (the ZYX yaw: the body x axis's azimuth) and the
    tilt (pitch and roll) of an attitude (module doc)."""
    x = R_world_body[:, 0]
    yaw = float(np.arctan2(x[1], x[0]))
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz, Rz.T @ R_world_body


#: s, the step of the reference path's numerical rate (its feed-forward)
REFERENCE_RATE_DT = 0.05


def _min_jerk(u: float) -> float:
    """The minimum-jerk profile ``10 u^3 - 15 u^4 + 6 u^5`` on [0, 1] (clipped)."""
    u = min(max(float(u), 0.0), 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


class AerialGraspSkill:
    """Base of the aerial bar-grasp skills (module doc). A subclass sets ``name``,
    ``config_type`` and implements :meth:`servo`."""

    name: ClassVar[str] = ""
    task_kinds: ClassVar[tuple[str, ...] | None] = ("aerial-bar",)
    uses_truth: ClassVar[bool] = False
    config_type: ClassVar[type] = AerialGraspConfig

    def __init__(self, **options: Any) -> None:
        self.config = apply_options(self.name, self.config_type(), options)
        self.cameras_used = (self.config.camera,)
        self.finished = False

    # ------------------------------------------------------------------ episode
    def reset(self, context: SkillContext) -> None:
        c = self.config
        if c.camera not in context.cameras:
            raise ValueError(f"{self.name}: camera {c.camera!r} not in this lab ({', '.join(context.cameras)})")
        info = context.cameras[c.camera]
        if info.mount != "vehicle" or info.T_body_cam is None:
            raise ValueError(f"{self.name}: camera {c.camera!r} must be on the vehicle (mount 'vehicle'), got {info.mount!r}")
        for key in ("bar", "T_bar_grasp", "T_body_base"):
            if key not in context.extras:
                raise ValueError(f"{self.name}: the task must tell extras[{key!r}] (an aerial-bar task)")
        bar = context.extras["bar"]
        self.robot = context.robot
        self.camera = info.camera
        self.T_body_cam = np.asarray(info.T_body_cam, dtype=float)
        self.T_body_base = np.asarray(context.extras["T_body_base"], dtype=float)
        self.T_cam_base = inv_T(self.T_body_cam) @ self.T_body_base
        self.V_cam_body = twist_transform(inv_T(self.T_body_cam))
        self.points_bar = np.asarray(bar["marker_points_bar"], dtype=float)
        self.T_bar_grasp = np.asarray(context.extras["T_bar_grasp"], dtype=float)
        self.tracker = BarMarkerTracker(bar["marker_names"], self.points_bar, self.camera)
        self.q_min = np.array([j.q_min for j in self.robot.joints])
        self.q_max = np.array([j.q_max for j in self.robot.joints])
        self.obs: BarObservation | None = None
        self.last_seen_s = 0.0
        self.newest_index = -1
        self.phase, self.phase_t0 = "approach", 0.0
        self.converged_since: float | None = None
        self.finished = False
        self.failure = ""
        self.t_converged_s: float | None = None
        self.final_image_error_px: float | None = None
        self.image_error_px: float | None = None
        self.phases: list[tuple[float, str]] = [(0.0, "approach")]
        self.errors: dict[str, list] = {"t_s": []}
        self._last_command: JointCommand | None = None
        self.path = None  # (t0, duration, p0, p1, slerp) of the approach's reference
        self.overlays: list[dict] = []
        self.views_rejected = 0  # frames whose virtual view had a point behind the camera
        self.attitudes: deque = deque(maxlen=100)  # (t_s, R_world_body) of the last second
        self._start(context)

    def _start(self, context: SkillContext) -> None:
        """A subclass's own reset (after the shared one)."""

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        t = state.t_s
        if self.finished:
            return JointCommand(qd=np.zeros(self.robot.n))
        if state.base is None:
            raise ValueError(f"{self.name}: the arm state carries no base state (a floating base's IMU)")
        self.attitudes.append((t, np.asarray(state.base.R_world_body, dtype=float)))
        seen = self._see(frames, t)
        if self.phase in ("lift", "hold"):
            return self._lift_or_hold(t)
        if self.phase == "close" and (self.obs is None or t - self.last_seen_s > 0.2):
            self._advance(t)  # the fingers may hide markers: the close goes on by the clock
            return self._hover()
        if self.obs is None or t - self.last_seen_s > self.config.lost_timeout_s:
            if t - self.last_seen_s > self.config.lost_timeout_s:
                return self._give_up(f"lost the bar ({self.tracker.failure})")
            return self._hover()
        if not seen and self._last_command is not None:
            # the servo runs at the camera's rate (its error changes with each new image): the
            # command holds between frames, as the autopilot's references hold between updates
            self._advance(t)
            if self.finished:
                return self._hover()
            if self._last_command is not None:  # (a new phase computes its command now)
                return self._last_command
        if self.path is None:
            self._start_path(state, t)
        T_bar_target = self._reference(t)
        T_ee_bar = inv_T(T_bar_target)
        cp_cam = carried_points(self.robot, state.q, self.T_cam_base, T_ee_bar, self.points_bar, with_jacobian=False)
        self.image_error_px = self._image_error_px(cp_cam)
        if self.config.record_errors:  # what the skill saw and where it wants it, for the video
            self.overlays += [
                {"camera": self.config.camera, "t_capture_s": self.obs.t_capture_s, "kind": "points", "data": self.obs.uv.tolist()},
                {"camera": self.config.camera, "t_capture_s": self.obs.t_capture_s, "kind": "targets",
                 "data": self.camera.xy_to_uv(cp_cam.xy).tolist()}]
        view = self._level_view(state, self.obs, T_ee_bar, inv_T(self._reference(t + REFERENCE_RATE_DT)))
        if view is None:  # no usable view this frame: hover until the next one
            self.views_rejected += 1
            self._last_command = None
            return self._hover()
        xi, task_errors = self.servo(state, view, T_bar_target)
        self._record(t, task_errors)
        self._advance(t)
        gripper = 0.0 if self.phase == "close" else 1.0
        self._last_command = self._command(xi, view.R_world_level, gripper)
        return self._last_command

    # ------------------------------------------------------------------ what subclasses implement
    def servo(self, state: ArmState, view: LevelView, T_bar_target: np.ndarray):
        """``(xi (n + 4,) = (q' rad/s, v m/s level frame, omega_z rad/s), {task: |error|})``."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the virtual camera
    def _attitude_at(self, t_s: float) -> np.ndarray:
        """The recorded attitude nearest ``t_s`` (a frame's capture)."""
        return min(self.attitudes, key=lambda a: abs(a[0] - t_s))[1]

    def _level_view(self, state: ArmState, obs: BarObservation, T_ee_bar: np.ndarray,
                    T_ee_bar_next: np.ndarray | None = None) -> LevelView | None:
        """The target and the carried points in the virtual camera (module doc); None when a
        point would be behind (or within 5 cm of) the virtual camera's centre."""
        T_virtual_body = inv_T(self.T_body_cam)
        _, R_tilt_cap = split_attitude(self._attitude_at(obs.t_capture_s))
        R_world_level, R_tilt = split_attitude(state.base.R_world_body)
        tilt_cap, tilt_now = np.eye(4), np.eye(4)
        tilt_cap[:3, :3], tilt_now[:3, :3] = R_tilt_cap, R_tilt
        # the target: the detected points turned into the virtual camera with the capture's tilt
        T_level_cam = tilt_cap @ self.T_body_cam
        T_level_bar = T_level_cam @ obs.T_cam_bar
        p_v = transform_points(T_virtual_body @ T_level_bar, self.points_bar)
        if np.any(p_v[:, 2] <= 0.05):
            return None  # the virtual camera would see the bar behind or at it (a strong tilt)
        xy_o, Z_o = p_v[:, :2] / p_v[:, 2:], p_v[:, 2]
        L_o = point_interaction_matrix(xy_o, Z_o) @ self.V_cam_body
        L_o[:, 3:5] = 0.0  # the virtual camera turns with the yaw rate only
        # the carried points hang from the tilted body, now
        T_level_base = tilt_now @ self.T_body_base
        cp = carried_points(self.robot, state.q, T_virtual_body @ T_level_base, T_ee_bar, self.points_bar)
        if np.any(cp.p_cam[:, 2] <= 0.05):
            return None  # the target pose would put the carried points behind the camera
        p_level = transform_points(T_level_base @ fk(self.robot, state.q), transform_points(T_ee_bar, self.points_bar))
        R_vl = T_virtual_body[:3, :3]
        rows = []
        for (x, y), Z, p in zip(cp.xy, cp.p_cam[:, 2], p_level, strict=True):
            # a tilt rate (omega_x, omega_y) moves a point of the body by omega x p (level frame)
            dp = R_vl @ (-skew(p))[:, :2]
            rows.append(np.array([[1.0, 0.0, -x], [0.0, 1.0, -y]]) @ dp / Z)
        ref_rate = np.zeros(cp.xy.size)
        if T_ee_bar_next is not None:  # the carried points' rate along the reference path
            nxt = carried_points(self.robot, state.q, T_virtual_body @ T_level_base, T_ee_bar_next, self.points_bar,
                                 with_jacobian=False)
            ref_rate = (nxt.xy - cp.xy).ravel() / REFERENCE_RATE_DT
        return LevelView(xy_o=xy_o, Z_o=Z_o, L_o=L_o, T_level_bar=T_level_bar, carried=cp,
                         L_tilt=np.vstack(rows), R_world_level=R_world_level, ref_rate=ref_rate,
                         T_level_base=T_level_base)

    # ------------------------------------------------------------------ shared machinery
    def _see(self, frames: Sequence[Frame], t: float) -> bool:
        """Observe the newest new frame; True when it showed the bar."""
        mine = [f for f in frames if f.camera_name == self.config.camera and f.index > self.newest_index]
        if not mine:
            return False
        f = max(mine, key=lambda f: f.index)  # the newest; older or repeated frames are skipped
        self.newest_index = f.index
        if self.phase in ("lift", "hold"):
            return False
        R_world_cam = self._attitude_at(f.t_capture_s) @ self.T_body_cam[:3, :3]
        obs = self.tracker.observe(f, up_cam=R_world_cam.T @ np.array([0.0, 0.0, 1.0]))
        if obs is None:
            return False
        self.obs, self.last_seen_s = obs, t
        return True

    def _start_path(self, state: ArmState, t: float) -> None:
        """The reference path from the gripper's pose relative to the bar now to the pre-grasp."""
        T_bar_ee = inv_T(self.obs.T_cam_bar) @ self.T_cam_base @ fk(self.robot, state.q)
        T_pre = self.T_bar_grasp.copy()
        T_pre[2, 3] += self.config.pregrasp_height_m
        length = float(np.linalg.norm(T_pre[:3, 3] - T_bar_ee[:3, 3]))
        duration = max(self.config.approach_min_s, length / self.config.approach_speed_mps)
        rots = Rotation.from_matrix(np.stack([T_bar_ee[:3, :3], T_pre[:3, :3]]))
        self.path = (t, duration, T_bar_ee[:3, 3].copy(), T_pre[:3, 3].copy(), Slerp([0.0, 1.0], rots))

    def _reference(self, t: float) -> np.ndarray:
        """The target pose of the grasp centre in the bar frame at ``t`` (module doc)."""
        T = self.T_bar_grasp.copy()
        h = self.config.pregrasp_height_m
        if self.phase == "approach":
            t0, duration, p0, p1, slerp = self.path
            u = _min_jerk((t - t0) / duration)
            T[:3, :3] = slerp([u]).as_matrix()[0]
            T[:3, 3] = (1.0 - u) * p0 + u * p1
        elif self.phase == "descend":
            T[2, 3] += h * (1.0 - _min_jerk((t - self.phase_t0) / self.config.descend_s))
        return T

    def _image_error_px(self, cp: CarriedPoints) -> float:
        uv_r = self.camera.xy_to_uv(cp.xy)
        return float(np.sqrt(np.mean(np.sum((uv_r - self.obs.uv) ** 2, axis=1))))

    def _advance(self, t: float) -> None:
        c = self.config
        in_phase = t - self.phase_t0
        if self.phase == "close":
            if in_phase >= c.close_s:
                self._enter("lift", t)
            return
        if self.phase == "approach":
            settled = self.path is not None and t >= self.path[0] + self.path[1]
        else:
            settled = self.phase != "descend" or in_phase >= c.descend_s
        threshold = c.converge_px if self.phase == "approach" else c.grasp_converge_px
        if settled and self.image_error_px < threshold:
            self.converged_since = t if self.converged_since is None else self.converged_since
        else:
            self.converged_since = None
        if self.converged_since is not None and t - self.converged_since >= c.settle_s:
            if self.phase == "approach":
                self._enter("descend", t)
            else:
                self.t_converged_s, self.final_image_error_px = t, self.image_error_px
                self._enter("close", t)
        elif self.phase == "approach" and t > c.approach_timeout_s:
            self._give_up(f"the pre-grasp pose was not reached in {c.approach_timeout_s:.0f} s "
                          f"(image error {self.image_error_px:.1f} px)")
        elif self.phase == "descend" and in_phase > c.descend_s + c.grasp_timeout_s:
            self._give_up(f"the grasp pose was not reached (image error {self.image_error_px:.1f} px)")

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.phase_t0, self.converged_since = phase, t, None
        self._last_command = None  # the next cycle computes the new phase's command
        self.phases.append((t, phase))
        log.debug("%s: %s at %.2f s", self.name, phase, t)

    def _give_up(self, reason: str) -> JointCommand:
        self.failure, self.finished = reason, True
        return self._hover()

    def _hover(self) -> JointCommand:
        return JointCommand(qd=np.zeros(self.robot.n), gripper=0.0 if self.phase == "close" else 1.0)

    def _lift_or_hold(self, t: float) -> JointCommand:
        if self.phase == "lift" and t - self.phase_t0 >= self.config.lift_s:
            self._enter("hold", t)
        vz = self.config.lift_speed_mps if self.phase == "lift" else 0.0
        return JointCommand(qd=np.zeros(self.robot.n), gripper=0.0, base=BaseCommand(np.array([0.0, 0.0, vz]), 0.0))

    def _command(self, xi: np.ndarray, R_world_level: np.ndarray, gripper: float) -> JointCommand:
        c, n = self.config, self.robot.n
        qd, v, wz = xi[:n], xi[n:n + 3], float(xi[n + 3])
        scale = max(1.0, float(np.max(np.abs(qd))) / c.qd_max, float(np.linalg.norm(v)) / c.v_max_mps,
                    abs(wz) / c.yaw_rate_max)
        qd, v, wz = qd / scale, v / scale, wz / scale
        return JointCommand(qd=qd, gripper=gripper, base=BaseCommand(R_world_level @ v, wz))

    def omega_bar(self, state: ArmState) -> np.ndarray:
        """(2,) the roll and pitch rates the laws feed forward (zeros unless
        ``tilt_rate_feedforward``), rad/s."""
        w = np.asarray(state.base.omega_body, dtype=float)[:2]
        return w if self.config.tilt_rate_feedforward else np.zeros(2)

    @property
    def D(self) -> np.ndarray:
        """(n + 4,) the diagonal of the weighting ``D`` (config doc)."""
        return np.concatenate([np.full(self.robot.n, self.config.joint_weight), np.ones(4)])

    def cog(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The arm's centre-of-gravity offset ``t_bar`` (2,) in the body frame (m) and its
        Jacobian ``J_t`` (2, n) (task 3)."""
        c, J = center_of_mass(self.robot, q)
        R, p = self.T_body_base[:3, :3], self.T_body_base[:3, 3]
        return (R @ c + p)[:2], (R @ J)[:2]

    def _record(self, t: float, task_errors: dict[str, float]) -> None:
        if not self.config.record_errors:
            return
        self.errors["t_s"].append(t)
        for k, v in {"image_error_px": self.image_error_px, **task_errors}.items():
            self.errors.setdefault(k, []).append(float(v))

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "phases": self.phases,
            "t_converged_s": self.t_converged_s,
            "final_image_error_px": self.final_image_error_px,
            "views_rejected": self.views_rejected,
        }
        if self.failure:
            out[ReportKey.FAILURE_REASON] = self.failure
        if self.config.record_errors:
            out["task_errors"] = self.errors
            out[ReportKey.OVERLAYS] = self.overlays
        return out
