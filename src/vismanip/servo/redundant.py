"""The redundant two-task servo that scans the click's epipolar line (Dune et al., papers/001,
Sec. II.B.1, eq. 5).

    tau_c = -lambda1 L1^+ e1 - lambda2 P L2^+ e2,    P = I - L1^+ L1              (eq. 5)

(the paper's ref. [3], Chaumette & Hutchinson's tutorial; Samson, Le Borgne, Espiau's task
function framework). ``tau_c`` is the eye-in-hand camera's twist ``(vx, vy, vz, wx, wy, wz)`` in
its optical frame ``cam`` (m/s, rad/s). ``P`` projects onto the null space of the primary task's
interaction matrix, so the secondary task cannot disturb the primary one: ``L1 P = 0``.

Primary task (the paper: "the epipolar line stays horizontal and centred in the embedded view").
``e1 = s - s*`` with ``s = (rho, theta)`` the epipolar line in camera 2's normalised coordinates
(:mod:`vismanip.features.line`: ``x cos(theta) + y sin(theta) = rho``, theta in [0, pi)). A
horizontal line through the principal point is ``s* = (0, pi/2)``. ``L1`` is the line's
interaction matrix (Espiau et al. 1992) for the 3-D line that the epipolar line images: the
click's ray from camera 1 (:func:`vismanip.camera.epipolar.click_ray_in_cam2`), whose Plücker
coordinates follow from calibration and kinematics (eq. 3) -- the depth of nothing is needed.
Only rank 2 of the six degrees of freedom are used. ``rotation_only`` estimates ``L1_hat`` with
its translational columns set to zero, so that the primary task turns the camera only (the
paper: "controls the orientation of the camera").

Secondary task (our design; the paper: "e2 handles the camera motion along this line").
Two motions leave the image of the ray unchanged (both lie in the kernel of the true L1):

- ``mode="translate"``: translating along the ray's direction ``u`` (a line slides onto itself):
  ``L2 = [u^T, 0, 0, 0]`` (1 x 6, ``|L2| = 1``): ``L2 tau`` is the camera's speed along the ray.
- ``mode="pan"``: rotating about the normal ``n = m / |m|`` of the interpretation plane (the plane
  through camera 2's centre and the ray maps to itself): ``L2 = [0, 0, 0, n^T]``: ``L2 tau`` is
  the pan rate, rad/s. It scans from one place (no reach needed), within the field of view.

Either way the secondary task is a *velocity* task: its error is held at ``e2 = -v_scan /
lambda2`` so that ``-lambda2 L2^+ e2 = v_scan L2^T`` (``L2^+ = L2^T`` for a unit row): the scan
goes on at ``v_scan`` toward increasing camera-1 depth until the caller stops it (depth voting
decides, :mod:`vismanip.vision.depth_voting`). The sign of ``L2`` is chosen so that a positive
``v_scan`` moves the part of the ray seen at the image centre away from camera 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera.epipolar import click_ray_in_cam2
from ..config import check_choice, check_nonnegative, check_positive
from ..features.line import line_interaction_from_plucker
from ..types import as_vector

__all__ = ["ScanCommand", "ScanGains", "epipolar_scan_twist", "null_space_projector", "redundant_twist"]

S_STAR = (0.0, np.pi / 2.0)  # horizontal through the principal point


def null_space_projector(L1: np.ndarray) -> np.ndarray:
    """``P = I - L1^+ L1`` (n, n), the projector onto the null space of ``L1`` (k, n)."""
    L1 = np.asarray(L1, dtype=float)
    if L1.ndim != 2:
        raise ValueError(f"L1: expected a (k, n) matrix, got shape {L1.shape}")
    return np.eye(L1.shape[1]) - np.linalg.pinv(L1) @ L1


def redundant_twist(L1, e1, L2, e2, lambda1: float, lambda2: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (5): ``tau = -lambda1 L1^+ e1 - lambda2 P L2^+ e2`` and ``P``.

    Parameters
    ----------
    L1 : (k1, n) primary interaction matrix; e1 : (k1,) primary error.
    L2 : (k2, n) secondary interaction matrix; e2 : (k2,) secondary error.
    lambda1, lambda2 : gains, 1/s (> 0, >= 0).

    Returns
    -------
    (tau (n,), P (n, n)).

    >>> L1 = np.array([[1.0, 0.0, 0.0]]); L2 = np.array([[1.0, 1.0, 0.0]])
    >>> tau, P = redundant_twist(L1, [0.5], L2, [-1.0], 2.0, 1.0)
    >>> np.round(tau, 3) + 0.0, float((L1 @ P).max())  # the secondary acts only on y
    (array([-1. ,  0.5,  0. ]), 0.0)
    """
    check_positive("lambda1", lambda1)
    check_nonnegative("lambda2", lambda2)
    L1, L2 = np.atleast_2d(np.asarray(L1, dtype=float)), np.atleast_2d(np.asarray(L2, dtype=float))
    e1 = as_vector("e1", e1, L1.shape[0])
    e2 = as_vector("e2", e2, L2.shape[0])
    if L2.shape[1] != L1.shape[1]:
        raise ValueError(f"L2: expected {L1.shape[1]} columns like L1, got shape {L2.shape}")
    P = null_space_projector(L1)
    tau = -lambda1 * np.linalg.pinv(L1) @ e1 - lambda2 * P @ np.linalg.pinv(L2) @ e2
    return tau, P


@dataclass(frozen=True)
class ScanGains:
    """Gains of the epipolar scan (eq. 5).

    Parameters
    ----------
    lambda1 : primary gain, 1/s (> 0): ``e1`` decreases as ``exp(-lambda1 t)``.
    lambda2 : secondary gain, 1/s (> 0).
    v_scan : scan speed along the line: m/s (``translate``) or rad/s (``pan``); 0 only centres.
    mode : ``"translate"`` or ``"pan"`` (module doc).
    rotation_only : the primary task turns the camera only (``L1_hat``'s translational columns
        zeroed).
    """

    lambda1: float = 1.0
    lambda2: float = 1.0
    v_scan: float = 0.05
    mode: str = "translate"
    rotation_only: bool = False

    def __post_init__(self) -> None:
        check_positive("ScanGains.lambda1", self.lambda1)
        check_positive("ScanGains.lambda2", self.lambda2)
        check_choice("ScanGains.mode", self.mode, ["translate", "pan"])


@dataclass(frozen=True)
class ScanCommand:
    """One step of the scan: the camera twist and the tasks.

    Attributes
    ----------
    v_cam : (6,) camera twist (vx, vy, vz, wx, wy, wz) in ``cam``, m/s and rad/s.
    s : (2,) the epipolar line (rho, theta); e1 : (2,) ``s - s*``.
    e2 : (1,) the secondary error ``-v_scan / lambda2``; scan_rate : ``L2 v_cam``.
    L1 : (2, 6) the primary interaction matrix used (``L1_hat``); L2 : (1, 6); P : (6, 6).
    """

    v_cam: np.ndarray
    s: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    scan_rate: float
    L1: np.ndarray
    L2: np.ndarray
    P: np.ndarray


def _scan_row(u: np.ndarray, m: np.ndarray, mode: str) -> np.ndarray:
    if mode == "translate":
        return np.concatenate([u, np.zeros(3)])  # u points away from camera 1: depth grows
    n = m / np.linalg.norm(m)
    # pan: the optical axis z turns as w x z; toward the ray's far end when (n x z) . u > 0
    if np.cross(n, [0.0, 0.0, 1.0]) @ u < 0:
        n = -n
    return np.concatenate([np.zeros(3), n])


def epipolar_scan_twist(T_c2_c1: np.ndarray, xy1, gains: ScanGains = ScanGains(), s_star=S_STAR) -> ScanCommand:
    """Eq. (5) for the epipolar scan (module doc): the eye-in-hand camera's twist.

    Parameters
    ----------
    T_c2_c1 : (4, 4) camera 1 (eye-to-hand) in camera 2 (eye-in-hand), m.
    xy1 : (2,) the click in camera 1, normalised coordinates.
    gains : :class:`ScanGains`.
    s_star : (2,) desired (rho, theta): horizontal and centred by default.

    Examples
    --------
    >>> from vismanip.spatial import make_T
    >>> T = make_T(t=[-0.2, 0.0, 0.0])  # camera 2 beside camera 1, the same orientation
    >>> cmd = epipolar_scan_twist(T, [0.1, 0.05])
    >>> np.round(cmd.e1, 4) + 0.0, bool(np.abs(cmd.L1 @ cmd.P).max() < 1e-12)
    (array([0.05, 0.  ]), True)
    """
    u, m = click_ray_in_cam2(T_c2_c1, xy1)
    s, L1 = line_interaction_from_plucker(u, m)
    e1 = s - as_vector("s_star", s_star, 2)
    if gains.rotation_only:
        L1 = L1.copy()
        L1[:, :3] = 0.0
    L2 = _scan_row(u, m, gains.mode)[None, :]
    e2 = np.array([-gains.v_scan / gains.lambda2])
    tau, P = redundant_twist(L1, e1, L2, e2, gains.lambda1, gains.lambda2)
    return ScanCommand(v_cam=tau, s=s, e1=e1, e2=e2, scan_rate=float(L2[0] @ tau), L1=L1, L2=L2, P=P)
