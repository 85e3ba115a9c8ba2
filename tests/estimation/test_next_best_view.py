"""Next best view (paper 001, Sec. III-B.4)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.next_best_view import (
    NextBestViewConfig,
    centring_rotation,
    covariance_criterion,
    look_at_pose,
    next_best_view,
    predicted_covariance,
)
from vismanip.estimation.quadric import (
    ConicView,
    Ellipsoid,
    fit_ellipsoid,
    project_ellipsoid,
)
from vismanip.spatial import rot_axis_angle

K = np.array([[554.0, 0.0, 319.5], [0.0, 554.0, 239.5], [0.0, 0.0, 1.0]])
TRUTH = Ellipsoid([0.0, 0.0, 0.08], [0.07, 0.04, 0.025], rot_axis_angle([0.2, 0.5, 1.0], 0.7))


def _fit(eyes, rng):
    from vismanip.estimation.conic_fit import (
        conic_to_ellipse,
        fit_conic,
        sample_ellipse,
    )

    views = []
    for e in eyes:
        T = look_at_pose(e, TRUTH.centre)
        c, ab, ang = conic_to_ellipse(project_ellipsoid(TRUTH, K, T))
        views.append(ConicView(fit_conic(sample_ellipse(c, ab, ang, 150) + rng.normal(0, 0.5, (150, 2))).C, K, T))
    return fit_ellipsoid(views), T


def test_look_at_and_centring_servo():
    T = look_at_pose([0.4, 0.1, 0.3], TRUTH.centre)
    p = T[:3, :3].T @ (TRUTH.centre - T[:3, 3])
    assert np.allclose(p[:2], 0, atol=1e-12) and p[2] > 0
    # from above: the fallback 'up' keeps the pose defined
    T_top = look_at_pose(TRUTH.centre + [0, 0, 0.4], TRUTH.centre)
    assert np.allclose(T_top[:3, 2], [0, 0, -1])
    # the rotational IBVS law drives the centre's image to the image centre
    T = look_at_pose([0.4, 0.1, 0.3], TRUTH.centre + [0.05, -0.04, 0.03])
    dt = 0.05
    err0 = None
    for _ in range(100):
        w = centring_rotation(T, TRUTH.centre, lambda_=2.0)
        T = T.copy()
        T[:3, :3] = T[:3, :3] @ rot_axis_angle(w, np.linalg.norm(w) * dt) if np.linalg.norm(w) > 0 else T[:3, :3]
        p = T[:3, :3].T @ (TRUTH.centre - T[:3, 3])
        e = np.linalg.norm(p[:2] / p[2])
        err0 = e if err0 is None else err0
    assert e < 1e-3 * err0 + 1e-9
    with pytest.raises(ValueError, match="target: expected a point in front of the camera"):
        centring_rotation(np.eye(4), [0.0, 0.0, -1.0])


def test_predicted_covariance_and_next_view():
    rng = np.random.default_rng(0)
    fit, T_now = _fit([[0.4, 0.1, 0.3], [0.1, 0.4, 0.25]], rng)
    f_now = covariance_criterion(fit, fit.covariance)
    # a second look from the current camera adds less than one from elsewhere
    f_same = covariance_criterion(fit, predicted_covariance(fit, K, T_now))
    assert f_same <= f_now
    cfg = NextBestViewConfig(max_evaluations=60)
    nbv = next_best_view(fit, K, T_now, cfg)
    assert nbv.success and nbv.frobenius < f_same and nbv.frobenius_now == pytest.approx(f_now)
    d = np.linalg.norm(nbv.position - fit.centre)
    assert cfg.d_min_m - 1e-9 <= d <= cfg.d_max_m + 1e-9 and nbv.position[2] >= cfg.z_min_m - 1e-9
    p = nbv.T_world_cam[:3, :3].T @ (fit.centre - nbv.position)
    assert np.allclose(p[:2], 0, atol=1e-9)
    # the predicted gain is real: adding the chosen view reduces the fitted covariance criterion
    fit3, _ = _fit([[0.4, 0.1, 0.3], [0.1, 0.4, 0.25], nbv.position], np.random.default_rng(1))
    assert covariance_criterion(fit3, fit3.covariance) < f_now


def test_config_errors():
    with pytest.raises(ValueError, match="NextBestViewConfig.d_max_m: expected a value > d_min_m"):
        NextBestViewConfig(d_min_m=0.5, d_max_m=0.4)
    with pytest.raises(ValueError, match="NextBestViewConfig.penalty: expected a value > 0"):
        NextBestViewConfig(penalty=0.0)
    with pytest.raises(ValueError, match="eye: expected a camera position away from the target"):
        look_at_pose([0, 0, 0], [0, 0, 0])
