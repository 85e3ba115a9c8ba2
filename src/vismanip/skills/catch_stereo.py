"""``catch-stereo`` and ``catch-stereo-true-jacobian``: goal-oriented just-in-time visual
servoing with two uncalibrated fixed cameras (papers/002, Deguchi, Sakurai, Ushida).

Nothing is reconstructed in 3-D. The task is defined in the two image planes (Sec. II-A): the
images of the arm's head must lie on the ball's image trajectories in both images at once,
and so must the images of its wrist. Per pair of frames (left and right, same capture time):

1. the ball, the head marker and the wrist marker by colour in both images (Sec. III-A);
2. the feature vector ``u = [u_hL, v_hL, u_wL, v_wL, u_hR, u_wR]`` (eq. 1);
3. the ball's trajectory in each image, model 2 (eq. 11) first, then model 1 (the conic of
   eq. 10), weighted least squares with fading weights (Sec. II-D);
4. the targets ``u_d``: in each image, the nearest points of the estimated curve to the head
   and to the wrist (Sec. II-D, last paragraph);
5. the Jacobian J = du/dtheta (6 x 7, eq. 3): **Case 1** (``catch-stereo-true-jacobian``) the
   "true" one from the arm's kinematics and the cameras' true poses and intrinsics;
   **Case 2** (``catch-stereo``) estimated on line (eqs. 7-9) after 1.0 s of random arm motion
   before the throw (Sec. III), and kept updating during the catch.

Per control cycle the joint velocity of eq. 6 (:func:`~vismanip.servo.sr_inverse.sr_control`)
is sent as a joint velocity command. Where the paper is silent the choices are ours, each
described beside the code that makes it and switchable in :class:`StereoCatchConfig`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Sequence

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..config import check_nonnegative, check_positive, check_range
from ..estimation.image_trajectory import ImageTrajectoryEstimator, TrajectoryEstimate, TrajectoryFitConfig
from ..planning.otg import OnlineTrajectory, OTGLimits
from ..robot.ik import IKTarget, solve_ik
from ..robot.kinematics import fk
from ..spatial import inv_T, rotation_between
from ..features.stereo_points import link_point_jacobian, stereo_feature_jacobian, stereo_feature_vector, stereo_targets
from ..runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext, StateHistory
from ..servo.jacobian_estimation import ExcitationConfig, ExcitationProfile, JacobianRLS, JacobianRLSConfig, random_excitation
from ..servo.sr_inverse import SRGains, scale_to_velocity_limits, sr_control
from ..vision.color_markers import BlobConfig, HSVRange, detect_color_blobs
from .options import apply_options

__all__ = ["StereoCatchConfig", "StereoCatcher", "StereoCatcherTrueJacobian"]

log = logging.getLogger(__name__)

_FEATURES = ("ball", "head", "wrist")


@dataclass(frozen=True)
class StereoCatchConfig:
    """Options of the stereo catchers.

    Parameters
    ----------
    lambda_ : gain lambda of eq. 6, 1/s.
    eps : damping eps of eq. 6, px^2/rad^2. "Small" in the paper; here it is what keeps the
        cup's orientation: at the ready pose the true J's singular values are about 88, 60,
        45, 19, 18 and 2.7 px/rad, and the weak directions move the head mostly by turning
        the hand. Measured on throws 0-39 of stereo-standard (Case 1): eps = 30 caught 26/30
        (the cup turned 11-27 deg away from the ball's path while servoing), eps = 100 39/40,
        eps = 300 (with lambda = 20) 39/40.
    wrist_weight : weight of the wrist rows (see ``reset``; 1 = eq. 6 exactly).
    velocity_fraction : joint velocities are scaled (direction kept) to at most this fraction
        of the limits.
    min_ball_frames : ball images needed in each camera before the targets are used.
    servo_on_model2 : servo to model-2 targets before the switch (the paper: "we employ the
        model 2 first"); False (default) fits model 2 first but holds the ready posture until
        both images are on model 1 (see ``_ready_curves``).
    freeze_distance_px : ball-to-head image distance (both images) below which the ball is
        no longer fitted, px.
    predict_features : carry the features forward between frames with J (see
        ``_features_now``).
    excitation_s : length of the random motion before the throw (Case 2), s.
    excitation : the random motion's settings (its duration is ``excitation_s``).
    rls : the estimator of eqs. 8-9.
    update_during_catch : keep the estimator running after the excitation (Case 2).
    trajectory : the image-trajectory fits (Sec. II-D).
    hue_tol : half width of the hue ranges around the known colours, OpenCV hue units.
    s_min, v_min : minimum saturation and value of a coloured pixel (0-255).
    min_blob_area_px : smallest accepted blob, px^2 (the ball at 5 m is about 6 px^2).
    upright_after_catch : once the ball has reached the head (``settle_delay_s`` after the
        freeze), stop servoing and turn the cup upright where it is with a jerk-limited
        motion at ``upright_speed_fraction`` of the limits (see ``_settle``).
    report_history : put the per-frame history (features, targets, curves, J) in the report
        (for plots; large).
    """

    lambda_: float = 20.0
    eps: float = 300.0
    wrist_weight: float = 0.3
    velocity_fraction: float = 0.9
    min_ball_frames: int = 4
    servo_on_model2: bool = False
    freeze_distance_px: float = 12.0
    predict_features: bool = True
    excitation_s: float = 1.0
    excitation: ExcitationConfig = field(
        default_factory=lambda: ExcitationConfig(velocity_fraction=0.8, acceleration_fraction=0.8, jerk_fraction=0.8, max_displacement_rad=0.3)
    )
    rls: JacobianRLSConfig = field(default_factory=lambda: JacobianRLSConfig(rho=0.95))
    update_during_catch: bool = True
    trajectory: TrajectoryFitConfig = field(
        default_factory=lambda: TrajectoryFitConfig(forgetting_model1=1.0, forgetting_model2=0.9, switch_min_frames=12)
    )
    hue_tol: int = 10
    s_min: int = 90
    v_min: int = 50
    min_blob_area_px: float = 2.0
    upright_after_catch: bool = True
    settle_delay_s: float = 0.08
    upright_speed_fraction: float = 0.3
    report_history: bool = False

    def __post_init__(self) -> None:
        check_positive("StereoCatchConfig.lambda_", self.lambda_)
        check_nonnegative("StereoCatchConfig.eps", self.eps)
        check_nonnegative("StereoCatchConfig.wrist_weight", self.wrist_weight)
        check_range("StereoCatchConfig.velocity_fraction", self.velocity_fraction, 0.01, 1.0)
        if not isinstance(self.min_ball_frames, int) or self.min_ball_frames < 3:
            raise ValueError(f"StereoCatchConfig.min_ball_frames: expected an integer >= 3 (model 2 has 3 coefficients), got {self.min_ball_frames!r}")
        check_nonnegative("StereoCatchConfig.freeze_distance_px", self.freeze_distance_px)
        check_nonnegative("StereoCatchConfig.excitation_s", self.excitation_s)
        check_nonnegative("StereoCatchConfig.min_blob_area_px", self.min_blob_area_px)
        check_nonnegative("StereoCatchConfig.settle_delay_s", self.settle_delay_s)
        check_range("StereoCatchConfig.upright_speed_fraction", self.upright_speed_fraction, 0.01, 1.0)
        if not 0 < self.hue_tol < 90:
            raise ValueError(f"StereoCatchConfig.hue_tol: expected an integer in (0, 90), got {self.hue_tol!r}")


@dataclass
class _Pair:
    """One processed pair of frames."""

    index: int
    t_s: float
    theta: np.ndarray
    u: np.ndarray            # (6,) eq. 1, NaN where a marker was lost
    uv: dict[str, np.ndarray]  # "<feature>_<L|R>" -> (2,) px (NaN when not found)


@dataclass
class _StereoState:
    """What changes during an episode of a stereo catcher, made new in one place
    (:meth:`_StereoCatcherBase.reset`)."""

    # the latest sighting of each entry of u (6,) px and the joints (6, n) rad at that time
    u_ref: np.ndarray
    theta_ref: np.ndarray
    # the right-image v of the head and of the wrist, px (eq. 1 drops it; the targets use it)
    v_R: dict[str, float] = field(default_factory=lambda: {"head": math.nan, "wrist": math.nan})
    estimates: dict[str, TrajectoryEstimate | None] = field(default_factory=lambda: {"L": None, "R": None})
    pending: dict[int, dict[str, Frame]] = field(default_factory=dict)  # half pairs by frame index
    prev_pair: _Pair | None = None
    u_d: np.ndarray | None = None
    J: np.ndarray | None = None
    J_after_excitation: dict[str, Any] | None = None
    frozen: bool = False
    started: bool = False
    t0: float = 0.0
    q0: np.ndarray | None = None
    profile: ExcitationProfile | None = None  # Case 2's excitation motion
    settle: OnlineTrajectory | None = None  # the upright motion after the catch
    q_upright: np.ndarray | None = None
    # counters and timings for the report
    pairs: int = 0
    found: dict[str, int] = field(default_factory=lambda: {f"{k}_{s}": 0 for k in _FEATURES for s in "LR"})
    t_first_ball: float | None = None
    t_servo: float | None = None
    t_freeze: float | None = None
    t_settle: float | None = None
    t_switch: dict[str, float | None] = field(default_factory=lambda: {"L": None, "R": None})
    frame_ms: list[float] = field(default_factory=list)
    log: list[dict[str, Any]] = field(default_factory=list)
    curves_log: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def fresh(cls, n: int) -> _StereoState:
        return cls(u_ref=np.full(6, np.nan), theta_ref=np.full((6, n), np.nan))


def _rgb255(rgba: Sequence[float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(c))) for c in rgba[:3])  # type: ignore[return-value]


class _StereoCatcherBase:
    """The common skill; subclasses choose where J comes from.

    Camera knowledge: Case 2 uses no camera parameter at all (only pixel coordinates; the
    rough intrinsics the scenario offers under ``"rough_intrinsics"`` are not needed by the
    method and are only recorded). Case 1 uses the true ones, as the paper's Case 1 does.
    Neither uses ``Frame.T_world_cam`` (None: the cameras are uncalibrated).
    """

    name: ClassVar[str] = ""
    task_kinds: ClassVar[tuple[str, ...] | None] = ("stereo-catch",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    uses_cameras: ClassVar[bool] = True
    case: ClassVar[int] = 0

    def __init__(self, config: StereoCatchConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or StereoCatchConfig(), overrides)

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        ex = context.extras
        c = self.config
        names = ex.get("stereo_cameras")
        if not isinstance(names, dict) or "left" not in names or "right" not in names:
            raise ValueError(
                f"{self.name}: SkillContext.extras['stereo_cameras'] must name the left and right cameras "
                f"(a stereo-catch scenario gives it), got {names!r}"
            )
        self.cam_L, self.cam_R = str(names["left"]), str(names["right"])
        for cam in (self.cam_L, self.cam_R):
            if cam not in context.cameras:
                raise ValueError(f"{self.name}: camera {cam!r} is not among the scenario's cameras {sorted(context.cameras)}")
        colors = ex.get("colors_rgba")
        if not isinstance(colors, dict) or any(k not in colors for k in _FEATURES):
            raise ValueError(f"{self.name}: SkillContext.extras['colors_rgba'] must give the colours of {_FEATURES}, got {colors!r}")
        self.ctx = context
        self.colors = {k: HSVRange.around_rgb(_rgb255(colors[k]), hue_tol=c.hue_tol, s_min=c.s_min, v_min=c.v_min) for k in _FEATURES}
        self.blob = BlobConfig(min_area_px=c.min_blob_area_px)
        self.rough: dict[str, PinholeCamera] | None = ex.get("rough_intrinsics")
        self.spec = context.robot
        self.n = self.spec.n
        self.qd_limit = self.spec.qd_max * c.velocity_fraction
        self.gains = SRGains(lambda_=c.lambda_, eps=c.eps)
        # feature weights: eq. 6 is applied to S J and S (u_d - u) with S = 1 for the head rows
        # and wrist_weight for the wrist rows (ours). Head and wrist targets cannot in general all
        # be met (rank J = 6 only with a small sixth singular value, and the arm cannot lay its
        # forearm along every steep path); the head is what catches.
        self.weights = np.array([1.0, 1.0, c.wrist_weight, c.wrist_weight, 1.0, c.wrist_weight])
        self.history = StateHistory(maxlen=4000)
        self.traj = {"L": ImageTrajectoryEstimator(c.trajectory), "R": ImageTrajectoryEstimator(c.trajectory)}
        self.state = _StereoState.fresh(self.n)
        self._setup_jacobian()

    def _setup_jacobian(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _jacobian_at(self, theta: np.ndarray, pair: _Pair) -> np.ndarray | None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _excites(self) -> bool:
        return False

    # ------------------------------------------------------------------ frames
    def _on_frame(self, f: Frame) -> None:
        if f.camera_name not in (self.cam_L, self.cam_R):
            return
        pending = self.state.pending
        side = "L" if f.camera_name == self.cam_L else "R"
        slot = pending.setdefault(f.index, {})
        slot[side] = f
        if len(slot) == 2:
            del pending[f.index]
            self._on_pair(f.index, slot["L"], slot["R"])
        # drop stale half pairs (a frame whose partner never came)
        for k in [k for k in pending if k < f.index - 3]:
            del pending[k]

    def _detect(self, f: Frame, side: str) -> dict[str, np.ndarray]:
        if f.rgb is None:
            return {f"{k}_{side}": np.full(2, np.nan) for k in _FEATURES}
        det = detect_color_blobs(f.rgb, self.colors, self.blob)
        out = {}
        for k in _FEATURES:
            out[f"{k}_{side}"] = det[k].uv if det[k].found else np.full(2, np.nan)
            if det[k].found:
                self.state.found[f"{k}_{side}"] += 1
        return out

    def _on_pair(self, index: int, fL: Frame, fR: Frame) -> None:
        t_wall = time.perf_counter()
        st, c = self.state, self.config
        t = fL.t_capture_s
        if st.prev_pair is not None and t <= st.prev_pair.t_s:
            # a pair completed after a newer one (latency jitter reorders arrivals): superseded,
            # and the image trajectories run forward in time (as catch-mono skips such frames)
            return
        uv = {**self._detect(fL, "L"), **self._detect(fR, "R")}
        theta = self.history.q_at(t)
        u = stereo_feature_vector(uv["head_L"], uv["wrist_L"], uv["head_R"], uv["wrist_R"])  # eq. 1
        pair = _Pair(index=index, t_s=t, theta=theta, u=u, uv=uv)
        st.pairs += 1
        # Jacobian (Case 1: truth at this pose; Case 2: eqs. 8-9 on the increments, eq. 7)
        st.J = self._jacobian_at(theta, pair)
        if st.J_after_excitation is None and self._excites() and t >= st.t0 + c.excitation_s - 1e-9 and st.J is not None:
            st.J_after_excitation = {"J": st.J.tolist(), "q": theta.tolist(), "t_s": t}
        self._update_markers(u, uv, theta)
        # the ball's image trajectories (Sec. II-D)
        ball_L, ball_R = uv["ball_L"], uv["ball_R"]
        seen = np.all(np.isfinite(ball_L)) and np.all(np.isfinite(ball_R))
        if seen and st.t_first_ball is None:
            st.t_first_ball = t
        if not st.frozen and seen and c.freeze_distance_px > 0:
            self._check_freeze(t, theta, ball_L, ball_R)
        if not st.frozen:
            self._update_trajectories(t, ball_L, ball_R)
        # targets: nearest points of the curves (Sec. II-D)
        st.u_d = self._targets(theta)
        if st.u_d is not None and st.t_servo is None:
            st.t_servo = t
        if c.report_history:
            st.log.append(
                {"t_s": t, "theta": theta.tolist(), "u": u.tolist(), "u_d": None if st.u_d is None else st.u_d.tolist(),
                 "ball_L": ball_L.tolist(), "ball_R": ball_R.tolist(), "head_R": uv["head_R"].tolist(), "wrist_R": uv["wrist_R"].tolist(),
                 "model_L": st.estimates["L"].model if st.estimates["L"] else 0,
                 "model_R": st.estimates["R"].model if st.estimates["R"] else 0,
                 "frozen": st.frozen, "J": None if st.J is None else st.J.tolist()}
            )
        st.prev_pair = pair
        st.frame_ms.append(1e3 * (time.perf_counter() - t_wall))

    def _update_markers(self, u: np.ndarray, uv: dict[str, np.ndarray], theta: np.ndarray) -> None:
        """Keep the latest sighting of each feature (with the joints at that time); after the
        freeze the ball overlaps the markers, so they are carried forward instead."""
        st = self.state
        ok = np.isfinite(u) & (not st.frozen)
        st.u_ref[ok] = u[ok]
        st.theta_ref[ok] = theta
        for k in ("head", "wrist"):
            if np.all(np.isfinite(uv[f"{k}_R"])):
                st.v_R[k] = float(uv[f"{k}_R"][1])

    def _check_freeze(self, t: float, theta: np.ndarray, ball_L: np.ndarray, ball_R: np.ndarray) -> None:
        """Freezing (ours): once the ball is within ``freeze_distance_px`` of the head in both
        images, no further ball points enter the trajectory fits and no further marker
        sightings enter u or the Jacobian estimator (the ball is about to be occluded by, or
        merge with, the cup and the head marker: the features are carried forward with J from
        the last frame before); the arm keeps servoing to the nearest points of the last
        curves, i.e. it holds its place on the path while the ball arrives."""
        st, c = self.state, self.config
        u_now = self._features_now(theta)
        dL = np.linalg.norm(ball_L - u_now[0:2])
        dR = abs(ball_R[0] - u_now[4]) if not np.isfinite(st.v_R["head"]) else np.hypot(ball_R[0] - u_now[4], ball_R[1] - st.v_R["head"])
        if dL < c.freeze_distance_px and dR < c.freeze_distance_px:
            st.frozen = True
            st.t_freeze = t

    def _update_trajectories(self, t: float, ball_L: np.ndarray, ball_R: np.ndarray) -> None:
        """Add the ball's images to the two trajectory fits and re-estimate when one changed."""
        st, c = self.state, self.config
        changed = False
        for side, b in (("L", ball_L), ("R", ball_R)):
            if self.traj[side].add(b, t):
                changed = True
        if not (changed or st.estimates["L"] is None):
            return
        for side in ("L", "R"):
            est = self.traj[side].estimate()
            st.estimates[side] = est
            if est.switched and st.t_switch[side] is None:
                st.t_switch[side] = t
            if c.report_history and est.success:
                cv = est.curve
                st.curves_log.append(
                    {"t_s": t, "side": side, "model": est.model, "coeffs": cv.coeffs.tolist(), "n": est.n_observations,
                     "m1": None if est.fit_model1 is None or not est.fit_model1.success else est.fit_model1.curve.coeffs.tolist(),
                     "m2": None if est.fit_model2 is None or not est.fit_model2.success else est.fit_model2.curve.coeffs.tolist()}
                )

    def _ready_curves(self) -> bool:
        """Both image trajectories usable for servoing.

        Model switch (ours): model 1 once ``trajectory.switch_min_frames`` ball images are in
        and its fit is valid. No servoing on model 2 (``servo_on_model2 = False``): both models
        are fitted from the first frames, but the arm moves only once both images are on model
        1. In this lab the cameras see the throw obliquely, with the ball's depth halving during
        the flight, and model 2 (a parabola v(u), exact only under weak perspective)
        extrapolates to the arm's region 30-45 px off the final ball image after 8-12 frames
        (noise-free: the model error itself), while the arm starts closer than that to the
        path. Servoing on it sent the arm the wrong way first: Case 1 on throws 0-29 caught
        18/30 with it and 23/30 without (lambda = 15, eps = 30; later settings improved both).
        """
        c = self.config
        for side in ("L", "R"):
            est = self.state.estimates[side]
            if est is None or not est.success or est.n_observations < c.min_ball_frames:
                return False
            if not c.servo_on_model2 and est.model != 1:
                return False
        return True

    def _features_now(self, theta: np.ndarray) -> np.ndarray:
        """u (6,) now: the last sighting of each feature, carried forward with J (eq. 3).

        Between frames (30 Hz images, 500 Hz control, 20 ms image latency) the features are
        carried forward with the same J and the joint encoders, ``u(t) = u(k) + J (theta(t) -
        theta(t_k))`` (ours, ``predict_features``): the first-order model of eq. 3 that the
        method already relies on. It removes the image delay from the loop so that lambda can
        be large enough to converge within a flight of 0.8-1.1 s. A marker lost in one frame is
        carried forward the same way from its last sighting.
        """
        st = self.state
        u = st.u_ref.copy()
        if self.config.predict_features and st.J is not None:
            d = theta[None, :] - st.theta_ref
            corr = np.einsum("ij,ij->i", st.J, np.nan_to_num(d))
            u = u + np.where(np.all(np.isfinite(d), axis=1), corr, 0.0)
        return u

    def _targets(self, theta: np.ndarray) -> np.ndarray | None:
        if not self._ready_curves():
            return None
        st = self.state
        u = self._features_now(theta)
        if not np.all(np.isfinite(u)) or not (np.isfinite(st.v_R["head"]) and np.isfinite(st.v_R["wrist"])):
            return None
        cL, cR = st.estimates["L"].curve, st.estimates["R"].curve
        u_d = stereo_targets(cL, cR, u, st.v_R["head"], st.v_R["wrist"])
        return u_d if np.all(np.isfinite(u_d)) else None

    # ------------------------------------------------------------------ control
    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        st = self.state
        self.history.append(state)
        if not st.started:
            st.started = True
            st.t0 = state.t_s
            st.q0 = np.asarray(state.q, dtype=float).copy()
            self._start_excitation()
        for f in frames:
            self._on_frame(f)
        t = state.t_s
        c = self.config
        if st.profile is not None and t - st.t0 < c.excitation_s:
            tau = t - st.t0 + self.ctx.control_period_s
            return JointCommand(q=st.profile.q_at(tau), qd=st.profile.qd_at(tau))
        if c.upright_after_catch and st.t_freeze is not None and t >= st.t_freeze + c.settle_delay_s:
            return self._settle(state)
        if st.u_d is None or st.J is None:
            return JointCommand(q=st.q0.copy(), qd=np.zeros(self.n))
        u = self._features_now(np.asarray(state.q, dtype=float))
        if not np.all(np.isfinite(u)):
            return JointCommand(q=st.q0.copy(), qd=np.zeros(self.n))
        qd = sr_control(st.J, u, st.u_d, self.gains, self.weights)  # eq. 6
        qd, _ = scale_to_velocity_limits(qd, self.qd_limit)
        return JointCommand(qd=qd)

    def _start_excitation(self) -> None:
        pass

    def _settle(self, state: ArmState) -> JointCommand:
        """After the catch (ours: the paper stops at the catch; the lab scores the ball at rest
        in the cup): ``settle_delay_s`` after the freeze both skills stop servoing and turn the
        cup's axis upright where the cup is, with a jerk-limited motion to the joint posture
        found by the arm's inverse kinematics, so that the ball settles at the bottom instead
        of rolling round the tilted cup. This uses the arm's model (the servoing of Case 2 does
        not) and happens only once the ball is at the head."""
        st = self.state
        if st.settle is None:
            st.t_settle = state.t_s
            q = np.asarray(state.q, dtype=float)
            st.settle = OnlineTrajectory(self.n, self.ctx.control_period_s, OTGLimits.from_spec(self.spec, self.config.upright_speed_fraction))
            st.settle.reset(q, np.asarray(state.qd, dtype=float))
            st.q_upright = q.copy()
            tool = self.ctx.tool
            if tool is not None:
                up = inv_T(self.ctx.T_world_base)[:3, :3] @ -np.asarray(self.ctx.gravity, dtype=float)
                up /= np.linalg.norm(up)
                T = fk(self.spec, q, tool.T_ee_tool)
                # the smallest rotation that brings the cup axis up (no spin about the axis)
                R_target = rotation_between(T[:3, 2], up) @ T[:3, :3]
                ik = solve_ik(self.spec, IKTarget(T[:3, 3], R=R_target, T_ee_tool=tool.T_ee_tool), q, q_preferred=q)
                if ik.success:
                    st.q_upright = ik.q
        st.settle.step(st.q_upright, np.zeros(self.n))
        return JointCommand(q=st.settle.q.copy(), qd=st.settle.qd.copy())

    # ------------------------------------------------------------------ report
    def report(self) -> dict[str, Any]:
        st = self.state
        out: dict[str, Any] = {
            "case": self.case,
            "pairs": st.pairs,
            "detections": dict(st.found),
            "t_first_ball_s": st.t_first_ball,
            ReportKey.T_SERVO_S: st.t_servo,
            ReportKey.T_FREEZE_S: st.t_freeze,
            "t_settle_s": st.t_settle,
            ReportKey.T_SWITCH_MODEL1_S: dict(st.t_switch),
            "ball_frames": {s: self.traj[s].n_observations for s in ("L", "R")},
            "frame_compute_ms_median": float(np.median(st.frame_ms)) if st.frame_ms else None,
        }
        jac: dict[str, Any] = {"source": "true" if self.case == 1 else "rls"}
        if st.J_after_excitation is not None:
            jac["after_excitation"] = st.J_after_excitation
        out[ReportKey.JACOBIAN] = jac
        if self.config.report_history:
            out[ReportKey.HISTORY] = st.log
            out["curves"] = st.curves_log
        if st.t_first_ball is None:
            out[ReportKey.FAILURE_REASON] = "lost"
            out["detail"] = "the ball was never seen in both images"
        elif st.t_servo is None:
            out[ReportKey.FAILURE_REASON] = "no estimate"
            out["detail"] = "no image trajectory (or marker) was available in both images"
        return out


class StereoCatcherTrueJacobian(_StereoCatcherBase):
    """Skill ``catch-stereo-true-jacobian``: the paper's Case 1 (J from the true geometry),
    given to this skill explicitly as the paper's reference (``SkillContext.extras``
    ``"true_cameras_for_case1_reference"`` / ``"true_markers_for_case1_reference"``)."""

    name: ClassVar[str] = "catch-stereo-true-jacobian"
    case: ClassVar[int] = 1

    def _setup_jacobian(self) -> None:
        ex = self.ctx.extras
        cams = ex.get("true_cameras_for_case1_reference")
        markers = ex.get("true_markers_for_case1_reference")
        if not isinstance(cams, dict) or not isinstance(markers, dict):
            raise ValueError(
                f"{self.name}: Case 1 needs the true camera poses and intrinsics and the marker attachment "
                "(SkillContext.extras 'true_cameras_for_case1_reference', 'true_markers_for_case1_reference')"
            )
        self.true_L = (np.asarray(cams[self.cam_L]["T_world_cam"], dtype=float), cams[self.cam_L]["intrinsics"])
        self.true_R = (np.asarray(cams[self.cam_R]["T_world_cam"], dtype=float), cams[self.cam_R]["intrinsics"])
        self.head_at = (int(markers["head"]["link_index"]), np.asarray(markers["head"]["p_link_m"], dtype=float))
        self.wrist_at = (int(markers["wrist"]["link_index"]), np.asarray(markers["wrist"]["p_link_m"], dtype=float))
        self.T_world_base = np.asarray(self.ctx.T_world_base, dtype=float)

    def true_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """The true J (6, n) px/rad at ``theta`` (Sec. III, Case 1)."""
        R, o = self.T_world_base[:3, :3], self.T_world_base[:3, 3]
        ph, Jh = link_point_jacobian(self.spec, theta, *self.head_at)
        pw, Jw = link_point_jacobian(self.spec, theta, *self.wrist_at)
        (TL, cL), (TR, cR) = self.true_L, self.true_R
        return stereo_feature_jacobian(R @ ph + o, R @ Jh, R @ pw + o, R @ Jw, TL, cL, TR, cR)

    def _jacobian_at(self, theta: np.ndarray, pair: _Pair) -> np.ndarray | None:
        J = self.true_jacobian(theta)
        return J if np.all(np.isfinite(J)) else None


class StereoCatcher(_StereoCatcherBase):
    """Skill ``catch-stereo``: the paper's Case 2 (J estimated on line, eqs. 7-9).

    Measured (``vismanip bench stereo-standard --skill X --trials 100 --seed 0 --workers 2``):
    Case 1 caught 99/100, Case 2 99/100 (one "not at rest" each, the same throw: the ball in
    the cup, still rolling at the end), median catch error 6.9 / 7.5 mm; Case 2's Jacobian
    after the 1 s excitation has a median relative Frobenius error of 9.6 % (p90 12.6 %).
    The arm moves for the last 0.56 s (median) of each flight: model 1 is trusted from the
    12th ball frame on. What limits it: the image trajectories are known late (with 0.1 px
    centroid noise a conic through the first 8-12 frames misses the final ball image by tens
    of pixels; model 2 is 30-45 px off under this perspective), so the arm has about half a
    second; the Jacobian estimate is limited by the marker noise (0.05-0.1 px) over 30
    frames and by J changing along the excitation (7-9 % even without noise, offline).
    """

    name: ClassVar[str] = "catch-stereo"
    case: ClassVar[int] = 2

    def _setup_jacobian(self) -> None:
        self.rls = JacobianRLS(6, self.n, self.config.rls)

    def _excites(self) -> bool:
        return self.config.excitation_s > 0

    def _start_excitation(self) -> None:
        """Excitation (Sec. III: "for 1.0 [sec] before the ball was thrown, the arm was moved
        randomly"): a smooth random motion, rest to rest at the ready posture, joint velocities
        orthogonal over the second (:func:`~vismanip.servo.jacobian_estimation.random_excitation`)."""
        c = self.config
        if c.excitation_s <= 0:
            return
        spec = self.spec
        self.state.profile = random_excitation(
            self.ctx.rng, self.state.q0, spec.qd_max, spec.qdd_max, replace(c.excitation, duration_s=c.excitation_s),
            jerk_max=spec.jerk_max, q_min=spec.q_min + 0.05, q_max=spec.q_max - 0.05,
        )

    def _jacobian_at(self, theta: np.ndarray, pair: _Pair) -> np.ndarray | None:
        st, c = self.state, self.config
        prev = st.prev_pair
        in_excitation = pair.t_s <= st.t0 + c.excitation_s + 1e-9
        if prev is not None and not st.frozen and (in_excitation or c.update_during_catch):
            self.rls.update(pair.theta - prev.theta, pair.u - prev.u)  # eqs. 7-9
        return self.rls.J if self.rls.n_updates > 0 else None
