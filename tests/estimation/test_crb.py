"""Cramér-Rao bound of the catch point: Jacobians, Monte Carlo of the estimator, the reference
bounds of the straight-at-the-camera throw."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.estimation.ballistic_fit import fit_rays
from vismanip.estimation.crb import BallFlight, CameraPath, PixelNoise, catch_point_crb, pixel_measurements
from vismanip.estimation.flight_sensitivity import propagate_with_sensitivity
from vismanip.estimation.synthetic_throw import MonocularThrowConfig, simulate_monocular_throw

STANDARD = MonocularThrowConfig()  # the straight-at-the-camera throw, see synthetic_throw's module doc


def _bound(th, sigma_px=0.5, ball_radius_m=None, sigma_radius_px=None, **kw):
    return catch_point_crb(BallFlight(th.p0, th.v0, 0.0, th.model), CameraPath(th.t_s, th.T_world_cam, th.camera),
                           PixelNoise(sigma_px, ball_radius_m, sigma_radius_px), th.t_arrival_s, **kw)


@pytest.mark.parametrize("dist", [(0.0,) * 5, (-0.2, 0.05, 0.001, -0.002, 0.0)])
def test_pixel_jacobian_matches_finite_differences(dist):
    th = simulate_monocular_throw(replace(STANDARD, side_speed_mps=0.5))
    cam = replace(th.camera, dist=dist)
    theta = np.r_[th.p0, th.v0, th.model.drag_k]
    idx = np.arange(0, len(th.t_s), 7)
    T = th.T_world_cam[idx]

    def meas(x):
        fs = propagate_with_sensitivity(x[:3], x[3:6], x[6], th.model.gravity, th.t_s[idx])
        uv, J, rho, Jr, _ = pixel_measurements(fs.p, fs.dp, T, cam, th.ball_radius_m)
        return uv, J, rho, Jr

    uv, J, rho, Jr = meas(theta)
    for i in range(7):
        h = 1e-6 if i < 6 else 1e-7
        e = np.zeros(7)
        e[i] = h
        up, _, rp, _ = meas(theta + e)
        um, _, rm, _ = meas(theta - e)
        np.testing.assert_allclose(J[:, :, i], (up - um) / (2 * h), rtol=1e-4, atol=1e-3)
        np.testing.assert_allclose(Jr[:, i], (rp - rm) / (2 * h), rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(rho, th.radius_px[idx], rtol=1e-7)


@pytest.mark.slow
def test_bound_matches_monte_carlo_of_the_nonlinear_estimator():
    # simple configuration: 30 Hz, translating camera, frames up to 0.3 s before arrival
    th = simulate_monocular_throw(replace(STANDARD, side_speed_mps=0.5, rate_hz=30.0))
    cut = th.t_arrival_s - 0.3
    bound = _bound(th).bound_at(cut)
    rng = np.random.default_rng(11)
    errs = []
    for _ in range(120):
        est = fit_rays(th.rays(rng, 0.5, until_s=cut), th.model)
        assert est.success, est.reason
        errs.append(est.predict_at(th.t_arrival_s).p - th.p_arrival)
    rms = float(np.sqrt(np.mean(np.sum(np.array(errs) ** 2, axis=1))))
    assert 0.8 < rms / bound < 1.2, (rms, bound)  # an efficient estimator sits on the bound


def test_reference_bounds_are_reproduced(capsys):
    """The reference bounds (synthetic_throw): 0.5 px at 60 Hz, 0.3 s before arrival: ~39 cm
    rotating only, ~3 cm translating sideways at 0.5 m/s, ~2.5 cm with the apparent radius (0.3 px); 2-6 mm at 0.1 s."""
    rot = _bound(simulate_monocular_throw(STANDARD))
    trans = _bound(simulate_monocular_throw(replace(STANDARD, side_speed_mps=0.5)))
    th = simulate_monocular_throw(STANDARD)
    rad = _bound(th, ball_radius_m=th.ball_radius_m, sigma_radius_px=0.3)
    b = {name: (x.bound_before_arrival(0.3), x.bound_before_arrival(0.1)) for name, x in
         (("rotate", rot), ("translate", trans), ("radius", rad))}
    with capsys.disabled():
        print("\nCRB of the catch point (m) at 0.3 s / 0.1 s before arrival:",
              {k: (round(v[0], 4), round(v[1], 4)) for k, v in b.items()})
    assert 0.25 < b["rotate"][0] < 0.6  # 0.39 m
    assert 0.02 < b["translate"][0] < 0.06  # 0.042 m
    assert 0.015 < b["radius"][0] < 0.04  # 0.029 m
    assert b["translate"][1] < 0.008 and b["radius"][1] < 0.01  # 5.1 mm, 7.9 mm
    assert b["rotate"][0] > 5 * b["translate"][0]


def test_bound_shrinks_with_frames_and_counts_only_visible_ones():
    th = simulate_monocular_throw(replace(STANDARD, side_speed_mps=0.5))
    res = _bound(th)
    finite = np.isfinite(res.bound_m)
    assert not finite[0] and finite[-1]  # one frame (2 measurements) cannot fix 6 unknowns
    assert np.all(np.diff(res.bound_m[finite]) <= 1e-12)
    assert res.used.all() and res.fisher.shape == (6, 6)
    assert res.bound_at(-1.0) == np.inf
    # a camera looking away sees nothing
    away = th.T_world_cam.copy()
    away[:, :3, :3] = away[:, :3, :3] @ np.diag([1.0, -1.0, -1.0])
    blind = catch_point_crb(BallFlight(th.p0, th.v0, 0.0, th.model), CameraPath(th.t_s, away, th.camera), PixelNoise(0.5), th.t_arrival_s)
    assert not blind.used.any() and np.all(np.isinf(blind.bound_m))
    # a known drag constant gives a smaller bound than an unknown one
    k_unknown = _bound(th, estimate_drag=True)
    assert k_unknown.bound_m[-1] > res.bound_m[-1]


def test_bound_input_errors():
    th = simulate_monocular_throw(STANDARD)
    with pytest.raises(ValueError, match="sigma_px must be > 0"):
        _bound(th, sigma_px=0.0)
    with pytest.raises(ValueError, match="give both ball_radius_m and sigma_radius_px"):
        _bound(th, ball_radius_m=0.03)
    with pytest.raises(ValueError, match=r"T_world_cam: expected shape \(54, 4, 4\)"):
        CameraPath(th.t_s, th.T_world_cam[:3], PinholeCamera.from_fovy(640, 480, 60))
