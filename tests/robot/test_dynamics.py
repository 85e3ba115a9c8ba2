"""Lagrangian dynamics (report 003 III.3-III.4) against Newton-Euler, finite differences,
the report's closed form and energy conservation."""

import math

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.robot.dynamics import (
    JointAttributes,
    PlanarLinkParams,
    coriolis,
    forward_dynamics,
    friction_torque,
    gravity_jacobian,
    gravity_torque,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    mass_matrix_derivatives,
    potential_energy,
    report_coriolis_vector,
    report_friction,
    report_gravity,
    report_mass_matrix,
    report_params_from_spec,
    simulate,
)
from vismanip.robot.models import get_robot
from vismanip.robot.planar import PlanarArm
from vismanip.robot.spec import JointSpec, RobotSpec
from vismanip.spatial import make_T

G = (0.0, 0.0, -9.81)


@pytest.fixture(scope="module")
def omx():
    return get_robot("openmanipulator-x")


@pytest.fixture(scope="module")
def panda():
    return get_robot("panda")


def _rand(spec, rng):
    return rng.uniform(spec.q_min, spec.q_max), rng.normal(size=spec.n) * 2.0, rng.normal(size=spec.n) * 10.0


def planar3(m, l, lc, I):
    """A planar 3R arm moving in the x-y plane (axes z), CoMs on the link lines: the report's model."""
    joints = []
    for i in range(3):
        joints.append(
            JointSpec(
                name=f"j{i + 1}",
                T_prev_joint=make_T(t=[l[i - 1], 0.0, 0.0]) if i else np.eye(4),
                axis=np.array([0.0, 0.0, 1.0]),
                q_min=-10.0,
                q_max=10.0,
                qd_max=10.0,
                qdd_max=100.0,
                mass=m[i],
                com=np.array([lc[i], 0.0, 0.0]),
                inertia=np.array([1e-4, 1e-4, I[i]]),
            )
        )
    return RobotSpec("planar3", tuple(joints), T_last_ee=make_T(t=[l[2], 0.0, 0.0]))


@pytest.mark.parametrize("name", ["omx", "panda"])
def test_mass_matrix_symmetric_positive_definite(name, request):
    spec = request.getfixturevalue(name)
    rng = np.random.default_rng(0)
    for _ in range(100):
        M = mass_matrix(spec, rng.uniform(spec.q_min, spec.q_max))
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        np.linalg.cholesky(M)  # raises unless positive definite
        assert np.min(np.linalg.eigvalsh(M)) > 0


@pytest.mark.parametrize("name", ["omx", "panda"])
def test_newton_euler_equals_lagrangian(name, request):
    spec = request.getfixturevalue(name)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd, qdd = _rand(spec, rng)
        tau = inverse_dynamics(spec, q, qd, qdd, G)
        lag = mass_matrix(spec, q) @ qdd + coriolis(spec, q, qd) @ qd + gravity_torque(spec, q, G)
        np.testing.assert_allclose(tau, lag, atol=1e-12 * max(1.0, np.abs(tau).max()))


def test_derivatives_against_finite_differences(omx):
    rng = np.random.default_rng(2)
    q = rng.uniform(omx.q_min, omx.q_max)
    h = 1e-6
    E = np.eye(omx.n)
    fd_M = np.array([(mass_matrix(omx, q + h * e) - mass_matrix(omx, q - h * e)) / (2 * h) for e in E])
    np.testing.assert_allclose(mass_matrix_derivatives(omx, q), fd_M, atol=1e-10)
    fd_G = np.column_stack([(gravity_torque(omx, q + h * e, G) - gravity_torque(omx, q - h * e, G)) / (2 * h) for e in E])
    np.testing.assert_allclose(gravity_jacobian(omx, q, G), fd_G, atol=1e-9)
    # G = dP/dq (report III.3.3)
    fd_P = np.array([(potential_energy(omx, q + h * e, G) - potential_energy(omx, q - h * e, G)) / (2 * h) for e in E])
    np.testing.assert_allclose(gravity_torque(omx, q, G), fd_P, atol=1e-9)


@pytest.mark.parametrize("name", ["omx", "panda"])
def test_mdot_minus_2c_is_skew_symmetric(name, request):
    spec = request.getfixturevalue(name)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd, _ = _rand(spec, rng)
        Mdot = np.tensordot(qd, mass_matrix_derivatives(spec, q), axes=1)
        N = Mdot - 2.0 * coriolis(spec, q, qd)
        np.testing.assert_allclose(N, -N.T, atol=1e-12)
        x = rng.normal(size=spec.n)
        assert abs(x @ N @ x) < 1e-12


def test_report_closed_form_matches_general_form():
    m, l, lc, I = (0.2, 0.15, 0.1), (0.3, 0.25, 0.12), (0.14, 0.1, 0.05), (2e-3, 1e-3, 4e-4)
    spec = planar3(m, l, lc, I)
    p = PlanarLinkParams(m, l, lc, I)
    g_plane = (0.0, -9.81, 0.0)  # the report's y is up
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-3, 3, 3)
        qd = rng.normal(size=3) * 2
        np.testing.assert_allclose(report_mass_matrix(p, q), mass_matrix(spec, q), atol=1e-14)
        np.testing.assert_allclose(report_coriolis_vector(p, q, qd), coriolis(spec, q, qd) @ qd, atol=1e-13)
        np.testing.assert_allclose(report_gravity(p, q), gravity_torque(spec, q, g_plane), atol=1e-13)
    # the report's own remark: G is largest with the arm stretched horizontally (q = 0)
    assert np.all(np.abs(report_gravity(p, np.zeros(3))) >= np.abs(report_gravity(p, rng.uniform(-3, 3, 3))) - 1e-12)


def test_report_model_of_the_omx_is_an_approximation(omx):
    """The report's on-the-line CoMs vs the URDF inertials: M within 20 %, G within 10 % at home."""
    arm = PlanarArm.from_spec(omx)
    p = report_params_from_spec(omx, arm)
    q = omx.q_home
    theta, _ = arm.q_to_theta(q)
    M_full = mass_matrix(omx, q)[1:, 1:]  # signs are all -1: M in theta equals M in q
    M_rep = report_mass_matrix(p, theta)
    assert np.max(np.abs(M_rep - M_full) / np.abs(M_full).max()) < 0.2
    G_full = -gravity_torque(omx, q, G)[1:]  # tau_theta = sign * tau_q
    G_rep = report_gravity(p, theta)
    assert np.max(np.abs(G_rep - G_full)) < 0.1 * np.abs(G_full).max()


def test_report_friction_as_printed_and_why_it_is_not_used():
    p = PlanarLinkParams((0.1, 0.1, 0.2), (0.13, 0.124, 0.126), (0.06, 0.06, 0.06), (1e-4, 1e-4, 1e-4))
    q = np.array([0.5, 0.3, -0.2])
    qd = np.array([1.0, -2.0, 0.5])
    m3 = 0.2
    l1, l2, l3 = p.l
    S1 = l1**2 * math.sin(0.5) + l2**2 * math.sin(0.8) + l3**2 * math.sin(0.6)
    np.testing.assert_allclose(report_friction(p, q, qd)[0], -m3 * S1 * 1.0)
    # it enters as -Ff: its power qd . (-Ff) is positive here, i.e. it injects energy
    assert qd @ (-report_friction(p, q, qd)) > 0


def _energy(spec, q, qd, drive=None):
    return kinetic_energy(spec, q, qd, drive) + potential_energy(spec, q, G)


def test_frictionless_simulation_conserves_energy(omx):
    q0 = omx.q_home + np.array([0.0, 0.4, -0.3, 0.5])
    qd0 = np.array([1.0, -1.0, 2.0, 0.5])
    res = simulate(omx, q0, qd0, lambda t, q, qd: np.zeros(4), 0.4, 5e-4, G)
    E = np.array([_energy(omx, q, qd) for q, qd in zip(res.q[::40], res.qd[::40])])
    assert np.ptp(E) / abs(E[0]) < 1e-7
    assert np.ptp(res.q[:, 1]) > 0.1  # it really moved


def test_damping_dissipates_and_armature_enters_m(omx):
    drive = JointAttributes.uniform(4, armature=1e-3, damping=0.02, frictionloss=0.01)
    q0 = omx.q_home
    res = simulate(omx, q0, np.array([0.0, 2.0, -2.0, 3.0]), lambda t, q, qd: gravity_torque(omx, q, G), 0.3, 1e-3, G, drive)
    # with gravity compensated only the kinetic energy changes; it must decrease
    K = np.array([kinetic_energy(omx, q, qd, drive) for q, qd in zip(res.q[::10], res.qd[::10])])
    assert np.all(np.diff(K) < 1e-12) and K[-1] < 0.5 * K[0]
    q, qd, qdd = omx.q_home, np.array([0.1, 0.2, 0.3, 0.4]), np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(mass_matrix(omx, q, drive) - mass_matrix(omx, q), 1e-3 * np.eye(4))
    tau = inverse_dynamics(omx, q, qd, qdd, G, drive)
    tau0 = inverse_dynamics(omx, q, qd, qdd, G)
    np.testing.assert_allclose(tau - tau0, 1e-3 * qdd + friction_torque(drive, qd))
    np.testing.assert_allclose(forward_dynamics(omx, q, qd, tau, G, drive), qdd, atol=1e-9)


def test_prismatic_joint_in_newton_euler():
    joints = (
        JointSpec("r", np.eye(4), np.array([0.0, 0.0, 1.0]), -3, 3, 1, 1, mass=1.0, com=np.array([0.1, 0, 0])),
        JointSpec("p", make_T(t=[0.2, 0, 0]), np.array([1.0, 0.0, 0.0]), -1, 1, 1, 1, kind="prismatic", mass=0.5, com=np.zeros(3)),
    )
    spec = RobotSpec("rp", joints)
    q = np.array([0.3, 0.1])
    M = mass_matrix(spec, q)
    cols = np.column_stack([inverse_dynamics(spec, q, np.zeros(2), e, (0, 0, 0)) for e in np.eye(2)])
    np.testing.assert_allclose(M, cols, atol=1e-14)
    # centrifugal force on the slider: m (0.2 + q2) w^2 outwards, the joint must pull it in
    tau = inverse_dynamics(spec, q, np.array([2.0, 0.0]), np.zeros(2), (0, 0, 0))
    assert tau[1] == pytest.approx(-0.5 * 0.3 * 4.0)
    with pytest.raises(ValueError, match="revolute joints only"):
        coriolis(spec, q, np.zeros(2))


def test_input_errors(omx):
    with pytest.raises(ValueError, match=r"q: expected shape \(4,\)"):
        mass_matrix(omx, np.zeros(3))
    with pytest.raises(ValueError, match="gravity must be a"):
        gravity_torque(omx, np.zeros(4), (0, -9.81))
    with pytest.raises(ConfigError, match="JointAttributes.damping"):
        JointAttributes((0.0,) * 4, (0.0, -1.0, 0.0, 0.0), (0.0,) * 4)
    with pytest.raises(ValueError, match="JointAttributes has 2 joints"):
        mass_matrix(omx, np.zeros(4), JointAttributes.zeros(2))
    with pytest.raises(ConfigError, match="PlanarLinkParams.m"):
        PlanarLinkParams((1.0, 1.0), (1, 1, 1), (1, 1, 1), (1, 1, 1))
