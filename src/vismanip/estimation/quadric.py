"""An ellipsoid from its conics in several views (paper 001, Dune et al., Sec. III-B.3, eqs. 7-8).

Eq. (7) writes the object as the quadric ``X^T Gamma X = 0`` (``X`` homogeneous world points);
eq. (8) finds the quadric whose projected conics ``C_hat_j`` best fit the measured conics
``C_j`` of all views by robust Levenberg-Marquardt. This module implements it for an
*ellipsoid* (the paper's object frame of Fig. 12 is the ellipsoid's frame):

Parameters (9): ``theta = (centre (3) m, log semi-axes (3), rotation vector of R_world_quadric
(3) rad)``; the log keeps the semi-axes positive, the rotation vector is the minimal rotation.

Projection. The dual quadric ``Q* = T diag(a^2, b^2, c^2, -1) T^T`` (``T = [[R, c], [0, 1]]``,
``Q* ~ Gamma^-1``) projects to the dual conic ``C* = P Q* P^T`` with ``P = K [R | t]`` of
``T_cam_world`` (Hartley & Zisserman, eq. 8.5). Scaled so that ``C*[2, 2] = -1``, the dual conic
of an ellipse gives its centre and shape matrix *linearly*: ``x0 = -C*[:2, 2]``,
``S = C*[:2, :2] + x0 x0^T = R2 diag(a^2, b^2) R2^T`` (px^2, see
:func:`vismanip.estimation.conic_fit.dual_conic`).

Residual (eq. 8, with the scale of the 6 conic parameters fixed). The paper sums squared
differences of the 6 conic parameters divided by ``sigma_ij``. Raw conic entries in pixels
are hopelessly unbalanced (u^2 ~ 1e5 against 1), so we use the 5 parameters of the dual conic
with ``C*[2, 2] = -1`` fixed, put in pixel units: the centre difference ``x0_hat - x0`` (px)
and the shape difference ``(S_hat - S) / (2 rho)`` (``rho`` the measured mean semi-axis, px;
``d(a^2) = 2 a da``, so this is a semi-axis difference in px), with the off-diagonal entry
weighted sqrt(2) (the Frobenius norm of ``S_hat - S``). All residuals are then pixels, divided
by ``sigma_px`` (the ``sigma_ij`` of eq. 8). The same normalisation is used in multi-view
quadric localisation from detections (Rubino, Crocco, Del Bue, PAMI 2018).

Robustness. The paper's "robust Levenberg-Marquardt" [23] is not specified; we run
iteratively reweighted least squares with Huber weights per *view* (a bad contour spoils one
view's conic, not one parameter) around ``scipy.optimize.least_squares(method="lm")`` (MINPACK's
LM, which is the paper's algorithm; ``loss="huber"`` needs ``method="trf"``, which is not LM).
The scale is ``sigma_px`` (``robust_scale="fixed"``, the default) or the larger of it and
1.4826 x the median view error (``"mad"``).

Prior. A weak Gaussian prior on theta around the initial estimate (residual rows
``(theta - theta_0) / sigma_prior``) keeps one or two views solvable (one view cannot tell depth
from size) and the rotation of a near-spheroid defined; with 3+ views it is negligible.

Covariance: ``s^2 (J^T W J)^-1`` with ``J`` the whitened Jacobian (prior rows included) and
``s^2`` the reduced chi-square of the view residuals (1 with fewer than 3 views). The Jacobian
is central finite differences, computed in one batched evaluation (not analytic).

Initialisation: the rays through the measured ellipse centres are triangulated for the centre
(one view: the depth at which a sphere of ``size_guess_m`` has the measured size); the size is
the mean of ``rho_j Z_j / f``; with 3+ views the linear dual-quadric estimate (Cross &
Zisserman 1998, the scales of the views as unknowns, normalised coordinates) is a second start,
and the fit with the lower cost wins.

Frames: ``world``; cameras by ``T_world_cam`` (optical frame); ``K`` in px.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ..config import check_positive
from .conic_fit import _check_conic, dual_conic

__all__ = [
    "N_PARAMS",
    "ConicView",
    "Ellipsoid",
    "GraspAxes",
    "QuadricFit",
    "QuadricFitConfig",
    "fit_ellipsoid",
    "grasp_axes",
    "project_dual_quadric",
    "project_ellipsoid",
    "projection_matrix",
    "view_residual_jacobian",
]

N_PARAMS = 9
_RES_PER_VIEW = 5


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid in the world: ``centre`` (3,) m, ``semi_axes`` (3,) m (> 0) along the columns
    of ``R_world_quadric`` (3, 3)."""

    centre: np.ndarray
    semi_axes: np.ndarray
    R_world_quadric: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        c = np.asarray(self.centre, dtype=float)
        a = np.asarray(self.semi_axes, dtype=float)
        R = np.asarray(self.R_world_quadric, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"Ellipsoid.centre: expected a finite (3,) point, m, got {np.shape(self.centre)}")
        if a.shape != (3,) or not np.all(a > 0) or not np.all(np.isfinite(a)):
            raise ValueError(f"Ellipsoid.semi_axes: expected three finite values > 0 m, got {np.asarray(self.semi_axes).tolist()}")
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError("Ellipsoid.R_world_quadric: expected a (3, 3) rotation matrix")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "semi_axes", a)
        object.__setattr__(self, "R_world_quadric", R)

    @classmethod
    def from_params(cls, theta) -> Ellipsoid:
        """Ellipsoid of ``theta = (centre, log semi-axes, rotation vector)`` (9,)."""
        t = np.asarray(theta, dtype=float).reshape(N_PARAMS)
        return cls(t[:3], np.exp(t[3:6]), Rotation.from_rotvec(t[6:9]).as_matrix())

    def params(self) -> np.ndarray:
        """``theta`` (9,): centre (m), log semi-axes, rotation vector (rad)."""
        return np.concatenate([self.centre, np.log(self.semi_axes), Rotation.from_matrix(self.R_world_quadric).as_rotvec()])

    def dual_quadric(self) -> np.ndarray:
        """``Q* = T diag(a^2, b^2, c^2, -1) T^T`` (4, 4), ``T = [[R, c], [0, 1]]`` (dual of eq. 7)."""
        return _dual_quadrics(self.params()[None])[0]

    def quadric(self) -> np.ndarray:
        """The point quadric ``Gamma`` (4, 4) of eq. 7: ``X^T Gamma X = 0`` on the surface, < 0 inside."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_world_quadric, self.centre
        Ti = np.linalg.inv(T)
        return Ti.T @ np.diag(np.r_[1.0 / self.semi_axes**2, -1.0]) @ Ti

    def axis(self, which: str) -> np.ndarray:
        """Unit world direction (3,) of the ``"minor"``, ``"middle"`` or ``"major"`` axis."""
        order = np.argsort(self.semi_axes)
        idx = {"minor": order[0], "middle": order[1], "major": order[2]}
        if which not in idx:
            raise ValueError(f"which: expected 'minor', 'middle' or 'major', got {which!r}")
        return self.R_world_quadric[:, idx[which]].copy()


@dataclass(frozen=True)
class ConicView:
    """One view of eq. 8: the measured conic ``C`` (3, 3) px of the object's edge points, the
    intrinsics ``K`` (3, 3) px and the camera pose ``T_world_cam`` (4, 4)."""

    C: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "C", _check_conic(self.C, "ConicView.C"))
        K = np.asarray(self.K, dtype=float)
        T = np.asarray(self.T_world_cam, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ValueError(f"ConicView.K: expected a finite (3, 3) intrinsic matrix, got shape {np.shape(self.K)}")
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"ConicView.T_world_cam: expected a finite (4, 4) transform, got shape {np.shape(self.T_world_cam)}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "T_world_cam", T)


@dataclass(frozen=True)
class QuadricFitConfig:
    """Settings of :func:`fit_ellipsoid`.

    Attributes
    ----------
    sigma_px : sigma_ij of eq. 8, px (floor of the robust scale).
    huber_k : Huber threshold of a view's RMS residual, in units of the scale.
    irls_iterations : most reweighting rounds.
    size_guess_m : mean semi-axis assumed for the depth of a single view, m.
    prior_sigma_centre_m, prior_sigma_log_axes, prior_sigma_rotation_rad : the weak prior.
    max_nfev : most residual evaluations of one LM run.
    robust_scale : ``"fixed"``: the Huber scale is ``sigma_px``; ``"mad"``: the larger of
        ``sigma_px`` and 1.4826 x the median view error (which an outlier inflates through the
        first, unweighted round: a 25 px outlier among 6 views kept a weight of 0.8).
    """

    sigma_px: float = 1.0
    huber_k: float = 2.0
    irls_iterations: int = 6
    size_guess_m: float = 0.05
    prior_sigma_centre_m: float = 0.2
    prior_sigma_log_axes: float = 1.0
    prior_sigma_rotation_rad: float = np.pi
    max_nfev: int = 400
    robust_scale: str = "fixed"

    def __post_init__(self) -> None:
        if self.robust_scale not in ("fixed", "mad"):
            raise ValueError(f"QuadricFitConfig.robust_scale: expected 'fixed' or 'mad', got {self.robust_scale!r}")
        for name in ("sigma_px", "huber_k", "size_guess_m", "prior_sigma_centre_m", "prior_sigma_log_axes",
                     "prior_sigma_rotation_rad"):
            check_positive(f"QuadricFitConfig.{name}", getattr(self, name))
        for name in ("irls_iterations", "max_nfev"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"QuadricFitConfig.{name}: expected an integer >= 1, got {getattr(self, name)!r}")

    def prior_sigmas(self) -> np.ndarray:
        """(9,) prior standard deviations of theta."""
        return np.repeat([self.prior_sigma_centre_m, self.prior_sigma_log_axes, self.prior_sigma_rotation_rad], 3)


@dataclass(frozen=True)
class QuadricFit:
    """Result of :func:`fit_ellipsoid` (Sec. III-B.3, eq. 8).

    Attributes
    ----------
    success, reason : outcome ("" on a converged success; a note when LM stopped at ``max_nfev``).
    ellipsoid : the estimate (None on failure); ``centre`` (3,) m, ``semi_axes`` (3,) m and
        ``R_world_quadric`` (3, 3) repeat its fields.
    params : theta (9,). covariance : (9, 9) of theta (m, log, rad).
    information : (9, 9) ``J^T W J`` of the whitened residuals, prior included (no ``s^2``).
    sigma2 : ``s^2``, the reduced chi-square of the view residuals (1 below 3 views).
    scale_px : robust scale of the last IRLS round, px. weights : (n_views,) Huber weights.
    cost : 0.5 * sum of squared weighted residuals (prior included). rms_px : RMS view residual.
    n_views, iterations (LM evaluations, all rounds and starts), time_s (wall clock, s).
    """

    success: bool
    reason: str
    ellipsoid: Ellipsoid | None
    params: np.ndarray
    covariance: np.ndarray
    information: np.ndarray
    sigma2: float
    scale_px: float
    weights: np.ndarray
    cost: float
    rms_px: float
    n_views: int
    iterations: int
    time_s: float

    @property
    def centre(self) -> np.ndarray:
        return self.ellipsoid.centre if self.ellipsoid is not None else np.full(3, np.nan)

    @property
    def semi_axes(self) -> np.ndarray:
        return self.ellipsoid.semi_axes if self.ellipsoid is not None else np.full(3, np.nan)

    @property
    def R_world_quadric(self) -> np.ndarray:
        return self.ellipsoid.R_world_quadric if self.ellipsoid is not None else np.full((3, 3), np.nan)


# ---------------------------------------------------------------------------- projection
def projection_matrix(K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """``P = K [R | t]`` (3, 4) of ``T_cam_world = T_world_cam^-1``: world points to pixels."""
    K = np.asarray(K, dtype=float)
    T = np.asarray(T_world_cam, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected shape (3, 3), got {K.shape}")
    if T.shape != (4, 4):
        raise ValueError(f"T_world_cam: expected shape (4, 4), got {T.shape}")
    R_cw = T[:3, :3].T
    return K @ np.column_stack([R_cw, -R_cw @ T[:3, 3]])


def _dual_quadrics(thetas: np.ndarray) -> np.ndarray:
    """(B, 4, 4) dual quadrics of (B, 9) parameter vectors."""
    thetas = np.atleast_2d(thetas)
    R = Rotation.from_rotvec(thetas[:, 6:9]).as_matrix()
    a2 = np.exp(2.0 * thetas[:, 3:6])
    c = thetas[:, :3]
    Q = np.empty((len(thetas), 4, 4))
    Q[:, :3, :3] = np.einsum("bij,bj,bkj->bik", R, a2, R) - c[:, :, None] * c[:, None, :]
    Q[:, :3, 3] = Q[:, 3, :3] = -c
    Q[:, 3, 3] = -1.0
    return Q


def project_dual_quadric(Q_star: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Dual conic ``C* = P Q* P^T`` (Hartley & Zisserman eq. 8.5) scaled to ``C*[2, 2] = -1``.

    Parameters
    ----------
    Q_star : (4, 4) or (B, 4, 4) dual quadrics (world). P : (3, 4) or (N, 3, 4) cameras.

    Returns
    -------
    (3, 3), (N, 3, 3) or (B, N, 3, 3) dual conics, px. Where the quadric is not entirely in
    front of (or behind) a camera, ``C*[2, 2]`` before scaling is >= 0 and the result is not an
    ellipse's dual.
    """
    Q = np.asarray(Q_star, dtype=float)
    Pm = np.asarray(P, dtype=float)
    if Q.shape[-2:] != (4, 4) or Q.ndim not in (2, 3):
        raise ValueError(f"Q_star: expected shape (4, 4) or (B, 4, 4), got {Q.shape}")
    if Pm.shape[-2:] != (3, 4) or Pm.ndim not in (2, 3):
        raise ValueError(f"P: expected shape (3, 4) or (N, 3, 4), got {Pm.shape}")
    D = np.einsum("nij,bjk,nlk->bnil", Pm.reshape(-1, 3, 4), Q.reshape(-1, 4, 4), Pm.reshape(-1, 3, 4))
    d33 = D[..., 2:3, 2:3]
    D = D / -np.where(np.abs(d33) > 1e-300, d33, -1e-300)
    if Pm.ndim == 2:
        D = D[:, 0]
    return D[0] if Q.ndim == 2 else D


def project_ellipsoid(ellipsoid: Ellipsoid, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """The point conic ``C`` (3, 3) px (unit Frobenius norm, ``trace(C[:2, :2]) > 0``) of the
    ellipsoid's silhouette in the camera ``K``, ``T_world_cam``: the inverse of the projected
    dual quadric (Sec. III-B.3: quadrics project to conics).

    Examples
    --------
    A sphere of radius 0.1 m 1 m in front of a camera with f = 500 px: a circle of radius
    ``f r / sqrt(d^2 - r^2)`` = 50.25 px around the principal point.

    >>> from vismanip.estimation.conic_fit import conic_to_ellipse
    >>> K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    >>> C = project_ellipsoid(Ellipsoid([0, 0, 1.0], [0.1, 0.1, 0.1]), K, np.eye(4))
    >>> centre, ab, _ = conic_to_ellipse(C)
    >>> centre.round(3), ab.round(3)
    (array([320., 240.]), array([50.252, 50.252]))
    """
    from .conic_fit import normalize_conic

    D = project_dual_quadric(ellipsoid.dual_quadric(), projection_matrix(K, T_world_cam))
    return normalize_conic(np.linalg.inv(D))


# ---------------------------------------------------------------------------- residuals (eq. 8)
@dataclass(frozen=True)
class _Views:
    """Measured views as arrays: cameras ``P`` (N, 3, 4), ellipse centres ``x0`` (N, 2) px,
    shape matrices ``S`` (N, 2, 2) px^2, mean semi-axes ``rho`` (N,) px, ``K`` (N, 3, 3),
    ``T`` (N, 4, 4) = T_world_cam."""

    P: np.ndarray
    x0: np.ndarray
    S: np.ndarray
    rho: np.ndarray
    K: np.ndarray
    T: np.ndarray


def _centre_shape(D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (..., 2) px and shape matrix (..., 2, 2) px^2 of dual conics with D[2, 2] = -1."""
    x0 = -D[..., :2, 2]
    return x0, D[..., :2, :2] + x0[..., :, None] * x0[..., None, :]


def _prepare(views) -> _Views:
    views = list(views)
    if not views:
        raise ValueError("views: expected at least one ConicView, got none")
    for j, v in enumerate(views):
        if not isinstance(v, ConicView):
            raise TypeError(f"views[{j}]: expected a ConicView, got {type(v).__name__}")
    D = np.array([dual_conic(v.C) for v in views])
    x0, S = _centre_shape(D)
    tr = np.trace(S, axis1=1, axis2=2)
    if np.any(np.linalg.det(S) <= 0) or np.any(tr <= 0):
        bad = np.flatnonzero((np.linalg.det(S) <= 0) | (tr <= 0)).tolist()
        raise ValueError(f"views: expected the conic of each view to be a real ellipse, views {bad} are not")
    P = np.array([projection_matrix(v.K, v.T_world_cam) for v in views])
    return _Views(P, x0, S, np.sqrt(tr / 2.0), np.array([v.K for v in views]), np.array([v.T_world_cam for v in views]))


def _residuals(thetas: np.ndarray, P: np.ndarray, x0: np.ndarray, S: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """View residuals of eq. 8 (B, N, 5), px: centre difference (2) and the shape difference
    ``(S_hat - S) / (2 rho)`` as (d00, sqrt(2) d01, d11) (module doc)."""
    D = project_dual_quadric(_dual_quadrics(thetas), P)
    xh, Sh = _centre_shape(D)
    dS = (Sh - S) / (2.0 * rho[:, None, None])
    return np.concatenate([xh - x0, dS[..., 0, 0, None], np.sqrt(2.0) * dS[..., 0, 1, None], dS[..., 1, 1, None]], axis=-1)


def _fd_jacobian(theta: np.ndarray, P, x0, S, rho, h: float = 1e-6) -> np.ndarray:
    """Central finite-difference Jacobian (N*5, 9) of the view residuals, one batched call."""
    steps = np.vstack([np.eye(N_PARAMS), -np.eye(N_PARAMS)]) * h
    r = _residuals(theta[None] + steps, P, x0, S, rho).reshape(2 * N_PARAMS, -1)
    return ((r[:N_PARAMS] - r[N_PARAMS:]) / (2.0 * h)).T


def view_residual_jacobian(theta, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Jacobian (M, 5, 9) (px per unit of theta) of the eq. 8 residuals of views that would be
    taken from cameras ``T_world_cam`` (4, 4) or (M, 4, 4) with intrinsics ``K``, at the
    ellipsoid ``theta`` (9,): the information a new view would bring (Sec. III-B.4). The
    "measured" conic is the predicted one (residual 0); its size sets ``rho``."""
    theta = np.asarray(theta, dtype=float).reshape(N_PARAMS)
    T = np.asarray(T_world_cam, dtype=float).reshape(-1, 4, 4)
    P = np.array([projection_matrix(K, Tm) for Tm in T])
    x0, S = _centre_shape(project_dual_quadric(_dual_quadrics(theta[None])[0], P))
    rho = np.sqrt(np.abs(np.trace(S, axis1=1, axis2=2)) / 2.0)
    return _fd_jacobian(theta, P, x0, S, rho).reshape(len(T), _RES_PER_VIEW, N_PARAMS)


# ---------------------------------------------------------------------------- initialisation
def _rays(v: _Views) -> tuple[np.ndarray, np.ndarray]:
    """Camera centres (N, 3) and unit world directions (N, 3) of the rays through the ellipse centres."""
    xh = np.column_stack([v.x0, np.ones(len(v.x0))])
    d = np.einsum("nij,nj->ni", v.T[:, :3, :3], np.linalg.solve(v.K, xh[:, :, None])[:, :, 0])
    return v.T[:, :3, 3], d / np.linalg.norm(d, axis=1, keepdims=True)


def _initial_sphere(v: _Views, cfg: QuadricFitConfig) -> np.ndarray:
    """theta of the start sphere: centre from the triangulated rays (one view, or nearly
    parallel rays: the depth of a sphere of ``size_guess_m``), radius from the conic sizes."""
    o, d = _rays(v)
    f = 0.5 * (v.K[:, 0, 0] + v.K[:, 1, 1])
    p = None
    if len(o) >= 2:
        A = np.einsum("nij->ij", np.eye(3)[None] - d[:, :, None] * d[:, None, :])
        b = np.einsum("nij,nj->i", np.eye(3)[None] - d[:, :, None] * d[:, None, :], o)
        if np.linalg.cond(A) < 1e4:
            p = np.linalg.solve(A, b)
            if np.any(np.einsum("ni,ni->n", p - o, d) <= 0):
                p = None
    if p is None:  # rho = f r / sqrt(dist^2 - r^2)  ->  dist = r sqrt(f^2 + rho^2) / rho
        dist = cfg.size_guess_m * np.sqrt(f[0] ** 2 + v.rho[0] ** 2) / v.rho[0]
        p = o[0] + dist * d[0]
    dist = np.linalg.norm(p - o, axis=1)
    r = float(np.mean(v.rho * dist / np.sqrt(f**2 + v.rho**2)))
    return np.concatenate([p, np.full(3, np.log(r)), np.zeros(3)])


_IU = np.triu_indices(4)
_IU3 = np.triu_indices(3)


def _linear_start(v: _Views, theta_sphere: np.ndarray) -> np.ndarray | None:
    """theta of the linear dual-quadric estimate (Cross & Zisserman 1998): ``s_j C*_j = P_j Q*
    P_j^T`` for the 10 entries of Q* and the N scales, by SVD in normalised coordinates (world:
    the start sphere's centre and radius; each image: its ellipse's centre and size). None when
    the estimate is not an ellipsoid."""
    c0, r0 = theta_sphere[:3], float(np.exp(theta_sphere[3]))
    Tw = np.eye(4)
    Tw[:3, :3] *= r0
    Tw[:3, 3] = c0
    n = len(v.P)
    rows = np.zeros((6 * n, 10 + n))
    for j in range(n):
        H = np.array([[1 / v.rho[j], 0, -v.x0[j, 0] / v.rho[j]], [0, 1 / v.rho[j], -v.x0[j, 1] / v.rho[j]], [0, 0, 1]])
        Pn = H @ v.P[j] @ Tw
        Dn = H @ np.block([[v.S[j] - np.outer(v.x0[j], v.x0[j]), -v.x0[j][:, None]], [-v.x0[j][None], -np.ones((1, 1))]]) @ H.T
        G = np.einsum("ac,bd->abcd", Pn, Pn)
        G = G + np.swapaxes(G, 2, 3) * (1 - np.eye(4))[None, None]  # symmetric Q: fold (c, d) and (d, c)
        rows[6 * j:6 * j + 6, :10] = G[_IU3[0], _IU3[1]][:, _IU[0], _IU[1]]
        rows[6 * j:6 * j + 6, 10 + j] = -Dn[_IU3]
    q = np.linalg.svd(rows)[2][-1]
    Qn = np.zeros((4, 4))
    Qn[_IU] = q[:10]
    Qn = Qn + np.triu(Qn, 1).T
    Q = Tw @ Qn @ Tw.T
    if abs(Q[3, 3]) < 1e-12 * np.linalg.norm(Q):
        return None
    Q = -Q / Q[3, 3]
    c = -Q[:3, 3]
    w, V = np.linalg.eigh(Q[:3, :3] + np.outer(c, c))
    if np.any(w <= 0) or np.linalg.norm(c - c0) > 3 * r0:
        return None
    if np.linalg.det(V) < 0:
        V[:, 0] *= -1
    return np.concatenate([c, 0.5 * np.log(w), Rotation.from_matrix(V).as_rotvec()])


# ---------------------------------------------------------------------------- robust LM (eq. 8)
def _view_errors(theta: np.ndarray, v: _Views) -> np.ndarray:
    """RMS residual of each view (N,), px."""
    r = _residuals(theta[None], v.P, v.x0, v.S, v.rho)[0]
    return np.sqrt(np.mean(r**2, axis=1))


def _robust_cost(e: np.ndarray, cfg: QuadricFitConfig) -> float:
    """Huber cost of the view errors at the fixed scale ``sigma_px`` (to compare two starts)."""
    k = cfg.huber_k
    z = e / cfg.sigma_px
    return float(np.sum(np.where(z <= k, 0.5 * z**2, k * z - 0.5 * k**2)))


def _lm(theta0: np.ndarray, v: _Views, cfg: QuadricFitConfig, w: np.ndarray, scale: float):
    """One weighted LM run (MINPACK, ``method="lm"``) with the prior rows around ``theta0``."""
    sw = np.repeat(np.sqrt(w), _RES_PER_VIEW) / scale
    ps = 1.0 / cfg.prior_sigmas()

    def fun(t):
        r = _residuals(t[None], v.P, v.x0, v.S, v.rho)[0].ravel()
        return np.concatenate([sw * r, ps * (t - theta0)])

    def jac(t):
        return np.vstack([sw[:, None] * _fd_jacobian(t, v.P, v.x0, v.S, v.rho), np.diag(ps)])

    return least_squares(fun, theta0, jac=jac, method="lm", max_nfev=cfg.max_nfev, x_scale="jac"), jac


def _irls(theta0: np.ndarray, v: _Views, cfg: QuadricFitConfig) -> dict:
    """Huber IRLS around LM (module doc): per-view weights ``min(1, k s / e_j)`` with the scale
    ``s`` of ``cfg.robust_scale``."""
    n = len(v.P)
    w, scale, nfev = np.ones(n), cfg.sigma_px, 0
    theta = theta0
    for _ in range(cfg.irls_iterations):
        sol, jac = _lm(theta0, v, cfg, w, scale)
        theta, nfev, status = sol.x, nfev + sol.nfev, sol.status
        e = _view_errors(theta, v)
        scale_new = max(cfg.sigma_px, 1.4826 * float(np.median(e))) if cfg.robust_scale == "mad" else cfg.sigma_px
        w_new = np.minimum(1.0, cfg.huber_k * scale_new / np.maximum(e, 1e-300))
        done = np.max(np.abs(w_new - w)) < 1e-3 and abs(scale_new - scale) < 1e-3 * scale
        if done:
            break
        w, scale = w_new, scale_new
    return {"theta": theta, "w": w, "scale": scale, "nfev": nfev, "status": status, "cost": float(sol.cost),
            "J": jac(theta), "e": e, "robust": _robust_cost(e, cfg)}


def _failed(reason: str, n: int, t0: float, nfev: int = 0) -> QuadricFit:
    nan9 = np.full((N_PARAMS, N_PARAMS), np.nan)
    return QuadricFit(False, reason, None, np.full(N_PARAMS, np.nan), nan9, nan9, float("nan"), float("nan"),
                      np.full(n, np.nan), float("nan"), float("nan"), n, nfev, time.perf_counter() - t0)


def fit_ellipsoid(views, config: QuadricFitConfig | None = None) -> QuadricFit:
    """The ellipsoid whose projected conics best fit the measured conics of all views
    (Sec. III-B.3, eqs. 7-8): robust Levenberg-Marquardt (Huber IRLS around MINPACK's LM) from
    the triangulated sphere and, with 3+ views, the linear dual-quadric estimate; the parameter
    covariance ``s^2 (J^T W J)^-1`` (see the module doc).

    Parameters
    ----------
    views : sequence of :class:`ConicView` (measured conic px, K px, T_world_cam).
    config : :class:`QuadricFitConfig` (defaults when None).

    Returns
    -------
    QuadricFit (``success``, ``reason``, ``ellipsoid``, ``covariance`` (9, 9), ...).

    Examples
    --------
    Three views of an ellipsoid, conics exact: the fit recovers it.

    >>> from vismanip.spatial import look_at_R, make_T
    >>> K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    >>> truth = Ellipsoid([0.0, 0.0, 0.1], [0.08, 0.05, 0.03])
    >>> eyes = [[0.5, 0, 0.3], [0, 0.5, 0.3], [-0.35, -0.35, 0.3]]
    >>> views = [ConicView(project_ellipsoid(truth, K, make_T(look_at_R(e, truth.centre), e)), K,
    ...                    make_T(look_at_R(e, truth.centre), e)) for e in eyes]
    >>> fit = fit_ellipsoid(views)
    >>> fit.success, np.sort(fit.semi_axes).round(4).tolist(), (fit.centre.round(4) + 0.0).tolist()
    (True, [0.03, 0.05, 0.08], [0.0, 0.0, 0.1])
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else QuadricFitConfig()
    v = _prepare(views)
    n = len(v.P)
    starts = [_initial_sphere(v, cfg)]
    if n >= 3:
        lin = _linear_start(v, starts[0])
        if lin is not None:
            starts.append(lin)
    runs = [_irls(s, v, cfg) for s in starts]
    nfev = sum(r["nfev"] for r in runs)
    best = min(runs, key=lambda r: r["robust"])
    if best["status"] < 0 or not np.all(np.isfinite(best["theta"])):
        return _failed(f"Levenberg-Marquardt failed (status {best['status']})", n, t0, nfev)
    # status 0: max_nfev reached (seen with one view, whose depth-size valley LM crawls along):
    # the estimate is kept and the reason says so
    note = "" if best["status"] > 0 else f"stopped after max_nfev = {cfg.max_nfev} evaluations"
    theta = best["theta"]
    D = np.einsum("nij,jk,nlk->nil", v.P, _dual_quadrics(theta[None])[0], v.P)
    if np.any(D[:, 2, 2] >= 0):
        return _failed("the estimated ellipsoid is not entirely in front of every camera", n, t0, nfev)
    J = best["J"]
    info = J.T @ J
    dof = _RES_PER_VIEW * n - N_PARAMS
    rss = float(np.sum(best["w"][:, None] * _residuals(theta[None], v.P, v.x0, v.S, v.rho)[0] ** 2)) / best["scale"] ** 2
    s2 = rss / dof if n >= 3 else 1.0
    cov = s2 * np.linalg.inv(info)
    return QuadricFit(True, note, Ellipsoid.from_params(theta), theta, cov, info, s2, best["scale"], best["w"], best["cost"],
                      float(np.sqrt(np.mean(best["e"] ** 2))), n, nfev, time.perf_counter() - t0)


# ---------------------------------------------------------------------------- grasp axes (Sec. III-B.5)
@dataclass(frozen=True)
class GraspAxes:
    """Grasp frame from an ellipsoid (Sec. III-B, "aligning the gripper with its minor axis while
    being perpendicular to its major axis"; Fig. 12's major and minor axes).

    Attributes
    ----------
    closing : (3,) world unit direction in which the jaws close: the minor axis.
    major : (3,) the major axis (the gripper is perpendicular to it).
    approach : (3,) the approach direction: perpendicular to both, i.e. the middle axis,
        signed along the hint.
    R_world_grasp : (3, 3) columns (closing, approach x closing, approach).
    centre : (3,) grasp point, the ellipsoid centre, m.
    """

    closing: np.ndarray
    major: np.ndarray
    approach: np.ndarray
    R_world_grasp: np.ndarray
    centre: np.ndarray


def grasp_axes(ellipsoid: Ellipsoid, approach_hint=(0.0, 0.0, -1.0)) -> GraspAxes:
    """Grasp axes of an ellipsoid (Sec. III-B): close along the minor axis, approach
    perpendicular to the major (and to the minor) axis, with the sign that agrees with
    ``approach_hint`` (3,) (world; by default from above, -z). The paper does not say how to
    choose the approach among the directions perpendicular to the major axis; with the jaws
    closing along the minor axis, only the middle axis is left.

    >>> g = grasp_axes(Ellipsoid([0, 0, 0.1], [0.03, 0.02, 0.1]))
    >>> g.closing + 0.0, g.major + 0.0, g.approach + 0.0
    (array([0., 1., 0.]), array([0., 0., 1.]), array([1., 0., 0.]))
    """
    from ..types import as_vector

    hint = as_vector("approach_hint", approach_hint, 3)
    minor, middle, major = (ellipsoid.axis(k) for k in ("minor", "middle", "major"))
    approach = middle if middle @ hint >= 0 else -middle
    if abs(middle @ hint) < 1e-9:  # hint perpendicular: keep a right-handed, deterministic sign
        approach = middle
    y = np.cross(approach, minor)
    return GraspAxes(minor, major, approach, np.column_stack([minor, y, approach]), ellipsoid.centre.copy())
