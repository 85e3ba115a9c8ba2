"""Tests of the on-line Jacobian estimator (papers/002 eqs. 7-9) and the random excitation (Sec. III)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.features.stereo_points import project_stereo_features, stereo_feature_jacobian
from vismanip.robot.kinematics import fk, jacobian, link_frames
from vismanip.robot.models import get_robot
from vismanip.servo.jacobian_estimation import (
    ExcitationConfig,
    JacobianRLS,
    JacobianRLSConfig,
    random_excitation,
    rls_step,
)
from vismanip.spatial import look_at_R, make_T

M, N = 6, 7


def _rel(J_hat, J):
    return float(np.linalg.norm(J_hat - J) / np.linalg.norm(J))


def test_standard_form_equals_batch_exponentially_weighted_least_squares():
    """Eqs. 8-9 (with W(k-1) in eq. 8) give exactly argmin sum rho^(k-i) |du_i - J dth_i|^2 + prior."""
    rng = np.random.default_rng(0)
    rho, w0 = 0.9, 50.0
    J0 = rng.standard_normal((M, N))
    J, W = J0.copy(), w0 * np.eye(N)
    X, Y = [], []
    for _ in range(25):
        dth = 0.02 * rng.standard_normal(N)
        du = 60.0 * rng.standard_normal((M, N)) @ dth + rng.standard_normal(M)  # inconsistent data on purpose
        J, W = rls_step(J, W, dth, du, rho)
        X.append(dth)
        Y.append(du)
    k = len(X)
    lam = rho ** (k - 1 - np.arange(k))
    X, Y = np.array(X), np.array(Y)
    P0inv = np.eye(N) / w0 * rho**k
    R = (Y.T * lam) @ X + J0 @ P0inv
    G = (X.T * lam) @ X + P0inv
    J_batch = np.linalg.solve(G.T, R.T).T
    np.testing.assert_allclose(J, J_batch, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(W, np.linalg.inv(G), rtol=1e-7)


@pytest.mark.parametrize("gain_form", ["standard", "as_printed"])
def test_converges_to_a_constant_jacobian_noiseless(gain_form):
    rng = np.random.default_rng(1)
    J_true = 80.0 * rng.standard_normal((M, N))
    est = JacobianRLS(M, N, JacobianRLSConfig(rho=0.95, initial_w=1e6, gain_form=gain_form))
    errs = []
    for _ in range(200):
        dth = 0.02 * rng.standard_normal(N)
        est.update(dth, J_true @ dth)
        errs.append(_rel(est.J, J_true))
    if gain_form == "standard":
        # what is left is the prior's weight rho^k / initial_w (measured 6.7e-5 at k = 30)
        assert errs[29] < 1e-3  # 30 samples (1 s at 30 fps) pin it down
        assert errs[-1] < 1e-7
    else:
        # the literal form converges too, but far more slowly (measured 0.19 at k = 30)
        assert errs[-1] < 1e-2
        assert errs[29] > 0.05
    assert est.n_updates == 200


def test_converges_with_noise_statistics():
    """0.5 px noise on du: the error after 1 s of samples is small and shrinks with more data."""
    rng = np.random.default_rng(2)
    finals_30, finals_300 = [], []
    for trial in range(20):
        J_true = 80.0 * rng.standard_normal((M, N))
        est = JacobianRLS(M, N, JacobianRLSConfig(rho=1.0, initial_w=1e6))
        for k in range(300):
            dth = 0.02 * rng.standard_normal(N)
            est.update(dth, J_true @ dth + 0.5 * rng.standard_normal(M))
            if k == 29:
                finals_30.append(_rel(est.J, J_true))
        finals_300.append(_rel(est.J, J_true))
    assert np.median(finals_30) < 0.15
    assert np.median(finals_300) < 0.3 * np.median(finals_30)


def test_tracks_a_slowly_varying_jacobian():
    """A forgetting factor rho < 1 follows a drifting J; rho = 1 (no forgetting) lags behind."""
    rng = np.random.default_rng(3)
    J_a, J_b = 80.0 * rng.standard_normal((M, N)), 80.0 * rng.standard_normal((M, N))
    steps = 1000
    ests = {rho: JacobianRLS(M, N, JacobianRLSConfig(rho=rho, initial_w=1e6)) for rho in (1.0, 0.9)}
    errs = {rho: [] for rho in ests}
    for k in range(steps):
        s = k / steps
        J_true = (1 - s) * J_a + s * J_b  # J moves by |J_b - J_a| (~140%) over 33 s at 30 Hz
        dth = 0.02 * rng.standard_normal(N)
        du = J_true @ dth
        for rho, est in ests.items():
            est.update(dth, du)
            errs[rho].append(_rel(est.J, J_true))
    tail = slice(steps // 2, None)
    assert np.mean(errs[0.9][tail]) < 0.05
    assert np.mean(errs[1.0][tail]) > 5 * np.mean(errs[0.9][tail])


def test_skips_uninformative_and_lost_samples():
    est = JacobianRLS(M, N, JacobianRLSConfig(rho=0.9, min_dtheta_norm=1e-4, max_trace=1e3, initial_w=10.0))
    W0 = est.W
    r = est.update(np.zeros(N), np.ones(M))
    assert not r.updated and "below min_dtheta_norm" in r.reason
    r = est.update(np.full(N, 0.01), np.array([1, 2, np.nan, 4, 5, 6.0]))
    assert not r.updated and "non-finite" in r.reason
    np.testing.assert_array_equal(est.W, W0)
    assert est.n_skipped == 2
    # with rho < 1 and weak excitation W grows as rho^-k; the trace clamp stops it
    for _ in range(200):
        est.update(np.r_[0.01, np.zeros(N - 1)], np.zeros(M))
    assert np.trace(est.W) <= 1e3 * (1 + 1e-12)


def test_config_and_shape_errors():
    with pytest.raises(ValueError, match=r"JacobianRLSConfig.rho: expected a value in \(0, 1\], got 1.5"):
        JacobianRLSConfig(rho=1.5)
    with pytest.raises(ValueError, match=r"gain_form: expected one of"):
        JacobianRLSConfig(gain_form="other")
    est = JacobianRLS(M, N)
    with pytest.raises(ValueError, match=r"expected dtheta \(7,\) and du \(6,\)"):
        est.update(np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match=r"expected J0 of shape \(6, 7\)"):
        est.reset(np.zeros((7, 6)))


# --------------------------------------------------------------------------------- excitation

SPEC = get_robot("panda")
Q0 = np.array([0.1, -0.3, 0.05, -2.0, 0.1, 1.9, 0.8])


def _excitation(seed=0, **kw):
    return random_excitation(
        np.random.default_rng(seed), Q0, SPEC.qd_max, SPEC.qdd_max, ExcitationConfig(**kw),
        jerk_max=SPEC.jerk_max, q_min=SPEC.q_min, q_max=SPEC.q_max,
    )


def test_excitation_respects_limits_and_returns_to_rest():
    cfg = ExcitationConfig(duration_s=1.0, velocity_fraction=0.5, acceleration_fraction=0.4, max_displacement_rad=0.2)
    prof = _excitation(0, **{k: getattr(cfg, k) for k in ("duration_s", "velocity_fraction", "acceleration_fraction", "max_displacement_rad")})
    t = np.linspace(0.0, 1.0, 20001)  # 5x finer than the grid the scaling used
    qd, qdd, q = prof.qd_at(t), prof.qdd_at(t), prof.q_at(t)
    assert np.all(np.abs(qd) <= 0.5 * SPEC.qd_max + 1e-12)
    assert np.all(np.abs(qdd) <= 0.4 * SPEC.qdd_max + 1e-12)
    assert np.all(np.abs(prof.jerk_at(t)) <= 0.3 * SPEC.jerk_max)
    assert np.all(np.abs(q - Q0) <= 0.2 + 1e-12)
    assert np.all((q >= SPEC.q_min) & (q <= SPEC.q_max))
    # starts and ends at rest at q0
    np.testing.assert_allclose(prof.q_at(1.0), Q0, atol=1e-12)
    np.testing.assert_allclose(prof.qd_at(np.array([0.0, 1.0])), 0.0, atol=1e-12)
    np.testing.assert_allclose(prof.qdd_at(np.array([0.0, 1.0])), 0.0, atol=1e-9)
    np.testing.assert_allclose(prof.qd_at(1.5), 0.0)
    # some joint uses most of one of its budgets (the scaling is not needlessly timid)
    use = np.max(np.stack([np.max(np.abs(qd), 0) / (0.5 * SPEC.qd_max), np.max(np.abs(qdd), 0) / (0.4 * SPEC.qdd_max),
                           np.max(np.abs(q - Q0), 0) / 0.2]), axis=0)
    assert np.all(use > 0.95)


def test_excitation_derivatives_are_consistent():
    prof = _excitation(1)
    t = np.linspace(0.05, 0.95, 7)
    h = 1e-6
    np.testing.assert_allclose((prof.q_at(t + h) - prof.q_at(t - h)) / (2 * h), prof.qd_at(t), atol=1e-7)
    np.testing.assert_allclose((prof.qd_at(t + h) - prof.qd_at(t - h)) / (2 * h), prof.qdd_at(t), atol=1e-5)
    np.testing.assert_allclose((prof.qdd_at(t + h) - prof.qdd_at(t - h)) / (2 * h), prof.jerk_at(t), rtol=1e-5, atol=1e-3)


def test_excitation_is_reproducible_and_exciting():
    a, b, c = _excitation(5), _excitation(5), _excitation(6)
    np.testing.assert_array_equal(a.coeffs, b.coeffs)
    assert not np.allclose(a.coeffs, c.coeffs)
    # at 30 fps over 1 s the joint increments span all 7 directions (persistent excitation)
    q = a.q_at(np.arange(31) / 30.0)
    dq = np.diff(q, axis=0)
    ev = np.linalg.eigvalsh(dq.T @ dq)
    assert ev[0] / ev[-1] > 1e-3, ev


def test_excitation_bad_inputs():
    with pytest.raises(TypeError, match=r"expected rng to be a numpy.random.Generator"):
        random_excitation(0, Q0, SPEC.qd_max, SPEC.qdd_max)
    with pytest.raises(ValueError, match=r"ExcitationConfig.velocity_fraction: expected a value in \(0, 1\]"):
        ExcitationConfig(velocity_fraction=2.0)
    with pytest.raises(ValueError, match=r"q0 .* is outside \[q_min, q_max\]"):
        random_excitation(np.random.default_rng(0), SPEC.q_max + 1, SPEC.qd_max, SPEC.qdd_max, q_min=SPEC.q_min, q_max=SPEC.q_max)


# ------------------------------------------- Case 2 on the Panda seen by two cameras (no MuJoCo)

CAM = PinholeCamera.from_fovy(320, 240, 50.0)
T_EE_HEAD = make_T(t=[0.0, 0.0, 0.10])
P_WRIST_LINK4 = 0.7 * SPEC.link_length(3)


def _cameras():
    target = np.array([0.5, 0.0, 0.5])
    return [make_T(look_at_R(e, target), e) for e in (np.array([-0.9, 0.9, 1.1]), np.array([-0.9, -0.8, 1.0]))]


def _wrist(q):
    frames = link_frames(SPEC, q)
    T = frames[3]
    p = T[:3, :3] @ P_WRIST_LINK4 + T[:3, 3]
    J = np.zeros((3, SPEC.n))
    for j in range(4):
        z = frames[j][:3, :3] @ SPEC.joints[j].axis
        J[:, j] = np.cross(z, p - frames[j][:3, 3])
    return p, J


def _f(q, TL, TR):
    return project_stereo_features(fk(SPEC, q, T_EE_HEAD)[:3, 3], _wrist(q)[0], TL, CAM, TR, CAM)


def _J_true(q, TL, TR):
    ph, Jh = fk(SPEC, q, T_EE_HEAD)[:3, 3], jacobian(SPEC, q, T_EE_HEAD[:3, 3])[:3]
    pw, Jw = _wrist(q)
    return stereo_feature_jacobian(ph, Jh, pw, Jw, TL, CAM, TR, CAM)


def _case2_error(seed, noise_px, rho):
    rng = np.random.default_rng(seed)
    TL, TR = _cameras()
    prof = random_excitation(
        rng, Q0, SPEC.qd_max, SPEC.qdd_max, ExcitationConfig(),
        jerk_max=SPEC.jerk_max, q_min=SPEC.q_min, q_max=SPEC.q_max,
    )
    t = np.arange(31) / 30.0  # 1.0 s at 30 fps (Sec. III)
    q = prof.q_at(t)
    u = np.array([_f(qi, TL, TR) for qi in q]) + noise_px * rng.standard_normal((len(t), 6))
    est = JacobianRLS(6, 7, JacobianRLSConfig(rho=rho, initial_w=1e6))
    for k in range(1, len(t)):
        est.update(q[k] - q[k - 1], u[k] - u[k - 1])
    return _rel(est.J, _J_true(Q0, TL, TR))


def test_case2_jacobian_after_one_second_of_excitation():
    """Case 2 of papers/002 (Sec. III): the relative Frobenius error of J after the 1 s excitation, on exact kinematics:
    the only error sources are the nonlinearity of f over the excitation and the pixel noise."""
    errs = {noise: [_case2_error(s, noise, 0.95) for s in range(10)] for noise in (0.0, 0.1, 0.3)}
    assert np.median(errs[0.0]) < 0.05, errs[0.0]
    assert np.median(errs[0.1]) < 0.10, errs[0.1]
    assert np.median(errs[0.3]) < 0.25, errs[0.3]
