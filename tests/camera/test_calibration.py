"""Chessboard calibration: OpenCV's own photos and reference result, and rendered views."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vismanip.camera.calibration import (
    CalibrationFlags,
    CornerOptions,
    board_object_points,
    calibrate_chessboard,
    calibrate_from_points,
    chessboard_image,
    find_chessboard_corners,
    parse_board,
)
from vismanip.camera.pinhole import PinholeCamera
from vismanip.config import data_dir
from vismanip.spatial import make_T, rpy_to_R, transform_points
from vismanip.vision.synthetic import render_planar_texture

DATA = data_dir("real", "opencv_chessboard_stereo")


def _reference():
    fs = cv2.FileStorage(str(DATA / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    dist = fs.getNode("distortion_coefficients").mat().ravel()
    rms = fs.getNode("avg_reprojection_error").real()
    per_view = fs.getNode("per_view_reprojection_errors").mat().ravel()
    fs.release()
    return K, dist, rms, per_view


@pytest.fixture(scope="module")
def left_images():
    paths = sorted(DATA.glob("left*.jpg"))
    assert len(paths) == 13
    return [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]


@pytest.fixture(scope="module")
def opencv_result(left_images):
    # How left_intrinsics.yml was made (SOURCE.md): 9x6 inner corners, 25 mm squares,
    # CALIB_FIX_ASPECT_RATIO with aspect 1, cornerSubPix (11, 11).
    return calibrate_chessboard(left_images, (9, 6), 0.025, flags=CalibrationFlags(fix_aspect_ratio=True))


def test_reproduces_opencv_reference(opencv_result):
    K, dist, rms, per_view = _reference()
    res = opencv_result
    assert res.success and res.n_views_used == 13 and res.rejected == ()
    cam = res.camera
    assert cam.width == 640 and cam.height == 480
    # issue 5: fx, fy within 0.5 %, cx, cy within 1 px (measured: 0.0004 %, 0.016 px)
    assert abs(cam.fx / K[0, 0] - 1.0) < 0.005
    assert abs(cam.fy / K[1, 1] - 1.0) < 0.005
    assert abs(cam.cx - K[0, 2]) < 1.0
    assert abs(cam.cy - K[1, 2]) < 1.0
    # tighter, what we actually get: the same computation as OpenCV's sample
    assert abs(cam.fx - K[0, 0]) < 0.05 and abs(cam.cx - K[0, 2]) < 0.05 and abs(cam.cy - K[1, 2]) < 0.05
    np.testing.assert_allclose(cam.dist, dist, atol=2e-3)
    assert res.rms_px == pytest.approx(rms, abs=2e-3)
    np.testing.assert_allclose(res.per_view_errors_px, per_view, atol=5e-3)
    assert res.T_cam_board.shape == (13, 4, 4)


def test_free_aspect_ratio_is_close_too(left_images):
    K, _, _, _ = _reference()
    res = calibrate_chessboard(left_images, (9, 6), 0.025)
    assert res.success
    assert abs(res.camera.fx / K[0, 0] - 1) < 0.005 and abs(res.camera.fy / K[1, 1] - 1) < 0.005
    assert abs(res.camera.cx - K[0, 2]) < 1.0 and abs(res.camera.cy - K[1, 2]) < 1.0


def test_extrinsics_reproject_detected_corners(opencv_result, left_images):
    res = opencv_result
    obj = board_object_points((9, 6), 0.025)
    for k in range(res.n_views_used):
        uv = res.camera.project(transform_points(res.T_cam_board[k], obj))
        err = np.sqrt(np.mean(np.sum((uv - res.image_points[k]) ** 2, axis=1)))
        assert err == pytest.approx(res.per_view_errors_px[k], rel=1e-3, abs=1e-4)


def test_board_not_found_is_rejected(left_images):
    blank = np.full_like(left_images[0], 128)
    res = calibrate_chessboard([blank, *left_images[:4]], (9, 6), 0.025)
    assert res.success and res.rejected == (0,) and res.used == (1, 2, 3, 4)
    res = calibrate_chessboard([blank, blank, left_images[0]], (9, 6), 0.025)
    assert not res.success and res.camera is None
    assert "found in 1 of 3 views" in res.reason


def test_wrong_board_size_finds_nothing(left_images):
    res = calibrate_chessboard(left_images[:3], (7, 5), 0.025)
    # a 7x5 pattern is not a 9x6 board: OpenCV requires the full grid with its white border
    assert not res.success and len(res.rejected) == 3


def _render_views(cam, board, square_m, n, rng, square_px=40):
    tex = chessboard_image(board, square_px)
    o = 2 * square_px - 0.5  # first inner corner, texture px (margin = one square)
    s = square_m / square_px
    A = np.array([[s, 0, -o * s], [0, s, -o * s], [0, 0, 1]])
    centre = np.array([(board[0] - 1) / 2 * square_m, (board[1] - 1) / 2 * square_m, 0.0])
    images, poses = [], []
    for _ in range(n):
        R = rpy_to_R(*rng.uniform(-0.5, 0.5, 3))
        t = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(0.35, 0.55)]) - R @ centre
        poses.append(make_T(R, t))
        images.append(render_planar_texture(cam, poses[-1], tex, A, background=100))
    return images, poses


def test_rendered_views_recover_the_rendering_camera():
    cam = PinholeCamera.from_fovy(640, 480, 60.0)
    board, sq = (9, 6), 0.03
    images, poses = _render_views(cam, board, sq, 10, np.random.default_rng(0))
    corners = find_chessboard_corners(images[0], board, subpix_half_window_px=5)
    uv = cam.project(transform_points(poses[0], board_object_points(board, sq)))
    assert np.abs(corners - uv).max() < 0.2  # renderer and detector agree to 0.1 px
    # small rendered squares (20-40 px): a 11 x 11 window is fine, a 23 x 23 one spans corners
    res = calibrate_chessboard(images, board, sq, corners=CornerOptions(subpix_half_window_px=5))
    assert res.success and res.n_views_used == 10
    assert res.rms_px < 0.1
    assert abs(res.camera.fx / cam.fx - 1) < 2e-3 and abs(res.camera.fy / cam.fy - 1) < 2e-3
    assert abs(res.camera.cx - cam.cx) < 1.0 and abs(res.camera.cy - cam.cy) < 1.0
    assert np.abs(res.camera.dist).max() < 0.1
    np.testing.assert_allclose(res.T_cam_board[3][:3, 3], poses[3][:3, 3], atol=2e-3)


def test_calibrate_from_points_exact_projection():
    cam = PinholeCamera(800, 600, 700.0, 690.0, 401.3, 297.8, (-0.1, 0.02, 0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    obj = board_object_points((8, 5), 0.04)
    objs, imgs = [], []
    for _ in range(8):
        R = rpy_to_R(*rng.uniform(-0.6, 0.6, 3))
        T = make_T(R, np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.6, 1.0)]) - R @ obj.mean(0))
        objs.append(obj)
        imgs.append(cam.project(transform_points(T, obj)))
    res = calibrate_from_points(objs, imgs, (800, 600))
    assert res.success and res.rms_px < 1e-4
    np.testing.assert_allclose([res.camera.fx, res.camera.fy, res.camera.cx, res.camera.cy],
                               [cam.fx, cam.fy, cam.cx, cam.cy], atol=1e-3)
    np.testing.assert_allclose(res.camera.dist, cam.dist, atol=1e-4)  # k3 is weakly observed: 2e-5
    assert not calibrate_from_points(objs[:2], imgs[:2], (800, 600)).success


def test_parse_board():
    assert parse_board("9x6") == (9, 6)
    assert parse_board("7X5") == (7, 5)
    for bad in ("9", "9x", "ax6", "9x6x2", "1x6"):
        with pytest.raises(ValueError, match="board: expected"):
            parse_board(bad)


def test_bad_arguments():
    img = np.zeros((48, 64), np.uint8)
    with pytest.raises(ValueError, match="square_m: expected a square size > 0"):
        calibrate_chessboard([img] * 3, (9, 6), 0.0)
    with pytest.raises(ValueError, match="board: expected at least 2x2"):
        calibrate_chessboard([img] * 3, (1, 6), 0.02)
    with pytest.raises(TypeError, match=r"images\[0\]: expected a uint8 image"):
        calibrate_chessboard([img.astype(float)] * 3, (9, 6), 0.02)
    with pytest.raises(ValueError, match=r"images\[1\]: expected size 64x48"):
        calibrate_chessboard([img, np.zeros((10, 10), np.uint8)], (9, 6), 0.02)
    with pytest.raises(ValueError, match="method: expected one of"):
        find_chessboard_corners(img, (9, 6), method="fast")
    with pytest.raises(ValueError, match="same number of views"):
        calibrate_from_points([np.zeros((4, 3))], [], (64, 48))


def test_chessboard_image_layout():
    img = chessboard_image((3, 2), 10)
    assert img.shape == (3 * 10 + 20, 4 * 10 + 20)
    assert img[0, 0] == 255 and img[10, 10] == 0 and img[10, 20] == 255 and img[20, 20] == 0
