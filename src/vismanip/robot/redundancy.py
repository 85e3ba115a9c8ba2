"""Joint velocities from a camera twist, with the null space of a redundant arm.

Reference: lecture "Vision for Robotic Manipulation" (papers/000), "3D Monocular Robotic Ball
Catching", slide 15/54 ("Joint velocity control")::

    qdot = J^+(q) T_c v_c^c + N_J K_r qdot_r

with ``J`` the geometric Jacobian of the camera point in the base frame, ``T_c`` the twist
rotation from the camera frame to the base frame, ``N_J = I - J^+ J`` the null-space projector
and ``qdot_r`` a secondary velocity for "avoiding joint limits, avoiding kinematic
singularities" (the lecture's third item, "limiting motion of the track", concerns their arm's
linear track; our arms have none).

The lecture does not say which measures; we use the textbook ones of the same school
(Siciliano, Sciavicco, Villani, Oriolo, *Robotics: Modelling, Planning and Control*, Springer
2009, Sec. 3.5.1, eqs. 3.54-3.56), taking ``qdot_r`` as the gradient of an objective to
maximise (eq. 3.54: ``qdot_0 = k_0 (d w(q) / d q)^T``):

- distance from the joint limits (eq. 3.56, after Liegeois 1977)::

      w_jl(q) = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2,    qbar_i the range's middle

- manipulability (eq. 3.55, Yoshikawa 1985): ``w_m(q) = sqrt(det(J J^T))``, whose gradient
  is ``dw_m/dq_k = w_m tr((J J^T)^-1 (dJ/dq_k) J^T)``, with the analytic derivative of the
  geometric Jacobian (all vectors in the base frame; ``J_vi``, ``z_i`` column i's parts)::

      revolute joint k:   dJ_vi/dq_k = z_k x J_vi,  dz_i/dq_k = z_k x z_i   (k <= i)
                          dJ_vi/dq_k = z_i x J_vk,  dz_i/dq_k = 0           (k > i, i revolute)
      prismatic joint k:  dJ_vi/dq_k = z_i x z_k                           (k > i, i revolute)

  (rotating about joint k carries every later axis and the tip with it; a later joint moves
  only the tip). A test checks it against finite differences of the Jacobian.

``qdot_r = k_jl grad w_jl + k_m grad w_m``; ``K_r`` is a (diagonal) gain on top. With exact
``J^+`` the task velocity is achieved exactly: ``J qdot = T_c v_c`` whenever it is reachable
(J of full row rank), the null-space term leaving it untouched. Near a singularity a damped
pseudo-inverse (``damping > 0``: ``J^T (J J^T + lambda^2 I)^-1``) trades task accuracy for
bounded joint speeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..config import check_nonnegative
from ..errors import ConfigError
from .kinematics import fk, jacobian, manipulability
from .spec import RobotSpec

__all__ = [
    "RedundancyGains",
    "RedundancyResult",
    "camera_twist_transform",
    "pinv_and_nullspace",
    "joint_limit_measure",
    "joint_limit_gradient",
    "jacobian_derivatives",
    "manipulability_gradient",
    "resolve_redundancy",
    "resolve_camera_twist",
]


@dataclass(frozen=True)
class RedundancyGains:
    """Gains of the null-space motion.

    Parameters
    ----------
    k_joint_limits : gain on the gradient of ``w_jl`` (rad/s per unit gradient, >= 0). With the
        textbook normalisation the gradient is ``-(q - qbar) / (n (q_M - q_m)^2)``; the default
        moves a Panda joint halfway to its limit at about 0.5 rad/s.
    k_manipulability : gain on the gradient of ``w_m`` (>= 0).
    K_r : extra diagonal gain ``K_r`` of the lecture's law, a scalar or (n,) (>= 0).
    damping : lambda of the damped pseudo-inverse, 0 for the exact one (>= 0).
    """

    k_joint_limits: float = 40.0
    k_manipulability: float = 2.0
    K_r: float | tuple[float, ...] = 1.0
    damping: float = 0.0

    def __post_init__(self) -> None:
        check_nonnegative("RedundancyGains.k_joint_limits", self.k_joint_limits)
        check_nonnegative("RedundancyGains.k_manipulability", self.k_manipulability)
        check_nonnegative("RedundancyGains.damping", self.damping)
        if np.ndim(self.K_r) == 0:
            check_nonnegative("RedundancyGains.K_r", float(self.K_r))
        elif np.any(np.asarray(self.K_r, dtype=float) < 0):
            raise ConfigError(f"RedundancyGains.K_r: expected gains >= 0, got {list(self.K_r)!r}")


@dataclass(frozen=True)
class RedundancyResult:
    """Output of :func:`resolve_redundancy`.

    Attributes
    ----------
    qd : (n,) joint velocities, rad/s (m/s for prismatic joints).
    qd_task : (n,) the ``J^+ v`` part.
    qd_null : (n,) the ``N_J K_r qdot_r`` part.
    manipulability : ``w_m`` at q.
    joint_limit_measure : ``w_jl`` at q (0 at the middle of every range, negative elsewhere).
    task_residual : ``|J qd - v|`` (0 up to rounding with the exact pseudo-inverse and full rank).
    """

    qd: np.ndarray
    qd_task: np.ndarray
    qd_null: np.ndarray
    manipulability: float
    joint_limit_measure: float
    task_residual: float


def camera_twist_transform(R_base_cam: np.ndarray) -> np.ndarray:
    """``T_c`` (6, 6) = blockdiag(R, R): a twist of the camera frame expressed in ``cam`` to the
    same twist expressed in the base frame (same reference point: the camera centre).

    Parameters
    ----------
    R_base_cam : (3, 3) camera orientation in the base frame.
    """
    R = np.asarray(R_base_cam, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"R_base_cam: expected shape (3, 3), got {R.shape}")
    T = np.zeros((6, 6))
    T[:3, :3] = R
    T[3:, 3:] = R
    return T


def _check_J(J: np.ndarray) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] > J.shape[1] or J.shape[0] == 0:
        raise ValueError(f"J: expected an (m, n) Jacobian with m <= n, got shape {J.shape}")
    return J


def pinv_and_nullspace(J: np.ndarray, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``J^+`` (n, m) and ``N_J = I - J^+ J`` (n, n).

    Parameters
    ----------
    J : (m, n) Jacobian.
    damping : lambda >= 0; ``J^T (J J^T + lambda^2 I)^-1`` when > 0 (the null-space projector
        still uses the exact pseudo-inverse, so the secondary motion does not leak into the task).
    """
    J = _check_J(J)
    if damping < 0:
        raise ValueError(f"damping: expected lambda >= 0, got {damping!r}")
    J_pinv = np.linalg.pinv(J)
    N = np.eye(J.shape[1]) - J_pinv @ J
    if damping > 0:
        J_pinv = J.T @ np.linalg.inv(J @ J.T + damping**2 * np.eye(J.shape[0]))
    return J_pinv, N


def _limits(q, q_min, q_max) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.asarray(q, dtype=float).reshape(-1)
    lo = np.asarray(q_min, dtype=float).reshape(-1)
    hi = np.asarray(q_max, dtype=float).reshape(-1)
    if lo.shape != q.shape or hi.shape != q.shape:
        raise ValueError(f"q_min, q_max: expected shape {q.shape} like q, got {lo.shape} and {hi.shape}")
    if np.any(~(hi > lo)):
        raise ValueError(f"q_min, q_max: expected q_min < q_max for every joint, got {lo.tolist()} and {hi.tolist()}")
    return q, lo, hi


def joint_limit_measure(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> float:
    """``w_jl(q) = -1/(2n) sum ((q_i - qbar_i)/(q_iM - q_im))^2`` (Siciliano et al. eq. 3.56).

    Parameters
    ----------
    q, q_min, q_max : (n,) joint positions and limits, rad (or m).
    """
    q, lo, hi = _limits(q, q_min, q_max)
    r = (q - 0.5 * (lo + hi)) / (hi - lo)
    return float(-0.5 * np.sum(r * r) / len(q))


def joint_limit_gradient(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """Gradient (n,) of :func:`joint_limit_measure`: ``-(q_i - qbar_i) / (n (q_iM - q_im)^2)``."""
    q, lo, hi = _limits(q, q_min, q_max)
    return -(q - 0.5 * (lo + hi)) / (len(q) * (hi - lo) ** 2)


def jacobian_derivatives(J: np.ndarray, kinds: Sequence[str] | None = None) -> np.ndarray:
    """Derivatives ``dJ/dq_k`` (n, 6, n) of a geometric Jacobian (module doc for the formulas).

    Parameters
    ----------
    J : (6, n) geometric Jacobian ``[J_v; J_omega]`` of a point fixed to the last link, all
        columns in one frame (any frame; the base frame from :func:`~vismanip.robot.kinematics.jacobian`).
    kinds : n joint kinds, "revolute" or "prismatic" (default all revolute). For a prismatic
        joint column i is ``[z_i; 0]``.

    Returns
    -------
    dJ : (n, 6, n); ``dJ[k]`` is ``dJ/dq_k``.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != 6:
        raise ValueError(f"J: expected a (6, n) geometric Jacobian, got shape {J.shape}")
    n = J.shape[1]
    kinds = ["revolute"] * n if kinds is None else list(kinds)
    if len(kinds) != n or any(k not in ("revolute", "prismatic") for k in kinds):
        raise ValueError(f"kinds: expected {n} entries of 'revolute' / 'prismatic', got {kinds!r}")
    Jv, Jw = J[:3], J[3:]
    # z_i: the joint axis (J_omega for revolute joints, J_v for prismatic ones)
    z = np.where(np.array([k == "revolute" for k in kinds])[None, :], Jw, Jv)
    dJ = np.zeros((n, 6, n))
    for k in range(n):
        for i in range(n):
            if kinds[k] == "revolute":
                if k <= i:
                    if kinds[i] == "revolute":
                        dJ[k, :3, i] = np.cross(z[:, k], Jv[:, i])
                        dJ[k, 3:, i] = np.cross(z[:, k], z[:, i])
                    else:  # a prismatic axis is carried round by joint k
                        dJ[k, :3, i] = np.cross(z[:, k], z[:, i])
                elif kinds[i] == "revolute":
                    dJ[k, :3, i] = np.cross(z[:, i], Jv[:, k])
            elif k > i and kinds[i] == "revolute":
                # a later prismatic joint translates the tip by z_k
                dJ[k, :3, i] = np.cross(z[:, i], z[:, k])
    return dJ


def manipulability_gradient(J: np.ndarray, kinds: Sequence[str] | None = None) -> np.ndarray:
    """Gradient (n,) of ``w_m = sqrt(det(J J^T))``: ``w_m tr((J J^T)^-1 dJ_k J^T)``.

    Zero at an exact singularity (``w_m = 0``), where the gradient of ``w_m`` is not defined.

    Parameters
    ----------
    J : (6, n) geometric Jacobian (see :func:`jacobian_derivatives`).
    kinds : joint kinds (default all revolute).
    """
    J = np.asarray(J, dtype=float)
    w = manipulability(J)
    if w == 0.0:
        return np.zeros(J.shape[1])
    dJ = jacobian_derivatives(J, kinds)
    A_inv = np.linalg.inv(J @ J.T)
    return np.array([w * np.trace(A_inv @ dJ[k] @ J.T) for k in range(J.shape[1])])


def resolve_redundancy(
    J: np.ndarray,
    v: np.ndarray,
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    gains: RedundancyGains | None = None,
    kinds: Sequence[str] | None = None,
    qd_r: np.ndarray | None = None,
) -> RedundancyResult:
    """``qdot = J^+ v + N_J K_r qdot_r`` (slide 15/54) with ``v = T_c v_c^c`` already in J's frame.

    Parameters
    ----------
    J : (6, n) geometric Jacobian of the camera point (base frame).
    v : (6,) task twist in J's frame (linear velocity of the camera point, m/s; angular, rad/s).
    q, q_min, q_max : (n,) joint positions and limits.
    gains : null-space gains (default :class:`RedundancyGains`).
    kinds : joint kinds for the manipulability gradient (default all revolute).
    qd_r : (n,) explicit secondary velocity; None to use
        ``k_jl grad w_jl + k_m grad w_m``.

    Returns
    -------
    RedundancyResult
    """
    g = gains or RedundancyGains()
    J = _check_J(J)
    n = J.shape[1]
    v = np.asarray(v, dtype=float).reshape(-1)
    if v.shape != (J.shape[0],):
        raise ValueError(f"v: expected a task velocity of shape ({J.shape[0]},), got {v.shape}")
    q, lo, hi = _limits(q, q_min, q_max)
    if q.shape != (n,):
        raise ValueError(f"q: expected shape ({n},) like J's columns, got {q.shape}")
    J_pinv, N = pinv_and_nullspace(J, g.damping)
    if qd_r is None:
        qd_r = g.k_joint_limits * joint_limit_gradient(q, lo, hi)
        if g.k_manipulability > 0 and J.shape[0] == 6:
            qd_r = qd_r + g.k_manipulability * manipulability_gradient(J, kinds)
    else:
        qd_r = np.asarray(qd_r, dtype=float).reshape(-1)
        if qd_r.shape != (n,):
            raise ValueError(f"qd_r: expected shape ({n},), got {qd_r.shape}")
    K_r = np.broadcast_to(np.asarray(g.K_r, dtype=float), (n,))
    qd_task = J_pinv @ v
    qd_null = N @ (K_r * qd_r)
    qd = qd_task + qd_null
    return RedundancyResult(
        qd=qd,
        qd_task=qd_task,
        qd_null=qd_null,
        manipulability=manipulability(J),
        joint_limit_measure=joint_limit_measure(q, lo, hi),
        task_residual=float(np.linalg.norm(J @ qd - v)),
    )


def resolve_camera_twist(
    spec: RobotSpec,
    q: np.ndarray,
    v_cam: np.ndarray,
    T_ee_cam: np.ndarray,
    gains: RedundancyGains | None = None,
) -> RedundancyResult:
    """Joint velocities that give the camera the twist ``v_cam`` (slide 15/54).

    Parameters
    ----------
    spec : the arm (its limits are used for ``w_jl``).
    q : (n,) joint positions, rad.
    v_cam : (6,) camera twist ``(pdot_c, omega_c)`` in ``cam`` (m/s, rad/s): the velocity of the
        camera centre and the angular velocity, as :func:`~vismanip.servo.partitioned.partitioned_twist`
        returns.
    T_ee_cam : (4, 4) camera pose in the ee frame.
    gains : null-space gains.
    """
    T_ee_cam = np.asarray(T_ee_cam, dtype=float)
    if T_ee_cam.shape != (4, 4):
        raise ValueError(f"T_ee_cam: expected shape (4, 4), got {T_ee_cam.shape}")
    v_cam = np.asarray(v_cam, dtype=float).reshape(-1)
    if v_cam.shape != (6,):
        raise ValueError(f"v_cam: expected a twist of shape (6,), got {v_cam.shape}")
    T_base_cam = fk(spec, q, T_ee_cam)
    J = jacobian(spec, q, p_ee=T_ee_cam[:3, 3])
    v = camera_twist_transform(T_base_cam[:3, :3]) @ v_cam
    kinds = [j.kind for j in spec.joints]
    return resolve_redundancy(J, v, q, spec.q_min, spec.q_max, gains, kinds)
