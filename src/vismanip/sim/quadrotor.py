"""The aerial lab's multirotor: its physical parameters, the autopilot and the motor mixer.

The vehicle is the AscTec Pelican as the RotorS simulator describes it (Furrer, Burri,
Achtelik, Siegwart, "RotorS -- A modular Gazebo MAV simulator framework", in *Robot Operating
System (ROS): The Complete Reference (Volume 1)*, Springer 2016; ETH Zurich ASL,
repository ``ethz-asl/rotors_simulator``, file ``rotors_description/urdf/pelican.xacro``).
:class:`QuadrotorConfig`'s defaults are that file's properties, unchanged:

==========================  ===============  =====================================
pelican.xacro property      value            here
==========================  ===============  =====================================
``mass``                    1.0 kg           ``mass_kg``
``mass_rotor``              0.01 kg (x4)     ``rotor_mass_kg``
``body_inertia``            ixx 0.01, iyy    ``inertia_kg_m2`` = (0.01, 0.01, 0.02)
                            0.01, izz 0.02
                            kg m^2
``arm_length``              0.21 m           ``arm_length_m``
``rotor_offset_top``        0.05 m           ``rotor_height_m``
``radius_rotor``            0.128 m          ``rotor_radius_m``
``motor_constant``          9.9865e-06       ``motor_constant`` k_f, N / (rad/s)^2
                            kg m / s^2
``moment_constant``         0.016 m          ``moment_constant_m`` k_m / k_f
``time_constant_up``        0.0125 s         ``motor_time_constant_up_s``
``time_constant_down``      0.025 s          ``motor_time_constant_down_s``
``max_rot_velocity``        838 rad/s        ``max_rotor_velocity_rad_s``
==========================  ===============  =====================================

Rotor layout (the same file): "+" configuration, rotor 0 "front" at (+l, 0, h) turning
clockwise (seen from above), 1 "left" (0, +l, h) counter-clockwise, 2 "back" (-l, 0, h) clockwise,
3 "right" (0, -l, h) counter-clockwise. Each rotor gives thrust ``T = k_f w^2`` along the body z
and a drag (yaw) moment ``k_m w^2 = (k_m / k_f) T`` opposite to its spin: RotorS'
``gazebo_motor_model.cpp`` applies ``-turning_direction * force * moment_constant`` with
``CW = -1``, i.e. ``+c T`` about body z for the clockwise rotors 0 and 2, ``-c T`` for 1 and 3.
Thrust limits: ``[0, k_f w_max^2]`` = [0, 7.013] N per rotor (28.05 N in all).

Not modelled from the file: the rotors' induced drag (``rotor_drag_coefficient`` 8.06e-5, a
force against the air velocity in the rotor plane), the rolling moment (1e-6) and the
``rotor_velocity_slowdown_sim`` (a Gazebo display trick). MuJoCo's first-order ``filter``
dynamics has one time constant: the lab uses ``time_constant_down`` (0.025 s), the slower of
the two, on the thrust (RotorS filters the rotor speed; for small changes around hover the
thrust follows with the same time constant).

Autopilot (:class:`GeometricAutopilot`): T. Lee, M. Leok, N. H. McClamroch, "Geometric
tracking control of a quadrotor UAV on SE(3)", IEEE CDC 2010 (equations numbered as there),
with the integral terms of F. Goodarzi, D. Lee, T. Lee, "Geometric nonlinear PID control of a
quadrotor UAV on SE(3)", ECC 2013, and a reference model that turns the visual servo's
velocity reference into the position / velocity / acceleration the tracking law wants.

Frames: ``world`` z up (gravity -z), ``body`` (the vehicle: x forward = rotor 0, z up along the
thrust). Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import check_positive, check_range, check_vector
from ..errors import ConfigError
from ..types import as_vector

__all__ = [
    "QuadrotorConfig",
    "AutopilotGains",
    "GeometricAutopilot",
    "AutopilotOutput",
    "mixer_matrix",
    "mix",
    "vee",
]

GRAVITY = 9.81


@dataclass(frozen=True)
class QuadrotorConfig:
    """Physical parameters of the vehicle (module doc: RotorS ``pelican.xacro``).

    Attributes
    ----------
    mass_kg : body mass without rotors, kg.
    rotor_mass_kg : mass of each of the 4 rotors, kg (point masses at the rotor sites).
    inertia_kg_m2 : (3,) principal moments of the body about its centre, body axes, kg m^2.
    arm_length_m : distance of each rotor from the body's z axis, m.
    rotor_height_m : height of the rotor plane above the body origin, m.
    rotor_radius_m : propeller radius, m (looks and collisions).
    motor_constant : k_f, thrust per squared rotor speed, N / (rad/s)^2.
    moment_constant_m : c = k_m / k_f, yaw moment per unit thrust, m.
    motor_time_constant_up_s, motor_time_constant_down_s : RotorS' rotor-speed time constants, s.
    motor_time_constant_s : the time constant of the lab's first-order thrust filter, s
        (default the slower one, ``time_constant_down``).
    max_rotor_velocity_rad_s : w_max, rad/s; the thrust limit is ``k_f w_max^2``.
    min_rotor_velocity_rad_s : w_min, rad/s (0: RotorS gives none).
    body_size_m : (3,) the central hub box (looks and collisions), m.
    """

    mass_kg: float = 1.0
    rotor_mass_kg: float = 0.01
    inertia_kg_m2: tuple[float, float, float] = (0.01, 0.01, 0.02)
    arm_length_m: float = 0.21
    rotor_height_m: float = 0.05
    rotor_radius_m: float = 0.128
    motor_constant: float = 9.9865e-06
    moment_constant_m: float = 0.016
    motor_time_constant_up_s: float = 0.0125
    motor_time_constant_down_s: float = 0.025
    motor_time_constant_s: float = 0.025
    max_rotor_velocity_rad_s: float = 838.0
    min_rotor_velocity_rad_s: float = 0.0
    body_size_m: tuple[float, float, float] = (0.12, 0.12, 0.06)

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_length_m", "rotor_radius_m", "motor_constant", "moment_constant_m",
                     "motor_time_constant_up_s", "motor_time_constant_down_s", "motor_time_constant_s",
                     "max_rotor_velocity_rad_s"):
            check_positive(f"quadrotor.{name}", getattr(self, name))
        check_range("quadrotor.rotor_mass_kg", self.rotor_mass_kg, 0.0, 1.0)
        check_range("quadrotor.rotor_height_m", self.rotor_height_m, -1.0, 1.0)
        for name in ("inertia_kg_m2", "body_size_m"):
            check_vector(f"quadrotor.{name}", getattr(self, name), 3)
            if min(getattr(self, name)) <= 0:
                raise ConfigError(f"quadrotor.{name}: expected 3 values > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.min_rotor_velocity_rad_s < self.max_rotor_velocity_rad_s:
            raise ConfigError(
                "quadrotor.min_rotor_velocity_rad_s: expected 0 <= value < max_rotor_velocity_rad_s "
                f"({self.max_rotor_velocity_rad_s}), got {self.min_rotor_velocity_rad_s!r}"
            )

    @property
    def thrust_limits_n(self) -> tuple[float, float]:
        """(min, max) thrust of one rotor, N: ``k_f w^2`` at the speed limits.

        >>> lo, hi = QuadrotorConfig().thrust_limits_n
        >>> print(f"{lo:.1f} {hi:.3f}")
        0.0 7.013
        """
        k = self.motor_constant
        return k * self.min_rotor_velocity_rad_s**2, k * self.max_rotor_velocity_rad_s**2

    @property
    def drag_coefficient(self) -> float:
        """k_m = c k_f, yaw moment per squared rotor speed, N m / (rad/s)^2."""
        return self.moment_constant_m * self.motor_constant

    @property
    def total_mass_kg(self) -> float:
        """Body plus rotors, kg."""
        return self.mass_kg + 4 * self.rotor_mass_kg

    @property
    def rotor_positions_m(self) -> np.ndarray:
        """(4, 3) rotor centres in the body frame, m (front, left, back, right)."""
        l, h = self.arm_length_m, self.rotor_height_m
        return np.array([[l, 0.0, h], [0.0, l, h], [-l, 0.0, h], [0.0, -l, h]])

    @property
    def rotor_yaw_signs(self) -> np.ndarray:
        """(4,) sign of each rotor's yaw moment per unit thrust (+1: clockwise rotor)."""
        return np.array([1.0, -1.0, 1.0, -1.0])


def mixer_matrix(cfg: QuadrotorConfig) -> np.ndarray:
    """The (4, 4) matrix A with ``(f, M_x, M_y, M_z) = A @ T``.

    ``f`` (N) is the total thrust along body z, ``M`` (N m) the moment about the body origin in
    body axes, ``T`` (4,) the rotor thrusts (N) in the order front, left, back, right:
    ``M = sum_i p_i x (0, 0, T_i) + c s_i T_i e_3``.

    >>> print(np.round(mixer_matrix(QuadrotorConfig()), 3) + 0.0)
    [[ 1.     1.     1.     1.   ]
     [ 0.     0.21   0.    -0.21 ]
     [-0.21   0.     0.21   0.   ]
     [ 0.016 -0.016  0.016 -0.016]]
    """
    p = cfg.rotor_positions_m
    A = np.zeros((4, 4))
    A[0] = 1.0
    A[1] = p[:, 1]
    A[2] = -p[:, 0]
    A[3] = cfg.moment_constant_m * cfg.rotor_yaw_signs
    return A


def mix(cfg: QuadrotorConfig, f: float, M: np.ndarray) -> tuple[np.ndarray, bool]:
    """Rotor thrusts for the total thrust ``f`` (N) and body moment ``M`` (3,) (N m), saturated.

    Saturation keeps the thrust and the roll / pitch moments first: when ``A^-1 (f, M)`` leaves
    ``[T_min, T_max]`` the yaw moment is scaled down until it fits (or to 0), then the roll /
    pitch moments likewise, then the thrusts are clipped.

    Returns
    -------
    T : (4,) rotor thrusts, N, inside ``cfg.thrust_limits_n``.
    saturated : whether any of the above changed the request.
    """
    A_inv = np.linalg.inv(mixer_matrix(cfg))
    lo, hi = cfg.thrust_limits_n
    w = np.array([f, *np.asarray(M, dtype=float)])

    def fits(v: np.ndarray) -> bool:
        T = A_inv @ v
        return bool(np.all(T >= lo - 1e-9) and np.all(T <= hi + 1e-9))

    if fits(w):
        return A_inv @ w, False
    for idx in ((3,), (1, 2)):
        k = _largest_scale(lambda s, idx=idx: fits(_scaled(w, idx, s)))
        w = _scaled(w, idx, k)
        if fits(w):
            break
    return np.clip(A_inv @ w, lo, hi), True


def _scaled(w: np.ndarray, idx: tuple[int, ...], s: float) -> np.ndarray:
    out = w.copy()
    out[list(idx)] *= s
    return out


def _largest_scale(fits, iters: int = 20) -> float:
    """Largest s in [0, 1] with fits(s) (bisection; 0 if even s = 0 does not fit)."""
    if not fits(0.0):
        return 0.0
    a, b = 0.0, 1.0
    for _ in range(iters):
        m = 0.5 * (a + b)
        a, b = (m, b) if fits(m) else (a, m)
    return a


def vee(S: np.ndarray) -> np.ndarray:
    """The vector of a skew-symmetric (3, 3) matrix (the inverse of ``skew``).

    >>> from vismanip.spatial import skew
    >>> print(vee(skew(np.array([1.0, 2.0, 3.0]))))
    [1. 2. 3.]
    """
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of :class:`GeometricAutopilot`, as closed-loop natural frequencies and damping.

    The tracking law's gains follow from the vehicle's mass ``m`` and inertia ``J``:
    ``k_x = m w_x^2``, ``k_v = 2 zeta_x w_x m`` (Lee et al. eq. 15), ``K_R = J w_R^2``,
    ``K_Omega = 2 zeta_R w_R J`` (eq. 16), the integral gains ``k_i = m w_x^3 ki_ratio_x`` and
    ``K_I = J w_R^3 ki_ratio_R`` (Goodarzi et al.).

    Attributes
    ----------
    position_omega_rad_s, position_zeta : w_x (rad/s), zeta_x of the translational loop.
    attitude_omega_rad_s, attitude_zeta : w_R (rad/s), zeta_R of the roll / pitch loop.
    yaw_omega_rad_s : w_R of the yaw axis, rad/s (its damping is ``attitude_zeta``).
    ki_ratio_x, ki_ratio_R : integral gains relative to ``w^3`` (0 switches them off).
    integral_limit_x_n, integral_limit_R_nm : clamps of the integral terms, N and N m.
    reference_omega_rad_s : w_r of the critically damped second-order reference model that
        smooths the velocity and yaw-rate references, rad/s (class doc).
    max_tilt_rad : the thrust direction is kept within this angle of the vertical, rad.
    """

    position_omega_rad_s: float = 3.0
    position_zeta: float = 1.0
    attitude_omega_rad_s: float = 18.0
    attitude_zeta: float = 0.9
    yaw_omega_rad_s: float = 6.0
    ki_ratio_x: float = 0.1
    ki_ratio_R: float = 0.1
    integral_limit_x_n: float = 5.0
    integral_limit_R_nm: float = 2.0
    reference_omega_rad_s: float = 6.0
    max_tilt_rad: float = 0.6

    def __post_init__(self) -> None:
        for name in ("position_omega_rad_s", "position_zeta", "attitude_omega_rad_s", "attitude_zeta",
                     "yaw_omega_rad_s", "reference_omega_rad_s"):
            check_positive(f"autopilot.{name}", getattr(self, name))
        for name in ("ki_ratio_x", "ki_ratio_R", "integral_limit_x_n", "integral_limit_R_nm"):
            check_range(f"autopilot.{name}", getattr(self, name), 0.0, 1e3)
        check_range("autopilot.max_tilt_rad", self.max_tilt_rad, 0.05, 1.4)


@dataclass(frozen=True)
class AutopilotOutput:
    """One autopilot cycle: total thrust ``f`` (N), body moment ``M`` (3,) (N m), rotor thrusts
    ``T`` (4,) (N, saturated), whether the mixer saturated, and the desired attitude ``R_d``
    (3, 3) (world from desired body)."""

    f: float
    M: np.ndarray
    T: np.ndarray
    saturated: bool
    R_d: np.ndarray


class GeometricAutopilot:
    """The vehicle's inner loop: velocity and yaw-rate references in, rotor thrusts out.

    References (what a visual servo produces): ``v_ref`` (3,), m/s, in the **world** frame
    (z up), and ``yaw_rate_ref``, rad/s, about the world z. A reference model (critically
    damped, second order, natural frequency ``w_r``) smooths them and integrates them into
    the tracking law's desired trajectory (module doc)::

        a_f' = w_r^2 (v_ref - v_f) - 2 w_r a_f,   v_f' = a_f,   x_d' = v_f,   a_d = a_f
        j_f' = w_r^2 (r_ref - r_f) - 2 w_r j_f,   r_f' = j_f,   psi_d' = r_f

    so that a constant zero reference holds the position and heading (no drift), and a step in
    a reference is followed by the reference model's response (10-90 % rise 3.36 / w_r s)
    plus the vehicle's lag, with a continuous desired acceleration (a first-order reference
    model jumps ``a_d``, which the tilting vehicle cannot follow: 28 % overshoot, measured).
    Tracking law (Lee et al. 2010, eqs. 15-16; integral terms after Goodarzi et al. 2013)::

        e_x = x - x_d,  e_v = v - v_f
        F   = -k_x e_x - k_v e_v - k_i int e_x + m g e_3 + m a_d        (desired thrust vector)
        b_3d = F / |F|,  b_1c = (cos psi_d, sin psi_d, 0),  b_2d = b_3d x b_1c / |.|,
        R_d = [b_2d x b_3d, b_2d, b_3d],  f = F . R e_3
        e_R = vee(R_d^T R - R^T R_d) / 2,  e_Om = Om - R^T R_d Om_d,  Om_d = (0, 0, r_f)
        M   = -K_R e_R - K_Om e_Om - K_I int e_R + Om x J Om

    (the terms of eq. 16 with the derivative of ``Om_d`` are left out: the desired attitude
    changes slowly next to the attitude loop). The state the law reads is the true vehicle
    state, as an autopilot with a good state estimator has it; the skill does not see it.

    Parameters
    ----------
    config : the vehicle (for the mixer and limits).
    mass_kg : the mass the law compensates, kg (vehicle plus arm, as identified once).
    inertia_kg_m2 : (3,) or (3, 3) inertia the law uses, body axes, kg m^2.
    gains : :class:`AutopilotGains`.

    Examples
    --------
    >>> ap = GeometricAutopilot(QuadrotorConfig(), 1.04, (0.01, 0.01, 0.02))
    >>> ap.reset(np.zeros(3), 0.0)
    >>> out = ap.update(0.002, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    >>> print(f"{out.f:.3f}", np.round(out.T, 3))
    10.202 [2.551 2.551 2.551 2.551]
    """

    def __init__(self, config: QuadrotorConfig, mass_kg: float, inertia_kg_m2, gains: AutopilotGains | None = None) -> None:
        check_positive("mass_kg", mass_kg)
        J = np.asarray(inertia_kg_m2, dtype=float)
        if J.shape == (3,):
            J = np.diag(J)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise ValueError(f"inertia_kg_m2: expected (3,) or (3, 3) finite values, got shape {J.shape}")
        self.config, self.m, self.J = config, float(mass_kg), J
        self.gains = gains or AutopilotGains()
        g = self.gains
        self.k_x = self.m * g.position_omega_rad_s**2
        self.k_v = 2.0 * g.position_zeta * g.position_omega_rad_s * self.m
        self.k_i = self.m * g.position_omega_rad_s**3 * g.ki_ratio_x
        w_R = np.array([g.attitude_omega_rad_s, g.attitude_omega_rad_s, g.yaw_omega_rad_s])
        Jd = np.diag(J)
        self.K_R = Jd * w_R**2
        self.K_Om = 2.0 * g.attitude_zeta * w_R * Jd
        self.K_I = Jd * w_R**3 * g.ki_ratio_R
        self.reset(np.zeros(3), 0.0)

    def reset(self, x: np.ndarray, yaw: float, moment_trim_nm: np.ndarray | None = None) -> None:
        """Hold position ``x`` (3,) (world, m) and heading ``yaw`` (rad); zero references.

        ``moment_trim_nm`` (3,) (body, N m) pre-loads the attitude integral with a known static
        moment (the arm's weight about the body origin), as after a while of hovering.
        """
        self.x_d = as_vector("x", x, 3).copy()
        self.v_f, self.a_f = np.zeros(3), np.zeros(3)
        self.r_f, self.j_f = 0.0, 0.0
        self.psi_d = float(yaw)
        self.v_ref = np.zeros(3)
        self.yaw_rate_ref = 0.0
        self.int_x = np.zeros(3)
        self.int_R = np.zeros(3)
        if moment_trim_nm is not None:
            trim = as_vector("moment_trim_nm", moment_trim_nm, 3)
            self.int_R = -trim / np.where(self.K_I > 0, self.K_I, np.inf)

    def set_reference(self, v_ref: np.ndarray, yaw_rate_ref: float) -> None:
        """The servo's references: ``v_ref`` (3,) world-frame velocity, m/s; ``yaw_rate_ref``, rad/s."""
        self.v_ref = as_vector("v_ref", v_ref, 3).copy()
        self.yaw_rate_ref = float(yaw_rate_ref)

    def update(self, dt: float, x: np.ndarray, v: np.ndarray, R: np.ndarray, Om: np.ndarray) -> AutopilotOutput:
        """One cycle of length ``dt`` (s) from the vehicle state.

        Parameters
        ----------
        x, v : (3,) position and velocity of the body origin, world frame, m and m/s.
        R : (3, 3) R_world_body.
        Om : (3,) angular velocity in the body frame, rad/s.
        """
        g = self.gains
        w = g.reference_omega_rad_s
        self.a_f = self.a_f + (w * w * (self.v_ref - self.v_f) - 2.0 * w * self.a_f) * dt
        self.v_f = self.v_f + self.a_f * dt
        self.x_d = self.x_d + self.v_f * dt
        a_d = self.a_f
        self.j_f += (w * w * (self.yaw_rate_ref - self.r_f) - 2.0 * w * self.j_f) * dt
        self.r_f += self.j_f * dt
        self.psi_d += self.r_f * dt
        e_x, e_v = x - self.x_d, v - self.v_f
        self.int_x = np.clip(self.int_x + e_x * dt, -g.integral_limit_x_n / max(self.k_i, 1e-12),
                             g.integral_limit_x_n / max(self.k_i, 1e-12))
        F = -self.k_x * e_x - self.k_v * e_v - self.k_i * self.int_x + self.m * (GRAVITY * np.array([0, 0, 1.0]) + a_d)
        R_d = self._desired_attitude(F)
        f = float(F @ R[:, 2])
        Om_d = np.array([0.0, 0.0, self.r_f])
        e_R = 0.5 * vee(R_d.T @ R - R.T @ R_d)
        e_Om = Om - R.T @ R_d @ Om_d
        lim = g.integral_limit_R_nm / np.where(self.K_I > 0, self.K_I, np.inf)
        self.int_R = np.clip(self.int_R + e_R * dt, -lim, lim) if np.any(self.K_I > 0) else self.int_R
        M = -self.K_R * e_R - self.K_Om * e_Om - self.K_I * self.int_R + np.cross(Om, self.J @ Om)
        T, sat = mix(self.config, max(f, 0.0), M)
        return AutopilotOutput(f=f, M=M, T=T, saturated=sat, R_d=R_d)

    def _desired_attitude(self, F: np.ndarray) -> np.ndarray:
        """R_d from the thrust direction and the heading (Lee et al. Sec. IV), tilt limited."""
        b3 = F / max(np.linalg.norm(F), 1e-9)
        tilt = math.acos(float(np.clip(b3[2], -1.0, 1.0)))
        if tilt > self.gains.max_tilt_rad:
            h = b3[:2] / max(np.linalg.norm(b3[:2]), 1e-12)
            b3 = np.array([*(h * math.sin(self.gains.max_tilt_rad)), math.cos(self.gains.max_tilt_rad)])
        b1c = np.array([math.cos(self.psi_d), math.sin(self.psi_d), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        return np.column_stack([np.cross(b2, b3), b2, b3])

