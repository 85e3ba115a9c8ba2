"""estimation.stereo_vvs: stereo virtual visual servoing (paper 001, Sec. III-A.2, eq. 4) on synthetic points."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.estimation.stereo_vvs import (
    StereoVVSConfig,
    robust_weights,
    se3_exp,
    stereo_features,
    stereo_interaction_matrix,
    stereo_vvs_pose,
)
from vismanip.spatial import make_T, rot_axis_angle

K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
K_R = np.array([[480.0, 0, 310], [0, 485, 245], [0, 0, 1]])
T_LR = make_T(rot_axis_angle(np.array([0.0, 1.0, 0.1]), -0.04), [0.06, 0.001, -0.002])  # right camera in the left frame
T_TRUE = se3_exp(np.array([0.02, -0.03, 0.45, 0.3, -0.2, 0.1]))


def _model(rng, n=40):
    return rng.uniform([-0.06, -0.05, -0.04], [0.06, 0.05, 0.04], (n, 3))


def test_se3_exp_is_a_rigid_transform_and_a_group_exponential():
    xi = np.array([0.1, -0.2, 0.3, 0.4, -0.1, 0.2])
    T = se3_exp(xi)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(se3_exp(0.5 * xi) @ se3_exp(0.5 * xi), T, atol=1e-12)
    np.testing.assert_allclose(se3_exp(1e-10 * xi), np.eye(4), atol=1e-9)
    with pytest.raises(ValueError, match=r"xi: expected shape \(6,\)"):
        se3_exp(np.zeros(5))


def test_stacked_interaction_matrix_matches_finite_differences():
    """L of the stacked task (left, then right through V_right_left) vs central differences of
    the features when the virtual LEFT camera moves by a small twist (T <- exp(-h e_k) T)."""
    rng = np.random.default_rng(0)
    P = _model(rng, 8)
    L = stereo_interaction_matrix(T_TRUE, P, K, K_R, T_LR)
    assert L.shape == (32, 6)
    h = 1e-6
    J = np.zeros_like(L)
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        sp = np.concatenate([x.reshape(-1) for x in stereo_features(se3_exp(-d) @ T_TRUE, P, K, K_R, T_LR)])
        sm = np.concatenate([x.reshape(-1) for x in stereo_features(se3_exp(d) @ T_TRUE, P, K, K_R, T_LR)])
        J[:, k] = (sp - sm) / (2 * h)
    np.testing.assert_allclose(L, J, rtol=1e-6, atol=1e-4)


def test_noiseless_pose_is_recovered_exactly():
    rng = np.random.default_rng(1)
    P = _model(rng)
    uv_l, uv_r = stereo_features(T_TRUE, P, K, K_R, T_LR)
    T0 = se3_exp(np.array([0.03, -0.02, 0.05, 0.1, 0.08, -0.1])) @ T_TRUE
    res = stereo_vvs_pose(P, uv_l, uv_r, K, K_R, T_LR, T0)
    assert res.converged and res.success and res.iterations < 30
    np.testing.assert_allclose(res.T_cam_obj, T_TRUE, atol=1e-9)
    assert res.residual_rms_px < 1e-6
    assert np.all(res.weights == 1.0)


def test_points_seen_in_one_view_only_still_count():
    rng = np.random.default_rng(2)
    P = _model(rng)
    uv_l, uv_r = stereo_features(T_TRUE, P, K, K_R, T_LR)
    uv_l[:15] = np.nan
    uv_r[25:] = np.nan
    res = stereo_vvs_pose(P, uv_l, uv_r, K, K_R, T_LR, se3_exp(np.array([0.01, 0, 0.02, 0, 0.05, 0])) @ T_TRUE)
    np.testing.assert_allclose(res.T_cam_obj, T_TRUE, atol=1e-9)
    assert np.all(res.weights[0, :15] == 0) and np.all(res.weights[1, 25:] == 0)


def _noisy_errors(robust, outliers, seed=3, trials=40, sigma=0.5):
    rng = np.random.default_rng(seed)
    P = _model(rng)
    uv_l, uv_r = stereo_features(T_TRUE, P, K, K_R, T_LR)
    t_err, rms = [], []
    for _ in range(trials):
        nl, nr = uv_l + rng.normal(0, sigma, uv_l.shape), uv_r + rng.normal(0, sigma, uv_r.shape)
        if outliers:
            idx = rng.choice(len(P), outliers, replace=False)
            nl[idx] += rng.uniform(15, 40, (outliers, 2)) * rng.choice([-1, 1], (outliers, 2))
        res = stereo_vvs_pose(P, nl, nr, K, K_R, T_LR, T_TRUE, StereoVVSConfig(robust=robust))
        assert res.converged
        t_err.append(res.T_cam_obj[:3, 3] - T_TRUE[:3, 3])
        rms.append(res.residual_rms_px)
    return np.array(t_err), np.array(rms)


def test_noisy_estimates_are_unbiased_with_the_expected_residual():
    """Gaussian pixel noise sigma = 0.5 px: the residual rms of a 6-dof fit of 4N = 160 numbers
    (2-d distances) is sigma sqrt(2 (1 - 6/160)) and the translation error is unbiased."""
    t_err, rms = _noisy_errors("none", 0)
    expected = 0.5 * np.sqrt(2 * (1 - 6 / 160))
    assert abs(np.mean(rms) - expected) < 0.05 * expected
    sd = t_err.std(axis=0)
    assert np.all(np.abs(t_err.mean(axis=0)) < 4 * sd / np.sqrt(len(t_err)) + 1e-6)
    assert np.linalg.norm(sd) < 0.002  # m, at 0.45 m


def test_tukey_rejects_gross_outliers():
    t_plain, _ = _noisy_errors("none", 6, seed=4, trials=15)
    t_tukey, rms = _noisy_errors("tukey", 6, seed=4, trials=15)
    assert np.median(np.linalg.norm(t_tukey, axis=1)) < 0.3 * np.median(np.linalg.norm(t_plain, axis=1))
    assert np.median(rms) < 1.0  # the outliers are weighted out of the reported rms


def test_robust_weights_and_bad_inputs():
    w = robust_weights(np.array([0.0, 0.1, 0.2, 100.0]), "huber")
    assert w[0] == 1.0 and 0 < w[3] < 0.05
    assert np.all(robust_weights(np.array([1.0, 100.0]), "none") == 1.0)
    with pytest.raises(ConfigError, match="robust: expected one of"):
        StereoVVSConfig(robust="cauchy")
    P = np.zeros((5, 3))
    with pytest.raises(ValueError, match=r"uv_right: expected shape \(5, 2\)"):
        stereo_vvs_pose(P, np.zeros((5, 2)), np.zeros((4, 2)), K, K, T_LR, np.eye(4))
    with pytest.raises(ValueError, match=r"T_init: expected a finite \(4, 4\) transform"):
        stereo_vvs_pose(P, np.zeros((5, 2)), np.zeros((5, 2)), K, K, T_LR, np.eye(3))
    res = stereo_vvs_pose(P, np.full((5, 2), np.nan), np.full((5, 2), np.nan), K, K, T_LR, np.eye(4))
    assert not res.success and res.reason == "fewer than 3 points seen"
