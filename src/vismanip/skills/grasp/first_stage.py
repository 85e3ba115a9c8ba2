"""The first stage of a grasp (papers/001 Sec. II): bring the object the person points at into
the eye-in-hand camera's view.

A first stage is a small state machine the grasp skills run before their own approach: it asks
the person for a click (``SkillContext.user``), moves the arm, and ends with a
:class:`FirstStageResult` that says whether it succeeded, when, with how many clicks, and what it
learned about the object (its pixel in the last eye-in-hand frame, a box around it, a 3-D point
where the method measures one).

Stages: ``none`` (the object is assumed to be in the eye-in-hand view already, as the paper's
Sec. III assumes after Sec. II; the person clicks on it in that view).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ...runtime import ArmState, Frame, JointCommand, SkillContext

__all__ = ["FirstStageResult", "FirstStage", "NoFirstStage", "FIRST_STAGES", "make_first_stage"]


@dataclass
class FirstStageResult:
    """What a first stage ends with.

    success : the object is believed to be in the eye-in-hand view.
    reason : why not (or "ok").
    t_end_s : when the stage ended, s.
    clicks : how many clicks the person gave.
    uv_hand : (2,) the object's pixel in the eye-in-hand camera's last frame, or None.
    box_hand : (2, 2) opposite corners of a box around it in that frame, px, or None.
    p_world : (3,) a point on the object in the world, m, where the stage measured one.
    info : anything else worth reporting (JSON-friendly).
    """

    success: bool
    reason: str
    t_end_s: float
    clicks: int = 0
    uv_hand: np.ndarray | None = None
    box_hand: np.ndarray | None = None
    p_world: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        def lst(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()

        return {"success": self.success, "reason": self.reason, "t_end_s": self.t_end_s, "clicks": self.clicks,
                "uv_hand": lst(self.uv_hand), "box_hand": lst(self.box_hand), "p_world": lst(self.p_world), **self.info}


class FirstStage:
    """The protocol of a first stage: :meth:`reset`, then :meth:`step` every control period until
    :attr:`result` is set (the step that sets it returns the last command)."""

    name = "first-stage"

    def reset(self, context: SkillContext) -> None:
        self.ctx = context
        self.result: FirstStageResult | None = None

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        raise NotImplementedError


class NoFirstStage(FirstStage):
    """``none``: the person clicks on the object in the first eye-in-hand frame; no motion."""

    name = "none"

    def reset(self, context: SkillContext) -> None:
        super().reset(context)
        self.hand_camera = context.extras.get("grasp", {}).get("hand_camera", "hand")

    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        hold = JointCommand(q=state.q, qd=np.zeros_like(state.q))
        frame = next((f for f in reversed(frames) if f.camera_name == self.hand_camera), None)
        if frame is None or self.result is not None:
            return hold
        user = self.ctx.user
        uv = user.click(frame, 1) if user is not None else None
        if uv is None:
            self.result = FirstStageResult(False, "no click", state.t_s)
        else:
            self.result = FirstStageResult(True, "ok", state.t_s, clicks=1, uv_hand=uv[0])
        return hold


#: name -> class of the shipped first stages
FIRST_STAGES: dict[str, type[FirstStage]] = {"none": NoFirstStage}


def make_first_stage(name: str) -> FirstStage:
    """A new first stage called ``name`` (one of :data:`FIRST_STAGES`)."""
    if name not in FIRST_STAGES:
        raise ValueError(f"first_stage: expected one of {sorted(FIRST_STAGES)}, got {name!r}")
    return FIRST_STAGES[name]()
