"""Flight with sensitivities: against BallisticModel's fine RK4 and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.ballistics import BallisticModel
from vismanip.estimation.flight_sensitivity import propagate_with_sensitivity

P0 = np.array([3.5, 0.1, 1.3])
V0 = np.array([-4.0, 0.3, 2.5])
G = np.array([0.0, 0.0, -9.81])


@pytest.mark.parametrize("k, tol", [(0.02, 2e-8), (0.12, 5e-7)])
def test_positions_match_fine_rk4(k, tol):
    ts = np.linspace(-0.3, 1.5, 61)  # before and after t0, not on the node grid
    ref = BallisticModel(drag_k=k, max_step_s=2e-4)
    P_ref, V_ref = ref.propagate(P0, V0, ts, t0_s=0.2)
    fs = propagate_with_sensitivity(P0, V0, k, G, ts, 0.2)
    assert np.abs(fs.p - P_ref).max() < tol
    assert np.abs(fs.v - V_ref).max() < 20 * tol


def test_drag_free_closed_form_and_integrated_agree():
    ts = np.array([-0.2, 0.0, 0.37, 1.1])
    exact = BallisticModel().positions(P0, V0, ts)
    closed = propagate_with_sensitivity(P0, V0, 0.0, G, ts, need_k=False)
    integrated = propagate_with_sensitivity(P0, V0, 0.0, G, ts, need_k=True)
    np.testing.assert_allclose(closed.p, exact, atol=1e-12)
    np.testing.assert_allclose(integrated.p, exact, atol=1e-12)  # RK4 + Hermite exact for a parabola
    np.testing.assert_allclose(integrated.dp[:, :, :6], closed.dp[:, :, :6], atol=1e-12)
    # d p / d k at k = 0 is -int int |v| v: it points against the motion, never zero
    assert np.all(np.linalg.norm(integrated.dp[1:, :, 6], axis=1)[ts[1:] != 0] > 0)


@pytest.mark.parametrize("k", [0.0, 0.02, 0.12])
def test_sensitivities_match_finite_differences(k):
    ts = np.linspace(-0.25, 1.2, 23)
    fs = propagate_with_sensitivity(P0, V0, k, G, ts, 0.0, step_s=0.01)
    theta = np.r_[P0, V0, k]
    eps = np.array([1e-5] * 6 + [1e-6])
    for i in range(7):
        a, b = theta.copy(), theta.copy()
        a[i] += eps[i]
        b[i] -= eps[i]
        fa = propagate_with_sensitivity(a[:3], a[3:6], a[6], G, ts, 0.0, step_s=0.01)
        fb = propagate_with_sensitivity(b[:3], b[3:6], b[6], G, ts, 0.0, step_s=0.01)
        dp_fd = (fa.p - fb.p) / (2 * eps[i])
        dv_fd = (fa.v - fb.v) / (2 * eps[i])
        scale = max(1.0, np.abs(dp_fd).max())
        assert np.abs(fs.dp[:, :, i] - dp_fd).max() < 1e-5 * scale, i
        assert np.abs(fs.dv[:, :, i] - dv_fd).max() < 1e-5 * max(1.0, np.abs(dv_fd).max()), i


def test_bad_step_raises():
    with pytest.raises(ValueError, match="step_s must be > 0"):
        propagate_with_sensitivity(P0, V0, 0.02, G, [0.1], step_s=0.0)


@pytest.mark.parametrize("k, need_k", [(0.0, False), (0.0, True), (0.05, True)])
def test_gravity_sensitivities_match_finite_differences(k, need_k):
    """``need_g``: dp/dg and dv/dg (columns 7-9), closed form (k = 0) and integrated."""
    ts = np.linspace(-0.25, 1.2, 23)
    g = np.array([0.15, -0.1, -9.7])
    fs = propagate_with_sensitivity(P0, V0, k, g, ts, 0.0, step_s=0.01, need_k=need_k, need_g=True)
    plain = propagate_with_sensitivity(P0, V0, k, g, ts, 0.0, step_s=0.01, need_k=need_k)
    assert fs.dp.shape == (len(ts), 3, 10) and plain.dp.shape == (len(ts), 3, 7)
    np.testing.assert_allclose(fs.dp[:, :, :7], plain.dp, atol=1e-12)
    np.testing.assert_allclose(fs.p, plain.p, atol=1e-12)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-5
        fa = propagate_with_sensitivity(P0, V0, k, g + e, ts, 0.0, step_s=0.01, need_k=need_k)
        fb = propagate_with_sensitivity(P0, V0, k, g - e, ts, 0.0, step_s=0.01, need_k=need_k)
        assert np.abs(fs.dp[:, :, 7 + i] - (fa.p - fb.p) / 2e-5).max() < 1e-7, i
        assert np.abs(fs.dv[:, :, 7 + i] - (fa.v - fb.v) / 2e-5).max() < 1e-7, i
