"""The pose of a known set of coplanar points (markers) from their pixels: OpenCV's IPPE.

Collins & Bartoli's IPPE (``cv2.SOLVEPNP_IPPE``) gives the two poses of a plane that explain
its points' projections; a plane seen at a distance has two nearly equal solutions (its tilt
can flip), and the one whose face is turned toward the camera (the points' plane normal ``+z``
of the object frame against the viewing ray) is kept, as a marker's printed face is.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera.pinhole import PinholeCamera
from ..spatial import make_T

__all__ = ["PointsPose", "coplanar_points_pose"]


@dataclass(frozen=True)
class PointsPose:
    """``T_cam_obj`` (4, 4) the object's pose in the optical frame (m) and the RMS
    reprojection error of its points, px."""

    T_cam_obj: np.ndarray
    reprojection_error_px: float


def coplanar_points_pose(uv: np.ndarray, points_obj: np.ndarray, camera: PinholeCamera,
                         normal_hint: np.ndarray | None = None, ambiguity_ratio: float = 3.0) -> PointsPose:
    """The pose of an object from ``N >= 4`` of its points lying in one plane (module doc).

    With ``normal_hint`` (3,) (the direction the plane's normal ``+z`` is known to point, in the
    camera frame: e.g. "up" from an IMU for markers lying level), of the IPPE solutions facing
    the camera whose reprojection errors are within ``ambiguity_ratio`` of the best, the one
    whose normal is nearest the hint is kept; otherwise the lowest error.

    Parameters
    ----------
    uv : (N, 2) pixels of the points, in the order of ``points_obj``.
    points_obj : (N, 3) the points in the object frame, m, all at the same z (the plane
        ``z = const``, normal ``+z`` facing the viewer).
    camera : intrinsics (distortion included).

    Examples
    --------
    >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
    >>> P = np.array([[-0.05, -0.07, 0.0], [0.05, -0.07, 0.0], [0.04, 0.07, 0.0], [-0.04, 0.07, 0.0]])
    >>> T = make_T(np.diag([1.0, -1.0, -1.0]), [0.02, -0.01, 0.8])  # face (+z) toward the camera
    >>> uv = cam.project(P @ T[:3, :3].T + T[:3, 3])
    >>> pose = coplanar_points_pose(uv, P, cam)
    >>> bool(np.allclose(pose.T_cam_obj, T, atol=1e-6)), pose.reprojection_error_px < 1e-6
    (True, True)
    """
    uv = np.asarray(uv, dtype=float)
    P = np.asarray(points_obj, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 4:
        raise ValueError(f"points_obj: expected (N, 3) with N >= 4, got shape {P.shape}")
    if uv.shape != (len(P), 2):
        raise ValueError(f"uv: expected shape ({len(P)}, 2) like points_obj, got {uv.shape}")
    if np.ptp(P[:, 2]) > 1e-9:
        raise ValueError("points_obj: expected coplanar points at one z (the plane z = const)")
    K, dist = camera.K, np.asarray(camera.dist, dtype=float)
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(P, uv.reshape(-1, 1, 2), K, dist, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error as e:  # degenerate pixels (collinear, coincident)
        raise ValueError(f"uv: IPPE found no pose for these pixels ({e.err})") from e
    if n < 1:
        raise ValueError("uv: IPPE found no pose for these pixels")
    cands = []
    for r, t in zip(rvecs[:n], tvecs[:n], strict=True):
        R = cv2.Rodrigues(r)[0]
        t = np.ravel(t)
        proj, _ = cv2.projectPoints(P, r, t, K, dist)
        err = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2, axis=1))))
        facing = float(R[:, 2] @ t) < 0.0  # the plane's normal points back toward the camera
        cands.append((not facing, err, make_T(R, t)))
    cands.sort(key=lambda c: (c[0], c[1]))
    best = cands[0]
    if normal_hint is not None:
        hint = np.asarray(normal_hint, dtype=float)
        close = [c for c in cands if c[0] == best[0] and c[1] <= ambiguity_ratio * max(best[1], 1e-3)]
        best = max(close, key=lambda c: float(c[2][:3, 2] @ hint))
    return PointsPose(T_cam_obj=best[2], reprojection_error_px=best[1])
