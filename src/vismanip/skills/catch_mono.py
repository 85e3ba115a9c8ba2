"""``catch-mono``: catching with one camera in the hand (lecture 000, "3D Monocular Robotic Ball
Catching", slides 10-18).

The skill sees only the in-hand camera's RGB frames and its own joint states. Per frame:

1. ball recognition (slide 11: HLS colour clustering, dynamic window) ->
   :class:`~vismanip.vision.ball_detector.BallDetector`;
2. the camera pose at the frame's capture time from the arm's kinematics and ``T_ee_cam``
   (joint states interpolated at ``t_capture``, as on a real robot);
3. the optical ray (and, optionally, the apparent radius) into the trajectory estimator: linear
   estimate on rays (slides 15-16), continued by the nonlinear refinement with drag (slide 17)
   -> :class:`~vismanip.estimation.ballistic_tracker.IncrementalBallisticEstimator`.

Per control cycle:

- until the estimate is usable, the partitioned visual servo (slides 13-14) keeps the ball in
  view: the rotational part is the resolved-velocity IBVS law with dead zone and gain schedule,
  the positional part moves the camera sideways along a baseline (slide 15: "collecting visual
  data moving camera along significant baseline") with a fifth-order polynomial, both turned
  into joint velocities with the redundancy resolution ``qd = J^+ T_c v_c + N_J K_r qd_r``;
- once it is usable, the catching path (slide 18): the catch point on the predicted path is
  chosen (:func:`~vismanip.planning.catch.plan_catch`), the cup axis (parallel to the optical
  axis) is aligned with the tangent of the predicted trajectory there, and the hand moves along
  the ball's path while its speed is brought to zero
  (:class:`~vismanip.skills.catch_motion.CatchMotion`); the plan is re-made as the refinement
  improves, until shortly before the catch.

The report holds, for every estimate update, the predicted catch point and its covariance, so
that the bench can compare prediction error against time before arrival with the truth.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Sequence

import numpy as np

from ..estimation.ballistic_fit import BallisticFitConfig, CatchPointPrediction
from ..estimation.ballistic_linear import fit_rays_linear
from ..estimation.ballistic_tracker import IncrementalBallisticEstimator
from ..estimation.ballistics import BallisticModel
from ..planning.catch import CatchArm, CatchPlan, CatchPlannerConfig, JointReference, PredictedPath, ReplanSearch, replan_catch
from ..planning.polynomial import quintic
from ..robot.kinematics import fk
from ..robot.redundancy import RedundancyGains, resolve_camera_twist
from ..runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext, StateHistory
from ..servo.partitioned import PartitionedGains, partitioned_twist
from ..spatial import inv_T
from ..vision.ball_detector import BallDetector, BallDetectorConfig
from .catch_motion import CatchMotion
from .options import apply_options

__all__ = ["MonoCatchConfig", "MonocularCatcher"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MonoCatchConfig:
    """Options of ``catch-mono`` (also the ablation switches of the README's table).

    sigma_px : centroid noise assumed by the estimator, px.
    sigma_radius_px : apparent-radius noise, px.
    use_radius : use the apparent radius as a range measurement (beyond the lecture).
    nonlinear : refine with the nonlinear drag model (False: linear estimate only).
    drag_in_model : the estimator's model has drag (False: drag-free parabola).
    weighting : linear estimate weighting, "lecture" or "none".
    min_observations : frames before the first estimate.
    commit_before_s : stop re-planning this long before the planned catch, s.
    replan_every_s : re-plan at most this often, s.
    local_window_s : once a plan exists, re-plans look for the catch time within this of the
        current one (the full search only if that fails), s.
    max_catch_std_m : adopt a catch plan once the predicted catch point's standard deviation
        is below this (m), or earlier when waiting longer would leave the arm less than
        ``min_slack_s`` to get there.
    min_slack_s : see ``max_catch_std_m``, s.
    horizon_s : how far ahead the path is predicted for planning, s.
    translate : during tracking, move the camera sideways along a baseline (slide 15); False:
        the camera only rotates (the ablation's "rotation only").
    baseline_m : length of the sideways baseline, m.
    baseline_time_s : duration of the baseline motion (quintic), s.
    depth_guess_m : range assumed for the ball before any estimate (for the interaction
        matrix), m.
    servo : the partitioned law's gains; redundancy : the null-space gains.
    """

    sigma_px: float = 0.5
    sigma_radius_px: float = 0.3
    use_radius: bool = True
    nonlinear: bool = True
    drag_in_model: bool = True
    weighting: str = "lecture"
    min_observations: int = 8
    commit_before_s: float = 0.06
    local_window_s: float = 0.03
    replan_every_s: float = 0.05
    max_catch_std_m: float = 0.15
    min_slack_s: float = 0.2
    horizon_s: float = 1.4
    camera: str | None = None
    translate: bool = True
    baseline_m: float = 0.15
    baseline_time_s: float = 0.4
    depth_guess_m: float = 3.0
    servo: PartitionedGains = field(default_factory=lambda: PartitionedGains(k_o=8.0, K_p=4.0))
    redundancy: RedundancyGains = field(default_factory=lambda: RedundancyGains(damping=0.01))


@dataclass
class _MonoState:
    """What changes during an episode of ``catch-mono``, made new in one place
    (:meth:`MonocularCatcher.reset`).

    The three joint velocities, rad/s (n,):

    - ``qd_track``: the tracking law's command, updated at the camera's rate (a frame came)
      within half the acceleration limits over a camera period;
    - ``qd_out``: the command sent each control cycle, moving toward ``qd_track`` within half
      the acceleration limits over a control period;
    - ``qd_meas_prev``: the measured joint velocity of the previous cycle (the acceleration
      estimate that keeps the catch motion's trajectory generator on the arm while tracking).
    """

    qd_track: np.ndarray
    qd_out: np.ndarray
    qd_meas_prev: np.ndarray
    started: bool = False
    tracking: bool = False  # the tracking law has run at least once
    baseline: Any = None  # the quintic of the camera's sideways baseline (slide 15)
    plan: CatchPlan | None = None
    last_plan_t: float = -np.inf
    last_xy: np.ndarray | None = None  # the latest detection, normalised image coordinates
    current: Any = None  # the estimate the skill acts on (see _make_estimate)
    new_estimate: bool = False
    failure_reason: str = ""
    # records for the report
    tracking_until_s: float | None = None
    servo_errors: list[tuple[float, float]] = field(default_factory=list)  # (t, |e_s|) of the tracking law
    predictions: list[dict[str, Any]] = field(default_factory=list)
    detected: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t_capture, u, v, radius_px)
    # the dynamic window searched in each frame: (t_capture, u0, v0, u1, v1), pixel indices, end exclusive
    windows: list[tuple[float, int, int, int, int]] = field(default_factory=list)
    detections: int = 0
    misses: int = 0
    frame_times_ms: list[float] = field(default_factory=list)
    compute_per_frame_ms: list[float] = field(default_factory=list)
    period_compute: float = 0.0
    period_open: bool = False
    t_last_frame_s: float = -np.inf  # capture time of the newest frame used
    frames_late: int = 0  # frames that came after a newer one (or twice): not used

    @classmethod
    def at_rest(cls, n: int) -> _MonoState:
        return cls(qd_track=np.zeros(n), qd_out=np.zeros(n), qd_meas_prev=np.zeros(n))


class MonocularCatcher:
    """Skill ``catch-mono`` (see module doc)."""

    name: ClassVar[str] = "catch-mono"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("catch",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    # when a dict, the CPU time (s, this thread) of the stages "detection", "estimation" and
    # "planning" is added to it (``vismanip speed``), and ``stage_frames_ms`` gets, per frame
    # period, the period's compute and its part in each stage (ms); None: not timed
    stage_times_s: dict[str, float] | None = None
    stage_frames_ms: list[dict[str, float]] | None = None

    def __init__(self, config: MonoCatchConfig | None = None, planner: CatchPlannerConfig | None = None, **overrides) -> None:
        self.config = apply_options(self.name, config or MonoCatchConfig(), overrides)
        self.planner = planner or CatchPlannerConfig()

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        hand = [c for c in context.cameras.values() if c.mount == "hand"]
        if self.config.camera is not None:
            hand = [c for c in hand if c.name == self.config.camera]
        if not hand:
            raise ValueError("catch-mono needs a camera mounted in the hand (CameraInfo.mount == 'hand')")
        if context.tool is None or context.ball is None:
            raise ValueError("catch-mono needs a cup on the end effector and the ball's size (SkillContext.tool, .ball)")
        self.ctx = context
        self.cam = hand[0]
        self.T_ee_cam = self.cam.T_ee_cam
        self.T_base_world = inv_T(context.T_world_base)
        self.arm = CatchArm(context.robot, context.tool.T_ee_tool)
        c = self.config
        self.detector = BallDetector(self.cam.camera, BallDetectorConfig(ball_radius_m=context.ball.radius_m))
        model = BallisticModel(context.ball.drag_k if c.drag_in_model else 0.0, tuple(context.gravity))
        fit = BallisticFitConfig(
            use_radius=c.use_radius, ball_radius_m=context.ball.radius_m if c.use_radius else None, linear_weighting=c.weighting
        )
        self.estimator = IncrementalBallisticEstimator(model, fit, min_observations=c.min_observations)
        self.history = StateHistory()
        self.motion = CatchMotion(context.robot, context.tool.T_ee_tool, self.T_base_world[:3, :3], context.control_period_s)
        self.state = _MonoState.at_rest(context.robot.n)
        self._stage_mark: dict[str, float] | None = None

    # ------------------------------------------------------------------ per frame
    def _book(self, stage: str, t0: float) -> float:
        """Add the CPU time since ``t0`` to ``stage`` when stages are timed; the time now."""
        if self.stage_times_s is None:
            return 0.0
        now = time.thread_time()
        self.stage_times_s[stage] = self.stage_times_s.get(stage, 0.0) + now - t0
        return now

    def _on_frame(self, f: Frame) -> None:
        t0 = time.perf_counter()
        if f.rgb is None:
            return
        st = self.state
        tb = time.thread_time() if self.stage_times_s is not None else 0.0
        det = self.detector.detect(f.rgb, f.t_capture_s)
        tb = self._book("detection", tb)
        if det.window is not None:
            st.windows.append((f.t_capture_s, *(int(x) for x in det.window)))
        if not det.found:
            st.misses += 1
            st.frame_times_ms.append(1e3 * (time.perf_counter() - t0))
            return
        st.detections += 1
        st.last_xy = det.xy.copy()
        st.detected.append((f.t_capture_s, float(det.uv[0]), float(det.uv[1]), float(det.radius_px)))
        q_cap = self.history.q_at(f.t_capture_s)
        T_world_cam = self.ctx.T_world_base @ fk(self.ctx.robot, q_cap) @ self.T_ee_cam
        c = self.config
        self.estimator.add_pixel(
            f.t_capture_s, det.uv, self.cam.camera, T_world_cam, c.sigma_px,
            radius_px=det.radius_px if c.use_radius else None,
            sigma_radius_px=c.sigma_radius_px if c.use_radius else None,
            update=c.nonlinear,  # the linear-only variant never runs the refinement
        )
        st.current = self._make_estimate()
        st.new_estimate = st.current is not None
        self._book("estimation", tb)
        st.frame_times_ms.append(1e3 * (time.perf_counter() - t0))

    def _make_estimate(self):
        """The estimate the skill acts on: the nonlinear refinement (slide 17), or for the
        linear-only variant the drag-free linear estimate on the rays (slides 15-16)."""
        c = self.config
        if c.nonlinear:
            est = self.estimator.estimate
            return est if (est is not None and est.success) else None
        obs = self.estimator.observations
        if len(obs.t_s) < c.min_observations:
            return None
        lin = fit_rays_linear(
            obs, BallisticModel(0.0, tuple(self.ctx.gravity)), t0_s=float(obs.t_s[0]), weighting=c.weighting,
            ball_radius_m=self.ctx.ball.radius_m if c.use_radius else None,
        )
        return _LinearEstimate(lin, tuple(self.ctx.gravity), len(obs.t_s)) if lin.success else None

    # ------------------------------------------------------------------ per control cycle
    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        # CPU time of this thread: what the skill costs, whatever else the machine is doing
        t_start = time.thread_time()
        if frames:
            self._close_frame_period()
        cmd = self._step(state, frames)
        self.state.period_compute += time.thread_time() - t_start
        return cmd

    def _close_frame_period(self) -> None:
        """Book the compute since the previous frame's arrival (detection, estimation, control
        cycles, re-planning) as that frame's cost."""
        st = self.state
        if st.period_open:
            st.compute_per_frame_ms.append(1e3 * st.period_compute)
            if self.stage_times_s is not None:
                now = {k: self.stage_times_s.get(k, 0.0) for k in ("detection", "estimation", "planning")}
                prev = self._stage_mark or dict.fromkeys(now, 0.0)
                row = {k: 1e3 * (now[k] - prev[k]) for k in now}
                row["total"] = 1e3 * st.period_compute
                row["control"] = max(0.0, row["total"] - row["detection"] - row["estimation"] - row["planning"])
                if self.stage_frames_ms is None:
                    self.stage_frames_ms = []
                self.stage_frames_ms.append(row)
        if self.stage_times_s is not None:
            self._stage_mark = {k: self.stage_times_s.get(k, 0.0) for k in ("detection", "estimation", "planning")}
        st.period_open = True
        st.period_compute = 0.0

    def _step(self, now: ArmState, frames: Sequence[Frame]) -> JointCommand:
        st = self.state
        self.history.append(now)
        # while tracking, the catch motion's trajectory generator follows the arm, so that the
        # switch to the catching path starts from the arm's actual state
        if st.plan is None and st.started:
            acc = (now.qd - st.qd_meas_prev) / self.ctx.control_period_s
            self.motion.otg.reset(now.q, now.qd, np.clip(acc, -self.ctx.robot.qdd_max, self.ctx.robot.qdd_max))
        st.qd_meas_prev = now.qd.copy()
        if not st.started:
            self._start(now)
        for f in sorted(frames, key=lambda f: f.t_capture_s):
            if f.t_capture_s <= st.t_last_frame_s:
                # a frame overtaken by a newer one (latency jitter) or delivered twice: its
                # information is already superseded, and the detector's window runs forward
                st.frames_late += 1
                continue
            st.t_last_frame_s = f.t_capture_s
            self._on_frame(f)
        t = now.t_s
        committed = st.plan is not None and t > st.plan.t_catch_s - self.config.commit_before_s
        if not committed and st.new_estimate and t - st.last_plan_t >= self.config.replan_every_s:
            st.new_estimate = False
            tb = time.thread_time() if self.stage_times_s is not None else 0.0
            self._replan(t)
            self._book("planning", tb)
        if st.plan is None:
            # the tracking law runs at the camera's rate (when a frame came); every control
            # cycle the joint-velocity command moves toward it within half the acceleration
            # limits (a smooth command the arm's filter need not clip)
            if frames or not st.tracking:
                st.qd_track = self._track(now)
                st.tracking = True
            st.qd_out = self._toward(st.qd_out, st.qd_track, self.ctx.control_period_s)
            return JointCommand(qd=st.qd_out.copy())
        return self.motion.command(t, now.q)

    def _start(self, now: ArmState) -> None:
        """The first cycle: the catch motion starts at the arm's posture, and the camera's
        baseline (slide 15) runs sideways along the camera's x axis (horizontal in the ready
        pose) from where the camera is."""
        st = self.state
        self.motion.reset(now.q)
        st.started = True
        T_wc = self.ctx.T_world_base @ fk(self.ctx.robot, now.q) @ self.T_ee_cam
        c0 = T_wc[:3, 3]
        c1 = c0 + (T_wc[:3, 0] * self.config.baseline_m if self.config.translate else 0.0)
        st.baseline = quintic(c0, c1, self.config.baseline_time_s, t0=now.t_s)

    def _toward(self, qd_from: np.ndarray, qd_to: np.ndarray, dt: float) -> np.ndarray:
        """``qd_from`` moved toward ``qd_to`` by at most 50 % of the acceleration limits over
        ``dt`` (a command the arm's filter, which ramps at its own limits, need not clip)."""
        a = 0.5 * self.ctx.robot.qdd_max * dt
        return qd_from + np.clip(qd_to - qd_from, -a, a)

    def _ball_for_tracking(self, t: float, c: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """The ball's position and velocity (world) for the tracking law at time ``t``, and
        whether the law may feed them forward: the estimate's prediction while it is in front
        of the camera (``c``, ``R``: its position and orientation), else the latest detection's
        ray at the guessed depth (at rest, no feed-forward); None before any detection."""
        st = self.state
        est = st.current
        if est is not None:
            model = replace(est.model(), max_step_s=0.01)
            p_b, v_b = model.propagate(est.p0, est.v0, t, t0_s=est.t0_s)
            if not (R.T @ (p_b - c))[2] < 0.1:  # an estimate at or behind the image plane is not usable here
                return p_b, v_b, True
        if st.last_xy is not None:
            return c + R @ (np.r_[st.last_xy, 1.0] * self.config.depth_guess_m), np.zeros(3), False
        return None

    def _track(self, now: ArmState) -> np.ndarray:
        """Tracking phase (slides 13-15): the partitioned law keeps the ball in view while the
        camera moves along the baseline; joint velocities by the redundancy resolution. Returns
        the new ``qd_track``."""
        st, spec = self.state, self.ctx.robot
        T_wc = self.ctx.T_world_base @ fk(spec, now.q) @ self.T_ee_cam
        c, R = T_wc[:3, 3], T_wc[:3, :3]
        p_d, v_d, _ = st.baseline.evaluate(now.t_s)
        ball = self._ball_for_tracking(now.t_s, c, R)
        if ball is None:  # nothing seen yet: hold still
            return self._toward(st.qd_track, np.zeros(spec.n), self.ctx.control_period_s)
        p_b, v_b, feedforward = ball
        cmd = partitioned_twist(T_wc, p_d, v_d, p_b, v_b, self.config.servo, s=st.last_xy, feedforward=feedforward)
        if st.last_xy is not None:
            st.servo_errors.append((now.t_s, float(np.linalg.norm(st.last_xy))))
        res = resolve_camera_twist(spec, now.q, cmd.v_c, self.T_ee_cam, self.config.redundancy)
        qd = res.qd
        scale = np.max(np.abs(qd) / (0.8 * spec.qd_max))
        if scale > 1.0:
            qd = qd / scale
        st.tracking_until_s = now.t_s
        return self._toward(st.qd_track, qd, 1.0 / self.cam.rate_hz)

    def _replan(self, t: float) -> None:
        st = self.state
        est = st.current
        if est is None:
            return
        st.last_plan_t = t
        c = self.config
        model = replace(est.model(), max_step_s=0.01)  # RK4 at 10 ms: sub-micrometre for planning
        p_now, v_now = model.propagate(est.p0, est.v0, t, t0_s=est.t0_s)
        R, o = self.T_base_world[:3, :3], self.T_base_world[:3, 3]

        def path_base(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            P, V = model.propagate(p_now, v_now, times, t0_s=t)
            return P @ R.T + o, V @ R.T

        ot = self.motion.otg
        plan = replan_catch(
            self.arm, JointReference(t_s=t, q=ot.q, qd=ot.qd, qdd=ot.qdd), PredictedPath(path_base, c.horizon_s), self.planner, st.plan,
            ReplanSearch(local_window_s=c.local_window_s),
        )
        record: dict[str, Any] = {
            "t_s": t, "n_obs": est.n_obs, "plan": plan.success, "p0": est.p0.tolist(), "v0": est.v0.tolist(),
            "t0_s": est.t0_s, "drag_k": float(est.drag_k), "t_last_frame_s": st.detected[-1][0] if st.detected else None,
        }
        if plan.success:
            pred = est.predict_at(plan.t_catch_s)
            record.update(t_catch_s=plan.t_catch_s, p_catch_world=pred.p.tolist(), std_m=pred.std_m, slack_s=plan.slack_s)
            if st.plan is not None or pred.std_m <= c.max_catch_std_m or plan.slack_s < c.min_slack_s:
                st.plan = plan
                self.motion.set_plan(plan)
        else:
            st.failure_reason = plan.reason
        st.predictions.append(record)

    def report(self) -> dict[str, Any]:
        st = self.state
        cpf = st.compute_per_frame_ms
        out: dict[str, Any] = {
            "detections": st.detections,
            "misses": st.misses,
            "frames_late_or_repeated": st.frames_late,
            "frame_compute_ms_median": float(np.median(st.frame_times_ms)) if st.frame_times_ms else None,
            # all the skill's compute (CPU time) between one frame's arrival and the next
            # (detection, estimation update, the control cycles, re-planning), per frame
            ReportKey.COMPUTE_PER_FRAME_MS_MEDIAN: float(np.median(cpf)) if cpf else None,
            "compute_per_frame_ms_p90": float(np.percentile(cpf, 90)) if cpf else None,
            ReportKey.PREDICTIONS: st.predictions,
            ReportKey.DETECTED: st.detected,
            "search_windows": st.windows,
            "tracking_until_s": st.tracking_until_s,
            ReportKey.SERVO_ERROR_NORM: st.servo_errors[::5],
            ReportKey.USE_RADIUS: self.config.use_radius,
        }
        est = st.current
        if est is not None:
            out["estimate"] = {"p0": est.p0.tolist(), "v0": est.v0.tolist(), "t0_s": est.t0_s, "n_obs": est.n_obs}
        if st.plan is not None:
            out[ReportKey.T_CATCH_S] = st.plan.t_catch_s
            out["slack_s"] = st.plan.slack_s
        else:
            out[ReportKey.FAILURE_REASON], out["detail"] = self._failure()
        return out

    def _failure(self) -> tuple[str, str]:
        """Why no catch was planned: (reason, detail)."""
        st = self.state
        if st.detections == 0:
            return "lost", "the ball was never detected"
        if st.current is None:
            e = self.estimator.estimate
            return "no estimate", "" if e is None else e.reason
        return "unreachable", st.failure_reason


class _LinearEstimate:
    """The drag-free linear estimate seen through the interface the skill uses."""

    def __init__(self, lin, gravity, n_obs: int) -> None:
        self.p0, self.v0, self.t0_s = lin.p0, lin.v0, lin.t0_s
        self.drag_k = 0.0
        self.gravity = np.asarray(gravity, dtype=float)
        self.n_obs = n_obs

    def model(self) -> BallisticModel:
        return BallisticModel(0.0, tuple(self.gravity))

    def predict_at(self, t_s: float) -> CatchPointPrediction:
        p, v = self.model().propagate(self.p0, self.v0, t_s, t0_s=self.t0_s)
        # the linear estimate carries no covariance: its spread is unknown
        return CatchPointPrediction(success=True, reason="", t_s=float(t_s), p=p, v=v, cov_p=np.full((3, 3), np.inf))
