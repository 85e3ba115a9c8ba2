"""Planar kinematics (report 003 III.2) against the 3-D chain of the spec."""

import math

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.robot.kinematics import fk
from vismanip.robot.models import get_robot
from vismanip.robot.planar import PlanarArm, planar_fk, planar_ik, planar_ik_all, planar_jacobian, planar_points


@pytest.fixture(scope="module")
def spec():
    return get_robot("openmanipulator-x")


@pytest.fixture(scope="module")
def arm(spec):
    return PlanarArm.from_spec(spec)


def test_from_spec_geometry(arm):
    np.testing.assert_allclose(arm.lengths, [math.hypot(0.024, 0.128), 0.124, 0.126])
    beta0 = math.atan2(0.128, 0.024)
    np.testing.assert_allclose(arm.offsets, [beta0, -beta0, 0.0])
    assert arm.signs == (-1.0, -1.0, -1.0)
    np.testing.assert_allclose(arm.p_shoulder_base, [0.012, 0.0, 0.0765])
    assert arm.reach == pytest.approx(0.38023, abs=1e-5)


def test_planar_fk_matches_3d_fk(spec, arm):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(spec.q_min, spec.q_max)
        theta, psi = arm.q_to_theta(q)
        x, y, phi = planar_fk(arm, theta)
        T = fk(spec, q)
        np.testing.assert_allclose(arm.to_base(np.array([x, y]), psi), T[:3, 3], atol=1e-12)
        # the gripper's x axis points at angle phi in the plane
        x_axis = T[:3, 0]
        u = np.array([math.cos(psi), math.sin(psi), 0.0])
        np.testing.assert_allclose(x_axis, math.cos(phi) * u + math.sin(phi) * np.array([0, 0, 1.0]), atol=1e-12)
        assert phi == pytest.approx(-(q[1] + q[2] + q[3]))
        np.testing.assert_allclose(planar_points(arm, theta)[-1], [x, y], atol=1e-15)


def test_joint_maps_round_trip(arm):
    q = np.array([0.3, -0.5, 0.2, 1.1])
    theta, psi = arm.q_to_theta(q)
    np.testing.assert_allclose(arm.theta_to_q(theta, psi), q)
    qd = np.array([0.1, 1.0, -2.0, 0.5])
    np.testing.assert_allclose(arm.thetad_to_qd(arm.qd_to_thetad(qd), 0.1), qd)
    psi2, xy = arm.from_base(arm.to_base(np.array([0.5, -0.1]), 0.7))
    assert psi2 == pytest.approx(0.7)
    np.testing.assert_allclose(xy, [0.5, -0.1], atol=1e-15)


def test_planar_jacobian_against_finite_differences(arm):
    theta = np.array([1.1, -0.7, 0.4])
    J = planar_jacobian(arm, theta)
    h = 1e-6
    fd = np.column_stack([(planar_fk(arm, theta + h * e) - planar_fk(arm, theta - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, fd, atol=1e-9)


def test_ik_round_trip_both_elbows(spec, arm):
    rng = np.random.default_rng(2)
    n_ok = 0
    for _ in range(200):
        q = rng.uniform(spec.q_min, spec.q_max)
        theta, _ = arm.q_to_theta(q)
        x, y, phi = planar_fk(arm, theta)
        elbow = "up" if theta[1] <= 0 else "down"
        res = planar_ik(arm, x, y, phi, elbow)
        assert res.success, res.reason
        np.testing.assert_allclose(planar_fk(arm, res.theta), [x, y, phi], atol=1e-10)
        np.testing.assert_allclose(res.theta, theta, atol=1e-8)
        # the other elbow reaches the same pose (limits aside)
        other = planar_ik(arm, x, y, phi, "down" if elbow == "up" else "up", check_limits=False)
        assert other.success
        np.testing.assert_allclose(planar_fk(arm, other.theta)[:2], [x, y], atol=1e-10)
        n_ok += 1
    assert n_ok == 200


def test_ik_unreachable_and_limits(arm):
    res = planar_ik(arm, 0.6, 0.1, 0.0)
    assert not res.success and "beyond the reach" in res.reason
    assert np.all(np.isnan(res.theta))
    l1, l2, l3 = arm.lengths
    res = planar_ik(arm, l3, 0.0, 0.0)  # wrist at the shoulder: inside the inner radius
    assert not res.success and "inside the inner radius" in res.reason
    # elbow-down with a strongly bent elbow violates joint 3's range (theta_2 <= 0.185 rad)
    theta = np.array([1.0, 1.2, 0.0])
    x, y, phi = planar_fk(arm, theta)
    res = planar_ik(arm, x, y, phi, "down")
    assert not res.success and "outside the joint limits" in res.reason
    assert [r.elbow for r in planar_ik_all(arm, x, y, phi)] == ["up", "down"]


def test_stretched_arm_is_exactly_straight(arm):
    res = planar_ik(arm, arm.reach * math.cos(2.2), arm.reach * math.sin(2.2), 2.2)
    assert res.success
    assert res.theta[1] == 0.0 and res.theta[2] == pytest.approx(0.0, abs=1e-12)


def test_bad_inputs():
    with pytest.raises(ConfigError, match="revolute about"):
        PlanarArm.from_spec(get_robot("panda"), pitch_joints=(4, 5, 6))
    with pytest.raises(ConfigError, match="lengths"):
        PlanarArm(lengths=(0.1, -0.1, 0.1))
    arm = PlanarArm(lengths=(0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match=r"theta: expected shape \(3,\), got \(2,\)"):
        planar_fk(arm, np.zeros(2))
    with pytest.raises(ValueError, match="elbow"):
        planar_ik(arm, 0.1, 0.1, 0.0, "left")
