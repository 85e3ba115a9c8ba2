"""The two interception skills, ``intercept-blur`` and ``intercept-two-frame`` (the thesis,
papers/004): what each does with a frame, and the planning both share."""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Any, ClassVar, Sequence

import numpy as np

from ...camera.kinect import KINECT_DEPTH_RANGE_M
from ...planning.interception import (
    InterceptionPlan,
    InterceptionSettings,
    InterceptionTarget,
    JointState,
    RendezvousSettings,
    camera_to_world,
    earliest_rendezvous,
    frames_needed_for_camera,
    plan_interception,
    predict_position,
)
from ...robot.kinematics import fk
from ...robot.models.crs_catalyst5 import WorkingVolume, crs_working_volume
from ...runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ...spatial import inv_T
from ...vision.depth_blobs import DepthBlob, detect_depth_blob, pixel_to_camera
from ...vision.motion_blur import BlurConfig, BlurFailure, BlurVelocity, blur_velocity, refine_with_second_depth
from ..options import apply_options
from .config import InterceptSkillConfig, lab_blur_config
from .perception import Detection, arm_capsules, arm_pixels, blob_is_whole, detector_background, update_background
from .planning import aim_point, pass_through_plan, planning_spec
from .state import InterceptState
from .velocity import VolumePrior, estimate_record, two_frame_velocity

__all__ = ["BlurInterceptor", "TwoFrameInterceptor"]

log = logging.getLogger(__name__)


class _Interceptor:
    """Shared machinery of the two skills: the episode's setup (:meth:`reset`), detection
    (:mod:`.perception`), planning (:meth:`_aim`, :mod:`.planning`) and the report; the
    changing state is ``self.state`` (:class:`~.state.InterceptState`).

    *Rendezvous* (both skills, beyond the thesis): with ``rendezvous = "earliest"`` (default)
    the arm goes to the earliest point of the predicted path inside the volume where it can be
    waiting (:func:`~vismanip.planning.interception.earliest_rendezvous`) instead of the point
    predicted for the fixed instant ``t`` (``"reaction"``, the thesis); a point late on the path
    needs more of the prediction, an early one more of the arm.
    """

    name: ClassVar[str] = "intercept"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("intercept",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    start_after_frames: ClassVar[int] = 1

    def __init__(self, config: InterceptSkillConfig | None = None, blur: BlurConfig | None = None, **overrides) -> None:
        """``overrides``: options (fields of :class:`InterceptSkillConfig`) replaced in ``config``;
        ``blur``: the blur analysis' settings (default: :func:`lab_blur_config` of the scenario)."""
        self.config = apply_options(self.name, config or InterceptSkillConfig(), overrides)
        self._blur_override = blur
        self.state = InterceptState()

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        """The episode's setup from ``context``, and a new :class:`~.state.InterceptState`."""
        c = self.config
        ex = context.extras
        self._take_camera(context)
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
        self.plan_spec = planning_spec(context.robot, c.limit_fraction, c.range_margin_rad)
        self.gravity = np.asarray(context.gravity, dtype=float)
        self.axes_known_first = np.array(frames_needed_for_camera(self.T_world_cam[:3, :3])) == 1
        self.rng = context.rng
        self.state = InterceptState()

    def _take_camera(self, context: SkillContext) -> None:
        """The calibrated fixed RGB-D camera (``extras["camera"]`` names it), the tool check and
        the frames' poses."""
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

    # ------------------------------------------------------------------ detection
    def _usable(self, blob: DepthBlob, depth: np.ndarray, arm: np.ndarray | None = None, raw: np.ndarray | None = None) -> bool:
        """:func:`~.perception.blob_is_whole` with this episode's background and depth range."""
        return blob_is_whole(blob, depth, self.state.bg, self.config, (self.min_depth, self.max_depth), arm, raw)

    def _detect(self, f: Frame) -> tuple[Detection | None, list[DepthBlob]]:
        """The object in depth frame ``f`` (the first frame only starts the background) and
        every usable blob, nearest first (:mod:`.perception`)."""
        c = self.config
        s = self.state
        depth = np.asarray(f.depth_m, dtype=np.float64)
        far = np.where(np.isfinite(depth), depth, np.inf)
        if s.bg is None:
            s.bg = far.copy()
            s.bg_rgb = f.rgb
            return None, []
        arm = self._arm_pixels(f, depth)
        seen = depth if arm is None else np.where(arm, np.nan, depth)
        det = detect_depth_blob(
            seen, self.K, background_m=detector_background(s.bg), margin_m=c.background_margin_m,
            min_depth_m=self.min_depth, max_depth_m=self.max_depth, area_range_mm2=c.area_range_mm2,
        )
        s.bg = update_background(s.bg, depth)
        if not det.success:
            s.detect_reasons.append(det.reason)
            return None, []
        blobs = [b for b in det.candidates if self._usable(b, seen, arm, depth)]
        if not blobs:
            s.detect_reasons.append("blobs only at the image border, the near end of the depth range or cut by the arm")
            return None, []
        return self._to_detection(f, blobs[0]), blobs

    def _arm_pixels(self, f: Frame, depth: np.ndarray) -> np.ndarray | None:
        """``config.self_filter``: the foreground pixels that see the arm (None while the arm
        has not moved: it is then part of the background)."""
        c = self.config
        if not c.self_filter or self.state.traj is None:
            return None
        q = self.state.traj.sample(f.t_capture_s)[0]
        caps = arm_capsules(self.ctx.robot, self.ctx.tool, q, self.T_world_base)
        return arm_pixels(depth, self.state.bg, self.K, self.T_world_cam, caps, c)

    def _first_detection(self, f: Frame, state: ArmState) -> Detection | None:
        """Look for the object until it is first found; then the reaction interval starts:
        the arm has ``t`` from now (Ch. IV), the same instant for both skills."""
        d, _ = self._detect(f)
        if d is None:
            return None
        self.state.detections.append(d)
        self.state.t_deadline = state.t_s + self.reaction_s
        return d

    def _to_detection(self, f: Frame, blob: DepthBlob) -> Detection:
        z = (blob.depth_m if self.config.depth_from == "median" else blob.z_m) + self.depth_offset
        p_cam = pixel_to_camera(blob.center_uv[0], blob.center_uv[1], z, self.K)  # eqs. 7-11
        p_w = self.T_world_cam[:3, :3] @ p_cam + self.T_world_cam[:3, 3]  # eq. 48
        t = f.t_capture_s + (self.depth_fraction - 0.5) * self.exposure_s
        return Detection(frame=f, blob=blob, z_m=float(z), p_cam=p_cam, p_world=p_w, t_s=float(t))

    def _associate(self, f: Frame, blobs: list[DepthBlob], p_pred: np.ndarray) -> Detection | None:
        """The blob nearest the predicted world position, within ``gate_m``."""
        best, best_d = None, math.inf
        for b in blobs:
            d = self._to_detection(f, b)
            dist = float(np.linalg.norm(d.p_world - p_pred))
            if dist < best_d:
                best, best_d = d, dist
        return best if best_d <= self.config.gate_m else None

    def _two_frame_velocity(self, d1: Detection, d2: Detection) -> np.ndarray:
        """:func:`~.velocity.two_frame_velocity` under this episode's gravity."""
        return two_frame_velocity(d1, d2, self.gravity)

    def _volume_prior(self) -> VolumePrior:
        return VolumePrior(self.volume, self.gravity, self.state.t_deadline)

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

        t_target, note = self.state.t_deadline, "reaction interval"
        if c.rendezvous == "earliest":
            times = t_now + c.rendezvous_step_s * np.arange(1, int(c.rendezvous_horizon_s / c.rendezvous_step_s) + 1)
            rv = earliest_rendezvous(
                self.plan_spec, JointState(q_now, qd_now, t_now), predict, times,
                RendezvousSettings(working_volume=self.volume, slack_s=c.rendezvous_slack_s, T_world_base=self.T_world_base),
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
        """Plan from ``(q_now, qd_now)`` at ``t_now`` to the tool at ``p_target_w`` (world) at
        ``t_target`` (:func:`~vismanip.planning.interception.plan_interception`), record it and,
        when it has a trajectory, follow it."""
        c = self.config
        T = max(t_target - t_now, 1e-3)
        spec = self.plan_spec
        aim_w, note = aim_point(spec, p_target_w, q_now, self.T_world_base, self.T_base_world, c.nearest_reachable_target)
        plan: InterceptionPlan = plan_interception(
            spec, JointState(q_now, qd_now, t_now), InterceptionTarget(aim_w, T),
            InterceptionSettings(accel=c.accel, T_world_base=self.T_world_base),
        )
        if c.trajectory == "pass-through" and plan.q_target is not None:
            plan = pass_through_plan(plan, spec, q_now, qd_now, T, t_now, aim_w, self.T_world_base)
        rec = {
            "label": label,
            "t_s": t_now,
            "deadline_s": self.state.t_deadline,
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
        self._adopt(plan, rec, t_now)

    def _adopt(self, plan: InterceptionPlan, rec: dict[str, Any], t_now: float) -> None:
        """Follow ``plan``'s trajectory (if it has one) and keep its record."""
        s = self.state
        if plan.trajectory is None:
            s.failure_reason = s.failure_reason or "unreachable"
            rec["detail"] = plan.reason
        else:
            s.traj = plan.trajectory
            rec["arrival_s"] = plan.trajectory.arrival_s.tolist()
            rec["miss_at_deadline_m"] = plan.miss_at_deadline_m
            if s.t_motion_start is None:
                s.t_motion_start = t_now
        s.plans.append(rec)

    def _reference(self, t: float, state: ArmState) -> tuple[np.ndarray, np.ndarray]:
        """The commanded state now (trajectory) or the held one, to start a new plan from."""
        s = self.state
        if s.traj is not None:
            q, qd, _ = s.traj.sample(t)
            return q, qd
        return s.q_hold.copy(), np.zeros_like(s.q_hold)

    # ------------------------------------------------------------------ per control cycle
    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        s = self.state
        if s.q_hold is None:
            s.q_hold = np.asarray(state.q, dtype=float).copy()
        for f in frames:
            if f.camera_name == self.cam.name and f.depth_m is not None:
                s.frames_seen += 1
                self._on_frame(f, state)
        t_next = state.t_s + self.ctx.control_period_s
        if s.traj is None:
            return JointCommand(q=s.q_hold.copy(), qd=np.zeros_like(s.q_hold))
        q, qd, _ = s.traj.sample(t_next)
        return JointCommand(q=q, qd=qd)

    def _on_frame(self, f: Frame, state: ArmState) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    # ------------------------------------------------------------------ report
    def report(self) -> dict[str, Any]:
        s = self.state
        out: dict[str, Any] = {
            "frames_seen": s.frames_seen,
            "detections": len(s.detections),
            ReportKey.PLANS: s.plans,
            ReportKey.T_MOTION_START_S: s.t_motion_start,
            ReportKey.T_DEADLINE_S: s.t_deadline,
            "reaction_s": self.reaction_s,
        }
        if s.detections:
            out[ReportKey.T_FIRST_DETECTION_S] = s.detections[0].t_s
            out[ReportKey.FIRST_DETECTION_FRAME] = s.detections[0].frame.index
        if s.first_estimate is not None:
            out[ReportKey.FIRST_ESTIMATE] = s.first_estimate
        if s.blur is not None:
            out[ReportKey.BLUR] = self._blur_record(s.blur)
        if s.blur_failed:
            out["blur_failed"] = s.blur_failed
        if not s.detections:
            out[ReportKey.FAILURE_REASON] = "not detected"
            out["detail"] = s.detect_reasons[-1] if s.detect_reasons else "no frame with the object"
        elif s.traj is None:
            out[ReportKey.FAILURE_REASON] = s.failure_reason or "no velocity"
        elif s.failure_reason:
            out[ReportKey.FAILURE_REASON] = s.failure_reason
        return out

    def _blur_record(self, bv: BlurVelocity) -> dict[str, Any]:
        """The first frame's blur measurement as reported."""
        s = self.state
        e = bv.estimate
        return {
            "success": bv.success,
            "reason": bv.reason,
            "speed_mps": bv.speed_mps,
            "speed_small_angle_mps": bv.speed_small_angle_mps,
            "speed_lin_mps": bv.speed_lin_mps,
            "theta_rad": bv.theta_rad,
            "K_px": e.K_px,
            "D_px": e.D_px,
            "regime": e.regime,
            "direction_uv": e.direction_uv.tolist(),
            "sign_known": e.sign_known,
            "streak_center_uv": e.streak_center_uv.tolist(),
            "v_cam": bv.v_cam.tolist(),
            "sign_flipped_on_second_frame": s.sign_flipped_on_second,
            "first_frame_skipped": s.first_frame_skipped,
            "theta_fallback_zero": s.theta_fallback,
        }


class BlurInterceptor(_Interceptor):
    """Skill ``intercept-blur``: the thesis' method, moving after the first frame.

    On the first detection the blur parameters and the velocity come from the full equation
    (eqs. 11-22, :func:`~vismanip.vision.motion_blur.blur_velocity`), v_z = 0; the camera-frame
    state goes to the world (eqs. 48-49), the object's position one reaction interval ``t``
    after the frame arrived is predicted under gravity (eqs. 24-26), the analytic IK (elbow up,
    q4 and q5 held, eqs. 31-44) gives the joint targets, and the arm starts at once along
    sigmoid joint trajectories through the saturation blocks (Ch. III, Figs. 28-29). By default
    the first plan moves only along the world axes the blur measures (x and z), as the thesis'
    own volume analysis assumes (Ch. IV: "the robot receives the velocity vectors along x and z
    from the first frame"; ``first_frame_axes``). A first detection nearer than
    ``first_frame_min_depth_m`` does not move the arm: so near, the image motion that the
    unmeasured v_z adds to an off-axis cup (the perspective term) makes the first estimate too
    poor to act on.

    When the second depth frame arrives, the prediction is recomputed from the second position
    and the motion is re-planned from the arm's current reference state ("the motion of the
    manipulator is modified", Ch. II). The thesis completes the blur's velocity there with
    ``v_z = (z_2 - z_1) / T`` (eq. 23; ``second_frame_velocity = "blur"``); by default the
    re-plan uses the displacement between the two positions instead (``"frames"``), which on
    the lab's throws is three times more accurate than the blur (median 0.13 against 0.44 m/s):
    the blur's work is the head start.
    """

    name: ClassVar[str] = "intercept-blur"
    start_after_frames: ClassVar[int] = 1

    def _on_frame(self, f: Frame, state: ArmState) -> None:
        if len(self.state.detections) == 0:
            self._on_first_frame(f, state)
        elif len(self.state.detections) == 1:
            self._on_second_frame(f, state)

    def _on_first_frame(self, f: Frame, state: ArmState) -> None:
        """Until the object is found: detect it, measure its blur, and move at once."""
        s = self.state
        d = self._first_detection(f, state)
        if d is None:
            return
        if f.rgb is None:
            s.blur_failed = "no colour image"
            return
        bv = self._measure_blur(f, d)
        s.blur = bv
        if not bv.success:
            s.blur_failed = bv.reason  # wait for the second frame (two-frame velocity)
            return
        v_w = self._first_velocity(d, bv)
        s.v_world = v_w
        s.first_estimate = estimate_record(d.t_s, d.t_s, d.p_world, v_w, self.axes_known_first, "blur")
        if d.z_m < self.config.first_frame_min_depth_m:
            # nearer than this, the image motion that the unknown v_z adds (the perspective
            # term) makes the first estimate too poor to move on: wait for the second frame
            s.first_frame_skipped = True
            return
        q, qd = self._reference(state.t_s, state)
        label = "first frame (blur, v_z = 0)" if self.config.first_vz == "zero" else "first frame (blur, v_z from the volume prior)"
        hold = ~self.axes_known_first if self.config.first_frame_axes == "measured" else None
        self._aim(state.t_s, q, qd, d.p_world, v_w, d.t_s, label, hold_axes=hold)

    def _measure_blur(self, f: Frame, d: Detection) -> BlurVelocity:
        """The blur velocity of the first detection (eqs. 11-22).

        *Theta.* Eqs. 14-15 read from one unblurred depth frame measure the object's own slant
        and curvature, not its motion; on a cup the centre-to-edge difference often exceeds
        the distance (eq. 15 has no angle). ``theta_mode="edges"`` (default) uses the difference
        between the object's two edges along the motion; when even that has no angle the motion
        is taken parallel to the image plane (eq. 22's case), and the report says so."""
        blob = d.blob
        if self.depth_offset:
            # the blur is the motion of the silhouette, about one radius behind the near
            # surface the depth camera reads (perception module doc)
            blob = replace(blob, z_m=d.z_m, p_cam=d.p_cam)
        bg_rgb = self.state.bg_rgb if self.config.rgb_background else None
        bv = blur_velocity(f.rgb, f.depth_m, blob, self.K, self.exposure_s, self.blur_cfg, rng=self.rng, background_rgb=bg_rgb)
        if not bv.success and self.blur_cfg.theta_mode != "zero" and bv.failure in (BlurFailure.NO_ANGLE, BlurFailure.NO_SPEED):
            # no angle fits the depth difference (it is the object's shape, not its
            # motion): the motion is taken parallel to the image plane (eq. 22's case)
            self.state.theta_fallback = True
            bv = blur_velocity(
                f.rgb, f.depth_m, blob, self.K, self.exposure_s, replace(self.blur_cfg, theta_mode="zero"), rng=self.rng,
                background_rgb=bg_rgb,
            )
        return bv

    def _first_velocity(self, d: Detection, bv: BlurVelocity) -> np.ndarray:
        """The world velocity (3,) from the blur: its unknown sign (and, with ``first_vz =
        "volume"``, its depth velocity) from the working-volume prior (:class:`~.velocity.VolumePrior`);
        ``state.blur`` keeps the blur velocity with the sign and v_z chosen."""
        c = self.config
        free_sign = not bv.estimate.sign_known and c.sign_prior == "volume"
        if c.first_vz == "volume":
            v_cam, _ = self._volume_prior().vz(d.p_cam, bv.v_cam, d.t_s, free_sign, self.T_world_cam, c.first_vz_max_mps)
            self.state.blur = replace(bv, v_cam=v_cam)
            _, v_w = camera_to_world(d.p_cam, v_cam, self.T_world_cam)  # eq. 49
        else:
            _, v_w = camera_to_world(d.p_cam, bv.v_cam, self.T_world_cam)  # eq. 49
            if free_sign:
                v_w, flipped = self._volume_prior().sign(d.p_world, v_w, d.t_s)
                if flipped:
                    self.state.blur = replace(bv, v_cam=-bv.v_cam)
        return v_w

    def _on_second_frame(self, f: Frame, state: ArmState) -> None:
        """The second detection, near where the first frame's estimate predicted it: a new
        velocity and, by default, a new plan."""
        s = self.state
        d1 = s.detections[0]
        _, blobs = self._detect(f)
        if not blobs:
            return
        if s.blur is not None and s.blur.success:
            p_pred = self._predict(d1.p_world, s.v_world, d1.t_s, f.t_capture_s)
        else:
            p_pred = d1.p_world
        d2 = self._associate(f, blobs, p_pred)
        if d2 is None:
            return
        s.detections.append(d2)
        v_w, how = self._second_velocity(d1, d2)
        s.v_world = v_w
        s.second_estimate = estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), how)
        if self.config.replan_on_second_frame or s.traj is None:
            q, qd = self._reference(state.t_s, state)
            self._aim(state.t_s, q, qd, d2.p_world, v_w, d2.t_s, f"second frame ({how})")

    def _second_velocity(self, d1: Detection, d2: Detection) -> tuple[np.ndarray, str]:
        """The world velocity at the second frame and how it was found (``second_frame_velocity``);
        the blur's sign checked against the displacement (``check_sign_on_second_frame``)."""
        c = self.config
        s = self.state
        dt = d2.t_s - d1.t_s
        blur_ok = s.blur is not None and s.blur.success
        if blur_ok:
            bv = s.blur
            disp = d2.p_cam - d1.p_cam
            if c.check_sign_on_second_frame and float(np.dot(disp[:2], bv.v_cam[:2])) < 0:
                bv = replace(bv, v_cam=-bv.v_cam)
                s.sign_flipped_on_second = True
        if blur_ok and c.second_frame_velocity == "blur":
            # eq. 23, v_z = (z_2 - z_1) / T, z_1 from the first position (read from p_cam)
            bv2 = refine_with_second_depth(replace(bv, p_cam=d1.p_cam), d2.z_m, dt, d2.p_cam)
            _, v_w = camera_to_world(d2.p_cam, bv2.v_cam, self.T_world_cam)
            return v_w, "blur + depth difference"
        # beyond the thesis (config doc): once two positions exist, their displacement
        # measures the velocity better than the first frame's blur did
        v_w = self._two_frame_velocity(d1, d2)
        how = "two frames" if blur_ok else "two frames (blur failed)"
        if not blur_ok:
            s.first_estimate = estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), how)
        return v_w, how

    def report(self) -> dict[str, Any]:
        out = super().report()
        if self.state.second_estimate is not None:
            out["second_estimate"] = self.state.second_estimate
        return out


class TwoFrameInterceptor(_Interceptor):
    """Skill ``intercept-two-frame`` (the thesis' comparison, Ch. IV): the velocity from the two
    positions, ``(p_2 - p_1) / (t_2 - t_1)`` (plus ``g (t_2 - t_1) / 2``, so that it is the
    velocity at the second frame, not at the middle of the interval); the arm starts after the
    second frame, towards the same instant (the arm has ``t - 1/30`` s, eq. 50)."""

    name: ClassVar[str] = "intercept-two-frame"
    start_after_frames: ClassVar[int] = 2

    def _on_frame(self, f: Frame, state: ArmState) -> None:
        s = self.state
        if len(s.detections) == 0:
            self._first_detection(f, state)
            return
        if len(s.detections) == 1:
            d1 = s.detections[0]
            _, blobs = self._detect(f)
            if not blobs:
                return
            d2 = self._associate(f, blobs, d1.p_world)
            if d2 is None:
                return
            s.detections.append(d2)
            v_w = self._two_frame_velocity(d1, d2)
            s.first_estimate = estimate_record(d2.t_s, d2.t_s, d2.p_world, v_w, np.ones(3, bool), "two frames")
            q, qd = self._reference(state.t_s, state)
            self._aim(state.t_s, q, qd, d2.p_world, v_w, d2.t_s, "second frame (two-frame velocity)")
