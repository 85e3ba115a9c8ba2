"""The tossing skill (report papers/003, sec. V.2.1, the Coordinator): perceive the cup, plan the
throw, execute it under torque control; and its variants."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar, Sequence

import numpy as np

from ...estimation.ballistics import BallisticModel
from ...planning.polynomial import Quintic, quintic
from ...planning.toss import TossPlan, plan_toss, plan_toss_drag
from ...robot.kinematics import fk, jacobian
from ...runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ...servo.lqr import LQRTorqueController, bryson_weights
from ..options import apply_options
from .config import TossSkillConfig
from .perception import CupEstimate, cup_from_detector, cup_from_markers, cup_from_pointcloud

__all__ = ["TossState", "TossSkill", "TossMarkers", "TossDetector", "TossPointCloud", "TossDragFree"]

log = logging.getLogger(__name__)


@dataclass
class TossState:
    """The changing state of a toss; :meth:`TossSkill.reset` starts a new one.

    phase : "perceive", then "throw" (or "hold" when the skill gives up).
    frames : the frames gathered for the next perception attempt; attempts : made so far.
    estimate : the last perception's result; cup_target_world : (3,) the aim point, m.
    plan : the throw; approach : the quintic move to its wind-up posture.
    t_throw0 : when the throw's trajectory starts, s; t_open : the gripper's open command, s.
    q_hold : (n,) the start posture (from the first control cycle); controller : the LQR law.
    gripper_closed_sent, gripper_open_sent : the two gripper commands, once each.
    track_err : max joint error per control period of the throw, rad; release_check : the
    hand's state at the release tick against the plan.
    failure_reason, detail : why the skill gave up.
    """

    phase: str = "perceive"
    frames: list[Frame] = field(default_factory=list)
    attempts: int = 0
    estimate: CupEstimate | None = None
    cup_target_world: np.ndarray | None = None
    plan: TossPlan | None = None
    approach: Quintic | None = None
    t_throw0: float = math.inf
    t_open: float = math.inf
    q_hold: np.ndarray | None = None
    controller: LQRTorqueController | None = None
    gripper_closed_sent: bool = False
    gripper_open_sent: bool = False
    track_err: list[float] = field(default_factory=list)
    release_check: dict[str, Any] | None = None
    failure_reason: str = ""
    detail: str = ""


class TossSkill:
    """Skill ``toss``: tossing a ping-pong ball into a cup found by vision, the OpenManipulator-X
    system of the report (papers/003), once per episode:

    1. **Perceive** the cup from camera frames only (:mod:`.perception`; ``perception``
       "markers", "detector" or "pointcloud", by default the scenario's,
       ``SkillContext.extras["toss"]``). A path that finds nothing looks again at the next
       frames (``attempts`` looks in all). The throw aims at the estimate's x, y with z from
       the known height of the surface the cup stands on plus the cup's height (the report's
       planar scene: the table's height is known).
    2. **Plan** the throw (:mod:`vismanip.planning.toss`): the release state of III.6.1 (eq. 23)
       and the trapezoidal joint profile of III.6.2; ``planner="drag"`` shoots the release
       speed through the quadratic-drag model of the ball (``SkillContext.ball.drag_k``),
       ``"drag-free"`` is the report as written.
    3. **Execute** with torque control (III.5): a quintic move from the start posture to the
       throw's wind-up posture, a short settle, then the trapezoidal throw; every control
       period ``JointCommand(torque=...)`` from :class:`~vismanip.servo.lqr.LQRTorqueController`
       (``"computed_torque"`` by default: LQR gain on the exactly linearised error dynamics;
       the report's fixed-gain law ``"report"`` can be chosen for comparison). The gripper is
       commanded open ``gripper_delay_s`` before the release instant (``JointCommand(gripper=1)``);
       the start of the throw is shifted so that this command falls on a control tick.

    The skill never reads the cup's position from the simulator: ground truth is only for the
    bench's scoring.
    """

    name: ClassVar[str] = "toss"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("toss",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    uses_cameras: ClassVar[bool] = True
    default_perception: ClassVar[str | None] = None
    default_planner: ClassVar[str | None] = None

    def __init__(
        self, perception: str | None = None, planner: str | None = None, config: TossSkillConfig | None = None, **options: Any,
    ) -> None:
        """``perception`` ("markers", "detector", "pointcloud") and ``planner`` ("drag",
        "drag-free") override the scenario's; ``options`` are fields of :class:`TossSkillConfig`
        replaced in ``config`` (so that ``vismanip bench toss --set control_mode=report`` works;
        an unknown one raises a ValueError listing them)."""
        given = {k: v for k, v in (("perception", perception), ("planner", planner)) if v is not None}
        self.config = apply_options(self.name, config or TossSkillConfig(), {**given, **options})
        self._perception_arg = self.config.perception or self.default_perception
        self._planner_arg = self.config.planner or self.default_planner
        self.state = TossState()

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        """The episode's setup from ``context``, and a new :class:`TossState`."""
        opts = context.extras.get("toss")
        if opts is None:
            raise ValueError("TossSkill: SkillContext.extras has no 'toss' entry (run it on a 'toss' scenario)")
        self.ctx = context
        self.opts = opts
        self.perception = self._perception_arg or opts["perception"]
        self.planner = self._planner_arg or opts["planner"]
        for key in ("webcam", "rgbd"):
            if opts[key] not in context.cameras:
                raise ValueError(f"TossSkill: camera {opts[key]!r} ({key}) is not among {sorted(context.cameras)}")
        if context.ball is None:
            raise ValueError("TossSkill: the context has no ball")
        spec = context.robot
        self.spec = spec
        self.T_world_base = np.asarray(context.T_world_base, dtype=float)
        self.g_base = self.T_world_base[:3, :3].T @ np.asarray(context.gravity, dtype=float)
        g = float(np.linalg.norm(context.gravity))
        self.toss_config = replace(self.config.toss, g=g, gripper_delay_s=float(opts["gripper_delay_s"]))
        self.ball_model = BallisticModel(context.ball.drag_k, tuple(float(v) for v in context.gravity))
        self.dt = float(context.control_period_s)
        self.Q, self.R = bryson_weights([self.config.q_err_rad] * spec.n, [self.config.qd_err_rad_s] * spec.n, list(spec.torque_max))
        self.state = TossState()

    def _design(self, q_e: np.ndarray) -> LQRTorqueController:
        return LQRTorqueController.design_for(self.spec, q_e, self.Q, self.R, dt=self.dt, mode=self.config.control_mode,
                                              gravity=tuple(self.g_base))

    # ------------------------------------------------------------------ perception + plan
    def _wanted_camera(self) -> str:
        return self.opts["rgbd"] if self.perception == "pointcloud" else self.opts["webcam"]

    def _perceive(self) -> CupEstimate:
        o = self.opts
        frames = self.state.frames
        info = self.ctx.cameras[self._wanted_camera()]
        if self.perception == "markers":
            return cup_from_markers(frames, info, o["cup"], o["base_marker"], self.T_world_base)
        if self.perception == "detector":
            return cup_from_detector(frames, info, o["cup"])
        return cup_from_pointcloud(frames, info, o["cup"], o["workspace_lo_world"], o["workspace_hi_world"])

    def _plan(self, cup_world: np.ndarray) -> TossPlan:
        if self.planner == "drag":
            return plan_toss_drag(self.spec, cup_world, self.ball_model, self.toss_config, self.T_world_base, gravity=tuple(self.g_base))
        return plan_toss(self.spec, cup_world, self.toss_config, self.T_world_base, gravity=tuple(self.g_base))

    def _start_throw(self, t: float, q_now: np.ndarray) -> None:
        """Perceive the cup in the gathered frames, plan the throw and schedule it (or look
        again, or give up)."""
        s = self.state
        est = self._perceive()
        s.estimate = est
        s.attempts += 1
        if not est.success:
            if s.attempts < self.config.attempts:
                s.frames = []  # look again at the next frames
                return
            s.failure_reason, s.detail = "cup not found", est.reason
            s.phase = "hold"
            return
        # aim at the vision's x, y on the known support surface (class doc)
        target = np.array([est.rim_world[0], est.rim_world[1], float(self.opts["support_height_m"]) + float(self.opts["cup"]["height_m"])])
        s.cup_target_world = target
        plan = self._plan(target)
        s.plan = plan
        if not plan.success:
            s.failure_reason, s.detail = "no plan", plan.reason
            s.phase = "hold"
            return
        self._schedule(t, q_now, plan)

    def _schedule(self, t: float, q_now: np.ndarray, plan: TossPlan) -> None:
        """The approach to the wind-up posture from ``q_now`` at ``t``, then the throw."""
        s = self.state
        tr = plan.trajectory
        spec = self.spec
        dq = np.abs(tr.q_start - q_now)
        f = self.config.approach_speed_fraction
        T = max(self.config.approach_min_s,
                float(np.max(15.0 / 8.0 * dq / (f * spec.qd_max))),
                float(np.max(np.sqrt(10.0 / math.sqrt(3.0) * dq / (f * spec.qdd_max)))))
        s.approach = quintic(q_now, tr.q_start, T, t0=t)
        # the throw starts after the approach and the settle, shifted so that the gripper's
        # open command falls on a control tick
        t0 = t + T + self.config.settle_s
        k_open = math.ceil((t0 + plan.t_gripper_open_s) / self.dt - 1e-9)
        s.t_open = k_open * self.dt
        s.t_throw0 = s.t_open - plan.t_gripper_open_s
        s.controller = self._design(tr.q_release)
        s.phase = "throw"

    # ------------------------------------------------------------------ control
    def _reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.state
        n = self.spec.n
        if s.phase != "throw":
            return s.q_hold, np.zeros(n), np.zeros(n)
        if t < s.t_throw0:
            return s.approach.evaluate(t)
        return s.plan.trajectory.sample(t - s.t_throw0)

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        s = self.state
        t = state.t_s
        if s.q_hold is None:
            s.q_hold = np.asarray(state.q, dtype=float).copy()
            s.controller = self._design(s.q_hold)
        if s.phase == "perceive":
            want = self._wanted_camera()
            s.frames.extend(f for f in frames if f.camera_name == want)
            need = 1 if self.perception == "pointcloud" else self.config.frames
            if len(s.frames) >= need:
                self._start_throw(t, np.asarray(state.q, dtype=float))
        q_ref, qd_ref, qdd_ref = self._reference(t)
        tau = s.controller.torque(state.q, state.qd, q_ref, qd_ref, qdd_ref)
        gripper = None
        if not s.gripper_closed_sent:
            gripper, s.gripper_closed_sent = 0.0, True
        if s.phase == "throw" and not s.gripper_open_sent and t >= s.t_open - 1e-9:
            gripper, s.gripper_open_sent = 1.0, True
        if s.phase == "throw":
            self._monitor(t, state, q_ref, qd_ref)
        return JointCommand(torque=tau, gripper=gripper)

    def _monitor(self, t: float, state: ArmState, q_ref: np.ndarray, qd_ref: np.ndarray) -> None:
        s = self.state
        tr = s.plan.trajectory
        tau = t - s.t_throw0
        if tr.t_start_s <= tau <= tr.duration_s:
            s.track_err.append(float(np.max(np.abs(state.q - q_ref))))
        if s.release_check is None and tau >= tr.t_release_s - 0.5 * self.dt:
            # the hand's state at the release tick, from the encoders (forward kinematics)
            R, p0 = self.T_world_base[:3, :3], self.T_world_base[:3, 3]
            p = R @ fk(self.spec, state.q)[:3, 3] + p0
            v = R @ (jacobian(self.spec, state.q)[:3] @ state.qd)
            p_ref = R @ fk(self.spec, q_ref)[:3, 3] + p0
            v_ref = R @ (jacobian(self.spec, q_ref)[:3] @ qd_ref)
            s.release_check = {
                "t_s": t,
                "position_error_mm": float(np.linalg.norm(p - p_ref) * 1000.0),
                "velocity_error_mps": float(np.linalg.norm(v - v_ref)),
                "speed_error_ratio": float(np.linalg.norm(v) / max(np.linalg.norm(v_ref), 1e-9) - 1.0),
                "joint_rate_error_rad_s": float(np.max(np.abs(state.qd - qd_ref))),
            }

    # ------------------------------------------------------------------ report
    def report(self) -> dict[str, Any]:
        s = self.state
        out: dict[str, Any] = {
            ReportKey.PERCEPTION: self.perception, ReportKey.PLANNER: self.planner,
            "control_mode": self.config.control_mode, "perception_attempts": s.attempts,
        }
        est = s.estimate
        if est is not None:
            out["perception_details"] = est.details
            if est.success:
                out[ReportKey.CUP_VISION_WORLD] = est.rim_world.tolist()
                out[ReportKey.CUP_ESTIMATE_WORLD] = s.cup_target_world.tolist()
                if est.T_world_cup is not None:
                    out[ReportKey.CUP_POSE_ESTIMATE_WORLD] = est.T_world_cup.tolist()
        if s.plan is not None:
            out[ReportKey.PLAN] = self._plan_record(s.plan)
        if s.track_err:
            out[ReportKey.TRACKING] = {"max_joint_error_rad": max(s.track_err),
                                       "rms_joint_error_rad": float(np.sqrt(np.mean(np.square(s.track_err))))}
        if s.release_check is not None:
            out.setdefault(ReportKey.TRACKING, {})["at_release"] = s.release_check
        if s.failure_reason:
            out[ReportKey.FAILURE_REASON] = s.failure_reason
            out["detail"] = s.detail
        return out

    def _plan_record(self, p: TossPlan) -> dict[str, Any]:
        """The throw as reported (its release and gripper times on the episode's clock)."""
        s = self.state
        return {
            "success": p.success,
            "reason": p.reason,
            "flight_model": p.flight_model,
            "p_release_world": p.p_release_world.tolist(),
            "v_release_world": p.v_release_world.tolist(),
            "speed_mps": float(np.linalg.norm(p.v_release_world)),
            "t_release_s": s.t_throw0 + p.t_release_s if p.success else None,
            "t_gripper_open_s": s.t_open if p.success else None,
            "max_torque_ratio": p.max_torque_ratio,
        }


class TossMarkers(TossSkill):
    """Skill ``toss-markers``: ArUco tags on the base and the cup (report sec. II.4)."""

    name: ClassVar[str] = "toss-markers"
    default_perception: ClassVar[str | None] = "markers"


class TossDetector(TossSkill):
    """Skill ``toss-detector``: the cup's box and its size (report eqs. 11-12)."""

    name: ClassVar[str] = "toss-detector"
    default_perception: ClassVar[str | None] = "detector"


class TossPointCloud(TossSkill):
    """Skill ``toss-pointcloud``: RGB-D point cloud, FPFH + RANSAC + ICP (report sec. II.5)."""

    name: ClassVar[str] = "toss-pointcloud"
    default_perception: ClassVar[str | None] = "pointcloud"


class TossDragFree(TossSkill):
    """Skill ``toss-dragfree``: markers, and the report's drag-free release (III.6.1 as written)."""

    name: ClassVar[str] = "toss-dragfree"
    default_perception: ClassVar[str | None] = "markers"
    default_planner: ClassVar[str | None] = "drag-free"
