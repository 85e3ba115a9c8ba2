"""RGB-D path of the toss report: depth image -> point cloud -> cup pose (papers/003, sec. II.5).

Each step is a function on plain numpy arrays (points are rows, (N, 3), metres), in the module
of its concept; all are importable from here:

- :mod:`.conversion`: :func:`depth_to_points` (eqs. 13-14), :func:`box_mask`, :func:`crop_box`,
  :func:`read_points` (a PCD/PLY file);
- :mod:`.plane`: :func:`segment_plane`, the table by RANSAC (Algorithm 1);
- :mod:`.features`: :func:`radius_outlier_mask` (sec. II.5.3), :func:`voxel_downsample`,
  :func:`estimate_normals`, :func:`compute_fpfh`;
- :mod:`.registration`: :func:`register_fpfh_ransac` (sec. II.5.4 steps 1-5) and
  :func:`refine_icp` (eq. 18);
- :mod:`.cup_model`: model clouds (:func:`cup_model_points`, :func:`model_points_from_mesh`)
  in the cup frame (base centre, z up the axis);
- :mod:`.cup_pose`: :func:`estimate_cup_pose` (eq. 17) and :func:`locate_cup_rgbd`, the whole
  chain from a depth image.

Only :mod:`._open3d` imports Open3D, lazily, on the first call that needs it (registration,
filters, features); back-projection, cropping and the plane RANSAC are numpy.
"""

from __future__ import annotations

from .conversion import box_mask, crop_box, depth_to_points, read_points
from .cup_model import cup_model_points, model_points_from_mesh
from .cup_pose import CupPoseConfig, CupPoseResult, estimate_cup_pose, locate_cup_rgbd
from .features import (
    compute_fpfh,
    estimate_normals,
    radius_outlier_mask,
    voxel_downsample,
)
from .plane import PlaneFit, segment_plane
from .registration import (
    IcpSettings,
    RansacSettings,
    RegistrationResult,
    refine_icp,
    register_fpfh_ransac,
)

__all__ = [
    "CupPoseConfig",
    "CupPoseResult",
    "IcpSettings",
    "PlaneFit",
    "RansacSettings",
    "RegistrationResult",
    "box_mask",
    "compute_fpfh",
    "crop_box",
    "cup_model_points",
    "depth_to_points",
    "estimate_cup_pose",
    "estimate_normals",
    "locate_cup_rgbd",
    "model_points_from_mesh",
    "radius_outlier_mask",
    "read_points",
    "refine_icp",
    "register_fpfh_ransac",
    "segment_plane",
    "voxel_downsample",
]
