"""The oracle catcher: an upper bound that reads the true ball state.

ORACLE: this skill uses ground truth (``SkillContext.truth``) and is never a vision result. It
predicts the ball's path with the true drag model, picks a catch point on it inside the reach
of the arm (:func:`vismanip.planning.catch.plan_catch`), turns the cup's axis against the
incoming velocity, gets there in time with ruckig and follows the ball's path while
decelerating to absorb the impact (:class:`vismanip.skills.catch_motion.CatchMotion`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Sequence

import numpy as np

from ..config import check_nonnegative, check_positive
from ..estimation.ballistics import BallisticModel
from ..planning.catch import CatchArm, CatchPlan, CatchPlannerConfig, JointReference, PredictedPath, replan_catch
from ..runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ..spatial import inv_T
from .catch_motion import CatchMotion
from .options import apply_options

__all__ = ["OracleConfig", "OracleCatcher"]


@dataclass(frozen=True)
class OracleConfig:
    """Options of ``oracle``.

    planner : the catch-point planner's parameters.
    horizon_s : how far ahead the true path is predicted for planning, s.
    replan_every_s : re-plan at most this often, s.
    commit_before_s : stop re-planning this long before the planned catch, s.
    """

    planner: CatchPlannerConfig = field(default_factory=CatchPlannerConfig)
    horizon_s: float = 1.6
    replan_every_s: float = 0.05
    commit_before_s: float = 0.1

    def __post_init__(self) -> None:
        check_positive("OracleConfig.horizon_s", self.horizon_s)
        check_positive("OracleConfig.replan_every_s", self.replan_every_s)
        check_nonnegative("OracleConfig.commit_before_s", self.commit_before_s)


@dataclass
class _OracleState:
    """What changes during an episode (made new by :meth:`OracleCatcher.reset`)."""

    started: bool = False
    plan: CatchPlan | None = None
    last_plan_t: float = -np.inf
    plans_made: int = 0
    failure_reason: str = ""


class OracleCatcher:
    """Skill ``oracle`` (uses ground truth)."""

    name: ClassVar[str] = "oracle"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("catch", "stereo-catch")  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = True
    uses_cameras: ClassVar[bool] = False  # it reads the truth, not images

    def __init__(self, config: OracleConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or OracleConfig(), overrides)

    def reset(self, context: SkillContext) -> None:
        if context.truth is None:
            raise ValueError("the oracle skill needs ground truth (SkillContext.truth), which this runner did not give")
        if context.tool is None:
            raise ValueError("the oracle catcher needs a tool (cup) on the end effector")
        self.ctx = context
        self.arm = CatchArm(context.robot, context.tool.T_ee_tool)
        self.T_base_world = inv_T(context.T_world_base)
        g_base = self.T_base_world[:3, :3] @ context.gravity
        # RK4 at 10 ms: sub-micrometre over the horizon, 10x cheaper than the 1 ms default
        self.model = BallisticModel(context.ball.drag_k if context.ball else 0.0, tuple(g_base), max_step_s=0.01)
        self.motion = CatchMotion(context.robot, context.tool.T_ee_tool, self.T_base_world[:3, :3], context.control_period_s)
        self.state = _OracleState()

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        st, c = self.state, self.config
        if not st.started:
            self.motion.reset(state.q)
            st.started = True
        t = state.t_s
        committed = st.plan is not None and t > st.plan.t_catch_s - c.commit_before_s
        if not committed and t - st.last_plan_t >= c.replan_every_s:
            st.last_plan_t = t
            self._replan(t)
        return self.motion.command(t, state.q)

    def _replan(self, t: float) -> None:
        """Plan from the true ball state now (base frame) and the trajectory generator's state."""
        st = self.state
        p_w, v_w = self.ctx.truth.ball_state()
        R = self.T_base_world[:3, :3]
        p = R @ p_w + self.T_base_world[:3, 3]
        v = R @ v_w
        o = self.motion.otg
        ball = PredictedPath(lambda times: self.model.propagate(p, v, times, t0_s=t), self.config.horizon_s)
        plan = replan_catch(self.arm, JointReference(t_s=t, q=o.q, qd=o.qd, qdd=o.qdd), ball, self.config.planner, st.plan)
        st.plans_made += 1
        if plan.success:
            st.plan = plan
            self.motion.set_plan(plan)
        elif st.plan is None:
            st.failure_reason = plan.reason

    def report(self) -> dict[str, Any]:
        st = self.state
        out: dict[str, Any] = {"plans_made": st.plans_made}
        if st.plan is not None:
            out[ReportKey.T_CATCH_S] = st.plan.t_catch_s
            out.update(slack_s=st.plan.slack_s, p_catch_base=st.plan.p_catch.tolist())
        elif st.failure_reason:
            out[ReportKey.FAILURE_REASON] = "unreachable"
            out["detail"] = st.failure_reason
        return out
