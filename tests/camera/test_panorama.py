"""Tests of the cylindrical panorama (papers/001, Sec. II.A): mappings and the stitch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.camera.panorama import (
    PanoramaModel,
    PanoramaStitcher,
    view_rotation,
    wrap_angle,
)
from vismanip.camera.pinhole import PinholeCamera
from vismanip.errors import ConfigError
from vismanip.servo.panoramic import panoramic_joint_delta


def _scene(phi, el):
    """A smooth grey-level function of direction (the 'world' the views see)."""
    return 128.0 + 60.0 * np.sin(3.0 * phi) * np.cos(2.0 * el) + 40.0 * np.sin(5.0 * el)


def _render_view(camera, R_pano_cam):
    uu, vv = np.meshgrid(np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float))
    rays = camera.backproject(np.column_stack([uu.ravel(), vv.ravel()])) @ R_pano_cam.T
    phi = np.arctan2(rays[:, 1], rays[:, 0])
    el = np.arctan2(rays[:, 2], np.hypot(rays[:, 0], rays[:, 1]))
    return _scene(phi, el).reshape(camera.height, camera.width).astype(np.float32)


def test_mappings_round_trip():
    m = PanoramaModel(1200, 300, 1200 / (2 * np.pi), 149.5, phi0=0.7)
    u = np.array([0.0, 10.5, 599.0, 1199.0])
    np.testing.assert_allclose(m.azimuth_to_column(m.column_to_azimuth(u)), u, atol=1e-9)
    v = np.array([0.0, 149.5, 299.0])
    np.testing.assert_allclose(m.elevation_to_row(m.row_to_elevation(v)), v, atol=1e-9)
    assert m.row_to_elevation(m.v0) == 0.0
    assert m.row_to_elevation(0.0) > 0.0  # top rows look up
    uv = np.column_stack([u, [5.0, 100.0, 200.0, 290.0]])
    p = m.pixel_to_ray(uv) * np.array([[0.5], [1.0], [2.0], [3.0]])
    np.testing.assert_allclose(m.project(p), uv, atol=1e-9)
    # the azimuth decreases to the right (not mirrored), one column = 2 pi / x_M
    assert m.column_to_azimuth(1.0) - m.column_to_azimuth(0.0) == pytest.approx(-2 * np.pi / 1200)
    assert np.isnan(m.project([0.0, 0.0, 1.0])).all()


def test_view_rotation_is_a_level_camera():
    for yaw in (0.0, 1.0, -2.5):
        R = view_rotation(yaw)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 2], [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)
        np.testing.assert_allclose(R[:, 1], [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize("blend", [False, True])
def test_stitch_matches_the_scene(blend):
    cam = PinholeCamera.from_fovy(200, 150, 60.0)
    n = 6
    model = PanoramaModel.for_views(cam, n, yaw0=0.3)
    st = PanoramaStitcher(model, cam, n, yaw0=0.3, blend=blend)
    assert st.valid.all()  # for_views sizes the panorama so that no pixel is a hole
    views = [_render_view(cam, st.T_pano_view(i)[:3, :3]) for i in range(n)]
    pano = st.stitch(views)
    uu, vv = np.meshgrid(np.arange(model.width, dtype=float), np.arange(model.height, dtype=float))
    truth = _scene(model.column_to_azimuth(uu), model.row_to_elevation(vv))
    err = np.abs(pano - truth)
    assert err.mean() < 0.2 and err.max() < 3.0  # bilinear interpolation of a smooth scene
    tables = st.remap_tables()
    assert len(tables) == n
    np.testing.assert_allclose(sum(w for _, _, w in tables), 1.0, atol=1e-6)
    if not blend:  # the nearest view only: each pixel from one view
        assert set(np.unique(tables[0][2])) <= {0.0, 1.0}


def test_uint8_stitch_and_holes_outside_the_views():
    cam = PinholeCamera.from_fovy(120, 90, 50.0)
    model = PanoramaModel.from_vfov(800, 200, 120.0)  # taller than the views: holes top and bottom
    st = PanoramaStitcher(model, cam, 8)
    pano = st.stitch([np.full((90, 120, 3), 200, np.uint8)] * 8)
    assert pano.dtype == np.uint8 and pano.shape == (200, 800, 3)
    assert not st.valid[0].any() and st.valid[100].all()
    assert (pano[100] == 200).all() and (pano[0] == 0).all()


def test_click_column_gives_the_joint_turn():
    """Eq. (1) with this panorama's sign: the click column of a point turns the first joint to it."""
    model = PanoramaModel(1440, 200, 1440 / (2 * np.pi), 99.5, phi0=-0.4)
    rng = np.random.default_rng(3)
    for _ in range(20):
        a0, psi = rng.uniform(-np.pi, np.pi, 2)  # the first axis' azimuth, the object's
        p = np.array([2.0 * np.cos(psi), 2.0 * np.sin(psi), rng.uniform(-1, 1)])
        x_qp = float(model.project(p)[0])
        x_q0 = float(model.azimuth_to_column(a0))
        dq = panoramic_joint_delta(x_qp, x_q0, model.width, direction=np.sign(model.rad_per_px))
        assert dq == pytest.approx(float(wrap_angle(psi - a0)), abs=1e-9)


def test_bad_inputs():
    cam = PinholeCamera.from_fovy(120, 90, 50.0)  # half hfov about 32 deg
    with pytest.raises(ValueError, match="do not overlap"):
        PanoramaStitcher(PanoramaModel.from_vfov(400, 100, 40.0), cam, 4)
    with pytest.raises(ValueError, match="n_views: expected an integer >= 2"):
        PanoramaStitcher(PanoramaModel.from_vfov(400, 100, 40.0), cam, 1)
    st = PanoramaStitcher(PanoramaModel.from_vfov(400, 100, 40.0), cam, 8)
    with pytest.raises(ValueError, match="expected 8 views, got 2"):
        st.stitch([np.zeros((90, 120))] * 2)
    with pytest.raises(ValueError, match=r"images\[0\]: expected shape \(90, 120"):
        st.stitch([np.zeros((10, 10))] * 8)
    with pytest.raises(ConfigError, match="PanoramaModel.width"):
        PanoramaModel(0, 100, 50.0, 49.5)
    with pytest.raises(ConfigError, match="f_cyl"):
        PanoramaModel(100, 100, -1.0, 49.5)
