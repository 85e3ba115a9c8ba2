"""Executing a catch: reach the catch state in time, then absorb the impact.

Shared by the catching skills. Before the catch time the arm follows a jerk-limited ruckig
trajectory that arrives at the planned joint position and velocity exactly at ``t_catch``
(minimum duration = time left). At the catch the cup is moving along the ball's path; from
there a second ruckig motion brings it to rest at a stop pose ``absorb_distance`` further
along the path with the cup axis turned upright, so the hand "gives way" (which keeps a fast
ball from bouncing out) and the ball settles at the bottom. Both phases stay within the arm's
velocity, acceleration and jerk limits, so the command filter has nothing to clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planning.catch import CatchPlan
from ..planning.otg import OnlineTrajectory, OTGLimits
from ..robot.ik import IKTarget, solve_ik
from ..robot.kinematics import fk, jacobian
from ..robot.spec import RobotSpec
from ..runtime import JointCommand

__all__ = ["CatchMotionConfig", "CatchMotion"]


@dataclass(frozen=True)
class CatchMotionConfig:
    """absorb_time_s : the stop point lies where the cup would be after this long at its catch
    velocity decelerating uniformly to rest (distance = v * absorb_time_s / 2).
    upright : turn the cup axis to world up at the stop pose.
    """

    absorb_time_s: float = 0.2
    upright: bool = True


class CatchMotion:
    """Streams joint commands that execute a :class:`CatchPlan`."""

    def __init__(self, spec: RobotSpec, T_ee_tool: np.ndarray, R_base_world: np.ndarray, period_s: float,
                 config: CatchMotionConfig | None = None, limits: OTGLimits | None = None) -> None:
        self.spec = spec
        self.T_ee_tool = T_ee_tool
        self.up_base = R_base_world @ np.array([0.0, 0.0, 1.0])
        self.config = config or CatchMotionConfig()
        self.limits = limits or OTGLimits.from_spec(spec)
        self.otg = OnlineTrajectory(spec.n, period_s, self.limits)
        self.plan: CatchPlan | None = None
        self.q_stop: np.ndarray | None = None
        self.stop_ik_ok = False

    def reset(self, q: np.ndarray) -> None:
        self.otg.reset(q)
        self.plan = None
        self.q_stop = None

    def set_plan(self, plan: CatchPlan) -> None:
        """Adopt (or update) the catch plan."""
        self.plan = plan

    def _stop_pose(self) -> np.ndarray:
        q_c = self.otg.q
        T = fk(self.spec, q_c) @ self.T_ee_tool
        J = jacobian(self.spec, q_c, self.T_ee_tool[:3, 3])
        v_cup = (J @ self.otg.qd)[:3]
        p_stop = T[:3, 3] + v_cup * self.config.absorb_time_s / 2.0
        z_stop = self.up_base if self.config.upright else T[:3, 2]
        ik = solve_ik(self.spec, IKTarget(p_stop, z=z_stop, T_ee_tool=self.T_ee_tool), q_c, q_preferred=q_c)
        self.stop_ik_ok = ik.success
        if ik.success:
            return ik.q
        # fall back to extrapolating the joint motion (still a smooth stop)
        return np.clip(q_c + self.otg.qd * self.config.absorb_time_s / 2.0, self.spec.q_min + 0.05, self.spec.q_max - 0.05)

    def command(self, t: float, q_meas: np.ndarray) -> JointCommand:
        """The command for time ``t`` (a (q, qd) sample for the end of this period).

        ``q_meas`` (the measured joints) is not needed by this open-loop trajectory stream;
        it is in the signature for skills that close the loop."""
        plan = self.plan
        if plan is None:
            self.otg.step(self.otg.q, np.zeros(self.spec.n))
            return JointCommand(q=self.otg.q.copy(), qd=self.otg.qd.copy())
        if t < plan.t_catch_s - 1e-9:
            if not self.otg.step(plan.q, plan.qd, arrive_in_s=plan.t_catch_s - t):
                self.otg.step(plan.q, plan.qd)
            return JointCommand(q=self.otg.q.copy(), qd=self.otg.qd.copy())
        if self.q_stop is None:
            self.q_stop = self._stop_pose()
        self.otg.step(self.q_stop, np.zeros(self.spec.n))
        return JointCommand(q=self.otg.q.copy(), qd=self.otg.qd.copy())
