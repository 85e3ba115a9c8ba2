"""Two-view epipolar geometry of a click (Dune et al., papers/001, Sec. II.B.1, eq. 3).

Camera 1 is the fixed eye-to-hand camera (the wheelchair view the user clicks in), camera 2
the eye-in-hand camera. With their relative pose ``T_c2_c1`` (camera 1's frame in camera 2's:
``p_2 = R p_1 + t``) from calibration and forward kinematics, the essential matrix is

    2E1 = [t]_x R                                                          (eq. 3's 2E1)

and a point seen at normalised coordinates ``x_1 = (x, y, 1)`` in camera 1 is seen in camera 2
on the *epipolar line* ``l_2 = 2E1 x_1``: ``x_2^T 2E1 x_1 = 0`` (eq. 3). In pixels the
fundamental matrix ``F = K_2^-T E K_1^-1`` gives ``u_2^T F u_1 = 0`` (Hartley & Zisserman,
Sec. 9.6). The epipolar line is the image in camera 2 of the click's 3-D ray (its Plücker
coordinates: :func:`click_ray_in_cam2`), which is what the scanning servo
(:mod:`vismanip.servo.redundant`) keeps horizontal and centred.

Depth: points of the click's ray are ``p_1(Z_1) = Z_1 x_1`` (``Z_1`` the depth along camera 1's
optical axis, m, the convention of :meth:`PinholeCamera.backproject`). A point of camera 2's
image on the epipolar line fixes ``Z_1`` (:func:`depth_on_ray`); a match elsewhere is
triangulated (:func:`triangulate_midpoint`) and judged by its distance from the ray (the depth
vote of :mod:`vismanip.vision.depth_voting`).

Lines are ``(a, b, c)`` with ``a x + b y + c = 0`` scaled to ``a^2 + b^2 = 1`` (so ``a u + b v +
c`` is a signed distance in the line's units), or ``(rho, theta)`` with ``theta`` in [0, pi)
(:func:`vismanip.features.line.image_line_rho_theta`: a horizontal line has theta = pi/2).
"""

from __future__ import annotations

import numpy as np

from ..features.line import image_line_rho_theta
from ..spatial import skew
from ..types import as_vector

__all__ = [
    "click_ray_in_cam2",
    "depth_on_ray",
    "epipolar_line_px",
    "epipolar_line_rho_theta",
    "epipolar_line_xy",
    "epipole_xy",
    "essential_matrix",
    "fundamental_matrix",
    "point_on_ray",
    "triangulate_midpoint",
]


def _check_T(T, name="T_c2_c1") -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: expected a finite (4, 4) homogeneous transform, got shape {T.shape}")
    return T


def _check_pts(name, a) -> tuple[np.ndarray, bool]:
    a = np.asarray(a, dtype=float)
    single = a.ndim == 1
    a = np.atleast_2d(a)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name}: expected image points of shape (2,) or (N, 2), got {np.shape(a)}")
    return a, single


def essential_matrix(T_c2_c1: np.ndarray) -> np.ndarray:
    """``2E1 = [t]_x R`` (3, 3) of ``T_c2_c1 = [R t]`` (eq. 3): ``x_2^T E x_1 = 0``.

    >>> from vismanip.spatial import make_T
    >>> E = essential_matrix(make_T(t=[-0.1, 0.0, 0.0]))  # camera 2 is 10 cm right of camera 1
    >>> x1, x2 = np.array([0.1, 0.2, 1.0]), np.array([0.0, 0.2, 1.0])  # a point at Z = 1 m
    >>> float(x2 @ E @ x1)
    0.0
    """
    T = _check_T(T_c2_c1)
    t = T[:3, 3]
    if np.linalg.norm(t) < 1e-12:
        raise ValueError("T_c2_c1: the two optical centres coincide (t = 0): no epipolar geometry")
    return skew(t) @ T[:3, :3]


def fundamental_matrix(E: np.ndarray, K1: np.ndarray, K2: np.ndarray) -> np.ndarray:
    """``F = K_2^-T E K_1^-1`` (3, 3), scaled to unit Frobenius norm: ``u_2^T F u_1 = 0`` (px)."""
    E, K1, K2 = (np.asarray(a, dtype=float) for a in (E, K1, K2))
    for name, a in (("E", E), ("K1", K1), ("K2", K2)):
        if a.shape != (3, 3):
            raise ValueError(f"{name}: expected shape (3, 3), got {a.shape}")
    F = np.linalg.inv(K2).T @ E @ np.linalg.inv(K1)
    return F / np.linalg.norm(F)


def _normalise_lines(l: np.ndarray) -> np.ndarray:
    n = np.hypot(l[:, 0], l[:, 1])
    if np.any(n < 1e-15):
        raise ValueError("the point is the epipole: its epipolar line is undefined")
    return l / n[:, None]


def epipolar_line_xy(E: np.ndarray, xy1) -> np.ndarray:
    """Epipolar line(s) ``2E1 x_1`` in camera 2's normalised coordinates, (3,) or (N, 3),
    ``a^2 + b^2 = 1``, for camera 1 point(s) ``xy1`` (2,) or (N, 2)."""
    xy1, single = _check_pts("xy1", xy1)
    E = np.asarray(E, dtype=float)
    lines = _normalise_lines(np.column_stack([xy1, np.ones(len(xy1))]) @ E.T)
    return lines[0] if single else lines


def epipolar_line_px(F: np.ndarray, uv1) -> np.ndarray:
    """Epipolar line(s) ``F u_1`` in camera 2's pixels, (3,) or (N, 3), ``a^2 + b^2 = 1``
    (``a u + b v + c`` is then the distance in px), for camera 1 pixel(s) ``uv1``.

    >>> from vismanip.camera.pinhole import PinholeCamera
    >>> from vismanip.spatial import make_T
    >>> cam = PinholeCamera.from_fovy(640, 480, 60.0)
    >>> F = fundamental_matrix(essential_matrix(make_T(t=[-0.1, 0.0, 0.0])), cam.K, cam.K)
    >>> np.round(epipolar_line_px(F, [400.0, 300.0]), 3) + 0.0  # a pure x baseline: the row v = 300
    array([   0.,    1., -300.])
    """
    uv1, single = _check_pts("uv1", uv1)
    F = np.asarray(F, dtype=float)
    lines = _normalise_lines(np.column_stack([uv1, np.ones(len(uv1))]) @ F.T)
    return lines[0] if single else lines


def epipolar_line_rho_theta(E: np.ndarray, xy1) -> np.ndarray:
    """``(rho, theta)`` (2,) of the epipolar line of ``xy1`` (2,) in camera 2 (normalised
    coordinates; theta in [0, pi), pi/2 for a horizontal line)."""
    return image_line_rho_theta(epipolar_line_xy(E, as_vector("xy1", xy1, 2)))


def epipole_xy(T_c2_c1: np.ndarray) -> np.ndarray:
    """Camera 1's centre seen in camera 2, normalised (2,) (NaN when it is in camera 2's
    plane Z = 0): every epipolar line passes through it."""
    t = _check_T(T_c2_c1)[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(abs(t[2]) > 1e-12, t[:2] / t[2], np.nan)


def click_ray_in_cam2(T_c2_c1: np.ndarray, xy1) -> tuple[np.ndarray, np.ndarray]:
    """Plücker coordinates ``(u, m)`` in camera 2 of the click's 3-D ray (from camera 1's centre
    ``t`` along ``R x_1``): ``u`` unit, ``m = t x u``. Its image is the epipolar line; its
    interaction matrix is :func:`vismanip.features.line.line_interaction_from_plucker`."""
    T = _check_T(T_c2_c1)
    x1 = np.append(as_vector("xy1", xy1, 2), 1.0)
    u = T[:3, :3] @ x1
    u /= np.linalg.norm(u)
    return u, np.cross(T[:3, 3], u)


def point_on_ray(T_c2_c1: np.ndarray, xy1, Z1) -> np.ndarray:
    """The click ray's point(s) at camera 1 depth(s) ``Z1`` (m, scalar or (N,)) in camera 2,
    (3,) or (N, 3), m: ``R Z_1 x_1 + t``."""
    T = _check_T(T_c2_c1)
    x1 = np.append(as_vector("xy1", xy1, 2), 1.0)
    Z = np.asarray(Z1, dtype=float)
    p = np.outer(np.atleast_1d(Z), T[:3, :3] @ x1) + T[:3, 3]
    return p[0] if Z.ndim == 0 else p


def depth_on_ray(T_c2_c1: np.ndarray, xy1, xy2) -> np.ndarray:
    """Camera 1 depth ``Z_1`` (m) of the click ray's point seen at ``xy2`` in camera 2.

    From ``x_2 (Z_1 r_z + t_z) = Z_1 r_xy + t_xy`` with ``r = R x_1``: two equations in
    ``Z_1``, solved in least squares (exact when ``xy2`` is on the epipolar line).

    Parameters
    ----------
    xy1 : (2,) the click, camera 1 normalised.
    xy2 : (2,) or (N, 2) camera 2 normalised points.

    Returns
    -------
    Z_1 : float or (N,), m; NaN where camera 2 looks along the ray (no parallax).

    >>> from vismanip.spatial import make_T
    >>> T = make_T(t=[-0.1, 0.0, 0.0])
    >>> round(float(depth_on_ray(T, [0.1, 0.2], [0.05, 0.2])), 6)  # disparity 0.05 -> Z = 0.1 / 0.05
    2.0
    """
    T = _check_T(T_c2_c1)
    x1 = np.append(as_vector("xy1", xy1, 2), 1.0)
    xy2, single = _check_pts("xy2", xy2)
    r, t = T[:3, :3] @ x1, T[:3, 3]
    a = xy2 * r[2] - r[:2]  # (N, 2): Z_1 a = b
    b = t[:2] - xy2 * t[2]
    den = np.sum(a * a, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        Z = np.where(den > 1e-18, np.sum(a * b, axis=1) / den, np.nan)
    return Z[0] if single else Z


def triangulate_midpoint(T_c2_c1: np.ndarray, xy1, xy2) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint triangulation of correspondences (Hartley & Zisserman, Sec. 12.5's midpoint).

    Parameters
    ----------
    xy1, xy2 : (N, 2) normalised points in camera 1 and camera 2.

    Returns
    -------
    p1 : (N, 3) the midpoints of the two rays' common perpendicular, in camera 1, m (NaN for
        parallel rays).
    gap : (N,) the distance between the rays, m (0 for an exact correspondence).
    """
    T = _check_T(T_c2_c1)
    xy1, _ = _check_pts("xy1", xy1)
    xy2, _ = _check_pts("xy2", xy2)
    if len(xy1) != len(xy2):
        raise ValueError(f"xy1, xy2: expected the same number of points, got {len(xy1)} and {len(xy2)}")
    R, t = T[:3, :3], T[:3, 3]
    d1 = np.column_stack([xy1, np.ones(len(xy1))])
    d2 = np.column_stack([xy2, np.ones(len(xy2))]) @ R  # rows: R^T x_2, camera 2 rays in camera 1
    c2 = -R.T @ t  # camera 2's centre in camera 1
    # minimise |s d1 - (c2 + w d2)|: [d1.d1, -d1.d2; d1.d2, -d2.d2] [s, w] = [d1.c2, d2.c2]
    a, b, c = np.sum(d1 * d1, 1), np.sum(d1 * d2, 1), np.sum(d2 * d2, 1)
    e, f = d1 @ c2, d2 @ c2
    den = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-15 * a * c, (c * e - b * f) / den, np.nan)
        w = np.where(den > 1e-15 * a * c, (b * e - a * f) / den, np.nan)
    q1, q2 = s[:, None] * d1, c2 + w[:, None] * d2
    return 0.5 * (q1 + q2), np.linalg.norm(q1 - q2, axis=1)
