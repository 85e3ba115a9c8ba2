"""Grasping objects nobody modelled on the tabletop lab (the SAM system, papers/001).

``oracle`` (``grasp-oracle``, reads the truth), ``motion`` (the phases a grasp is made of) and
``protocol`` (the lift, hold and shake test every grasp skill ends with).
"""

from .oracle import GraspOracle, GraspOracleConfig

__all__ = ["GraspOracle", "GraspOracleConfig"]
