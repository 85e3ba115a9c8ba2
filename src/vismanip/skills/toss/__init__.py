"""Tossing a ping-pong ball into a cup found by vision: the OpenManipulator-X system of the
report (papers/003).

The skill (:mod:`.skill`) perceives the cup from camera frames only (:mod:`.perception`: ArUco
tags, the cup's box in the RGB image, or the RGB-D point cloud), plans the throw
(:mod:`vismanip.planning.toss`) and executes it under LQR torque control; its options are
:class:`TossSkillConfig` (:mod:`.config`). Variants: ``toss`` (the scenario's perception path
and planner), ``toss-markers``, ``toss-detector``, ``toss-pointcloud``, ``toss-dragfree``
(markers, drag-free planner).
"""

from .config import CONTROL_MODES, PERCEPTION, PLANNERS, TossSkillConfig
from .perception import CupEstimate, cup_from_detector, cup_from_markers, cup_from_pointcloud
from .skill import TossDetector, TossDragFree, TossMarkers, TossPointCloud, TossSkill, TossState

__all__ = [
    "TossSkillConfig",
    "TossSkill",
    "TossState",
    "TossMarkers",
    "TossDetector",
    "TossPointCloud",
    "TossDragFree",
    "CupEstimate",
    "cup_from_markers",
    "cup_from_detector",
    "cup_from_pointcloud",
    "PERCEPTION",
    "PLANNERS",
    "CONTROL_MODES",
]
