"""``grasp-stereo``: the stereovision-based grasp of papers/001 Sec. III-A (the SAM robot).

The chain, stage by stage (Sec. III-A.1-2, Fig. 7):

1. the first stage (:mod:`.first_stage`, option ``first_stage``) brings the object into the
   eye-in-hand view (Sec. II);
2. (ours) the view: the first stage leaves the object somewhere in the eye-in-hand view, not
   necessarily well in the stereo rig's left view (a tall bottle low in the image, by the
   fingers, or outside it). The point the first stage hints at (``FirstStageResult.p_world``,
   else its ``uv_hand`` ray at a prior height above the table) is brought to the left image's
   centre by a minimal rotation of the camera, backed off along the optical axis to
   ``view_distance_m`` (:func:`look_at_point`); the paper assumes the object is in view after
   Sec. II and is silent on this;
3. the person defines a box around the object with two clicks on the left stereo view
   (Sec. III-A.1: "a box surrounding the object [...] in only two image clicks"). Where the
   person cannot click (the object not seen), the camera backs off by ``backoff_m`` and the
   person is asked again (at most ``max_views`` views in all); where the box is badly placed
   (off-centre, cut by the image border, too large) or the model below is too small, the box's
   3-D point is re-centred from ``backoff_m`` farther and the person asked for a new box (ours:
   what a person at the SAM interface would do by hand);
4. the sparse 3-D model: Harris points in the box, their relatives found in the right view by
   KLT with the rig's calibration (the epipolar check), triangulated
   (:mod:`vismanip.vision.sparse_stereo`; its time is reported: the paper's ~100 ms);
5. (ours) the jaw's yaw and a top-down look pose: the paper servos the translation only, so the
   hand keeps the orientation it had; a parallel-jaw gripper grasps a standing object best from
   above, so the hand is first turned to look straight down at the model's centroid, with the
   closing axis across the narrower of the model's two horizontal principal axes (the paper's
   strategy does not align with the object's shape at all -- that is III-B's improvement; this
   is the least the jaw needs), and the model is rebuilt in the box where the first model
   projects in the new view (no new click);
6. the translational approach (Sec. III-A.2): the points are tracked by KLT in both views frame
   to frame, the pose of the model is estimated by stereo virtual visual servoing every frame
   (:func:`vismanip.estimation.stereo_vvs.stereo_vvs_pose`, eq. 4), and the arm's translation
   is servoed, orientation fixed, by ``v = -lambda e`` so that the model's centroid lies on the
   approach axis ``stop_distance_m`` (the paper: 200 mm) from the gripper (hand) frame: the
   exponential decrease of the error of the paper's Fig. 10;
7. the blind forward motion along the approach axis until the optical barrier fires
   (Fig. 7b), plus ``extra_travel_m`` to centre the object between the pads; a safety limit
   on the travel;
8. the force-controlled closing (Fig. 7c, :class:`.motion.CloseHand` with the protocol's force)
   and the protocol's lift, hold and shake (:func:`.protocol.lift_hold_shake`).

Expected failures (no click after ``max_views`` views, too few points after them, lost the
points, the barrier never fired, out of reach) end the skill with ``ReportKey.FAILURE_REASON``; the hand then holds still.
Only textured objects are this method's population (the paper: "can handle textured objects").
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ...config import check_positive, check_range
from ...estimation.stereo_vvs import StereoVVSConfig, stereo_vvs_pose
from ...planning.grasp import tcp_rotation
from ...robot.ik import IKSettings
from ...robot.kinematics import link_frames
from ...runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ...spatial import inv_T, make_T
from ...types import as_vector
from ...vision.sparse_stereo import (
    RectifiedRig,
    SparseStereoConfig,
    StereoKLTTracker,
    StereoRig,
    coarse_disparity,
    sparse_model_calibrated,
    sparse_model_rectified,
)
from ..options import apply_options
from .first_stage import FIRST_STAGES, FirstStage, FirstStageResult, make_first_stage
from .motion import ArmModel, CloseHand, MotionSequence, MoveJoints, Phase, Wait, ik_tcp
from .protocol import lift_hold_shake, protocol_of

__all__ = [
    "ForwardUntilBeam",
    "GraspStereo",
    "GraspStereoConfig",
    "TranslationalServo",
    "box_from_clicks",
    "box_well_placed",
    "clear_yaw",
    "look_at_point",
    "model_yaw",
    "rig_of",
]

log = logging.getLogger(__name__)

# streamed IK: a period's step (<= 0.5 mm) must exceed the tolerance, or the joints never move
_IK_STREAM = IKSettings(max_iterations=20, tol_position_m=1e-6, tol_angle_rad=1e-5)


def _default_first_stage() -> str:
    return "panoramic" if "panoramic" in FIRST_STAGES else "none"


@dataclass(frozen=True)
class GraspStereoConfig:
    """Options of ``grasp-stereo`` (module doc).

    first_stage : the first stage (a name of :data:`.first_stage.FIRST_STAGES`, checked at
        reset); default "panoramic" where it exists, else "none".
    max_points : most Harris points in the box.
    min_model_points : fewest model points to go on.
    min_tracked_points : fewer tracked points than this: "lost the points".
    epipolar_max_px, fb_max_px : the stereo and forward-backward checks of KLT, px (the lab's
        images carry 2 grey levels of noise: looser than the front end's 1 px and 0.5 px).
    look_distance_m : the model's centroid distance from the hand frame along the approach
        axis at the top-down look pose, m.
    top_down : turn the hand to look straight down (module doc, step 4) before the approach;
        False: servo the translation with the first stage's orientation (the paper's case).
    stop_distance_m : where the approach stops: the centroid this far from the hand frame
        along the approach axis, m (Sec. III-A.2: 200 mm from the gripper frame).
    gain : ``lambda`` of ``v = -lambda e``, 1/s.
    max_speed_mps : the servo's speed limit, m/s.
    tol_m : the approach is done when ``|e|`` stays below this for two frames, m.
    servo_timeout_s : longest approach, s.
    forward_speed_mps : speed of the blind forward motion, m/s.
    extra_travel_m : travel after the barrier fires (the object's top to the pads' middle), m.
    max_travel_margin_m : the blind motion goes at most this far past the centroid's depth, m.
    view_distance_m : the left camera's distance from the hinted point at the first view
        (module doc, step 2), m.
    backoff_m : how much farther each new view is (no click, a badly placed box, a small
        model), m.
    max_views : most views the person is asked on (the first included).
    hint_height_m : prior height of the point the first stage hints at by a ray only (the
        panoramic click's, else the hand view's pixel), above the arm's base plane (the arm
        stands on the table), m.
    box_fill_max : a box taller or wider than this fraction of the image is re-viewed from
        farther.
    box_without_first_stage : where the person cannot click in the first stage ("no click"),
        ask for the box on the stereo view from where the arm is (ours; the first stage's own
        score still counts it a failure).
    """

    first_stage: str = _default_first_stage()
    max_points: int = 300
    min_model_points: int = 12
    min_tracked_points: int = 8
    epipolar_max_px: float = 1.5
    fb_max_px: float = 1.0
    look_distance_m: float = 0.36
    top_down: bool = True
    stop_distance_m: float = 0.20
    gain: float = 1.2
    max_speed_mps: float = 0.12
    tol_m: float = 0.004
    servo_timeout_s: float = 8.0
    forward_speed_mps: float = 0.04
    extra_travel_m: float = 0.02
    max_travel_margin_m: float = 0.06
    view_distance_m: float = 0.45
    backoff_m: float = 0.10
    max_views: int = 3
    hint_height_m: float = 0.10
    box_fill_max: float = 0.6
    box_without_first_stage: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.first_stage, str) or not self.first_stage:
            raise ValueError(f"GraspStereoConfig.first_stage: expected a first-stage name, got {self.first_stage!r}")
        for name in ("max_points", "min_model_points", "min_tracked_points", "epipolar_max_px", "fb_max_px",
                     "look_distance_m", "stop_distance_m", "gain", "max_speed_mps", "tol_m", "servo_timeout_s",
                     "forward_speed_mps", "max_travel_margin_m", "view_distance_m", "backoff_m", "max_views",
                     "hint_height_m"):
            check_positive(f"GraspStereoConfig.{name}", getattr(self, name))
        check_range("GraspStereoConfig.extra_travel_m", self.extra_travel_m, 0.0, 0.04)
        check_range("GraspStereoConfig.box_fill_max", self.box_fill_max, 0.1, 1.0)
        if self.min_tracked_points < 3:
            raise ValueError(f"GraspStereoConfig.min_tracked_points: expected >= 3 (the VVS pose), got {self.min_tracked_points}")


# ---------------------------------------------------------------------------------- helpers
def rig_of(context: SkillContext, left: str, right: str) -> tuple[StereoRig, RectifiedRig | None]:
    """The stereo rig of two hand cameras: ``K`` of each and ``T_left_right = inv(T_ee_left) T_ee_right``;
    also the :class:`RectifiedRig` where the pair is already rectified (same intrinsics, the
    right camera along the left one's +x, no rotation), else None."""
    cl, cr = context.cameras[left], context.cameras[right]
    if cl.T_ee_cam is None or cr.T_ee_cam is None:
        raise ValueError(f"grasp-stereo: cameras {left!r} and {right!r} must be hand cameras with T_ee_cam")
    T_lr = inv_T(np.asarray(cl.T_ee_cam, float)) @ np.asarray(cr.T_ee_cam, float)
    rig = StereoRig(cl.camera.K, cr.camera.K, T_lr)
    t = T_lr[:3, 3]
    rect = (np.allclose(cl.camera.K, cr.camera.K, atol=1e-6) and np.allclose(T_lr[:3, :3], np.eye(3), atol=1e-6)
            and t[0] > 0 and abs(t[1]) < 1e-6 and abs(t[2]) < 1e-6)
    if not rect:
        return rig, None
    K = cl.camera.K
    return rig, RectifiedRig(f_px=float(K[0, 0]), cx_px=float(K[0, 2]), cy_px=float(K[1, 2]), baseline_m=float(t[0]))


def box_from_clicks(clicks: np.ndarray) -> np.ndarray:
    """(u_min, v_min, u_max, v_max) of two clicked corners (2, 2) px, in any order.

    >>> box_from_clicks(np.array([[300.0, 80], [120, 200]])).tolist()
    [120.0, 80.0, 300.0, 200.0]
    """
    c = np.asarray(clicks, float)
    if c.shape != (2, 2):
        raise ValueError(f"clicks: expected two corners (2, 2) px, got shape {c.shape}")
    return np.array([c[:, 0].min(), c[:, 1].min(), c[:, 0].max(), c[:, 1].max()])


def look_at_point(T_world_cam: np.ndarray, p_world: np.ndarray, distance_m: float) -> np.ndarray:
    """The camera pose (4, 4) (world) whose optical axis (z) passes through ``p_world`` (3,) (m)
    at ``distance_m`` (m), reached from ``T_world_cam`` by the smallest rotation (the axis turned
    in the plane of the old axis and the point: the image's roll kept), the camera on the line
    from the point to the old camera centre (module doc, step 2: re-centre and back off).

    >>> T = look_at_point(np.eye(4), np.array([0.1, 0.0, 0.5]), 0.6)
    >>> p = inv_T(T) @ np.array([0.1, 0.0, 0.5, 1.0])  # the point in the new camera frame
    >>> np.round(p[:3], 3).tolist(), bool(T[1, 1] > 0.999)
    ([0.0, 0.0, 0.6], True)
    """
    T = np.asarray(T_world_cam, float)
    p = as_vector("p_world", p_world, 3)
    check_positive("distance_m", distance_m)
    d = p - T[:3, 3]
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        raise ValueError("p_world: expected a point away from the camera centre, got the centre itself")
    z_new, z_old = d / n, T[:3, 2]
    axis = np.cross(z_old, z_new)
    s, c = float(np.linalg.norm(axis)), float(z_old @ z_new)
    R = np.eye(3)
    if s > 1e-12:  # Rodrigues about z_old x z_new by atan2(s, c)
        k = axis / s
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        a = math.atan2(s, c)
        R = np.eye(3) + math.sin(a) * Kx + (1 - math.cos(a)) * Kx @ Kx
    return make_T(R @ T[:3, :3], p - distance_m * z_new)


def box_well_placed(box: np.ndarray, width: int, height: int, fill_max: float = 0.6,
                    centre_max: float = 0.25, border_px: float = 3.0) -> tuple[bool, str]:
    """Whether a box (u_min, v_min, u_max, v_max) px is a good start for the sparse model in a
    ``width`` x ``height`` image: its centre within ``centre_max`` of the image size from the
    image centre, not cut by the border (``border_px``), at most ``fill_max`` of the image in
    each direction (module doc, step 3; ours). Returns (ok, why not).

    >>> box_well_placed(np.array([250.0, 180, 390, 300]), 640, 480)
    (True, 'ok')
    >>> box_well_placed(np.array([250.0, 300, 390, 479]), 640, 480)
    (False, 'cut by the image border')
    """
    b = as_vector("box", box, 4)
    size = np.array([width, height], float)
    lo, hi = b[:2], b[2:]
    if np.any(lo <= border_px) or np.any(hi >= size - 1 - border_px):
        return False, "cut by the image border"
    if np.any(hi - lo > fill_max * size):
        return False, "too large in the image"
    if np.any(np.abs((lo + hi) / 2 - size / 2) > centre_max * size):
        return False, "off-centre"
    return True, "ok"


def model_yaw(points_world: np.ndarray) -> tuple[float, np.ndarray]:
    """Yaw (rad) of the closing axis: across the narrower horizontal principal axis of the model.

    The horizontal (x, y) coordinates of the sparse model's points (N, 3) (world, m) are
    reduced to their 2x2 covariance; the jaw closes along the eigenvector of the SMALLER
    eigenvalue (across the object's narrow side). Returns the yaw in (-pi/2, pi/2] and the
    two standard deviations (major, minor), m.

    >>> rng = np.random.default_rng(0)
    >>> p = np.c_[rng.normal(0, 0.05, 200), rng.normal(0, 0.01, 200), np.zeros(200)]  # long along x
    >>> yaw, sd = model_yaw(p)
    >>> round(abs(yaw), 1), bool(sd[0] > sd[1])
    (1.6, True)
    """
    p = np.asarray(points_world, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
        raise ValueError(f"points_world: expected (N >= 3, 3) points, got shape {p.shape}")
    w, V = np.linalg.eigh(np.cov(p[:, :2].T))
    d = V[:, 0]  # smallest eigenvalue first
    yaw = math.atan2(d[1], d[0])
    if yaw <= -math.pi / 2:
        yaw += math.pi
    elif yaw > math.pi / 2:
        yaw -= math.pi
    return yaw, np.sqrt(np.maximum(w[::-1], 0.0))


#: the hand's footprint about the TCP (frame: x across the jaw, y the closing axis), m: the fingers
#: (beside the open jaw, down to the pads' lower edge) and the palm (wider, from 5.8 cm above the TCP)
_FINGER_Y_M, _FINGER_X_M, _PAD_BELOW_M = (0.040, 0.068), 0.016, 0.013
_PALM_Y_M, _PALM_X_M, _PALM_ABOVE_M = (0.040, 0.115), 0.040, 0.045


def clear_yaw(obstacles_world: np.ndarray, centre_world: np.ndarray, z_tcp: float, yaws: np.ndarray) -> tuple[float, np.ndarray]:
    """Of the candidate ``yaws`` (rad), the one whose top-down hand at the TCP height ``z_tcp``
    (m) over ``centre_world`` (x, y) meets the fewest scene points (ours: the paper's strategy
    does not check the neighbours; an open parallel jaw coming down beside a taller object hits
    it).

    ``obstacles_world`` (M, 3) are the scene's points (world, m; from the stereo rig's dense
    disparity); a point obstructs when it lies in the fingers' footprint above the pads' lower
    edge or in the palm's above its underside. Returns the best yaw and the counts (len(yaws),).

    >>> wall = np.c_[np.full(50, 0.06), np.linspace(-0.02, 0.02, 50), np.full(50, 0.3)]  # a tall neighbour at +x
    >>> yaw, n = clear_yaw(wall, np.zeros(2), 0.25, np.array([0.0, np.pi / 2]))
    >>> round(yaw, 2), n.tolist()
    (1.57, [50, 0])
    """
    P = np.asarray(obstacles_world, float).reshape(-1, 3)
    rel = P[:, :2] - np.asarray(centre_world, float)[:2]
    counts = np.zeros(len(yaws), int)
    for k, yaw in enumerate(yaws):
        y_ax = np.array([math.cos(yaw), math.sin(yaw)])
        ay = np.abs(rel @ y_ax)
        ax = np.abs(rel @ np.array([-y_ax[1], y_ax[0]]))
        finger = (ay > _FINGER_Y_M[0]) & (ay < _FINGER_Y_M[1]) & (ax < _FINGER_X_M) & (P[:, 2] > z_tcp - _PAD_BELOW_M)
        palm = (ay > _PALM_Y_M[0]) & (ay < _PALM_Y_M[1]) & (ax < _PALM_X_M) & (P[:, 2] > z_tcp + _PALM_ABOVE_M)
        counts[k] = int(np.count_nonzero(finger | palm))
    best = int(np.argmin(counts))  # the first of equals: the candidates come best-shaped first
    return float(yaws[best]), counts


def _robust_inliers(p: np.ndarray, k: float = 3.0) -> np.ndarray:
    """(N,) bool: points within ``k`` scaled MADs of the median in every coordinate (drops the
    stray matches on the background or a neighbour that the user's box took in)."""
    med = np.median(p, axis=0)
    mad = 1.4826 * np.median(np.abs(p - med), axis=0) + 0.005
    return np.all(np.abs(p - med) <= k * mad, axis=1)


# ---------------------------------------------------------------------------------- phases
#: the TCP's acceleration in the servoed approach and the forward motion, m/s^2
_ACC_MPS2 = 0.5


class TranslationalServo(Phase):
    """The translational approach (Sec. III-A.2, Fig. 10): ``v = -lambda e``, orientation fixed.

    ``e = p_tcp - p_des`` (world, m), with ``p_des`` (world) the TCP position that puts the
    model's centroid on the approach axis at the stop distance, updated by the skill every
    stereo frame (:attr:`p_des`); the reference TCP moves by ``v dt`` each period (speed
    clipped to ``max_speed_mps``), the joints follow by streamed IK. Done when the skill sets
    :attr:`converged`; fails after ``timeout_s``.
    """

    name = "approach"

    def __init__(self, gain: float, max_speed_mps: float, timeout_s: float) -> None:
        self.gain, self.vmax, self.timeout_s = gain, max_speed_mps, timeout_s
        self.p_des: np.ndarray | None = None
        self.converged = False

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        T = arm.T_world_tcp(q_ref)
        self.R, self.p_ref = T[:3, :3].copy(), T[:3, 3].copy()
        self.v_prev = np.zeros(3)

    def step(self, arm, t, state):
        q, zero = self.q_ref.copy(), np.zeros_like(self.q_ref)
        if self.converged:
            return q, zero, True
        if t - self.t0 > self.timeout_s:
            self.failure = f"the approach did not converge in {self.timeout_s:g} s"
            return q, zero, True
        if self.p_des is None:
            return q, zero, False
        p = self.p_ref
        v = -self.gain * (p - self.p_des)  # v = -lambda e
        s = float(np.linalg.norm(v))
        if s > self.vmax:
            v *= self.vmax / s
        # the TCP's velocity changes by at most _ACC_MPS2 * dt a period: the law's steps (a new
        # stereo frame, the start) would otherwise trip the arm's acceleration and jerk limits
        dv = v - self.v_prev
        n = float(np.linalg.norm(dv))
        if n > _ACC_MPS2 * arm.period_s:
            v = self.v_prev + dv * (_ACC_MPS2 * arm.period_s / n)
        self.v_prev = v
        res = ik_tcp(arm, make_T(self.R, p + v * arm.period_s), self.q_ref, _IK_STREAM)
        if not res.success and res.position_error_m > 0.005:
            self.failure = f"the approach left the arm's reach (IK {res.reason})"
            return q, zero, True
        qd = (res.q - self.q_ref) / arm.period_s
        self.q_ref, self.p_ref = res.q, p + v * arm.period_s
        return res.q.copy(), qd, False


class ForwardUntilBeam(Phase):
    """The blind forward motion (Sec. III-A, Fig. 7b): along the TCP's z at ``speed_mps`` until
    the optical barrier fires, then ``extra_m`` more; fails ("the barrier never fired") after
    ``max_travel_m``. ``on_done(p_tcp_world)`` is called once the motion ends well."""

    name = "forward"

    def __init__(self, speed_mps: float, extra_m: float, max_travel_m: float, on_done=None) -> None:
        self.speed, self.extra, self.max_travel = speed_mps, extra_m, max_travel_m
        self.on_done = on_done
        self.t_beam: float | None = None
        self.travel_at_beam: float | None = None

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        T = arm.T_world_tcp(q_ref)
        self.R, self.p0, self.axis = T[:3, :3].copy(), T[:3, 3].copy(), T[:3, 2].copy()
        self.s = 0.0
        self.sd = 0.0

    def step(self, arm, t, state):
        zero = np.zeros_like(self.q_ref)
        if self.t_beam is None and state.hand is not None and state.hand.beam_blocked:
            self.t_beam, self.travel_at_beam = t, self.s
        limit = self.max_travel if self.t_beam is None else self.travel_at_beam + self.extra
        if self.s >= limit - 1e-9:
            if self.t_beam is None:
                self.failure = f"the barrier never fired in {self.max_travel * 100:.1f} cm of travel"
                return self.q_ref.copy(), zero, True
            if self.on_done is not None:
                self.on_done(arm.T_world_tcp(self.q_ref)[:3, 3].copy())
                self.on_done = None
            return self.q_ref.copy(), zero, True
        # a trapezoid in the travel: accelerate at _ACC_MPS2, cruise, and brake to stop at the limit
        brake = math.sqrt(max(0.0, 2.0 * _ACC_MPS2 * (limit - self.s)))
        self.sd = min(self.speed, self.sd + _ACC_MPS2 * arm.period_s, brake)
        self.s = min(limit, self.s + max(self.sd, 1e-4) * arm.period_s)
        res = ik_tcp(arm, make_T(self.R, self.p0 + self.s * self.axis), self.q_ref, _IK_STREAM)
        if not res.success and res.position_error_m > 0.005:
            self.failure = f"the forward motion left the arm's reach (IK {res.reason})"
            return self.q_ref.copy(), zero, True
        qd = (res.q - self.q_ref) / arm.period_s
        self.q_ref = res.q
        return res.q.copy(), qd, False


# ---------------------------------------------------------------------------------- the skill
@dataclass
class _Model:
    """A sparse model and its tracker: points in the left camera frame at ``T_world_cam0``."""

    points_obj: np.ndarray
    centroid_obj: np.ndarray
    T_world_cam0: np.ndarray
    tracker: StereoKLTTracker
    T_cam_obj: np.ndarray
    T_world_cam: np.ndarray


class GraspStereo:
    """Skill ``grasp-stereo`` (module doc): first stage, a box, the sparse stereo model, the
    stereo-VVS-guided translational approach, the blind forward motion to the barrier, the
    force-controlled closing and the protocol's test."""

    name: ClassVar[str] = "grasp-stereo"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("grasp",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    uses_cameras: ClassVar[bool] = True

    def __init__(self, config: GraspStereoConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or GraspStereoConfig(), overrides)

    # ------------------------------------------------------------------ set-up
    def reset(self, context: SkillContext) -> None:
        cfg = self.config
        self.first: FirstStage = make_first_stage(cfg.first_stage)  # validated here (module doc)
        if context.tool is None or context.tool.kind != "hand":
            raise ValueError("grasp-stereo: needs the Franka Hand (robot.tool = 'hand')")
        cams = context.extras.get("grasp", {}).get("stereo_cameras", ["stereo_left", "stereo_right"])
        if len(cams) != 2 or any(c not in context.cameras for c in cams):
            raise ValueError(f"grasp-stereo: needs the stereo rig's two cameras, got {cams} of {sorted(context.cameras)}")
        self.ctx = context
        self.left, self.right = cams
        self.rig, self.rect = rig_of(context, *cams)
        self.T_ee_left = np.asarray(context.cameras[self.left].T_ee_cam, float)
        self.arm = ArmModel(context.robot, context.T_world_base, context.tool.T_ee_tool, context.control_period_s)
        T_et = np.asarray(context.tool.T_ee_tool, float)
        self.tcp_offset_m = float(T_et[:3, 3] @ T_et[:3, 2])  # the TCP's distance from the hand frame
        self.protocol = protocol_of(context.extras)
        self.sparse_cfg = SparseStereoConfig(max_points=cfg.max_points, epipolar_max_px=cfg.epipolar_max_px,
                                             fb_max_px=cfg.fb_max_px, klt_window_px=21, klt_levels=4)
        self.vvs_cfg = StereoVVSConfig(max_iterations=30, tol_step=1e-7, tol_rms_px=1e-4)
        self.first.reset(context)
        self.stage, self.failure = "first", ""
        self.motion: MotionSequence | None = None
        self.model: _Model | None = None
        self.servo: TranslationalServo | None = None
        self.forward: ForwardUntilBeam | None = None
        self._frames: dict[str, dict[int, Frame]] = {self.left: {}, self.right: {}}
        self._t_last_pair_s = -np.inf  # capture time of the newest pair used
        self.pairs_late = 0  # pairs overtaken by a newer one (latency jitter) or repeated: not used
        self._q_hist: deque[tuple[float, np.ndarray]] = deque(maxlen=1000)
        self._t_stage = 0.0
        self._good = 0
        self.rep: dict[str, Any] = {"tracked": [], "vvs": [], "approach_error": [], "models": [], "views": []}
        self.hand_cam = context.extras.get("grasp", {}).get("hand_camera", "hand")
        if self.hand_cam not in context.cameras or context.cameras[self.hand_cam].T_ee_cam is None:
            self.hand_cam = None
        self.n_views, self._view_distance, self._p_view = 0, cfg.view_distance_m, None
        self._box_points_world, self._model_msg = np.zeros((0, 3)), ""

    def _fail(self, reason: str) -> None:
        if not self.failure:
            self.failure = reason
            log.info("grasp-stereo: %s", reason)
        self.stage = "failed"

    # ------------------------------------------------------------------ frames and kinematics
    def _pairs(self, frames: Sequence[Frame]) -> list[tuple[Frame, Frame]]:
        """Stereo pairs (left, right) of the same capture completed by ``frames``, oldest first."""
        out = []
        for f in frames:
            if f.camera_name not in self._frames:
                continue
            self._frames[f.camera_name][f.index] = f
            other = self._frames[self.right if f.camera_name == self.left else self.left]
            if f.index in other:
                pair = (f, other.pop(f.index)) if f.camera_name == self.left else (other.pop(f.index), f)
                self._frames[f.camera_name].pop(f.index)
                out.append(pair)
        for d in self._frames.values():  # forget unmatched frames older than a second
            for k in [k for k, f in d.items() if frames and f.t_capture_s < frames[-1].t_capture_s - 1.0]:
                d.pop(k)
        # KLT tracks forward in time: a pair older than one already used (it arrived late) or the
        # same capture again (a repeated frame) would move the points backwards
        fresh = []
        for pair in sorted(out, key=lambda p: p[0].t_capture_s):
            if pair[0].t_capture_s <= self._t_last_pair_s:
                self.pairs_late += 1
                continue
            self._t_last_pair_s = pair[0].t_capture_s
            fresh.append(pair)
        return fresh

    def _q_at(self, t: float) -> np.ndarray:
        """Joint positions at time ``t`` (s), linearly interpolated in the recent history."""
        h = self._q_hist
        if t <= h[0][0]:
            return h[0][1]
        for (t0, q0), (t1, q1) in zip(reversed(list(h)[:-1]), reversed(list(h)[1:])):
            if t0 <= t <= t1:
                a = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
                return (1 - a) * q0 + a * q1
        return h[-1][1]

    def _T_world_left(self, t: float) -> np.ndarray:
        return self.arm.T_world_tcp(self._q_at(t)) @ inv_T(self.arm.T_ee_tcp) @ self.T_ee_left

    # ------------------------------------------------------------------ the sparse model (Sec. III-A.1)
    def _build_model(self, pair: tuple[Frame, Frame], box: np.ndarray, why: str) -> _Model | None:
        """Harris in ``box`` of the left frame, KLT into the right with the rig's calibration,
        triangulated; stray points dropped; the tracker started. None (and ``_model_msg`` set)
        when too few points come out; the points that did come out are kept (world) in
        ``_box_points_world`` for a re-centred view."""
        fl, fr = pair
        t0 = time.perf_counter()
        if self.rect is not None:  # a rectified rig: same row, Z = f B / d; SGM's coarse disparity starts KLT
            res = sparse_model_rectified(fl.rgb, fr.rgb, box, self.rect, self.sparse_cfg, guess_disparity_px="auto")
        else:
            res = sparse_model_calibrated(fl.rgb, fr.rgb, self.rig, box, self.sparse_cfg)
        n_raw = res.n_points
        keep = _robust_inliers(res.points_cam) if n_raw >= 3 else np.zeros(n_raw, bool)
        dt = time.perf_counter() - t0
        self.rep["models"].append({"why": why, "t_s": fl.t_capture_s, "box_px": np.round(box, 1).tolist(),
                                   "n_candidates": res.n_candidates, "n_matched": n_raw, "n_points": int(keep.sum()),
                                   "rejected": res.n_rejected, "time_s": round(dt, 4), "front_end_time_s": round(res.time_s, 4)})
        T_wc0 = self._T_world_left(fl.t_capture_s)
        self._box_points_world = res.points_cam[keep] @ T_wc0[:3, :3].T + T_wc0[:3, 3]
        if keep.sum() < self.config.min_model_points:
            self._model_msg = f"too few model points ({int(keep.sum())} of {res.n_candidates} Harris points in the box)"
            return None
        P = res.points_cam[keep]
        F = None if self.rect is not None else self.rig.fundamental
        tracker = StereoKLTTracker(fl.rgb, fr.rgb, res.points_uv_left[keep], res.points_uv_right[keep], self.sparse_cfg,
                                   rectified=self.rect is not None, F=F)
        T_wc = self._T_world_left(fl.t_capture_s)
        return _Model(P, P.mean(axis=0), T_wc, tracker, np.eye(4), T_wc)

    def _scene_points(self, pair: tuple[Frame, Frame]) -> np.ndarray:
        """The scene's 3-D points (M, 3) (world, m) from the pair's dense coarse disparity (SGM),
        every 4th pixel, without the hand's own fingers (nearer than 15 cm)."""
        if self.rect is None:
            return np.zeros((0, 3))
        fl, fr = pair
        D = coarse_disparity(fl.rgb, fr.rgb, max_disparity_px=192.0)[::4, ::4]
        v, u = np.mgrid[0 : fl.rgb.shape[0] : 4, 0 : fl.rgb.shape[1] : 4]
        ok = np.isfinite(D) & (D > 2.0)
        r = self.rect
        Z = r.f_px * r.baseline_m / D[ok]
        p = np.c_[(u[ok] - r.cx_px) * Z / r.f_px, (v[ok] - r.cy_px) * Z / r.f_px, Z][Z > 0.15]
        T = self._T_world_left(fl.t_capture_s)
        return p @ T[:3, :3].T + T[:3, 3]

    def _choose_yaw(self, p_world: np.ndarray, pair: tuple[Frame, Frame]) -> float:
        """Close across the model's narrower horizontal principal axis (module doc, step 4),
        turned by up to 30 deg (an elongated model) or any yaw (a round one) to keep the hand
        clear of what the rig sees around it (:func:`clear_yaw`)."""
        yaw, sd = model_yaw(p_world)
        elongated = sd[0] > 1.4 * sd[1]
        steps = np.deg2rad([0, 10, -10, 20, -20, 30, -30]) if elongated else np.deg2rad(np.arange(0, 180, 15))
        z_top = float(np.percentile(p_world[:, 2], 90))
        t0 = time.perf_counter()
        scene = self._scene_points(pair)
        best, counts = clear_yaw(scene, p_world.mean(axis=0), z_top - self.config.extra_travel_m, yaw + steps)
        self.rep["yaw"] = {"model_yaw_rad": round(yaw, 4), "model_sd_m": np.round(sd, 4).tolist(), "elongated": bool(elongated),
                           "yaw_rad": round(best, 4), "obstruction": counts.tolist(), "scene_points": len(scene),
                           "z_top_m": round(z_top, 4), "time_s": round(time.perf_counter() - t0, 4)}
        return best

    def _look_pose(self, state: ArmState, pair: tuple[Frame, Frame]) -> bool:
        """Top-down look pose over the model's centroid, the yaw of :meth:`_choose_yaw` (module
        doc, step 4); the motion to it started. False (failure set) when out of reach."""
        m, cfg = self.model, self.config
        p_world = m.points_obj @ m.T_world_cam0[:3, :3].T + m.T_world_cam0[:3, 3]
        c = p_world.mean(axis=0)
        yaw = self._choose_yaw(p_world, pair)
        self.rep["centroid_world_m"] = np.round(c, 4).tolist()
        p_look = c + np.array([0.0, 0.0, cfg.look_distance_m - self.tcp_offset_m])
        best = None
        for flip in (0.0, math.pi):  # the jaw is symmetric: the yaw whose IK is nearer the posture
            res = ik_tcp(self.arm, make_T(tcp_rotation(yaw + flip), p_look), state.q)
            if res.success and (best is None or np.linalg.norm(res.q - state.q) < np.linalg.norm(best.q - state.q)):
                best = res
        if best is None:
            self._fail("the top-down look pose is out of the arm's reach")
            return False
        self._p_world_model = p_world
        self.motion = MotionSequence(self.arm, [MoveJoints(best.q, scale=0.35, name="look"), Wait(0.3, name="settle")])
        return True

    def _reproject_box(self, T_world_cam: np.ndarray, margin_px: float = 10.0) -> np.ndarray | None:
        """The box where the first model lies in a new left view (no new click), px."""
        T_cw = inv_T(T_world_cam)
        p = self._p_world_model @ T_cw[:3, :3].T + T_cw[:3, 3]
        cam = self.ctx.cameras[self.left].camera
        if np.any(p[:, 2] <= 0.02):
            return None
        uv = p[:, :2] / p[:, 2:3] * [cam.fx, cam.fy] + [cam.cx, cam.cy]
        lo = np.clip(uv.min(axis=0) - margin_px, 0, [cam.width - 1, cam.height - 1])
        hi = np.clip(uv.max(axis=0) + margin_px, 0, [cam.width - 1, cam.height - 1])
        if np.any(hi - lo < 8):
            return None
        return np.r_[lo, hi]

    # ------------------------------------------------------------------ the approach (Sec. III-A.2)
    def _start_approach(self) -> None:
        cfg = self.config
        self.servo = TranslationalServo(cfg.gain, cfg.max_speed_mps, cfg.servo_timeout_s)
        # the model's depth along the axis at the stop: the barrier should fire near it
        travel = cfg.stop_distance_m - self.tcp_offset_m + cfg.max_travel_margin_m
        self.forward = ForwardUntilBeam(cfg.forward_speed_mps, cfg.extra_travel_m, travel, on_done=self._grasp_here)
        self.motion = MotionSequence(self.arm, [self.servo, self.forward])
        self.stage = "approach"

    def _grasp_here(self, p_tcp: np.ndarray) -> None:
        """The barrier fired and the extra travel is done: close with the protocol's force, then
        the protocol's lift, hold and shake (appended to the running sequence)."""
        self.rep["p_grasp_world_m"] = np.round(p_tcp, 4).tolist()
        self.motion.phases.extend([Wait(0.2, name="settle"), CloseHand(self.protocol.grip_force_n),
                                   *lift_hold_shake(p_tcp, self.protocol)])

    def _track(self, pair: tuple[Frame, Frame]) -> None:
        """KLT in both views, the stereo VVS pose (eq. 4), the servo's target and error."""
        m, cfg = self.model, self.config
        fl, fr = pair
        tr = m.tracker.update(fl.rgb, fr.rgb)
        t = fl.t_capture_s
        self.rep["tracked"].append([round(t, 3), tr.n_valid])
        if tr.n_valid < cfg.min_tracked_points:
            self._fail(f"lost the points ({tr.n_valid} of {len(m.points_obj)} still tracked)")
            return
        T_wc = self._T_world_left(t)
        T_init = inv_T(T_wc) @ m.T_world_cam @ m.T_cam_obj  # the arm's own motion predicts the pose
        K = self.rig.K_left, self.rig.K_right
        res = stereo_vvs_pose(m.points_obj, tr.uv_left, tr.uv_right, K[0], K[1], self.rig.T_left_right, T_init, self.vvs_cfg)
        self.rep["vvs"].append([round(t, 3), round(float(res.residual_rms_px), 3), res.iterations])
        if not np.isfinite(res.residual_rms_px) or res.residual_rms_px > 5.0:
            return  # a bad frame: keep the last target
        m.T_cam_obj, m.T_world_cam = res.T_cam_obj, T_wc
        c_world = T_wc[:3, :3] @ (res.T_cam_obj[:3, :3] @ m.centroid_obj + res.T_cam_obj[:3, 3]) + T_wc[:3, 3]
        T_wt = self.arm.T_world_tcp(self._q_at(t))
        d = cfg.stop_distance_m - self.tcp_offset_m
        e = T_wt[:3, :3].T @ (c_world - T_wt[:3, 3]) - np.array([0.0, 0.0, d])  # the centroid's error, TCP frame
        self.servo.p_des = c_world - T_wt[:3, 2] * d
        self.rep["approach_error"].append([round(t, 3), round(float(np.linalg.norm(e)), 5), *np.round(e, 5).tolist()])
        self._good = self._good + 1 if np.linalg.norm(e) < cfg.tol_m else 0
        if self._good >= 2:
            self.servo.converged = True
            self.rep["t_approach_done_s"] = t

    # ------------------------------------------------------------------ the loop
    def _hold(self, state: ArmState) -> JointCommand:
        if self.motion is not None:
            return self.motion._command(self.motion._q_ref if self.motion._q_ref is not None else state.q,
                                        np.zeros_like(state.q))
        return JointCommand(q=state.q, qd=np.zeros_like(state.q))

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        self._q_hist.append((state.t_s, np.asarray(state.q, float).copy()))
        pairs = self._pairs(frames)
        if self.stage == "first":
            return self._first(state, frames)
        if self.stage in ("box", "redetect"):
            for pair in pairs:
                if pair[0].t_capture_s >= self._t_stage:
                    self._on_pair(state, pair)
                    break
        elif self.stage == "approach" and self.servo is not None and not self.servo.converged:
            for pair in pairs:
                if self.stage == "approach":
                    self._track(pair)
        if self.stage == "failed" or self.motion is None:
            return self._hold(state)
        cmd = self.motion.step(state.t_s, state)
        if self.motion.failure:
            self._fail(self.motion.failure)
        elif self.stage == "view" and self.motion.done:
            self.stage, self._t_stage = "box", state.t_s + 0.05
        elif self.stage == "look" and self.motion.done:
            self.stage, self._t_stage = "redetect", state.t_s + 0.05
            self.rep["phases_look"] = [[n, round(t, 3)] for n, t in self.motion.log]
        if self.forward is not None and self.forward.t_beam is not None and "t_barrier_s" not in self.rep:
            self.rep["t_barrier_s"] = self.forward.t_beam
            self.rep["travel_at_barrier_m"] = round(self.forward.travel_at_beam, 4)
        return cmd

    def _first(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        cmd = self.first.step(state, frames)
        r = self.first.result
        if r is not None:
            self.rep["first_stage"] = r.as_dict()
            self.rep[ReportKey.FIRST_STAGE_END_S] = r.t_end_s
            if not r.success:
                if not (self.config.box_without_first_stage and r.reason == "no click"):
                    self._fail(r.reason)
                    return cmd
                # ours: the person could not click in the first stage's view; the stereo view
                # from where the arm is (its start looks down at the table) may show the object
                self.rep["first_stage_fallback"] = "the box asked on the stereo view from the start pose"
                r = FirstStageResult(False, r.reason, r.t_end_s)
            hint = self._hint_world(r)
            self.rep["hint_world_m"] = None if hint is None else np.round(hint, 4).tolist()
            self.stage, self._t_stage = "box", state.t_s + 0.05
            if hint is not None:
                self._view(state, hint, self.config.view_distance_m, "the first stage's hint")
        return cmd

    # ------------------------------------------------------------------ the view and the box (module doc, 2-3)
    def _hint_world(self, r) -> np.ndarray | None:
        """The point the first stage hints at (world, m): its ``p_world``, else its ``uv_hand``
        pixel's ray (the hand camera at the stage's end) at ``hint_height_m`` above the base's
        plane (at ``view_distance_m`` along the ray where the ray does not come down); None
        without a hint."""
        if r.p_world is not None:
            return as_vector("FirstStageResult.p_world", r.p_world, 3)
        ray = self._panorama_ray(r)
        if ray is None and (r.uv_hand is None or self.hand_cam is None):
            return None
        if ray is not None:
            o, d = ray
        else:
            info = self.ctx.cameras[self.hand_cam]
            cam = info.camera
            T = self.arm.T_world_tcp(self._q_at(r.t_end_s)) @ inv_T(self.arm.T_ee_tcp) @ np.asarray(info.T_ee_cam, float)
            uv = as_vector("FirstStageResult.uv_hand", r.uv_hand, 2)
            o, d = T[:3, 3], T[:3, :3] @ np.array([(uv[0] - cam.cx) / cam.fx, (uv[1] - cam.cy) / cam.fy, 1.0])
        d = d / np.linalg.norm(d)
        z = float(self.arm.T_world_base[2, 3]) + self.config.hint_height_m
        lam = (z - o[2]) / d[2] if d[2] < -0.05 else -1.0
        if not 0.1 < lam < 1.5:
            lam = self.config.view_distance_m
        return o + lam * d

    def _panorama_ray(self, r) -> tuple[np.ndarray, np.ndarray] | None:
        """The panoramic click's ray (origin, direction; world) from the first stage's report
        (``ray_azimuth_rad``, ``elevation_rad`` in the base frame, joint 1 at the click =
        ``click_azimuth_rad - delta_q_rad``; Sec. II-A, eq. 1), or None. Preferred to the hand
        view's pixel: the clicked object is on it by construction, whereas a tall object close
        to the arm can be below the look-out's view (ours)."""
        keys = ("ray_azimuth_rad", "elevation_rad", "click_azimuth_rad", "delta_q_rad")
        pano = [c for c in self.ctx.cameras.values() if getattr(c, "panorama", None) is not None]
        if not pano or not all(k in r.info for k in keys) or getattr(pano[0], "T_link1_cam", None) is None:
            return None
        q = np.zeros(self.arm.spec.n)
        q[0] = float(r.info["click_azimuth_rad"]) - float(r.info["delta_q_rad"])
        T = self.arm.T_world_base @ link_frames(self.arm.spec, q)[0] @ np.asarray(pano[0].T_link1_cam, float)
        az, el = float(r.info["ray_azimuth_rad"]), float(r.info["elevation_rad"])
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return T[:3, 3], self.arm.T_world_base[:3, :3] @ d

    def _view(self, state: ArmState, p_world: np.ndarray | None, distance_m: float, why: str) -> None:
        """Move the left camera so that ``p_world`` is at its image centre, ``distance_m`` from it
        (:func:`look_at_point`; nearer by 5 cm steps where out of reach); no point: back off along
        the optical axis. Then ask for the box again; fails after ``max_views`` views."""
        if self.n_views >= self.config.max_views:
            self._fail(f"{why} after {self.n_views} views")
            return
        T_wc = self._T_world_left(state.t_s)
        if p_world is None:
            p_world = T_wc[:3, 3] + T_wc[:3, 2] * (distance_m - self.config.backoff_m)
        T_cam_tcp = inv_T(self.T_ee_left) @ self.arm.T_ee_tcp
        for d in distance_m - np.arange(0.0, 0.16, 0.05):
            res = ik_tcp(self.arm, look_at_point(T_wc, p_world, d) @ T_cam_tcp, state.q)
            if res.success:
                break
        else:
            if self.n_views == 0 and self.stage == "box":  # the hint's view: ask on the view there is
                self.rep["views"].append({"why": why, "t_s": round(state.t_s, 3), "skipped": "out of reach"})
                return
            self._fail(f"{why}; the next view is out of the arm's reach")
            return
        self.n_views += 1
        self._view_distance = float(d)
        self.rep["views"].append({"why": why, "t_s": round(state.t_s, 3), "p_world_m": np.round(p_world, 4).tolist(),
                                  "distance_m": round(float(d), 3)})
        self._p_view = np.asarray(p_world, float)
        self.motion = MotionSequence(self.arm, [MoveJoints(res.q, scale=0.35, name="view"), Wait(0.3, name="settle")])
        self.stage = "view"

    def _box_point(self, pair: tuple[Frame, Frame], box: np.ndarray) -> np.ndarray:
        """A 3-D point (world, m) of what the box holds, for a re-centred view: the median of its
        model points, else the box centre's ray at the dense disparity's median depth in the box,
        else at the current view's distance."""
        if len(self._box_points_world) >= 3:
            return np.median(self._box_points_world, axis=0)
        T = self._T_world_left(pair[0].t_capture_s)
        cam = self.ctx.cameras[self.left].camera
        c = (box[:2] + box[2:]) / 2
        z = self._view_distance
        if self.rect is not None:
            u0, v0, u1, v1 = np.round(box).astype(int)
            D = coarse_disparity(pair[0].rgb, pair[1].rgb, max_disparity_px=192.0)[v0:v1 + 1, u0:u1 + 1]
            Z = self.rect.f_px * self.rect.baseline_m / D[np.isfinite(D) & (D > 2.0)]
            Z = Z[Z > 0.15]
            if len(Z) > 20:
                z = float(np.median(Z))
        return T[:3, :3] @ (np.array([(c[0] - cam.cx) / cam.fx, (c[1] - cam.cy) / cam.fy, 1.0]) * z) + T[:3, 3]

    def _on_box(self, state: ArmState, pair: tuple[Frame, Frame]) -> None:
        """The person's two clicks on the left view (Sec. III-A.1), the model; a new view where
        the person cannot click, the box is badly placed or the model too small (module doc, 3)."""
        cfg = self.config
        clicks = self.ctx.user.click(pair[0], 2) if self.ctx.user is not None else None
        if clicks is None:
            self._view(state, self._p_view, self._view_distance + cfg.backoff_m, "no click")
            return
        box = box_from_clicks(clicks)
        self.rep["box_px"] = np.round(box, 1).tolist()
        h, w = pair[0].rgb.shape[:2]
        ok, why = box_well_placed(box, w, h, cfg.box_fill_max)
        self.model = self._build_model(pair, box, "clicked box")
        if self.model is None or not ok:
            reason = self._model_msg if self.model is None else f"the box is {why}"
            if self.n_views >= cfg.max_views and self.model is not None:
                ok = True  # no views left: go on with a box that is not ideal
            else:
                self.model = None
                self._view(state, self._box_point(pair, box), self._view_distance + cfg.backoff_m, reason)
                return
        if not cfg.top_down:
            self._start_approach()
        elif self._look_pose(state, pair):
            self.stage = "look"

    def _on_pair(self, state: ArmState, pair: tuple[Frame, Frame]) -> None:
        if self.stage == "box":
            self._on_box(state, pair)
            return
        box = self._reproject_box(self._T_world_left(pair[0].t_capture_s))
        if box is None:
            self._fail("the model fell out of the view at the look pose")
            return
        self.model = self._build_model(pair, box, "look pose")
        if self.model is None:
            self._fail(self._model_msg + " at the look pose")
        else:
            self._start_approach()

    @property
    def finished(self) -> bool:
        """True once the skill has given up (the runner then ends the episode: it only holds)."""
        return bool(self.failure)

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {"stage": self.stage, **self.rep, "pairs_late_or_repeated": self.pairs_late}
        if self.motion is not None:
            out["phases"] = [[n, round(t, 3)] for n, t in self.motion.log]
        if self.rep["models"]:
            out["model_points"] = self.rep["models"][0]["n_points"]
            out["model_time_s"] = self.rep["models"][0]["time_s"]
        if self.failure:
            out[ReportKey.FAILURE_REASON] = self.failure
        return out
