"""The first stage of a grasp (papers/001 Sec. II): bring the object the person points at into
the eye-in-hand camera's view.

A first stage is a small state machine the grasp skills run before their own approach: it asks
the person for a click (``SkillContext.user``), moves the arm, and ends with a
:class:`FirstStageResult` that says whether it succeeded, when, with how many clicks, and what it
learned about the object (its pixel in the last eye-in-hand frame, a box around it, a 3-D point
where the method measures one).

Stages: ``none`` (the object is assumed to be in the eye-in-hand view already, as the paper's
Sec. III assumes after Sec. II; the person clicks on it in that view), ``panoramic``
(:class:`PanoramicStage`, Sec. II.A: a click in the panorama, eqs. 1-2 and a vertical centring)
and ``epipolar`` (:class:`EpipolarStage`, Sec. II.B: a click in the wide view, eq. 3's epipolar
line scanned by eq. 5's redundant servo, SIFT depth votes, the object brought into view).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...camera.epipolar import depth_on_ray
from ...robot.kinematics import fk, jacobian, link_frames
from ...runtime import ArmState, Frame, JointCommand, SkillContext, StateHistory
from ...servo.panoramic import (
    click_ray_camera_pitch,
    first_joint_target_from_angle,
    panoramic_joint_delta,
    vertical_centring_pitch_rate,
)
from ...servo.redundant import ScanGains, epipolar_scan_twist
from ...spatial import inv_T, look_at_R, make_T
from ...vision.depth_voting import DepthVoter, DepthVotingConfig
from .motion import ArmModel, MotionSequence, MoveJoints, ik_tcp, smooth_qd

__all__ = [
    "FIRST_STAGES",
    "EpipolarConfig",
    "EpipolarStage",
    "FirstStage",
    "FirstStageResult",
    "NoFirstStage",
    "PanoramicConfig",
    "PanoramicStage",
    "camera_twist_to_qd",
    "make_first_stage",
]


@dataclass
class FirstStageResult:
    """What a first stage ends with.

    success : the object is believed to be in the eye-in-hand view.
    reason : why not (or "ok").
    t_end_s : when the stage ended, s.
    clicks : how many clicks the person gave.
    uv_hand : (2,) the object's pixel in the eye-in-hand camera's last frame, or None.
    box_hand : (2, 2) opposite corners of a box around it in that frame, px, or None.
    p_world : (3,) a point on the object in the world, m, where the stage measured one.
    info : anything else worth reporting (JSON-friendly).
    """

    success: bool
    reason: str
    t_end_s: float
    clicks: int = 0
    uv_hand: np.ndarray | None = None
    box_hand: np.ndarray | None = None
    p_world: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        def lst(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()

        return {"success": self.success, "reason": self.reason, "t_end_s": self.t_end_s, "clicks": self.clicks,
                "uv_hand": lst(self.uv_hand), "box_hand": lst(self.box_hand), "p_world": lst(self.p_world), **self.info}


class FirstStage:
    """The protocol of a first stage: :meth:`reset`, then :meth:`step` every control period until
    :attr:`result` is set (the step that sets it returns the last command)."""

    name = "first-stage"

    def reset(self, context: SkillContext) -> None:
        self.ctx = context
        self.result: FirstStageResult | None = None
        self._qd_prev: np.ndarray | None = None  # the last servo velocity commanded (see _smooth)

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        raise NotImplementedError

    def _smooth(self, qd: np.ndarray) -> np.ndarray:
        """A servo's joint velocity through :func:`~vismanip.skills.grasp.motion.smooth_qd` (the
        arm's limits, from the last one this stage commanded)."""
        prev = self._qd_prev
        prev = np.zeros_like(qd) if prev is None or prev.shape != qd.shape else prev
        self._qd_prev = smooth_qd(qd, prev, self.ctx.robot, self.ctx.control_period_s)
        return self._qd_prev


class NoFirstStage(FirstStage):
    """``none``: the person clicks on the object in the first eye-in-hand frame; no motion."""

    name = "none"

    def reset(self, context: SkillContext) -> None:
        super().reset(context)
        self.hand_camera = context.extras.get("grasp", {}).get("hand_camera", "hand")

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        hold = JointCommand(q=state.q, qd=np.zeros_like(state.q))
        frame = next((f for f in reversed(frames) if f.camera_name == self.hand_camera), None)
        if frame is None or self.result is not None:
            return hold
        user = self.ctx.user
        uv = user.click(frame, 1) if user is not None else None
        if uv is None:
            self.result = FirstStageResult(False, "no click", state.t_s)
        else:
            self.result = FirstStageResult(True, "ok", state.t_s, clicks=1, uv_hand=uv[0])
        return hold


#: name -> class of the shipped first stages
FIRST_STAGES: dict[str, type[FirstStage]] = {"none": NoFirstStage}


def make_first_stage(name: str) -> FirstStage:
    """A new first stage called ``name`` (one of :data:`FIRST_STAGES`)."""
    if name not in FIRST_STAGES:
        raise ValueError(f"first_stage: expected one of {sorted(FIRST_STAGES)}, got {name!r}")
    return FIRST_STAGES[name]()


# ---------------------------------------------------------------------------------------------
# shared pieces of the two stages of Sec. II


def camera_twist_to_qd(spec, q: np.ndarray, T_ee_cam: np.ndarray, v_cam: np.ndarray, q_mid: np.ndarray,
                       damping: float = 0.02, k_posture: float = 0.5, qd_frac: float = 0.4) -> np.ndarray:
    """Joint velocities (n,) rad/s that give the eye-in-hand camera the twist ``v_cam`` (6,)
    (m/s, rad/s, in its optical frame): damped least squares on the Jacobian of the camera's
    centre (``robot.kinematics.jacobian`` with ``p_ee`` = the camera centre), plus a posture
    term toward ``q_mid`` in its null space (the redundancy of the 7-joint arm), scaled so that
    no joint exceeds ``qd_frac`` of its limit (the world's filter clips anyway)."""
    T_base_cam = fk(spec, q) @ T_ee_cam
    R = T_base_cam[:3, :3]
    tw = np.concatenate([R @ v_cam[:3], R @ v_cam[3:]])
    J = jacobian(spec, q, p_ee=T_ee_cam[:3, 3])
    JJt = J @ J.T + damping**2 * np.eye(6)
    J_pinv = J.T @ np.linalg.inv(JJt)
    qd = J_pinv @ tw + (np.eye(spec.n) - J_pinv @ J) @ (k_posture * (q_mid - q))
    lim = qd_frac * np.asarray(spec.qd_max, dtype=float)
    s = float(np.max(np.abs(qd) / lim))
    return qd / s if s > 1.0 else qd


class _Eye:
    """Forward kinematics of the eye-in-hand camera and the joint-state log (runtime.StateHistory)
    to look up its pose at a frame's capture time."""

    def __init__(self, ctx: SkillContext, hand_camera: str) -> None:
        info = ctx.cameras.get(hand_camera)
        if info is None or info.T_ee_cam is None:
            raise ValueError(f"first stage: needs the eye-in-hand camera {hand_camera!r} with its T_ee_cam, "
                             f"have {sorted(ctx.cameras)}")
        self.spec, self.T_world_base = ctx.robot, np.asarray(ctx.T_world_base, dtype=float)
        self.T_ee_cam, self.camera = np.asarray(info.T_ee_cam, dtype=float), info.camera
        self.arm = ArmModel(ctx.robot, self.T_world_base, self.T_ee_cam, ctx.control_period_s)
        self.history = StateHistory()

    def T_world_cam(self, q: np.ndarray) -> np.ndarray:
        return self.T_world_base @ fk(self.spec, q) @ self.T_ee_cam

    def T_world_cam_at(self, t_s: float) -> np.ndarray:
        return self.T_world_cam(self.history.q_at(t_s))

    def look_pose(self, eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
        """``T_world_cam`` (4, 4) at ``eye`` looking at ``target`` (world, m)."""
        return make_T(look_at_R(np.asarray(eye, float), np.asarray(target, float), np.asarray(up, float)), eye)


def _hold(state: ArmState) -> JointCommand:
    return JointCommand(q=state.q, qd=np.zeros_like(state.q))


def _latest(frames: Sequence[Frame], name: str) -> Frame | None:
    return next((f for f in reversed(frames) if f.camera_name == name), None)


def _colour_ref(img: np.ndarray, uv: np.ndarray, r: int) -> np.ndarray:
    """Mean RGB (3,) of the disc of radius ``r`` px around ``uv`` in ``img`` (H, W, 3)."""
    h, w = img.shape[:2]
    vv, uu = np.mgrid[-r:r + 1, -r:r + 1]
    keep = uu**2 + vv**2 <= r * r
    u = np.clip(np.rint(uv[0]) + uu[keep], 0, w - 1).astype(int)
    v = np.clip(np.rint(uv[1]) + vv[keep], 0, h - 1).astype(int)
    return img[v, u].reshape(-1, 3).astype(float).mean(axis=0)


def _colour_along(img: np.ndarray, uv: np.ndarray, r: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Mean RGB (N, 3) of the (2r+1)^2 box around each pixel ``uv`` (N, 2), and whether each
    box lies inside the image (N,)."""
    h, w = img.shape[:2]
    inside = np.isfinite(uv).all(axis=1)
    inside &= (uv[:, 0] >= r) & (uv[:, 0] <= w - 1 - r) & (uv[:, 1] >= r) & (uv[:, 1] <= h - 1 - r)
    out = np.zeros((len(uv), 3))
    if inside.any():
        ui = np.rint(uv[inside, 0]).astype(int)
        vi = np.rint(uv[inside, 1]).astype(int)
        acc = np.zeros((len(ui), 3))
        for dv in range(-r, r + 1):
            for du in range(-r, r + 1):
                acc += img[vi + dv, ui + du]
        out[inside] = acc / (2 * r + 1) ** 2
    return out, inside


def _project(T_world_cam: np.ndarray, camera, p_world: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of world points (N, 3) in a camera (NaN behind it)."""
    p = (p_world - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([camera.fx * p[:, 0] / p[:, 2] + camera.cx, camera.fy * p[:, 1] / p[:, 2] + camera.cy])
    uv[p[:, 2] <= 0.02] = np.nan
    return uv


# ---------------------------------------------------------------------------------------------
# II.A: the panoramic click


@dataclass(frozen=True)
class PanoramicConfig:
    """Figures of :class:`PanoramicStage` (lengths in the arm's base frame, m).

    r_cam_m, h_cam_m : the look-out posture: the eye-in-hand camera's centre at this horizontal
        distance from the joint-1 axis and this height above the base.
    z_click_m : the prior height of the clicked point above the support plane (the base's
        plane: the arm stands on the table), m, that turns the click's elevation into a range
        for the open-loop pitch (``servo.panoramic.click_ray_camera_pitch``).
    lambda_ : gain of the closed-loop vertical centring, 1/s.
    centre_tol : |y| (normalised row) at which the centring stops.
    centre_max_s : longest closed-loop centring, s.
    colour_max : largest RGB distance (0-255 units) of a hand-view match to the clicked colour.
    move_scale : the joint move's fraction of the arm's limits.
    """

    r_cam_m: float = 0.35
    h_cam_m: float = 0.50
    z_click_m: float = 0.06
    lambda_: float = 3.0
    centre_tol: float = 0.03
    centre_max_s: float = 2.0
    colour_max: float = 45.0
    move_scale: float = 0.5


class PanoramicStage(FirstStage):
    """``panoramic`` (papers/001 Sec. II.A): one click in the panorama; eqs. 1-2 turn joint 1 so
    that the eye-in-hand camera faces the clicked direction; then the vertical centring the
    paper's users asked for.

    Design (ours where the paper is silent):

    1. The click's column gives the first-joint motion by eq. 1 (``panoramic_joint_delta``, the
       panorama's azimuth decreasing to the right: direction -1; ``x_q0`` = the column of link 1's
       x axis, constant since the rig turns with joint 1); its row gives the ray's elevation.
    2. Look-out posture (the paper's "optical axis aligned with the line through the two optical
       centres"): the camera at ``r_cam_m`` from the joint-1 axis, ``h_cam_m`` high, its optical
       axis in the vertical plane through the axis, pitched at the click ray's point at the range
       the elevation gives for a point ``z_click_m`` above the support plane (vertical law 1,
       open loop). IK at the arm's current azimuth, then eq. 2 sets joint 1
       (``first_joint_target_from_angle`` with q_c the camera centre's azimuth).
    3. Closed-loop vertical centring (vertical law 2, ``vertical_centring_pitch_rate``): in each
       hand frame the clicked ray is sampled, projected (it is the image's centre column) and
       the object found on it as the pixel whose colour is nearest the clicked panorama
       region's mean colour; the camera's pitch rate (through the arm Jacobian) drives its row
       to the centre.
    """

    name = "panoramic"

    def __init__(self, config: PanoramicConfig | None = None) -> None:
        self.config = config or PanoramicConfig()

    def reset(self, context: SkillContext) -> None:
        super().reset(context)
        g = context.extras.get("grasp", {})
        self.eye = _Eye(context, g.get("hand_camera", "hand"))
        self.hand_camera = g.get("hand_camera", "hand")
        pano = [c for c in context.cameras.values() if getattr(c, "panorama", None) is not None]
        if not pano:
            raise ValueError(f"first stage 'panoramic': no panoramic camera among {sorted(context.cameras)}")
        self.pano = pano[0]
        self.phase, self.info = "click", {}
        self.motion: MotionSequence | None = None
        self.q_ref: np.ndarray | None = None
        self.omega, self.t_phase, self.t_seen = 0.0, 0.0, 0.0
        self.uv_hand: np.ndarray | None = None

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        self.eye.history.append(state)
        if self.result is not None:
            return _hold(state) if self.q_ref is None else JointCommand(q=self.q_ref, qd=np.zeros_like(self.q_ref))
        if self.phase == "click":
            return self._click(state, frames)
        if self.phase == "move":
            cmd = self.motion.step(state.t_s, state)
            if self.motion.failure:
                self.result = FirstStageResult(False, self.motion.failure, state.t_s, 1, info=self.info)
            elif self.motion.done:
                self.phase, self.t_phase, self.t_seen = "centre", state.t_s, state.t_s
                self.q_ref = self.motion.phases[-1].q_target.copy()
                self.info["move_s"] = state.t_s - self.info["t_click_s"]
            return cmd
        return self._centre(state, frames)

    def _click(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        f = _latest(frames, self.pano.name)
        if f is None:
            return _hold(state)
        uv = self.ctx.user.click(f, 1) if self.ctx.user is not None else None
        if uv is None:
            self.result = FirstStageResult(False, "no click", state.t_s)
            return _hold(state)
        self.info.update({"t_click_s": state.t_s, "click_uv_pano": uv[0].tolist()})
        self._last_pano = f.rgb
        q_target, why = self._target(uv[0], self.eye.history.q_at(f.t_capture_s), state.q)
        if q_target is None:
            self.result = FirstStageResult(False, why, state.t_s, 1, info=self.info)
            return _hold(state)
        self.motion = MotionSequence(self.eye.arm, [MoveJoints(q_target, scale=self.config.move_scale, name="turn")])
        self.phase = "move"
        return self.motion.step(state.t_s, state)

    def _target(self, uv: np.ndarray, q_cap: np.ndarray, q_now: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Eqs. 1-2 and the open-loop vertical law: the joint target of the look-out (class doc)."""
        cfg, m, spec = self.config, self.pano.panorama, self.eye.spec
        T_base_pano = link_frames(spec, q_cap)[0] @ self.pano.T_link1_cam
        d = T_base_pano[:3, :3] @ m.pixel_to_ray(uv)
        el = math.atan2(d[2], math.hypot(d[0], d[1]))
        x1 = np.linalg.inv(self.pano.T_link1_cam[:3, :3]) @ np.array([1.0, 0.0, 0.0])  # link1's x in pano
        x_q0 = float(m.azimuth_to_column(math.atan2(x1[1], x1[0])))
        dq = panoramic_joint_delta(float(uv[0]), x_q0, m.width, direction=m.rad_per_px * m.width / (2 * math.pi))  # eq. 1
        phi = float(q_cap[0]) + dq  # the click's azimuth in the base frame
        h_p = float(T_base_pano[2, 3])
        rho = (h_p - cfg.z_click_m) / math.tan(-el) if el < -0.02 else 0.6
        rho = float(np.clip(rho, cfg.r_cam_m + 0.08, 1.2))
        pitch = click_ray_camera_pitch(el, cfg.r_cam_m, h_p, cfg.h_cam_m, rho)  # vertical law 1
        psi = float(q_cap[0])
        a = np.array([math.cos(psi), math.sin(psi), 0.0])
        eye_b = cfg.r_cam_m * a + np.array([0.0, 0.0, cfg.h_cam_m])
        look_b = eye_b + np.array([a[0] * math.cos(pitch), a[1] * math.cos(pitch), -math.sin(pitch)])
        T_wb = self.eye.T_world_base
        eye_w, look_w = (T_wb @ np.append(eye_b, 1.0))[:3], (T_wb @ np.append(look_b, 1.0))[:3]
        res = ik_tcp(self.eye.arm, self.eye.look_pose(eye_w, look_w), q_now)
        self.info.update({"elevation_rad": el, "delta_q_rad": dq, "click_azimuth_rad": phi,
                          "ray_azimuth_rad": math.atan2(d[1], d[0]), "range_prior_m": rho, "pitch_rad": pitch})
        if not res.success:
            return None, f"the look-out posture is out of reach ({res.reason})"
        q_L = res.q.copy()
        c = (fk(spec, q_L) @ self.eye.T_ee_cam)[:3, 3]
        q_c = math.atan2(c[1], c[0])  # the camera centre's azimuth, same zero and sense as joint 1
        q_L[0] = first_joint_target_from_angle(q_L[0], phi - q_L[0], q_c)  # eq. 2
        self.info["q1_target_rad"] = float(q_L[0])
        if not spec.q_min[0] <= q_L[0] <= spec.q_max[0]:
            return None, f"joint 1 would leave its range ({q_L[0]:.2f} rad)"
        T_wp = T_wb @ T_base_pano
        self._ray = (T_wp[:3, 3].copy(), T_wb[:3, :3] @ d)
        self._ref = _colour_ref(self._last_pano, uv, 3)
        return q_L, ""

    def _find(self, f: Frame) -> np.ndarray | None:
        """The object's pixel in a hand frame: on the click ray's image, the sample whose colour
        is nearest the clicked one (class doc, 3), or None."""
        o, d = self._ray
        pts = o + np.linspace(0.15, 1.4, 250)[:, None] * d
        uv = _project(self.eye.T_world_cam_at(f.t_capture_s), f.camera, pts)
        col, inside = _colour_along(f.rgb.astype(float), uv)
        if not inside.any():
            return None
        dist = np.where(inside, np.linalg.norm(col - self._ref, axis=1), np.inf)
        k = int(np.argmin(dist))
        return uv[k] if dist[k] <= self.config.colour_max else None

    def _centre(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        """Vertical law 2: the pitch rate that centres the object's row (class doc, 3)."""
        cfg = self.config
        f = _latest(frames, self.hand_camera)
        if f is not None and f.t_capture_s >= self.t_phase:
            uv = self._find(f)
            if uv is not None:
                self.t_seen, self.uv_hand = state.t_s, uv
                y = (uv[1] - f.camera.cy) / f.camera.fy
                self.info.setdefault("row_error_start", float(y))
                self.info["row_error_end"] = float(y)
                self.omega = vertical_centring_pitch_rate(y, cfg.lambda_) if abs(y) > cfg.centre_tol else 0.0
                if self.omega == 0.0:
                    return self._finish(state, "ok")
            else:
                self.omega = 0.0
        if state.t_s - self.t_phase >= cfg.centre_max_s:
            return self._finish(state, "ok")
        qd = camera_twist_to_qd(self.eye.spec, self.q_ref, self.eye.T_ee_cam, np.array([0, 0, 0, self.omega, 0, 0.0]),
                                self.q_ref, k_posture=0.0)
        qd = self._smooth(qd)
        self.q_ref = self.q_ref + qd * self.ctx.control_period_s
        return JointCommand(q=self.q_ref.copy(), qd=qd)

    def _finish(self, state: ArmState, reason: str) -> JointCommand:
        self.info["centre_s"] = state.t_s - self.t_phase
        self.info["seen_in_hand"] = self.uv_hand is not None
        self.result = FirstStageResult(True, reason, state.t_s, 1, uv_hand=self.uv_hand, info=self.info)
        # the last servo velocity: whoever takes over decelerates from it within the limits
        qd = np.zeros_like(self.q_ref) if self._qd_prev is None else self._qd_prev.copy()
        return JointCommand(q=self.q_ref.copy(), qd=qd)


# ---------------------------------------------------------------------------------------------
# II.B: the eye-to-hand click


@dataclass(frozen=True)
class EpipolarConfig:
    """Figures of :class:`EpipolarStage`.

    depth_range_m : (min, max) depth of the object along the click's ray in the wide camera, m
        (the vote's range; the scan sweeps the image centre over it).
    pan_rate : scan speed of eq. 5's secondary task (``mode = "pan"``), rad/s.
    lambda1 : gain of eq. 5's primary task (the line horizontal and centred), 1/s.
    align_tol, align_max_s : the primary error |e1| at which the scan starts, and the longest
        alignment, s.
    scan_max_s : longest sweep each way, s.
    region_radius_px : the clicked region (SIFT reference) radius, px.
    colour_sigma : RGB distance (0-255 units) of the photo-consistency likelihood.
    standoff_m : the final view: the camera this far above the voted point, looking down, m.
    move_scale : the final joint move's fraction of the arm's limits.
    """

    depth_range_m: tuple[float, float] = (0.6, 2.0)
    pan_rate: float = 0.35
    lambda1: float = 2.0
    align_tol: float = 0.1
    align_max_s: float = 1.5
    scan_max_s: float = 3.5
    region_radius_px: float = 30.0
    colour_sigma: float = 20.0
    standoff_m: float = 0.35
    move_scale: float = 0.5


class EpipolarStage(FirstStage):
    """``epipolar`` (papers/001 Sec. II.B): one click in the calibrated wide eye-to-hand view.

    1. Eq. 3: with ``T_c2_c1`` from calibration (``Frame.T_world_cam``) and forward kinematics,
       the click's epipolar line in the eye-in-hand view (the image of its 3-D ray).
    2. Eq. 5 (``servo.redundant.epipolar_scan_twist``, ``mode = "pan"``): the primary task keeps
       the line horizontal and centred, the secondary pans the view along it: first toward the
       near end of ``depth_range_m``, then to the far end (the image centre's depth on the ray by
       ``camera.epipolar.depth_on_ray``). The camera twist becomes joint velocities through the
       arm Jacobian (:func:`camera_twist_to_qd`).
    3. Sec. II.B.2: every eye-in-hand frame of the scan votes (``vision.depth_voting.DepthVoter``:
       SIFT matches of the clicked region, each a depth on the ray); the posterior's mode is the
       object's depth. Where the clicked region has no SIFT keypoint or too few votes (a plain
       object; the paper's method needs texture), our fallback is photo-consistency along the
       ray: each depth's point projected in every scan view, scored by how close its colour is to
       the clicked colour; the best-scoring depth (the middle of the best run) wins.
    4. The object into the view: the camera moved (IK, joint move) ``standoff_m`` above the
       voted point, looking down.
    """

    name = "epipolar"

    def __init__(self, config: EpipolarConfig | None = None) -> None:
        self.config = config or EpipolarConfig()

    def reset(self, context: SkillContext) -> None:
        super().reset(context)
        g = context.extras.get("grasp", {})
        self.hand_camera, self.wide_camera = g.get("hand_camera", "hand"), g.get("wide_camera", "wide")
        self.eye = _Eye(context, self.hand_camera)
        self.phase, self.info = "click", {}
        self.q_ref: np.ndarray | None = None
        self.q_mid = None
        self.views: list[tuple[np.ndarray, np.ndarray]] = []
        self.motion: MotionSequence | None = None

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        self.eye.history.append(state)
        if self.result is not None:
            return JointCommand(q=self.q_ref, qd=np.zeros_like(self.q_ref)) if self.q_ref is not None else _hold(state)
        if self.phase == "click":
            return self._click(state, frames)
        if self.phase == "move":
            cmd = self.motion.step(state.t_s, state)
            if self.motion.failure or self.motion.done:
                self.q_ref = self.motion.phases[-1].q_target.copy()
                self.info["move_s"] = state.t_s - self.t_phase
                ok = not self.motion.failure
                self.result = FirstStageResult(ok, "ok" if ok else self.motion.failure, state.t_s, 1, uv_hand=self._uv_end,
                                               p_world=self.p_world, info=self.info)
            return cmd
        self._collect(frames)
        return self._scan(state)

    def _click(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        f = _latest(frames, self.wide_camera)
        if f is None:
            return _hold(state)
        if f.T_world_cam is None:
            self.result = FirstStageResult(False, f"the wide camera {self.wide_camera!r} is not calibrated", state.t_s)
            return _hold(state)
        uv = self.ctx.user.click(f, 1) if self.ctx.user is not None else None
        if uv is None:
            self.result = FirstStageResult(False, "no click", state.t_s)
            return _hold(state)
        self.T_world_c1, self.cam1, self.uv1 = np.asarray(f.T_world_cam, float), f.camera, uv[0]
        self.xy1 = f.camera.uv_to_xy(uv[0])
        cfg = self.config
        self.voter = DepthVoter(f.rgb, uv[0], f.camera, DepthVotingConfig(region_radius_px=cfg.region_radius_px,
                                                                          depth_range_m=cfg.depth_range_m))
        self.ref_colour = _colour_ref(f.rgb, uv[0], 3)
        self.info.update({"t_click_s": state.t_s, "click_uv_wide": uv[0].tolist(), "n_reference_sift": self.voter.n_reference})
        self.phase, self.t_phase, self.q_ref, self.q_mid = "align", state.t_s, state.q.copy(), state.q.copy()
        return _hold(state)

    def _T_c2_c1(self, q: np.ndarray) -> np.ndarray:
        return inv_T(self.eye.T_world_cam(q)) @ self.T_world_c1

    def _collect(self, frames: Sequence[Frame]) -> None:
        """Each hand frame of the scan votes (class doc, 3)."""
        if self.phase not in ("near", "far"):
            return
        for f in frames:
            if f.camera_name != self.hand_camera or f.rgb is None:
                continue
            T_wc = self.eye.T_world_cam_at(f.t_capture_s)
            self.voter.add_view(f.rgb, f.camera, inv_T(T_wc) @ self.T_world_c1)
            self.views.append((f.rgb, T_wc))
            self.cam2 = f.camera

    def _scan(self, state: ArmState) -> JointCommand:
        """Eq. 5: align, then pan toward the near end, then toward the far end (class doc, 2)."""
        cfg = self.config
        T = self._T_c2_c1(self.q_ref)
        v = {"align": 0.0, "near": -cfg.pan_rate, "far": cfg.pan_rate}[self.phase]
        cmd = epipolar_scan_twist(T, self.xy1, ScanGains(lambda1=cfg.lambda1, lambda2=1.0, v_scan=v, mode="pan"))
        z_c = float(depth_on_ray(T, self.xy1, np.zeros(2)))
        dt = state.t_s - self.t_phase
        lo, hi = cfg.depth_range_m
        e1 = float(np.linalg.norm(cmd.e1))
        if self.phase == "align" and (e1 < cfg.align_tol or dt >= cfg.align_max_s):
            self.info["align_s"], self.info["align_e1"] = dt, e1
            self.phase, self.t_phase = "near", state.t_s
        elif self.phase == "near" and ((np.isfinite(z_c) and 0 < z_c < lo + 0.15) or dt >= cfg.scan_max_s):
            self.phase, self.t_phase = "far", state.t_s
            self.info["near_s"], self.info["near_depth_m"] = dt, z_c
        elif self.phase == "far" and ((np.isfinite(z_c) and z_c > hi - 0.3) or dt >= cfg.scan_max_s):
            self.info["far_s"], self.info["far_depth_m"] = dt, z_c
            return self._decide(state)
        qd = camera_twist_to_qd(self.eye.spec, self.q_ref, self.eye.T_ee_cam, cmd.v_cam, self.q_mid)
        qd = self._smooth(qd)
        self.q_ref = self.q_ref + qd * self.ctx.control_period_s
        return JointCommand(q=self.q_ref.copy(), qd=qd)

    def _photo_depth(self) -> tuple[float, float]:
        """Photo-consistency along the click's ray (class doc, 3): (depth m, score) or (nan, 0)."""
        cfg = self.config
        Z = np.arange(cfg.depth_range_m[0], cfg.depth_range_m[1], 0.005)
        x1 = np.append(self.xy1, 1.0)
        P = (self.T_world_c1[:3, :3] @ (Z[:, None] * x1).T).T + self.T_world_c1[:3, 3]
        score, seen = np.zeros(len(Z)), np.zeros(len(Z))
        for rgb, T_wc in self.views:
            col, inside = _colour_along(rgb.astype(float), _project(T_wc, self.cam2, P), r=1)
            d2 = np.sum((col - self.ref_colour) ** 2, axis=1)
            score += np.where(inside, np.exp(-0.5 * d2 / cfg.colour_sigma**2), 0.0)
            seen += inside
        s = np.where(seen >= 3, score / np.maximum(seen, 1), 0.0)
        if s.max() < 0.3:
            return float("nan"), float(s.max())
        best = s >= 0.9 * s.max()
        k = int(np.argmax(s))  # the run of near-best depths around the best one: its middle
        i, j = k, k
        while i > 0 and best[i - 1]:
            i -= 1
        while j < len(Z) - 1 and best[j + 1]:
            j += 1
        return float(0.5 * (Z[i] + Z[j])), float(s.max())

    def _decide(self, state: ArmState) -> JointCommand:
        """The best depth (SIFT votes, else photo-consistency), then the move to look at it."""
        cfg = self.config
        self.info["scan_s"] = state.t_s - self.info["t_click_s"]
        self.info["scan_views"] = len(self.views)
        est = self.voter.result()
        self.info.update({"sift_success": est.success, "sift_reason": est.reason, "sift_votes": est.n_votes,
                          "sift_depth_m": est.depth_m})
        if est.success:
            Z, method = est.depth_m, "sift"
        else:
            Z, score = self._photo_depth() if self.views else (float("nan"), 0.0)
            method = "colour"
            self.info["colour_score"] = score
        self.info["depth_method"], self.info["depth_m"] = method, Z
        if not np.isfinite(Z):
            self.result = FirstStageResult(False, f"no depth on the click's ray ({est.reason})", state.t_s, 1, info=self.info)
            return JointCommand(q=self.q_ref.copy(), qd=np.zeros_like(self.q_ref))
        p = (self.T_world_c1 @ np.append(Z * np.append(self.xy1, 1.0), 1.0))[:3]
        self.p_world = p
        out = p[:2] - self.eye.T_world_base[:2, 3]
        up = np.append(out / max(np.linalg.norm(out), 1e-9), 0.0)  # the image's top away from the arm
        T_goal = self.eye.look_pose(p + np.array([0.0, 0.0, cfg.standoff_m]), p, up=up)
        res = ik_tcp(self.eye.arm, T_goal, self.q_ref)
        if not res.success:
            self.result = FirstStageResult(False, f"the view above the object is out of reach ({res.reason})", state.t_s, 1,
                                           p_world=p, info=self.info)
            return JointCommand(q=self.q_ref.copy(), qd=np.zeros_like(self.q_ref))
        self._uv_end = _project(self.eye.T_world_cam(res.q), self.eye.camera, p[None])[0]
        # the look move takes over from the scan's reference, moving as it was
        self.motion = MotionSequence(self.eye.arm, [MoveJoints(res.q, scale=cfg.move_scale, name="look")],
                                     q0=self.q_ref, qd0=self._qd_prev)
        self.phase, self.t_phase = "move", state.t_s
        return self.motion.step(state.t_s, state)


#: name -> class of the shipped first stages
FIRST_STAGES.update({"panoramic": PanoramicStage, "epipolar": EpipolarStage})
