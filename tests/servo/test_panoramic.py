"""Tests of the panoramic first-stage laws (papers/001, Sec. II.A, eqs. 1-2) and the vertical
centring added to them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.servo.panoramic import (
    click_ray_camera_height,
    click_ray_camera_pitch,
    first_joint_target,
    first_joint_target_from_angle,
    panoramic_joint_delta,
    paper_camera_angle,
    vertical_centring_height_rate,
    vertical_centring_pitch_rate,
)
from vismanip.spatial import look_at_R, rot_axis_angle


def test_eq1_values_and_wrap():
    assert panoramic_joint_delta(150.0, 50.0, 400.0) == pytest.approx(np.pi / 2)
    assert panoramic_joint_delta(50.0, 150.0, 400.0) == pytest.approx(-np.pi / 2)
    # 300 px the long way is -100 px the short way
    assert panoramic_joint_delta(350.0, 50.0, 400.0) == pytest.approx(-np.pi / 2)
    assert panoramic_joint_delta(350.0, 50.0, 400.0, wrap=False) == pytest.approx(3 * np.pi / 2)
    assert panoramic_joint_delta(150.0, 50.0, 400.0, direction=-1) == pytest.approx(-np.pi / 2)
    with pytest.raises(ValueError, match="direction: expected"):
        panoramic_joint_delta(1.0, 0.0, 400.0, direction=2)
    with pytest.raises(ValueError, match="x_M: expected the panorama width > 0 px"):
        panoramic_joint_delta(1.0, 0.0, 0.0)


def _paper_point(angle, r, z=0.0):
    """A point at the paper's angle (from +y toward +x) and horizontal radius r."""
    return np.array([r * math.sin(angle), r * math.cos(angle), z])


def test_eq2_centres_the_clicked_vertical_line():
    """The arm's camera, offset by alpha from the arm's direction and looking radially outward,
    ends up with every point of the clicked vertical line on its central column."""
    cam = PinholeCamera.from_fovy(320, 240, 50.0)
    x_M = 2000.0
    rng = np.random.default_rng(7)
    for _ in range(20):
        q0 = rng.uniform(-1.0, 1.0)
        alpha, r_c = rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.5)  # camera offset on the arm
        c = _paper_point(q0 + alpha, r_c, 0.6)  # camera centre in the base frame now
        beta = q0 + rng.uniform(-2.5, 2.5)  # the clicked direction (paper's angle)
        dx = (beta - q0) * x_M / (2 * np.pi)  # its column relative to the first axis' (eq. 1)
        q_star = first_joint_target(q0, dx, x_M, c[0], c[1])
        assert q_star == pytest.approx(first_joint_target_from_angle(q0, beta - q0, paper_camera_angle(c[0], c[1])))
        c_new = _paper_point(q_star + alpha, r_c, 0.6)
        R_base_cam = look_at_R(c_new, c_new + np.array([c_new[0], c_new[1], 0.0]))  # radially outward
        for rng_m, z in [(0.8, 0.2), (1.5, 0.9), (3.0, 0.6)]:
            p = _paper_point(beta, rng_m, z)
            uv = cam.project(R_base_cam.T @ (p - c_new))
            assert uv[0] == pytest.approx(cam.cx, abs=1e-6)


def test_click_ray_height_centres_every_range():
    """Sec. II.A vertical complement: a camera on the click's ray, looking along it, sees the whole
    ray at the image centre."""
    cam = PinholeCamera.from_fovy(320, 240, 50.0)
    h_p, r_c = 1.1, 0.35
    for el in np.radians([-35.0, -10.0, 0.0, 15.0]):
        h_c, pitch = click_ray_camera_height(el, r_c, h_p)
        assert pitch == pytest.approx(-el)
        c = np.array([r_c, 0.0, h_c])  # azimuth 0 (after eq. 2)
        fwd = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
        R_world_cam = look_at_R(c, c + fwd)
        for rho in (0.6, 1.0, 2.5):
            p = np.array([rho, 0.0, h_p + rho * math.tan(el)])  # on the panorama ray
            np.testing.assert_allclose(cam.project(R_world_cam.T @ (p - c)), [cam.cx, cam.cy], atol=1e-6)
    with pytest.raises(ValueError, match="elevation: expected a value in"):
        click_ray_camera_height(2.0, r_c, h_p)


def test_click_ray_pitch_is_exact_at_the_prior_range():
    h_p, r_c, h_c, rng_m = 1.0, 0.3, 1.25, 0.9
    el = math.radians(-20.0)
    pitch = click_ray_camera_pitch(el, r_c, h_p, h_c, rng_m)
    p = np.array([rng_m, 0.0, h_p + rng_m * math.tan(el)])
    c = np.array([r_c, 0.0, h_c])
    d = (p - c) / np.linalg.norm(p - c)
    assert math.asin(-d[2]) == pytest.approx(pitch)
    with pytest.raises(ValueError, match="range_m: expected a range beyond the camera"):
        click_ray_camera_pitch(el, r_c, h_p, h_c, 0.2)


def _simulate(law, p0_cam, steps=400, dt=0.005):
    """Integrate a static point seen by a camera moving with twist law(p_cam) -> (v, w) in cam."""
    p = np.array(p0_cam, float)
    ys = []
    for _ in range(steps):
        ys.append(p[1] / p[2])
        v, w = law(p)
        # static point in a moving camera frame: pdot = -v - w x p (exactly integrated rotation)
        R = rot_axis_angle(w / np.linalg.norm(w), np.linalg.norm(w) * dt) if np.linalg.norm(w) > 0 else np.eye(3)
        p = R.T @ (p - v * dt)
    return np.array(ys), dt * np.arange(steps)


def test_pitch_rate_ibvs_decreases_exponentially():
    lam = 2.0
    ys, t = _simulate(lambda p: (np.zeros(3), np.array([vertical_centring_pitch_rate(p[1] / p[2], lam), 0.0, 0.0])),
                      [0.1, 0.35, 1.2])
    np.testing.assert_allclose(ys, ys[0] * np.exp(-lam * t), atol=2e-3 * abs(ys[0]) + 1e-4)


def test_height_rate_ibvs_decreases_exponentially():
    lam = 2.0
    R_world_cam = look_at_R([0, 0, 1.0], [1.0, 0, 0.6])  # looking 22 deg down
    R_cam_world = R_world_cam.T

    def law(p):
        vz = vertical_centring_height_rate(p[1] / p[2], p[2], R_cam_world, lam)  # true depth
        return R_cam_world @ np.array([0.0, 0.0, vz]), np.zeros(3)

    ys, t = _simulate(law, [0.05, 0.3, 1.0])
    np.testing.assert_allclose(ys, ys[0] * np.exp(-lam * t), atol=1e-2 * abs(ys[0]))
    assert abs(ys[-1]) < 0.02 * ys[0]  # exp(-4) after 2 s
    with pytest.raises(ValueError, match="R_cam_world: expected shape"):
        vertical_centring_height_rate(0.1, 1.0, np.eye(2), lam)
    # looking straight down, the height moves the row only through y / Z: below min_gain, no command
    down = look_at_R([0, 0, 1.0], [0, 0, 0], up=[1, 0, 0]).T
    assert vertical_centring_height_rate(5e-4, 1.0, down, lam) == 0.0
