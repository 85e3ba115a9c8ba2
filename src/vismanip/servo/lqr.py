"""Linearisation at an equilibrium and LQR torque control of an arm (report 003, III.5).

State, input and output as in III.5.1: ``X = (q, qd)`` (2n,), ``U = tau`` (n,), ``Y = q`` (n,),
``dX/dt = f(X, U) = (qd, M^-1 (U - C qd - G - F))``, linearised at an equilibrium
``X_e = (q_e, 0)``, ``U_e = G(q_e)`` (:func:`linearize_arm`, in closed form; :func:`linearize`
by central differences, which the tests use to check it). The control law of III.5.2,
``U = -K X + L Y_r``, with K from :func:`lqr` and L from :func:`reference_gain`, and the
modifications the nonlinear arm needs, are in :class:`LQRTorqueController`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal, Sequence

import numpy as np
import scipy.linalg

from ..errors import ConfigError
from ..robot.dynamics import (
    STANDARD_GRAVITY,
    JointAttributes,
    gravity_jacobian,
    gravity_torque,
    inverse_dynamics,
    mass_matrix,
)
from ..robot.spec import RobotSpec

__all__ = [
    "LinearModel",
    "LQRDesign",
    "linearize",
    "linearize_arm",
    "discretize",
    "lqr",
    "reference_gain",
    "bryson_weights",
    "LQRTorqueController",
]

ControlMode = Literal["report", "gravity", "inverse_dynamics", "computed_torque"]


@dataclass(frozen=True)
class LinearModel:
    """Linear state-space model about an equilibrium (III.5.1).

    A (2n, 2n), B (2n, n), C (n, 2n), D (n, n); ``x_e`` (2n,) = (q_e, 0) in rad, rad/s;
    ``u_e`` (n,) = G(q_e) in N m.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x_e: np.ndarray
    u_e: np.ndarray

    @property
    def n(self) -> int:
        """Number of inputs (joints)."""
        return self.B.shape[1]


@dataclass(frozen=True)
class LQRDesign:
    """Gains of :func:`lqr` + :func:`reference_gain`.

    K (n, 2n) N m per (rad, rad/s); L (n, n) N m/rad; P (2n, 2n) Riccati solution;
    ``poles`` (2n,) closed-loop eigenvalues (continuous: of A - B K, 1/s; discrete: of
    A_d - B_d K); ``dt`` the control period (None for the continuous design).
    """

    K: np.ndarray
    L: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    dt: float | None

    @property
    def stable(self) -> bool:
        """True when every closed-loop pole is strictly stable."""
        if self.dt is None:
            return bool(np.all(self.poles.real < 0))
        return bool(np.all(np.abs(self.poles) < 1))


def linearize(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray], x_e: np.ndarray, u_e: np.ndarray, eps: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``A = df/dx``, ``B = df/du`` of ``f(x, u) -> dx/dt`` at (x_e, u_e), central differences."""
    x_e = np.asarray(x_e, dtype=float)
    u_e = np.asarray(u_e, dtype=float)
    nx, nu = len(x_e), len(u_e)
    A = np.empty((nx, nx))
    B = np.empty((nx, nu))
    for i in range(nx):
        dx = np.zeros(nx)
        dx[i] = eps
        A[:, i] = (np.asarray(f(x_e + dx, u_e)) - np.asarray(f(x_e - dx, u_e))) / (2 * eps)
    for i in range(nu):
        du = np.zeros(nu)
        du[i] = eps
        B[:, i] = (np.asarray(f(x_e, u_e + du)) - np.asarray(f(x_e, u_e - du))) / (2 * eps)
    return A, B


def linearize_arm(
    spec: RobotSpec,
    q_e: np.ndarray,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
) -> LinearModel:
    """Linear model of the arm about the equilibrium (q_e, qd = 0) (III.5.1, closed form)::

        dx/dt = A x + B u,  y = C x + D u,   x = X - X_e, u = U - U_e

    with ``A = df/dX``, ``B = df/dU`` at (X_e, U_e). At an equilibrium the Jacobians are exact
    in closed form, because every term multiplied by ``qd`` or by ``U - G`` vanishes there::

        A = [[0, I], [-M^-1 dG/dq, -M^-1 B_v]],   B = [[0], [M^-1]],   C = [I 0],   D = 0

    (``B_v`` the viscous damping; Coulomb friction is not differentiable at qd = 0 and is left
    out of the linear model).

    Parameters
    ----------
    q_e : (n,) equilibrium configuration, rad.
    gravity : (3,) gravity in the base frame, m/s^2.
    drive : armature (in M) and viscous damping (in A); Coulomb friction is ignored here.
    """
    q_e = np.asarray(q_e, dtype=float)
    n = spec.n
    if q_e.shape != (n,):
        raise ValueError(f"linearize_arm: expected q_e of shape ({n},), got {q_e.shape}")
    M = mass_matrix(spec, q_e, drive)
    Minv = np.linalg.inv(M)
    dG = gravity_jacobian(spec, q_e, gravity)
    Bv = np.diag(drive.damping) if drive is not None else np.zeros((n, n))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ dG, -Minv @ Bv]])
    B = np.vstack([np.zeros((n, n)), Minv])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    D = np.zeros((n, n))
    x_e = np.concatenate([q_e, np.zeros(n)])
    return LinearModel(A=A, B=B, C=C, D=D, x_e=x_e, u_e=gravity_torque(spec, q_e, gravity))


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(A_d, B_d)`` with period ``dt`` s (matrix exponential)."""
    if not dt > 0:
        raise ValueError(f"discretize: dt must be > 0 s, got {dt!r}")
    nx, nu = B.shape
    Z = np.zeros((nx + nu, nx + nu))
    Z[:nx, :nx] = A
    Z[:nx, nx:] = B
    E = scipy.linalg.expm(Z * dt)
    return E[:nx, :nx], E[:nx, nx:]


def lqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, C: np.ndarray | None = None, dt: float | None = None
) -> LQRDesign:
    """LQR state-feedback gain K and reference gain L (III.5.2).

    Minimises ``int x^T Q x + u^T R u dt`` (continuous, ``dt=None``) or the sum of the same
    over samples of period ``dt`` s with a zero-order hold on u: K from
    ``scipy.linalg.solve_continuous_are`` (``K = R^-1 B^T P``), or, with a control period
    ``dt``, the zero-order-hold discretisation and ``scipy.linalg.solve_discrete_are``
    (``K = (R + B_d^T P B_d)^-1 B_d^T P A_d``).

    Parameters
    ----------
    A (nx, nx), B (nx, nu) : the (continuous) linear model.
    Q (nx, nx) symmetric >= 0, R (nu, nu) symmetric > 0 : weights.
    C (ny, nx) : output matrix for L (default: the first nu states, i.e. Y = q).

    Examples
    --------
    A double integrator with unit weights: ``K = [1, sqrt(3)]``, and L = 1 tracks a constant
    position without static error:

    >>> d = lqr(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
    >>> np.round(d.K, 3), np.round(d.L, 3), d.stable
    (array([[1.   , 1.732]]), array([[1.]]), True)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    nx, nu = B.shape
    if A.shape != (nx, nx) or Q.shape != (nx, nx) or R.shape != (nu, nu):
        raise ValueError(
            f"lqr: expected A ({nx}, {nx}), Q ({nx}, {nx}), R ({nu}, {nu}); got A {A.shape}, Q {Q.shape}, R {R.shape}"
        )
    if np.any(np.linalg.eigvalsh(0.5 * (R + R.T)) <= 0):
        raise ValueError("lqr: R must be positive definite")
    if C is None:
        C = np.hstack([np.eye(nu), np.zeros((nu, nx - nu))])
    if dt is None:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ P)
        poles = np.linalg.eigvals(A - B @ K)
    else:
        Ad, Bd = discretize(A, B, dt)
        P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
        K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        poles = np.linalg.eigvals(Ad - Bd @ K)
    L = reference_gain(A, B, C, K, dt)
    return LQRDesign(K=K, L=L, P=P, poles=poles, dt=dt)


def reference_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, dt: float | None = None) -> np.ndarray:
    """Static reference gain L (ny, nu) giving the closed loop unit DC gain from Y_r to Y.

    The report does not say how L is chosen; we take the standard static pre-compensator that
    gives the linear closed loop unit DC gain, so a constant reference is tracked with no
    static error on the linearised model. Continuous: ``L = -(C (A - B K)^-1 B)^-1``; discrete
    (period dt, ZOH): ``L = (C (I - A_d + B_d K)^-1 B_d)^-1``.
    """
    if dt is None:
        G0 = -C @ np.linalg.solve(A - B @ K, B)
    else:
        Ad, Bd = discretize(A, B, dt)
        G0 = C @ np.linalg.solve(np.eye(A.shape[0]) - Ad + Bd @ K, Bd)
    return np.linalg.inv(G0)


def bryson_weights(q_err_rad: Sequence[float], qd_err_rad_s: Sequence[float], tau_max: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's rule: ``Q = diag(1 / q_err^2, 1 / qd_err^2)``, ``R = diag(1 / tau_max^2)``.

    Arguments are per joint: acceptable position error (rad), velocity error (rad/s) and
    torque (N m).

    Examples
    --------
    >>> Q, R = bryson_weights([0.01], [0.5], [2.0])
    >>> np.diag(Q), np.diag(R)
    (array([1.e+04, 4.e+00]), array([0.25]))
    """
    qe = np.asarray(q_err_rad, dtype=float)
    ve = np.asarray(qd_err_rad_s, dtype=float)
    tm = np.asarray(tau_max, dtype=float)
    if np.any(qe <= 0) or np.any(ve <= 0) or np.any(tm <= 0):
        raise ValueError(f"bryson_weights: all values must be > 0, got {qe.tolist()}, {ve.tolist()}, {tm.tolist()}")
    return np.diag(np.concatenate([1.0 / qe**2, 1.0 / ve**2])), np.diag(1.0 / tm**2)


@dataclass(frozen=True)
class LQRTorqueController:
    """The LQR torque law of III.5.2 for an arm (a pure function of its inputs).

    The report's law is ``U = -K X + L Y_r``; written about the equilibrium it is
    ``U = U_e - K (X - X_e) + L (Y_r - Y_e)``, i.e. the report's form plus the constant
    ``U_e + K X_e - L Y_e``. On the nonlinear arm the report notes a small static error and
    that "a few modifications" were needed. ``mode`` offers the report's law (``"report"``)
    and common modifications, all with an LQR gain:

    - ``"gravity"``: ``U = G(Y_r) - K (X - X_r)``, gravity compensated at the reference (no
      static error for a constant reference);
    - ``"inverse_dynamics"``: ``U = ID(Y_r, Yd_r, Ydd_r) - K (X - X_r)``, the reference's own
      inverse dynamics as feed-forward (for trajectories such as the throw of III.6.2);
    - ``"computed_torque"``: ``U = ID(q, qd, Ydd_r - K_n (X - X_r))``, i.e.
      ``M(q) (Ydd_r - K_n (X - X_r)) + C qd + G``; the error then obeys the double integrator
      ``d/dt (e, ed) = [[0, I], [0, 0]] (e, ed) + [[0], [I]] v`` whatever the pose, and ``K_n``
      is its LQR gain with the same Q and the torque weight mapped to accelerations at the
      design pose, ``R_n = M(q_e)^T R M(q_e)`` (so the costs agree there). A gain from one
      linearisation is not robust over this arm's workspace: the yaw and wrist inertias change
      several-fold with the pose, and a discrete LQR gain designed at one pose (2 ms period,
      Bryson weights 0.01 rad / 0.5 rad/s / 4.1 N m) gives closed-loop poles of modulus up to
      6 (unstable) at other poses of a throw; exact linearisation removes the pose dependence.

    Attributes
    ----------
    spec : the arm (used for G and inverse dynamics feed-forward).
    model : linearisation the gains were designed on.
    design : K, L.
    mode : "report" (``U = U_e - K (X - X_e) + L (Y_r - Y_e)``), "gravity",
        "inverse_dynamics" or "computed_torque" (see above).
    gravity : (3,) base-frame gravity, m/s^2.
    drive : armature / friction used by the inverse-dynamics feed-forward.
    clip : clip the torque to the spec's limits.
    """

    spec: RobotSpec
    model: LinearModel
    design: LQRDesign
    mode: ControlMode = "report"
    gravity: tuple[float, float, float] = STANDARD_GRAVITY
    drive: JointAttributes | None = None
    clip: bool = True

    def __post_init__(self) -> None:
        if self.mode not in ("report", "gravity", "inverse_dynamics", "computed_torque"):
            raise ConfigError(
                "LQRTorqueController.mode: expected 'report', 'gravity', 'inverse_dynamics' or 'computed_torque', "
                f"got {self.mode!r}"
            )
        if self.model.n != self.spec.n:
            raise ConfigError(f"LQRTorqueController: model has {self.model.n} inputs, the arm {self.spec.n} joints")

    @classmethod
    def design_for(
        cls,
        spec: RobotSpec,
        q_e: np.ndarray,
        Q: np.ndarray,
        R: np.ndarray,
        dt: float | None = None,
        mode: ControlMode = "report",
        gravity: Sequence[float] = STANDARD_GRAVITY,
        drive: JointAttributes | None = None,
        clip: bool = True,
    ) -> LQRTorqueController:
        """Linearise at (q_e, 0) (:func:`linearize_arm`) and design K, L (:func:`lqr`).

        For ``mode="computed_torque"`` the gain is designed on the exactly linearised error
        dynamics (a double integrator per joint) with ``R_n = M(q_e)^T R M(q_e)``.
        """
        model = linearize_arm(spec, q_e, gravity, drive)
        if mode == "computed_torque":
            n = spec.n
            A_n = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
            B_n = np.vstack([np.zeros((n, n)), np.eye(n)])
            M = mass_matrix(spec, np.asarray(q_e, dtype=float), drive)
            design = lqr(A_n, B_n, Q, M.T @ np.asarray(R, dtype=float) @ M, model.C, dt)
        else:
            design = lqr(model.A, model.B, Q, R, model.C, dt)
        return cls(spec, model, design, mode, tuple(float(g) for g in gravity), drive, clip)

    def torque(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray | None = None,
        qdd_ref: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint torques U (n,), N m, for the measured state (q, qd) (rad, rad/s) and the
        reference ``q_ref`` (n,) rad (with ``qd_ref`` rad/s and ``qdd_ref`` rad/s^2 for the
        modes that use them; zero by default)."""
        n = self.spec.n
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        q_ref = np.asarray(q_ref, dtype=float)
        if q.shape != (n,) or qd.shape != (n,) or q_ref.shape != (n,):
            raise ValueError(f"LQRTorqueController.torque: q, qd, q_ref must have shape ({n},), got {q.shape}, {qd.shape}, {q_ref.shape}")
        qd_ref = np.zeros(n) if qd_ref is None else np.asarray(qd_ref, dtype=float)
        qdd_ref = np.zeros(n) if qdd_ref is None else np.asarray(qdd_ref, dtype=float)
        K, L = self.design.K, self.design.L
        X = np.concatenate([q, qd])
        if self.mode == "report":
            # U = U_e - K (X - X_e) + L (Y_r - Y_e)   (III.5.2 about the equilibrium)
            y_e = self.model.C @ self.model.x_e
            u = self.model.u_e - K @ (X - self.model.x_e) + L @ (q_ref - y_e)
        elif self.mode == "computed_torque":
            X_r = np.concatenate([q_ref, qd_ref])
            v = qdd_ref - K @ (X - X_r)  # LQR on the exactly linearised error dynamics
            u = inverse_dynamics(self.spec, q, qd, v, self.gravity, self.drive)  # M(q) v + C qd + G + F
        else:
            X_r = np.concatenate([q_ref, qd_ref])
            if self.mode == "gravity":
                ff = gravity_torque(self.spec, q_ref, self.gravity)
            else:
                ff = inverse_dynamics(self.spec, q_ref, qd_ref, qdd_ref, self.gravity, self.drive)
            u = ff - K @ (X - X_r)
        if self.clip:
            u = np.clip(u, -self.spec.torque_max, self.spec.torque_max)
        return u
