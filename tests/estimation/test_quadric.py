"""Ellipsoid from conics in several views (paper 001, Sec. III-B.3, eqs. 7-8)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vismanip.estimation.conic_fit import (
    conic_to_ellipse,
    fit_conic,
    sample_ellipse,
    sampson_distances,
)
from vismanip.estimation.next_best_view import look_at_pose
from vismanip.estimation.quadric import (
    ConicView,
    Ellipsoid,
    QuadricFitConfig,
    _fd_jacobian,
    _prepare,
    _residuals,
    fit_ellipsoid,
    grasp_axes,
    project_ellipsoid,
    projection_matrix,
    view_residual_jacobian,
)

K = np.array([[554.0, 0.0, 319.5], [0.0, 554.0, 239.5], [0.0, 0.0, 1.0]])


def _truth(rng) -> Ellipsoid:
    return Ellipsoid(np.r_[rng.uniform(-0.05, 0.05, 2), 0.1], rng.uniform(0.02, 0.09, 3),
                     Rotation.from_quat(rng.normal(size=4)).as_matrix())


def _eyes(rng, centre, n):
    az = rng.uniform(0, 2 * np.pi, n)
    el = rng.uniform(0.2, 1.3, n)
    d = rng.uniform(0.35, 0.6, n)
    return centre + np.column_stack([d * np.cos(el) * np.cos(az), d * np.cos(el) * np.sin(az), d * np.sin(el)])


def _views(truth, eyes, rng=None, sigma=0.0, n=200):
    out = []
    for e in eyes:
        T = look_at_pose(e, truth.centre)
        C = project_ellipsoid(truth, K, T)
        if sigma > 0:
            c, ab, ang = conic_to_ellipse(C)
            C = fit_conic(sample_ellipse(c, ab, ang, n) + rng.normal(0, sigma, (n, 2))).C
        out.append(ConicView(C, K, T))
    return out


def test_projection_matches_the_analytic_silhouette():
    # the contour generator: points of the ellipsoid whose tangent plane contains the camera
    # centre; in the unit-sphere frame of the ellipsoid they satisfy u . o' = 1, |u| = 1
    rng = np.random.default_rng(0)
    for _ in range(5):
        e = _truth(rng)
        eye = _eyes(rng, e.centre, 1)[0]
        T = look_at_pose(eye, e.centre)
        o = np.diag(1 / e.semi_axes) @ e.R_world_quadric.T @ (eye - e.centre)
        n2 = o @ o
        e1 = np.cross(o, [1.0, 0.3, 0.1])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(o / np.sqrt(n2), e1)
        phi = np.linspace(0, 2 * np.pi, 50)
        u = o / n2 + np.sqrt(1 - 1 / n2) * (np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2))
        X = e.centre + (u * e.semi_axes) @ e.R_world_quadric.T
        x = np.column_stack([X, np.ones(len(X))]) @ projection_matrix(K, T).T
        uv = x[:, :2] / x[:, 2:]
        C = project_ellipsoid(e, K, T)
        assert np.max(np.abs(sampson_distances(C, uv))) < 1e-6
        # and the point quadric of eq. 7 is zero on those points
        Xh = np.column_stack([X, np.ones(len(X))])
        assert np.max(np.abs(np.einsum("ni,ij,nj->n", Xh, e.quadric(), Xh))) < 1e-9


@pytest.mark.parametrize("n_views", [3, 5])
def test_exact_recovery_from_noiseless_conics(n_views):
    rng = np.random.default_rng(n_views)
    for _ in range(4):
        truth = _truth(rng)
        fit = fit_ellipsoid(_views(truth, _eyes(rng, truth.centre, n_views)))
        assert fit.success, fit.reason
        np.testing.assert_allclose(np.sort(fit.semi_axes), np.sort(truth.semi_axes), rtol=1e-5)
        np.testing.assert_allclose(fit.centre, truth.centre, atol=1e-6)
        for name in ("minor", "major"):
            assert abs(fit.ellipsoid.axis(name) @ truth.axis(name)) > 1 - 1e-6
        assert fit.rms_px < 1e-5 and fit.n_views == n_views and fit.time_s < 1.0


def test_noisy_statistics_and_covariance():
    rng = np.random.default_rng(7)
    truth = Ellipsoid([0.0, 0.0, 0.1], [0.06, 0.04, 0.025], Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix())
    eyes = _eyes(np.random.default_rng(1), truth.centre, 5)
    errs, sds = [], []
    for _ in range(40):
        fit = fit_ellipsoid(_views(truth, eyes, rng, sigma=0.5))
        assert fit.success
        errs.append(fit.centre - truth.centre)
        sds.append(np.sqrt(np.diag(fit.covariance)[:3]))
        assert np.max(np.abs(np.sort(fit.semi_axes) / np.sort(truth.semi_axes) - 1)) < 0.01
    errs = np.array(errs)
    assert np.all(np.abs(errs.mean(0)) < 3 * errs.std(0) / np.sqrt(len(errs)) + 2e-5)  # no bias beyond noise
    ratio = errs.std(0) / np.mean(sds, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio  # the covariance predicts the scatter


def test_covariance_shrinks_with_views():
    rng = np.random.default_rng(11)
    truth = _truth(rng)
    eyes = _eyes(rng, truth.centre, 8)
    views = _views(truth, eyes, rng, sigma=0.5)
    tr = [np.trace(fit_ellipsoid(views[:n]).covariance) for n in (1, 2, 3, 5, 8)]
    assert all(b < a for a, b in itertools.pairwise(tr)), tr


def test_jacobian_against_finite_differences():
    rng = np.random.default_rng(2)
    truth = _truth(rng)
    v = _prepare(_views(truth, _eyes(rng, truth.centre, 3)))
    theta = truth.params() + rng.normal(0, 0.01, 9)
    J = _fd_jacobian(theta, v.P, v.x0, v.S, v.rho)
    for i in range(9):
        h = 1e-5 * np.eye(9)[i]
        col = (_residuals((theta + h)[None], v.P, v.x0, v.S, v.rho) - _residuals((theta - h)[None], v.P, v.x0, v.S, v.rho))[0].ravel()
        np.testing.assert_allclose(J[:, i], col / 2e-5, rtol=1e-4, atol=1e-3)
    Jv = view_residual_jacobian(truth.params(), K, np.array([look_at_pose(e, truth.centre) for e in _eyes(rng, truth.centre, 2)]))
    assert Jv.shape == (2, 5, 9) and np.linalg.matrix_rank(Jv[0]) == 5


def test_robust_to_one_bad_view():
    rng = np.random.default_rng(4)
    truth = _truth(rng)
    views = _views(truth, _eyes(rng, truth.centre, 6), rng, sigma=0.3)
    c, ab, ang = conic_to_ellipse(views[2].C)
    from vismanip.estimation.conic_fit import ellipse_to_conic

    views[2] = ConicView(ellipse_to_conic(c + 25.0, ab * 1.4, ang + 0.5), K, views[2].T_world_cam)
    fit = fit_ellipsoid(views)
    assert fit.success and fit.weights[2] < 0.3 and np.all(np.delete(fit.weights, 2) > 0.9)
    plain = fit_ellipsoid(views, QuadricFitConfig(huber_k=1e9))  # no reweighting: least squares

    def err(f):
        return np.max(np.abs(np.sort(f.semi_axes) / np.sort(truth.semi_axes) - 1)), np.linalg.norm(f.centre - truth.centre)

    (ax, ce), (ax_ls, ce_ls) = err(fit), err(plain)
    assert ax < 0.06 and ce < 3e-3
    assert ax < 0.5 * ax_ls and ce < 0.5 * ce_ls, (ax, ax_ls, ce, ce_ls)


def test_single_view_uses_the_size_guess():
    truth = Ellipsoid([0.0, 0.0, 0.1], [0.05, 0.05, 0.05])
    fit = fit_ellipsoid(_views(truth, [[0.45, 0.0, 0.3]]), QuadricFitConfig(size_guess_m=0.05))
    assert fit.success
    assert np.linalg.norm(fit.centre - truth.centre) < 5e-3


def test_grasp_axes_and_errors():
    e = Ellipsoid([0, 0, 0.1], [0.02, 0.1, 0.04], Rotation.from_rotvec([0, 0, 0.3]).as_matrix())
    g = grasp_axes(e, approach_hint=(0, 0, -1))
    np.testing.assert_allclose(g.closing, e.R_world_quadric[:, 0])
    np.testing.assert_allclose(g.major, e.R_world_quadric[:, 1])
    np.testing.assert_allclose(g.approach, [0, 0, -1], atol=1e-12)
    assert np.linalg.det(g.R_world_grasp) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="Ellipsoid.semi_axes: expected three finite values > 0 m"):
        Ellipsoid([0, 0, 0], [0.1, -0.1, 0.1])
    with pytest.raises(ValueError, match=r"ConicView.K: expected a finite \(3, 3\) intrinsic matrix"):
        ConicView(np.eye(3), np.eye(2), np.eye(4))
    with pytest.raises(ValueError, match="views: expected at least one ConicView"):
        fit_ellipsoid([])
    with pytest.raises(ValueError, match="QuadricFitConfig.sigma_px: expected a value > 0"):
        QuadricFitConfig(sigma_px=0.0)
    with pytest.raises(ValueError, match="which: expected 'minor', 'middle' or 'major'"):
        e.axis("smallest")
