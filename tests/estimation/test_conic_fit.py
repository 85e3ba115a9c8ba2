"""Conic of edge points (paper 001, Sec. III-B.2, eq. 6)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.conic_fit import (
    conic_to_ellipse,
    dual_conic,
    ellipse_to_conic,
    fit_conic,
    normalize_conic,
    sample_ellipse,
    sampson_distances,
)


@pytest.mark.parametrize("centre,ab,ang", [((320.0, 240.0), (80.0, 40.0), 0.3), ((1000.0, -50.0), (5.0, 4.0), -1.2),
                                           ((10.0, 20.0), (30.0, 30.0), 0.0)])
def test_exact_on_noiseless_points(centre, ab, ang):
    fit = fit_conic(sample_ellipse(centre, ab, ang, 40))
    assert fit.success and fit.rms_px < 1e-6
    c, ab_fit, ang_fit = conic_to_ellipse(fit.C)
    np.testing.assert_allclose(c, centre, atol=1e-6)
    np.testing.assert_allclose(ab_fit, ab, rtol=1e-8)
    if ab[0] != ab[1]:
        assert abs(np.sin(ang_fit - ang)) < 1e-8
    assert abs(np.linalg.norm(fit.C) - 1) < 1e-12 and np.trace(fit.C[:2, :2]) > 0


def test_arc_only_still_an_ellipse():
    # a quarter arc: a plain algebraic fit may give a hyperbola; the ellipse-specific fit cannot
    rng = np.random.default_rng(3)
    t = np.linspace(0, np.pi / 2, 30)
    uv = np.column_stack([300 + 100 * np.cos(t), 200 + 50 * np.sin(t)]) + rng.normal(0, 0.5, (30, 2))
    fit = fit_conic(uv)
    assert fit.success
    assert np.linalg.det(fit.C[:2, :2]) > 0


def test_noisy_statistics():
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(200):
        uv = sample_ellipse((320, 240), (60, 30), 0.5, 200) + rng.normal(0, 0.5, (200, 2))
        fit = fit_conic(uv)
        c, ab, _ = conic_to_ellipse(fit.C)
        errs.append(np.r_[c - (320, 240), ab - (60, 30)])
        assert 0.35 < fit.rms_px < 0.65  # Sampson distance ~ the noise
    errs = np.array(errs)
    assert np.all(np.abs(errs.mean(0)) < 0.03)  # nearly unbiased at this noise
    assert np.all(errs.std(0) < 0.1)  # ~ sigma sqrt(2 / N) = 0.05 px


def test_roundtrips_and_dual():
    C = ellipse_to_conic((5.0, -3.0), (4.0, 1.5), 0.7)
    D = dual_conic(C)
    assert D[2, 2] == pytest.approx(-1.0)
    x0 = -D[:2, 2]
    np.testing.assert_allclose(x0, (5.0, -3.0), atol=1e-12)
    w = np.linalg.eigvalsh(D[:2, :2] + np.outer(x0, x0))
    np.testing.assert_allclose(w, [1.5**2, 16.0], rtol=1e-12)
    # the dual is proportional to the inverse
    Ci = np.linalg.inv(C)
    np.testing.assert_allclose(D / np.linalg.norm(D), Ci / np.linalg.norm(Ci) * np.sign(Ci[2, 2] / D[2, 2]), atol=1e-12)
    np.testing.assert_allclose(normalize_conic(-3 * C), C, atol=1e-15)
    assert np.max(np.abs(sampson_distances(C, sample_ellipse((5.0, -3.0), (4.0, 1.5), 0.7, 10)))) < 1e-12


def test_errors():
    with pytest.raises(ValueError, match=r"uv: expected pixel points of shape \(N, 2\)"):
        fit_conic(np.zeros((5, 3)))
    assert not fit_conic(np.zeros((4, 2))).success
    assert "too few edge points" in fit_conic(np.zeros((4, 2))).reason
    line = np.column_stack([np.arange(20.0), 2 * np.arange(20.0)])
    r = fit_conic(line)
    assert not r.success and r.reason
    with pytest.raises(ValueError, match="expected an ellipse"):
        conic_to_ellipse(np.diag([1.0, -1.0, -1.0]))
    with pytest.raises(ValueError, match="semi_axes: expected two values > 0"):
        ellipse_to_conic((0, 0), (1.0, 0.0), 0.0)
