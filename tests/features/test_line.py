"""Tests of the image line feature (rho, theta) and its interaction matrix (Espiau et al. 1992)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from vismanip.features.line import (
    image_line_rho_theta,
    line_feature,
    line_interaction_from_plucker,
    line_interaction_matrix,
    plucker_from_planes,
    plucker_from_points,
    transform_plucker,
)
from vismanip.spatial import inv_T, skew


def _T_of_twist(v, dt):
    X = np.zeros((4, 4))
    X[:3, :3], X[:3, 3] = skew(v[3:]), v[:3]
    return expm(X * dt)  # T_cam_cam' after moving with the twist v (in cam) for dt


def _random_line(rng):
    P = rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5]
    Q = rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5]
    return plucker_from_points(P, Q)


def test_feature_is_the_projection_of_the_line():
    rng = np.random.default_rng(1)
    for _ in range(20):
        P = rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5]
        Q = rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5]
        rho, theta = line_feature(*plucker_from_points(P, Q))
        assert 0.0 <= theta < np.pi
        for s in np.linspace(-2, 2, 5):  # every projected point of the 3-D line is on the image line
            X = P + s * (Q - P)
            if X[2] > 0.1:
                x, y = X[:2] / X[2]
                assert x * np.cos(theta) + y * np.sin(theta) == pytest.approx(rho, abs=1e-12)


def test_horizontal_line_convention():
    # Y = 0.2 at Z = 2, along X: the image line y = 0.1 -> rho = 0.1, theta = pi/2
    rho, theta = line_feature(*plucker_from_points([0.0, 0.2, 2.0], [1.0, 0.2, 2.0]))
    assert (rho, theta) == pytest.approx((0.1, np.pi / 2))
    # the same line with the direction reversed: the same feature
    assert line_feature(*plucker_from_points([1.0, 0.2, 2.0], [0.0, 0.2, 2.0])) == pytest.approx((0.1, np.pi / 2))
    # a vertical image line x = 0.3 has theta = 0, and x = -0.3 is rho = -0.3 (not theta = pi)
    assert image_line_rho_theta([1.0, 0.0, -0.3]) == pytest.approx((0.3, 0.0))
    assert image_line_rho_theta([-1.0, 0.0, -0.3]) == pytest.approx((-0.3, 0.0))


def test_planes_and_points_agree():
    u1, m1 = plucker_from_planes([0.0, 1.0, 0.0, -0.2], [1.0, 0.0, 1.0, -2.0])  # Y=0.2, X+Z=2
    u2, m2 = plucker_from_points([0.0, 0.2, 2.0], [1.0, 0.2, 1.0])
    assert abs(u1 @ u2) == pytest.approx(1.0)
    np.testing.assert_allclose(np.cross(u1, m1) - np.cross(u2, m2), 0.0, atol=1e-12)  # same closest point
    np.testing.assert_allclose(line_feature(u1, m1), line_feature(u2, m2), atol=1e-12)


def test_interaction_matrix_matches_finite_differences():
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(20):
        u, m = _random_line(rng)
        _s, L = line_interaction_from_plucker(u, m)
        J = np.zeros((2, 6))
        for j in range(6):
            v = np.zeros(6)
            v[j] = 1.0
            sp = line_feature(*transform_plucker(inv_T(_T_of_twist(v, h)), u, m))
            sm = line_feature(*transform_plucker(inv_T(_T_of_twist(v, -h)), u, m))
            J[:, j] = (sp - sm) / (2 * h)
        np.testing.assert_allclose(J, L, atol=1e-7)


def test_any_plane_through_the_line_gives_the_same_matrix():
    rng = np.random.default_rng(4)
    u, m = _random_line(rng)
    s, L = line_interaction_from_plucker(u, m)
    p0 = np.cross(u, m)
    for _ in range(5):  # another plane containing the line: normal perpendicular to u
        n = np.cross(u, rng.normal(size=3))
        L2 = line_interaction_matrix(s[0], s[1], np.append(n, -(n @ p0)))
        np.testing.assert_allclose(L2, L, atol=1e-10)


def test_bad_inputs():
    with pytest.raises(ValueError, match="passes through the optical centre"):
        line_feature([1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"u \. m = 0"):
        line_feature([1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="expected D != 0"):
        line_interaction_matrix(0.1, 0.2, [0.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="expected two distinct points"):
        plucker_from_points([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="non-parallel planes"):
        plucker_from_planes([0.0, 1.0, 0.0, 1.0], [0.0, 2.0, 0.0, 3.0])
    with pytest.raises(ValueError, match="abc: expected a line"):
        image_line_rho_theta([0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"plane: expected shape \(4,\)"):
        line_interaction_matrix(0.1, 0.2, [0.0, 1.0, 0.0])
