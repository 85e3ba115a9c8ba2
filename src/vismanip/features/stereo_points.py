"""The stereo image-feature vector of the two-camera catcher and its "true" Jacobian.

Reference: Deguchi, Sakurai, Ushida (papers/002), Sec. II-B-1, eqs. 1-3, and Sec. III, Case 1.
The feature vector (eq. 1, :func:`stereo_feature_vector`) holds the pixel coordinates of the
arm's head (catching cup) and wrist markers in the left image and only their horizontal
coordinates in the right image; ``J = du/dtheta`` (6 x 7, eq. 3) is what the servo law of
eq. 6 needs (:func:`stereo_feature_jacobian` gives Case 1's "true" one; Case 2 estimates it,
:mod:`vismanip.servo.jacobian_estimation`); the targets ``u_d`` are the nearest points of the
ball's image trajectories (:func:`stereo_targets`).

Frames: ``T_world_cam`` is each camera's optical frame (x right, y down, z forward) in the
world; points in the world, m; pixels px; Jacobians px/rad. Rectification is not needed:
nothing here assumes rows are epipolar lines exactly.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..robot.kinematics import link_frames
from ..robot.spec import RobotSpec
from ..types import as_vector

__all__ = [
    "FEATURE_NAMES",
    "stereo_feature_vector",
    "split_feature_vector",
    "projection_jacobian",
    "project_stereo_features",
    "stereo_feature_jacobian",
    "retained_coordinates_conditioning",
    "CurveLike",
    "stereo_targets",
    "link_point_jacobian",
]

#: Names of the six entries of u (eq. 1), in order.
FEATURE_NAMES = ("u_head_L", "v_head_L", "u_wrist_L", "v_wrist_L", "u_head_R", "u_wrist_R")


def _uv(name: str, x: np.ndarray) -> np.ndarray:
    """A pixel (2,), px; NaN allowed (a lost marker)."""
    return as_vector(name, x, 2, finite=False)


def _T(name: str, T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name}: expected a pose (4, 4), got shape {T.shape}")
    return T


def _p3(name: str, p: np.ndarray) -> np.ndarray:
    """A point (3,), m (not checked for finiteness: NaN propagates, as a lost point should)."""
    return as_vector(name, p, 3, finite=False)


def stereo_feature_vector(
    uv_head_L: np.ndarray, uv_wrist_L: np.ndarray, uv_head_R: np.ndarray, uv_wrist_R: np.ndarray
) -> np.ndarray:
    """The feature vector u of eq. 1 from the four detected markers::

        u = [u_hL, v_hL, u_wL, v_wL, u_hR, u_wR]^T

    "considering the epipolar constraints, we only employ u_hR and u_wR of the right camera
    image". Once a point is seen at (u_L, v_L) in the left image, its right image lies on the
    epipolar line ``l_R = F x_L``; if that line is not vertical, u_R fixes the position along it
    and v_R adds nothing. The three kept numbers determine the 3-D point, so the six features
    describe the head and wrist positions, and J has the rank of the 3-D map
    ``theta -> (p_head, p_wrist)``. The paper sets rank J = 6 (eq. 5). That needs a head-wrist
    distance that the joints can change: with both markers on one rigid body, or the wrist
    marker at the Panda's wrist centre (on the axes of joints 5 and 6, with the head on axis
    7), rank J = 5 everywhere. With the wrist marker on the forearm (link 4) J is rank 6 but
    poorly conditioned (sigma_6 / sigma_1 ~ 1e-3 at the poses tested in
    tests/features/test_stereo_points.py): the sixth direction is reached only through the
    wrist joints, so eq. 6's eps matters, and the six targets are in general met only in the
    least-squares sense.

    Parameters
    ----------
    uv_head_L, uv_wrist_L : (2,) head and wrist marker in the left image, px.
    uv_head_R, uv_wrist_R : (2,) the same in the right image, px (their v is dropped).

    Returns
    -------
    u : (6,) ``[u_hL, v_hL, u_wL, v_wL, u_hR, u_wR]``, px (NaN entries stay NaN: a lost marker).

    Examples
    --------
    >>> stereo_feature_vector([320, 240], [300, 260], [330, 241], [310, 262])
    array([320., 240., 300., 260., 330., 310.])
    """
    hL, wL = _uv("uv_head_L", uv_head_L), _uv("uv_wrist_L", uv_wrist_L)
    hR, wR = _uv("uv_head_R", uv_head_R), _uv("uv_wrist_R", uv_wrist_R)
    return np.array([hL[0], hL[1], wL[0], wL[1], hR[0], wR[0]])


def split_feature_vector(u: np.ndarray) -> dict[str, np.ndarray | float]:
    """Inverse of :func:`stereo_feature_vector`: ``{"head_L": (2,), "wrist_L": (2,),
    "u_head_R": float, "u_wrist_R": float}`` (px)."""
    u = np.asarray(u, dtype=float).ravel()
    if u.shape != (6,):
        raise ValueError(f"split_feature_vector: expected u of shape (6,), got {u.shape}")
    return {"head_L": u[0:2].copy(), "wrist_L": u[2:4].copy(), "u_head_R": float(u[4]), "u_wrist_R": float(u[5])}


def projection_jacobian(camera: PinholeCamera, p_cam: np.ndarray) -> np.ndarray:
    """Jacobian (2, 3) of the pixel ``uv`` of a point with respect to its position in ``cam``.

    Without distortion: ``[[fx/Z, 0, -fx X/Z^2], [0, fy/Z, -fy Y/Z^2]]``; with the
    Brown-Conrady model of :class:`PinholeCamera` the distortion's Jacobian
    ``d xy_d / d xy`` is chained in.

    Parameters
    ----------
    camera : intrinsics.
    p_cam : (3,) point in the optical frame, m (Z > 0).

    Returns
    -------
    (2, 3) px/m; NaN when Z <= 0.

    Examples
    --------
    >>> cam = PinholeCamera(fx=400.0, fy=400.0, cx=320.0, cy=240.0, width=640, height=480)
    >>> projection_jacobian(cam, [0.1, -0.2, 2.0])
    array([[200.,   0., -10.],
           [  0., 200.,  20.]])
    """
    X, Y, Z = _p3("p_cam", p_cam)
    if not Z > 0:
        return np.full((2, 3), np.nan)
    x, y = X / Z, Y / Z
    dxy_dp = np.array([[1.0 / Z, 0.0, -x / Z], [0.0, 1.0 / Z, -y / Z]])
    if camera.has_distortion:
        k1, k2, p1, p2, k3 = camera.dist
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2**2 + k3 * r2**3
        dradial_dr2 = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r2**2
        drx, dry = dradial_dr2 * 2.0 * x, dradial_dr2 * 2.0 * y
        D = np.array(
            [
                [radial + x * drx + 2.0 * p1 * y + 6.0 * p2 * x, x * dry + 2.0 * p1 * x + 2.0 * p2 * y],
                [y * drx + 2.0 * p1 * x + 2.0 * p2 * y, radial + y * dry + 6.0 * p1 * y + 2.0 * p2 * x],
            ]
        )
        dxy_dp = D @ dxy_dp
    return np.diag([camera.fx, camera.fy]) @ dxy_dp


def link_point_jacobian(spec: RobotSpec, q: np.ndarray, link: int, p_link: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and positional Jacobian of a marker point fixed to one link of the arm.

    Parameters
    ----------
    spec : the arm.
    q : (n,) joint positions, rad.
    link : 0-based link index (the frame ``link_frames(spec, q)[link]``, i.e. the body moved
        by joint ``link``; the lab's body ``link{link + 1}``).
    p_link : (3,) the point in that link's frame, m.

    Returns
    -------
    p_base : (3,) the point in the base frame, m.
    J_base : (3, n) ``d p_base / d q``, m/rad; columns of joints after ``link`` are zero
        (``z_j x (p - o_j)`` for revolute joints, ``z_j`` for prismatic ones).
    """
    q = np.asarray(q, dtype=float).ravel()
    if q.shape != (spec.n,):
        raise ValueError(f"link_point_jacobian: expected q of shape ({spec.n},), got {q.shape}")
    if not (isinstance(link, (int, np.integer)) and 0 <= link < spec.n):
        raise ValueError(f"link_point_jacobian: expected a link index in [0, {spec.n - 1}], got {link!r}")
    p_link = _p3("p_link", p_link)
    frames = link_frames(spec, q)
    T = frames[link]
    p = T[:3, :3] @ p_link + T[:3, 3]
    J = np.zeros((3, spec.n))
    for j in range(link + 1):
        joint = spec.joints[j]
        z = frames[j][:3, :3] @ joint.axis
        J[:, j] = np.cross(z, p - frames[j][:3, 3]) if joint.kind == "revolute" else z
    return p, J


def _world_to_cam(T_world_cam: np.ndarray, p_world: np.ndarray) -> np.ndarray:
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    return R.T @ (p_world - t)


def project_stereo_features(
    p_head_world: np.ndarray,
    p_wrist_world: np.ndarray,
    T_world_camL: np.ndarray,
    camera_L: PinholeCamera,
    T_world_camR: np.ndarray,
    camera_R: PinholeCamera,
) -> np.ndarray:
    """u of eq. 1 (the function f of eq. 2) from the head and wrist positions in the world.

    Parameters
    ----------
    p_head_world, p_wrist_world : (3,) marker positions in the world, m.
    T_world_camL, T_world_camR : (4, 4) optical-frame poses of the left and right cameras.
    camera_L, camera_R : their intrinsics.

    Returns
    -------
    u : (6,) px (NaN for a point behind a camera).
    """
    ph, pw = _p3("p_head_world", p_head_world), _p3("p_wrist_world", p_wrist_world)
    TL, TR = _T("T_world_camL", T_world_camL), _T("T_world_camR", T_world_camR)
    hL = camera_L.project(_world_to_cam(TL, ph))
    wL = camera_L.project(_world_to_cam(TL, pw))
    hR = camera_R.project(_world_to_cam(TR, ph))
    wR = camera_R.project(_world_to_cam(TR, pw))
    return stereo_feature_vector(hL, wL, hR, wR)


def _point_uv_jacobian(T_world_cam: np.ndarray, camera: PinholeCamera, p_world: np.ndarray, J_world: np.ndarray) -> np.ndarray:
    """(2, n): the chain rule for a marker point p(theta) in the world::

        d uv / d theta = (d uv / d p_cam) R_cam_world (d p_world / d theta)

    with ``d p_world / d theta`` the positional rows of the marker's geometric Jacobian
    (expressed in the world) and ``d uv / d p_cam`` the pinhole projection's Jacobian
    (including lens distortion when the camera model has it, :func:`projection_jacobian`)."""
    R_cam_world = T_world_cam[:3, :3].T
    return projection_jacobian(camera, _world_to_cam(T_world_cam, p_world)) @ R_cam_world @ J_world


def stereo_feature_jacobian(
    p_head_world: np.ndarray,
    J_head_world: np.ndarray,
    p_wrist_world: np.ndarray,
    J_wrist_world: np.ndarray,
    T_world_camL: np.ndarray,
    camera_L: PinholeCamera,
    T_world_camR: np.ndarray,
    camera_R: PinholeCamera,
) -> np.ndarray:
    """The "true" image Jacobian ``J = du/dtheta`` of Case 1 (Sec. III; eq. 3), from the
    arm's geometry and the cameras' poses and intrinsics by the chain rule (``_point_uv_jacobian``).

    Parameters
    ----------
    p_head_world, p_wrist_world : (3,) marker positions in the world, m.
    J_head_world, J_wrist_world : (3, n) positional Jacobians ``d p_world / d theta`` of the
        two markers, expressed in the world, m/rad (the first three rows of a geometric
        Jacobian, rotated by ``R_world_base`` if it was computed in the arm's base frame).
    T_world_camL, T_world_camR : (4, 4) optical-frame camera poses.
    camera_L, camera_R : intrinsics.

    Returns
    -------
    J : (6, n) px/rad, rows in the order of eq. 1 (NaN rows for a point behind a camera).
    """
    ph, pw = _p3("p_head_world", p_head_world), _p3("p_wrist_world", p_wrist_world)
    Jh, Jw = np.asarray(J_head_world, dtype=float), np.asarray(J_wrist_world, dtype=float)
    if Jh.ndim != 2 or Jh.shape[0] != 3 or Jw.shape != Jh.shape:
        raise ValueError(
            f"stereo_feature_jacobian: expected J_head_world and J_wrist_world of equal shape (3, n), got {Jh.shape} and {Jw.shape}"
        )
    TL, TR = _T("T_world_camL", T_world_camL), _T("T_world_camR", T_world_camR)
    hL = _point_uv_jacobian(TL, camera_L, ph, Jh)
    wL = _point_uv_jacobian(TL, camera_L, pw, Jw)
    hR = _point_uv_jacobian(TR, camera_R, ph, Jh)
    wR = _point_uv_jacobian(TR, camera_R, pw, Jw)
    return np.vstack([hL, wL, hR[:1], wR[:1]])


def retained_coordinates_conditioning(
    p_world: np.ndarray,
    T_world_camL: np.ndarray,
    camera_L: PinholeCamera,
    T_world_camR: np.ndarray,
    camera_R: PinholeCamera,
) -> np.ndarray:
    """Singular values (3,) of ``d(u_L, v_L, u_R)/dp_world`` at a point, px/m, largest first.

    The three coordinates eq. 1 keeps for a point locate it in 3-D (so dropping v_R loses
    nothing) iff the smallest singular value is well above zero; it goes to zero where the
    right-image epipolar line through the point turns vertical (then only v_R would move as
    the point slides along the left camera's ray).

    What the lab must give for eq. 1 to hold (the paper's cameras are "right and left back"
    and it explicitly makes no parallel-stereo arrangement, Sec. III-A): a baseline between
    the cameras with a clear component along the image u axes (cameras to the left and right,
    not above each other) and cameras not rolled far about their optical axes, so that
    right-image epipolar lines through the work space are far from vertical; both cameras see
    the ball's path, the head and the wrist markers. This function measures the first at a
    point: a small singular value means the kept coordinates no longer locate the point and
    v_R would have been needed.
    """
    p = _p3("p_world", p_world)
    TL, TR = _T("T_world_camL", T_world_camL), _T("T_world_camR", T_world_camR)
    I = np.eye(3)
    A = np.vstack([_point_uv_jacobian(TL, camera_L, p, I), _point_uv_jacobian(TR, camera_R, p, I)[:1]])
    return np.linalg.svd(A, compute_uv=False)


class CurveLike(Protocol):
    """Anything with ``nearest_point(uv) -> (2,)`` (e.g. an estimated image trajectory)."""

    def nearest_point(self, uv: np.ndarray) -> np.ndarray: ...


def stereo_targets(curve_L: CurveLike, curve_R: CurveLike, u: np.ndarray, v_head_R: float, v_wrist_R: float) -> np.ndarray:
    """Desired features u_d (6,) of Sec. II-A / II-D: for the head and the wrist, in each
    image, the nearest point of that image's estimated ball trajectory.

    Parameters
    ----------
    curve_L, curve_R : the estimated ball trajectories in the left and right images.
    u : (6,) current features (eq. 1), px.
    v_head_R, v_wrist_R : the right-image v of the head and wrist, px: the nearest point is
        taken from the full 2-D position, then only its u enters u_d.

    Returns
    -------
    u_d : (6,) px, the order of eq. 1.
    """
    u = np.asarray(u, dtype=float).ravel()
    if u.shape != (6,):
        raise ValueError(f"stereo_targets: expected u of shape (6,), got {u.shape}")
    dhL = np.asarray(curve_L.nearest_point(u[0:2]), dtype=float)
    dwL = np.asarray(curve_L.nearest_point(u[2:4]), dtype=float)
    dhR = np.asarray(curve_R.nearest_point(np.array([u[4], v_head_R])), dtype=float)
    dwR = np.asarray(curve_R.nearest_point(np.array([u[5], v_wrist_R])), dtype=float)
    return np.array([dhL[0], dhL[1], dwL[0], dwL[1], dhR[0], dwR[0]])
