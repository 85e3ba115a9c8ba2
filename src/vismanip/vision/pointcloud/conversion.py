"""Depth image to point cloud (toss report papers/003, sec. II.5.3, eqs. 13-14) and the
workspace crop (sec. II.5.2). Points are rows, (N, 3), metres."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...camera.pinhole import PinholeCamera
from ._open3d import _check_points, _o3d

__all__ = ["box_mask", "crop_box", "depth_to_points", "read_points"]


def read_points(path: str | Path) -> np.ndarray:
    """The points of a point-cloud file (PCD, PLY, XYZ: what Open3D reads), (N, 3), in its units.

    Raises ValueError naming ``path`` when it is not a file or holds no points.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such point-cloud file")
    points = np.asarray(_o3d().io.read_point_cloud(str(p)).points, dtype=float)
    if len(points) == 0:
        raise ValueError(f"{p}: no points read (not a point-cloud format Open3D reads, or empty)")
    return points


# ---------------------------------------------------------------------------- eqs. 13-14
def depth_to_points(
    depth_m: np.ndarray,
    camera: PinholeCamera,
    *,
    stride: int = 1,
    min_depth_m: float = 0.0,
    max_depth_m: float = math.inf,
    return_pixels: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Point cloud of a depth image, report eqs. 13-14.

    eq. 13: ``z (u, v, 1)^T = K (x, y, z)^T``; K is invertible, so eq. 14:
    ``(x, y, z)^T = z K^-1 (u, v, 1)^T``. With lens distortion, ``K^-1`` is followed by the
    camera's undistortion (:meth:`PinholeCamera.uv_to_xy`); for an ideal camera it is exactly
    eq. 14.

    Parameters
    ----------
    depth_m : (H, W) depth along the optical axis (the Kinect's z, MuJoCo's linearised depth),
        m; 0, negative or NaN marks an invalid pixel and is dropped (sec. II.5.3: "remove the
        points where z = 0").
    camera : intrinsics of the depth image, of the same size.
    stride : use every ``stride``-th row and column (a cheap subsampling).
    min_depth_m, max_depth_m : keep ``min_depth_m < z <= max_depth_m``, m.
    return_pixels : also return the (N, 2) pixels ``(u, v)`` of the points.

    Returns
    -------
    points : (N, 3) in ``cam`` (optical frame), m; row-major pixel order.
    uv : (N, 2) pixels, only with ``return_pixels``.

    >>> cam = PinholeCamera(4, 3, 2.0, 2.0, 1.5, 1.0)
    >>> depth = np.full((3, 4), 2.0)
    >>> depth[0, 0] = np.nan
    >>> pts = depth_to_points(depth, cam)
    >>> pts.shape, pts[0].tolist()
    ((11, 3), [-0.5, -1.0, 2.0])
    """
    d = np.asarray(depth_m, dtype=float)
    if d.ndim != 2:
        raise ValueError(f"depth_m: expected a (H, W) depth image, got shape {d.shape}")
    if d.shape != (camera.height, camera.width):
        raise ValueError(f"depth_m: expected the camera's size {camera.height}x{camera.width} (HxW) px, "
                         f"got {d.shape[0]}x{d.shape[1]}")
    s = int(stride)
    if s < 1:
        raise ValueError(f"stride: expected an integer >= 1, got {stride!r}")
    vv, uu = np.mgrid[0 : d.shape[0] : s, 0 : d.shape[1] : s]
    z = d[::s, ::s]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > max(min_depth_m, 0.0)) & (z <= max_depth_m)
    uv = np.column_stack([uu[valid], vv[valid]]).astype(float)
    z = z[valid]
    if len(z) == 0:
        pts = np.zeros((0, 3))
    else:
        xy = camera.uv_to_xy(uv)  # K^-1 (u, v, 1), undistorted
        pts = np.column_stack([xy * z[:, None], z])  # eq. 14: z K^-1 (u, v, 1)
    return (pts, uv) if return_pixels else pts


# ---------------------------------------------------------------------------- crop
def box_mask(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True for points inside the axis-aligned box ``lo <= p <= hi`` (m, the points' frame).

    >>> box_mask(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 3.0]]), [-1, -1, 0], [1, 1, 2]).tolist()
    [True, False]
    """
    p = _check_points("points", points)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(lo > hi):
        raise ValueError(f"box: expected lo, hi of shape (3,) with lo <= hi (m), got {lo.tolist()} and {hi.tolist()}")
    return np.all((p >= lo) & (p <= hi), axis=1)


def crop_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Points (M, 3) inside the axis-aligned workspace box ``[lo, hi]`` (m), in their frame."""
    p = _check_points("points", points)
    return p[box_mask(p, lo, hi)]
