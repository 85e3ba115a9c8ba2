"""Nonlinear ballistic fit with air drag, its covariance and the predicted catch point.

Lecture 000, "3D Monocular Robotic Ball Catching", slide 17/54: the linear estimate
(:mod:`~vismanip.estimation.ballistic_linear`) starts a nonlinear estimation that refines the
trajectory with the observations and a more accurate model (air drag)::

    min_{p0, p0_dot}  sum_k || [x_k^c, y_k^c]^T / z_k^c  -  s_k ||^2,
    p_k^c = R_{c,k}^T (p_k - c_k),
    p_ddot(t) = g - k |p_dot(t)| p_dot(t),

where ``s_k`` are the measured normalised image coordinates of the ball's centroid and
``p_k = p(t_k; p0, p0_dot)`` is integrated numerically
(:func:`~vismanip.estimation.flight_sensitivity.propagate_with_sensitivity`, with analytic
derivatives from the variational equations). The slide's norm is read as the usual sum of
squared reprojection errors; each residual is divided by its noise ``sigma_xy,k`` so that the
minimum is the maximum-likelihood estimate under Gaussian centroid noise. Solved with SciPy's
Levenberg-Marquardt (``scipy.optimize.least_squares``).

Beyond the lecture (additions, each an option):

- the drag constant ``k`` can be estimated too (``fit_drag``), constrained to ``k >= 0`` (a
  bounded trust-region solve): drag never pushes a ball forward, and a fit that would take
  ``k < 0`` stops at ``k = 0`` and says that the data do not determine ``k``
  (:attr:`BallisticEstimate.drag_k_note`), as it does when the standard error of ``k`` exceeds
  ``k``;
- the gravity vector can be estimated too (``fit_gravity``, 3 more parameters): on motion
  capture the world's vertical is rarely exactly gravity's, and a fit with gravity along
  ``-z`` then bends the drag constant to make up for it
  (:attr:`BallisticEstimate.gravity_angle_deg`: the fitted vector's angle from ``-z``);
- the ball's apparent angular radius ``alpha_k`` with a known ball radius ``R`` is a range
  measurement, ``alpha = asin(R / |p_k - c_k|)``, added as residuals
  ``(alpha_hat_k - alpha_k) / sigma_alpha,k`` in the same problem (``use_radius``);
- the covariance of the estimate is the Gauss-Newton one, ``(J^T J)^-1`` of the whitened
  Jacobian (= ``(J^T W J)^-1``, ``W`` the inverse measurement variances), multiplied by the
  residual variance when the noise was not given; :meth:`BallisticEstimate.predict_at` and
  :meth:`BallisticEstimate.predict_plane_crossing` propagate it to the catch point through the
  Jacobian of the prediction.

The same model is fitted to 3-D points (stereo / motion capture) with residuals
``(p_k - x_k) / sigma_m,k``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, leastsq

from ..config import check_choice, check_positive
from ..errors import ConfigError
from .ballistic_linear import LINEAR_WEIGHTINGS, LinearBallisticFit, fit_points_linear, fit_rays_linear
from .ballistics import BallisticModel
from .flight_sensitivity import propagate_with_sensitivity
from .observations import PointObservations, RayObservations, ray_plane_normals

__all__ = [
    "BallisticFitConfig",
    "BallisticEstimate",
    "CatchPointPrediction",
    "refine_rays",
    "refine_points",
    "fit_rays",
    "fit_points",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BallisticFitConfig:
    """Settings of the nonlinear ballistic fit.

    Parameters
    ----------
    fit_drag : also estimate the drag constant k (1/m), starting from the model's value,
        constrained to k >= 0.
    fit_gravity : also estimate the gravity vector (3 components, m/s^2), starting from the
        model's.
    use_radius : use apparent-radius measurements as range residuals (needs ``ball_radius_m``).
    ball_radius_m : ball radius, m (tennis ball 0.0335 m); None disables the radius residuals.
    linear_weighting : weights of the linear start, ``"lecture"`` or ``"none"`` (see
        :mod:`~vismanip.estimation.ballistic_linear`).
    reweight_iterations : re-weighted solves of the linear start.
    step_s : RK4 node spacing of the drag integration, s.
    max_nfev : most residual evaluations of one refinement.
    ftol, xtol, gtol : SciPy least-squares tolerances (relative).
    """

    fit_drag: bool = False
    fit_gravity: bool = False
    use_radius: bool = True
    ball_radius_m: float | None = None
    linear_weighting: str = "lecture"
    reweight_iterations: int = 2
    step_s: float = 0.025
    max_nfev: int = 50
    ftol: float = 1e-10
    xtol: float = 1e-10
    gtol: float = 1e-10

    def __post_init__(self) -> None:
        if self.ball_radius_m is not None:
            check_positive("BallisticFitConfig.ball_radius_m", self.ball_radius_m)
        check_choice("BallisticFitConfig.linear_weighting", self.linear_weighting, LINEAR_WEIGHTINGS)
        if not isinstance(self.reweight_iterations, int) or self.reweight_iterations < 0:
            raise ConfigError(f"BallisticFitConfig.reweight_iterations: expected an integer >= 0, got {self.reweight_iterations!r}")
        check_positive("BallisticFitConfig.step_s", self.step_s)
        if not isinstance(self.max_nfev, int) or self.max_nfev < 1:
            raise ConfigError(f"BallisticFitConfig.max_nfev: expected an integer >= 1, got {self.max_nfev!r}")
        for name in ("ftol", "xtol", "gtol"):
            check_positive(f"BallisticFitConfig.{name}", getattr(self, name))


@dataclass(frozen=True)
class CatchPointPrediction:
    """A predicted ball position with its uncertainty.

    Attributes
    ----------
    success, reason : False (with the reason) when no prediction could be made.
    t_s : time of the prediction, s (the crossing time for a plane).
    p : (3,) position, world, m.
    v : (3,) velocity, world, m/s.
    cov_p : (3, 3) covariance of ``p``, m^2 (includes the crossing-time uncertainty for a plane).
    var_t_s : variance of the crossing time, s^2 (0 for a given time).
    """

    success: bool
    reason: str
    t_s: float
    p: np.ndarray
    v: np.ndarray
    cov_p: np.ndarray
    var_t_s: float = 0.0

    @property
    def std_m(self) -> float:
        """``sqrt(trace(cov_p))``, m: the RMS position error the covariance predicts."""
        return float(math.sqrt(max(0.0, float(np.trace(self.cov_p)))))


def _no_prediction(reason: str) -> CatchPointPrediction:
    nan3 = np.full(3, np.nan)
    return CatchPointPrediction(
        success=False, reason=reason, t_s=float("nan"), p=nan3, v=nan3.copy(), cov_p=np.full((3, 3), np.nan), var_t_s=float("nan")
    )


@dataclass(frozen=True)
class BallisticEstimate:
    """Estimated ball trajectory.

    Attributes
    ----------
    p0, v0 : (3,) world position (m) and velocity (m/s) at ``t0_s``.
    t0_s : reference time, s.
    drag_k : drag constant used or fitted (>= 0 when fitted), 1/m.
    gravity : (3,) world gravity (given, or fitted with ``fit_gravity``), m/s^2.
    covariance : (n, n) covariance of ``(p0, v0[, k][, g])`` (n = 6, + 1 with ``fit_drag``,
        + 3 with ``fit_gravity``); units m, m/s, 1/m, m/s^2.
    success, reason : outcome of the fit.
    residual_rms : RMS over the observations of the centroid error norm: normalised image
        units (≈ rad) for rays, m for points.
    radius_rms_rad : RMS of the apparent-radius residuals, rad (NaN when not used).
    n_obs : number of observations.
    nfev : residual evaluations.
    fit_drag : whether k was estimated.
    fit_gravity : whether the gravity vector was estimated.
    drag_k_at_bound : the fitted k stopped at its bound 0 (the data would take k < 0).
    covariance_scaled : True when the noise was unknown and the covariance was scaled by the
        residual variance.
    step_s : drag-integration node spacing, s.
    linear : the linear start, when the fit began with one.
    converged : the least-squares tolerances were met (False: stopped at ``max_nfev``; the
        estimate is still usable and ``reason`` says so).
    chi2 : sum of the squared whitened residuals (a chi-square with ``dof`` degrees of freedom
        when the noise was given).
    dof : residuals minus parameters.
    """

    p0: np.ndarray
    v0: np.ndarray
    t0_s: float
    drag_k: float
    gravity: np.ndarray
    covariance: np.ndarray
    success: bool
    reason: str = ""
    residual_rms: float = float("nan")
    radius_rms_rad: float = float("nan")
    n_obs: int = 0
    nfev: int = 0
    fit_drag: bool = False
    covariance_scaled: bool = False
    step_s: float = 0.025
    linear: LinearBallisticFit | None = field(default=None, repr=False)
    converged: bool = False
    chi2: float = float("nan")
    dof: int = 0
    fit_gravity: bool = False
    drag_k_at_bound: bool = False

    @property
    def n_params(self) -> int:
        return 6 + int(self.fit_drag) + 3 * int(self.fit_gravity)

    @property
    def x(self) -> np.ndarray:
        """Parameter vector ``(p0, v0[, k][, g])``."""
        return np.r_[self.p0, self.v0, [self.drag_k] if self.fit_drag else [], self.gravity if self.fit_gravity else []]

    def _std(self, i: int) -> float:
        c = float(self.covariance[i, i]) if self.covariance.shape[0] > i else float("nan")
        return math.sqrt(c) if c >= 0 else float("nan")

    @property
    def drag_k_std(self) -> float:
        """Standard error of the fitted k, 1/m (NaN when k was not fitted)."""
        return self._std(6) if self.fit_drag else float("nan")

    @property
    def drag_k_note(self) -> str:
        """Why these data do not determine the fitted k ("" when they do, or k was not fitted):
        k stopped at its bound 0, or its standard error exceeds its value.

        >>> est = BallisticEstimate(p0=np.zeros(3), v0=np.ones(3), t0_s=0.0, drag_k=0.004, gravity=np.r_[0, 0, -9.81],
        ...                         covariance=np.diag([1.0] * 6 + [0.01**2]), success=True, fit_drag=True)
        >>> est.drag_k_note
        'k = 0.0040 ± 0.0100 1/m: its standard error exceeds its value, so these data do not determine k'
        """
        if not (self.fit_drag and self.success):
            return ""
        if self.drag_k_at_bound:
            return "k stopped at its bound 0 (these data would take k < 0, which no drag does): they do not determine k"
        std = self.drag_k_std
        if not std <= self.drag_k:
            return f"k = {self.drag_k:.4f} ± {std:.4f} 1/m: its standard error exceeds its value, so these data do not determine k"
        return ""

    @property
    def gravity_angle_deg(self) -> float:
        """Angle between :attr:`gravity` and the world's -z, degrees.

        >>> est = BallisticEstimate(p0=np.zeros(3), v0=np.zeros(3), t0_s=0.0, drag_k=0.0, gravity=np.r_[0.0, 1.0, -1.0],
        ...                         covariance=np.eye(6), success=True)
        >>> print(f"{est.gravity_angle_deg:.1f}")
        45.0
        """
        g = np.asarray(self.gravity, dtype=float)
        n = float(np.linalg.norm(g))
        return float(np.degrees(np.arccos(np.clip(-g[2] / n, -1.0, 1.0)))) if n > 0 else float("nan")

    @property
    def gravity_std(self) -> np.ndarray:
        """(3,) standard errors of the fitted gravity vector, m/s^2 (NaN when not fitted)."""
        if not self.fit_gravity:
            return np.full(3, np.nan)
        i = 6 + int(self.fit_drag)
        return np.array([self._std(i + j) for j in range(3)])

    def model(self) -> BallisticModel:
        """The fitted flight as a :class:`BallisticModel` (``drag_k`` clipped at 0)."""
        return BallisticModel(drag_k=max(0.0, float(self.drag_k)), gravity=tuple(float(g) for g in self.gravity))

    def _flight(self, times_s: np.ndarray):
        return propagate_with_sensitivity(
            self.p0, self.v0, self.drag_k, self.gravity, times_s, self.t0_s,
            step_s=self.step_s, need_k=self.fit_drag, need_g=self.fit_gravity,
        )

    def predict(self, times_s: np.ndarray | float) -> np.ndarray:
        """Positions (N, 3) (or (3,) for a scalar time) at ``times_s`` (s), world, m."""
        scalar = np.ndim(times_s) == 0
        P = self._flight(np.atleast_1d(np.asarray(times_s, dtype=float))).p
        return P[0] if scalar else P

    def predict_at(self, t_s: float) -> CatchPointPrediction:
        """Position at time ``t_s`` with its covariance ``J_t C J_t^T``, ``J_t = dp(t)/d(p0, v0[, k])``."""
        if not self.success:
            return _no_prediction(f"no estimate: {self.reason}")
        fs = self._flight(np.array([float(t_s)]))
        J = fs.dp[0][:, _theta_columns(self.fit_drag, self.fit_gravity)]
        return CatchPointPrediction(
            success=True, reason="", t_s=float(t_s), p=fs.p[0], v=fs.v[0], cov_p=J @ self.covariance @ J.T, var_t_s=0.0
        )

    def predict_plane_crossing(
        self,
        point: np.ndarray,
        normal: np.ndarray,
        *,
        after_s: float | None = None,
        horizon_s: float = 3.0,
        sample_s: float = 0.005,
    ) -> CatchPointPrediction:
        """Where and when the ball first crosses a plane, moving against its normal.

        Parameters
        ----------
        point : (3,) a point of the plane, world, m.
        normal : (3,) plane normal (need not be unit), world; the ball crosses from the
            positive side ``n . (p - point) > 0`` to the negative one.
        after_s : search from this time, s (default ``t0_s``).
        horizon_s : search up to ``after_s + horizon_s``, s.
        sample_s : sampling interval of the search, s (then refined by Newton's method).

        Returns
        -------
        CatchPointPrediction
            With ``cov_p`` from the implicit-function Jacobian:
            ``dt*/dθ = -n^T dp/dθ / (n^T v)``, ``dp*/dθ = dp/dθ + v dt*/dθ``.
        """
        if not self.success:
            return _no_prediction(f"no estimate: {self.reason}")
        point = np.asarray(point, dtype=float).reshape(3)
        n = np.asarray(normal, dtype=float).reshape(3)
        if np.linalg.norm(n) == 0:
            raise ValueError("predict_plane_crossing: normal has zero length")
        n = n / np.linalg.norm(n)
        t_start = self.t0_s if after_s is None else float(after_s)
        ts = np.arange(t_start, t_start + horizon_s + sample_s, sample_s)
        P = self.predict(ts)
        s = (P - point) @ n
        cross = np.where((s[:-1] > 0) & (s[1:] <= 0))[0]
        if len(cross) == 0:
            return _no_prediction(f"the ball does not cross the plane within {horizon_s} s")
        i = int(cross[0])
        t = float(ts[i] + sample_s * s[i] / (s[i] - s[i + 1]))
        for _ in range(5):  # Newton on n . (p(t) - point) = 0
            fs = self._flight(np.array([t]))
            sv = float(fs.v[0] @ n)
            if sv == 0.0:
                break
            dt = float((fs.p[0] - point) @ n) / sv
            t -= dt
            if abs(dt) < 1e-12:
                break
        fs = self._flight(np.array([t]))
        p, v = fs.p[0], fs.v[0]
        J = fs.dp[0][:, _theta_columns(self.fit_drag, self.fit_gravity)]
        nv = float(n @ v)
        if abs(nv) < 1e-12:
            return _no_prediction("the ball grazes the plane (velocity parallel to it)")
        Jt = -(n @ J) / nv  # (n_params,)
        Jp = J + np.outer(v, Jt)
        return CatchPointPrediction(
            success=True, reason="", t_s=t, p=p, v=v, cov_p=Jp @ self.covariance @ Jp.T, var_t_s=float(Jt @ self.covariance @ Jt)
        )


def _theta_columns(fit_drag: bool, fit_gravity: bool) -> slice | list[int]:
    """The columns of the flight's sensitivities (p0 0-2, v0 3-5, k 6, g 7-9) that are fitted.

    A slice where the columns are contiguous (no gravity fit): the same strided view, and so the
    same floating-point results to the last bit, as before the gravity fit existed."""
    if not fit_gravity:
        return slice(0, 6 + int(fit_drag))
    return list(range(6)) + ([6] if fit_drag else []) + [7, 8, 9]


# ---------------------------------------------------------------------------------- problems
class _Problem:
    """Whitened residuals and Jacobian of one fit, with the last evaluation cached so that
    SciPy's separate ``fun`` and ``jac`` calls integrate the flight once."""

    def __init__(self, t_s: np.ndarray, t0: float, model: BallisticModel, fit_drag: bool, step_s: float,
                 fit_gravity: bool = False):
        self.t_s = t_s
        self.t0 = t0
        self.g = np.asarray(model.gravity, dtype=float)
        self.k_fixed = float(model.drag_k)
        self.fit_drag = fit_drag
        self.fit_gravity = fit_gravity
        self.cols = _theta_columns(fit_drag, fit_gravity)
        self.n_params = 6 + int(fit_drag) + 3 * int(fit_gravity)
        self.step_s = step_s
        self._key: bytes | None = None
        self._r: np.ndarray | None = None
        self._J: np.ndarray | None = None

    def _k(self, x: np.ndarray) -> float:
        return float(x[6]) if self.fit_drag else self.k_fixed

    def _g(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[self.n_params - 3:], dtype=float) if self.fit_gravity else self.g

    def flight(self, x: np.ndarray):
        return propagate_with_sensitivity(
            x[:3], x[3:6], self._k(x), self._g(x), self.t_s, self.t0, step_s=self.step_s, need_k=self.fit_drag,
            need_g=self.fit_gravity,
        )

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def behind(self, x: np.ndarray) -> int:
        """Number of observations whose fitted position is behind the camera (rays only)."""
        return 0

    def _cached(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = np.asarray(x, dtype=float).tobytes()
        if key != self._key:
            self._r, self._J = self.evaluate(np.asarray(x, dtype=float))
            self._key = key
        return self._r, self._J

    def fun(self, x: np.ndarray) -> np.ndarray:
        return self._cached(x)[0]

    def jac(self, x: np.ndarray) -> np.ndarray:
        return self._cached(x)[1]


class _RayProblem(_Problem):
    """Normalised image-plane residuals (slide 17/54) and optional apparent-radius residuals."""

    def __init__(self, obs: RayObservations, t0: float, model: BallisticModel, config: BallisticFitConfig, fit_drag: bool):
        super().__init__(obs.t_s, t0, model, fit_drag, config.step_s, config.fit_gravity)
        n = len(obs)
        if obs.R_world_cam is not None:
            self.Rt = np.transpose(obs.R_world_cam, (0, 2, 1)).copy()  # R_cam_world per frame
        else:
            # virtual camera looking along r_k: rows n1, n2, r (right-handed since n1 x n2 = r)
            self.Rt = np.concatenate([ray_plane_normals(obs.directions), obs.directions[:, None, :]], axis=1)
        self.c = obs.origins
        self.s = obs.measured_xy()
        self.sigma = obs.sigma_xy if obs.sigma_xy is not None else np.ones(n)
        self.noise_known = obs.sigma_xy is not None
        self.use_radius = bool(config.use_radius and config.ball_radius_m is not None and obs.has_radius)
        if self.use_radius:
            self.R_ball = float(config.ball_radius_m)
            self.rad_idx = np.where(~np.isnan(obs.angular_radius_rad))[0]
            self.alpha = obs.angular_radius_rad[self.rad_idx]
            self.sigma_alpha = obs.sigma_angular_radius_rad[self.rad_idx]
        self.n = n

    def predict_xy(self, P: np.ndarray, dP: np.ndarray | None):
        q = np.einsum("nij,nj->ni", self.Rt, P - self.c)
        self._qz = q[:, 2]
        qz = np.maximum(q[:, 2], 1e-9)
        xy = q[:, :2] / qz[:, None]
        if dP is None:
            return xy, None
        dq = np.einsum("nij,njk->nik", self.Rt, dP)  # (n, 3, p)
        dxy = (dq[:, :2, :] - xy[:, :, None] * dq[:, 2:3, :]) / qz[:, None, None]
        return xy, dxy

    def predict_alpha(self, P: np.ndarray, dP: np.ndarray | None):
        u = P[self.rad_idx] - self.c[self.rad_idx]
        d = np.linalg.norm(u, axis=1)
        ratio = np.minimum(self.R_ball / d, 1.0 - 1e-12)
        alpha = np.arcsin(ratio)
        if dP is None:
            return alpha, None
        # d alpha / d p = -R / (d^2 sqrt(1 - (R/d)^2)) * u^T / d
        coef = -self.R_ball / (d**2 * np.sqrt(1.0 - ratio**2)) / d
        dalpha = coef[:, None] * np.einsum("ni,nik->nk", u, dP[self.rad_idx])
        return alpha, dalpha

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fs = self.flight(x)
        dP = fs.dp[:, :, self.cols]
        xy, dxy = self.predict_xy(fs.p, dP)
        self._e_xy = xy - self.s
        r = (self._e_xy / self.sigma[:, None]).reshape(-1)
        J = (dxy / self.sigma[:, None, None]).reshape(-1, self.n_params)
        if self.use_radius:
            a, da = self.predict_alpha(fs.p, dP)
            self._e_alpha = a - self.alpha
            r = np.concatenate([r, (a - self.alpha) / self.sigma_alpha])
            J = np.concatenate([J, da / self.sigma_alpha[:, None]], axis=0)
        return r, J

    def behind(self, x: np.ndarray) -> int:
        self._cached(x)
        return int(np.sum(self._qz <= 0.0))

    def rms(self, x: np.ndarray) -> tuple[float, float]:
        self._cached(x)
        rms = float(np.sqrt(np.mean(np.sum(self._e_xy**2, axis=1))))
        rms_a = float(np.sqrt(np.mean(self._e_alpha**2))) if self.use_radius else float("nan")
        return rms, rms_a


class _PointProblem(_Problem):
    """3-D position residuals ``(p_k - x_k) / sigma_m,k``."""

    def __init__(self, obs: PointObservations, t0: float, model: BallisticModel, config: BallisticFitConfig, fit_drag: bool):
        super().__init__(obs.t_s, t0, model, fit_drag, config.step_s, config.fit_gravity)
        self.x_meas = obs.points
        self.sigma = obs.sigma_m if obs.sigma_m is not None else np.ones(len(obs))
        self.noise_known = obs.sigma_m is not None

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fs = self.flight(x)
        self._e = fs.p - self.x_meas
        r = (self._e / self.sigma[:, None]).reshape(-1)
        J = (fs.dp[:, :, self.cols] / self.sigma[:, None, None]).reshape(-1, self.n_params)
        return r, J

    def rms(self, x: np.ndarray) -> tuple[float, float]:
        self._cached(x)
        return float(np.sqrt(np.mean(np.sum(self._e**2, axis=1)))), float("nan")


def _initial_x(p0, v0, k: float, fit_drag: bool, g: np.ndarray | None = None) -> np.ndarray:
    """The start ``(p0, v0[, k][, g])``; a fitted k starts inside its bound k >= 0."""
    x = np.r_[np.asarray(p0, dtype=float).reshape(3), np.asarray(v0, dtype=float).reshape(3)]
    return np.r_[x, [max(float(k), 0.0)] if fit_drag else [], [] if g is None else np.asarray(g, dtype=float).reshape(3)]


def _not_started(
    problem: _Problem, p0: np.ndarray, v0: np.ndarray, drag_k: float, reason: str, n_obs: int, linear
) -> BallisticEstimate:
    """The failed estimate of a fit that could not start (``reason``), at its start values."""
    return BallisticEstimate(
        p0=p0,
        v0=v0,
        t0_s=problem.t0,
        drag_k=drag_k,
        gravity=problem.g,
        covariance=np.full((problem.n_params,) * 2, np.nan),
        success=False,
        reason=reason,
        n_obs=n_obs,
        fit_drag=problem.fit_drag,
        fit_gravity=problem.fit_gravity,
        step_s=problem.step_s,
        linear=linear,
    )


def _gauss_newton_covariance(J: np.ndarray) -> tuple[np.ndarray, bool]:
    """Gauss-Newton covariance ``(J^T W J)^-1`` of the whitened problem (residuals divided by
    sigma; ``J`` (m, n) its Jacobian), inverted after scaling to unit diagonal so that the
    singularity test is unit-free; the pseudo-inverse and True when it is singular."""
    JtJ = J.T @ J
    dsc = np.sqrt(np.diag(JtJ))
    singular = bool(np.any(~np.isfinite(dsc)) or np.any(dsc == 0))
    if not singular:
        In = JtJ / np.outer(dsc, dsc)
        singular = bool(np.linalg.cond(In) > 1e14)
    if singular:
        return np.linalg.pinv(JtJ), True
    return np.linalg.inv(In) / np.outer(dsc, dsc), False


@dataclass(frozen=True)
class _LMResult:
    """What :func:`_solve` reads of a solve (the fields of SciPy's ``OptimizeResult`` it uses)."""

    x: np.ndarray
    status: int
    nfev: int
    message: str
    active_mask: np.ndarray


# MINPACK's info codes as least_squares reports them (scipy.optimize._lsq.least_squares:
# FROM_MINPACK_TO_COMMON; 6-8, tolerances too small to improve, as "ftol" there never occur)
_MINPACK_STATUS = {0: -1, 1: 2, 2: 3, 3: 4, 4: 1, 5: 0, 6: 2, 7: 3, 8: 1}
_STATUS_MESSAGE = {-1: "improper input parameters", 0: "the maximum number of function evaluations is exceeded",
                   1: "gtol termination condition is satisfied", 2: "ftol termination condition is satisfied",
                   3: "xtol termination condition is satisfied", 4: "both ftol and xtol termination conditions are satisfied"}


def _levenberg_marquardt(problem: _Problem, x0: np.ndarray, config: BallisticFitConfig) -> _LMResult:
    """MINPACK's ``lmder`` through :func:`scipy.optimize.leastsq`: the same call, with the same
    settings (factor 100, scaling by the Jacobian's columns, the tolerances, at most
    ``max_nfev`` evaluations), that ``least_squares(method="lm", x_scale="jac")`` makes, without
    its per-evaluation wrappers (~0.5 ms of a frame's refinement; issue 17)."""
    x, _, info, _, ier = leastsq(problem.fun, np.array(x0, dtype=float), Dfun=problem.jac, full_output=True,
                                 ftol=config.ftol, xtol=config.xtol, gtol=config.gtol, maxfev=config.max_nfev)
    status = _MINPACK_STATUS.get(int(ier), -1)
    return _LMResult(x=np.asarray(x, dtype=float), status=status, nfev=int(info["nfev"]), message=_STATUS_MESSAGE[status],
                     active_mask=np.zeros(len(x0), dtype=int))


def _least_squares(problem: _Problem, x0: np.ndarray, config: BallisticFitConfig):
    """SciPy's solve of ``problem`` from ``x0``: Levenberg-Marquardt, or with a fitted k the
    bounded trust-region method (k >= 0; Levenberg-Marquardt takes no bounds)."""
    if not problem.fit_drag:
        return _levenberg_marquardt(problem, x0, config)
    lower = np.full(problem.n_params, -np.inf)
    lower[6] = 0.0
    return least_squares(problem.fun, x0, jac=problem.jac, method="trf", bounds=(lower, np.inf), x_scale="jac",
                         ftol=config.ftol, xtol=config.xtol, gtol=config.gtol, max_nfev=config.max_nfev)


def _solve(problem: _Problem, x0: np.ndarray, config: BallisticFitConfig, n_obs: int, linear) -> BallisticEstimate:
    if not np.all(np.isfinite(x0)):
        nan3 = np.full(3, np.nan)
        return _not_started(problem, nan3, np.full(3, np.nan), problem.k_fixed, "initial estimate is not finite", n_obs, linear)
    m = len(problem.fun(x0))
    if m < problem.n_params:
        why = f"need at least {problem.n_params} residuals, got {m}"
        return _not_started(problem, x0[:3], x0[3:6], problem._k(x0), why, n_obs, linear)
    sol = _least_squares(problem, x0, config)
    x = sol.x.copy()
    at_bound = bool(problem.fit_drag and sol.active_mask[6] != 0)
    if at_bound:
        x[6] = 0.0  # on its bound (the trust-region method stops a hair inside it)
    r, J = problem._cached(x)
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(r)))
    # status 0: stopped at max_nfev; the iterate is still the best one found (used as is by the
    # frame-by-frame estimator, which continues from it at the next frame)
    converged = bool(sol.status > 0)
    success = finite and sol.status >= 0
    if not finite:
        reason = f"least squares diverged: {sol.message}"
    elif not converged:
        reason = f"not converged after {sol.nfev} evaluations (max_nfev)"
    else:
        reason = ""
    dof = m - problem.n_params
    cov, singular = _gauss_newton_covariance(J)
    if singular and success:
        success, reason = False, "singular information matrix: the trajectory is not observable from these data"
    scaled = not problem.noise_known
    if scaled:
        cov = cov * (float(r @ r) / dof if dof > 0 else float("nan"))
    rms, rms_a = problem.rms(x)
    behind = problem.behind(x)
    if success and behind:
        success, reason = False, f"the fitted trajectory is behind the camera on {behind} of {n_obs} observations"
    if not success:
        log.debug("ballistic fit failed: %s", reason)
    return BallisticEstimate(
        p0=x[:3].copy(),
        v0=x[3:6].copy(),
        t0_s=problem.t0,
        drag_k=problem._k(x),
        gravity=problem._g(x).copy(),
        covariance=cov,
        success=success,
        reason=reason,
        residual_rms=rms,
        radius_rms_rad=rms_a,
        n_obs=n_obs,
        nfev=int(sol.nfev),
        fit_drag=problem.fit_drag,
        covariance_scaled=scaled,
        step_s=problem.step_s,
        linear=linear,
        converged=converged,
        chi2=float(r @ r),
        dof=int(dof),
        fit_gravity=problem.fit_gravity,
        drag_k_at_bound=at_bound,
    )


def _config(config: BallisticFitConfig | None) -> BallisticFitConfig:
    if config is None:
        return BallisticFitConfig()
    if not isinstance(config, BallisticFitConfig):
        raise TypeError(f"config: expected a BallisticFitConfig, got {type(config).__name__}")
    return config


def refine_rays(
    obs: RayObservations,
    p0: np.ndarray,
    v0: np.ndarray,
    t0_s: float,
    model: BallisticModel | None = None,
    config: BallisticFitConfig | None = None,
    *,
    drag_k0: float | None = None,
    linear: LinearBallisticFit | None = None,
) -> BallisticEstimate:
    """Nonlinear refinement (slide 17/54) from the initial state ``(p0, v0)`` at ``t0_s``.

    Parameters
    ----------
    obs : rays (and optional apparent radii), world frame.
    p0, v0 : (3,) initial position (m) and velocity (m/s) at ``t0_s`` (s).
    model : gravity and the drag constant (fixed, or the start of k when ``config.fit_drag``).
    config : fit settings.
    drag_k0 : start value of k when fitting it (default ``model.drag_k``), 1/m.
    linear : the linear fit that gave the start, kept in the result.
    """
    model = BallisticModel() if model is None else model
    config = _config(config)
    problem = _RayProblem(obs, float(t0_s), model, config, config.fit_drag)
    k0 = model.drag_k if drag_k0 is None else float(drag_k0)
    return _solve(problem, _initial_x(p0, v0, k0, config.fit_drag, problem.g if config.fit_gravity else None),
                  config, len(obs), linear)


def refine_points(
    obs: PointObservations,
    p0: np.ndarray,
    v0: np.ndarray,
    t0_s: float,
    model: BallisticModel | None = None,
    config: BallisticFitConfig | None = None,
    *,
    drag_k0: float | None = None,
    linear: LinearBallisticFit | None = None,
) -> BallisticEstimate:
    """Nonlinear fit of the drag model to 3-D points from ``(p0, v0)`` at ``t0_s``; see :func:`refine_rays`."""
    model = BallisticModel() if model is None else model
    config = _config(config)
    problem = _PointProblem(obs, float(t0_s), model, config, config.fit_drag)
    k0 = model.drag_k if drag_k0 is None else float(drag_k0)
    return _solve(problem, _initial_x(p0, v0, k0, config.fit_drag, problem.g if config.fit_gravity else None),
                  config, len(obs), linear)


def _from_linear_failure(lin: LinearBallisticFit, model: BallisticModel, config: BallisticFitConfig, n: int) -> BallisticEstimate:
    npar = 6 + int(config.fit_drag) + 3 * int(config.fit_gravity)
    return BallisticEstimate(
        p0=lin.p0,
        v0=lin.v0,
        t0_s=lin.t0_s,
        drag_k=model.drag_k,
        gravity=np.asarray(model.gravity, dtype=float),
        covariance=np.full((npar, npar), np.nan),
        success=False,
        reason=f"linear start failed: {lin.reason}",
        n_obs=n,
        fit_drag=config.fit_drag,
        fit_gravity=config.fit_gravity,
        step_s=config.step_s,
        linear=lin,
    )


def fit_rays(
    obs: RayObservations,
    model: BallisticModel | None = None,
    config: BallisticFitConfig | None = None,
    *,
    t0_s: float | None = None,
) -> BallisticEstimate:
    """Linear estimate (slides 15-16/54) followed by the nonlinear refinement (slide 17/54).

    Parameters
    ----------
    obs : rays (and optional apparent radii), world frame.
    model : gravity and drag constant (fixed unless ``config.fit_drag``); also the drag
        constant of the linear weights.
    config : fit settings.
    t0_s : reference time of ``(p0, v0)``, s; default the first observation's time.
    """
    model = BallisticModel() if model is None else model
    config = _config(config)
    lin = fit_rays_linear(
        obs, model, t0_s=t0_s, weighting=config.linear_weighting,
        ball_radius_m=config.ball_radius_m if config.use_radius else None,
        reweight_iterations=config.reweight_iterations,
    )
    if not lin.success:
        return _from_linear_failure(lin, model, config, len(obs))
    return refine_rays(obs, lin.p0, lin.v0, lin.t0_s, model, config, linear=lin)


def fit_points(
    obs: PointObservations,
    model: BallisticModel | None = None,
    config: BallisticFitConfig | None = None,
    *,
    t0_s: float | None = None,
) -> BallisticEstimate:
    """Linear drag-free fit to 3-D points followed by the nonlinear drag fit."""
    model = BallisticModel() if model is None else model
    config = _config(config)
    lin = fit_points_linear(obs, model, t0_s=t0_s)
    if not lin.success:
        return _from_linear_failure(lin, model, config, len(obs))
    return refine_points(obs, lin.p0, lin.v0, lin.t0_s, model, config, linear=lin)
