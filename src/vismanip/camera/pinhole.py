"""Pinhole camera model with optional Brown-Conrady distortion.

Pixel convention: ``u`` grows to the right, ``v`` downward, and integer pixel coordinates are
pixel *centres* (pixel (0, 0) covers [-0.5, 0.5]^2). MuJoCo's renderer puts the principal point
at ((W-1)/2, (H-1)/2) in this convention, with ``fx = fy = (H/2) / tan(fovy/2)``;
:meth:`PinholeCamera.from_fovy` follows it so that rendered images and the model agree (a
test renders a sphere and checks its centroid against :meth:`project`).

Coordinates: points in the optical frame ``cam`` (x right, y down, z forward), metres;
normalised image coordinates ``xy = (X/Z, Y/Z)``; pixels ``uv``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import check_positive
from ..errors import ConfigError

__all__ = ["PinholeCamera"]


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of a pinhole camera.

    Parameters
    ----------
    width, height : image size, px.
    fx, fy : focal lengths, px.
    cx, cy : principal point, px (pixel-centre convention, see module doc).
    dist : distortion (k1, k2, p1, p2, k3) in OpenCV's order; zeros for an ideal lens.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v <= 0:
                raise ConfigError(f"PinholeCamera.{name}: expected a positive integer (px), got {v!r}")
        for name in ("fx", "fy"):
            check_positive(f"PinholeCamera.{name}", getattr(self, name))
        if len(self.dist) != 5:
            raise ConfigError(f"PinholeCamera.dist: expected 5 coefficients (k1, k2, p1, p2, k3), got {self.dist!r}")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> PinholeCamera:
        """Camera with MuJoCo's intrinsics for a vertical field of view ``fovy_deg``:
        ``fx = fy = (H/2) / tan(fovy/2)``, principal point at the image centre ((W-1)/2, (H-1)/2).

        >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
        >>> round(cam.fx, 3), cam.cx, cam.cy
        (415.692, 319.5, 239.5)
        >>> round(cam.fovy_deg, 6)
        60.0
        """
        if not 0.0 < fovy_deg < 180.0:
            raise ConfigError(f"fovy_deg: expected a value in (0, 180) degrees, got {fovy_deg!r}")
        f = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(int(width), int(height), f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int, dist=(0.0, 0.0, 0.0, 0.0, 0.0)) -> PinholeCamera:
        """Camera from a 3x3 intrinsic matrix ``K`` (px)."""
        K = np.asarray(K, dtype=float)
        if K.shape != (3, 3):
            raise ValueError(f"K: expected shape (3, 3), got {K.shape}")
        d = tuple(float(x) for x in np.ravel(dist)) + (0.0,) * max(0, 5 - np.size(dist))
        return cls(int(width), int(height), K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[:5])

    # ------------------------------------------------------------------ properties
    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3), px."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view, degrees."""
        return math.degrees(2.0 * math.atan(self.height / 2.0 / self.fy))

    @property
    def has_distortion(self) -> bool:
        return any(c != 0.0 for c in self.dist)

    # ------------------------------------------------------------------ distortion
    def distort_xy(self, xy: np.ndarray) -> np.ndarray:
        """Apply the lens distortion (Brown-Conrady: radial k1, k2, k3 and tangential p1, p2, as
        OpenCV) to normalised coordinates (N, 2) -> (N, 2).

        >>> from vismanip.camera.kinect import kinect_thesis_camera
        >>> cam = kinect_thesis_camera(with_distortion=True)
        >>> np.round(cam.distort_xy([[0.2, -0.1], [-0.3, 0.25]]), 5)
        array([[ 0.2003 , -0.10021],
               [-0.3012 ,  0.25076]])
        """
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if not self.has_distortion:
            return xy.copy()
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.column_stack([xd, yd])

    def undistort_xy(self, xy_d: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Invert :meth:`distort_xy` by fixed-point iteration (as OpenCV's undistortPoints).

        >>> from vismanip.camera.kinect import kinect_thesis_camera
        >>> cam = kinect_thesis_camera(with_distortion=True)
        >>> xy = np.array([[0.2, -0.1], [-0.3, 0.25]])
        >>> bool(np.abs(cam.undistort_xy(cam.distort_xy(xy)) - xy).max() < 1e-12)
        True
        """
        xy_d = np.atleast_2d(np.asarray(xy_d, dtype=float))
        if not self.has_distortion:
            return xy_d.copy()
        k1, k2, p1, p2, k3 = self.dist
        xy = xy_d.copy()
        for _ in range(iterations):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            xy = np.column_stack([(xy_d[:, 0] - dx) / radial, (xy_d[:, 1] - dy) / radial])
        return xy

    # ------------------------------------------------------------------ projection
    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """Project points in the optical frame to pixels.

        Parameters
        ----------
        p_cam : (N, 3) or (3,) points in ``cam``, m.

        Returns
        -------
        uv : (N, 2) or (2,) pixels; NaN for points with Z <= 0 (behind the camera).

        Examples
        --------
        ``u = fx X / Z + cx``, ``v = fy Y / Z + cy`` (no distortion here):

        >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
        >>> np.round(cam.project([0.1, -0.05, 2.0]), 3)
        array([340.285, 229.108])
        >>> cam.project([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
        array([[319.5, 239.5],
               [  nan,   nan]])
        """
        p = np.asarray(p_cam, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[1] != 3:
            raise ValueError(f"project: expected points of shape (N, 3), got {p.shape}")
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[:, :2] / z[:, None]
        xy[z <= 0] = np.nan
        uv = self.xy_to_uv(xy)
        return uv[0] if single else uv

    def xy_to_uv(self, xy: np.ndarray) -> np.ndarray:
        """Normalised (undistorted) coordinates (N, 2) to pixels (N, 2), applying distortion."""
        xy_d = self.distort_xy(xy)
        return np.column_stack([self.fx * xy_d[:, 0] + self.cx, self.fy * xy_d[:, 1] + self.cy])

    def uv_to_xy(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) or (2,) to normalised undistorted coordinates ``(X/Z, Y/Z)``; the
        inverse of :meth:`xy_to_uv`.

        >>> from vismanip.camera.kinect import kinect_thesis_camera
        >>> cam = kinect_thesis_camera(with_distortion=True)
        >>> np.round(cam.uv_to_xy(cam.xy_to_uv(np.array([[0.2, -0.1], [-0.3, 0.25]]))), 6)
        array([[ 0.2 , -0.1 ],
               [-0.3 ,  0.25]])
        """
        uv = np.asarray(uv, dtype=float)
        single = uv.ndim == 1
        uv = np.atleast_2d(uv)
        if uv.shape[1] != 2:
            raise ValueError(f"uv_to_xy: expected pixels of shape (N, 2), got {uv.shape}")
        xy_d = np.column_stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy])
        xy = self.undistort_xy(xy_d)
        return xy[0] if single else xy

    def backproject(self, uv: np.ndarray, depth_m: np.ndarray | float | None = None) -> np.ndarray:
        """Pixels to rays or points in ``cam``.

        Parameters
        ----------
        uv : (N, 2) or (2,) pixels.
        depth_m : Z (along the optical axis, m), scalar or (N,). When None, unit-length ray
            directions are returned instead of points.

        Returns
        -------
        (N, 3) or (3,): points (m) when ``depth_m`` is given, else unit directions.

        Examples
        --------
        The inverse of :meth:`project` at the point's depth:

        >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
        >>> uv = cam.project([0.1, -0.05, 2.0])
        >>> np.round(cam.backproject(uv, depth_m=2.0), 6)
        array([ 0.1 , -0.05,  2.  ])
        >>> np.round(cam.backproject(uv), 4)
        array([ 0.0499, -0.025 ,  0.9984])
        """
        uv = np.asarray(uv, dtype=float)
        single = uv.ndim == 1
        xy = np.atleast_2d(self.uv_to_xy(uv))
        rays = np.column_stack([xy, np.ones(len(xy))])
        if depth_m is None:
            out = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        else:
            out = rays * np.reshape(np.asarray(depth_m, dtype=float), (-1, 1))
        return out[0] if single else out

    def in_image(self, uv: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """Boolean mask (N,) of pixels inside the image (at least ``margin_px`` from the border);
        False for NaN. Pixel (0, 0) covers [-0.5, 0.5]^2.

        >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
        >>> cam.in_image([[0.0, 0.0], [639.4, 479.4], [640.0, 10.0], [np.nan, 1.0]])
        array([ True,  True, False, False])
        """
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= -0.5 + margin_px)
                & (uv[:, 0] <= self.width - 0.5 - margin_px)
                & (uv[:, 1] >= -0.5 + margin_px)
                & (uv[:, 1] <= self.height - 0.5 - margin_px)
            )

    def scaled(self, factor: float) -> PinholeCamera:
        """The same camera at ``factor`` times the resolution (e.g. 0.5 for half size); the
        principal point scales about the image corner (-0.5, -0.5) of the pixel-centre convention.

        >>> half = PinholeCamera.from_fovy(640, 480, 60.0).scaled(0.5)
        >>> half.width, half.height, round(half.fx, 3), half.cx, half.cy
        (320, 240, 207.846, 159.5, 119.5)
        """
        w, h = round(self.width * factor), round(self.height * factor)
        return PinholeCamera(
            width=w, height=h, fx=self.fx * factor, fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5, cy=(self.cy + 0.5) * factor - 0.5, dist=self.dist,
        )
