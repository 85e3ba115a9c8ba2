"""``grasp-first-stage``: the first stage of a grasp alone (papers/001 Sec. II), then hold.

Runs the configured first stage (``--set first_stage=panoramic|epipolar|none``,
:mod:`vismanip.skills.grasp.first_stage`) and holds the arm where it ended. The grasp task scores
it by ``first_stage_in_view`` (the target entirely inside the eye-in-hand view when the stage
ends: ``ReportKey.FIRST_STAGE_END_S``, reported only on success; a failure sets
``ReportKey.FAILURE_REASON``). Use the scenario ``tabletop-first-stage`` (short episodes).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ...config import check_choice
from ...runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from ..options import apply_options
from .first_stage import FIRST_STAGES, make_first_stage
from .motion import smooth_qd

__all__ = ["FirstStageSkill", "FirstStageSkillConfig"]


@dataclass(frozen=True)
class FirstStageSkillConfig:
    """Options of ``grasp-first-stage``: ``first_stage`` (one of ``FIRST_STAGES``)."""

    first_stage: str = "epipolar"

    def __post_init__(self) -> None:
        check_choice("FirstStageSkillConfig.first_stage", self.first_stage, sorted(FIRST_STAGES))


class FirstStageSkill:
    """Skill ``grasp-first-stage`` (module doc)."""

    name: ClassVar[str] = "grasp-first-stage"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("grasp",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False

    def __init__(self, config: FirstStageSkillConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or FirstStageSkillConfig(), overrides)

    def reset(self, context: SkillContext) -> None:
        self.stage = make_first_stage(self.config.first_stage)
        self.stage.reset(context)
        self.ctx = context
        self.q_hold: np.ndarray | None = None
        self.qd_hold: np.ndarray | None = None

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        if self.stage.result is None:
            cmd = self.stage.step(state, frames)
            if self.stage.result is not None and cmd.q is not None:
                self.q_hold = np.asarray(cmd.q, dtype=float).copy()
                self.qd_hold = np.zeros_like(self.q_hold) if cmd.qd is None else np.asarray(cmd.qd, dtype=float).copy()
            return cmd
        if self.q_hold is None:
            return JointCommand(q=state.q, qd=np.zeros_like(state.q))
        # come to rest within the arm's limits from the stage's last servo velocity
        self.qd_hold = smooth_qd(np.zeros_like(self.qd_hold), self.qd_hold, self.ctx.robot, self.ctx.control_period_s)
        self.q_hold = self.q_hold + self.qd_hold * self.ctx.control_period_s
        return JointCommand(q=self.q_hold.copy(), qd=self.qd_hold.copy())

    def report(self) -> dict[str, Any]:
        r = self.stage.result
        out: dict[str, Any] = {"first_stage": self.config.first_stage}
        if r is None:
            out[ReportKey.FAILURE_REASON] = "the first stage did not end"
            return out
        out["first_stage_result"] = r.as_dict()
        if r.success:
            out[ReportKey.FIRST_STAGE_END_S] = r.t_end_s
        else:
            out[ReportKey.FAILURE_REASON] = r.reason
        return out
