"""What an interception skill learns and decides during one episode (:class:`InterceptState`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...planning.interception import JointTrajectory
from ...vision.motion_blur import BlurVelocity
from .perception import Detection

__all__ = ["InterceptState"]


@dataclass
class InterceptState:
    """The changing state of an interception skill; :meth:`_Interceptor.reset` starts a new one.

    Perception: ``bg`` (H, W) per-pixel farthest depth seen (inf: no return), m; ``bg_rgb`` the
    first colour frame (the armed, empty scene); ``frames_seen``; ``detections`` (the first and
    the second); ``detect_reasons`` why frames gave no usable blob.

    Motion: ``q_hold`` (n,) the start posture (from the first control cycle); ``t_deadline`` one
    reaction interval after the first detection, s; ``traj`` the current joint trajectory;
    ``plans`` one report record per plan; ``t_motion_start`` the first plan's time, s.

    Estimates: ``v_world`` (3,) the current velocity estimate, m/s; ``first_estimate`` and
    ``second_estimate`` their report records; ``blur`` the first frame's blur measurement,
    ``blur_failed`` why it failed; ``sign_flipped_on_second``, ``first_frame_skipped``,
    ``theta_fallback`` (``intercept-blur``'s choices, reported); ``failure_reason``.
    """

    # perception
    bg: np.ndarray | None = None
    bg_rgb: np.ndarray | None = None
    frames_seen: int = 0
    detections: list[Detection] = field(default_factory=list)
    detect_reasons: list[str] = field(default_factory=list)
    # motion
    q_hold: np.ndarray | None = None
    t_deadline: float | None = None
    traj: JointTrajectory | None = None
    plans: list[dict[str, Any]] = field(default_factory=list)
    t_motion_start: float | None = None
    # estimates
    v_world: np.ndarray | None = None
    first_estimate: dict[str, Any] | None = None
    second_estimate: dict[str, Any] | None = None
    blur: BlurVelocity | None = None
    blur_failed: str = ""
    sign_flipped_on_second: bool = False
    first_frame_skipped: bool = False
    theta_fallback: bool = False
    failure_reason: str = ""
