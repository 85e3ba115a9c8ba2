"""Tests of the image-plane ball trajectory models (papers/002 Sec. II-D, eqs. 10-11)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.estimation.image_trajectory import (
    ImageCurve,
    ImageTrajectoryEstimator,
    TrajectoryFitConfig,
    conic_matrix,
    fit_model1,
    fit_model2,
    forgetting_weights,
    nearest_point_on_conic,
)
from vismanip.spatial import inv_T, look_at_R, make_T

G = np.array([0.0, 0.0, -9.81])
CAM = PinholeCamera.from_fovy(320, 240, 50.0)
FPS = 30.0


def throw(p0=(3.5, 0.3, 1.0), p_catch=(0.5, 0.0, 0.6), T=1.0):
    """Drag-free throw from p0 reaching p_catch after T seconds: (p0, v0)."""
    p0, p_catch = np.asarray(p0, float), np.asarray(p_catch, float)
    v0 = (p_catch - p0 - 0.5 * G * T**2) / T
    return p0, v0


def camera_pose(eye=(-0.9, 0.9, 1.1), target=(2.0, 0.1, 1.0)):
    eye = np.asarray(eye, float)
    return make_T(look_at_R(eye, np.asarray(target, float)), eye)


def project(T_world_cam, p_world, cam=CAM):
    T_cam_world = inv_T(T_world_cam)
    p_cam = p_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    return cam.project(p_cam)


def ball_uv(t, T_world_cam, p0, v0, cam=CAM):
    p = p0 + np.outer(t, v0) + 0.5 * np.outer(t**2, G)
    return project(T_world_cam, p, cam)


def true_image_conic(T_world_cam, p0, v0, cam=CAM):
    """The exact image of the 3-D parabola: C = H^-T C_plane H^-1 with the plane's homography H."""
    T_cam_world = inv_T(T_world_cam)
    R, t = T_cam_world[:3, :3], T_cam_world[:3, 3]
    H = cam.K @ np.column_stack([R @ v0, R @ G, R @ p0 + t])  # (alpha, beta, 1) = (t, t^2/2, 1)
    C_plane = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])  # alpha^2 - 2 beta = 0
    Hinv = np.linalg.inv(H)
    return Hinv.T @ C_plane @ Hinv


def _same_conic(C1, C2):
    a, b = C1 / np.linalg.norm(C1), C2 / np.linalg.norm(C2)
    return min(np.linalg.norm(a - b), np.linalg.norm(a + b))


# --------------------------------------------------------------------------------- model 1


def test_projected_parabola_is_recovered_exactly_by_model1():
    """Noiseless points of a projected ballistic parabola: model 1 (eq. 10) is the exact image conic."""
    T_wc = camera_pose()
    p0, v0 = throw()
    t = np.arange(0, 20) / FPS  # the first 20 frames (0.63 s of a 1.0 s flight)
    uv = ball_uv(t, T_wc, p0, v0)
    assert np.all(CAM.in_image(uv))
    fit = fit_model1(uv)
    assert fit.success, fit.reason
    assert fit.rms_px < 1e-9
    # the fitted conic is the true one (compared in the fit's normalised coordinates)
    from vismanip.estimation.image_curve import _M  # the fit's normalising similarity

    M = _M(fit.curve.center_px, fit.curve.scale)
    assert _same_conic(M.T @ fit.curve.C @ M, M.T @ true_image_conic(T_wc, p0, v0) @ M) < 1e-9
    # and it predicts the rest of the flight, up to the catch, to within 1e-6 px
    t_future = np.linspace(20 / FPS, 1.0, 15)
    future = ball_uv(t_future, T_wc, p0, v0)
    assert np.max(fit.curve.sampson_distance(future)) < 1e-6
    for p in future[::4]:
        cp = fit.curve.closest(p)
        assert cp.success and cp.distance_px < 1e-6


@pytest.mark.parametrize("eye", [(-0.9, 0.9, 1.1), (-0.9, -0.8, 1.0), (1.5, 2.5, 0.3)])
def test_model1_exact_for_other_views(eye):
    T_wc = camera_pose(eye=eye)
    p0, v0 = throw()
    uv = ball_uv(np.arange(0, 25) / FPS, T_wc, p0, v0)
    fit = fit_model1(uv)
    assert fit.success
    from vismanip.estimation.image_curve import _M

    M = _M(fit.curve.center_px, fit.curve.scale)
    assert _same_conic(M.T @ fit.curve.C @ M, M.T @ true_image_conic(T_wc, p0, v0) @ M) < 1e-8


# --------------------------------------------------------------------------------- model 2


def test_model2_is_exact_for_an_affine_camera_with_vertical_gravity():
    """Model 2 (eq. 11) assumes v quadratic in u: exact under orthographic projection with gravity along -v."""
    p0, v0 = throw()
    t = np.arange(0, 30) / FPS
    p = p0 + np.outer(t, v0) + 0.5 * np.outer(t**2, G)
    R_cam_world = look_at_R(np.array([-1.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0])).T  # horizontal axis, no roll
    pc = p @ R_cam_world.T
    uv = np.column_stack([200.0 * pc[:, 0] + 160.0, 200.0 * pc[:, 1] + 120.0])  # orthographic, 200 px/m
    fit = fit_model2(uv)
    assert fit.success
    assert fit.rms_px < 1e-9
    np.testing.assert_allclose(fit.curve.v_of_u(uv[:, 0]), uv[:, 1], atol=1e-9)


def test_model2_approximates_a_perspective_view():
    """Under perspective, model 2 is only approximate: measured error of the catch-point prediction."""
    T_wc = camera_pose()
    p0, v0 = throw()
    uv = ball_uv(np.arange(0, 20) / FPS, T_wc, p0, v0)
    fit = fit_model2(uv)
    assert fit.success
    assert 1e-3 < fit.rms_px < 2.0  # not exact, but close on the data
    catch_uv = ball_uv(np.array([1.0]), T_wc, p0, v0)[0]
    d = fit.curve.closest(catch_uv).distance_px
    # the extrapolation error at the catch point, px (measured 33.8 px: this camera sees the
    # ball come towards it, from 4.4 m to 1.5 m depth, so weak perspective is a poor model)
    assert 1.0 < d < 60.0, d


def test_model2_beats_model1_with_few_noisy_frames_and_loses_later():
    """Figs. 5-6 of the paper: with few images model 2 predicts better; with many, model 1."""
    T_wc = camera_pose()
    p0, v0 = throw()
    catch_uv = ball_uv(np.array([1.0]), T_wc, p0, v0)[0]
    rng = np.random.default_rng(0)
    err = {(m, n): [] for m in (1, 2) for n in (8, 25)}
    for _ in range(40):
        uv_all = ball_uv(np.arange(0, 30) / FPS, T_wc, p0, v0) + 0.3 * rng.standard_normal((30, 2))
        for n in (8, 25):
            for m, fitter in ((1, fit_model1), (2, fit_model2)):
                f = fitter(uv_all[:n])
                err[(m, n)].append(f.curve.closest(catch_uv).distance_px if f.success else math.inf)
    med = {k: float(np.median(v)) for k, v in err.items()}
    assert med[(2, 8)] < med[(1, 8)], med
    assert med[(1, 25)] < med[(2, 25)], med


def test_weighted_model2_equals_the_closed_form_weighted_least_squares():
    rng = np.random.default_rng(1)
    u = rng.uniform(0, 320, 15)
    v = 0.002 * (u - 100) ** 2 + 30 + rng.standard_normal(15)
    w = rng.uniform(0.1, 1.0, 15)
    fit = fit_model2(np.column_stack([u, v]), w)
    A = np.column_stack([u**2, u, np.ones(15)])
    abc = np.linalg.solve(A.T @ (w[:, None] * A), A.T @ (w * -v))
    np.testing.assert_allclose(fit.curve.coeffs, abc, rtol=1e-8)


def test_forgetting_fades_old_data():
    """Old points from another curve lose their influence with the forgetting weights."""
    u = np.linspace(0, 300, 40)
    old = np.column_stack([u[:20], 0.003 * (u[:20] - 150) ** 2])
    new = np.column_stack([u[20:], -0.002 * (u[20:] - 150) ** 2 + 200])
    uv = np.vstack([old, new])
    ages = np.arange(39, -1, -1)
    B = np.array([0.002, -0.6, -155.0])  # the new curve in eq. 11's coefficients
    plain = fit_model2(uv)
    faded = fit_model2(uv, forgetting_weights(ages, 0.8))
    # the error on the newest stretch of the path (where the ball goes next)
    u_new = u[30:]
    err = lambda f: np.max(np.abs(f.curve.v_of_u(u_new) - ImageCurve(2, B).v_of_u(u_new)))  # noqa: E731
    assert err(faded) < 0.1 * err(plain), (err(faded), err(plain))  # measured 4.5 px vs 59 px
    # zero weight on the old curve gives the new one exactly
    np.testing.assert_allclose(fit_model2(uv, np.r_[np.zeros(20), np.ones(20)]).curve.coeffs, B, rtol=1e-9)
    np.testing.assert_allclose(forgetting_weights(np.array([0, 1, 2]), 0.9), [1.0, 0.9, 0.81])


# --------------------------------------------------------------------------------- degenerate cases


def test_degenerate_inputs_give_reasons_not_exceptions():
    f = fit_model1(np.array([[0.0, 0.0], [1, 1], [2, 4], [3, 9.0]]))
    assert not f.success and "at least 5 points, got 4" in f.reason
    u = np.linspace(0, 100, 12)
    f = fit_model1(np.column_stack([u, 2 * u + 1]))
    assert not f.success and "do not determine a unique conic" in f.reason
    # points on two lines: the unique conic through them is a line pair
    f = fit_model1(np.array([[0, 0], [1, 1], [2, 2], [3, 3], [0, 5], [1, 6], [2, 7], [3, 8.0]]) * 20)
    assert not f.success and ("line" in f.reason or "unique" in f.reason)
    f = fit_model2(np.array([[1.0, 1.0], [2.0, 4.0]]))
    assert not f.success and "at least 3 points, got 2" in f.reason
    f = fit_model2(np.column_stack([np.full(6, 50.0), np.arange(6.0)]))
    assert not f.success and "3 distinct u values" in f.reason
    # collinear (non-vertical) points are a valid model-2 curve with a = 0
    f = fit_model2(np.column_stack([u, 2 * u + 1]))
    assert f.success and abs(f.curve.coeffs[0]) < 1e-12
    # NaN rows (ball not found) are ignored
    uv = np.column_stack([u, 0.01 * u**2])
    uv[3] = np.nan
    f = fit_model2(uv)
    assert f.success and f.n_points == 11


def test_bad_input_raises():
    with pytest.raises(ValueError, match=r"expected image points of shape \(N, 2\) px, got \(5, 3\)"):
        fit_model1(np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"weights must be finite and >= 0"):
        fit_model2(np.zeros((5, 2)), -np.ones(5))
    with pytest.raises(ValueError, match=r"TrajectoryFitConfig.forgetting_model1: expected a value in \(0, 1\]"):
        TrajectoryFitConfig(forgetting_model1=0.0)
    with pytest.raises(ValueError, match=r"switch_min_frames: expected an integer >= 5"):
        TrajectoryFitConfig(switch_min_frames=3)
    with pytest.raises(ValueError, match=r"ImageCurve.coeffs: expected 6 finite coefficients for model 1"):
        ImageCurve(1, np.zeros(3))
    est = ImageTrajectoryEstimator()
    est.add([1.0, 2.0], 1.0)
    with pytest.raises(ValueError, match=r"time stamps must not decrease"):
        est.add([1.0, 2.0], 0.5)


# --------------------------------------------------------------------------------- the switch


def test_model_switch_happens_when_specified():
    T_wc = camera_pose()
    p0, v0 = throw()
    t = np.arange(0, 30) / FPS
    uv = ball_uv(t, T_wc, p0, v0)
    est = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=12))
    models = []
    for k in range(30):
        est.add(uv[k], t[k])
        e = est.estimate()
        models.append(e.model if e.success else 0)
        if k < 11:
            assert not e.switched and e.fit_model1 is None
    # nothing for 1-2 observations, model 2 from 3 on, model 1 from the 12th observation on
    assert models[:2] == [0, 0]
    assert models[2:11] == [2] * 9
    assert models[11:] == [1] * 19
    assert est.switched


def test_switch_waits_for_a_valid_model1_and_falls_back_per_frame():
    u = np.linspace(10, 300, 10)
    # collinear points: model 1 cannot be fitted, so no switch even past switch_min_frames
    est = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=5, max_points=5))
    for k in range(10):
        est.add([u[k], 0.5 * u[k] + 3], k / FPS)
    e = est.estimate()
    assert e.success and e.model == 2 and not e.switched
    assert e.fit_model1 is not None and not e.fit_model1.success
    # points on an ellipse: switches at 5; then 5 collinear points (max_points = 5) make the
    # model-1 fit fail: the latched estimator falls back to model 2 for that frame and says so
    est.reset()
    th = np.linspace(0, 2.0, 5)
    for k in range(5):
        est.add([160 + 80 * np.cos(th[k]), 120 + 50 * np.sin(th[k])], k / FPS)
    assert est.estimate().model == 1
    for k in range(5):
        est.add([u[k], 0.5 * u[k] + 3], (5 + k) / FPS)
    e = est.estimate()
    assert e.success and e.model == 2 and e.switched
    assert "model 1 fit failed this frame" in e.reason


def test_switch_rms_threshold():
    T_wc = camera_pose()
    p0, v0 = throw()
    t = np.arange(0, 30) / FPS
    rng = np.random.default_rng(3)
    uv = ball_uv(t, T_wc, p0, v0) + 2.0 * rng.standard_normal((30, 2))
    est = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=10, switch_max_rms_px=0.01))
    for k in range(30):
        est.add(uv[k], t[k])
        e = est.estimate()
    assert e.model == 2 and not e.switched  # 2 px noise never gives a 0.01 px model-1 residual


def test_dropped_frames_age_data_by_time():
    est = ImageTrajectoryEstimator(TrajectoryFitConfig(forgetting_model2=0.5))
    u = np.array([0.0, 10.0, 20.0, 30.0])
    for k, tk in enumerate([0.0, 1 / FPS, 2 / FPS, 10 / FPS]):  # 7 frames dropped before the last
        est.add([u[k], u[k] ** 2 * 0.01], tk)
    np.testing.assert_allclose(est._weights(0.5), [0.5**10, 0.5**9, 0.5**8, 1.0])
    assert not est.add([np.nan, np.nan], 11 / FPS)
    assert est.n_observations == 4


# --------------------------------------------------------------------------------- nearest points


def _brute_force(curve, p, box=(-2000, -2000, 2000, 2000), n=20001):
    pts = curve.sample_in_box(box, n)
    d = np.linalg.norm(pts - p, axis=1)
    return float(d.min())


CURVES = {
    "ellipse": ImageCurve(1, np.array([1 / 80**2, 0.0, 1 / 50**2, -2 * 160 / 80**2, -2 * 120 / 50**2,
                                       160**2 / 80**2 + 120**2 / 50**2 - 1.0]), np.array([160.0, 120.0]), 1 / 60),
    "hyperbola": ImageCurve(1, np.array([1.0, 0.3, -2.0, -100.0, 300.0, 2000.0]), np.array([160.0, 120.0]), 1 / 100),
    "parabola_conic": ImageCurve(1, np.array([0.004, 0.0, 0.0, -1.2, 1.0, 50.0]), np.array([160.0, 120.0]), 1 / 100),
    "model2": ImageCurve(2, np.array([0.004, -1.2, 50.0]), np.array([160.0, 120.0]), 1 / 100),
    "rotated_parabola": ImageCurve(1, np.array([1.0, 2.0, 1.0, -30.0, 10.0, 100.0]), np.array([0.0, 0.0]), 1 / 50),
}


@pytest.mark.parametrize("name", list(CURVES))
def test_nearest_point_matches_brute_force(name):
    curve = CURVES[name]
    rng = np.random.default_rng(list(CURVES).index(name))
    queries = list(rng.uniform([-50, -50], [370, 290], (25, 2))) + [np.array([160.0, 120.0]), np.array([160.0, 0.0])]
    for p in queries:
        cp = curve.closest(p, same_branch_as=None) if curve.model == 2 else nearest_point_on_conic_px(curve, p)
        assert cp.success, cp.reason
        assert curve.sampson_distance(cp.uv)[0] < 1e-6
        assert abs(np.linalg.norm(cp.uv - p) - cp.distance_px) < 1e-9
        d_bf = _brute_force(curve, p)
        assert cp.distance_px <= d_bf + 1e-9
        assert cp.distance_px > d_bf - 0.05, (p, cp.distance_px, d_bf)


def nearest_point_on_conic_px(curve, p):
    """closest() without branch restriction, for the brute-force comparison."""
    C = curve.C_normalized
    pn = curve.scale * (p - curve.center_px)
    r = nearest_point_on_conic(C, pn)
    return type(r)(r.success, r.reason, r.uv / curve.scale + curve.center_px, r.distance_px / curve.scale)


def test_nearest_point_on_a_circle_centre_and_axes():
    C = conic_matrix(np.array([1.0, 0.0, 1.0, 0.0, 0.0, -4.0]))  # x^2 + y^2 = 4
    cp = nearest_point_on_conic(C, np.zeros(2))  # every point is nearest: any one will do
    assert cp.success and abs(cp.distance_px - 2.0) < 1e-12
    cp = nearest_point_on_conic(C, np.array([0.0, 5.0]))
    np.testing.assert_allclose(cp.uv, [0.0, 2.0], atol=1e-12)
    # ellipse x^2/9 + y^2 = 1, query on the major axis inside the evolute: the nearest points are off-axis
    C = conic_matrix(np.array([1 / 9, 0.0, 1.0, 0.0, 0.0, -1.0]))
    cp = nearest_point_on_conic(C, np.array([0.5, 0.0]))
    # closed form: x = 9 p / 8 for |p| < 8/3 (a^2 - b^2 = 8), distance^2 = 1 - p^2/8
    assert abs(cp.uv[0] - 9 * 0.5 / 8) < 1e-9
    assert abs(cp.distance_px - math.sqrt(1 - 0.25 / 8)) < 1e-9


def test_nearest_point_stays_on_the_ball_branch_of_a_hyperbola():
    C = conic_matrix(np.array([1.0, 0.0, -1.0, 0.0, 0.0, -1.0]))  # x^2 - y^2 = 1: branches x >= 1 and x <= -1
    p = np.array([-0.2, 0.0])  # nearer the left branch
    assert nearest_point_on_conic(C, p).uv[0] < 0
    cp = nearest_point_on_conic(C, p, same_branch_as=np.array([3.0, 2.8]))
    assert cp.success and cp.uv[0] > 0
    np.testing.assert_allclose(cp.uv, [1.0, 0.0], atol=1e-9)


def test_fitted_curve_anchor_picks_the_branch():
    """A fitted model-1 curve remembers the last ball position and targets its branch."""
    x = np.linspace(1.2, 3.0, 12)
    uv = np.column_stack([100 + 40 * x, 120 + 40 * np.sqrt(x**2 - 1)])  # right branch, upper half
    fit = fit_model1(uv)
    assert fit.success and fit.curve.kind == "hyperbola"
    q = np.array([100 - 40 * 0.3, 120.0])  # nearer the other branch
    assert fit.curve.closest(q).uv[0] > 100 + 40 * 0.99


def test_sample_in_box_points_lie_on_the_curve():
    for curve in CURVES.values():
        pts = curve.sample_in_box((0, 0, 320, 240), 200)
        if len(pts):
            assert np.max(curve.sampson_distance(pts)) < 1e-6


def test_switch_holdout_check_waits_for_a_conic_that_predicts_the_next_frames():
    T_wc = camera_pose()
    p0, v0 = throw()
    t = np.arange(1, 31) / 30.0
    rng = np.random.default_rng(5)
    uv = ball_uv(t, T_wc, p0, v0) + rng.normal(0.0, 0.15, (len(t), 2))
    plain = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=8))
    checked = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=8, switch_holdout_frames=4, switch_max_holdout_px=0.5))
    first = {}
    for k, (p, tk) in enumerate(zip(uv, t)):
        for name, est in (("plain", plain), ("checked", checked)):
            est.add(p, tk)
            if est.estimate().switched and name not in first:
                first[name] = k + 1
    assert first["plain"] == 8
    assert first["checked"] > first["plain"]
    # noiseless points pass the check as soon as there are enough of them
    exact = ImageTrajectoryEstimator(TrajectoryFitConfig(switch_min_frames=9, switch_holdout_frames=4, switch_max_holdout_px=0.5))
    for p, tk in zip(ball_uv(t[:9], T_wc, p0, v0), t[:9]):
        exact.add(p, tk)
    assert exact.estimate().switched
    with pytest.raises(ValueError, match="switch_holdout_frames: expected an integer >= 0"):
        TrajectoryFitConfig(switch_holdout_frames=-1)
