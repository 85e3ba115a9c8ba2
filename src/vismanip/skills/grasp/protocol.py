"""The grasp test every grasp skill ends with (the task scores it: ``tasks/grasp.py``).

After the hand has closed on the object: lift it ``lift_m`` plus 5 cm straight up, hold it
``hold_s`` plus a margin, shake the wrist (the last joint swung back and forth), and keep
holding. The task tells the protocol's figures in ``extras["grasp"]["protocol"]``;
:func:`protocol_of` reads them (with the hand's stroke).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .motion import CloseHand, MoveJoints, MoveLine, Phase, Shake, Wait

__all__ = ["GraspTest", "approach_and_grasp", "lift_hold_shake", "protocol_of"]


@dataclass(frozen=True)
class GraspTest:
    """The protocol's figures as a skill uses them (module doc)."""

    lift_m: float = 0.10
    hold_s: float = 2.0
    shake_amplitude_rad: float = 0.6
    shake_cycles: int = 2
    shake_period_s: float = 1.0
    grip_force_n: float = 15.0
    max_width_m: float = 0.08


def protocol_of(extras: dict[str, Any]) -> GraspTest:
    """The :class:`GraspTest` in a grasp task's extras (defaults where a figure is missing)."""
    g = extras.get("grasp", {})
    p = dict(g.get("protocol", {}))
    p["max_width_m"] = g.get("hand", {}).get("max_width_m", 0.08)
    return GraspTest(**p)


def lift_hold_shake(p_grasp: np.ndarray, test: GraspTest) -> list[Phase]:
    """Lift straight up from the grasp, hold, shake, hold."""
    up = np.asarray(p_grasp, dtype=float) + np.array([0.0, 0.0, test.lift_m + 0.05])
    return [
        MoveLine(up, speed_mps=0.1, name="lift"),
        Wait(test.hold_s + 0.3, name="hold"),
        Shake(test.shake_amplitude_rad, test.shake_cycles, test.shake_period_s),
        Wait(1.5, name="hold after shake"),
    ]


def approach_and_grasp(q_above: np.ndarray, p_grasp: np.ndarray, test: GraspTest, descent_speed_mps: float) -> list[Phase]:
    """Move (hand open) to the posture ``q_above`` over the grasp, come straight down to the
    TCP position ``p_grasp`` (world, m), close with the protocol's force, then the test."""
    return [
        MoveJoints(q_above, scale=0.4, name="approach"),
        MoveLine(p_grasp, speed_mps=descent_speed_mps, name="descend"),
        Wait(0.2, name="settle"),
        CloseHand(test.grip_force_n),
        *lift_hold_shake(p_grasp, test),
    ]
