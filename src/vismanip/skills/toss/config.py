"""The options of the tossing skills (:class:`TossSkillConfig`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...planning.toss import TossConfig

__all__ = ["TossSkillConfig", "PERCEPTION", "PLANNERS", "CONTROL_MODES"]

PERCEPTION = ("markers", "detector", "pointcloud")
PLANNERS = ("drag", "drag-free")
CONTROL_MODES = ("computed_torque", "inverse_dynamics", "gravity", "report")


@dataclass(frozen=True)
class TossSkillConfig:
    """Settings of :class:`~vismanip.skills.toss.skill.TossSkill` (its ``--set`` options).

    frames : webcam frames combined (median) by the 2-D paths (the RGB-D path uses one depth frame).
    attempts : perception attempts (each on new frames) before the skill gives up.
    control_mode : the LQR torque law (``servo.lqr`` modes).
    q_err_rad, qd_err_rad_s : Bryson weights of the LQR (acceptable joint position and rate
        errors); the torque weight is the torque limit.
    approach_speed_fraction : peak joint speed of the move to the wind-up posture, as a
        fraction of the speed limits (and of the acceleration limits for its peak acceleration).
    approach_min_s : shortest move to the wind-up posture, s.
    settle_s : rest at the wind-up posture before the throw, s.
    toss : throw planner settings (its ``gripper_delay_s`` is replaced by the scenario's).
    perception : "markers", "detector" or "pointcloud" (:mod:`vismanip.skills.toss.perception`);
        None: the skill's own (``toss-markers``, ...) or else the scenario's.
    planner : "drag" or "drag-free" (:mod:`vismanip.planning.toss`); None: the skill's or the
        scenario's.
    """

    frames: int = 1
    attempts: int = 3
    control_mode: str = "computed_torque"
    q_err_rad: float = 0.01
    qd_err_rad_s: float = 0.5
    approach_speed_fraction: float = 0.8
    approach_min_s: float = 0.6
    settle_s: float = 0.25
    toss: TossConfig = field(default_factory=TossConfig)
    perception: str | None = None
    planner: str | None = None

    def __post_init__(self) -> None:
        for name in ("frames", "attempts"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"TossSkillConfig.{name}: expected an integer >= 1, got {v!r}")
        if self.control_mode not in CONTROL_MODES:
            raise ValueError(f"TossSkillConfig.control_mode: expected one of {CONTROL_MODES}, got {self.control_mode!r}")
        if not 0.0 < self.approach_speed_fraction <= 1.0:
            raise ValueError(f"TossSkillConfig.approach_speed_fraction: expected a value in (0, 1], got {self.approach_speed_fraction!r}")
        for name in ("q_err_rad", "qd_err_rad_s", "approach_min_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TossSkillConfig.{name}: expected a value > 0, got {getattr(self, name)!r}")
        if self.settle_s < 0:
            raise ValueError(f"TossSkillConfig.settle_s: expected a value >= 0 s, got {self.settle_s!r}")
        if self.perception is not None and self.perception not in PERCEPTION:
            raise ValueError(f"TossSkillConfig.perception: expected one of {PERCEPTION} or None, got {self.perception!r}")
        if self.planner is not None and self.planner not in PLANNERS:
            raise ValueError(f"TossSkillConfig.planner: expected one of {PLANNERS} or None, got {self.planner!r}")
