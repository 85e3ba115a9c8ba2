"""Tests of the partitioned visual servoing law (lecture papers/000, slides 14-15/54)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from vismanip.errors import ConfigError
from vismanip.features.point import PointFeature
from vismanip.servo.partitioned import (
    PartitionedGains,
    ball_feature,
    dead_zone,
    gain_schedule,
    object_angular_velocity,
    partitioned_twist,
    rotational_law,
    translational_law,
)
from vismanip.spatial import look_at_R, skew

G = PartitionedGains(k_o=8.0, beta_o=1.5, e_b1=0.01, e_b2=0.05, e_b3=0.2, K_p=4.0)


def test_dead_zone_shape():
    assert np.all(dead_zone([0.005, -0.005], 0.01) == 0.0)
    assert np.all(dead_zone([0.01, 0.0], 0.01) == 0.0)  # on the boundary: still zero
    e = np.array([0.03, -0.04])  # |e| = 0.05
    t = dead_zone(e, 0.01)
    assert np.linalg.norm(t) == pytest.approx(0.04)  # |e| - e_b1
    np.testing.assert_allclose(t / np.linalg.norm(t), e / 0.05)  # same direction
    # continuous at the boundary
    assert np.linalg.norm(dead_zone([0.0100001, 0.0], 0.01)) < 1e-6


def test_gain_schedule_shape():
    k = lambda n: gain_schedule([n, 0.0], G)  # noqa: E731
    assert k(0.0) == k(0.03) == k(0.05) == G.k_o  # flat up to e_b2
    # continuous at e_b2, exponential between e_b2 and e_b3
    assert k(0.05 + 1e-9) == pytest.approx(G.k_o, rel=1e-6)
    assert k(0.1) == pytest.approx(G.k_o * math.exp(G.beta_o * (0.1 / 0.05 - 1)))
    assert k(0.07) < k(0.1) < k(0.2)
    # saturated beyond e_b3
    k_max = G.k_o * math.exp(G.beta_o * (0.2 / 0.05 - 1))
    assert k(0.2) == pytest.approx(k_max)
    assert k(0.5) == pytest.approx(k_max) and k(3.0) == pytest.approx(k_max)
    # depends on the norm only
    assert gain_schedule([0.06, 0.08], G) == pytest.approx(k(0.1))


def test_object_angular_velocity():
    p = np.array([0.2, -0.1, 2.0])
    v = np.array([0.5, 0.3, -4.0])
    w = object_angular_velocity(p, v)
    # v = w x p + (radial part along p)
    v_perp = v - p * (p @ v) / (p @ p)
    np.testing.assert_allclose(np.cross(w, p), v_perp, atol=1e-12)
    np.testing.assert_allclose(object_angular_velocity(p, 3.0 * p), 0.0, atol=1e-15)


def _sdot_numeric(p_o, pdot_o, pdot_c, omega, h=1e-6):
    """sdot of the ball's image when the camera moves with (pdot_c, omega) (cam frame) and the
    ball with pdot_o (absolute, expressed in cam): central differences."""

    def s_at(t):
        R = expm(skew(omega) * t)  # camera's rotation relative to its current frame
        c = pdot_c * t
        p = R.T @ (p_o + pdot_o * t - c)
        return p[:2] / p[2]

    return (s_at(h) - s_at(-h)) / (2 * h)


def test_law_gives_sdot_equal_K_tau_with_exact_estimates():
    # With exact estimates the law makes sdot = K_so(e_s) tau_eb1(e_s) exactly (slide 14/54):
    # checked against the image motion computed from the geometry.
    rng = np.random.default_rng(0)
    for _ in range(25):
        p_o = np.array([*rng.uniform(-0.6, 0.6, 2), 1.0]) * rng.uniform(0.5, 4.0)
        pdot_o = rng.normal(size=3) * 3.0
        pdot_c = rng.normal(size=3)
        cmd = rotational_law(ball_feature(p_o), p_o, pdot_o, pdot_c, G)
        sdot = _sdot_numeric(p_o, pdot_o, pdot_c, cmd.omega)
        np.testing.assert_allclose(sdot, cmd.gain * cmd.tau, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(cmd.e_s, -p_o[:2] / p_o[2])


def test_law_takes_the_features_error_and_interaction():
    # the measured s (not the projection of the estimate) gives e_s and L_so; the estimated
    # depth gives L_sp: the law reads both from the feature (ViSP's error() / interaction())
    p_o, pdot_o, pdot_c = np.array([0.3, -0.2, 2.5]), np.array([-2.0, 0.5, 1.0]), np.array([0.1, 0.2, 0.0])
    s = np.array([0.1, -0.1])
    f = ball_feature(p_o, s)
    assert f.Z == p_o[2]
    np.testing.assert_array_equal(f.s, s)
    cmd = rotational_law(f, p_o, pdot_o, pdot_c, G)
    np.testing.assert_array_equal(cmd.e_s, -f.error(np.zeros(2)))
    L_sp, L_so = f.interaction_split()
    omega_o = object_angular_velocity(p_o, pdot_o)
    rel = pdot_c - pdot_o + skew(-p_o) @ omega_o
    expected = np.linalg.pinv(L_so) @ (cmd.gain * cmd.tau - L_sp @ rel) + omega_o
    np.testing.assert_array_equal(cmd.omega, expected)
    # partitioned_twist builds the same feature from world quantities
    T = np.eye(4)
    out = partitioned_twist(T, np.zeros(3), np.zeros(3), p_o, pdot_o, G, s=s)
    np.testing.assert_array_equal(out.rotational.e_s, cmd.e_s)


def _simulate(p_ball0, v_ball0, c0, R0, v_cam_world, T=1.5, dt=1e-3, gains=G, feedforward=True, g=(0, 0, 0)):
    """Pure kinematics: the camera translates at a fixed world velocity, its rotation is the
    law's; the ball moves ballistically (gravity g). Returns the |e_s| history."""
    R, c = R0.copy(), np.array(c0, float)
    p, v = np.array(p_ball0, float), np.array(v_ball0, float)
    g = np.asarray(g, float)
    errs = []
    for _ in range(int(T / dt)):
        p_o = R.T @ (p - c)
        pdot_o = R.T @ v
        pdot_c = R.T @ v_cam_world
        cmd = rotational_law(ball_feature(p_o), p_o, pdot_o, pdot_c, gains, feedforward=feedforward)
        errs.append(np.linalg.norm(cmd.e_s))
        R = R @ expm(skew(cmd.omega) * dt)
        c = c + v_cam_world * dt
        p = p + v * dt + 0.5 * g * dt * dt
        v = v + g * dt
    return np.array(errs)


def test_closed_loop_static_ball_translating_camera_error_decays():
    # A static ball starts 0.25 (about 100 px) off-centre; the camera translates sideways at
    # 0.5 m/s and its rotation keeps the ball centred.
    c0 = np.array([0.0, 0.0, 1.0])
    ball = np.array([2.0, 0.0, 1.3])
    R0 = look_at_R(c0, ball + np.array([0.0, 0.4, -0.3]))
    errs = _simulate(ball, np.zeros(3), c0, R0, np.array([0.0, 0.5, 0.0]))
    assert errs[0] > 0.2
    # decays (the gain is at least k_o = 8/s: down to e_b2 well within 0.5 s) ...
    t_in = np.argmax(errs < G.e_b2) * 1e-3
    assert 0.0 < t_in < 0.5
    # ... monotonically while outside the dead zone ...
    outside = errs > G.e_b1 * 1.01
    d = np.diff(errs)
    assert np.all(d[outside[:-1]] < 1e-9)
    # ... and stays at the dead zone's edge afterwards
    assert errs[-500:].max() <= G.e_b1 * 1.02


def test_closed_loop_thrown_ball_feedforward_tracks_inside_the_dead_zone():
    # A ball thrown toward the camera (ballistic, 9.81 m/s^2), camera moving: with the
    # estimated-motion feed-forward the error stays in the dead zone once it has converged;
    # the plain law (no ball-motion terms) lags behind.
    c0 = np.array([0.0, 0.0, 1.0])
    ball, v_ball = np.array([3.0, 0.5, 1.2]), np.array([-4.0, -0.5, 2.5])
    R0 = look_at_R(c0, ball)
    kw = dict(T=0.55, g=(0, 0, -9.81))
    e_ff = _simulate(ball, v_ball, c0, R0, np.array([0.0, 0.3, 0.2]), **kw)
    e_fb = _simulate(ball, v_ball, c0, R0, np.array([0.0, 0.3, 0.2]), feedforward=False, **kw)
    assert e_ff[0] < G.e_b1  # starts centred
    assert e_ff.max() <= G.e_b1 * 1.02
    assert e_fb.max() > 2 * G.e_b1


def test_translational_law():
    R = look_at_R([0, 0, 1], [2, 0.5, 1])
    pdot, e_p = translational_law(R, [0.1, 0.0, 1.0], [0.3, 0.1, 1.2], [0.5, 0.0, 0.0], G)
    np.testing.assert_allclose(e_p, [0.2, 0.1, 0.2])
    np.testing.assert_allclose(R @ pdot, [0.5 + 4.0 * 0.2, 4.0 * 0.1, 4.0 * 0.2])
    G2 = PartitionedGains(K_p=(1.0, 2.0, 3.0))
    _, _ = translational_law(np.eye(3), np.zeros(3), np.ones(3), np.zeros(3), G2)
    np.testing.assert_allclose(translational_law(np.eye(3), np.zeros(3), np.ones(3), np.zeros(3), G2)[0], [1, 2, 3])


def test_partitioned_twist_composes_both_parts():
    T = np.eye(4)
    T[:3, :3] = look_at_R([0, 0, 1], [2, 0, 1.2])
    T[:3, 3] = [0, 0, 1]
    out = partitioned_twist(T, [0.1, 0, 1], [0, 0.2, 0], [2.0, 0.1, 1.3], [-3.0, 0, 1.0], G)
    assert out.v_c.shape == (6,)
    pdot_c, _ = translational_law(T[:3, :3], T[:3, 3], [0.1, 0, 1], [0, 0.2, 0], G)
    np.testing.assert_allclose(out.v_c[:3], pdot_c)
    np.testing.assert_allclose(out.v_c[3:], out.rotational.omega)


def test_gains_validation():
    with pytest.raises(ConfigError, match=r"PartitionedGains.e_b2: expected a value > e_b1"):
        PartitionedGains(e_b1=0.1, e_b2=0.05)
    with pytest.raises(ConfigError, match=r"PartitionedGains.e_b3: expected a value > e_b2"):
        PartitionedGains(e_b2=0.05, e_b3=0.05)
    with pytest.raises(ConfigError, match=r"PartitionedGains.k_o: expected a value > 0"):
        PartitionedGains(k_o=0.0)
    with pytest.raises(ConfigError, match=r"PartitionedGains.K_p: expected 3 finite numbers"):
        PartitionedGains(K_p=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"p_o_hat: expected the ball in front of the camera"):
        ball_feature([0, 0, -1.0])
    with pytest.raises(ValueError, match=r"p_o_hat: expected the ball in front of the camera"):
        rotational_law(PointFeature([0.0, 0.0], 1.0), [0, 0, -1.0], np.zeros(3), np.zeros(3), G)
    with pytest.raises(ValueError, match=r"s: expected finite values"):
        ball_feature([0, 0, 1.0], [np.nan, 0.0])
    with pytest.raises(ValueError, match=r"e_s: expected shape \(2,\)"):
        dead_zone([1.0, 2.0, 3.0], 0.1)
