"""Tests of the redundant epipolar scan (papers/001, Sec. II.B.1, eq. 5)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from vismanip.camera.epipolar import click_ray_in_cam2, depth_on_ray
from vismanip.errors import ConfigError
from vismanip.features.line import line_interaction_from_plucker
from vismanip.servo.redundant import (
    ScanGains,
    epipolar_scan_twist,
    null_space_projector,
    redundant_twist,
)
from vismanip.spatial import inv_T, look_at_R, make_T, skew


def _step(T_c1_c2, v, dt):
    X = np.zeros((4, 4))
    X[:3, :3], X[:3, 3] = skew(v[3:]), v[:3]
    return T_c1_c2 @ expm(X * dt)


def _start(rng):
    """Camera 1 is the world; camera 2 about 0.5 m beside it, looking roughly at the scene."""
    eye = np.array([0.5, -0.2, 0.1]) + rng.uniform(-0.05, 0.05, 3)
    target = np.array([0.1, 0.1, 1.0]) + rng.uniform(-0.2, 0.2, 3)
    return make_T(look_at_R(eye, target, up=[0.0, -1.0, 0.0]), eye)


def _run(gains, xy1, T_c1_c2, steps=300, dt=0.01):
    e1s, poses = [], []
    for _ in range(steps):
        cmd = epipolar_scan_twist(inv_T(T_c1_c2), xy1, gains)
        e1s.append(cmd.e1)
        poses.append(T_c1_c2)
        T_c1_c2 = _step(T_c1_c2, cmd.v_cam, dt)
    return np.array(e1s), poses, dt * np.arange(steps)


def test_null_space_projector_properties():
    rng = np.random.default_rng(0)
    for k in (1, 2, 4):
        L1 = rng.normal(size=(k, 6))
        P = null_space_projector(L1)
        np.testing.assert_allclose(L1 @ P, 0.0, atol=1e-12)
        np.testing.assert_allclose(P @ P, P, atol=1e-12)
        np.testing.assert_allclose(P, P.T, atol=1e-12)
        assert np.trace(P) == pytest.approx(6 - k)


def test_secondary_does_not_disturb_the_primary():
    rng = np.random.default_rng(1)
    for mode in ("translate", "pan"):
        for _ in range(10):
            T = inv_T(_start(rng))
            xy1 = rng.uniform(-0.2, 0.2, 2)
            cmd = epipolar_scan_twist(T, xy1, ScanGains(v_scan=0.1, mode=mode))
            np.testing.assert_allclose(cmd.L1 @ cmd.P, 0.0, atol=1e-12)
            # both scan motions leave the image of the ray unchanged: in the kernel of the true L1
            _, L1 = line_interaction_from_plucker(*click_ray_in_cam2(T, xy1))
            np.testing.assert_allclose(L1 @ cmd.L2[0], 0.0, atol=1e-12)
            # so the primary part of the twist is the same with and without scanning
            still = epipolar_scan_twist(T, xy1, ScanGains(v_scan=0.0, mode=mode))
            np.testing.assert_allclose(L1 @ cmd.v_cam, L1 @ still.v_cam, atol=1e-12)
            assert cmd.scan_rate == pytest.approx(0.1)


@pytest.mark.parametrize("mode", ["translate", "pan"])
@pytest.mark.parametrize("rotation_only", [False, True])
def test_primary_error_decreases_exponentially_while_scanning(mode, rotation_only):
    rng = np.random.default_rng(2)
    xy1 = np.array([0.08, -0.05])
    T0 = _start(rng)
    v = 0.05 if mode == "translate" else 0.1
    gains = ScanGains(lambda1=2.0, v_scan=v, mode=mode, rotation_only=rotation_only)
    e1, poses, t = _run(gains, xy1, T0)
    assert np.abs(e1[0]).max() > 0.05  # starts well off the goal
    expected = e1[0] * np.exp(-gains.lambda1 * t)[:, None]
    np.testing.assert_allclose(e1, expected, atol=0.03 * np.abs(e1[0]).max())  # Euler steps, dt = 10 ms
    assert np.abs(e1[-1]).max() < 1e-2 * np.abs(e1[0]).max()
    # the scan went on: the ray point at the image centre column moved away from camera 1
    def centre_depth(T_c1_c2):
        return float(depth_on_ray(inv_T(T_c1_c2), xy1, [0.0, 0.0]))
    assert centre_depth(poses[-1]) > centre_depth(poses[100]) + 0.05
    if mode == "translate":  # the camera moved 2 s x 5 cm/s along the ray after centring
        d = poses[-1][:3, 3] - poses[100][:3, 3]
        ray = np.append(xy1, 1.0) / np.linalg.norm(np.append(xy1, 1.0))
        assert d @ ray == pytest.approx(v * (t[-1] - t[100]), rel=0.05)


def test_bad_inputs():
    with pytest.raises(ConfigError, match="ScanGains.mode: expected one of"):
        ScanGains(mode="zigzag")
    with pytest.raises(ConfigError, match="ScanGains.lambda1: expected a value > 0"):
        ScanGains(lambda1=0.0)
    with pytest.raises(ValueError, match=r"e1: expected shape \(2,\)"):
        redundant_twist(np.ones((2, 6)), [1.0], np.ones((1, 6)), [0.0], 1.0, 1.0)
    with pytest.raises(ValueError, match="L2: expected 6 columns like L1"):
        redundant_twist(np.ones((2, 6)), [1.0, 0.0], np.ones((1, 5)), [0.0], 1.0, 1.0)
