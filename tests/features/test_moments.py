"""Tests of the point-based image moments of a polygon (lecture papers/000, "Point-based Image
Moments") and their interaction matrices."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from vismanip.features.moments import (
    centred_moments,
    moment_coefficients,
    moment_feature_error,
    moment_features,
    moment_features_interaction,
    moment_features_jacobian_xy,
    moment_interaction,
    moment_interaction_from_points,
    moment_jacobian_xy,
    polygon_moment,
    polygon_moments,
)
from vismanip.features.point import project_normalized
from vismanip.spatial import skew

ORDERS = [(p, q) for p in range(4) for q in range(4) if p + q <= 3]


def _convex(rng, n, r=0.3):
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = r * rng.uniform(0.6, 1.0, n)
    return np.c_[rad * np.cos(ang), rad * np.sin(ang)] + rng.uniform(-0.1, 0.1, 2)


def _star(n=5, r_out=0.2, r_in=0.09, c=(0.05, -0.02)):
    """A five-pointed star, stretched along x and turned by 0.2 rad (a regular star has
    isotropic second moments, where s_x, s_y and alpha are undefined)."""
    ang = np.arange(2 * n) * np.pi / n
    rad = np.where(np.arange(2 * n) % 2 == 0, r_out, r_in)
    R = np.array([[np.cos(0.2), -np.sin(0.2)], [np.sin(0.2), np.cos(0.2)]])
    return np.c_[1.25 * rad * np.cos(ang), rad * np.sin(ang)] @ R.T + c


def _shapes():
    rng = np.random.default_rng(11)
    return {
        "square": np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]]) - 0.05,
        "triangle": np.array([[-0.1, -0.05], [0.25, 0.02], [0.03, 0.2]]),
        "convex": _convex(rng, 7),
        "nonconvex": _star(),
        "l_shape": np.array([[0, 0], [0.3, 0], [0.3, 0.1], [0.1, 0.1], [0.1, 0.25], [0, 0.25]]) - 0.1,
    }


SHAPES = _shapes()


def _green_dx_dense(xy, p, q, n_sub=2000):
    """The other form of Green's theorem, ``m_pq = -oint x^p y^{q+1} / (q+1) dx``, by the midpoint
    rule on every edge cut into ``n_sub`` pieces (a dense polygon)."""
    total = 0.0
    t = (np.arange(n_sub) + 0.5) / n_sub
    for i in range(len(xy)):
        (x0, y0), (x1, y1) = xy[i - 1], xy[i]
        x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        total -= np.sum(x**p * y ** (q + 1)) / (q + 1) * (x1 - x0) / n_sub
    return total


def _densify(xy, n_sub):
    t = np.arange(n_sub)[:, None] / n_sub
    return np.vstack([xy[i - 1] + t * (xy[i] - xy[i - 1]) for i in range(len(xy))])


def _inside(xy, px, py):
    """Even-odd point-in-polygon test on pixel centres (px, py) (any shape)."""
    inside = np.zeros(px.shape, dtype=bool)
    for i in range(len(xy)):
        (x0, y0), (x1, y1) = xy[i - 1], xy[i]
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (px < x_at)
    return inside


def _moved_point(p_cam, twist, dt):
    xi = np.zeros((4, 4))
    xi[:3, :3] = skew(twist[3:])
    xi[:3, 3] = twist[:3]
    T = expm(xi * dt)
    return (p_cam - T[:3, 3]) @ T[:3, :3]  # rows: R^T (p - t)


def test_coefficients_are_the_trapezoid_rule_and_sum_to_the_edge_integral():
    np.testing.assert_allclose(moment_coefficients(0, 0), [[0.5], [0.5]])
    for p, q in ORDERS:
        # all coordinates 1: sigma = int_0^1 1 dt / (p+1)
        assert moment_coefficients(p, q).shape == (p + 2, q + 1)
        assert moment_coefficients(p, q).sum() == pytest.approx(1.0 / (p + 1), rel=1e-14)


@pytest.mark.parametrize("name", list(SHAPES))
def test_moments_match_greens_theorem_on_a_dense_polygon(name):
    xy = SHAPES[name]
    dense = _densify(xy, 20)
    for p, q in ORDERS:
        m = polygon_moment(xy, p, q)
        ref = _green_dx_dense(xy, p, q)
        assert m == pytest.approx(ref, rel=1e-5, abs=1e-10), (p, q)
        assert polygon_moment(dense, p, q) == pytest.approx(m, rel=1e-11, abs=1e-15), (p, q)
        assert polygon_moment(xy[::-1], p, q) == pytest.approx(-m, rel=1e-12, abs=1e-16)


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("reverse", [False, True])
def test_area_and_centroid_match_a_rasterised_polygon(name, reverse):
    xy = SHAPES[name][::-1] if reverse else SHAPES[name]
    h = 0.6 / 600
    c = -0.3 + h * (np.arange(600) + 0.5)
    px, py = np.meshgrid(c, c)
    mask = _inside(SHAPES[name], px, py)
    area = mask.sum() * h * h
    centroid = np.array([px[mask].mean(), py[mask].mean()])
    M = polygon_moments(xy, 1)
    sign = -1.0 if reverse else 1.0  # SHAPES are counter-clockwise in (x, y)
    assert sign * M[0, 0] == pytest.approx(area, rel=5e-3)
    np.testing.assert_allclose([M[1, 0] / M[0, 0], M[0, 1] / M[0, 0]], centroid, atol=2e-3)
    if name != "square":  # isotropic: no s_x, s_y, alpha
        np.testing.assert_allclose(moment_features(xy)[:3], [*centroid, area], rtol=5e-3, atol=2e-3)
    mu = centred_moments(xy, 2)
    dx, dy = px[mask] - centroid[0], py[mask] - centroid[1]
    np.testing.assert_allclose([mu[2, 0], mu[1, 1], mu[0, 2]], np.array([dx @ dx, dx @ dy, dy @ dy]) * h * h, rtol=2e-2, atol=2e-6)


def test_moment_table_and_centred_moments():
    rect = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.2], [0.0, 0.2]])
    M = polygon_moments(rect, 2)
    assert np.isnan(M[2, 1]) and np.isnan(M[1, 2])
    np.testing.assert_allclose([M[0, 0], M[1, 0], M[0, 1], M[2, 0], M[1, 1]], [0.08, 0.016, 0.008, 0.4**3 * 0.2 / 3, 0.016 * 0.1])
    mu = centred_moments(rect + [1.0, -2.0], 3)  # translation-free
    np.testing.assert_allclose(mu[2, 0], 0.4**3 * 0.2 / 12)
    np.testing.assert_allclose([mu[1, 0], mu[0, 1], mu[3, 0], mu[1, 2]], 0.0, atol=1e-12)


def _camera_points(xy, Z):
    return np.c_[xy * Z[:, None], Z]


def _depth_cases(xy):
    n = len(xy)
    rng = np.random.default_rng(5)
    return {
        "fronto_0.5m": np.full(n, 0.5),
        "fronto_2m": np.full(n, 2.0),
        "tilted_plane": 1.0 + 0.8 * xy[:, 0] - 0.5 * xy[:, 1],
        "random": rng.uniform(0.6, 3.0, n),
    }


@pytest.mark.parametrize("name", ["triangle", "convex", "nonconvex"])
def test_moment_interaction_matches_finite_differences_of_a_moving_camera(name):
    xy = SHAPES[name]
    h = 1e-6
    for zname, Z in _depth_cases(xy).items():
        P = _camera_points(xy, Z)
        moved = [[project_normalized(_moved_point(P, np.eye(6)[k], sgn * h))[0] for sgn in (1, -1)] for k in range(6)]
        for p, q in ORDERS:
            L = moment_interaction(xy, Z, p, q)
            assert L.shape == (1, 6)
            for k, (plus, minus) in enumerate(moved):
                fd = (polygon_moment(plus, p, q) - polygon_moment(minus, p, q)) / (2 * h)
                assert L[0, k] == pytest.approx(fd, abs=1e-7), (zname, p, q, k)


def _chaumette_region_interaction(xy, A, B, C, p, q):
    """Chaumette 2004's closed form of L_m_pq for the image of a planar region with
    1/Z = A x + B y + C (moments of order <= p + q + 1)."""

    def m(i, j):
        return polygon_moment(xy, i, j) if i >= 0 and j >= 0 else 0.0

    i, j = p, q
    return np.array(
        [
            -i * (A * m(i, j) + B * m(i - 1, j + 1) + C * m(i - 1, j)) - A * m(i, j),
            -j * (A * m(i + 1, j - 1) + B * m(i, j) + C * m(i, j - 1)) - B * m(i, j),
            (i + j + 3) * (A * m(i + 1, j) + B * m(i, j + 1) + C * m(i, j)) - C * m(i, j),
            (i + j + 3) * m(i, j + 1) + j * m(i, j - 1),
            -(i + j + 3) * m(i + 1, j) - i * m(i - 1, j),
            i * m(i - 1, j + 1) - j * m(i + 1, j - 1),
        ]
    )


@pytest.mark.parametrize("name", ["triangle", "convex", "l_shape"])
def test_edge_sum_equals_chaumettes_region_formula_for_a_planar_polygon(name):
    xy = SHAPES[name]
    for A, B, C in [(0.0, 0.0, 0.5), (0.3, -0.2, 0.8), (-0.5, 0.4, 1.5)]:
        Z = 1.0 / (A * xy[:, 0] + B * xy[:, 1] + C)
        for p, q in ORDERS:
            ref = _chaumette_region_interaction(xy, A, B, C, p, q)
            np.testing.assert_allclose(moment_interaction(xy, Z, p, q)[0], ref, atol=1e-14, err_msg=f"{(A, B, C, p, q)}")


@pytest.mark.parametrize(("name", "reverse"), [("triangle", False), ("convex", True), ("nonconvex", False), ("l_shape", True)])
def test_feature_interaction_matches_finite_differences_of_a_moving_camera(name, reverse):
    xy = SHAPES[name][::-1] if reverse else SHAPES[name]
    h = 1e-6
    for zname, Z in _depth_cases(xy).items():
        P = _camera_points(xy, Z)
        L = moment_features_interaction(xy, Z)
        assert L.shape == (6, 6)
        for k in range(6):
            tw = np.eye(6)[k]
            fp = moment_features(project_normalized(_moved_point(P, tw, h))[0])
            fm = moment_features(project_normalized(_moved_point(P, tw, -h))[0])
            np.testing.assert_allclose(L[:, k], (fp - fm) / (2 * h), atol=2e-6, err_msg=f"{zname} column {k}")


def test_combined_twist_and_rectangle_of_a_bar_is_full_rank():
    rect = 0.1 * np.array([[-2.0, -0.5], [2.0, -0.5], [2.0, 0.5], [-2.0, 0.5]]) + [0.03, -0.02]
    Z = 1.2 + 0.1 * rect[:, 0]
    P = _camera_points(rect, Z)
    tw = np.random.default_rng(2).normal(size=6)
    h = 1e-6
    fd = (moment_features(project_normalized(_moved_point(P, tw, h))[0]) - moment_features(project_normalized(_moved_point(P, tw, -h))[0])) / (2 * h)
    L = moment_features_interaction(rect, Z)
    np.testing.assert_allclose(L @ tw, fd, atol=2e-6)
    assert np.linalg.matrix_rank(L, tol=1e-6) == 6


@pytest.mark.parametrize("name", ["triangle", "convex", "nonconvex"])
def test_points_velocity_jacobians_match_finite_differences(name):
    xy = SHAPES[name]
    h = 1e-7
    D = moment_features_jacobian_xy(xy)
    assert D.shape == (6, xy.size)
    for c in range(xy.size):
        d = np.zeros(xy.size)
        d[c] = h
        d = d.reshape(-1, 2)
        np.testing.assert_allclose(D[:, c], (moment_features(xy + d) - moment_features(xy - d)) / (2 * h), atol=1e-6)
        for p, q in ORDERS:
            fd = (polygon_moment(xy + d, p, q) - polygon_moment(xy - d, p, q)) / (2 * h)
            assert moment_jacobian_xy(xy, p, q)[0, c] == pytest.approx(fd, abs=1e-8)
    # carried points: s_mr' = (d s / d xy) L_r q' for any points' Jacobian L_r
    L_r = np.random.default_rng(4).normal(size=(xy.size, 3))
    L_m = moment_interaction_from_points(xy, L_r, 2, 1)
    np.testing.assert_allclose(L_m, moment_jacobian_xy(xy, 2, 1) @ L_r, atol=1e-14)


def test_features_do_not_depend_on_orientation_or_start_vertex_and_transform_as_documented():
    xy = SHAPES["convex"]
    s = moment_features(xy)
    np.testing.assert_allclose(moment_features(xy[::-1]), s, atol=1e-12)
    np.testing.assert_allclose(moment_features(np.roll(xy, 2, axis=0)), s, atol=1e-12)
    # translation and scale about the centroid: s_x, s_y unchanged, the area scales by k^2
    g = s[:2]
    s2 = moment_features(2.0 * (xy - g) + g + [0.05, -0.1])
    np.testing.assert_allclose(s2[3:], s[3:], atol=1e-12)
    assert s2[2] == pytest.approx(4.0 * s[2])
    # an image rotation by th (from x toward y): alpha + th; (s_x + i s_y) turns by -th
    th = 0.3
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    s3 = moment_features((xy - g) @ R.T + g)
    assert s3[5] == pytest.approx(s[5] + th)
    assert complex(s3[3], s3[4]) == pytest.approx(complex(s[3], s[4]) * np.exp(-1j * th))


def test_feature_error_wraps_alpha():
    e = moment_feature_error([0.1, 0, 0.2, 0, 0, np.pi / 2 - 0.01], [0, 0, 0.1, 0, 0, -np.pi / 2 + 0.01])
    np.testing.assert_allclose(e, [0.1, 0, 0.1, 0, 0, -0.02], atol=1e-12)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"xy: expected \(N, 2\) polygon vertices with N >= 3"):
        polygon_moment(np.zeros((2, 2)), 0, 0)
    with pytest.raises(ValueError, match="p: expected an integer moment order >= 0, got -1"):
        polygon_moment(SHAPES["triangle"], -1, 0)
    with pytest.raises(ValueError, match="q: expected an integer moment order"):
        moment_coefficients(0, 1.5)
    with pytest.raises(ValueError, match="isotropic second moments"):
        moment_features(SHAPES["square"])
    with pytest.raises(ValueError, match="non-zero area"):
        moment_features(np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2]]))
    with pytest.raises(ValueError, match=r"L_points: expected a \(6, c\) matrix"):
        moment_interaction_from_points(SHAPES["triangle"], np.eye(4), 0, 0)
    with pytest.raises(ValueError, match="Z: expected finite depths > 0"):
        moment_interaction(SHAPES["triangle"], -1.0, 0, 0)
