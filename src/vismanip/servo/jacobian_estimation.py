"""On-line estimation of the image Jacobian by exponentially weighted recursive least squares.

Reference: Deguchi, Sakurai, Ushida (papers/002), Sec. II-C, eqs. 7-9, after Hosoda & Asada,
"Versatile visual servoing without knowledge of true Jacobian", IROS 1994 (the paper's [7]);
Sec. III, Case 2: "for 1.0 [sec] before the ball was thrown, the arm was moved randomly".

With the sampling period small enough for J to be constant within it, eq. 3 is digitised as
``Delta_u(k) = J(k) Delta_theta(k)`` (eq. 7), and J is estimated from these increments by the
iterative exponentially weighted least squares of eqs. 8-9 (:func:`rls_step`, with the
equations; :class:`JacobianRLS` keeps the estimate). :func:`random_excitation` gives the
random arm motion that excites it before the throw.

Two safeguards the paper does not mention and the field uses (choices of ours, both
switchable): updates with ``|Delta_theta|`` below ``min_dtheta_norm`` are skipped (no
information, and with rho < 1 W would otherwise grow as rho^-k while the arm is still:
"covariance wind-up"), and W is rescaled when its trace exceeds ``max_trace``.

Units: Delta_theta in rad, Delta_u in px, J in px/rad, W in 1/rad^2.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..config import check_choice, check_nonnegative, check_positive, check_range

__all__ = [
    "JacobianRLSConfig",
    "JacobianUpdate",
    "JacobianRLS",
    "rls_step",
    "ExcitationConfig",
    "ExcitationProfile",
    "random_excitation",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class JacobianRLSConfig:
    """Settings of the recursive estimator of eqs. 8-9.

    Parameters
    ----------
    rho : forgetting factor, 0 < rho <= 1 (eqs. 8-9).
    initial_w : W(0) = initial_w * I, 1/rad^2: the confidence in the initial guess J(0)
        (large: the first samples overwrite it).
    gain_form : "standard" (W(k-1) in eq. 8: exact exponentially weighted least squares) or
        "as_printed" (W(k) in eq. 8, as the text prints it). See :func:`rls_step`.
    min_dtheta_norm : updates with ``|Delta_theta| < min_dtheta_norm`` (rad) are skipped; 0
        to update on every sample.
    max_trace : W is scaled down to this trace (1/rad^2) if it grows above it; inf to never.
    """

    rho: float = 0.95
    initial_w: float = 1.0e4
    gain_form: Literal["standard", "as_printed"] = "standard"
    min_dtheta_norm: float = 1.0e-5
    max_trace: float = 1.0e8

    def __post_init__(self) -> None:
        if not 0.0 < self.rho <= 1.0:
            raise ValueError(f"JacobianRLSConfig.rho: expected a value in (0, 1], got {self.rho!r}")
        check_positive("JacobianRLSConfig.initial_w", self.initial_w)
        check_choice("JacobianRLSConfig.gain_form", self.gain_form, ("standard", "as_printed"))
        check_nonnegative("JacobianRLSConfig.min_dtheta_norm", self.min_dtheta_norm)
        check_positive("JacobianRLSConfig.max_trace", self.max_trace)


@dataclass(frozen=True)
class JacobianUpdate:
    """Outcome of one estimator step.

    Attributes
    ----------
    updated : whether J and W changed.
    reason : why not, when ``updated`` is False ("" otherwise).
    prediction_error : (m,) ``Delta_u - J^(k-1) Delta_theta`` before the update, px (NaN
        when the sample was rejected for non-finite values).
    """

    updated: bool
    reason: str
    prediction_error: np.ndarray


def rls_step(
    J: np.ndarray,
    W: np.ndarray,
    dtheta: np.ndarray,
    du: np.ndarray,
    rho: float,
    gain_form: Literal["standard", "as_printed"] = "standard",
) -> tuple[np.ndarray, np.ndarray]:
    """One step of eqs. 8-9 on plain arrays (no checks beyond shapes).

    J is estimated by the iterative exponentially weighted least squares::

        J^(k) = J^(k-1) + {Delta_u(k) - J^(k-1) Delta_theta(k)} Delta_theta(k)^T W / (rho + Delta_theta(k)^T W Delta_theta(k))   (eq. 8)

        W(k) = (1/rho) { W(k-1) - W(k-1) Delta_theta Delta_theta^T W(k-1) / (rho + Delta_theta^T W(k-1) Delta_theta) }          (eq. 9)

    with ``0 < rho <= 1`` (smaller rho: less sensitive to the past).

    On the W of eq. 8. The text prints W(k) there, the matrix *after* the update of eq. 9. The
    exponentially weighted least-squares estimate - the minimiser of
    ``sum_i rho^(k-i) |Delta_u(i) - J Delta_theta(i)|^2`` plus the prior - is reached with
    ``W(k-1)`` in eq. 8 (Hosoda & Asada's form, and standard RLS: the gain
    ``W(k-1) dth / (rho + dth^T W(k-1) dth)`` equals ``W(k) dth``). We take that reading by
    default (``gain_form="standard"``; a test checks it against the batch weighted
    least-squares solution) and keep the literal one as ``gain_form="as_printed"``, which only
    shrinks each correction (by the factor ``(rho + s) / (rho + s + s')``) and still converges,
    more slowly.

    Parameters
    ----------
    J : (m, n) previous estimate J^(k-1), px/rad.
    W : (n, n) previous weight matrix W(k-1), 1/rad^2 (symmetric positive definite).
    dtheta : (n,) Delta_theta(k), rad.
    du : (m,) Delta_u(k), px.
    rho : forgetting factor in (0, 1].
    gain_form : which W enters eq. 8 (see above).

    Returns
    -------
    J_new : (m, n) J^(k).
    W_new : (n, n) W(k).

    Examples
    --------
    >>> J, W = rls_step(np.zeros((1, 2)), np.eye(2), np.array([1.0, 0.0]), np.array([3.0]), rho=1.0)
    >>> J, W
    (array([[1.5, 0. ]]), array([[0.5, 0. ],
           [0. , 1. ]]))
    """
    Wd = W @ dtheta                                   # W(k-1) Delta_theta
    denom_prev = rho + float(dtheta @ Wd)             # rho + Delta_theta^T W(k-1) Delta_theta
    W_new = (W - np.outer(Wd, Wd) / denom_prev) / rho  # eq. 9
    W_new = 0.5 * (W_new + W_new.T)                   # keep it symmetric against round-off
    innovation = du - J @ dtheta                      # Delta_u(k) - J^(k-1) Delta_theta(k)
    if gain_form == "standard":
        gain = Wd / denom_prev                        # eq. 8 with W(k-1) (= W(k) Delta_theta)
    else:
        Wd_new = W_new @ dtheta                       # eq. 8 literally, with W(k)
        gain = Wd_new / (rho + float(dtheta @ Wd_new))
    J_new = J + np.outer(innovation, gain)            # eq. 8 (W symmetric: dth^T W = (W dth)^T)
    return J_new, W_new


class JacobianRLS:
    """Recursive estimator of the image Jacobian ``J`` (m, n) from (Delta_theta, Delta_u).

    Parameters
    ----------
    m : number of image features (6 in eq. 1).
    n : number of joints (7).
    config : estimator settings.
    J0 : (m, n) initial guess, px/rad (zeros when None).

    Notes
    -----
    Feed it the joint increment and the feature increment over the *same* interval: e.g.
    between two consecutive camera frames, ``Delta_theta = theta(t_k) - theta(t_{k-1})`` at
    the frames' capture times and ``Delta_u = u(k) - u(k-1)``.

    Examples
    --------
    Two independent increments of a (1, 2) Jacobian [[1, 2]]; the prior ``W(0) = 1e4 I`` still
    weighs 1 % against them:

    >>> est = JacobianRLS(1, 2, JacobianRLSConfig(rho=1.0))
    >>> for dth in ([0.1, 0.0], [0.0, 0.1]):
    ...     _ = est.update(np.array(dth), np.array([[1.0, 2.0]]) @ np.array(dth))
    >>> np.round(est.J, 3), est.n_updates
    (array([[0.99, 1.98]]), 2)
    """

    def __init__(self, m: int, n: int, config: JacobianRLSConfig = JacobianRLSConfig(), J0: np.ndarray | None = None):
        if not (isinstance(m, (int, np.integer)) and m > 0 and isinstance(n, (int, np.integer)) and n > 0):
            raise ValueError(f"JacobianRLS: expected positive integer sizes m, n, got {m!r}, {n!r}")
        self.m, self.n = int(m), int(n)
        self.config = config
        self.n_updates = 0
        self.n_skipped = 0
        self.reset(J0)

    def reset(self, J0: np.ndarray | None = None, initial_w: float | None = None) -> None:
        """Restart from ``J0`` (zeros when None) with ``W = initial_w I``."""
        if J0 is None:
            J0 = np.zeros((self.m, self.n))
        J0 = np.asarray(J0, dtype=float)
        if J0.shape != (self.m, self.n):
            raise ValueError(f"JacobianRLS.reset: expected J0 of shape ({self.m}, {self.n}), got {J0.shape}")
        w0 = self.config.initial_w if initial_w is None else float(initial_w)
        check_positive("initial_w", w0)
        self._J = J0.copy()
        self._W = w0 * np.eye(self.n)

    @property
    def J(self) -> np.ndarray:
        """Current estimate (m, n), px/rad (a copy)."""
        return self._J.copy()

    @property
    def W(self) -> np.ndarray:
        """Current weight matrix (n, n), 1/rad^2 (a copy)."""
        return self._W.copy()

    def update(self, dtheta: np.ndarray, du: np.ndarray) -> JacobianUpdate:
        """Apply eqs. 8-9 to one sample.

        Parameters
        ----------
        dtheta : (n,) joint increment Delta_theta(k), rad.
        du : (m,) feature increment Delta_u(k), px. A non-finite entry (feature lost in one
            of the two frames) rejects the whole sample.

        Returns
        -------
        JacobianUpdate
        """
        dtheta = np.asarray(dtheta, dtype=float).ravel()
        du = np.asarray(du, dtype=float).ravel()
        if dtheta.shape != (self.n,) or du.shape != (self.m,):
            raise ValueError(
                f"JacobianRLS.update: expected dtheta ({self.n},) and du ({self.m},), got {dtheta.shape} and {du.shape}"
            )
        if not (np.all(np.isfinite(dtheta)) and np.all(np.isfinite(du))):
            self.n_skipped += 1
            return JacobianUpdate(False, "non-finite dtheta or du (feature lost)", np.full(self.m, np.nan))
        err = du - self._J @ dtheta
        norm = float(np.linalg.norm(dtheta))
        if norm < self.config.min_dtheta_norm:
            self.n_skipped += 1
            return JacobianUpdate(
                False, f"|dtheta| = {norm:.3g} rad below min_dtheta_norm = {self.config.min_dtheta_norm:.3g}", err
            )
        self._J, self._W = rls_step(self._J, self._W, dtheta, du, self.config.rho, self.config.gain_form)
        tr = float(np.trace(self._W))
        if tr > self.config.max_trace:
            self._W *= self.config.max_trace / tr
            log.debug("JacobianRLS: W trace %.3g clamped to %.3g", tr, self.config.max_trace)
        self.n_updates += 1
        return JacobianUpdate(True, "", err)

    def predict(self, dtheta: np.ndarray) -> np.ndarray:
        """Predicted feature increment ``J^ Delta_theta`` (m,), px, for a joint increment (n,), rad."""
        dtheta = np.asarray(dtheta, dtype=float).ravel()
        if dtheta.shape != (self.n,):
            raise ValueError(f"JacobianRLS.predict: expected dtheta ({self.n},), got {dtheta.shape}")
        return self._J @ dtheta


# ---------------------------------------------------------------------------------------------
# Excitation: 1.0 s of random arm motion before the throw (Sec. III, Case 2)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExcitationConfig:
    """Random excitation motion.

    Parameters
    ----------
    duration_s : length of the motion, s (the paper: 1.0 s before the throw).
    n_harmonics : harmonics of 1/duration_s in each joint's random signal (each brings a sine
        and a cosine, so each joint has ``2 n_harmonics + 1`` random coefficients; the joint
        velocities of n joints can only be linearly independent over time when
        ``2 n_harmonics + 1 >= n``).
    velocity_fraction : peak |qd_i| as a fraction of the joint's velocity limit, (0, 1].
    acceleration_fraction : peak |qdd_i| as a fraction of the joint's acceleration limit.
    jerk_fraction : peak |qddd_i| as a fraction of the joint's jerk limit (ignored where
        the limit is inf).
    max_displacement_rad : peak |q_i(t) - q_i(0)|, rad (the arm should stay near its
        catching posture); also kept inside [q_min, q_max] when those are given.
    orthogonalize : make the joint velocity signals mutually orthogonal over [0, T] (needs
        ``2 n_harmonics + 1 >= n``); otherwise the coefficients are plain Gaussian draws,
        whose joint signals are often nearly dependent (sum dtheta dtheta^T with a condition
        number of 1e3-1e4 in our trials), which leaves some directions of J unobserved.
    """

    duration_s: float = 1.0
    n_harmonics: int = 3
    velocity_fraction: float = 0.5
    acceleration_fraction: float = 0.5
    jerk_fraction: float = 0.5
    max_displacement_rad: float = 0.2
    orthogonalize: bool = True

    def __post_init__(self) -> None:
        check_positive("ExcitationConfig.duration_s", self.duration_s)
        if not isinstance(self.n_harmonics, int) or self.n_harmonics < 1:
            raise ValueError(f"ExcitationConfig.n_harmonics: expected an integer >= 1, got {self.n_harmonics!r}")
        for name in ("velocity_fraction", "acceleration_fraction", "jerk_fraction"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"ExcitationConfig.{name}: expected a value in (0, 1], got {v!r}")
        check_positive("ExcitationConfig.max_displacement_rad", self.max_displacement_rad)


@dataclass(frozen=True)
class ExcitationProfile:
    """A smooth random joint motion ``q(t) = q0 + b(t) r(t)`` on ``[0, T]``.

    ``b(t) = sin^3(pi t / T)`` makes position offset, velocity and acceleration vanish at
    both ends (the arm starts at rest and ends at rest where it started, ready to catch);
    ``r_i(t) = c_i0 + sum_h (a_ih cos(2 pi h t/T) + s_ih sin(2 pi h t/T))`` is the random
    part, scaled per joint to the limits. Evaluate it at any control rate with
    :meth:`qd_at` / :meth:`q_at`.

    Attributes
    ----------
    duration_s : T, s.
    q0 : (n,) start (and end) configuration, rad.
    coeffs : (n, 2H + 1) rows ``[c0, a_1, s_1, ..., a_H, s_H]`` of each joint's r_i, rad.
    """

    duration_s: float
    q0: np.ndarray
    coeffs: np.ndarray

    def _derivs(self, t_s: np.ndarray) -> tuple[np.ndarray, ...]:
        """Offset d, d', d'', d''' (each (N, n)) at times t_s (N,); zero outside [0, T]."""
        T = self.duration_s
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), 0.0, T)
        a = math.pi / T
        s, c = np.sin(a * t), np.cos(a * t)
        # b = sin^3(at) and its derivatives
        b0 = s**3
        b1 = 3 * a * s**2 * c
        b2 = 3 * a**2 * (2 * s * c**2 - s**3)
        b3 = 3 * a**3 * (2 * c**3 - 7 * s**2 * c)
        H = (self.coeffs.shape[1] - 1) // 2
        h = np.arange(1, H + 1)
        w = 2.0 * math.pi * h / T                              # (H,)
        ph = np.outer(t, w)                                    # (N, H)
        C, S = np.cos(ph), np.sin(ph)
        A = self.coeffs[:, 1::2]                               # (n, H) cosine amplitudes
        B = self.coeffs[:, 2::2]                               # (n, H) sine amplitudes
        r0 = self.coeffs[:, 0][None, :] + C @ A.T + S @ B.T
        r1 = (-S * w) @ A.T + (C * w) @ B.T
        r2 = (-C * w**2) @ A.T + (-S * w**2) @ B.T
        r3 = (S * w**3) @ A.T + (-C * w**3) @ B.T
        b0, b1, b2, b3 = (x[:, None] for x in (b0, b1, b2, b3))
        d0 = b0 * r0
        d1 = b1 * r0 + b0 * r1
        d2 = b2 * r0 + 2 * b1 * r1 + b0 * r2
        d3 = b3 * r0 + 3 * b2 * r1 + 3 * b1 * r2 + b0 * r3
        return d0, d1, d2, d3

    def q_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Joint positions (N, n) (or (n,) for a scalar time), rad; q0 outside [0, T]."""
        out = self.q0[None, :] + self._derivs(t_s)[0]
        return out[0] if np.ndim(t_s) == 0 else out

    def qd_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Joint velocities (N, n) or (n,), rad/s; zero outside [0, T]."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = self._derivs(t)[1] * ((t >= 0) & (t <= self.duration_s))[:, None]
        return out[0] if np.ndim(t_s) == 0 else out

    def qdd_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Joint accelerations (N, n) or (n,), rad/s^2; zero outside [0, T]."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = self._derivs(t)[2] * ((t >= 0) & (t <= self.duration_s))[:, None]
        return out[0] if np.ndim(t_s) == 0 else out

    def jerk_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Joint jerks (N, n) or (n,), rad/s^3; zero outside [0, T]."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = self._derivs(t)[3] * ((t >= 0) & (t <= self.duration_s))[:, None]
        return out[0] if np.ndim(t_s) == 0 else out


def random_excitation(
    rng: np.random.Generator,
    q0: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
    config: ExcitationConfig = ExcitationConfig(),
    jerk_max: np.ndarray | None = None,
    q_min: np.ndarray | None = None,
    q_max: np.ndarray | None = None,
    grid_points: int = 4001,
) -> ExcitationProfile:
    """Random joint motion for exciting the Jacobian estimator before the throw (Sec. III).

    The paper only says the arm "was moved randomly" for 1.0 s. We use a smooth random motion
    (see :class:`ExcitationProfile`) that starts and ends at rest at ``q0`` and whose peak
    velocity, acceleration, jerk and displacement are at most the configured fractions of the
    limits (peaks are measured on a grid of ``grid_points`` samples and a 2% margin kept for
    what lies between grid points).

    Parameters
    ----------
    rng : source of randomness.
    q0 : (n,) start configuration, rad.
    qd_max, qdd_max : (n,) velocity (rad/s) and acceleration (rad/s^2) limits.
    config : excitation settings.
    jerk_max : (n,) jerk limits, rad/s^3 (None or inf entries: no jerk limit).
    q_min, q_max : (n,) position limits, rad (None: not checked).
    grid_points : samples over [0, T] used to measure the peaks.

    Returns
    -------
    ExcitationProfile
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"random_excitation: expected rng to be a numpy.random.Generator, got {type(rng).__name__}")
    q0, qd_max, qdd_max, jmax, room = _excitation_bounds(q0, qd_max, qdd_max, config, jerk_max, q_min, q_max)
    check_range("grid_points", grid_points, 101, 10**7)
    t = np.linspace(0.0, config.duration_s, int(grid_points))
    coeffs = _random_coefficients(rng, config, q0.size, t)
    raw = ExcitationProfile(config.duration_s, q0.copy(), coeffs)
    d0, d1, d2, d3 = raw._derivs(t)
    margin = 0.98  # for what lies between grid points
    with np.errstate(divide="ignore"):
        scale = np.min(
            np.stack(
                [
                    margin * room / np.max(np.abs(d0), axis=0),
                    margin * config.velocity_fraction * qd_max / np.max(np.abs(d1), axis=0),
                    margin * config.acceleration_fraction * qdd_max / np.max(np.abs(d2), axis=0),
                    margin * config.jerk_fraction * jmax / np.max(np.abs(d3), axis=0),
                ]
            ),
            axis=0,
        )
    scale = np.where(np.isfinite(scale), scale, 0.0)
    return ExcitationProfile(config.duration_s, q0.copy(), coeffs * scale[:, None])


def _excitation_bounds(
    q0: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
    config: ExcitationConfig,
    jerk_max: np.ndarray | None,
    q_min: np.ndarray | None,
    q_max: np.ndarray | None,
) -> tuple[np.ndarray, ...]:
    """The checked start ``q0`` and limits (each (n,)) of :func:`random_excitation`, and the
    room each joint has to move: ``max_displacement_rad``, less near a position limit."""
    q0 = np.asarray(q0, dtype=float).ravel()
    n = q0.size
    qd_max = np.broadcast_to(np.asarray(qd_max, dtype=float), (n,))
    qdd_max = np.broadcast_to(np.asarray(qdd_max, dtype=float), (n,))
    jmax = np.full(n, np.inf) if jerk_max is None else np.broadcast_to(np.asarray(jerk_max, dtype=float), (n,))
    if np.any(qd_max <= 0) or np.any(qdd_max <= 0) or np.any(jmax <= 0):
        raise ValueError("random_excitation: velocity, acceleration and jerk limits must be > 0")
    room = np.full(n, config.max_displacement_rad)
    if q_min is not None or q_max is not None:
        if q_min is None or q_max is None:
            raise ValueError("random_excitation: give both q_min and q_max, or neither")
        q_min = np.asarray(q_min, dtype=float).ravel()
        q_max = np.asarray(q_max, dtype=float).ravel()
        if q_min.shape != (n,) or q_max.shape != (n,):
            raise ValueError(f"random_excitation: expected q_min, q_max of shape ({n},), got {q_min.shape}, {q_max.shape}")
        if np.any(q0 < q_min) or np.any(q0 > q_max):
            raise ValueError(f"random_excitation: q0 {q0.tolist()} is outside [q_min, q_max]")
        room = np.minimum(room, np.minimum(q0 - q_min, q_max - q0))
    return q0, qd_max, qdd_max, jmax, room


def _random_coefficients(rng: np.random.Generator, config: ExcitationConfig, n: int, t: np.ndarray) -> np.ndarray:
    """The (n, 2H + 1) coefficients of the random parts r_i before scaling (one draw)."""
    H = config.n_harmonics
    K = 2 * H + 1
    if config.orthogonalize and K >= n:
        # Joint velocities orthonormal in L2 over [0, T] (Gram matrix of the n signals = I
        # before the per-joint scaling, diagonal after it): sum_k dtheta dtheta^T of the
        # frames is then well conditioned, which is what the estimator of eqs. 8-9 needs.
        basis = ExcitationProfile(config.duration_s, np.zeros(K), np.eye(K))
        v = basis._derivs(t)[1]                                   # (N, K) basis velocities
        G = (v.T @ v) * (t[1] - t[0])
        ev, E = np.linalg.eigh(G)
        G_inv_sqrt = (E / np.sqrt(np.maximum(ev, 1e-300))) @ E.T
        Q, _ = np.linalg.qr(rng.standard_normal((K, n)))         # (K, n), orthonormal columns
        return Q.T @ G_inv_sqrt
    coeffs = rng.standard_normal((n, K))
    # Amplitudes fall as 1/h^2 so that every harmonic uses about the same share of the
    # acceleration budget (the acceleration limit is what binds for a 1 s motion).
    coeffs[:, 1:] /= np.repeat(np.arange(1, H + 1), 2)[None, :] ** 2
    return coeffs
