"""The lazy Open3D import and the array checks of the point-cloud modules.

This is the only module of vismanip that imports Open3D, on the first call that needs it
(registration, filters, features); back-projection, cropping and the plane RANSAC are numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import open3d


def _o3d() -> Any:
    import open3d as o3d  # the only Open3D import in vismanip

    return o3d


def _check_points(name: str, points: np.ndarray, min_n: int = 0) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: expected points of shape (N, 3), got {p.shape}")
    if len(p) < min_n:
        raise ValueError(f"{name}: expected at least {min_n} points, got {len(p)}")
    return p


def _cloud(points: np.ndarray, normals: np.ndarray | None = None) -> open3d.geometry.PointCloud:
    o3d = _o3d()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, dtype=float)))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=float))
    return pc
