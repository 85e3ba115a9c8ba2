"""Analytic IK of the CataLyst-5 (papers/004 eqs. 31-44): round trips over the joint ranges,
failures with reasons."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.robot.ik_crs import A2, A3, D1, D5, crs_ik_from_T, crs_ik_pose, crs_ik_position
from vismanip.robot.kinematics import fk
from vismanip.robot.models.crs_catalyst5 import crs_catalyst5, crs_working_volume
from vismanip.spatial import make_T, rotz


@pytest.fixture(scope="module")
def spec():
    return crs_catalyst5()


def test_pose_round_trip_over_the_joint_ranges(spec):
    """random q in range -> fk -> IK from the pose -> the same q and the same pose."""
    rng = np.random.default_rng(1)
    worst_p, worst_R, worst_q = 0.0, 0.0, 0.0
    for _ in range(1000):
        q = rng.uniform(spec.q_min, spec.q_max)
        T = fk(spec, q)
        res = crs_ik_from_T(T, spec)
        assert res.success, (res.reason, np.degrees(q))
        T2 = fk(spec, res.q)
        worst_p = max(worst_p, float(np.abs(T2[:3, 3] - T[:3, 3]).max()))
        worst_R = max(worst_R, float(np.abs(T2[:3, :3] - T[:3, :3]).max()))
        worst_q = max(worst_q, float(np.abs(res.q - q).max()))
    assert worst_p < 1e-9  # m
    assert worst_R < 1e-9  # approach (pitch) and roll: all of R is reachable for these poses
    assert worst_q < 1e-6  # unique elbow-up solution inside the ranges


def test_position_round_trip_with_the_wrist_held(spec):
    """The interception mode: q4, q5 held; fk position matches to 1e-9 m."""
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(1000):
        q = rng.uniform(spec.q_min, spec.q_max)
        p = fk(spec, q)[:3, 3]
        res = crs_ik_position(p, q4=q[3], q5=q[4], spec=spec, elbow="auto")
        assert res.success, (res.reason, np.degrees(q))
        assert res.q[3] == q[3] and res.q[4] == q[4]
        worst = max(worst, float(np.abs(fk(spec, res.q)[:3, 3] - p).max()))
    assert worst < 1e-9


def test_position_ik_elbow_up_recovers_q_when_the_effective_elbow_is_up(spec):
    rng = np.random.default_rng(3)
    n = 0
    for _ in range(300):
        q = rng.uniform(spec.q_min, spec.q_max)
        q[3] = 0.0  # tool along the forearm: the effective elbow angle is pi/2 + q3 >= 0
        res = crs_ik_position(fk(spec, q)[:3, 3], 0.0, q[4], spec)
        assert res.success and res.elbow == "up"
        np.testing.assert_allclose(res.q, q, atol=1e-7)
        n += 1
    assert n == 300


def test_home_and_the_thesis_triangle(spec):
    """At home: theta_1 = 0, the wrist at (254, 0, 508) mm, |r| (eq. 37) = 254 sqrt(2) and
    the thesis' beta = arccos(r / (a2 + a3)) (eq. 41) = 45 deg."""
    T = fk(spec, spec.q_home)
    res = crs_ik_from_T(T, spec)
    assert res.success and res.reason == "ok"
    np.testing.assert_allclose(res.q, 0.0, atol=1e-12)
    np.testing.assert_allclose(res.wrist_m, [0.254, 0.0, 0.508], atol=1e-12)
    assert res.r_m == pytest.approx(math.sqrt(2) * 0.254)
    assert math.degrees(math.acos(res.r_m / (A2 + A3))) == pytest.approx(45.0)
    # eq. 38 with the sign typo fixed gives theta_3 = 90 deg (DH) = q3 + pi/2 at home
    c3 = (res.r_m**2 - A2**2 - A3**2) / (2 * A2 * A3)
    assert math.degrees(math.acos(c3)) == pytest.approx(90.0)
    assert (D1, D5) == (0.254, 0.159)


def test_pose_ik_from_pitch_and_roll(spec):
    q = np.array([0.3, 0.4, -0.5, 0.2, -0.6])
    T = fk(spec, q)
    pitch = q[1] + q[2] + q[3]
    res = crs_ik_pose(T[:3, 3], pitch, q[4], spec)
    assert res.success
    np.testing.assert_allclose(res.q, q, atol=1e-9)


def test_out_of_reach(spec):
    res = crs_ik_position(np.array([1.5, 0.0, 0.5]), spec=spec)
    assert not res.success and res.reason == "out of reach"
    assert np.all(np.isnan(res.q))
    res = crs_ik_pose(np.array([0.0, 0.9, 0.3]), 0.0, spec=spec)
    assert res.reason == "out of reach"


def test_outside_joint_range_names_the_joint(spec):
    # behind home at home height needs q2 < 0 (Table 3: 0..50 deg)
    res = crs_ik_position(np.array([0.30, 0.0, 0.508]), spec=spec)
    assert not res.success
    assert res.reason.startswith("outside joint range: joint2 = ")
    assert "not in [0.0, 50.0] deg" in res.reason
    assert res.violations == ("joint2",)
    assert np.all(np.isfinite(res.q)) and res.q[1] < 0
    free = crs_ik_position(np.array([0.30, 0.0, 0.508]), spec=spec, check_limits=False)
    assert free.success
    np.testing.assert_allclose(fk(spec, free.q)[:3, 3], [0.30, 0.0, 0.508], atol=1e-12)


def test_singular_and_unreachable_orientations(spec):
    res = crs_ik_position(np.array([0.0, 0.0, 0.9]), spec=spec)
    assert not res.success and res.reason == "target on the waist axis"
    T = fk(spec, spec.q_home) @ make_T(rotz(0.0))
    T_bad = T.copy()
    T_bad[:3, :3] = T[:3, :3] @ np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])  # tilt a sideways
    res = crs_ik_from_T(T_bad, spec)
    assert not res.success and res.reason == "orientation not reachable by a 5-DoF arm"


def test_bad_input(spec):
    with pytest.raises(ValueError, match=r"p_world \(m\): expected shape \(3,\)"):
        crs_ik_position(np.array([0.4, 0.0]), spec=spec)
    with pytest.raises(ValueError, match=r"expected T_world_ee of shape \(4, 4\)"):
        crs_ik_from_T(np.eye(3), spec)


def test_reachable_fraction_of_the_working_volume(spec):
    """The Table 3 ranges leave part of the box unreachable with the wrist held at home
    (behind the home point q2 would have to be negative); pin the fraction so a change shows."""
    wv = crs_working_volume(spec)
    g = [np.linspace(lo, hi, 9) for lo, hi in zip(wv.lower, wv.upper)]
    P = np.array(np.meshgrid(*g, indexing="ij")).reshape(3, -1).T
    ok = np.mean([crs_ik_position(p, 0.0, 0.0, spec, elbow="auto").success for p in P])
    assert 0.65 < ok < 0.85
    assert crs_ik_position(wv.center, spec=spec).success
