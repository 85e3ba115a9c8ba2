"""Observations of a flying ball for the trajectory estimators.

Two kinds (lecture 000, "3D Monocular Robotic Ball Catching", slide 15/54 "Interpolation of 2D
measurements along time"):

- :class:`RayObservations`: one optical ray per frame, from the camera centre ``c_k`` through the
  ball's centroid, with unit direction ``r_k``, both in the world frame (the camera pose comes
  from the arm's kinematics and ``T_ee_cam``). Optionally the camera orientation ``R_world_cam``
  of each frame (then the nonlinear fit minimises the lecture's normalised image-plane error in
  that camera, slide 17/54), the noise of the normalised image coordinates, and the ball's
  apparent angular radius with its noise (a depth cue when the ball's size is known).
- :class:`PointObservations`: 3-D positions (stereo triangulation, motion capture).

Units: times s, positions m, directions unit vectors; image-plane quantities in normalised
coordinates ``xy = (X/Z, Y/Z)`` (dimensionless, equal to rad near the optical axis); angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..camera.pinhole import PinholeCamera

__all__ = [
    "RayObservations",
    "PointObservations",
    "ray_plane_normals",
    "angular_radius_from_range",
    "range_from_angular_radius",
]


def _as_float(name: str, value, shape: tuple) -> np.ndarray:
    """Array of ``shape`` (-1 = any length, must match) with finite values, or a ValueError."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected an array of numbers, got {type(value).__name__}") from exc
    if arr.ndim != len(shape) or any(s != -1 and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    return arr


def _check_len(name: str, arr: np.ndarray, n: int) -> None:
    if arr.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows (one per time in t_s), got {arr.shape[0]}")


def _check_finite(name: str, arr: np.ndarray) -> None:
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ValueError(f"{name}: expected finite values, got {arr[bad]!r} at row {bad}")


def ray_plane_normals(directions: np.ndarray) -> np.ndarray:
    """Two orthonormal normals of the planes through each ray (slide 15/54).

    The lecture writes the two planes through ``c_k`` containing the ray as the ones parallel to
    the world z and y axes; any two independent planes containing the ray define the same line.
    We take the two unit normals orthogonal to ``r_k`` (and to each other), so that each plane
    equation's residual is a perpendicular distance in metres and no ray direction makes the
    pair degenerate (the lecture's pair degenerates for rays with ``r_x = 0``).

    Parameters
    ----------
    directions : (N, 3) unit ray directions, world.

    Returns
    -------
    (N, 2, 3) unit normals ``n1, n2`` with ``n1 . r = n2 . r = n1 . n2 = 0``, ``n1 x n2 = r``.
    """
    r = np.atleast_2d(np.asarray(directions, dtype=float))
    # helper axis: the world axis least aligned with the ray
    helper = np.zeros_like(r)
    helper[np.arange(len(r)), np.argmin(np.abs(r), axis=1)] = 1.0
    n1 = np.cross(helper, r)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(r, n1)
    return np.stack([n1, n2], axis=1)


def angular_radius_from_range(range_m: np.ndarray | float, ball_radius_m: float) -> np.ndarray:
    """Angular radius (rad) of a sphere of radius ``ball_radius_m`` seen from ``range_m`` (m)
    from its centre: ``alpha = asin(R / d)``."""
    d = np.asarray(range_m, dtype=float)
    if ball_radius_m <= 0:
        raise ValueError(f"ball_radius_m: expected > 0 m, got {ball_radius_m!r}")
    if np.any(d <= ball_radius_m):
        raise ValueError(f"range_m: expected ranges > ball_radius_m = {ball_radius_m} m, got min {d.min()!r}")
    return np.arcsin(ball_radius_m / d)


def range_from_angular_radius(alpha_rad: np.ndarray | float, ball_radius_m: float) -> np.ndarray:
    """Range (m) from the camera centre to the centre of a sphere of radius ``ball_radius_m``
    whose apparent angular radius is ``alpha_rad``: ``d = R / sin(alpha)``."""
    a = np.asarray(alpha_rad, dtype=float)
    return ball_radius_m / np.sin(a)


@dataclass(frozen=True)
class RayObservations:
    """Optical rays to the ball, world frame (slide 15/54).

    Parameters
    ----------
    t_s : (N,) capture times, s.
    origins : (N, 3) camera centres ``c_k``, world, m.
    directions : (N, 3) ray directions ``r_k``, world (normalised on construction).
    sigma_xy : (N,) or None. Standard deviation of each normalised image coordinate
        (pixel noise / focal length; ≈ rad). None: unknown, the fit weighs all rays alike and
        scales its covariance by the residual variance.
    R_world_cam : (N, 3, 3) or None. Camera orientation at each frame. When given, the
        nonlinear residual is the normalised image-plane error in that camera (slide 17/54);
        otherwise in a virtual camera looking along ``r_k`` (the same to first order).
    angular_radius_rad : (N,) or None. Apparent angular radius of the ball, rad; NaN where not
        measured. Used as a depth measurement when the fit knows the ball's radius.
    sigma_angular_radius_rad : (N,) or None. Its standard deviation, rad (required with
        ``angular_radius_rad``).
    """

    t_s: np.ndarray
    origins: np.ndarray
    directions: np.ndarray
    sigma_xy: np.ndarray | None = None
    R_world_cam: np.ndarray | None = None
    angular_radius_rad: np.ndarray | None = None
    sigma_angular_radius_rad: np.ndarray | None = None
    _n: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = _as_float("RayObservations.t_s", self.t_s, (-1,))
        n = len(t)
        _check_finite("RayObservations.t_s", t)
        c = _as_float("RayObservations.origins", self.origins, (-1, 3))
        _check_len("RayObservations.origins", c, n)
        _check_finite("RayObservations.origins", c)
        d = _as_float("RayObservations.directions", self.directions, (-1, 3))
        _check_len("RayObservations.directions", d, n)
        _check_finite("RayObservations.directions", d)
        norm = np.linalg.norm(d, axis=1)
        if np.any(norm < 1e-12):
            bad = int(np.argmin(norm))
            raise ValueError(f"RayObservations.directions: expected non-zero vectors, got {d[bad].tolist()} at row {bad}")
        d = d / norm[:, None]
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "origins", c)
        object.__setattr__(self, "directions", d)
        object.__setattr__(self, "_n", n)
        if self.sigma_xy is not None:
            s = np.broadcast_to(np.asarray(self.sigma_xy, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(s) & (s > 0)):
                raise ValueError(f"RayObservations.sigma_xy: expected finite values > 0, got min {s.min()!r}")
            object.__setattr__(self, "sigma_xy", s)
        if self.R_world_cam is not None:
            R = _as_float("RayObservations.R_world_cam", self.R_world_cam, (-1, 3, 3))
            _check_len("RayObservations.R_world_cam", R, n)
            err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() if n else 0.0
            if err > 1e-6:
                raise ValueError(f"RayObservations.R_world_cam: expected rotation matrices, got R^T R - I up to {err:.2e}")
            z_cam = np.einsum("nji,nj->ni", R, d)[:, 2]
            if np.any(z_cam <= 0):
                bad = int(np.argmin(z_cam))
                raise ValueError(f"RayObservations.R_world_cam: ray {bad} points behind its camera (z = {z_cam[bad]:.3f})")
            object.__setattr__(self, "R_world_cam", R)
        if self.angular_radius_rad is not None:
            a = _as_float("RayObservations.angular_radius_rad", self.angular_radius_rad, (-1,))
            _check_len("RayObservations.angular_radius_rad", a, n)
            ok = np.isnan(a) | ((a > 0) & (a < math.pi / 2))
            if not np.all(ok):
                bad = int(np.argmin(ok))
                raise ValueError(f"RayObservations.angular_radius_rad: expected values in (0, pi/2) rad or NaN, got {a[bad]!r} at row {bad}")
            if self.sigma_angular_radius_rad is None:
                raise ValueError("RayObservations.sigma_angular_radius_rad: required with angular_radius_rad, got None")
            sa = np.broadcast_to(np.asarray(self.sigma_angular_radius_rad, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(sa) & (sa > 0)):
                raise ValueError(f"RayObservations.sigma_angular_radius_rad: expected finite values > 0, got min {sa.min()!r}")
            object.__setattr__(self, "angular_radius_rad", a)
            object.__setattr__(self, "sigma_angular_radius_rad", sa)

    def __len__(self) -> int:
        return self._n

    @property
    def has_radius(self) -> bool:
        """True when at least one apparent radius is measured."""
        return self.angular_radius_rad is not None and bool(np.any(~np.isnan(self.angular_radius_rad)))

    def subset(self, index) -> RayObservations:
        """Observations selected by ``index`` (slice, boolean mask or integer array)."""

        def pick(a):
            return None if a is None else a[index]

        return RayObservations(
            t_s=self.t_s[index],
            origins=self.origins[index],
            directions=self.directions[index],
            sigma_xy=pick(self.sigma_xy),
            R_world_cam=pick(self.R_world_cam),
            angular_radius_rad=pick(self.angular_radius_rad),
            sigma_angular_radius_rad=pick(self.sigma_angular_radius_rad),
        )

    def measured_xy(self) -> np.ndarray:
        """(N, 2) measured normalised image coordinates ``s_k`` in the cameras of ``R_world_cam``
        (zeros for the virtual cameras along the rays)."""
        if self.R_world_cam is None:
            return np.zeros((self._n, 2))
        q = np.einsum("nji,nj->ni", self.R_world_cam, self.directions)
        return q[:, :2] / q[:, 2:3]

    @classmethod
    def from_pixels(
        cls,
        t_s: np.ndarray,
        uv: np.ndarray,
        camera: PinholeCamera,
        T_world_cam: np.ndarray,
        sigma_px: float | np.ndarray | None = None,
        radius_px: np.ndarray | None = None,
        sigma_radius_px: float | np.ndarray | None = None,
    ) -> RayObservations:
        """Rays from detected centroids.

        Parameters
        ----------
        t_s : (N,) capture times, s.
        uv : (N, 2) centroids, px.
        camera : intrinsics (distortion is removed).
        T_world_cam : (N, 4, 4) or (4, 4) optical-camera poses in the world at the capture times.
        sigma_px : scalar or (N,) centroid noise per axis, px; converted with the mean focal length.
        radius_px : (N,) apparent radius, px (NaN where not measured). A sphere of angular radius
            ``alpha`` on the optical axis images as a circle of radius ``f tan(alpha)``, so
            ``alpha = atan(radius_px / f)``.
        sigma_radius_px : scalar or (N,) noise of ``radius_px``, px.
        """
        t = np.asarray(t_s, dtype=float)
        uv = _as_float("uv", uv, (-1, 2))
        T = np.asarray(T_world_cam, dtype=float)
        if T.shape == (4, 4):
            T = np.broadcast_to(T, (len(uv), 4, 4))
        T = _as_float("T_world_cam", T, (-1, 4, 4))
        _check_len("uv", uv, len(t))
        _check_len("T_world_cam", T, len(t))
        d_cam = camera.backproject(uv) if len(uv) else np.zeros((0, 3))
        R = T[:, :3, :3]
        d_world = np.einsum("nij,nj->ni", R, d_cam)
        f = 0.5 * (camera.fx + camera.fy)
        sigma_xy = None if sigma_px is None else np.asarray(sigma_px, dtype=float) / f
        alpha = sigma_alpha = None
        if radius_px is not None:
            r = _as_float("radius_px", radius_px, (-1,))
            _check_len("radius_px", r, len(t))
            if sigma_radius_px is None:
                raise ValueError("sigma_radius_px: required with radius_px, got None")
            alpha = np.arctan(r / f)
            # d alpha / d r = cos^2(alpha) / f
            sigma_alpha = np.asarray(sigma_radius_px, dtype=float) * np.cos(np.nan_to_num(alpha)) ** 2 / f
        return cls(t, T[:, :3, 3].copy(), d_world, sigma_xy, R.copy(), alpha, sigma_alpha)


@dataclass(frozen=True)
class PointObservations:
    """3-D positions of the ball (stereo, motion capture), world frame.

    Parameters
    ----------
    t_s : (N,) times, s.
    points : (N, 3) positions, world, m.
    sigma_m : (N,) or None. Standard deviation of each coordinate, m. None: unknown (the
        covariance is scaled by the residual variance).
    """

    t_s: np.ndarray
    points: np.ndarray
    sigma_m: np.ndarray | None = None
    _n: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = _as_float("PointObservations.t_s", self.t_s, (-1,))
        _check_finite("PointObservations.t_s", t)
        p = _as_float("PointObservations.points", self.points, (-1, 3))
        _check_len("PointObservations.points", p, len(t))
        _check_finite("PointObservations.points", p)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "_n", len(t))
        if self.sigma_m is not None:
            s = np.broadcast_to(np.asarray(self.sigma_m, dtype=float), (len(t),)).copy()
            if not np.all(np.isfinite(s) & (s > 0)):
                raise ValueError(f"PointObservations.sigma_m: expected finite values > 0, got min {s.min()!r}")
            object.__setattr__(self, "sigma_m", s)

    def __len__(self) -> int:
        return self._n

    def subset(self, index) -> PointObservations:
        """Observations selected by ``index`` (slice, boolean mask or integer array)."""
        return PointObservations(
            t_s=self.t_s[index],
            points=self.points[index],
            sigma_m=None if self.sigma_m is None else self.sigma_m[index],
        )
