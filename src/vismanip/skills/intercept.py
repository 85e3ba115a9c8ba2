"""``intercept-blur`` and ``intercept-two-frame``: intercepting a thrown object with the CRS
CataLyst-5 from RGB-D frames (papers/004, Haselirad's thesis, Ch. II-IV).

Both skills see one fixed, calibrated RGB-D camera (the Kinect) and the arm's joint states,
and move the arm by :class:`~vismanip.runtime.JointCommand` ``(q, qd)`` samples of their joint
trajectories (the lab's limit filter then applies the arm's limits and counts what it clips).

Per frame (Ch. II "Object Detection", Ch. IV):

1. detection in depth, :func:`~vismanip.vision.depth_blobs.detect_depth_blob`: blobs in front
   of the background (the first frame - the empty scene when the system is armed, the cup
   being held out of view - then per pixel the farthest valid depth seen) whose area at their
   depth is in the
   thesis' 1600-6400 mm^2. Blobs that touch the image border or lie within ``near_margin_m``
   of the sensor's minimum range are partly outside what the sensor sees and are ignored
   (our choice: their centre is not the object's). The position is ``(u, v, z)`` of the
   rectangle's centre (eqs. 6-11); ``z`` is the blob's median depth (``depth_from``; the
   thesis reads the centre pixel, eqs. 46-47, which on a spinning cup jumps between surface
   points) plus ``depth_to_center_m`` (the camera sees the near surface; the centre is about
   one radius behind it). Once the arm has moved (it is part of the background until then),
   the pixels that see it are removed first (``self_filter``: its links as capsules at the
   joint reference of the frame's capture time, as a real robot's depth self-filter does);
2. ``intercept-blur`` only, on the first frame: the blur parameters and the velocity from the
   full equation (eqs. 11-22, :func:`~vismanip.vision.motion_blur.blur_velocity`), v_z = 0.

Timeline:

- ``intercept-blur`` (the thesis' method): on the first detection the camera-frame state goes
  to the world (eqs. 48-49), the object's position one reaction interval ``t`` after the frame
  arrived is predicted under gravity (eqs. 24-26), the analytic IK (elbow up, q4 and q5 held,
  eqs. 31-44) gives the joint targets, and the arm starts at once along sigmoid joint
  trajectories through the saturation blocks (Ch. III, Figs. 28-29:
  :func:`~vismanip.planning.interception.plan_interception`). When the second depth frame
  arrives, the prediction is recomputed from the second position and the motion is re-planned
  from the arm's current reference state ("the motion of the manipulator is modified", Ch. II).
  The thesis completes the blur's velocity there with ``v_z = (z_2 - z_1) / T`` (eq. 23;
  ``second_frame_velocity = "blur"``); by default the re-plan uses the displacement between
  the two positions instead (``"frames"``), which on the lab's throws is three times more
  accurate than the blur (median 0.13 against 0.44 m/s): the blur's work is the head start.
  By default the first plan moves only along the world axes the blur measures (x and z), as
  the thesis' own volume analysis assumes (Ch. IV: "the robot receives the velocity vectors
  along x and z from the first frame"; Delta y is the two-frame one); ``first_frame_axes =
  "all"`` moves along y too, towards the prediction with v_z = 0 (it intercepts less: README).
  A first detection nearer than ``first_frame_min_depth_m`` (0.6 m) does not move the arm: so
  near, the image motion that the unmeasured v_z adds to an off-axis cup (the perspective
  term) makes the first estimate too poor to act on, and the skill waits for the second frame.
- ``intercept-two-frame`` (the thesis' comparison, Ch. IV): the velocity from the two
  positions, ``(p_2 - p_1) / (t_2 - t_1)`` (plus ``g (t_2 - t_1) / 2``, so that it is the
  velocity at the second frame, not at the middle of the interval); the arm starts after the
  second frame, towards the same instant (the arm has ``t - 1/30`` s, eq. 50).
- *Rendezvous* (both skills, beyond the thesis): with ``rendezvous = "earliest"`` (default) the
  arm goes to the earliest point of the predicted path inside the volume where it can be
  waiting (:func:`~vismanip.planning.interception.earliest_rendezvous`) instead of the point
  predicted for the fixed instant ``t`` (``"reaction"``, the thesis); a point late on the path
  needs more of the prediction, an early one more of the arm.

Where the thesis leaves a choice (said again beside the code):

- *Sign of the blur.* A box-blurred streak is symmetric; the thesis reads the direction from
  where the unblurred object sits in it, which needs the depth frame at the start of the
  exposure. The lab's depth frame is taken at mid-exposure (the sub-frame nearest to it), so
  the first frame gives the motion's axis but not its sign. The sign is then the one whose
  prediction lies nearer the working volume (the operator throws the cup *into* the volume;
  ``sign_prior``), and it is checked against the displacement when the second frame comes.
- *Sigmoid acceleration.* ``accel`` chooses the blocks' acceleration: "limit" (default: the
  saturation value, the time-optimal motion that the Ch. IV volume analysis assumes), "arrive"
  (4 dtheta / t^2) or "thesis" (eq. 45's 2 dtheta / t^2, which arrives 41 % late from rest).
  ``trajectory="pass-through"`` instead reads eqs. 44-45 as the motion itself (constant
  acceleration, at the target at the deadline while moving); on 40 throws of
  kinect-intercept it intercepted 38 against the rest-to-rest blocks' 39, so the blocks stay
  the default.
  The trajectories are planned inside ``limit_fraction`` of the arm's limits, so that the
  controller's own margin does not clip them (the thesis: the controller disconnects the arm
  when a limit is exceeded).
- *Theta.* Eqs. 14-15 read from one unblurred depth frame measure the object's own slant
  and curvature, not its motion; on a cup the centre-to-edge difference often exceeds the
  distance (eq. 15 has no angle). ``theta_mode="edges"`` (default) uses the difference between
  the object's two edges along the motion; when even that has no angle the motion is taken
  parallel to the image plane (eq. 22's case), and the report says so.
- *Targets outside the joint ranges.* The thesis' saturation block clips the joint targets;
  we aim instead at the reachable tool position nearest the prediction (bounded least squares
  over q1-q3, q4 and q5 held), which the clipped target is not.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Literal, Sequence

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares

from ..camera.kinect import KINECT_DEPTH_RANGE_M, KINECT_EXPOSURE_S
from ..robot.ik_crs import crs_ik_position
from ..robot.kinematics import fk, link_capsules
from ..robot.models.crs_catalyst5 import WorkingVolume, crs_working_volume
from ..robot.spec import RobotSpec
from ..runtime import ArmState, Frame, JointCommand, SkillContext
from ..planning.interception import (
    InterceptionPlan,
    JointTrajectory,
    SigmoidProfile,
    camera_to_world,
    earliest_rendezvous,
    frames_needed_for_camera,
    plan_interception,
    predict_position,
    sample_segments,
)
from ..spatial import inv_T
from ..vision.depth_blobs import THESIS_AREA_RANGE_MM2, DepthBlob, detect_depth_blob, pixel_to_camera
from ..vision.motion_blur import BlurConfig, BlurVelocity, blur_velocity, refine_with_second_depth
from ..vision.self_filter import self_filter_mask

__all__ = ["InterceptSkillConfig", "BlurInterceptor", "TwoFrameInterceptor", "lab_blur_config", "nearest_reachable"]

log = logging.getLogger(__name__)


def lab_blur_config(camera_cfg=None, depth_exposure_fraction: float | None = None, **overrides) -> BlurConfig:
    """The blur analysis' settings for the lab's RGB-D camera.

    The lab (``vismanip.sim.camera``) renders the depth image once, at the sub-frame nearest
    mid-exposure: with K = 8 sub-frames that is sub-frame 3 or 4 (the two are equally near; the
    floating-point tie goes either way, about 3:1 for sub-frame 3 in the kinect-intercept
    scenario), i.e. the exposure fraction 0.5 -+ 1/16. ``depth_exposure_fraction`` is therefore
    0.5: the depth silhouette sits at the streak's centre and the sign of the motion cannot be
    read from the frame (module doc, *Sign*). The Kinect's depth noise coefficient is taken from
    the camera config when given.
    """
    kw: dict[str, Any] = {"depth_exposure_fraction": 0.5 if depth_exposure_fraction is None else depth_exposure_fraction}
    if camera_cfg is not None and getattr(camera_cfg, "depth_noise_coeff", 0.0) > 0:
        kw["depth_noise_coeff"] = float(camera_cfg.depth_noise_coeff)
    kw.update(overrides)
    return BlurConfig(**kw)


# the options of InterceptSkillConfig that take one of a few words
_CHOICES = {
    "trajectory": ("sigmoid", "pass-through"),
    "accel": ("limit", "arrive", "thesis"),
    "depth_from": ("median", "center"),
    "theta_mode": ("depth", "zero", "edges"),
    "sign_prior": ("volume", "none"),
    "first_vz": ("zero", "volume"),
    "first_frame_axes": ("all", "measured"),
    "rendezvous": ("reaction", "earliest"),
    "second_frame_velocity": ("frames", "blur"),
}


@dataclass(frozen=True)
class InterceptSkillConfig:
    """Options of the interception skills (module doc).

    reaction_s : the predefined interval t, s (the scenario's ``extras["reaction_s"]`` wins).
    trajectory : "sigmoid" (rest-to-rest sigmoid blocks, Ch. III) or "pass-through" (eq. 44's
        constant acceleration, at the target at the deadline while moving, then braking).
    accel : the sigmoid blocks' acceleration, "limit", "arrive" or "thesis".
    limit_fraction : plan within this fraction of the arm's velocity and acceleration limits.
    range_margin_rad : plan this far inside the joint ranges, rad. The lab's limit filter (like
        a real controller) keeps 0.01 rad from the range ends; a plan to the very end (the CRS
        shoulder rests at its lower limit, 0) was held there by the filter while the plan went
        on, so the arm fell behind its reference and every later command was clipped.
    area_range_mm2 : accepted blob areas at their depth, mm^2.
    background_margin_m : foreground = at least this much closer than the background, m.
    near_margin_m : blobs whose median depth is within this of the sensor's minimum are ignored, m.
    border_px : blobs closer than this to the image border are ignored, px.
    max_lost_fraction : blobs whose surrounding pixels have lost their depth return (valid in
        the background, none now: something nearer than the minimum range) above this fraction
        are ignored (the object is partly too near to be measured).
    depth_from : "median" (blob median) or "center" (the centre pixel, eqs. 46-47).
    depth_to_center_m : added to the measured depth, m (None: the scenario's object radius).
    gate_m : the second frame's blob must lie this close to the prediction from the first, m.
    theta_mode : eqs. 14-15's angle: "edges" (default: from the depth difference between the
        object's two edges along the motion, so that a round object's own curvature is not read
        as an angle), "depth" (centre and edge, as printed), or 0 ("zero").
    sign_prior : "volume" (module doc) or "none" (keep the estimator's arbitrary sign).
    replan_on_second_frame : (blur) re-plan when the second frame arrives (with the velocity
        that ``second_frame_velocity`` names).
    second_frame_velocity : (blur) the velocity the second-frame re-plan uses: "frames"
        (default: the displacement between the two positions, as the two-frame baseline; on the
        200 seed-0 throws its median error was 0.13 m/s against 0.44 m/s for "blur") or "blur"
        (the thesis: the blur's in-plane velocity completed by eq. 23's depth difference).
    check_sign_on_second_frame : (blur) flip the blur velocity if the displacement between the
        two frames disagrees with it (what ``second_frame_velocity = "blur"`` then uses; with
        "frames" the flip is only reported, ``sign_flipped_on_second_frame``: whether the
        first frame's sign was wrong).
    min_depth_m, max_depth_m : the sensor's valid depth, m (None: the scenario's
        ``extras["depth_range_m"]``, else the Kinect's default range 0.8-4.0 m).
    exposure_s : RGB exposure T, s (the scenario's ``extras["exposure_s"]`` wins).
    depth_exposure_fraction : when in the exposure the depth image is taken (None: the lab's, 0.5).
    nearest_reachable_target : aim at the nearest reachable point when the IK is outside the
        joint ranges (False: the thesis' clipped joint targets).
    rendezvous : where the arm goes: "reaction" (the thesis: the object's position predicted
        one reaction interval after the first frame) or "earliest" (default: the earliest point
        of the predicted path inside the volume at which the arm can be waiting, searched over
        ``rendezvous_horizon_s`` in steps of ``rendezvous_step_s`` with ``rendezvous_slack_s``
        to spare; :func:`~vismanip.planning.interception.earliest_rendezvous`; the reaction
        point when no such point is in reach).
    first_vz : (blur) the depth velocity assumed until the second frame: "zero" (the thesis)
        or "volume" (the one, within ``first_vz_max_mps``, whose prediction lies nearest the
        working volume, with the perspective term it implies; :meth:`BlurInterceptor._vz_by_volume`).
    first_frame_axes : (blur) what the first-frame plan moves along: "measured" (default: only
        the world axes whose velocity the blur measures - x and z at the thesis' mounting; the
        tool stays where it is along the camera's depth axis until the second frame gives v_z,
        the assumption of the thesis' own reachable-volume analysis, Ch. IV eqs. 54-57) or
        "all" (the prediction with v_z = 0 along every axis).
    first_frame_min_depth_m : (blur) a first detection nearer than this does not move the arm;
        it waits for the second frame (0: always move). At 0.4-0.6 m the first estimate's
        median speed error was 45 % (against 9-23 % farther), mostly the image motion of the
        unmeasured v_z. 0.6 m was chosen on the seed-0 campaign; with the final defaults it
        adds 4 interceptions of 200 there (0.94 against 0.92) and 1 on seed 1 (0.95 against
        0.945): a small gain, kept because the first estimates it discards are that poor.
    self_filter : remove the arm itself from the depth image before detection, once it has
        moved (its links as capsules from the joint reference at the frame's capture time, the
        paddle as a sphere; :func:`~vismanip.vision.self_filter.self_filter_mask`): a moving arm
        in view otherwise forms blobs of its own that merge with a cup passing near it. A blob
        next to removed pixels at its own depth is taken as cut and waits for the next frame
        (:meth:`_usable`). ``intercept-two-frame`` does not move before its second detection,
        so the filter never acts there.
    self_filter_padding_m : added to the links' and the paddle's radii, m (tracking error,
        depth noise).
    rgb_background : measure the blur's contrast against the first colour frame, the armed,
        empty scene that also starts the depth background (background subtraction, as the
        depth detection does; the arm does not move before the first detection). False:
        against the median colour around the object, which fails where the cup is seen across
        the floor's edge or the arm.
    """

    reaction_s: float = 0.1
    trajectory: Literal["sigmoid", "pass-through"] = "sigmoid"
    accel: Literal["limit", "arrive", "thesis"] = "limit"
    limit_fraction: float = 0.9
    range_margin_rad: float = 0.02
    area_range_mm2: tuple[float, float] = THESIS_AREA_RANGE_MM2
    background_margin_m: float = 0.10
    near_margin_m: float = 0.05
    border_px: int = 3
    max_lost_fraction: float = 0.1
    depth_from: Literal["median", "center"] = "median"
    depth_to_center_m: float | None = None
    gate_m: float = 0.35
    theta_mode: Literal["depth", "zero", "edges"] = "edges"
    sign_prior: Literal["volume", "none"] = "volume"
    replan_on_second_frame: bool = True
    check_sign_on_second_frame: bool = True
    second_frame_velocity: Literal["frames", "blur"] = "frames"
    min_depth_m: float | None = None
    max_depth_m: float | None = None
    exposure_s: float = KINECT_EXPOSURE_S
    depth_exposure_fraction: float | None = None
    nearest_reachable_target: bool = True
    rgb_background: bool = True
    self_filter: bool = True
    self_filter_padding_m: float = 0.03
    rendezvous: Literal["reaction", "earliest"] = "earliest"
    first_vz: Literal["zero", "volume"] = "zero"
    first_vz_max_mps: float = 6.0
    first_frame_axes: Literal["all", "measured"] = "measured"
    first_frame_min_depth_m: float = 0.6
    rendezvous_horizon_s: float = 0.35
    rendezvous_step_s: float = 0.005
    rendezvous_slack_s: float = 0.01

    def __post_init__(self) -> None:
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                options = " or ".join(", ".join(repr(x) for x in allowed).rsplit(", ", 1))
                raise ValueError(f"InterceptSkillConfig.{name}: expected {options}, got {getattr(self, name)!r}")
        if not 0.05 <= self.limit_fraction <= 1.0:
            raise ValueError(f"InterceptSkillConfig.limit_fraction: expected a value in [0.05, 1], got {self.limit_fraction!r}")
        if not 0 <= self.range_margin_rad < 0.2:
            raise ValueError(f"InterceptSkillConfig.range_margin_rad: expected a value in [0, 0.2) rad, got {self.range_margin_rad!r}")
        if not self.reaction_s > 0:
            raise ValueError(f"InterceptSkillConfig.reaction_s: expected a value > 0 s, got {self.reaction_s!r}")
        if not self.self_filter_padding_m >= 0:
            raise ValueError(f"InterceptSkillConfig.self_filter_padding_m: expected a value >= 0 m, got {self.self_filter_padding_m!r}")
        if not self.first_vz_max_mps > 0:
            raise ValueError(f"InterceptSkillConfig.first_vz_max_mps: expected a value > 0 m/s, got {self.first_vz_max_mps!r}")
        if not (self.rendezvous_horizon_s > 0 and self.rendezvous_step_s > 0 and self.rendezvous_slack_s >= 0):
            raise ValueError(
                "InterceptSkillConfig.rendezvous_horizon_s / rendezvous_step_s / rendezvous_slack_s: expected "
                f"> 0, > 0, >= 0 s, got {self.rendezvous_horizon_s!r}, {self.rendezvous_step_s!r}, {self.rendezvous_slack_s!r}"
            )


def _planning_spec(spec: RobotSpec, fraction: float, range_margin: float) -> RobotSpec:
    """The arm as the skill plans with it: ``fraction`` of the velocity and acceleration limits
    and the joint ranges shrunk by ``range_margin`` rad at both ends."""
    narrow = [j.name for j in spec.joints if j.q_max - j.q_min <= 2.0 * range_margin]
    if narrow:
        raise ValueError(f"range_margin_rad = {range_margin} rad leaves no range for joint(s) {', '.join(narrow)} of {spec.name}")
    joints = tuple(
        replace(
            j, qd_max=j.qd_max * fraction, qdd_max=j.qdd_max * fraction,
            q_min=j.q_min + range_margin, q_max=j.q_max - range_margin,
        )
        for j in spec.joints
    )
    lo, hi = np.array([j.q_min for j in joints]), np.array([j.q_max for j in joints])
    q_home = None if spec.q_home is None else np.clip(spec.q_home, lo, hi)
    return replace(spec, joints=joints, q_home=q_home)


@dataclass(frozen=True)
class PassThroughProfile:
    """Eq. 44 as a motion: from ``(q0, v0)`` with the constant acceleration that puts the joint
    at ``q1`` after ``T`` s, ``theta_ddot = 2 (dtheta - theta_dot_0 T) / T^2`` (eq. 45 when
    ``v0 = 0``), saturated at ``a_max`` and ``v_max`` (the saturation blocks; the joint then
    arrives later, at full acceleration, cruising at ``v_max`` if it must); once at ``q1`` it
    brakes to rest at ``a_max``. This is the motion the Ch. IV volume analysis assumes
    (``dx = a t^2 / 2`` from rest); the end effector passes the target at the deadline instead
    of stopping there.

    Attributes
    ----------
    q0, v0, q1 : rad, rad/s, rad; T : the requested arrival time, s.
    segments : ((duration_s, accel), ...) up to the arrival and then the braking.
    t_hit : when the joint is at ``q1``, s; saturated : whether a limit changed eq. 44's motion.
    """

    q0: float
    v0: float
    q1: float
    T: float
    segments: tuple[tuple[float, float], ...]
    t_hit: float
    saturated: bool

    @classmethod
    def plan(cls, q0: float, v0: float, q1: float, T: float, v_max: float, a_max: float) -> "PassThroughProfile":
        q0, v0, q1, T = float(q0), float(v0), float(q1), float(T)
        d = q1 - q0
        a = 2.0 * (d - v0 * T) / (T * T)  # eqs. 44-45
        if abs(a) <= a_max and abs(v0 + a * T) <= v_max:
            segs, t_hit, v_hit, sat = [(T, a)], T, v0 + a * T, False
        else:
            sat = True
            if abs(d) < 1e-12:
                segs, t_hit, v_hit = [], 0.0, v0
            else:
                sgn = math.copysign(1.0, d)
                A = sgn * a_max
                disc = v0 * v0 + 2.0 * A * d
                if disc < 0:  # cannot reach it while moving away at full deceleration: stop, then go
                    t_stop = abs(v0) / a_max
                    p = _sigmoid_plan(q0 + v0 * t_stop / 2.0, 0.0, q1, v_max, a_max)
                    return cls(q0, v0, q1, T, ((t_stop, A),) + p.segments, t_stop + p.duration_s, True)
                t_hit = (-v0 + sgn * math.sqrt(disc)) / A
                v_hit = v0 + A * t_hit
                if abs(v_hit) <= v_max:
                    segs = [(t_hit, A)]
                else:  # reach v_max, then cruise
                    t1 = max((sgn * v_max - v0) / A, 0.0)
                    d1 = v0 * t1 + 0.5 * A * t1 * t1
                    t2 = (d - d1) / (sgn * v_max)
                    segs, t_hit, v_hit = [(t1, A), (t2, 0.0)], t1 + t2, sgn * v_max
        if abs(v_hit) > 0:
            segs.append((abs(v_hit) / a_max, -math.copysign(a_max, v_hit)))
        segs = [(dt, acc) for dt, acc in segs if dt > 0]
        return cls(q0, v0, q1, T, tuple(segs), float(t_hit), sat)

    @property
    def duration_s(self) -> float:
        """Arrival time at ``q1`` (what :class:`JointTrajectory` reports as arrival), s."""
        return self.t_hit

    def sample(self, t_s: float) -> tuple[float, float, float]:
        inside, q, v, acc = sample_segments(self.q0, self.v0, self.segments, t_s)
        return (q, v, acc) if inside else (q, 0.0, 0.0)


def _sigmoid_plan(q0: float, v0: float, q1: float, v_max: float, a_max: float) -> SigmoidProfile:
    return SigmoidProfile.plan(q0, v0, q1, v_max, a_max)


def nearest_reachable(spec: RobotSpec, p_base: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
    """Joint positions (n,) within the ranges whose tool point is nearest ``p_base`` (3,) (base
    frame, m), moving q1-q3 only (q4, q5 held at ``q_seed``'s): bounded least squares."""
    q_seed = np.asarray(q_seed, dtype=float)
    lo, hi = spec.q_min[:3], spec.q_max[:3]
    x0 = np.clip(q_seed[:3], lo + 1e-9, hi - 1e-9)

    def resid(x):
        q = q_seed.copy()
        q[:3] = x
        return fk(spec, q)[:3, 3] - p_base

    sol = least_squares(resid, x0, bounds=(lo, hi), xtol=1e-10, ftol=1e-10, max_nfev=200)
    q = q_seed.copy()
    q[:3] = sol.x
    return q


@dataclass
class _Detection:
    frame: Frame
    blob: DepthBlob
    z_m: float
    p_cam: np.ndarray
    p_world: np.ndarray
    t_s: float  # when the depth image (the position) was taken


class _Interceptor:
    """Shared machinery of the two skills (module doc)."""

    name: ClassVar[str] = "intercept"
    uses_truth: ClassVar[bool] = False
    start_after_frames: ClassVar[int] = 1

    def __init__(self, config: InterceptSkillConfig | None = None, blur: BlurConfig | None = None, **overrides) -> None:
        cfg = config or InterceptSkillConfig()
        if overrides:
            cfg = replace(cfg, **overrides)
        self.config = cfg
        self._blur_override = blur

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        c = self.config
        ex = context.extras
        cams = [ci for ci in context.cameras.values() if ci.mount == "world" and ci.T_world_cam is not None]
        if ex.get("camera"):
            cams = [ci for ci in cams if ci.name == ex["camera"]]
        if not cams:
            raise ValueError(f"{self.name} needs a calibrated fixed RGB-D camera (CameraInfo.T_world_cam), got {list(context.cameras)}")
        if context.tool is None:
            raise ValueError(f"{self.name} needs a tool (the paddle) on the end effector")
        self.ctx = context
        self.cam = cams[0]
        self.K = self.cam.camera
        self.T_world_cam = np.asarray(self.cam.T_world_cam, dtype=float)
        self.T_world_base = np.asarray(context.T_world_base, dtype=float)
        self.T_base_world = inv_T(self.T_world_base)
        self.reaction_s = float(ex.get("reaction_s", c.reaction_s))
        self.exposure_s = float(ex.get("exposure_s", c.exposure_s))
        lo, hi = ex.get("depth_range_m", KINECT_DEPTH_RANGE_M)
        self.min_depth = float(c.min_depth_m if c.min_depth_m is not None else lo)
        self.max_depth = float(c.max_depth_m if c.max_depth_m is not None else hi)
        if not 0.0 <= self.min_depth < self.max_depth:
            raise ValueError(f"{self.name}: expected a valid depth range 0 <= min < max (m), got {self.min_depth!r}, {self.max_depth!r}")
        if "working_volume_center_m" in ex:
            self.volume = WorkingVolume(np.asarray(ex["working_volume_center_m"], float), np.asarray(ex["working_volume_size_m"], float))
        else:
            v = crs_working_volume(context.robot)
            self.volume = WorkingVolume((self.T_world_base @ np.append(v.center, 1.0))[:3], v.size)
        self.depth_offset = float(c.depth_to_center_m if c.depth_to_center_m is not None else ex.get("object_radius_m", 0.0))
        frac = c.depth_exposure_fraction if c.depth_exposure_fraction is not None else ex.get("depth_exposure_fraction")
        self.blur_cfg = self._blur_override or lab_blur_config(
            None, depth_exposure_fraction=frac, theta_mode=c.theta_mode,
            **({"depth_noise_coeff": float(ex["depth_noise_coeff"])} if ex.get("depth_noise_coeff") else {}),
        )
        self.depth_fraction = self.blur_cfg.depth_exposure_fraction
        self.plan_spec = _planning_spec(context.robot, c.limit_fraction, c.range_margin_rad)
        self.gravity = np.asarray(context.gravity, dtype=float)
        self.axes_known_first = np.array(frames_needed_for_camera(self.T_world_cam[:3, :3])) == 1
        self.rng = context.rng
        self.bg: np.ndarray | None = None  # per-pixel farthest depth seen (inf: no return)
        self.bg_rgb: np.ndarray | None = None  # the first colour frame: the armed, empty scene
        self.detections: list[_Detection] = []
        self.frames_seen = 0
        self.traj: JointTrajectory | None = None
        self.q_hold: np.ndarray | None = None
        self.t_deadline: float | None = None
        self.plans: list[dict[str, Any]] = []
        self.first_estimate: dict[str, Any] | None = None
        self.blur: BlurVelocity | None = None
        self.blur_failed = ""
        self.detect_reasons: list[str] = []
        self.sign_flipped_on_second = False
        self.first_frame_skipped = False
        self.theta_fallback = False
        self.failure_reason = ""
        self.t_motion_start: float | None = None

    # ------------------------------------------------------------------ detection
    def _background_for_detector(self) -> np.ndarray:
        bg = self.bg.copy()
        bg[~np.isfinite(bg)] = np.nan  # no return: any valid depth there is foreground
        return bg

    def _usable(self, blob: DepthBlob, depth: np.ndarray, arm: np.ndarray | None = None, raw: np.ndarray | None = None) -> bool:
        """Whether the blob is the whole object: not cut by the image border, not at the ends of
        the depth range, and not next to pixels that lost their return (part of the object
        nearer than the sensor's minimum range hides the background there) or that the
        self-filter removed at the object's own depth (``arm``, with the unfiltered ``raw``
        depth: they may be the object's side nearest the arm, cut away; the arm seen behind or
        in front of the object, more than ``background_margin_m`` away in depth, is not a cut)."""
        c = self.config
        h, w = depth.shape
        vv, uu = np.nonzero(blob.mask)
        b = c.border_px
        if uu.min() < b or vv.min() < b or uu.max() > w - 1 - b or vv.max() > h - 1 - b:
            return False
        if not (self.min_depth + c.near_margin_m <= blob.depth_m <= self.max_depth - c.near_margin_m):
            return False
        v0, v1 = max(0, vv.min() - 3), min(h, vv.max() + 4)
        u0, u1 = max(0, uu.min() - 3), min(w, uu.max() + 4)
        m = blob.mask[v0:v1, u0:u1].astype(np.uint8)
        ring = ndimage.binary_dilation(m > 0, structure=np.ones((5, 5), bool)) & (m == 0)
        lost = ~np.isfinite(depth[v0:v1, u0:u1]) & np.isfinite(self.bg[v0:v1, u0:u1])
        if arm is not None:
            at_object = np.abs(raw[v0:v1, u0:u1] - blob.depth_m) <= c.background_margin_m
            lost = (lost & ~arm[v0:v1, u0:u1]) | (arm[v0:v1, u0:u1] & at_object)
        return bool(np.mean(lost[ring]) <= c.max_lost_fraction) if ring.any() else True

    def _detect(self, f: Frame) -> tuple[_Detection | None, list[DepthBlob]]:
        c = self.config
        depth = np.asarray(f.depth_m, dtype=np.float64)
        far = np.where(np.isfinite(depth), depth, np.inf)
        if self.bg is None:
            self.bg = far.copy()
            self.bg_rgb = f.rgb
            return None, []
        arm = self._arm_pixels(f, depth)
        seen = depth if arm is None else np.where(arm, np.nan, depth)
        det = detect_depth_blob(
            seen, self.K, background_m=self._background_for_detector(), margin_m=c.background_margin_m,
            min_depth_m=self.min_depth, max_depth_m=self.max_depth, area_range_mm2=c.area_range_mm2,
        )
        # valid readings only: a pixel with no return now (too near: the object itself close
        # to the camera) keeps its background
        self.bg = np.where(np.isfinite(depth), np.maximum(self.bg, depth), self.bg)
        if not det.success:
            self.detect_reasons.append(det.reason)
            return None, []
        blobs = [b for b in det.candidates if self._usable(b, seen, arm, depth)]
        if not blobs:
            self.detect_reasons.append("blobs only at the image border, the near end of the depth range or cut by the arm")
            return None, []
        return self._to_detection(f, blobs[0]), blobs

    def _arm_pixels(self, f: Frame, depth: np.ndarray) -> np.ndarray | None:
        """``config.self_filter``: the foreground pixels that see the arm (None while the arm
        has not moved: it is then part of the background)."""
        c = self.config
        if not c.self_filter or self.traj is None:
            return None
        q = self.traj.sample(f.t_capture_s)[0]
        caps = link_capsules(self.ctx.robot, q, self.T_world_base)
        tool = self.ctx.tool
        if tool.radius_m > 0:
            p_tool = (self.T_world_base @ fk(self.ctx.robot, q) @ tool.T_ee_tool)[:3, 3]
            caps.append((p_tool, p_tool, tool.radius_m))
        bg = self.bg
        front = np.isfinite(depth) & (~np.isfinite(bg) | (depth < bg - c.background_margin_m))
        return self_filter_mask(depth, self.K, self.T_world_cam, caps, c.self_filter_padding_m, candidates=front)

    def _first_detection(self, f: Frame, state: ArmState) -> _Detection | None:
        """Look for the object until it is first found; then the reaction interval starts:
        the arm has ``t`` from now (Ch. IV), the same instant for both skills."""
        d, _ = self._detect(f)
        if d is None:
            return None
        self.detections.append(d)
        self.t_deadline = state.t_s + self.reaction_s
        return d

    def _to_detection(self, f: Frame, blob: DepthBlob) -> _Detection:
        z = (blob.depth_m if self.config.depth_from == "median" else blob.z_m) + self.depth_offset
        p_cam = pixel_to_camera(blob.center_uv[0], blob.center_uv[1], z, self.K)  # eqs. 7-11
        p_w = self.T_world_cam[:3, :3] @ p_cam + self.T_world_cam[:3, 3]  # eq. 48
        t = f.t_capture_s + (self.depth_fraction - 0.5) * self.exposure_s
        return _Detection(f, blob, float(z), p_cam, p_w, float(t))

    def _associate(self, f: Frame, blobs: list[DepthBlob], p_pred: np.ndarray) -> _Detection | None:
        """The blob nearest the predicted world position, within ``gate_m``."""
        best, best_d = None, math.inf
        for b in blobs:
            d = self._to_detection(f, b)
            dist = float(np.linalg.norm(d.p_world - p_pred))
            if dist < best_d:
                best, best_d = d, dist
        return best if best_d <= self.config.gate_m else None

    def _two_frame_velocity(self, d1: _Detection, d2: _Detection) -> np.ndarray:
        """The velocity at the second frame from two positions: ``(p_2 - p_1) / T`` is the mean
        velocity over the interval, the velocity at its middle; under gravity the velocity at
        ``t_2`` is that plus ``g T / 2`` (exact without drag; the thesis' two-frame method stops
        at the mean, a 0.16 m/s bias in v_z at 30 fps; the cup's drag, which neither term
        models, leaves a few cm/s)."""
        dt = d2.t_s - d1.t_s
        return (d2.p_world - d1.p_world) / dt + 0.5 * self.gravity * dt

    # ------------------------------------------------------------------ planning
    def _predict(self, p_w: np.ndarray, v_w: np.ndarray, t_from: float, t_to: float) -> np.ndarray:
        return predict_position(p_w, v_w, t_to - t_from, self.gravity)  # eqs. 24-26

    def _aim(
        self, t_now: float, q_now: np.ndarray, qd_now: np.ndarray, p_w: np.ndarray, v_w: np.ndarray, t_from: float, label: str,
        hold_axes: np.ndarray | None = None,
    ) -> None:
        """Plan towards the object seen at ``p_w`` with velocity ``v_w`` at ``t_from``: at the
        reaction deadline (the thesis) or at the earliest rendezvous (``config.rendezvous``).
        ``hold_axes`` (3,) bool: world axes along which the tool stays where it is."""
        c = self.config
        if hold_axes is not None and np.any(hold_axes):
            tool = (self.T_world_base @ fk(self.plan_spec, q_now))[:3, 3]

            def predict(t):
                return np.where(hold_axes, tool, self._predict(p_w, v_w, t_from, t))
        else:
            def predict(t):
                return self._predict(p_w, v_w, t_from, t)

        t_target, note = self.t_deadline, "reaction interval"
        if c.rendezvous == "earliest":
            times = t_now + c.rendezvous_step_s * np.arange(1, int(c.rendezvous_horizon_s / c.rendezvous_step_s) + 1)
            rv = earliest_rendezvous(
                self.plan_spec, q_now, qd_now, t_now, predict, times,
                working_volume=self.volume, slack_s=c.rendezvous_slack_s, T_world_base=self.T_world_base,
            )
            if math.isfinite(rv.t_s):
                t_target, note = rv.t_s, f"earliest rendezvous ({rv.reason})"
            else:
                note = f"reaction interval ({rv.reason})"
        self._plan(t_now, q_now, qd_now, predict(t_target), label, t_target, note)

    def _plan(
        self, t_now: float, q_now: np.ndarray, qd_now: np.ndarray, p_target_w: np.ndarray, label: str,
        t_target: float, aim_note: str = "reaction interval",
    ) -> None:
        c = self.config
        T = max(t_target - t_now, 1e-3)
        spec = self.plan_spec
        p_b = (self.T_base_world @ np.append(p_target_w, 1.0))[:3]
        ik = crs_ik_position(p_b, q4=q_now[3], q5=q_now[4], spec=spec)
        aim_w = p_target_w
        note = ik.reason
        if not ik.success and c.nearest_reachable_target:
            q_r = nearest_reachable(spec, p_b, ik.q if np.all(np.isfinite(ik.q)) else q_now)
            aim_w = (self.T_world_base @ fk(spec, q_r))[:3, 3]
        plan: InterceptionPlan = plan_interception(
            spec, q_now, aim_w, T, qd_now=qd_now, accel=c.accel, t0_s=t_now, T_world_base=self.T_world_base,
        )
        if c.trajectory == "pass-through" and plan.q_target is not None:
            q_t = plan.q_target.copy()
            q_t[3:] = q_now[3:]  # the wrist is held (after eq. 44)
            profiles = tuple(
                PassThroughProfile.plan(q_now[i], qd_now[i], q_t[i], T, spec.qd_max[i], spec.qdd_max[i]) for i in range(spec.n)
            )
            traj = JointTrajectory(profiles, t_now)
            q_at = traj.sample(t_now + T)[0]
            miss = float(np.linalg.norm((self.T_world_base @ fk(spec, q_at))[:3, 3] - np.asarray(aim_w)))
            late = [spec.joints[i].name for i, p in enumerate(profiles) if p.t_hit > T + 1e-9]
            plan = replace(
                plan, trajectory=traj, miss_at_deadline_m=miss, success=not late,
                reason="ok" if not late else "saturated, late: " + ", ".join(late),
                saturated={**plan.saturated, "acceleration": np.array([p.saturated for p in profiles])},
            )
        rec = {
            "label": label,
            "t_s": t_now,
            "deadline_s": self.t_deadline,
            "target_time_s": float(t_target),
            "aim": aim_note,
            "p_target_world": p_target_w.tolist(),
            "p_aim_world": np.asarray(aim_w).tolist(),
            "ik": note,
            "target_in_volume": bool(self.volume.contains(p_target_w)),
            "success": plan.success,
            "reason": plan.reason,
            "saturated": {k: np.asarray(v).tolist() for k, v in plan.saturated.items()},
        }
        if plan.trajectory is None:
            self.failure_reason = self.failure_reason or "unreachable"
            rec["detail"] = plan.reason
        else:
            self.traj = plan.trajectory
            rec["arrival_s"] = plan.trajectory.arrival_s.tolist()
            rec["miss_at_deadline_m"] = plan.miss_at_deadline_m
            if self.t_motion_start is None:
                self.t_motion_start = t_now
        self.plans.append(rec)

    def _reference(self, t: float, state: ArmState) -> tuple[np.ndarray, np.ndarray]:
        """The commanded state now (trajectory) or the held one, to start a new plan from."""
        if self.traj is not None:
            q, qd, _ = self.traj.sample(t)
            return q, qd
        return self.q_hold.copy(), np.zeros_like(self.q_hold)

    def _sign_by_volume(self, p_w: np.ndarray, v_w: np.ndarray, t_from: float) -> tuple[np.ndarray, bool]:
        """Of +-v, the one whose prediction at the deadline is nearer the working volume."""
        best, best_key = v_w, None
        for s in (1.0, -1.0):
            p = self._predict(p_w, s * v_w, t_from, self.t_deadline)
            outside = np.maximum(0.0, np.abs(p - self.volume.center) - self.volume.half_extents)
            key = (float(np.linalg.norm(outside)), float(np.linalg.norm(p - self.volume.center)))
            if best_key is None or key < best_key:
                best, best_key = s * v_w, key
        return best, bool(np.dot(best, v_w) < 0)

    def _vz_by_volume(self, p_cam: np.ndarray, v_img: np.ndarray, t_from: float, free_sign: bool) -> tuple[np.ndarray, bool]:
        """``first_vz = "volume"``: the depth velocity the first frame cannot measure, chosen so
        that the prediction at the deadline lies nearest the working volume (the cup is thrown
        *into* it). The blur measures the image motion, ``z u_dot / f = X_dot - (X / Z) Z_dot``,
        so each candidate ``Z_dot`` also changes the in-plane velocity (the perspective term
        that :func:`~vismanip.vision.motion_blur.refine_with_second_depth` removes once the
        second frame gives ``Z_dot``). Returns the camera-frame velocity and whether the blur's
        sign was flipped."""
        c = self.config
        R = self.T_world_cam[:3, :3]
        p_w = R @ p_cam + self.T_world_cam[:3, 3]
        vz = np.arange(-c.first_vz_max_mps, c.first_vz_max_mps + 1e-9, 0.05)
        best, best_key, flip = None, None, False
        for sgn in ((1.0, -1.0) if free_sign else (1.0,)):
            V = np.zeros((vz.size, 3))
            V[:, 0] = sgn * v_img[0] + p_cam[0] / p_cam[2] * vz
            V[:, 1] = sgn * v_img[1] + p_cam[1] / p_cam[2] * vz
            V[:, 2] = vz
            P = p_w[None, :] + (V @ R.T) * (self.t_deadline - t_from) + 0.5 * self.gravity[None, :] * (self.t_deadline - t_from) ** 2
            outside = np.linalg.norm(np.maximum(0.0, np.abs(P - self.volume.center) - self.volume.half_extents), axis=1)
            central = np.linalg.norm(P - self.volume.center, axis=1)
            # nearest the volume; among the candidates inside it, the smallest |v_z| (the thesis' 0)
            key = outside * 1e3 + np.where(outside > 0, central, np.abs(vz) * 1e-3)
            i = int(np.argmin(key))
            if best_key is None or key[i] < best_key:
                best, best_key, flip = V[i], float(key[i]), sgn < 0
        return best, flip

    # ------------------------------------------------------------------ per control cycle
    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        if self.q_hold is None:
            self.q_hold = np.asarray(state.q, dtype=float).copy()
        for f in frames:
            if f.camera_name == self.cam.name and f.depth_m is not None:
                self.frames_seen += 1
                self._on_frame(f, state)
        t_next = state.t_s + self.ctx.control_period_s
        if self.traj is None:
            return JointCommand(q=self.q_hold.copy(), qd=np.zeros_like(self.q_hold))
        q, qd, _ = self.traj.sample(t_next)
        return JointCommand(q=q, qd=qd)

    def _on_frame(self, f: Frame, state: ArmState) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _estimate_record(self, t_v: float, p_t: float, p_w: np.ndarray, v_w: np.ndarray, known: np.ndarray, how: str) -> dict:
        return {
            "t_s": float(t_v),
            "p_t_s": float(p_t),
            "p_world": np.asarray(p_w).tolist(),
            "v_world": np.asarray(v_w).tolist(),
            "axes_known": [bool(k) for k in known],
            "method": how,
        }

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "frames_seen": self.frames_seen,
            "detections": len(self.detections),
            "plans": self.plans,
            "t_motion_start_s": self.t_motion_start,
            "t_deadline_s": self.t_deadline,
            "reaction_s": self.reaction_s,
        }
        if self.detections:
            out["t_first_detection_s"] = self.detections[0].t_s
            out["first_detection_frame"] = self.detections[0].frame.index
        if self.first_estimate is not None:
            out["first_estimate"] = self.first_estimate
        if self.blur is not None:
            e = self.blur.estimate
            out["blur"] = {
                "success": self.blur.success,
                "reason": self.blur.reason,
                "speed_mps": self.blur.speed_mps,
                "speed_small_angle_mps": self.blur.speed_small_angle_mps,
                "speed_lin_mps": self.blur.speed_lin_mps,
                "theta_rad": self.blur.theta_rad,
                "K_px": e.K_px,
                "D_px": e.D_px,
                "regime": e.regime,
                "direction_uv": e.direction_uv.tolist(),
                "sign_known": e.sign_known,
                "streak_center_uv": e.streak_center_uv.tolist(),
                "v_cam": self.blur.v_cam.tolist(),
                "sign_flipped_on_second_frame": self.sign_flipped_on_second,
                "first_frame_skipped": self.first_frame_skipped,
                "theta_fallback_zero": self.theta_fallback,
            }
        if self.blur_failed:
            out["blur_failed"] = self.blur_failed
        if not self.detections:
            out["failure_reason"] = "not detected"
            out["detail"] = self.detect_reasons[-1] if self.detect_reasons else "no frame with the object"
        elif self.traj is None:
            out["failure_reason"] = self.failure_reason or "no velocity"
        elif self.failure_reason:
            out["failure_reason"] = self.failure_reason
        return out


class BlurInterceptor(_Interceptor):
    """Skill ``intercept-blur``: the thesis' method, moving after the first frame (module doc)."""

    name: ClassVar[str] = "intercept-blur"
    start_after_frames: ClassVar[int] = 1

    def _on_frame(self, f: Frame, state: ArmState) -> None:
        if len(self.detections) == 0:
            d = self._first_detection(f, state)
            if d is None:
                return
            if f.rgb is None:
                self.blur_failed = "no colour image"
                return
            blob = d.blob
            if self.depth_offset:
                # the blur is the motion of the silhouette, about one radius behind the near
                # surface the depth camera reads (module doc)
                blob = replace(blob, z_m=d.z_m, p_cam=d.p_cam)
            bg_rgb = self.bg_rgb if self.config.rgb_background else None
            bv = blur_velocity(f.rgb, f.depth_m, blob, self.K, self.exposure_s, self.blur_cfg, rng=self.rng, background_rgb=bg_rgb)
            if not bv.success and self.blur_cfg.theta_mode != "zero" and ("eq. 15" in bv.reason or "eq. 17" in bv.reason):
                # no angle fits the depth difference (it is the object's shape, not its
                # motion): the motion is taken parallel to the image plane (eq. 22's case)
                self.theta_fallback = True
                bv = blur_velocity(
                    f.rgb, f.depth_m, blob, self.K, self.exposure_s, replace(self.blur_cfg, theta_mode="zero"), rng=self.rng,
                    background_rgb=bg_rgb,
                )
            self.blur = bv
            if not bv.success:
                self.blur_failed = bv.reason  # wait for the second frame (two-frame velocity)
                return
            flipped = False
            if self.config.first_vz == "volume":
                v_cam, flipped = self._vz_by_volume(d.p_cam, bv.v_cam, d.t_s, not bv.estimate.sign_known and self.config.sign_prior == "volume")
                bv = replace(bv, v_cam=v_cam)
                self.blur = bv
                _, v_w = camera_to_world(d.p_cam, v_cam, self.T_world_cam)  # eq. 49
            else:
                _, v_w = camera_to_world(d.p_cam, bv.v_cam, self.T_world_cam)  # eq. 49
                if not bv.estimate.sign_known and self.config.sign_prior == "volume":
                    v_w, flipped = self._sign_by_volume(d.p_world, v_w, d.t_s)
                if flipped:
                    self.blur = replace(bv, v_cam=-bv.v_cam)
            self.v_world = v_w
            self.first_estimate = self._estimate_record(d.t_s, d.t_s, d.p_world, v_w, self.axes_known_first, "blur")
            if d.z_m < self.config.first_frame_min_depth_m:
                # nearer than this, the image motion that the unknown v_z adds (the perspective
                # term) makes the first estimate too poor to move on: wait for the second frame
                self.first_frame_skipped = True
                return
            q, qd = self._reference(state.t_s, state)
            label = "first frame (blur, v_z = 0)" if self.config.first_vz == "zero" else "first frame (blur, v_z from the volume prior)"
            hold = ~self.axes_known_first if self.config.first_frame_axes == "measured" else None
            self._aim(state.t_s, q, qd, d.p_world, v_w, d.t_s, label, hold_axes=hold)
            return
        if len(self.detections) == 1:
            d1 = self.detections[0]
            _, blobs = self._detect(f)
            if not blobs:
                return
            if self.blur is not None and self.blur.success:
                p_pred = self._predict(d1.p_world, self.v_world, d1.t_s, f.t_capture_s)
            else:
                p_pred = d1.p_world
            d2 = self._associate(f, blobs, p_pred)
            if d2 is None:
                return
            self.detections.append(d2)
            dt = d2.t_s - d1.t_s
            blur_ok = self.blur is not None and self.blur.success
            if blur_ok:
                bv = self.blur
                disp = d2.p_cam - d1.p_cam
                if self.config.check_sign_on_second_frame and float(np.dot(disp[:2], bv.v_cam[:2])) < 0:
                    bv = replace(bv, v_cam=-bv.v_cam)
                    self.sign_flipped_on_second = True
            if blur_ok and self.config.second_frame_velocity == "blur":
                # eq. 23, v_z = (z_2 - z_1) / T, z_1 from the first position (read from p_cam)
                bv2 = refine_with_second_depth(replace(bv, p_cam=d1.p_cam), d2.z_m, dt, d2.p_cam)
                _, v_w = camera_to_world(d2.p_cam, bv2.v_cam, self.T_world_cam)
                how = "blur + depth difference"
            else:
                # beyond the thesis (config doc): once two positions exist, their displacement
                # measures the velocity better than the first frame's blur did
                v_w = self._two_frame_velocity(d1, d2)
                how = "two frames" if blur_ok else "two frames (blur failed)"
                if not blur_ok:
                    self.first_estimate = self._estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), how)
            self.v_world = v_w
            self.second_estimate = self._estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), how)
            if self.config.replan_on_second_frame or self.traj is None:
                q, qd = self._reference(state.t_s, state)
                self._aim(state.t_s, q, qd, d2.p_world, v_w, d2.t_s, f"second frame ({how})")

    def report(self) -> dict[str, Any]:
        out = super().report()
        if getattr(self, "second_estimate", None) is not None:
            out["second_estimate"] = self.second_estimate
        return out


class TwoFrameInterceptor(_Interceptor):
    """Skill ``intercept-two-frame``: velocity from two depth frames, moving after the second
    (the thesis' comparison, Ch. IV; module doc)."""

    name: ClassVar[str] = "intercept-two-frame"
    start_after_frames: ClassVar[int] = 2

    def _on_frame(self, f: Frame, state: ArmState) -> None:
        if len(self.detections) == 0:
            self._first_detection(f, state)
            return
        if len(self.detections) == 1:
            d1 = self.detections[0]
            _, blobs = self._detect(f)
            if not blobs:
                return
            d2 = self._associate(f, blobs, d1.p_world)
            if d2 is None:
                return
            self.detections.append(d2)
            v_w = self._two_frame_velocity(d1, d2)
            self.first_estimate = self._estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), "two frames")
            q, qd = self._reference(state.t_s, state)
            self._aim(state.t_s, q, qd, d2.p_world, v_w, d2.t_s, "second frame (two-frame velocity)")
