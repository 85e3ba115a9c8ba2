"""Next best view for the quadric estimate (paper 001, Dune et al., Sec. III-B.4).

The paper moves the camera "to the position that generates the most information about the
most poorly estimated parameters": it minimises the *Frobenius norm* of the covariance of the
quadric parameters (rather than its determinant, as Chaumette et al. [25]) with the simplex
method of Nelder and Mead over the camera's *translation*, while the camera's *rotation* comes
from a visual servo that keeps the projection of the estimated quadric's centre at the image
centre.

Here:

- the covariance a candidate view would give is predicted from the current fit's information
  and the Jacobian of that view's predicted conic (:func:`predicted_covariance`):
  ``Sigma(p) = s^2 (J^T W J + J_p^T J_p / scale^2)^-1`` with ``J_p`` the (5, 9) Jacobian of the
  eq. 8 residuals of the view from ``p`` (:func:`vismanip.estimation.quadric.view_residual_jacobian`);
- the orientation of the candidate camera is the look-at rotation toward the estimated centre
  (:func:`look_at_pose`), the fixed point of the paper's centring servo;
  :func:`centring_rotation` is that servo: the rotational IBVS law of the centre point;
- the parameters mix metres, logs and radians, so the norm is taken of ``S Sigma S`` with the
  centre rows scaled by 1 / (mean semi-axis) (all three blocks then relative; the paper does
  not say how it weighs them);
- constraints (distance to the centre in ``[d_min, d_max]``, camera above the table plane
  ``z >= z_min``) by a penalty: the criterion is evaluated at the nearest allowed point and the
  squared violation (in cm) is added, scaled by the current norm;
- Nelder-Mead (``scipy.optimize.minimize(method="Nelder-Mead")``) from several starts (the
  current camera and its turns of 90, 180, 270 deg about the vertical through the centre, and a
  view from above), keeping the best.

Frames: ``world`` (z up, table plane ``z = z_min`` or below); cameras ``T_world_cam``
(optical frame: x right, y down, z forward); ``K`` px.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..config import check_positive
from ..features.point import point_interaction_split
from ..spatial import look_at_R, make_T, rotz
from ..types import as_vector
from .quadric import N_PARAMS, QuadricFit, view_residual_jacobian

__all__ = [
    "NextBestView",
    "NextBestViewConfig",
    "centring_rotation",
    "covariance_criterion",
    "look_at_pose",
    "next_best_view",
    "predicted_covariance",
]


@dataclass(frozen=True)
class NextBestViewConfig:
    """Settings of :func:`next_best_view`.

    Attributes
    ----------
    d_min_m, d_max_m : allowed distance of the camera to the estimated centre, m.
    z_min_m : lowest allowed camera height (above the table), m (world z).
    penalty : weight of the squared constraint violation (per cm^2, times the current norm).
    max_evaluations : most criterion evaluations of one Nelder-Mead run.
    xatol_m : Nelder-Mead's position tolerance, m.
    up : (3,) world direction shown upward in the image.
    """

    d_min_m: float = 0.3
    d_max_m: float = 0.6
    z_min_m: float = 0.05
    penalty: float = 10.0
    max_evaluations: int = 150
    xatol_m: float = 0.002
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("d_min_m", "d_max_m", "penalty", "xatol_m"):
            check_positive(f"NextBestViewConfig.{name}", getattr(self, name))
        if not self.d_min_m < self.d_max_m:
            raise ValueError(f"NextBestViewConfig.d_max_m: expected a value > d_min_m = {self.d_min_m} m, got {self.d_max_m}")
        if int(self.max_evaluations) < 10:
            raise ValueError(f"NextBestViewConfig.max_evaluations: expected an integer >= 10, got {self.max_evaluations!r}")


@dataclass(frozen=True)
class NextBestView:
    """Result of :func:`next_best_view`.

    Attributes
    ----------
    success, reason : outcome ("" on success).
    position : (3,) camera centre, world, m. T_world_cam : (4, 4) looking at the estimated centre.
    frobenius : predicted ``||S Sigma S||_F`` after the view. frobenius_now : the same now.
    evaluations : criterion evaluations (all starts). time_s : wall clock, s.
    """

    success: bool
    reason: str
    position: np.ndarray
    T_world_cam: np.ndarray
    frobenius: float
    frobenius_now: float
    evaluations: int
    time_s: float


def look_at_pose(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` (4, 4) of a camera at ``eye`` (3,) m whose optical axis goes through
    ``target`` (3,) m (the projected centre at the image centre), image up along ``up`` (or
    along world x when looking along ``up``).

    >>> T = look_at_pose([0.5, 0, 0.2], [0, 0, 0.2])
    >>> T[:3, 2] + 0.0
    array([-1.,  0.,  0.])
    """
    eye = as_vector("eye", eye, 3)
    target = as_vector("target", target, 3)
    up = as_vector("up", up, 3)
    d = target - eye
    if np.linalg.norm(d) == 0:
        raise ValueError("eye: expected a camera position away from the target, got the target itself")
    if np.linalg.norm(np.cross(d, up)) < 1e-6 * np.linalg.norm(d) * np.linalg.norm(up):
        up = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return make_T(look_at_R(eye, target, up), eye)


def centring_rotation(T_world_cam, target, lambda_: float = 1.0) -> np.ndarray:
    """Angular velocity (3,) rad/s in ``cam`` that centres the image of ``target`` (the estimated
    quadric centre, Sec. III-B.4: "the projection of the centroid of the estimated quadric
    remains in the center of the image plane"): the IBVS law ``omega = -lambda L_omega^+ (s - s*)``
    of the point feature ``s = (x, y)``, ``s* = 0``, with ``L_omega`` the rotational half of its
    interaction matrix (Chaumette & Hutchinson 2006, eq. 11; no depth needed).

    >>> from vismanip.spatial import make_T
    >>> w = centring_rotation(make_T(), [0.1, 0.0, 1.0])
    >>> w.round(4) + 0.0
    array([0.   , 0.099, 0.   ])
    """
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"T_world_cam: expected shape (4, 4), got {T.shape}")
    target = as_vector("target", target, 3)
    p_cam = T[:3, :3].T @ (target - T[:3, 3])
    if p_cam[2] <= 0:
        raise ValueError(f"target: expected a point in front of the camera (Z > 0 m), got Z = {p_cam[2]:.3g} m")
    s = p_cam[:2] / p_cam[2]
    _, L_so = point_interaction_split(s, p_cam[2])
    return -float(lambda_) * np.linalg.pinv(L_so) @ s


def _size_scaling(fit: QuadricFit) -> np.ndarray:
    """Diagonal scaling (9,): centre rows / mean semi-axis, the others 1 (module doc)."""
    return np.r_[np.full(3, 1.0 / float(np.mean(fit.semi_axes))), np.ones(N_PARAMS - 3)]


def predicted_covariance(fit: QuadricFit, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Covariance (9, 9) of theta that ``fit`` would have with one more view from
    ``T_world_cam`` (4, 4) (intrinsics ``K``), its conic as predicted (Sec. III-B.4)."""
    if not fit.success:
        raise ValueError(f"fit: expected a successful QuadricFit, got one that failed ({fit.reason})")
    J = view_residual_jacobian(fit.params, K, T_world_cam)[0] / fit.scale_px
    return fit.sigma2 * np.linalg.inv(fit.information + J.T @ J)


def covariance_criterion(fit: QuadricFit, covariance: np.ndarray) -> float:
    """The paper's criterion: the Frobenius norm of the (size-scaled, module doc) covariance."""
    s = _size_scaling(fit)
    return float(np.linalg.norm(s[:, None] * covariance * s[None, :]))


def _allowed(p: np.ndarray, c: np.ndarray, cfg: NextBestViewConfig) -> tuple[np.ndarray, float]:
    """Nearest allowed point (approximately: distance clipped, then height) and the violation, m."""
    d = p - c
    n = np.linalg.norm(d)
    if n < 1e-9:
        d, n = np.array([0.0, 0.0, 1.0]), 1.0
    q = c + d / n * np.clip(n, cfg.d_min_m, cfg.d_max_m)
    if q[2] < cfg.z_min_m:  # lift to the table limit, keeping the distance if possible
        h = cfg.z_min_m - c[2]
        r_xy = np.sqrt(max(np.clip(n, cfg.d_min_m, cfg.d_max_m) ** 2 - h**2, 1e-12))
        xy = q[:2] - c[:2]
        xy = xy / max(np.linalg.norm(xy), 1e-12) * r_xy
        q = np.r_[c[:2] + xy, cfg.z_min_m]
    viol = max(0.0, cfg.d_min_m - n) + max(0.0, n - cfg.d_max_m) + max(0.0, cfg.z_min_m - p[2])
    return q, viol


def _starts(c: np.ndarray, p0: np.ndarray, cfg: NextBestViewConfig) -> list[np.ndarray]:
    """Start points: the current camera and its turns about the vertical through ``c``, and above."""
    d = p0 - c
    starts = [c + rotz(a) @ d for a in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)]
    starts.append(c + np.array([0.0, 0.0, 0.5 * (cfg.d_min_m + cfg.d_max_m)]))
    return starts


def next_best_view(fit: QuadricFit, K: np.ndarray, T_world_cam_now: np.ndarray,
                   config: NextBestViewConfig | None = None) -> NextBestView:
    """Next camera pose that minimises the predicted covariance's Frobenius norm (Sec. III-B.4).

    Parameters
    ----------
    fit : the current :class:`~vismanip.estimation.quadric.QuadricFit`.
    K : (3, 3) intrinsics, px. T_world_cam_now : (4, 4) the current camera pose (a start).
    config : :class:`NextBestViewConfig`.

    Returns
    -------
    NextBestView: the position (Nelder-Mead over the translation) and ``T_world_cam`` looking
    at the estimated centre.
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else NextBestViewConfig()
    if not fit.success:
        return NextBestView(False, f"no quadric estimate: {fit.reason}", np.full(3, np.nan), np.full((4, 4), np.nan),
                            float("nan"), float("nan"), 0, 0.0)
    c = fit.centre
    f_now = covariance_criterion(fit, fit.covariance)
    evals = 0

    def criterion(p: np.ndarray) -> float:
        nonlocal evals
        evals += 1
        q, viol = _allowed(p, c, cfg)
        f = covariance_criterion(fit, predicted_covariance(fit, K, look_at_pose(q, c, cfg.up)))
        return f + cfg.penalty * f_now * (100.0 * viol) ** 2

    best = None
    for s in _starts(c, np.asarray(T_world_cam_now, dtype=float)[:3, 3], cfg):
        s, _ = _allowed(s, c, cfg)
        res = minimize(criterion, s, method="Nelder-Mead",
                       options={"maxfev": int(cfg.max_evaluations), "xatol": cfg.xatol_m, "fatol": 1e-6 * f_now})
        if best is None or res.fun < best.fun:
            best = res
    q, _ = _allowed(best.x, c, cfg)
    T = look_at_pose(q, c, cfg.up)
    f = covariance_criterion(fit, predicted_covariance(fit, K, T))
    return NextBestView(True, "", q, T, f, f_now, evals, time.perf_counter() - t0)
