"""Linear (drag-free) ballistic estimate from optical rays or 3-D points.

Lecture 000, "3D Monocular Robotic Ball Catching", slides 15-16/54: every observation gives
the optical ray through the camera centre; the ball lies on two planes that contain the ray
(slide 15), and with the drag-free parabola of slide 16 each plane is one linear equation in
``[p0; p0_dot]``. The system ``A [p0; p0_dot] = b`` is solved by a weighted pseudo-inverse
favouring measurements less affected by air drag and with higher image resolution (slide 16;
:func:`fit_rays_linear`, the rows and the weights beside the code). For 3-D points (stereo,
mocap) the same model gives three linear equations per point (:func:`fit_points_linear`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ballistics import BallisticModel
from .observations import PointObservations, RayObservations, range_from_angular_radius, ray_plane_normals

__all__ = ["LinearBallisticFit", "fit_rays_linear", "fit_points_linear", "LINEAR_WEIGHTINGS"]

LINEAR_WEIGHTINGS = ("lecture", "none")

_MIN_RANGE_M = 0.05


@dataclass(frozen=True)
class LinearBallisticFit:
    """Result of the linear estimate.

    Attributes
    ----------
    p0, v0 : (3,) world position (m) and velocity (m/s) at ``t0_s`` (NaN when it failed).
    t0_s : reference time, s (the first observation's time unless given).
    success : False when the system is rank deficient or too small; ``reason`` says why.
    weights : (N,) weight of each observation's rows in the last solve (1/m^2 for rays when
        ``sigma_xy`` is known, relative otherwise).
    residual_rms : RMS over the observations of the unweighted error norm, m: the distance of
        the fitted position from the ray, or from the measured point.
    rank : rank of the (weighted) system matrix (6 for a well-posed problem).
    """

    p0: np.ndarray
    v0: np.ndarray
    t0_s: float
    success: bool
    reason: str
    weights: np.ndarray
    residual_rms: float
    rank: int


def _failed(n: int, t0: float, reason: str, rank: int = 0) -> LinearBallisticFit:
    nan3 = np.full(3, np.nan)
    return LinearBallisticFit(
        p0=nan3, v0=nan3.copy(), t0_s=t0, success=False, reason=reason, weights=np.zeros(n), residual_rms=float("nan"), rank=rank
    )


def _solve_weighted(A: np.ndarray, b: np.ndarray, w_rows: np.ndarray) -> tuple[np.ndarray, int, float]:
    """Weighted pseudo-inverse solution ``(A^T W A)^-1 A^T W b`` via least squares on the rows
    scaled by ``sqrt(w)``; returns (x, rank, condition number)."""
    sw = np.sqrt(w_rows)
    As = A * sw[:, None]
    x, _, rank, sv = np.linalg.lstsq(As, b * sw, rcond=None)
    cond = float(sv[0] / sv[-1]) if len(sv) and sv[-1] > 0 else float("inf")
    return x, int(rank), cond


@dataclass(frozen=True)
class _RaySystem:
    """The linear system ``A [p0; p0_dot] = b`` of the rays (slide 16/54).

    Each ray k, through the camera centre ``c_k`` with direction ``r_k``, gives two planes
    ``n_k . (p(t_k) - c_k) = 0`` with unit normals ``n1_k, n2_k`` orthogonal to ``r_k``
    (:func:`~vismanip.estimation.observations.ray_plane_normals`). Neglecting air drag,
    ``p(t) = p0 + p0_dot tau + g tau^2 / 2`` with ``tau = t - t0``, so each plane is the row::

        n^T p0 + tau_k n^T p0_dot = n^T c_k - tau_k^2 / 2 n^T g

    An addition to the lecture (the apparent-radius option): with ``"lecture"`` weighting and
    a known ball radius each measured range adds a third row per ray,
    ``r_k . (p(t_k) - c_k) = d_k``, weighted by ``1 / sigma_d^2`` with
    ``sigma_d = d^2 cos(alpha) sigma_alpha / R`` (and the same drag factor). Without it a
    camera that only rotates gives no usable linear estimate until late in the flight: with a
    short baseline the lines-only solution collapses onto the camera centre, where every ray
    is close (the fit reports that as a failure, see ``min_depth_m``).

    ``A`` (2 N [+ M], 6), ``b``; ``tau`` (N,) s; ``range_meas`` (N,) m (NaN where not
    measured; None without range rows), ``ir`` the rays with a range row, ``sigma_d`` their
    range noise, m.
    """

    A: np.ndarray
    b: np.ndarray
    tau: np.ndarray
    range_meas: np.ndarray | None = None
    ir: np.ndarray | None = None
    sigma_d: np.ndarray | None = None

    def row_weights(self, w_ray: np.ndarray, drag_factor: np.ndarray) -> np.ndarray:
        """Weights of the rows from the rays' weights (N,) (both plane rows of a ray share
        it) and, for the range rows, their noise inflated by the drag factor (N,)."""
        w_rows = np.repeat(w_ray, 2)
        if self.range_meas is not None:
            w_rows = np.concatenate([w_rows, 1.0 / (self.sigma_d * drag_factor[self.ir]) ** 2])
        return w_rows


def _ray_system(obs: RayObservations, t0: float, g: np.ndarray, ball_radius_m: float | None) -> _RaySystem:
    """The rows of :class:`_RaySystem`; range rows when ``ball_radius_m`` is given."""
    n = len(obs)
    tau = obs.t_s - t0
    N = ray_plane_normals(obs.directions)  # (n, 2, 3)
    c = obs.origins
    # rows [n^T, tau n^T] [p0; v0] = n^T c - tau^2/2 n^T g   (slide 16/54)
    A = np.concatenate([N, tau[:, None, None] * N], axis=2).reshape(2 * n, 6)
    b = (np.einsum("nij,nj->ni", N, c) - 0.5 * (tau**2)[:, None] * (N @ g)).reshape(2 * n)
    if ball_radius_m is None:
        return _RaySystem(A=A, b=b, tau=tau)
    range_meas = range_from_angular_radius(obs.angular_radius_rad, ball_radius_m)  # NaN where not measured
    # the range along the ray is one more linear equation per frame,
    # r^T p0 + tau r^T v0 = d + r^T c - tau^2/2 r^T g, with sigma_d = d^2 cos(alpha) sigma_alpha / R
    ir = np.where(~np.isnan(range_meas))[0]
    r_k = obs.directions[ir]
    A = np.concatenate([A, np.concatenate([r_k, tau[ir, None] * r_k], axis=1)], axis=0)
    b = np.concatenate([b, range_meas[ir] + np.einsum("ij,ij->i", r_k, c[ir]) - 0.5 * tau[ir] ** 2 * (r_k @ g)])
    sigma_d = range_meas[ir] ** 2 * np.cos(obs.angular_radius_rad[ir]) * obs.sigma_angular_radius_rad[ir] / ball_radius_m
    return _RaySystem(A=A, b=b, tau=tau, range_meas=range_meas, ir=ir, sigma_d=sigma_d)


def _lecture_weights(
    x: np.ndarray, system: _RaySystem, c: np.ndarray, g: np.ndarray, sigma: np.ndarray, drag_k: float
) -> tuple[np.ndarray, np.ndarray]:
    """The rays' weights (N,) and drag factors (N,) from the previous solution ``x`` (6,).

    The slide names the two criteria but not the weights. We use inverse-variance weights, as
    the field does for weighted least squares (Gauss-Markov): a plane residual is a distance
    (m) whose standard deviation is the angular noise times the range, ``sigma_xy,k d_k``, so
    ``1 / d_k`` is the resolution weight; the drag-free model's error at frame k grows with
    the drag deceleration the model neglects, relative to the gravity it keeps, so each row's
    standard deviation is inflated by ``1 + k |v_k|^2 / |g|``::

        w_k = 1 / (sigma_xy,k d_k (1 + k |v_k|^2 / |g|))^2          (both rows of ray k)

    ``d_k`` and ``v_k`` come from the previous solve, ``d_k`` from the apparent radius where
    it is measured (``d = R / sin(alpha)``).
    """
    tau, range_meas = system.tau, system.range_meas
    gnorm = float(np.linalg.norm(g)) or 1.0
    p_hat = x[:3] + np.outer(tau, x[3:]) + 0.5 * np.outer(tau**2, g)
    v_hat = x[3:] + np.outer(tau, g)
    d_fit = np.maximum(np.linalg.norm(p_hat - c, axis=1), _MIN_RANGE_M)
    d = d_fit if range_meas is None else np.where(np.isnan(range_meas), d_fit, range_meas)
    drag_factor = 1.0 + drag_k * np.einsum("ij,ij->i", v_hat, v_hat) / gnorm
    w = 1.0 / (sigma * d * drag_factor) ** 2
    return w, drag_factor


def fit_rays_linear(
    obs: RayObservations,
    model: BallisticModel | None = None,
    *,
    t0_s: float | None = None,
    weighting: str = "lecture",
    ball_radius_m: float | None = None,
    reweight_iterations: int = 2,
    min_depth_m: float = 0.05,
) -> LinearBallisticFit:
    """Linear estimate of ``(p0, v0)`` from optical rays (slides 15-16/54).

    The rows are those of :class:`_RaySystem`, solved by the weighted pseudo-inverse
    ``[p0; p0_dot] = (A^T W A)^-1 A^T W b`` (slide 16): first with the measurement noise only
    (ranges unknown, unless the apparent radius gives them), then ``reweight_iterations``
    times with the weights of :func:`_lecture_weights`.

    Parameters
    ----------
    obs : rays in the world frame (at least 3; 6 equations are needed for 6 unknowns).
    model : gravity and the drag constant used **only in the weights** (the fit itself is the
        drag-free parabola of slide 16). Default: ``BallisticModel()`` (no drag, g = 9.81 m/s^2).
    t0_s : reference time of ``(p0, v0)``, s; default the first observation's time.
    weighting : ``"lecture"`` (resolution and drag weights) or ``"none"`` (only
        ``obs.sigma_xy``, if given).
    ball_radius_m : ball radius, m; with measured apparent radii (``"lecture"`` weighting) it
        gives the ranges ``d_k`` for the resolution weights and one range equation per ray.
    reweight_iterations : number of re-weighted solves after the first one (``"lecture"`` only).
    min_depth_m : the fit fails (``success`` False) when a fitted position lies less than this
        far in front of its camera along the ray, m (e.g. behind it).

    Returns
    -------
    LinearBallisticFit

    Examples
    --------
    A noiseless drag-free throw seen from a camera moving sideways:

    >>> t = np.linspace(0.0, 0.5, 11)
    >>> p = np.array([0.0, 0.0, 1.0]) + np.outer(t, [1.0, 0.5, 2.0]) + 0.5 * np.outer(t**2, [0, 0, -9.81])
    >>> c = np.column_stack([np.zeros_like(t), 0.2 * t - 1.0, np.full_like(t, 0.5)])
    >>> fit = fit_rays_linear(RayObservations(t_s=t, origins=c, directions=p - c))
    >>> fit.success, (np.round(fit.p0, 6) + 0.0).tolist(), (np.round(fit.v0, 6) + 0.0).tolist()
    (True, [0.0, 0.0, 1.0], [1.0, 0.5, 2.0])
    """
    model = BallisticModel() if model is None else model
    if weighting not in LINEAR_WEIGHTINGS:
        raise ValueError(f"fit_rays_linear: weighting must be one of {LINEAR_WEIGHTINGS}, got {weighting!r}")
    if reweight_iterations < 0:
        raise ValueError(f"fit_rays_linear: reweight_iterations must be >= 0, got {reweight_iterations!r}")
    n = len(obs)
    t0 = float(obs.t_s.min()) if (t0_s is None and n) else float(t0_s if t0_s is not None else 0.0)
    if n < 3:
        return _failed(n, t0, f"need at least 3 rays for 6 unknowns, got {n}")
    g = np.asarray(model.gravity, dtype=float)
    c = obs.origins
    sigma = obs.sigma_xy if obs.sigma_xy is not None else np.ones(n)
    with_range = weighting == "lecture" and ball_radius_m is not None and obs.has_radius
    system = _ray_system(obs, t0, g, ball_radius_m if with_range else None)
    A, b, range_meas = system.A, system.b, system.range_meas
    # first solve: only the measurement noise (ranges unknown) unless the radius gives them
    d = np.ones(n) if range_meas is None else np.where(np.isnan(range_meas), np.nanmedian(range_meas), range_meas)
    w = 1.0 / (sigma * d) ** 2
    x, rank, _ = _solve_weighted(A, b, system.row_weights(w, np.ones(n)))
    if rank < 6:
        return _failed(n, t0, f"rank-deficient system: rank {rank} < 6 (rays all parallel or too few distinct times)", rank)
    passes = reweight_iterations if weighting == "lecture" else 0
    for _ in range(passes):
        w, drag_factor = _lecture_weights(x, system, c, g, sigma, model.drag_k)
        x, rank, _ = _solve_weighted(A, b, system.row_weights(w, drag_factor))
        if rank < 6:
            return _failed(n, t0, f"rank-deficient weighted system: rank {rank} < 6", rank)
    return _ray_fit(x, system, obs, g, t0, w, rank, min_depth_m)


def _ray_fit(
    x: np.ndarray, system: _RaySystem, obs: RayObservations, g: np.ndarray, t0: float, w: np.ndarray, rank: int, min_depth_m: float
) -> LinearBallisticFit:
    """The result of the solution ``x`` (6,): its residual RMS over the plane rows, and the
    cheirality check (the planes only define lines, so a short baseline lets the solution hug
    the camera centres, where the distance to every line is small, or pass behind them)."""
    n, tau, c = len(obs), system.tau, obs.origins
    A, b = system.A, system.b
    res = (A[: 2 * n] @ x - b[: 2 * n]).reshape(n, 2)
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
    p_hat = x[:3] + np.outer(tau, x[3:]) + 0.5 * np.outer(tau**2, g)
    depth = np.einsum("ij,ij->i", p_hat - c, obs.directions)
    n_bad = int(np.sum(depth < min_depth_m))
    reason = ""
    if n_bad:
        reason = (
            f"the fitted trajectory is closer than {min_depth_m} m to the camera or behind it on {n_bad} of {n} rays "
            "(baseline too short for the linear estimate)"
        )
    return LinearBallisticFit(
        p0=x[:3].copy(), v0=x[3:].copy(), t0_s=t0, success=not n_bad, reason=reason, weights=w, residual_rms=rms, rank=rank
    )


def fit_points_linear(
    obs: PointObservations, model: BallisticModel | None = None, *, t0_s: float | None = None
) -> LinearBallisticFit:
    """Linear drag-free fit ``p0 + tau v0 + g tau^2 / 2`` to 3-D points (weighted by ``1/sigma_m^2``).

    Parameters
    ----------
    obs : (N >= 2) positions in the world frame.
    model : gravity (its drag constant is not used). Default ``BallisticModel()``.
    t0_s : reference time, s; default the first observation's time.
    """
    model = BallisticModel() if model is None else model
    n = len(obs)
    t0 = float(obs.t_s.min()) if (t0_s is None and n) else float(t0_s if t0_s is not None else 0.0)
    if n < 2:
        return _failed(n, t0, f"need at least 2 points for 6 unknowns, got {n}")
    g = np.asarray(model.gravity, dtype=float)
    tau = obs.t_s - t0
    eye = np.eye(3)
    A = np.concatenate([np.broadcast_to(eye, (n, 3, 3)), tau[:, None, None] * eye], axis=2).reshape(3 * n, 6)
    b = (obs.points - 0.5 * np.outer(tau**2, g)).reshape(3 * n)
    w = np.ones(n) if obs.sigma_m is None else 1.0 / obs.sigma_m**2
    x, rank, _ = _solve_weighted(A, b, np.repeat(w, 3))
    if rank < 6:
        return _failed(n, t0, f"rank-deficient system: rank {rank} < 6 (fewer than 2 distinct times)", rank)
    res = (A @ x - b).reshape(n, 3)
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
    return LinearBallisticFit(p0=x[:3].copy(), v0=x[3:].copy(), t0_s=t0, success=True, reason="", weights=w, residual_rms=rms, rank=rank)
