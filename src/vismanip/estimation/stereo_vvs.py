"""Object pose by stereo virtual visual servoing (paper 001, Sec. III-A.2 with eq. 4).

Sec. III-A.2: "The pose estimation is done with a stereo implementation of the virtual visual
servoing, as in [5]" (Comport, Marchand, Pressigout, Chaumette, "Real-time markerless tracking
for augmented reality: the virtual visual servoing framework", IEEE TVCG 2006), with the
sparse 3-D model's Harris points as features instead of [5]'s contours.

The pose ``T_cam_obj`` (object in the LEFT camera frame) is that of a virtual stereo rig whose
projections of the model points ``P_obj`` match the tracked pixels in both views. The virtual
left camera is moved by the visual-servoing law of eq. (4), ``v = -lambda (W L)^+ W e``, with

- ``e`` (4N,) the pixel errors ``s(T) - s*`` of the left then the right points (rows 2i, 2i+1
  of point i in each block),
- ``L = [K_l L_l ; K_r L_r V_right_left]`` (4N, 6): the point interaction matrices
  (:func:`vismanip.features.point.point_interaction_matrix`, Chaumette & Hutchinson 2006
  eq. 11) of each view at the current depths, scaled to pixels by the focal lengths; the
  right camera is rigidly attached to the left, so its twist is ``V_right_left v`` (the twist
  transform of ``T_right_left``),
- ``W`` the robust weights (M-estimator, Tukey's biweight with the median absolute deviation
  as scale, as [5] does; Huber optional; per point and per view),
- ``v = (v, omega)`` the virtual left camera's twist in its own frame; the pose is updated by
  the exponential map: ``T_cam_obj <- exp(-[v]) T_cam_obj`` (the camera moves by ``v``).

With ``lambda = 1`` the law is a Gauss-Newton step of the reprojection error (Marchand &
Chaumette 2002 note the equivalence); smaller gains trade speed for a smoother descent.
Pixels: OpenCV's convention; images undistorted; units m, rad, px.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import check_choice, check_positive, check_range
from ..features.point import point_interaction_matrix
from ..spatial import inv_T, skew, twist_transform

__all__ = [
    "StereoVVSConfig",
    "StereoVVSResult",
    "robust_weights",
    "se3_exp",
    "stereo_features",
    "stereo_interaction_matrix",
    "stereo_vvs_pose",
]

TUKEY_C = 4.6851  # 95 % efficiency on Gaussian noise (scale = 1.4826 MAD)
HUBER_C = 1.345


@dataclass(frozen=True)
class StereoVVSConfig:
    """Parameters of :func:`stereo_vvs_pose` (validated on construction).

    Attributes
    ----------
    gain : ``lambda`` of eq. (4) (0, 1]; 1 = Gauss-Newton.
    max_iterations : iteration cap.
    tol_step : stop when the twist's norm ``|v|`` (m and rad, summed) falls below it.
    tol_rms_px : stop when the weighted rms error changes by less than this between iterations, px.
    robust : ``"none"``, ``"tukey"`` or ``"huber"`` M-estimator weights.
    min_scale_px : floor of the robust scale (MAD), px: keeps noiseless data at unit weights.
    min_points : fewest points (each in at least one view) accepted.
    """

    gain: float = 1.0
    max_iterations: int = 100
    tol_step: float = 1e-10
    tol_rms_px: float = 1e-9
    robust: str = "tukey"
    min_scale_px: float = 0.5
    min_points: int = 3

    def __post_init__(self) -> None:
        check_range("gain", self.gain, 1e-6, 1.0)
        check_positive("max_iterations", self.max_iterations)
        check_positive("tol_step", self.tol_step)
        check_positive("tol_rms_px", self.tol_rms_px)
        check_choice("robust", self.robust, ("none", "tukey", "huber"))
        check_positive("min_scale_px", self.min_scale_px)
        check_range("min_points", self.min_points, 3, 10**9)


@dataclass(frozen=True)
class StereoVVSResult:
    """Result of :func:`stereo_vvs_pose`.

    Attributes
    ----------
    T_cam_obj : (4, 4) pose of the object (model) frame in the LEFT camera frame, m.
    residual_rms_px : rms pixel error over the used measurements (both views), unweighted.
    weighted_rms_px : rms of the robustly weighted error, px.
    weights : (2, N) final per-point weights of the left and right view (0 where not measured).
    iterations : VVS iterations done.
    converged : a stopping tolerance was met.
    reason : why it stopped (or why it failed).
    """

    T_cam_obj: np.ndarray
    residual_rms_px: float
    weighted_rms_px: float
    weights: np.ndarray
    iterations: int
    converged: bool
    reason: str

    @property
    def success(self) -> bool:
        return self.converged


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """Exponential map ``exp([xi])`` (4, 4) of a twist ``xi = (v, omega)`` (6,) (m, rad).

    Closed form (Rodrigues for the rotation, ``V = I + (1 - cos t)/t^2 [w] + (t - sin t)/t^3 [w]^2``).

    >>> np.round(se3_exp([1.0, 0, 0, 0, 0, np.pi / 2]), 3)
    array([[ 0.   , -1.   ,  0.   ,  0.637],
           [ 1.   ,  0.   ,  0.   ,  0.637],
           [ 0.   ,  0.   ,  1.   ,  0.   ],
           [ 0.   ,  0.   ,  0.   ,  1.   ]])
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (6,):
        raise ValueError(f"xi: expected shape (6,), got {xi.shape}")
    v, w = xi[:3], xi[3:]
    t = float(np.linalg.norm(w))
    W = skew(w)
    if t < 1e-8:
        R, V = np.eye(3) + W + W @ W / 2.0, np.eye(3) + W / 2.0 + W @ W / 6.0
    else:
        a, b = np.sin(t) / t, (1.0 - np.cos(t)) / t**2
        R = np.eye(3) + a * W + b * W @ W
        V = np.eye(3) + b * W + (t - np.sin(t)) / t**3 * W @ W
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, V @ v
    return T


def _check_T(name: str, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: expected a finite (4, 4) transform, got shape {T.shape}")
    return T


def _project_px(K: np.ndarray, p: np.ndarray) -> np.ndarray:
    return (p[:, :2] / p[:, 2:3]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


def stereo_features(T_cam_obj, points_obj, K_left, K_right, T_left_right) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the model points in the left and right view, ``(uv_left, uv_right)`` each (N, 2).

    ``p_left = T_cam_obj P``, ``p_right = T_right_left p_left``; pinhole ``K`` (no skew).
    """
    P = np.asarray(points_obj, float)
    T_lo = _check_T("T_cam_obj", T_cam_obj)
    p_l = P @ T_lo[:3, :3].T + T_lo[:3, 3]
    T_rl = inv_T(_check_T("T_left_right", T_left_right))
    p_r = p_l @ T_rl[:3, :3].T + T_rl[:3, 3]
    return _project_px(np.asarray(K_left, float), p_l), _project_px(np.asarray(K_right, float), p_r)


def stereo_interaction_matrix(T_cam_obj, points_obj, K_left, K_right, T_left_right) -> np.ndarray:
    """Stacked interaction matrix ``[K_l L_l ; K_r L_r V_right_left]`` (4N, 6), px per (m, rad).

    Rows: the left view's points (2i, 2i+1), then the right view's (2N + 2i, 2N + 2i + 1);
    columns: the twist ``(v, omega)`` of the (virtual) LEFT camera in its own frame. Points must
    be in front of both cameras.
    """
    P = np.asarray(points_obj, float)
    T_lo = _check_T("T_cam_obj", T_cam_obj)
    T_rl = inv_T(_check_T("T_left_right", T_left_right))
    p_l = P @ T_lo[:3, :3].T + T_lo[:3, 3]
    p_r = p_l @ T_rl[:3, :3].T + T_rl[:3, 3]
    blocks = []
    for K, p, V in ((np.asarray(K_left, float), p_l, np.eye(6)), (np.asarray(K_right, float), p_r, twist_transform(T_rl))):
        L = point_interaction_matrix(p[:, :2] / p[:, 2:3], p[:, 2])
        L[0::2] *= K[0, 0]
        L[1::2] *= K[1, 1]
        blocks.append(L @ V)
    return np.vstack(blocks)


def robust_weights(r_px: np.ndarray, kind: str = "tukey", min_scale_px: float = 0.5) -> np.ndarray:
    """M-estimator weights of residual magnitudes ``r_px`` (M,) (Comport et al. [5], Sec. 4).

    Scale ``sigma = max(1.4826 * median(|r - median(r)|), min_scale_px)``; Tukey's biweight
    ``w = (1 - (r/(c sigma))^2)^2`` for ``|r| < c sigma`` else 0 (c = 4.6851); Huber
    ``w = min(1, c sigma / |r|)`` (c = 1.345).

    >>> np.round(robust_weights(np.array([0.1, 0.2, 0.0, 0.3, 50.0])), 2)
    array([1.  , 1.  , 0.99, 1.  , 0.  ])
    """
    r = np.asarray(r_px, float)
    if kind == "none" or len(r) == 0:
        return np.ones_like(r)
    med = np.median(r)
    sigma = max(1.4826 * float(np.median(np.abs(r - med))), float(min_scale_px))
    a = np.abs(r - med)
    if kind == "tukey":
        u = a / (TUKEY_C * sigma)
        return np.where(u < 1.0, (1.0 - u**2) ** 2, 0.0)
    if kind == "huber":
        return np.minimum(1.0, HUBER_C * sigma / np.maximum(a, 1e-300))
    raise ValueError(f"kind: expected 'none', 'tukey' or 'huber', got {kind!r}")


def _inputs(points_obj, uv_left, uv_right, T_init):
    P = np.asarray(points_obj, float)
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise ValueError(f"points_obj: expected finite (N, 3) model points, got shape {P.shape}")
    uvs = []
    for name, uv in (("uv_left", uv_left), ("uv_right", uv_right)):
        uv = np.asarray(uv, float)
        if uv.shape != (len(P), 2):
            raise ValueError(f"{name}: expected shape ({len(P)}, 2) (NaN rows = not seen), got {uv.shape}")
        uvs.append(uv)
    return P, uvs[0], uvs[1], _check_T("T_init", T_init)


def stereo_vvs_pose(
    points_obj, uv_left, uv_right, K_left, K_right, T_left_right, T_init, config: StereoVVSConfig | None = None,
) -> StereoVVSResult:
    """Pose ``T_cam_obj`` minimising the reprojection error in BOTH views (Sec. III-A.2, eq. 4).

    Parameters
    ----------
    points_obj : (N, 3) sparse model in the object frame, m (e.g. the sparse stereo model's
        ``points_cam`` of the first frame, with ``T_init = I``).
    uv_left, uv_right : (N, 2) tracked pixels in each view; a NaN row = not seen in that view.
    K_left, K_right : (3, 3) intrinsics (undistorted images).
    T_left_right : (4, 4) pose of the right camera in the left camera frame, m.
    T_init : (4, 4) starting pose (the previous frame's pose while tracking).
    config : gain, stopping rule, M-estimator.

    Returns
    -------
    :class:`StereoVVSResult`.

    Examples
    --------
    A model seen by a 6 cm rig, found again from a pose 2 cm and 0.05 rad off:

    >>> rng = np.random.default_rng(0)
    >>> P = rng.uniform(-0.05, 0.05, (20, 3)); K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    >>> T_lr = np.eye(4); T_lr[0, 3] = 0.06
    >>> T_true = se3_exp([0.01, -0.02, 0.5, 0.1, -0.2, 0.05])
    >>> uv_l, uv_r = stereo_features(T_true, P, K, K, T_lr)
    >>> res = stereo_vvs_pose(P, uv_l, uv_r, K, K, T_lr, se3_exp([0.02, 0, 0, 0, 0.05, 0]) @ T_true)
    >>> res.converged, bool(np.allclose(res.T_cam_obj, T_true, atol=1e-9)), res.residual_rms_px < 1e-6
    (True, True, True)
    """
    cfg = config or StereoVVSConfig()
    P, uv_l, uv_r, T = _inputs(points_obj, uv_left, uv_right, T_init)
    seen = np.concatenate([np.all(np.isfinite(uv_l), 1), np.all(np.isfinite(uv_r), 1)])  # (2N,) left then right
    n = len(P)
    if np.count_nonzero(seen[:n] | seen[n:]) < cfg.min_points:
        return StereoVVSResult(T, np.nan, np.nan, np.zeros((2, n)), 0, False, f"fewer than {cfg.min_points} points seen")
    target = np.vstack([uv_l, uv_r])  # (2N, 2)
    rows = np.repeat(seen, 2)  # rows of e and L in use
    prev, it, reason, w = np.inf, 0, f"not converged in {cfg.max_iterations} iterations", np.zeros(2 * n)
    for it in range(1, int(cfg.max_iterations) + 1):
        s_l, s_r = stereo_features(T, P, K_left, K_right, T_left_right)
        err = np.vstack([s_l, s_r]) - target  # (2N, 2) e = s(T) - s*, px
        r = np.linalg.norm(np.where(seen[:, None], err, 0.0), axis=1)
        w = np.zeros(2 * n)
        w[seen] = robust_weights(r[seen], cfg.robust, cfg.min_scale_px)
        e = np.where(rows, err.reshape(-1), 0.0)
        L = stereo_interaction_matrix(T, P, K_left, K_right, T_left_right)
        sw = np.sqrt(np.repeat(w, 2))  # W^(1/2) so that the LS weights are w
        v = -cfg.gain * np.linalg.lstsq(sw[:, None] * L, sw * e, rcond=None)[0]  # eq. (4)
        T = se3_exp(-v) @ T  # the virtual camera moves by v: T_cam'_obj = exp(-v) T_cam_obj
        wrms = float(np.sqrt(np.sum(w * r**2) / max(np.sum(w), 1e-300)))
        if np.linalg.norm(v) < cfg.tol_step:
            reason = "step below tol_step"
            break
        if abs(prev - wrms) < cfg.tol_rms_px:
            reason = "rms change below tol_rms_px"
            break
        prev = wrms
    s_l, s_r = stereo_features(T, P, K_left, K_right, T_left_right)
    r = np.linalg.norm(np.vstack([s_l, s_r]) - target, axis=1)[seen]
    used = w[seen] > 0
    rms = float(np.sqrt(np.mean(r[used] ** 2))) if used.any() else np.nan
    wrms = float(np.sqrt(np.sum(w[seen] * r**2) / max(np.sum(w[seen]), 1e-300)))
    converged = reason != f"not converged in {cfg.max_iterations} iterations"
    return StereoVVSResult(T, rms, wrms, w.reshape(2, n), it, converged, reason)
