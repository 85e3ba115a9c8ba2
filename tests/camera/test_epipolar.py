"""Tests of the click's epipolar geometry (papers/001, Sec. II.B.1, eq. 3)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.camera.epipolar import (
    click_ray_in_cam2,
    depth_on_ray,
    epipolar_line_px,
    epipolar_line_rho_theta,
    epipolar_line_xy,
    epipole_xy,
    essential_matrix,
    fundamental_matrix,
    point_on_ray,
    triangulate_midpoint,
)
from vismanip.camera.pinhole import PinholeCamera
from vismanip.features.line import line_feature
from vismanip.spatial import inv_T, look_at_R, make_T, transform_points


def _poses(rng):
    """An eye-to-hand camera 1 and an eye-in-hand camera 2 both looking at a table near (0.6, 0, 0)."""
    T_w_c1 = make_T(look_at_R([0.0, -0.8, 1.2], [0.6, 0.0, 0.0]), [0.0, -0.8, 1.2])
    eye = np.array([0.4, 0.3, 0.6]) + rng.uniform(-0.1, 0.1, 3)
    T_w_c2 = make_T(look_at_R(eye, [0.6, 0.0, 0.0] + rng.uniform(-0.1, 0.1, 3)), eye)
    return T_w_c1, T_w_c2, inv_T(T_w_c2) @ T_w_c1


def test_eq3_holds_for_true_correspondences():
    rng = np.random.default_rng(0)
    cam1, cam2 = PinholeCamera.from_fovy(640, 480, 70.0), PinholeCamera.from_fovy(320, 240, 55.0)
    for _ in range(10):
        T_w_c1, T_w_c2, T_c2_c1 = _poses(rng)
        P = rng.uniform([0.4, -0.2, 0.0], [0.8, 0.2, 0.3], (20, 3))
        p1, p2 = transform_points(inv_T(T_w_c1), P), transform_points(inv_T(T_w_c2), P)
        x1, x2 = p1[:, :2] / p1[:, 2:], p2[:, :2] / p2[:, 2:]
        E = essential_matrix(T_c2_c1)
        h1, h2 = np.column_stack([x1, np.ones(20)]), np.column_stack([x2, np.ones(20)])
        np.testing.assert_allclose(np.einsum("ij,jk,ik->i", h2, E, h1), 0.0, atol=1e-12)
        F = fundamental_matrix(E, cam1.K, cam2.K)
        u1, u2 = cam1.project(p1), cam2.project(p2)
        lines = epipolar_line_px(F, u1)  # distance of the true pixel from its line: 0 px
        np.testing.assert_allclose(np.sum(lines * np.column_stack([u2, np.ones(20)]), 1), 0.0, atol=1e-8)
        lxy = epipolar_line_xy(E, x1)
        np.testing.assert_allclose(np.sum(lxy * h2, 1), 0.0, atol=1e-12)
        # the epipolar line is the image of the click's 3-D ray, and passes through the epipole
        rt = epipolar_line_rho_theta(E, x1[0])
        np.testing.assert_allclose(rt, line_feature(*click_ray_in_cam2(T_c2_c1, x1[0])), atol=1e-12)
        e = epipole_xy(T_c2_c1)
        assert e[0] * np.cos(rt[1]) + e[1] * np.sin(rt[1]) == pytest.approx(rt[0], abs=1e-9)


def test_depth_on_ray_and_point_on_ray_are_inverse():
    rng = np.random.default_rng(1)
    _, _, T = _poses(rng)
    xy1 = np.array([0.05, -0.08])
    Z = np.array([0.6, 1.0, 1.7])
    p2 = point_on_ray(T, xy1, Z)
    assert p2.shape == (3, 3)
    np.testing.assert_allclose(depth_on_ray(T, xy1, p2[:, :2] / p2[:, 2:]), Z, rtol=1e-10)
    assert depth_on_ray(T, xy1, p2[0, :2] / p2[0, 2]) == pytest.approx(0.6)
    np.testing.assert_allclose(point_on_ray(T, xy1, 1.0), p2[1])


def test_midpoint_triangulation_exact_and_gap():
    rng = np.random.default_rng(2)
    T_w_c1, T_w_c2, T = _poses(rng)
    P = rng.uniform([0.4, -0.2, 0.0], [0.8, 0.2, 0.3], (15, 3))
    p1, p2 = transform_points(inv_T(T_w_c1), P), transform_points(inv_T(T_w_c2), P)
    x1, x2 = p1[:, :2] / p1[:, 2:], p2[:, :2] / p2[:, 2:]
    q1, gap = triangulate_midpoint(T, x1, x2)
    np.testing.assert_allclose(q1, p1, atol=1e-10)
    np.testing.assert_allclose(gap, 0.0, atol=1e-10)
    # a wrong correspondence leaves a gap between the rays
    _, gap_bad = triangulate_midpoint(T, x1, x2[::-1])
    assert np.median(gap_bad) > 0.01


def test_bad_inputs():
    with pytest.raises(ValueError, match="optical centres coincide"):
        essential_matrix(np.eye(4))
    with pytest.raises(ValueError, match=r"T_c2_c1: expected a finite \(4, 4\)"):
        essential_matrix(np.eye(3))
    with pytest.raises(ValueError, match=r"xy2: expected image points of shape \(2,\) or \(N, 2\)"):
        depth_on_ray(make_T(t=[0.1, 0, 0]), [0.0, 0.0], [[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="the same number of points"):
        triangulate_midpoint(make_T(t=[0.1, 0, 0]), np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="K1: expected shape"):
        fundamental_matrix(np.eye(3), np.eye(2), np.eye(3))
    with pytest.raises(ValueError, match="epipole"):  # the epipole has no epipolar line
        epipolar_line_xy(essential_matrix(make_T(t=[0.0, 0.0, -0.1])), [0.0, 0.0])
