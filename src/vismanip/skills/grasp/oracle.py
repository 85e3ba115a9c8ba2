"""``grasp-oracle``: the upper bound of the tabletop grasp, from the true mesh and pose.

ORACLE: this skill reads ground truth (``SkillContext.truth``: the target's mesh and pose and
every object's pose) and is never a vision result. It has no first stage and no click: it
plans the best top-down grasp on the true surface (:func:`vismanip.planning.grasp.plan_top_grasp`),
comes down to it from above the tallest object, closes the hand with the protocol's force,
lifts, holds and shakes (:mod:`vismanip.skills.grasp.protocol`). What it shows is what the
arm, the hand and the physics allow; the vision skills' rates are to be read against it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ...config import check_positive
from ...planning.grasp import JawGeometry, fill_convex, plan_top_grasp
from ...runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ...spatial import make_T
from ..options import apply_options
from .motion import ArmModel, MotionSequence, ik_tcp
from .protocol import approach_and_grasp, protocol_of

__all__ = ["GraspOracle", "GraspOracleConfig"]


@dataclass(frozen=True)
class GraspOracleConfig:
    """Options of ``grasp-oracle``.

    clearance_m : height of the approach above the tallest object on the table, m.
    descent_speed_mps : speed of the straight descent to the grasp, m/s.
    """

    clearance_m: float = 0.08
    descent_speed_mps: float = 0.08

    def __post_init__(self) -> None:
        check_positive("GraspOracleConfig.clearance_m", self.clearance_m)
        check_positive("GraspOracleConfig.descent_speed_mps", self.descent_speed_mps)


class GraspOracle:
    """Skill ``grasp-oracle`` (see module doc)."""

    name: ClassVar[str] = "grasp-oracle"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("grasp",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = True
    uses_cameras: ClassVar[bool] = False

    def __init__(self, config: GraspOracleConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or GraspOracleConfig(), overrides)

    def reset(self, context: SkillContext) -> None:
        if context.truth is None or not hasattr(context.truth, "T_world_target"):
            raise ValueError("grasp-oracle: needs the grasp task's truth (run it on a 'grasp' scenario)")
        if context.tool is None or context.tool.kind != "hand":
            raise ValueError("grasp-oracle: needs the Franka Hand (robot.tool = 'hand')")
        self.ctx = context
        self.arm = ArmModel(context.robot, context.T_world_base, context.tool.T_ee_tool, context.control_period_s)
        self.protocol = protocol_of(context.extras)
        self.motion: MotionSequence | None = None
        self.failure = ""
        self.plan: dict[str, Any] = {}

    def _plan(self, state: ArmState) -> MotionSequence | None:
        truth = self.ctx.truth
        target = truth.target
        T = truth.T_world_target()
        # what the physics collides with: the convex pieces (which bulge past a concave object's
        # surface), filled (a solid, not a shell the jaw could close on), and the visual mesh
        pts = np.vstack([target.vertices, fill_convex(target.parts, 0.004)]) @ T[:3, :3].T + T[:3, 3]
        others = [np.vstack([o.vertices, fill_convex(o.parts, 0.008)]) @ To[:3, :3].T + To[:3, 3]
                  for o, To in truth.objects() if o is not target]
        grasp = plan_top_grasp(pts, truth.table_height_m, JawGeometry(max_width_m=self.protocol.max_width_m),
                               obstacles_world=np.vstack(others) if others else None)
        self.plan = {"grasp_found": grasp.success, "grasp_reason": grasp.reason, "width_m": grasp.width_m,
                     "p_tcp_world": grasp.p_world.tolist(), "yaw_rad": grasp.yaw_rad, "feasible": grasp.n_feasible}
        if not grasp.success:
            self.failure = grasp.reason
            return None
        top = max(float((o.vertices @ To[:3, :3].T + To[:3, 3])[:, 2].max()) for o, To in truth.objects())
        # the jaw is symmetric: of the two yaws, the one whose IK lands nearer the current posture
        best = None
        for flip in (0.0, np.pi):
            R = grasp.R_world_tcp @ np.diag([np.cos(flip), np.cos(flip), 1.0])
            res = ik_tcp(self.arm, make_T(R, grasp.p_world), state.q)
            if res.success and (best is None or np.linalg.norm(res.q - state.q) < np.linalg.norm(best[1].q - state.q)):
                best = (R, res)
        if best is None:
            self.failure = "the grasp is out of the arm's reach"
            return None
        R, _ = best
        above = np.array([grasp.p_world[0], grasp.p_world[1], max(top + self.config.clearance_m, grasp.p_world[2] + 0.1)])
        pre = ik_tcp(self.arm, make_T(R, above), state.q)
        if not pre.success:
            self.failure = f"the approach pose is out of reach ({pre.reason})"
            return None
        phases = approach_and_grasp(pre.q, grasp.p_world, self.protocol, self.config.descent_speed_mps)
        return MotionSequence(self.arm, phases)

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        if self.motion is None and not self.failure:
            self.motion = self._plan(state)
        if self.motion is None:
            return JointCommand(q=state.q, qd=np.zeros_like(state.q))
        cmd = self.motion.step(state.t_s, state)
        if self.motion.failure and not self.failure:
            self.failure = self.motion.failure
        return cmd

    @property
    def finished(self) -> bool:
        """True once the skill has given up (the runner then ends the episode: it only holds)."""
        return bool(self.failure)

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {"oracle": True, ReportKey.PLAN: self.plan}
        if self.motion is not None:
            out["phases"] = [[n, round(t, 3)] for n, t in self.motion.log]
        if self.failure:
            out[ReportKey.FAILURE_REASON] = self.failure
        return out
