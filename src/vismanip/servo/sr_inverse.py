"""Singularity-robust (SR) inverse and the image-based control law of the stereo catcher.

Reference: Deguchi, Sakurai, Ushida, "A Goal Oriented Just-In-Time Visual Servoing for Ball
Catching Robot Arm" (papers/002), Sec. II-B-2, eqs. 4-6; the SR-inverse of Nakamura &
Hanafusa, "Inverse Kinematics Solutions with Singularity Robustness for Robot Manipulator
Control", J. Dyn. Sys. Meas. Control 108, 1986 (the paper's ref. [5]).

The paper's controller chooses the joint velocity that makes the image-feature velocity
follow the feature error, ``|(u - u_d) - u_dot| -> min`` (eq. 4), giving

    theta_dot = lambda J^T (J J^T)^-1 (u_d - u)                       (eq. 5)

and, to stay usable near singular poses (rank J < 6),

    theta_dot = lambda J^T (J J^T + eps E_6)^-1 (u_d - u)             (eq. 6)

with ``eps > 0`` small and ``E_6`` the 6x6 identity. ``J^T (J J^T + eps E)^-1`` is the
SR-inverse ``J*``. With the singular value decomposition ``J = U diag(s) V^T`` it is
``J* = V diag(s / (s^2 + eps)) U^T``, so every gain ``s / (s^2 + eps)`` is at most
``1 / (2 sqrt(eps))`` (at ``s = sqrt(eps)``): ``|theta_dot| <= lambda |u_d - u| / (2 sqrt(eps))``
whatever J is. The functions below evaluate it through the SVD for that reason (no matrix is
inverted, and ``eps = 0`` at an exactly singular J gives the pseudo-inverse's zero gain
instead of a division by zero).

Nakamura & Hanafusa make the damping depend on the manipulability ``w = sqrt(det(J J^T))``;
the common schedule (FACTS.md) is ``k = k0 (1 - w/w0)^2`` for ``w < w0`` and 0 otherwise.
:func:`sr_damping` adds that schedule to the paper's constant ``eps`` (set ``k0 = 0`` for the
paper's eq. 6 exactly).

Units: J in px/rad (image features per joint angle), features in px, theta_dot in rad/s,
``lambda_`` in 1/s, ``eps`` and ``k0`` in px^2/rad^2, ``w`` and ``w0`` in the units of
``sqrt(det(J J^T))`` (px^m / rad^m for m feature rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import check_nonnegative, check_positive

__all__ = ["SRGains", "sr_damping", "sr_inverse", "sr_control", "scale_to_velocity_limits"]


@dataclass(frozen=True)
class SRGains:
    """Gains of the SR-inverse control law (eq. 6).

    Parameters
    ----------
    lambda_ : gain coefficient lambda of eqs. 5-6, 1/s (> 0).
    eps : the constant damping eps of eq. 6, px^2/rad^2 (>= 0; the paper takes it > 0).
    k0 : extra damping at w = 0 of the Nakamura-Hanafusa schedule, px^2/rad^2 (>= 0;
        0 switches the schedule off).
    w0 : manipulability below which the schedule acts (>= 0; ignored when k0 = 0).
    """

    lambda_: float = 5.0
    eps: float = 1.0
    k0: float = 0.0
    w0: float = 0.0

    def __post_init__(self) -> None:
        check_positive("SRGains.lambda_", self.lambda_)
        check_nonnegative("SRGains.eps", self.eps)
        check_nonnegative("SRGains.k0", self.k0)
        check_nonnegative("SRGains.w0", self.w0)
        if self.k0 > 0 and self.w0 <= 0:
            raise ValueError(f"SRGains.w0: expected a value > 0 when k0 > 0, got {self.w0!r}")


def _check_J(J: np.ndarray) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J: expected a 2-D Jacobian (m, n), got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("J: expected finite entries, got NaN or inf")
    return J


def sr_damping(J: np.ndarray, eps: float = 0.0, k0: float = 0.0, w0: float = 0.0) -> float:
    """Damping ``eps + k0 (1 - w/w0)^2`` (``w < w0``), else ``eps``; ``w = sqrt(det(J J^T))``.

    Parameters
    ----------
    J : (m, n) Jacobian, m <= n (px/rad for the image Jacobian).
    eps : constant damping of eq. 6, px^2/rad^2.
    k0, w0 : Nakamura-Hanafusa schedule (ref. [5]); ``k0 = 0`` disables it.

    Returns
    -------
    k : total damping, px^2/rad^2.

    Examples
    --------
    ``w = 0.25`` below ``w0 = 1``: ``0.1 + 1.0 (1 - 0.25)^2``:

    >>> sr_damping(np.diag([0.5, 0.5]), eps=0.1, k0=1.0, w0=1.0)
    0.6625
    """
    J = _check_J(J)
    check_nonnegative("eps", eps)
    check_nonnegative("k0", k0)
    if k0 == 0.0:
        return float(eps)
    check_positive("w0", w0)
    # det(J J^T) = prod(s_i^2): from the singular values, which does not overflow/underflow as
    # easily as np.linalg.det on large-valued pixel Jacobians.
    s = np.linalg.svd(J, compute_uv=False)
    if J.shape[0] > J.shape[1]:
        w = 0.0
    else:
        w = float(np.prod(s))
    if w < w0:
        return float(eps + k0 * (1.0 - w / w0) ** 2)
    return float(eps)


def sr_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """SR-inverse ``J* = J^T (J J^T + damping E)^-1`` (eq. 6; ref. [5]).

    Parameters
    ----------
    J : (m, n) Jacobian (px/rad).
    damping : eps (px^2/rad^2), >= 0. With 0 it is the Moore-Penrose pseudo-inverse for
        full-row-rank J and gives zero gain along exactly singular directions.

    Returns
    -------
    J_star : (n, m), rad/px. Its largest singular value is at most ``1 / (2 sqrt(damping))``.

    Examples
    --------
    An exactly singular J: the pseudo-inverse's zero gain along the lost direction with no
    damping, ``s / (s^2 + eps) = 2 / 5`` along the other one with ``eps = 1``:

    >>> J = np.array([[2.0, 0.0], [0.0, 0.0]])
    >>> sr_inverse(J, 0.0)
    array([[0.5, 0. ],
           [0. , 0. ]])
    >>> sr_inverse(J, 1.0)
    array([[0.4, 0. ],
           [0. , 0. ]])
    """
    J = _check_J(J)
    check_nonnegative("damping", damping)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    denom = s * s + damping
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(denom > 0.0, s / denom, 0.0)
    return (Vt.T * gain) @ U.T


def sr_control(
    J: np.ndarray,
    u: np.ndarray,
    u_d: np.ndarray,
    gains: SRGains = SRGains(),
    feature_weights: np.ndarray | None = None,
) -> np.ndarray:
    """Joint velocity of eq. 6: ``theta_dot = lambda J^T (J J^T + eps E)^-1 (u_d - u)``.

    Parameters
    ----------
    J : (m, n) image Jacobian ``du/dtheta``, px/rad (m = 6, n = 7 in the paper).
    u : (m,) current image features, px (eq. 1 ordering).
    u_d : (m,) desired image features, px.
    gains : lambda (1/s), eps and the optional damping schedule.
    feature_weights : (m,) optional non-negative weights s_i (not in the paper; None = eq. 6
        exactly): eq. 6 is applied to ``S J``, ``S u``, ``S u_d`` with ``S = diag(s)``, i.e. the
        damped least-squares solution of ``min |S (lambda e - J theta_dot)|^2 + eps |theta_dot|^2``.
        Useful to let the head features win over the wrist features when both cannot be met
        (a kinematic study of ours: with the true curves and Case-1 J, equal weights left the
        head a median 4 cm off the ball's path, wrist weights 0.3 about 2 mm).

    Returns
    -------
    theta_dot : (n,) joint velocity command, rad/s; bounded by
        ``lambda |S (u_d - u)| / (2 sqrt(eps + k))`` for any J when the damping is > 0.

    Examples
    --------
    The damping slows the well-observed joint little (gain ``s / (s^2 + eps)``, s = 10) and
    halves the weak one (s = 1 = sqrt(eps)):

    >>> np.round(sr_control(np.diag([10.0, 1.0]), [0.0, 0.0], [1.0, 1.0], SRGains(lambda_=2.0, eps=1.0)), 3)
    array([0.198, 1.   ])
    """
    J = _check_J(J)
    u = np.asarray(u, dtype=float).ravel()
    u_d = np.asarray(u_d, dtype=float).ravel()
    m = J.shape[0]
    if u.shape != (m,) or u_d.shape != (m,):
        raise ValueError(
            f"sr_control: expected u and u_d of shape ({m},) to match J {J.shape}, got {u.shape} and {u_d.shape}"
        )
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(u_d))):
        raise ValueError("sr_control: u and u_d must be finite (drop lost features before calling)")
    e = u_d - u
    if feature_weights is not None:
        sw = np.asarray(feature_weights, dtype=float).ravel()
        if sw.shape != (m,) or np.any(sw < 0) or not np.all(np.isfinite(sw)):
            raise ValueError(f"sr_control: expected feature_weights of shape ({m},), finite and >= 0, got {feature_weights!r}")
        J = sw[:, None] * J
        e = sw * e
    k = sr_damping(J, gains.eps, gains.k0, gains.w0)
    return gains.lambda_ * (sr_inverse(J, k) @ e)


def scale_to_velocity_limits(qd: np.ndarray, qd_max: np.ndarray) -> tuple[np.ndarray, float]:
    """Scale a joint velocity uniformly so that ``|qd_i| <= qd_max_i`` (direction kept).

    Parameters
    ----------
    qd : (n,) joint velocity, rad/s.
    qd_max : (n,) positive velocity limits, rad/s.

    Returns
    -------
    qd_scaled : (n,) rad/s.
    scale : the factor applied, in (0, 1].

    Examples
    --------
    >>> scale_to_velocity_limits(np.array([2.0, -1.0]), np.array([1.0, 1.0]))
    (array([ 1. , -0.5]), 0.5)
    """
    qd = np.asarray(qd, dtype=float)
    qd_max = np.asarray(qd_max, dtype=float)
    if qd.shape != qd_max.shape or qd.ndim != 1:
        raise ValueError(f"scale_to_velocity_limits: expected qd and qd_max of equal shape (n,), got {qd.shape}, {qd_max.shape}")
    if np.any(qd_max <= 0):
        raise ValueError(f"scale_to_velocity_limits: qd_max must be > 0, got {qd_max.tolist()}")
    ratio = float(np.max(np.abs(qd) / qd_max))
    scale = 1.0 if ratio <= 1.0 else 1.0 / ratio
    return qd * scale, scale
