"""Numerical inverse kinematics by damped least squares, with joint limits.

Solves for ``q`` such that a tool point ``p`` reaches a target position and (optionally) the
tool's z axis points along a target direction (5 constraints: the roll about the axis is free,
which is what a cup or paddle needs), or the full pose (6 constraints). Iteration
(Wampler's damped least squares, with the redundancy used toward a preferred posture)::

    dq = J^T (J J^T + lambda^2 I)^-1 e  +  (I - J^+ J) k_null (q_pref - q)

then ``q`` is clipped into the joint range. Returns an :class:`IKResult` with ``success`` and
a ``reason`` ("converged", "out of reach", "joint limits", ...), never raises for an
unreachable target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import check_nonnegative, check_positive
from ..types import as_vector
from .kinematics import fk, jacobian
from .spec import RobotSpec

__all__ = ["IKResult", "IKSettings", "IKTarget", "solve_ik"]


@dataclass(frozen=True)
class IKResult:
    """Result of :func:`solve_ik`: ``q`` (n,), position error (m), axis error (rad)."""

    q: np.ndarray
    success: bool
    reason: str
    position_error_m: float
    axis_error_rad: float
    iterations: int


@dataclass(frozen=True)
class IKTarget:
    """Where :func:`solve_ik` should bring the tool.

    Attributes
    ----------
    p : (3,) target position of the tool origin in the base frame, m.
    z : (3,) desired direction of the tool's z axis in the base frame (5-D task); None: free.
    R : (3, 3) desired tool orientation in the base frame (6-D task); overrides ``z``.
    T_ee_tool : (4, 4) tool frame in the ee frame (None: identity, the tool is the ee).
    """

    p: np.ndarray
    z: np.ndarray | None = None
    R: np.ndarray | None = None
    T_ee_tool: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", as_vector("IKTarget.p", self.p, 3, finite=False))
        if self.z is not None:
            object.__setattr__(self, "z", as_vector("IKTarget.z", self.z, 3, finite=False))
        for name, shape in (("R", (3, 3)), ("T_ee_tool", (4, 4))):
            value = getattr(self, name)
            if value is not None:
                a = np.asarray(value, dtype=float)
                if a.shape != shape:
                    raise ValueError(f"IKTarget.{name}: expected shape {shape}, got {a.shape}")
                object.__setattr__(self, name, a)


@dataclass(frozen=True)
class IKSettings:
    """How :func:`solve_ik` iterates (module doc).

    Attributes
    ----------
    limit_margin : distance kept from the joint limits, rad (>= 0).
    max_iterations : stop after that many iterations (>= 1).
    tol_position_m, tol_angle_rad : converged when the position error (m) and the axis error
        (rad) are both below these (> 0).
    damping : lambda of the damped least squares (>= 0).
    null_gain : k_null, the gain toward the preferred posture in the null space (>= 0).
    """

    limit_margin: float = 0.02
    max_iterations: int = 100
    tol_position_m: float = 1e-4
    tol_angle_rad: float = 1e-3
    damping: float = 0.02
    null_gain: float = 0.1

    def __post_init__(self) -> None:
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, (int, np.integer)) or self.max_iterations < 1:
            raise ValueError(f"IKSettings.max_iterations: expected an integer >= 1, got {self.max_iterations!r}")
        for name in ("tol_position_m", "tol_angle_rad"):
            check_positive(f"IKSettings.{name}", getattr(self, name))
        for name in ("limit_margin", "damping", "null_gain"):
            check_nonnegative(f"IKSettings.{name}", getattr(self, name))


def solve_ik(
    spec: RobotSpec,
    target: IKTarget,
    q0: np.ndarray,
    q_preferred: np.ndarray | None = None,
    settings: IKSettings = IKSettings(),
) -> IKResult:
    """Inverse kinematics of a tool frame (see module doc).

    Parameters
    ----------
    spec : the arm.
    target : the tool position, optionally its z axis or full orientation, and the tool frame.
    q0 : (n,) initial guess, rad.
    q_preferred : (n,) posture the null space is drawn toward (default: ``q0`` clipped into
        the limits).
    settings : limit margin, iterations, tolerances, damping and null-space gain.

    Examples
    --------
    The Panda back to a pose it reached 0.1 rad per joint away from home:

    >>> from vismanip.robot.models import get_robot
    >>> panda = get_robot("panda")
    >>> p = fk(panda, panda.q_home + 0.1)[:3, 3]
    >>> res = solve_ik(panda, IKTarget(p), panda.q_home)
    >>> res.success, res.reason, res.position_error_m < 1e-4
    (True, 'converged', True)
    """
    limit_margin, max_iterations = settings.limit_margin, settings.max_iterations
    tol_position_m, tol_angle_rad = settings.tol_position_m, settings.tol_angle_rad
    damping, null_gain = settings.damping, settings.null_gain
    T_tool = np.eye(4) if target.T_ee_tool is None else target.T_ee_tool
    p_target, z_target, R_target = target.p, target.z, target.R
    q = np.clip(np.asarray(q0, dtype=float), spec.q_min + limit_margin, spec.q_max - limit_margin)
    q_pref = q.copy() if q_preferred is None else np.asarray(q_preferred, dtype=float)
    if z_target is not None:
        z_target = z_target / np.linalg.norm(z_target)
    lo, hi = spec.q_min + limit_margin, spec.q_max - limit_margin
    pos_err = ang_err = np.inf
    it = 0
    for it in range(1, max_iterations + 1):
        T = fk(spec, q) @ T_tool
        J6 = jacobian(spec, q, T_tool[:3, 3])
        e, J, pos_err, ang_err = _task_error(T, J6, p_target, z_target, R_target)
        if pos_err < tol_position_m and ang_err < tol_angle_rad:
            return IKResult(q=q, success=True, reason="converged", position_error_m=pos_err, axis_error_rad=ang_err, iterations=it)
        dq = _dls_step(J, e, spec.n, null_gain * (q_pref - q), damping)
        q = np.clip(q + dq, lo, hi)
    at_limit = np.any((q <= lo + 1e-6) | (q >= hi - 1e-6))
    if pos_err > 0.01:
        reason = "out of reach" if not at_limit else "joint limits"
    else:
        reason = "did not converge"
    return IKResult(q=q, success=False, reason=reason, position_error_m=pos_err, axis_error_rad=ang_err, iterations=it)


def _task_error(
    T: np.ndarray, J6: np.ndarray, p_target: np.ndarray, z_target: np.ndarray | None, R_target: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The task error ``e`` (3, 5 or 6 components used), its Jacobian ``J`` and the position
    (m) and angle (rad) errors of the tool pose ``T`` (4, 4) with Jacobian ``J6`` (6, n)."""
    e_p = p_target - T[:3, 3]
    pos_err = float(np.linalg.norm(e_p))
    if R_target is not None:
        R_err = R_target @ T[:3, :3].T
        # axis-angle of the rotation error, in the base frame
        angle = np.arccos(np.clip((np.trace(R_err) - 1.0) / 2.0, -1.0, 1.0))
        if angle < 1e-9:
            e_w = np.zeros(3)
        else:
            e_w = angle / (2.0 * np.sin(angle)) * np.array(
                [R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]]
            )
        return np.concatenate([e_p, e_w]), J6, pos_err, float(np.linalg.norm(e_w))
    if z_target is not None:
        z = T[:3, 2]
        # rotate z onto z_target: angular error w = z x z_target (only 2 components act)
        e_w = np.cross(z, z_target)
        ang_err = float(np.arccos(np.clip(z @ z_target, -1.0, 1.0)))
        if ang_err > np.pi / 2:  # cross product shrinks past 90 deg: push harder
            e_w = e_w / max(np.linalg.norm(e_w), 1e-9) * ang_err
        return np.concatenate([e_p, e_w]), J6, pos_err, ang_err
    return e_p, J6[:3], pos_err, 0.0


def _dls_step(J: np.ndarray, e: np.ndarray, n: int, qd_null: np.ndarray, damping: float) -> np.ndarray:
    """One step of the module doc's iteration: damped least squares on the error ``e``, whose
    position and angle parts are first limited to 0.1 m and 0.5 rad (so that the
    linearisation stays valid far from the target), plus ``qd_null`` (n,) projected into the
    null space of ``J``."""
    e_lim = e.copy()
    if np.linalg.norm(e_lim[:3]) > 0.1:
        e_lim[:3] *= 0.1 / np.linalg.norm(e_lim[:3])
    if len(e_lim) > 3 and np.linalg.norm(e_lim[3:]) > 0.5:
        e_lim[3:] *= 0.5 / np.linalg.norm(e_lim[3:])
    JJt = J @ J.T
    dq = J.T @ np.linalg.solve(JJt + damping**2 * np.eye(len(e)), e_lim)
    J_pinv = J.T @ np.linalg.solve(JJt + 1e-9 * np.eye(len(e)), np.eye(len(e)))
    N = np.eye(n) - J_pinv @ J
    dq += N @ qd_null
    return dq
