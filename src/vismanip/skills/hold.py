"""``hold``: keeps the arm at its start posture and ignores the frames it receives.

Not a manipulation skill: it exists to measure the lab (rendering, physics, delivery) without
any skill computation, and as the smallest example of the skill protocol.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

import numpy as np

from ..runtime import ArmState, Frame, JointCommand, ReportKey, SkillContext
from .options import apply_options

__all__ = ["HoldConfig", "HoldSkill"]


@dataclass(frozen=True)
class HoldConfig:
    """Options of ``hold``: none (the class exists so that an unknown option is named the same
    way as for every other skill)."""


class HoldSkill:
    """Skill ``hold`` (see module doc)."""

    name: ClassVar[str] = "hold"
    task_kinds: ClassVar[tuple[str, ...] | None] = None  # the task kinds it runs on (None: any)
    uses_truth: ClassVar[bool] = False
    uses_cameras: ClassVar[bool] = True  # it receives every frame, so the lab renders them all

    def __init__(self, config: HoldConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or HoldConfig(), overrides)

    def reset(self, context: SkillContext) -> None:
        self.q0: np.ndarray | None = None
        self.frames = 0

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        if self.q0 is None:
            self.q0 = state.q.copy()
        self.frames += len(frames)
        return JointCommand(q=self.q0, qd=np.zeros_like(self.q0))

    def report(self) -> dict[str, Any]:
        return {"frames_received": self.frames, ReportKey.FAILURE_REASON: "holds still (benchmark skill)"}
