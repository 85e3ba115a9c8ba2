"""Nonlinear ballistic fit with drag (lecture 000, slide 17/54): exact on noiseless data,
unbiased and with a consistent covariance on noisy data, catch-point propagation, real mocap."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vismanip.config import data_dir
from vismanip.errors import ConfigError
from vismanip.estimation.ballistic_fit import (
    BallisticEstimate,
    BallisticFitConfig,
    fit_points,
    fit_rays,
    refine_rays,
)
from vismanip.estimation.ballistics import BallisticModel
from vismanip.estimation.observations import PointObservations, RayObservations
from vismanip.estimation.qualisys_tsv import read_ball_track, split_flights
from vismanip.estimation.synthetic_throw import (
    MonocularThrowConfig,
    simulate_monocular_throw,
)

DATA = data_dir("real", "jugglebot_mocap_ball_throws")
TRANSLATING = MonocularThrowConfig(side_speed_mps=0.5)  # tennis ball, k = 0.02 1/m


@pytest.fixture(scope="module")
def throw():
    return simulate_monocular_throw(TRANSLATING)


def test_noiseless_rays_from_the_drag_model_are_fitted_exactly(throw):
    obs = throw.rays(None)  # truth integrated by BallisticModel at 1 ms steps
    est = fit_rays(obs, throw.model)
    assert est.success and est.converged, est.reason
    np.testing.assert_allclose(est.p0, throw.p0, atol=1e-6)
    np.testing.assert_allclose(est.v0, throw.v0, atol=1e-6)
    assert est.residual_rms < 1e-8
    # the linear start (drag-free) is off by centimetres: the refinement does the work
    assert np.linalg.norm(est.linear.p0 - throw.p0) > 0.01
    # virtual cameras along the rays (no R_world_cam) give the same optimum
    virtual = RayObservations(obs.t_s, obs.origins, obs.directions, obs.sigma_xy)
    est_v = fit_rays(virtual, throw.model)
    np.testing.assert_allclose(est_v.p0, throw.p0, atol=1e-6)
    np.testing.assert_allclose(est_v.v0, throw.v0, atol=1e-6)


def test_noiseless_fit_of_the_drag_constant(throw):
    obs = throw.rays(None, sigma_radius_px=0.3)
    cfg = BallisticFitConfig(fit_drag=True, ball_radius_m=throw.ball_radius_m)
    est = fit_rays(obs, BallisticModel(drag_k=0.05), cfg)  # wrong start value
    assert est.success, est.reason
    assert est.covariance.shape == (7, 7)
    np.testing.assert_allclose(est.p0, throw.p0, atol=1e-6)
    np.testing.assert_allclose(est.v0, throw.v0, atol=1e-6)
    assert abs(est.drag_k - 0.02) < 1e-6
    assert est.radius_rms_rad < 1e-9


def test_drag_free_model_on_drag_free_rays():
    th = simulate_monocular_throw(replace(TRANSLATING, drag_k=0.0))
    est = fit_rays(th.rays(None), BallisticModel())
    np.testing.assert_allclose(est.p0, th.p0, atol=1e-6)
    np.testing.assert_allclose(est.v0, th.v0, atol=1e-6)


@pytest.mark.slow
def test_noisy_rays_unbiased_with_consistent_covariance(throw):
    rng = np.random.default_rng(0)
    cut = throw.t_arrival_s - 0.3
    errs, cat, stds = [], [], []
    for _ in range(150):
        est = fit_rays(throw.rays(rng, 0.5, until_s=cut), throw.model)
        assert est.success, est.reason
        errs.append(np.r_[est.p0 - throw.p0, est.v0 - throw.v0])
        pred = est.predict_at(throw.t_arrival_s)
        cat.append(pred.p - throw.p_arrival)
        stds.append(np.sqrt(np.diag(pred.cov_p)))
        covs = est.covariance
    errs, cat = np.array(errs), np.array(cat)
    se = errs.std(axis=0, ddof=1) / np.sqrt(len(errs))
    assert np.all(np.abs(errs.mean(axis=0)) < 4 * se), (errs.mean(axis=0), se)
    # predicted scatter (Gauss-Newton covariance) vs empirical scatter, within 30 %
    emp = errs.std(axis=0, ddof=1)
    pred = np.sqrt(np.diag(covs))
    assert np.all(np.abs(emp / pred - 1) < 0.3), emp / pred
    emp_catch = np.sqrt(np.mean(np.sum(cat**2, axis=1)))
    pred_catch = np.sqrt(np.mean(np.sum(np.array(stds) ** 2, axis=1)))
    assert abs(emp_catch / pred_catch - 1) < 0.3, (emp_catch, pred_catch)


def test_apparent_radius_makes_depth_observable_without_translation():
    th = simulate_monocular_throw(MonocularThrowConfig(side_speed_mps=0.0))
    rng = np.random.default_rng(2)
    cut = th.t_arrival_s - 0.3
    cfg = BallisticFitConfig(ball_radius_m=th.ball_radius_m)
    obs = th.rays(rng, 0.5, sigma_radius_px=0.3, until_s=cut)
    with_r = fit_rays(obs, th.model, cfg)
    without = fit_rays(obs, th.model, replace(cfg, use_radius=False))
    assert with_r.success and without.success
    s_with = with_r.predict_at(th.t_arrival_s).std_m
    s_without = without.predict_at(th.t_arrival_s).std_m
    assert s_with < 0.05 < 0.2 < s_without  # ~2.9 cm vs ~40 cm (the CRB values of test_crb)
    assert np.isfinite(with_r.radius_rms_rad) and np.isnan(without.radius_rms_rad)


def test_plane_crossing_and_its_covariance(throw):
    est = fit_rays(throw.rays(None), throw.model)
    # vertical plane x = 0.55 crossed with decreasing x (normal +x)
    pred = est.predict_plane_crossing([0.55, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert pred.success
    assert abs(pred.t_s - throw.t_arrival_s) < 0.02  # arrival point has x = 0.55
    np.testing.assert_allclose(pred.p, throw.model.positions(throw.p0, throw.v0, [pred.t_s])[0], atol=1e-6)
    assert abs(pred.p[0] - 0.55) < 1e-9
    t_ref = throw.model.time_to_plane(throw.p0, throw.v0, np.array([0.55, 0, 0]), np.array([1.0, 0, 0]))
    assert abs(pred.t_s - t_ref) < 1e-6
    # the implicit-function Jacobian against finite differences of the crossing point
    h = 1e-6
    J = np.zeros((3, 6))
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = h
        xp, xm = est.x + dx, est.x - dx
        e_plus = replace(est, p0=xp[:3], v0=xp[3:])
        e_minus = replace(est, p0=xm[:3], v0=xm[3:])
        pa = e_plus.predict_plane_crossing([0.55, 0, 0], [1, 0, 0]).p
        pb = e_minus.predict_plane_crossing([0.55, 0, 0], [1, 0, 0]).p
        J[:, i] = (pa - pb) / (2 * h)
    C = np.diag([1e-4, 2e-4, 3e-4, 1e-3, 2e-3, 3e-3])
    got = replace(est, covariance=C).predict_plane_crossing([0.55, 0, 0], [1, 0, 0])
    np.testing.assert_allclose(got.cov_p, J @ C @ J.T, rtol=3e-4, atol=1e-9)
    assert got.cov_p[0, 0] < 1e-18  # no spread across the plane
    miss = est.predict_plane_crossing([5.0, 0, 0], [1.0, 0, 0])
    assert not miss.success and "does not cross" in miss.reason


@pytest.mark.slow
def test_points_exact_fit_drag_and_covariance():
    model = BallisticModel(drag_k=0.02)
    t = np.arange(0.0, 0.6, 1 / 120)
    p0, v0 = np.array([0.2, 0.1, 1.0]), np.array([1.5, -0.5, 4.0])
    P = model.positions(p0, v0, t)
    est = fit_points(PointObservations(t, P), BallisticModel(drag_k=0.0), BallisticFitConfig(fit_drag=True))
    np.testing.assert_allclose(est.p0, p0, atol=1e-7)
    np.testing.assert_allclose(est.v0, v0, atol=1e-7)
    assert abs(est.drag_k - 0.02) < 1e-5
    rng = np.random.default_rng(4)
    errs, cov = [], None
    for _ in range(150):
        e = fit_points(PointObservations(t, P + rng.normal(0, 1e-3, P.shape), 1e-3), model)
        errs.append(np.r_[e.p0 - p0, e.v0 - v0])
        cov = e.covariance
    errs = np.array(errs)
    se = errs.std(axis=0, ddof=1) / np.sqrt(len(errs))
    assert np.all(np.abs(errs.mean(axis=0)) < 4 * se)
    assert np.all(np.abs(errs.std(axis=0, ddof=1) / np.sqrt(np.diag(cov)) - 1) < 0.3)
    # unknown noise: the covariance is scaled by the residual variance
    e = fit_points(PointObservations(t, P + rng.normal(0, 1e-3, P.shape)), model)
    assert e.covariance_scaled
    np.testing.assert_allclose(np.sqrt(np.diag(e.covariance)), np.sqrt(np.diag(cov)), rtol=0.3)


def test_real_mocap_throws():
    """Fit the drag model to real throws; predict the second half of each flight from the first."""
    model = BallisticModel(drag_k=0.02)
    for f in sorted(DATA.glob("*.tsv")):
        track = read_ball_track(f)
        ((a, b),) = split_flights(track)
        obs = PointObservations(track.t_s[a:b], track.points[a:b])
        full = fit_points(obs, model)
        assert full.success and full.residual_rms < 3e-3, (f.name, full.residual_rms)  # 1.2 / 2.8 mm
        half = len(obs) // 2
        first = fit_points(obs.subset(slice(0, half)), model)
        err = np.linalg.norm(first.predict(obs.t_s[half:]) - obs.points[half:], axis=1)
        assert np.sqrt(np.mean(err**2)) < 0.012, (f.name, err)  # 4.0 / 9.8 mm over 0.24 / 0.34 s
        assert err.max() < 0.025


def test_failures_and_config_errors(throw):
    obs = throw.rays(None)
    few = fit_rays(obs.subset(slice(0, 2)), throw.model)
    assert not few.success and "linear start failed" in few.reason
    # 3 rays give 6 residuals: enough for (p0, v0), not for (p0, v0, k)
    three = obs.subset(slice(0, 3))
    ok = refine_rays(three, throw.p0, throw.v0, 0.0, throw.model)
    assert ok.success, ok.reason
    short = refine_rays(three, throw.p0, throw.v0, 0.0, throw.model, BallisticFitConfig(fit_drag=True))
    assert not short.success and "need at least 7 residuals, got 6" in short.reason
    behind = refine_rays(obs, throw.p0 * np.array([-1, 1, 1]) - [8, 0, 0], -throw.v0, 0.0, throw.model,
                         BallisticFitConfig(max_nfev=3))
    assert not behind.success and "behind the camera" in behind.reason
    with pytest.raises(ConfigError, match="BallisticFitConfig.step_s: expected a value > 0"):
        BallisticFitConfig(step_s=0.0)
    with pytest.raises(ConfigError, match="linear_weighting: expected one of"):
        BallisticFitConfig(linear_weighting="x")
    with pytest.raises(TypeError, match="expected a BallisticFitConfig"):
        fit_rays(obs, throw.model, {"fit_drag": True})
    nope = BallisticEstimate(
        p0=np.zeros(3), v0=np.zeros(3), t0_s=0.0, drag_k=0.0, gravity=np.zeros(3), covariance=np.eye(6), success=False, reason="bad"
    )
    assert not nope.predict_at(1.0).success


def test_noiseless_points_with_a_tilted_gravity_are_fitted_exactly():
    """``fit_gravity``: the gravity vector (here 1.5 deg off -z, 9.7 m/s^2) and k recovered
    exactly from noiseless 3-D points, starting from 9.81 m/s^2 along -z and k = 0."""
    g = 9.7 * np.array([np.sin(np.radians(1.5)), 0.0, -np.cos(np.radians(1.5))])
    truth = BallisticModel(drag_k=0.03, gravity=tuple(g))
    t = np.arange(0.0, 0.7, 1 / 300)
    p0, v0 = np.array([0.3, 0.2, 0.8]), np.array([-0.4, 0.1, 4.4])
    obs = PointObservations(t, truth.positions(p0, v0, t))
    est = fit_points(obs, BallisticModel(drag_k=0.0), BallisticFitConfig(fit_drag=True, fit_gravity=True))
    assert est.success and est.converged, est.reason
    assert est.covariance.shape == (10, 10) and est.n_params == 10
    np.testing.assert_allclose(est.gravity, g, atol=1e-5)
    assert abs(est.gravity_angle_deg - 1.5) < 1e-4 and abs(est.drag_k - 0.03) < 1e-6
    np.testing.assert_allclose(est.p0, p0, atol=1e-7)
    assert est.drag_k_note == "" and np.all(est.gravity_std < 1e-3)
    np.testing.assert_allclose(est.predict_at(0.5).p, truth.positions(p0, v0, np.array([0.5]))[0], atol=1e-6)
    # gravity along -z: k absorbs the tilt (wrong, and the residuals are millimetres)
    fixed = fit_points(obs, BallisticModel(drag_k=0.0), BallisticFitConfig(fit_drag=True))
    assert fixed.residual_rms > 100 * est.residual_rms


def test_fitted_drag_stays_non_negative_and_says_when_it_is_not_determined():
    """Issue 18: points whose deceleration is less than gravity's (here from k = -0.02, which
    no real drag gives) drove the unconstrained fit to k < 0 and called it ok; the fit now
    stops at the bound k = 0 and says so. A short drag-free flight: k is 0 or below its
    standard error, and said to be not determined."""
    t = np.arange(0.0, 0.6, 1 / 200)
    p0, v0 = np.array([0.0, 0.0, 1.0]), np.array([2.0, 0.5, 4.0])
    from vismanip.estimation.flight_sensitivity import propagate_with_sensitivity

    P = propagate_with_sensitivity(p0, v0, -0.02, np.array([0.0, 0.0, -9.81]), t, 0.0, step_s=0.005).p
    est = fit_points(PointObservations(t, P), BallisticModel(drag_k=0.02), BallisticFitConfig(fit_drag=True))
    assert est.success and est.drag_k == 0.0 and est.drag_k_at_bound
    assert "stopped at its bound 0" in est.drag_k_note
    rng = np.random.default_rng(3)
    short = t < 0.15
    noisy = PointObservations(t[short], BallisticModel().positions(p0, v0, t[short]) + rng.normal(0, 2e-3, (short.sum(), 3)), 2e-3)
    est = fit_points(noisy, BallisticModel(drag_k=0.02), BallisticFitConfig(fit_drag=True))
    assert est.success and est.drag_k >= 0.0
    assert est.drag_k_note and (est.drag_k_at_bound or est.drag_k_std > est.drag_k)


def test_real_mocap_gravity_direction():
    """The Jugglebot throws with the gravity vector fitted: k >= 0 and determined, |g| 9.6-9.7
    m/s^2, 0.4-0.5 deg from the mocap's -z (with g along -z one throw's k stops at 0)."""
    rows = []
    for f in sorted(DATA.glob("*.tsv")):
        track = read_ball_track(f)
        ((a, b),) = split_flights(track)
        obs = PointObservations(track.t_s[a:b], track.points[a:b])
        along_z = fit_points(obs, BallisticModel(drag_k=0.02), BallisticFitConfig(fit_drag=True))
        fitted = fit_points(obs, BallisticModel(drag_k=0.02), BallisticFitConfig(fit_drag=True, fit_gravity=True))
        assert along_z.drag_k >= 0 and fitted.success and fitted.drag_k > 0 and not fitted.drag_k_note, f.name
        assert fitted.residual_rms < 0.65 * along_z.residual_rms, f.name  # 0.47 vs 0.77 mm, 0.54 vs 2.08 mm
        rows.append((along_z.drag_k_at_bound, np.linalg.norm(fitted.gravity), fitted.gravity_angle_deg))
    assert [r[0] for r in rows] == [False, True]  # 3_throws: k = 0.043 with g along -z; 6_throws: at the bound
    for _, norm, angle in rows:  # measured: 9.680 / 9.645 m/s^2, 0.44 / 0.48 deg
        assert 9.6 < norm < 9.72 and 0.35 < angle < 0.55


@pytest.mark.parametrize("with_R", [True, False])
def test_residual_jacobian_matches_finite_differences(throw, with_R):
    from vismanip.estimation.ballistic_fit import _RayProblem

    obs = throw.rays(np.random.default_rng(9), 0.5, sigma_radius_px=0.3)
    if not with_R:
        obs = RayObservations(obs.t_s, obs.origins, obs.directions, obs.sigma_xy, None,
                              obs.angular_radius_rad, obs.sigma_angular_radius_rad)
    cfg = BallisticFitConfig(fit_drag=True, ball_radius_m=throw.ball_radius_m, step_s=0.01)
    prob = _RayProblem(obs, 0.0, throw.model, cfg, True)
    x = np.r_[throw.p0 + 0.01, throw.v0 - 0.02, 0.03]
    r, J = prob.evaluate(x)
    assert J.shape == (3 * len(obs), 7)  # 2 centroid rows + 1 radius row per frame
    for i in range(7):
        h = 1e-6 if i < 6 else 1e-7
        e = np.zeros(7)
        e[i] = h
        fd = (prob.evaluate(x + e)[0] - prob.evaluate(x - e)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, rtol=1e-4, atol=1e-4 * np.abs(fd).max())


def test_residual_jacobian_with_fitted_gravity_matches_finite_differences(throw):
    from vismanip.estimation.ballistic_fit import _PointProblem, _RayProblem

    cfg = BallisticFitConfig(fit_drag=True, fit_gravity=True, ball_radius_m=throw.ball_radius_m, step_s=0.01)
    obs = throw.rays(np.random.default_rng(9), 0.5, sigma_radius_px=0.3)
    points = PointObservations(obs.t_s, throw.model.positions(throw.p0, throw.v0, obs.t_s), 1e-3)
    x = np.r_[throw.p0 + 0.01, throw.v0 - 0.02, 0.03, 0.1, -0.05, -9.7]
    for prob in (_RayProblem(obs, 0.0, throw.model, cfg, True), _PointProblem(points, 0.0, throw.model, cfg, True)):
        r, J = prob.evaluate(x)
        assert J.shape[1] == 10
        for i in range(10):
            h = 1e-7 if i == 6 else 1e-6
            e = np.zeros(10)
            e[i] = h
            fd = (prob.evaluate(x + e)[0] - prob.evaluate(x - e)[0]) / (2 * h)
            np.testing.assert_allclose(J[:, i], fd, rtol=1e-4, atol=1e-4 * np.abs(fd).max())
