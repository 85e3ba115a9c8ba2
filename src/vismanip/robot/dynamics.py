"""Rigid-body dynamics of a serial arm: Lagrangian M(q), C(q, qd), G(q), friction, and a
recursive Newton-Euler inverse dynamics to check them against (report 003, III.3-III.4).

The equation of motion (report 003 III.3.1, with the friction term of III.4)::

    M(q) qdd + C(q, qd) qd + G(q) + F(qd) = tau

**Lagrangian form** (report III.3.2-III.3.3, written for any :class:`RobotSpec` rather than
only the planar three-link arm). The kinetic energy
``K = sum_i 1/2 m_i v_ci^T v_ci + 1/2 w_i^T I_ci w_i`` with the centre-of-mass Jacobians
``v_ci = Jv_i qd``, ``w_i = Jw_i qd`` gives

    M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T (R_i I_i R_i^T) Jw_i

(``I_i`` the link's moments about its CoM in the link axes, ``R_i`` the link's rotation),
the potential ``P = -sum_i m_i g^T c_i`` gives ``G = dP/dq = -sum_i m_i Jv_i^T g``, and the
report's ``C qd = Mdot qd - 1/2 d/dq (qd^T M qd)`` is written with the Christoffel symbols

    C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i

which is the choice that makes ``Mdot - 2 C`` skew-symmetric. ``dM/dq`` is analytic: for a
revolute joint, ``d z_j / d q_i = z_i x z_j`` (i < j) and ``d c / d q_i = z_i x (c - o_i)``.

**Newton-Euler** (:func:`inverse_dynamics`): the classical recursive algorithm (Luh, Walker
& Paul 1980) in base-frame coordinates, independent of the Lagrangian code; the tests check
``inverse_dynamics == M qdd + C qd + G``.

**The report's closed form** (:func:`report_mass_matrix`, :func:`report_coriolis_vector`,
:func:`report_gravity`, :func:`report_friction`) is the three-link planar model of III.3
with point-like links whose CoM lies on the link line, typed in as printed so that it reads
line by line against the report; the tests check it against the general form.

Conventions follow MuJoCo (so that ``mj_inverse`` of the same arm can be compared): gravity
acts on each link's mass at its CoM, ``armature`` adds to the diagonal of M, ``damping`` is
a viscous torque ``b qd`` and ``frictionloss`` a Coulomb torque ``f sign(qd)`` (smoothed here
with ``tanh(qd / v_s)``; MuJoCo solves it as a constraint, so it matches only away from
qd = 0). All zero unless a :class:`JointAttributes` says otherwise.

Units: m, rad, kg, kg m^2, N m, s. Arrays are in the arm's base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError
from ..spatial import skew
from ..types import as_vector
from .spec import RobotSpec

__all__ = [
    "JointAttributes",
    "center_of_mass",
    "com_jacobians",
    "mass_matrix",
    "mass_matrix_derivatives",
    "coriolis",
    "gravity_torque",
    "gravity_jacobian",
    "friction_torque",
    "inverse_dynamics",
    "forward_dynamics",
    "kinetic_energy",
    "potential_energy",
    "SimulationResult",
    "simulate",
    "PlanarLinkParams",
    "report_params_from_spec",
    "report_mass_matrix",
    "report_coriolis_vector",
    "report_gravity",
    "report_friction",
    "STANDARD_GRAVITY",
]

STANDARD_GRAVITY = (0.0, 0.0, -9.81)


# ---------------------------------------------------------------------------- drive / friction
@dataclass(frozen=True)
class JointAttributes:
    """Per-joint armature and friction, named as MuJoCo's joint attributes (not the lab's servo,
    :class:`vismanip.sim.world.JointDrive`).

    Attributes
    ----------
    armature : (n,) reflected rotor inertia added to M's diagonal, kg m^2.
    damping : (n,) viscous friction b, N m s/rad: torque ``b qd``.
    frictionloss : (n,) Coulomb friction f, N m: torque ``f tanh(qd / smoothing)``.
    smoothing : velocity scale of the Coulomb smoothing, rad/s.
    """

    armature: tuple[float, ...]
    damping: tuple[float, ...]
    frictionloss: tuple[float, ...]
    smoothing: float = 0.01

    def __post_init__(self) -> None:
        n = len(self.armature)
        for name in ("armature", "damping", "frictionloss"):
            vals = tuple(float(v) for v in getattr(self, name))
            if len(vals) != n:
                raise ConfigError(f"JointAttributes.{name}: expected {n} values (as armature), got {len(vals)}")
            if any(v < 0 or not math.isfinite(v) for v in vals):
                raise ConfigError(f"JointAttributes.{name}: expected finite values >= 0, got {vals!r}")
            object.__setattr__(self, name, vals)
        if not self.smoothing > 0:
            raise ConfigError(f"JointAttributes.smoothing: expected a value > 0 rad/s, got {self.smoothing!r}")

    @classmethod
    def zeros(cls, n: int) -> JointAttributes:
        return cls((0.0,) * n, (0.0,) * n, (0.0,) * n)

    @classmethod
    def uniform(cls, n: int, armature: float = 0.0, damping: float = 0.0, frictionloss: float = 0.0) -> JointAttributes:
        return cls((armature,) * n, (damping,) * n, (frictionloss,) * n)


def _drive(spec: RobotSpec, drive: JointAttributes | None) -> JointAttributes:
    if drive is None:
        return JointAttributes.zeros(spec.n)
    if len(drive.armature) != spec.n:
        raise ValueError(f"{spec.name}: JointAttributes has {len(drive.armature)} joints, the arm has {spec.n}")
    return drive


def friction_torque(drive: JointAttributes, qd: np.ndarray) -> np.ndarray:
    """Friction torque F(qd) (n,), N m, that the motors must overcome (report III.4's Ff,
    modelled as viscous + smoothed Coulomb): ``F = b qd + f tanh(qd / v_s)``."""
    qd = np.asarray(qd, dtype=float)
    b = np.asarray(drive.damping)
    f = np.asarray(drive.frictionloss)
    return b * qd + f * np.tanh(qd / drive.smoothing)


# ---------------------------------------------------------------------------- kinematics helpers
def _check(spec: RobotSpec, v: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape == (spec.n,):  # the per-call path: no error message to format
        return a
    return as_vector(f"{spec.name}: {name}", v, spec.n, finite=False)


def _gravity(gravity: Sequence[float]) -> np.ndarray:
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,):
        raise ValueError(f"gravity must be a (3,) vector in the base frame (m/s^2), got shape {g.shape}")
    return g


@dataclass(frozen=True)
class _Kin:
    z: np.ndarray  # (n, 3) joint axes, base frame
    o: np.ndarray  # (n, 3) joint (link frame) origins
    c: np.ndarray  # (n, 3) link CoMs
    R: np.ndarray  # (n, 3, 3) link rotations
    Iw: np.ndarray  # (n, 3, 3) link inertia about the CoM in base axes
    m: np.ndarray  # (n,)
    revolute: np.ndarray  # (n,) bool


@dataclass(frozen=True)
class _Compiled:
    """Per-spec constants, so that the per-call work is only the q-dependent part."""

    R_fix: np.ndarray  # (n, 3, 3) placement rotations
    t_fix: np.ndarray  # (n, 3) placement translations
    axis: np.ndarray  # (n, 3)
    Kx: np.ndarray  # (n, 3, 3) skew(axis)
    Kx2: np.ndarray  # (n, 3, 3) skew(axis)^2
    q_offset: np.ndarray  # (n,)
    com: np.ndarray  # (n, 3) in link frames
    inertia: np.ndarray  # (n, 3)
    m: np.ndarray
    revolute: np.ndarray


_COMPILED: dict[int, tuple[RobotSpec, _Compiled]] = {}


def _compiled(spec: RobotSpec) -> _Compiled:
    hit = _COMPILED.get(id(spec))
    if hit is not None and hit[0] is spec:
        return hit[1]
    js = spec.joints
    Kx = np.array([skew(j.axis) for j in js])
    data = _Compiled(
        R_fix=np.array([j.T_prev_joint[:3, :3] for j in js]),
        t_fix=np.array([j.T_prev_joint[:3, 3] for j in js]),
        axis=np.array([j.axis for j in js]),
        Kx=Kx,
        Kx2=Kx @ Kx,
        q_offset=np.array([j.q_offset for j in js]),
        com=np.array([spec.link_com(i) for i in range(spec.n)]),
        inertia=np.array([spec.link_inertia(i) for i in range(spec.n)]),
        m=np.array([j.mass for j in js]),
        revolute=np.array([j.kind == "revolute" for j in js]),
    )
    if len(_COMPILED) > 64:  # specs are few; keep the cache from growing without bound
        _COMPILED.clear()
    _COMPILED[id(spec)] = (spec, data)
    return data


def _kin(spec: RobotSpec, q: np.ndarray) -> _Kin:
    """Link frames as :func:`~vismanip.robot.kinematics.link_frames`, plus axes, CoMs and
    world inertias (same chain rule, without building 4x4 matrices)."""
    q = _check(spec, q, "q")
    cd = _compiled(spec)
    n = spec.n
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    c = np.empty((n, 3))
    Rs = np.empty((n, 3, 3))
    R = np.eye(3)
    p = np.zeros(3)
    for i in range(n):
        p = p + R @ cd.t_fix[i]
        R = R @ cd.R_fix[i]
        z[i] = R @ cd.axis[i]  # the axis is the same before and after the joint's own motion
        a = q[i] + cd.q_offset[i]
        if cd.revolute[i]:
            R = R @ (np.eye(3) + math.sin(a) * cd.Kx[i] + (1.0 - math.cos(a)) * cd.Kx2[i])
        else:
            p = p + z[i] * a
        Rs[i] = R
        o[i] = p
        c[i] = R @ cd.com[i] + p
    Iw = np.einsum("iab,ib,icb->iac", Rs, cd.inertia, Rs)  # R diag(I) R^T
    return _Kin(z=z, o=o, c=c, R=Rs, Iw=Iw, m=cd.m, revolute=cd.revolute)


def _com_jacobians(k: _Kin) -> tuple[np.ndarray, np.ndarray]:
    n = len(k.m)
    lower = np.tril(np.ones((n, n), dtype=bool))  # [i, j]: joint j moves link i
    rev = k.revolute[None, :]
    # Jv[i, :, j] = z_j x (c_i - o_j) (revolute) or z_j (prismatic); Jw[i, :, j] = z_j or 0
    cr = np.cross(np.broadcast_to(k.z[None, :, :], (n, n, 3)), k.c[:, None, :] - k.o[None, :, :])
    zj = np.broadcast_to(k.z[None, :, :], (n, n, 3))
    Jv = np.where((lower & rev)[..., None], cr, np.where((lower & ~rev)[..., None], zj, 0.0))
    Jw = np.where((lower & rev)[..., None], zj, 0.0)
    return Jv.transpose(0, 2, 1).copy(), Jw.transpose(0, 2, 1).copy()


def com_jacobians(spec: RobotSpec, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-mass Jacobians of every link (report III.3.2: ``v_ci = Jv_i qd``, ``w_i = Jw_i qd``).

    Returns
    -------
    Jv, Jw : (n, 3, n) each; ``Jv[i]`` maps qd to link i's CoM velocity (m/s) and ``Jw[i]``
        to its angular velocity (rad/s), both in the base frame.
    """
    return _com_jacobians(_kin(spec, q))


def center_of_mass(spec: RobotSpec, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The moving links' centre of mass and its Jacobian, base frame.

    Returns
    -------
    c : (3,) ``sum_i m_i c_i / sum_i m_i``, m.
    J : (3, n) ``sum_i m_i Jv_i / sum_i m_i``: ``c' = J qd`` (m/s).

    >>> from vismanip.robot.models import get_robot
    >>> c, J = center_of_mass(get_robot("openmanipulator-x"), np.zeros(4))
    >>> c.shape, J.shape, bool(abs(J[2, 0]) < 1e-12)  # the waist turns the CoM about z only
    ((3,), (3, 4), True)
    """
    k = _kin(spec, q)
    Jv, _ = _com_jacobians(k)
    w = k.m / k.m.sum()
    return w @ k.c, np.einsum("i,iab->ab", w, Jv)


def mass_matrix(spec: RobotSpec, q: np.ndarray, drive: JointAttributes | None = None) -> np.ndarray:
    """Inertia matrix M(q) (n, n), kg m^2 (report III.3.2, generalised; see module doc)."""
    return _mass_matrix(_kin(spec, q)) + np.diag(_drive(spec, drive).armature)


def _mass_matrix(k: _Kin) -> np.ndarray:
    Jv, Jw = _com_jacobians(k)
    # M = sum_i m_i Jv_i^T Jv_i + Jw_i^T Iw_i Jw_i
    M = np.einsum("i,iak,ial->kl", k.m, Jv, Jv) + np.einsum("iak,iab,ibl->kl", Jw, k.Iw, Jw)
    return 0.5 * (M + M.T)


def _jacobian_derivatives(k: _Kin) -> tuple[np.ndarray, np.ndarray]:
    """dJv[l, i] = d Jv_l / d q_i and dJw[l, i] = d Jw_l / d q_i, each (n, n, 3, n)."""
    if not np.all(k.revolute):
        raise ValueError("the Lagrangian derivative terms (C, dG/dq) support revolute joints only; use inverse_dynamics")
    n = len(k.m)
    Jv, _ = _com_jacobians(k)
    dJv = np.zeros((n, n, 3, n))
    dJw = np.zeros((n, n, 3, n))
    for l in range(n):  # link l, CoM c_l
        for i in range(l + 1):  # derivative w.r.t. q_i (q_i > l does not move link l)
            for j in range(l + 1):  # column j
                if i < j:
                    # z_j and o_j both turn about z_i: d(z_j x (c - o_j)) = z_i x (z_j x (c - o_j))
                    dJv[l, i, :, j] = np.cross(k.z[i], Jv[l, :, j])
                    dJw[l, i, :, j] = np.cross(k.z[i], k.z[j])
                else:
                    # z_j, o_j fixed; c turns about z_i: z_j x (z_i x (c - o_i))
                    dJv[l, i, :, j] = np.cross(k.z[j], Jv[l, :, i])
    return dJv, dJw


def mass_matrix_derivatives(spec: RobotSpec, q: np.ndarray) -> np.ndarray:
    """Partial derivatives dM/dq (n, n, n): ``out[i] = dM/dq_i``, kg m^2/rad (revolute arms)."""
    k = _kin(spec, q)
    Jv, Jw = _com_jacobians(k)
    dJv, dJw = _jacobian_derivatives(k)
    n = spec.n
    dM = np.zeros((n, n, n))
    for i in range(n):
        for l in range(n):
            A = k.m[l] * dJv[l, i].T @ Jv[l]
            B = dJw[l, i].T @ k.Iw[l] @ Jw[l]
            dM[i] += A + A.T + B + B.T
            if i <= l:  # the link's world inertia turns with joint i: dIw = S(z_i) Iw - Iw S(z_i)
                S = skew(k.z[i])
                dM[i] += Jw[l].T @ (S @ k.Iw[l] - k.Iw[l] @ S) @ Jw[l]
    return dM


def coriolis(spec: RobotSpec, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Coriolis and centrifugal matrix C(q, qd) (n, n), N m s/rad, from the Christoffel symbols
    of M (report III.3.3: ``C qd = Mdot qd - 1/2 d/dq (qd^T M qd)``)."""
    qd = _check(spec, qd, "qd")
    dM = mass_matrix_derivatives(spec, q)
    Mdot = np.tensordot(qd, dM, axes=1)  # sum_i dM/dq_i qd_i
    term2 = (dM @ qd).T  # [k, j] = sum_i dM[j][k, i] qd_i
    term3 = np.einsum("kij,i->kj", dM, qd)  # [k, j] = sum_i dM[k][i, j] qd_i
    return 0.5 * (Mdot + term2 - term3)


def gravity_torque(spec: RobotSpec, q: np.ndarray, gravity: Sequence[float] = STANDARD_GRAVITY) -> np.ndarray:
    """Gravity vector G(q) = dP/dq (n,), N m, with gravity (3,) m/s^2 in the base frame
    (report III.3.3: ``P = sum_i m_i g h_i``; here ``G = -sum_i m_i Jv_i^T g``)."""
    g = _gravity(gravity)
    k = _kin(spec, q)
    Jv, _ = _com_jacobians(k)
    return -np.einsum("i,ijk,j->k", k.m, Jv, g)


def gravity_jacobian(spec: RobotSpec, q: np.ndarray, gravity: Sequence[float] = STANDARD_GRAVITY) -> np.ndarray:
    """dG/dq (n, n), N m/rad: ``out[:, i] = dG/dq_i`` (the gravity stiffness used by the
    linearisation of III.5.1)."""
    g = _gravity(gravity)
    k = _kin(spec, q)
    dJv, _ = _jacobian_derivatives(k)
    # dG/dq_i = -sum_l m_l dJv[l, i]^T g
    return -np.einsum("l,lirk,r->ki", k.m, dJv, g)


def kinetic_energy(spec: RobotSpec, q: np.ndarray, qd: np.ndarray, drive: JointAttributes | None = None) -> float:
    """K = 1/2 qd^T M(q) qd, J."""
    qd = _check(spec, qd, "qd")
    return float(0.5 * qd @ mass_matrix(spec, q, drive) @ qd)


def potential_energy(spec: RobotSpec, q: np.ndarray, gravity: Sequence[float] = STANDARD_GRAVITY) -> float:
    """P = -sum_i m_i g^T c_i, J (zero at the base origin)."""
    g = _gravity(gravity)
    k = _kin(spec, q)
    return float(-np.sum(k.m * (k.c @ g)))


# ---------------------------------------------------------------------------- Newton-Euler
def inverse_dynamics(
    spec: RobotSpec,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
) -> np.ndarray:
    """Joint torques tau (n,), N m, for (q, qd, qdd) by recursive Newton-Euler.

    Parameters
    ----------
    q, qd, qdd : (n,) rad, rad/s, rad/s^2 (m, m/s, m/s^2 for prismatic joints).
    gravity : (3,) gravity in the base frame, m/s^2 (the base does not move).
    drive : armature, damping and Coulomb terms added as ``armature qdd + F(qd)``.

    Returns
    -------
    tau : (n,) ``M qdd + C qd + G + armature qdd + F(qd)``, the same quantity as MuJoCo's
        ``mj_inverse`` ``qfrc_inverse`` for an arm with those joint attributes.
    """
    qd = _check(spec, qd, "qd")
    qdd = _check(spec, qdd, "qdd")
    dr = _drive(spec, drive)
    tau = _rnea(_kin(spec, q), qd, qdd, _gravity(gravity))
    return tau + np.asarray(dr.armature) * qdd + friction_torque(dr, qd)


def _cx(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross is slow on tiny arrays)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def _rnea(k: _Kin, qd: np.ndarray, qdd: np.ndarray, g: np.ndarray) -> np.ndarray:
    n = len(k.m)
    # forward pass: angular velocity / acceleration of each link, linear acceleration of its
    # origin and of its CoM, all in base coordinates; gravity enters as a base acceleration -g.
    w = np.zeros(3)
    wd = np.zeros(3)
    a = -g
    o_prev = np.zeros(3)
    F = np.empty((n, 3))
    N = np.empty((n, 3))
    for i in range(n):
        d = k.o[i] - o_prev
        a = a + _cx(wd, d) + _cx(w, _cx(w, d))
        zi = k.z[i]
        if k.revolute[i]:
            wd = wd + zi * qdd[i] + _cx(w, zi * qd[i])
            w = w + zi * qd[i]
        else:
            a = a + zi * qdd[i] + 2.0 * _cx(w, zi * qd[i])
        r = k.c[i] - k.o[i]
        ac = a + _cx(wd, r) + _cx(w, _cx(w, r))
        F[i] = k.m[i] * ac
        Iw = k.Iw[i]
        N[i] = Iw @ wd + _cx(w, Iw @ w)
        o_prev = k.o[i]
    # backward pass: force f_i and moment n_i (about o_i) that link i-1 exerts on link i
    tau = np.empty(n)
    f = np.zeros(3)
    nm = np.zeros(3)
    for i in range(n - 1, -1, -1):
        if i + 1 < n:
            nm = N[i] + _cx(k.c[i] - k.o[i], F[i]) + _cx(k.o[i + 1] - k.o[i], f) + nm
        else:
            nm = N[i] + _cx(k.c[i] - k.o[i], F[i])
        f = F[i] + f
        tau[i] = k.z[i] @ (nm if k.revolute[i] else f)
    return tau


def forward_dynamics(
    spec: RobotSpec,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
) -> np.ndarray:
    """Joint accelerations qdd (n,) = M^-1 (tau - C qd - G - F) (report III.3.4 / III.4)."""
    tau = _check(spec, tau, "tau")
    qd = _check(spec, qd, "qd")
    dr = _drive(spec, drive)
    k = _kin(spec, q)
    bias = _rnea(k, qd, np.zeros(spec.n), _gravity(gravity)) + friction_torque(dr, qd)  # C qd + G + F
    M = _mass_matrix(k) + np.diag(dr.armature)
    return np.linalg.solve(M, tau - bias)


# ---------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class SimulationResult:
    """Trajectory of :func:`simulate`: times t (N,) s, q and qd (N, n), applied tau (N, n)
    (the torque held over the step that starts at t; the last row repeats the previous one),
    and ``saturated`` (N, n) bool where the torque limit clipped the command."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray


def simulate(
    spec: RobotSpec,
    q0: np.ndarray,
    qd0: np.ndarray,
    torque_fn: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    duration_s: float,
    dt_s: float = 1e-3,
    gravity: Sequence[float] = STANDARD_GRAVITY,
    drive: JointAttributes | None = None,
    clip_torque: bool = True,
) -> SimulationResult:
    """Integrate the arm's own equations of motion with fixed-step RK4.

    ``torque_fn(t, q, qd) -> tau`` (n,) is sampled once per step and held (a zero-order hold,
    as a digital controller at rate 1 / dt_s). With ``clip_torque`` the command is clipped to
    the spec's torque limits. No joint-limit stops are modelled.
    """
    if not duration_s > 0 or not dt_s > 0:
        raise ValueError(f"simulate: duration_s and dt_s must be > 0 s, got {duration_s!r}, {dt_s!r}")
    steps = int(round(duration_s / dt_s))
    n = spec.n
    t = np.arange(steps + 1) * dt_s
    Q = np.empty((steps + 1, n))
    QD = np.empty((steps + 1, n))
    TAU = np.zeros((steps + 1, n))
    SAT = np.zeros((steps + 1, n), dtype=bool)
    q = _check(spec, q0, "q0").copy()
    qd = _check(spec, qd0, "qd0").copy()
    lim = spec.torque_max

    def f(qq, vv, u):
        return vv, forward_dynamics(spec, qq, vv, u, gravity, drive)

    for s in range(steps):
        Q[s], QD[s] = q, qd
        u = np.asarray(torque_fn(float(t[s]), q.copy(), qd.copy()), dtype=float)
        if u.shape != (n,):
            raise ValueError(f"simulate: torque_fn must return shape ({n},), got {u.shape}")
        if clip_torque:
            SAT[s] = np.abs(u) > lim
            u = np.clip(u, -lim, lim)
        TAU[s] = u
        h = dt_s
        k1q, k1v = f(q, qd, u)
        k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, u)
        k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, u)
        k4q, k4v = f(q + h * k3q, qd + h * k3v, u)
        q = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    Q[-1], QD[-1] = q, qd
    TAU[-1] = TAU[-2] if steps else TAU[-1]
    return SimulationResult(t=t, q=Q, qd=QD, tau=TAU, saturated=SAT)


# ---------------------------------------------------------------------------- report's closed form
@dataclass(frozen=True)
class PlanarLinkParams:
    """Parameters of the report's planar three-link model (III.3.2).

    m : (3,) link masses, kg. l : (3,) link lengths, m. lc : (3,) distance of each CoM from
    the link's proximal joint along the link line, m (the report takes l/2). I : (3,) link
    moments of inertia about the CoM around the pitch axis, kg m^2.
    """

    m: tuple[float, float, float]
    l: tuple[float, float, float]
    lc: tuple[float, float, float]
    I: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in ("m", "l", "lc", "I"):
            v = getattr(self, name)
            if len(v) != 3 or any(x < 0 for x in v):
                raise ConfigError(f"PlanarLinkParams.{name}: expected three values >= 0, got {v!r}")

    @classmethod
    def midpoint(cls, m, l, I) -> PlanarLinkParams:
        """The report's choice ``l_ci = l_i / 2``."""
        return cls(tuple(m), tuple(l), tuple(0.5 * x for x in l), tuple(I))


def report_params_from_spec(spec: RobotSpec, arm) -> PlanarLinkParams:
    """The report's planar parameters of a yaw + three-pitch spec (e.g. the OpenManipulator-X).

    ``arm`` is the spec's :class:`~vismanip.robot.planar.PlanarArm`. Each CoM is projected on
    its link line (the report's model cannot place it off the line; the perpendicular part is
    dropped) and ``I`` is the link's moment about the pitch (y) axis. An approximation of the
    spec: compare with :func:`mass_matrix` to see how good.
    """
    m, lc, I = [], [], []
    for i, k in enumerate(arm.pitch_joints):
        d = spec.link_length(k)
        u = np.array([d[0], d[2]]) / np.hypot(d[0], d[2])
        c = spec.link_com(k)
        m.append(spec.joints[k].mass)
        lc.append(float(np.dot(u, [c[0], c[2]])))
        I.append(float(spec.link_inertia(k)[1]))
    return PlanarLinkParams(m=tuple(m), l=tuple(arm.lengths), lc=tuple(lc), I=tuple(I))


def _planar_terms(p: PlanarLinkParams, q: np.ndarray):
    q = np.asarray(q, dtype=float)
    if q.shape != (3,):
        raise ValueError(f"report dynamics: expected q of shape (3,), got {q.shape}")
    return q


def report_mass_matrix(p: PlanarLinkParams, q: np.ndarray) -> np.ndarray:
    """M(q) (3, 3) of report III.3.2 (alpha_1 .. alpha_3, beta, gamma, eta, plus the I terms).

    ``q`` are the report's planar angles (theta_1 absolute, theta_2, theta_3 relative), rad.
    """
    q1, q2, q3 = _planar_terms(p, q)
    m1, m2, m3 = p.m
    l1, l2, _ = p.l
    lc1, lc2, lc3 = p.lc
    I1, I2, I3 = p.I
    c2, c3, c23 = math.cos(q2), math.cos(q3), math.cos(q2 + q3)
    alpha1 = (
        m1 * lc1**2
        + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
        + m3 * (l1**2 + l2**2 + lc3**2 + 2 * l1 * l2 * c2 + 2 * l2 * lc3 * c3 + 2 * l1 * lc3 * c23)
    )
    beta = m2 * (lc2**2 + l1 * lc2 * c2) + m3 * (l2**2 + lc3**2 + l1 * l2 * c2 + 2 * l2 * lc3 * c3 + l1 * lc3 * c23)
    gamma = m3 * (lc3**2 + l2 * lc3 * c3 + l1 * lc3 * c23)
    alpha2 = m2 * lc2**2 + m3 * (l2**2 + lc3**2 + 2 * l2 * lc3 * c3)
    eta = m3 * (lc3**2 + l2 * lc3 * c3)
    alpha3 = m3 * lc3**2
    return np.array(
        [
            [alpha1 + I1 + I2 + I3, beta + I2 + I3, gamma + I3],
            [beta + I2 + I3, alpha2 + I2 + I3, eta + I3],
            [gamma + I3, eta + I3, alpha3 + I3],
        ]
    )


def report_coriolis_vector(p: PlanarLinkParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The report's ``qd . C(q, qd) = Mdot qd - 1/2 D(q, qd)`` (3,), N m (III.3.3), as printed."""
    q1, q2, q3 = _planar_terms(p, q)
    d1, d2, d3 = _planar_terms(p, qd)
    m1, m2, m3 = p.m
    l1, l2, _ = p.l
    lc1, lc2, lc3 = p.lc
    s2, s3, s23 = math.sin(q2), math.sin(q3), math.sin(q2 + q3)
    # derivatives of the entries of M (alpha_1', beta', gamma', alpha_2', eta'; alpha_3' = 0)
    a1p = -2 * m2 * l1 * lc2 * d2 * s2 - 2 * m3 * l1 * l2 * d2 * s2 - 2 * m3 * l2 * lc3 * d3 * s3 - 2 * m3 * l1 * lc3 * (d2 + d3) * s23
    bp = -m2 * l1 * lc2 * d2 * s2 - m3 * l1 * l2 * d2 * s2 - 2 * m3 * l2 * lc3 * d3 * s3 - m3 * l1 * lc3 * (d2 + d3) * s23
    gp = -m3 * l2 * lc3 * d3 * s3 - m3 * l1 * lc3 * (d2 + d3) * s23
    a2p = -2 * m3 * l2 * lc3 * d3 * s3
    ep = -m3 * l2 * lc3 * d3 * s3
    Mdot_qd = np.array([d1 * a1p + d2 * bp + d3 * gp, d1 * bp + d2 * a2p + d3 * ep, d1 * gp + d2 * ep])
    D = np.array(
        [
            0.0,
            -2
            * (
                m2 * l1 * lc2 * (d1**2 + d1 * d2) * s2
                + m3 * l1 * l2 * (d1**2 + d1 * d2) * s2
                + m3 * l1 * lc3 * (d1**2 + d1 * d2 + d1 * d3) * s23
            ),
            -2
            * (
                m3 * l2 * lc3 * (d1**2 + 2 * d1 * d2 + d1 * d3 + d2**2) * s3
                + m3 * l1 * lc3 * (d1**2 + d1 * d2 + d1 * d3) * s23
                + m3 * l2 * lc3 * (d2 * d3) * s3
            ),
        ]
    )
    return Mdot_qd - 0.5 * D


def report_gravity(p: PlanarLinkParams, q: np.ndarray, g: float = 9.81) -> np.ndarray:
    """G(q) (3,), N m, of report III.3.3 (gravity along -y of the plane, ``g`` m/s^2)."""
    q1, q2, q3 = _planar_terms(p, q)
    m1, m2, m3 = p.m
    l1, l2, _ = p.l
    lc1, lc2, lc3 = p.lc
    c1, c12, c123 = math.cos(q1), math.cos(q1 + q2), math.cos(q1 + q2 + q3)
    return np.array(
        [
            (m1 * g * lc1 + m2 * g * l1 + m3 * g * l1) * c1 + (m2 * g * lc2 + m3 * g * l2) * c12 + m3 * g * lc3 * c123,
            (m2 * g * lc2 + m3 * g * l2) * c12 + m3 * g * lc3 * c123,
            m3 * g * lc3 * c123,
        ]
    )


def report_friction(p: PlanarLinkParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The friction term Ff (3,) exactly as printed in report III.4.

    ``Ff_1 = -sign(qd_1) m3 (l1^2 sin q1 + l2^2 sin(q1 + q2) + l3^2 sin(q1 + q2 + q3)) |qd_1|``
    and similarly for joints 2 and 3; it enters as ``qdd = M^-1 (tau - C qd - G - Ff)``.

    Kept for reference only. As printed it is not a friction: ``-sign(v)|v| = -v``, so the
    term is ``-m3 S(q) qd`` with a configuration factor ``S`` that changes sign, so it
    *injects* energy whenever ``S(q) > 0`` (e.g. the arm pointing up), and its coefficient
    has units kg m^2 rather than N m s. :class:`JointAttributes` (viscous + Coulomb, MuJoCo's
    damping / frictionloss) is what the library uses.
    """
    q1, q2, q3 = _planar_terms(p, q)
    d1, d2, d3 = _planar_terms(p, qd)
    m3 = p.m[2]
    l1, l2, l3 = p.l
    s1, s12, s123 = math.sin(q1), math.sin(q1 + q2), math.sin(q1 + q2 + q3)
    return np.array(
        [
            -np.sign(d1) * m3 * (l1**2 * s1 + l2**2 * s12 + l3**2 * s123) * abs(d1),
            -np.sign(d2) * m3 * (l2**2 * s12 + l3**2 * s123) * abs(d2),
            -np.sign(d3) * m3 * l3**2 * s123 * abs(d3),
        ]
    )
