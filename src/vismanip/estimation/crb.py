"""Cramér-Rao bound of the catch-point error of a monocular ball catcher.

The physical limit of the monocular ball catcher of lecture 000 ("3D Monocular Robotic Ball
Catching"; slide 15/54 moves the camera "along significant baseline"): with Gaussian noise on the measured centroid (and, optionally,
on the apparent radius) the covariance of any unbiased estimator of ``θ = (p0, v0[, k])`` is
bounded below by the inverse Fisher information of the measurement model (Cramér-Rao)::

    I_n = sum_{k <= n} J_k^T Σ_k^-1 J_k,     J_k = d m_k / dθ,
    m_k = (u_k, v_k[, rho_k]),    u_k, v_k = pixel projection of R_k^T (p(t_k; θ) - c_k),
    rho_k = f R / sqrt(d_k^2 - R^2)   (image radius, px, of a ball of radius R at range d_k),

and the bound on the catch point ``p_a = p(t_a; θ)`` after frames ``1..n`` is
``C_n = J_a I_n^-1 J_a^T`` with ``J_a = dp(t_a)/dθ``; we report ``sqrt(trace(C_n))`` (m), the
smallest RMS catch-point error an unbiased estimator can reach with those frames.

The measurement model is evaluated along the *actual* camera path (``T_world_cam`` per frame),
the flight (with drag) and its derivatives come from
:func:`~vismanip.estimation.flight_sensitivity.propagate_with_sensitivity`, and the projection
Jacobian is analytic (pinhole; central differences through :meth:`PinholeCamera.project`
when the lens has distortion). A frame contributes only when the ball is in front of the
camera and, with ``require_in_image``, inside the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera.pinhole import PinholeCamera
from ..types import as_vector
from .ballistics import BallisticModel
from .flight_sensitivity import propagate_with_sensitivity

__all__ = ["CatchPointBound", "BallFlight", "CameraPath", "PixelNoise", "pixel_measurements", "catch_point_crb"]


@dataclass(frozen=True)
class CatchPointBound:
    """Cramér-Rao bound of the catch point as frames accumulate.

    Attributes
    ----------
    t_s : (N,) frame times, s, increasing.
    bound_m : (N,) ``sqrt(trace(C_n))`` using the frames up to and including ``t_s[n]``, m
        (inf while the information is singular).
    cov_p : (N, 3, 3) bound ``C_n`` on the catch-point covariance, m^2.
    t_arrival_s : time of the catch point, s.
    p_arrival : (3,) true catch point, world, m.
    used : (N,) True for frames that contributed (ball in front of the camera / in the image).
    fisher : (n, n) Fisher information of all used frames (units of θ = (p0 m, v0 m/s[, k 1/m])).
    """

    t_s: np.ndarray
    bound_m: np.ndarray
    cov_p: np.ndarray
    t_arrival_s: float
    p_arrival: np.ndarray
    used: np.ndarray
    fisher: np.ndarray

    def bound_at(self, t_s: float) -> float:
        """Bound (m) with the frames captured at or before ``t_s`` (s); inf before enough frames."""
        i = int(np.searchsorted(self.t_s, t_s + 1e-12, side="right")) - 1
        return float("inf") if i < 0 else float(self.bound_m[i])

    def bound_before_arrival(self, dt_s: float) -> float:
        """Bound (m) with the frames captured up to ``dt_s`` seconds before arrival."""
        return self.bound_at(self.t_arrival_s - dt_s)


def _as_poses(T_world_cam: np.ndarray, n: int) -> np.ndarray:
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape == (4, 4):
        T = np.broadcast_to(T, (n, 4, 4))
    if T.shape != (n, 4, 4):
        raise ValueError(f"T_world_cam: expected shape ({n}, 4, 4) or (4, 4), got {T.shape}")
    return T


def pixel_measurements(
    p_world: np.ndarray,
    dp_dtheta: np.ndarray,
    T_world_cam: np.ndarray,
    camera: PinholeCamera,
    ball_radius_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]:
    """Pixel measurements of the ball and their Jacobians w.r.t. the trajectory parameters.

    Parameters
    ----------
    p_world : (N, 3) ball centres, world, m.
    dp_dtheta : (N, 3, n) derivatives of ``p_world`` w.r.t. the parameters.
    T_world_cam : (N, 4, 4) optical-camera poses.
    camera : intrinsics.
    ball_radius_m : ball radius, m; when given the image radius ``rho = f R / sqrt(d^2 - R^2)``
        (px, ``f`` the mean focal length) and its Jacobian are returned too.

    Returns
    -------
    uv : (N, 2) centroids, px (NaN behind the camera).
    J_uv : (N, 2, n) their Jacobians, px per parameter unit.
    rho : (N,) image radii, px, or None.
    J_rho : (N, n) their Jacobians, or None.
    z : (N,) depth of the ball in the camera, m.
    """
    P = np.asarray(p_world, dtype=float)
    dP = np.asarray(dp_dtheta, dtype=float)
    n = len(P)
    T = _as_poses(T_world_cam, n)
    Rt = np.transpose(T[:, :3, :3], (0, 2, 1))
    q = np.einsum("nij,nj->ni", Rt, P - T[:, :3, 3])
    dq = np.einsum("nij,njk->nik", Rt, dP)
    z = q[:, 2]
    uv = camera.project(q)
    if camera.has_distortion:
        # d uv / d q by central differences through the full projection
        h = 1e-6 * np.maximum(np.abs(z), 1e-3)
        D = np.empty((n, 2, 3))
        for j in range(3):
            e = np.zeros((n, 3))
            e[:, j] = h
            D[:, :, j] = (camera.project(q + e) - camera.project(q - e)) / (2.0 * h[:, None])
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            D = np.zeros((n, 2, 3))
            D[:, 0, 0] = camera.fx / z
            D[:, 0, 2] = -camera.fx * q[:, 0] / z**2
            D[:, 1, 1] = camera.fy / z
            D[:, 1, 2] = -camera.fy * q[:, 1] / z**2
    J_uv = np.einsum("nij,njk->nik", D, dq)
    rho = J_rho = None
    if ball_radius_m is not None:
        f = 0.5 * (camera.fx + camera.fy)
        R = float(ball_radius_m)
        u = P - T[:, :3, 3]
        d = np.linalg.norm(u, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.sqrt(d**2 - R**2)
            rho = f * R / s
            drho_dd = -f * R * d / s**3
            J_rho = (drho_dd / d)[:, None] * np.einsum("ni,nik->nk", u, dP)
    return uv, J_uv, rho, J_rho, z


@dataclass(frozen=True)
class BallFlight:
    """The true throw: the ball's position ``p0`` (3,, m) and velocity ``v0`` (3,, m/s) at time
    ``t0_s`` (s), world frame, and its gravity and drag ``model`` (None: no drag, g = 9.81 m/s^2)."""

    p0: np.ndarray
    v0: np.ndarray
    t0_s: float = 0.0
    model: BallisticModel | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", as_vector("BallFlight.p0", self.p0, 3, finite=False))
        object.__setattr__(self, "v0", as_vector("BallFlight.v0", self.v0, 3, finite=False))


@dataclass(frozen=True)
class CameraPath:
    """Where the camera was at each frame: capture times ``frame_times_s`` (N,, s), the
    optical-camera poses ``T_world_cam`` (N, 4, 4) at those times (or one (4, 4) pose for a
    fixed camera) and the intrinsics ``camera``."""

    frame_times_s: np.ndarray
    T_world_cam: np.ndarray
    camera: PinholeCamera

    def __post_init__(self) -> None:
        t = np.asarray(self.frame_times_s, dtype=float).reshape(-1)
        object.__setattr__(self, "frame_times_s", t)
        object.__setattr__(self, "T_world_cam", _as_poses(self.T_world_cam, len(t)))


@dataclass(frozen=True)
class PixelNoise:
    """The measurement noise: centroid noise ``sigma_px`` per image axis (px, > 0); with both
    ``ball_radius_m`` (m) and ``sigma_radius_px`` (px, > 0) the apparent radius is a
    measurement too."""

    sigma_px: float
    ball_radius_m: float | None = None
    sigma_radius_px: float | None = None

    def __post_init__(self) -> None:
        if not self.sigma_px > 0:
            raise ValueError(f"PixelNoise.sigma_px must be > 0 px, got {self.sigma_px!r}")
        if (self.ball_radius_m is None) != (self.sigma_radius_px is None):
            raise ValueError("PixelNoise: give both ball_radius_m and sigma_radius_px, or neither")
        if self.sigma_radius_px is not None and not self.sigma_radius_px > 0:
            raise ValueError(f"PixelNoise.sigma_radius_px must be > 0 px, got {self.sigma_radius_px!r}")

    @property
    def uses_radius(self) -> bool:
        """Whether the apparent radius is measured."""
        return self.ball_radius_m is not None and self.sigma_radius_px is not None


def catch_point_crb(
    flight: BallFlight,
    path: CameraPath,
    noise: PixelNoise,
    t_arrival_s: float,
    *,
    estimate_drag: bool = False,
    require_in_image: bool = True,
    step_s: float = 0.025,
) -> CatchPointBound:
    """Cramér-Rao bound of the catch point along a camera path (see module doc).

    Parameters
    ----------
    flight : the true throw (p0, v0 at t0_s, and its ballistic model).
    path : the frames' capture times, the camera poses then, and the intrinsics.
    noise : centroid noise, and optionally the ball radius and its image-radius noise.
    t_arrival_s : time of the catch point, s.
    estimate_drag : treat k as unknown (a nuisance parameter, 7 parameters) instead of known.
    require_in_image : frames whose centroid falls outside the image do not count.
    step_s : node spacing of the drag integration, s.

    Returns
    -------
    CatchPointBound

    Examples
    --------
    A ball thrown toward a fixed camera 3 m away, seen at 50 Hz with 0.5 px noise:

    >>> cam = PinholeCamera.from_fovy(640, 480, 60)
    >>> T = np.eye(4); T[:3, 3] = [0.0, 0.0, -3.0]
    >>> flight = BallFlight([0.0, 0.0, 0.0], [0.5, 3.0, -2.0])
    >>> b = catch_point_crb(flight, CameraPath(np.arange(10) * 0.02, T, cam), PixelNoise(0.5), 0.4)
    >>> bool(b.used.all()), bool(np.isfinite(b.bound_m[-1])), b.fisher.shape
    (True, True, (6, 6))
    """
    p0, v0, t0_s, camera = flight.p0, flight.v0, flight.t0_s, path.camera
    model = flight.model
    sigma_px, ball_radius_m, sigma_radius_px = noise.sigma_px, noise.ball_radius_m, noise.sigma_radius_px
    model = BallisticModel() if model is None else model
    use_radius = noise.uses_radius
    t = path.frame_times_s
    order = np.argsort(t, kind="stable")
    t = t[order]
    T = path.T_world_cam[order]
    n_par = 7 if estimate_drag else 6
    fs = propagate_with_sensitivity(
        p0, v0, model.drag_k, model.gravity, np.r_[t, t_arrival_s], t0_s, step_s=step_s, need_k=estimate_drag
    )
    P, dP = fs.p[:-1], fs.dp[:-1, :, :n_par]
    J_a = fs.dp[-1, :, :n_par]
    uv, J_uv, rho, J_rho, z = pixel_measurements(P, dP, T, camera, ball_radius_m if use_radius else None)
    used = z > 1e-6
    if require_in_image:
        used &= camera.in_image(uv)
    # per-frame information J^T Sigma^-1 J, then cumulative sums over the frames
    info = np.einsum("nik,nil->nkl", J_uv, J_uv) / sigma_px**2
    if use_radius:
        info = info + np.einsum("nk,nl->nkl", J_rho, J_rho) / sigma_radius_px**2
    info[~used] = 0.0
    cum = np.cumsum(info, axis=0)
    N = len(t)
    cov_p, bound = _catch_point_bounds(cum, J_a)
    return CatchPointBound(
        t_s=t,
        bound_m=bound,
        cov_p=cov_p,
        t_arrival_s=float(t_arrival_s),
        p_arrival=fs.p[-1].copy(),
        used=used,
        fisher=cum[-1] if N else np.zeros((n_par, n_par)),
    )


def _catch_point_bounds(cum: np.ndarray, J_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``C_n = J_a I_n^-1 J_a^T`` (N, 3, 3) and ``sqrt(trace(C_n))`` (N,) for the cumulative
    information ``I_n`` (N, n, n); inf while ``I_n`` is singular (a scale-invariant test on the
    information normalised to unit diagonal)."""
    N = len(cum)
    cov_p = np.full((N, 3, 3), np.inf)
    bound = np.full(N, np.inf)
    for i in range(N):
        Ii = cum[i]
        dsc = np.sqrt(np.diag(Ii))
        if np.any(dsc == 0):
            continue
        In = Ii / np.outer(dsc, dsc)
        if np.linalg.cond(In) > 1e13:
            continue
        C = np.linalg.inv(In) / np.outer(dsc, dsc)
        cp = J_a @ C @ J_a.T
        cov_p[i] = cp
        bound[i] = float(np.sqrt(max(0.0, np.trace(cp))))
    return cov_p, bound
