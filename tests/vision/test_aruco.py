"""ArUco detection and pose: OpenCV's tutorial photos with gold corners, rendered markers, eqs. 8-10."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.spatial import make_T, rot_axis_angle, rotz, transform_points
from vismanip.vision.aruco import (
    ArucoMarkerDetector,
    MarkerDetection,
    cup_center_from_marker,
    estimate_marker_pose,
    get_dictionary,
    marker_angle,
    marker_bearing,
    marker_distance,
    marker_image,
    marker_object_points,
    marker_texture_side_m,
    target_from_arm,
)
from vismanip.vision.synthetic import render_planar_texture, texture_to_plane

DATA = Path(__file__).resolve().parents[1] / "data" / "opencv_aruco_photos"
REF = json.loads((DATA / "reference_corners.json").read_text())


def _rgb(name: str) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(DATA / name)), cv2.COLOR_BGR2RGB)


def _charuco_camera() -> PinholeCamera:
    fs = cv2.FileStorage(str(DATA / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    dist = fs.getNode("distortion_coefficients").mat().ravel()
    fs.release()
    return PinholeCamera.from_K(K, 640, 480, dist)


# ------------------------------------------------------------------ real photos, gold corners
@pytest.mark.parametrize("name", ["singlemarkersoriginal.jpg", "choriginal.jpg"])
def test_photo_corners_match_opencv_gold(name):
    ref = REF[name]
    # the gold values come from OpenCV's tests with default DetectorParameters (no refinement)
    dets = ArucoMarkerDetector("DICT_6X6_250", corner_refinement="none").detect(_rgb(name))
    got = {d.id: d.corners_px for d in dets}
    assert len(dets) == ref["expected_marker_count"] == len(ref["markers"])
    assert set(got) == {int(k) for k in ref["markers"]}
    err = max(np.abs(got[int(k)] - np.asarray(v, float)).max() for k, v in ref["markers"].items())
    assert err <= ref["tolerance_px"]  # 1 px per coordinate (the toss requirement); measured 0.0 px


@pytest.mark.parametrize("name", ["singlemarkersoriginal.jpg", "choriginal.jpg"])
def test_refined_corners_stay_near_gold(name):
    ref = REF[name]
    dets = ArucoMarkerDetector("DICT_6X6_250", corner_refinement="apriltag").detect(_rgb(name))
    got = {d.id: d.corners_px for d in dets}
    assert set(got) == {int(k) for k in ref["markers"]}
    # refinement moves the integer-pixel contour corners by up to ~1 px (measured 0.98 and
    # 1.08 px after the half-pixel fix): the gold corners themselves are only pixel-accurate.
    err = max(np.abs(got[int(k)] - np.asarray(v, float)).max() for k, v in ref["markers"].items())
    assert err < 2.0


def test_photo_marker_poses_agree_with_the_charuco_board():
    cam = _charuco_camera()
    img = _rgb("choriginal.jpg")
    board = cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, get_dictionary("DICT_6X6_250"))
    cc, cids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    assert cids is not None and len(cids) == 24
    obj, imgp = board.matchImagePoints(cc, cids)
    ok, rvec, tvec = cv2.solvePnP(obj, imgp, cam.K, np.asarray(cam.dist))
    assert ok
    T_cam_board = make_T(cv2.Rodrigues(rvec)[0], tvec.ravel())
    centres = {int(i): np.asarray(p).reshape(4, 3).mean(0) for i, p in zip(np.ravel(board.getIds()), board.getObjPoints())}
    dets = ArucoMarkerDetector("DICT_6X6_250", "apriltag").detect(img, cam, 0.02)
    assert len(dets) == 17
    pos = [np.linalg.norm(d.T_cam_marker[:3, 3] - transform_points(T_cam_board, centres[d.id])) for d in dets]
    ang = [np.degrees(np.arccos(np.clip(-d.T_cam_marker[:3, 2] @ T_cam_board[:3, 2], -1, 1))) for d in dets]
    # 2 cm markers about 26 px wide at 0.4 m: measured median 4.0 mm / 1.2 deg, max 10.3 mm / 3.8 deg
    assert np.median(pos) < 0.006 and max(pos) < 0.015
    assert np.median(ang) < 2.0 and max(ang) < 5.0
    assert max(d.reprojection_error_px for d in dets) < 0.3


# ------------------------------------------------------------------ rendered markers
CAM = PinholeCamera.from_fovy(640, 480, 60.0)
L = 0.10
TEX = marker_image("DICT_4X4_50", 7, 8 * 40, border_cells=1)
SIDE = marker_texture_side_m("DICT_4X4_50", L, 1)
A = texture_to_plane(TEX.shape, (SIDE, SIDE), y_up=True)


def _random_pose(rng, Z):
    # marker z toward the camera (R0 flips y, z), tilted up to 45 deg, any roll about its normal
    R0 = np.diag([1.0, -1.0, -1.0])
    ax = np.array([*rng.normal(size=2), 0.0])
    R = rot_axis_angle(ax, np.radians(rng.uniform(0, 45))) @ R0 @ rotz(rng.uniform(-np.pi, np.pi))
    return make_T(R, np.array([*rng.uniform(-0.2, 0.2, 2) * Z, Z]))


def test_pose_from_exact_corners_is_exact():
    T = _random_pose(np.random.default_rng(1), 0.8)
    cam = PinholeCamera(640, 480, 600.0, 602.0, 318.0, 243.0, (0.05, -0.1, 0.001, 0.0, 0.0))
    uv = cam.project(transform_points(T, marker_object_points(L)))
    T_est, err, ratio = estimate_marker_pose(uv, cam, L)
    np.testing.assert_allclose(T_est, T, atol=1e-7)
    assert err < 1e-6 and ratio > 10.0


@pytest.mark.parametrize(("Z", "median_mm", "max_deg"), [(0.5, 0.6, 5.0), (1.0, 2.5, None)])
def test_rendered_marker_pose_accuracy(Z, median_mm, max_deg):
    """10 cm marker, 640x480, fovy 60 deg (f = 416 px), APRILTAG refinement.

    Measured over 20 random poses (seed 0, tilt 0-45 deg): median position error 0.19 mm at
    0.5 m, 1.0 mm at 1.0 m, 3.3 mm at 1.5 m (90th percentile 0.56 / 3.2 / 8.7 mm); median
    rotation error 0.10 / 0.32 / 0.64 deg (one pose at 1 m flipped by the planar ambiguity:
    13 deg). Without the APRILTAG half-pixel fix the medians were 0.73 / 1.8 / 3.9 mm. This
    test uses 10 poses.
    """
    rng = np.random.default_rng(0)
    det = ArucoMarkerDetector("DICT_4X4_50", "apriltag")
    pos, rot = [], []
    for _ in range(10):
        T = _random_pose(rng, Z)
        found = det.detect(render_planar_texture(CAM, T, TEX, A, background=150), CAM, L)
        assert [d.id for d in found] == [7]
        Te = found[0].T_cam_marker
        pos.append(np.linalg.norm(Te[:3, 3] - T[:3, 3]))
        rot.append(np.degrees(np.arccos(np.clip((np.trace(Te[:3, :3].T @ T[:3, :3]) - 1) / 2, -1, 1))))
        assert found[0].reprojection_error_px < 0.5
    assert np.median(pos) * 1e3 < median_mm
    assert np.median(rot) < 0.6
    if max_deg is not None:
        assert max(rot) < max_deg


def test_apriltag_refinement_beats_none_on_renders():
    rng = np.random.default_rng(2)
    errs = {"apriltag": [], "none": []}
    for _ in range(5):
        T = _random_pose(rng, 1.0)
        img = render_planar_texture(CAM, T, TEX, A, background=150)
        for method in errs:
            (d,) = ArucoMarkerDetector("DICT_4X4_50", method).detect(img, CAM, L)
            errs[method].append(np.linalg.norm(d.T_cam_marker[:3, 3] - T[:3, 3]))
    assert np.median(errs["apriltag"]) < 0.5 * np.median(errs["none"])


def test_apriltag_half_pixel_fix():
    T = make_T(rot_axis_angle([1, 0.3, 0], 0.4) @ np.diag([1.0, -1, -1]), [0.02, -0.01, 0.6])
    img = render_planar_texture(CAM, T, TEX, A, background=150)
    uv = CAM.project(transform_points(T, marker_object_points(L)))
    (fixed,) = ArucoMarkerDetector("DICT_4X4_50", "apriltag").detect(img)
    (raw,) = ArucoMarkerDetector("DICT_4X4_50", "apriltag", apriltag_half_pixel_fix=False).detect(img)
    np.testing.assert_allclose(raw.corners_px - fixed.corners_px, 0.5)
    assert np.abs((fixed.corners_px - uv).mean(0)).max() < 0.15  # measured -0.07 px on average
    assert np.abs((raw.corners_px - uv).mean(0)).min() > 0.3


def test_per_id_marker_lengths_and_id_filter():
    base = marker_image("DICT_4X4_50", 0, 8 * 40)
    img = render_planar_texture(CAM, make_T(np.diag([1.0, -1, -1]), [-0.15, 0, 0.8]), base,
                                texture_to_plane(base.shape, (0.2 * 8 / 6,) * 2), background=150)
    img = render_planar_texture(CAM, make_T(np.diag([1.0, -1, -1]), [0.15, 0, 0.8]), TEX, A, background=img)
    det = ArucoMarkerDetector("DICT_4X4_50")
    found = det.detect(img, CAM, {0: 0.2, 7: L})
    assert [d.id for d in found] == [0, 7]
    np.testing.assert_allclose(found[0].T_cam_marker[:3, 3], [-0.15, 0, 0.8], atol=3e-3)
    np.testing.assert_allclose(found[1].T_cam_marker[:3, 3], [0.15, 0, 0.8], atol=3e-3)
    only = det.detect(img, CAM, {7: L})
    assert only[0].T_cam_marker is None and only[1].T_cam_marker is not None
    assert [d.id for d in det.detect(img, ids=[7])] == [7]
    # centre of the image quadrilateral = projection of the marker centre (homography)
    np.testing.assert_allclose(found[1].center_px, CAM.project(np.array([0.15, 0, 0.8])), atol=0.3)


# ------------------------------------------------------------------ eqs. 8-10
def test_distance_angle_bearing_eqs_8_9():
    # arm marker flat on the table 1 m in front of the camera, x along the arm, z up
    T_cam_arm = make_T(rot_axis_angle([1, 0, 0], -np.pi / 2), [0.0, 0.0, 1.0])
    p_arm_cup = np.array([0.3, 0.4, 0.0])
    p_cam_cup = transform_points(T_cam_arm, p_arm_cup)
    T_cam_cup = make_T(np.eye(3), p_cam_cup)
    assert marker_distance(T_cam_arm, T_cam_cup) == pytest.approx(0.5)
    assert marker_angle(T_cam_arm, p_cam_cup) == pytest.approx(np.arctan2(0.4, 0.3))
    assert marker_angle(T_cam_arm, p_cam_cup, e_arm=(0, 1, 0)) == pytest.approx(np.arctan2(0.3, 0.4))
    assert marker_bearing(T_cam_arm, p_cam_cup) == pytest.approx(np.arctan2(0.4, 0.3))
    p_cam_right = transform_points(T_cam_arm, np.array([0.3, -0.4, 0.1]))
    assert marker_bearing(T_cam_arm, p_cam_right) == pytest.approx(-np.arctan2(0.4, 0.3))
    assert marker_angle(T_cam_arm, p_cam_right) == pytest.approx(np.arccos(0.3 / np.sqrt(0.26)))
    rel = target_from_arm(T_cam_arm, p_cam_cup)
    assert rel.distance_m == pytest.approx(0.5) and rel.bearing_rad == pytest.approx(rel.angle_rad)
    np.testing.assert_allclose(rel.p_arm, p_arm_cup, atol=1e-12)


def test_cup_center_eq_10():
    # cup marker on the cup's side facing the camera: marker z toward the camera (-z_cam)
    T = make_T(np.diag([1.0, -1.0, -1.0]), [0.1, 0.0, 0.9])
    np.testing.assert_allclose(cup_center_from_marker(T, 0.045), [0.1, 0.0, 0.945])
    T2 = make_T(rot_axis_angle([0, 1, 0], np.pi / 2) @ np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])
    # marker normal turned to -x_cam: centre lies r along +x_cam
    np.testing.assert_allclose(cup_center_from_marker(T2, 0.05), [0.05, 0.0, 1.0], atol=1e-12)
    with pytest.raises(ValueError, match="radius_m: expected a cup radius > 0"):
        cup_center_from_marker(T, 0.0)


# ------------------------------------------------------------------ marker images, errors
def test_marker_image_layout():
    img = marker_image("DICT_4X4_50", 3, 80, border_cells=1)  # 4 + 2 + 2 = 8 cells of 10 px
    assert img.shape == (80, 80) and img.dtype == np.uint8
    assert (img[:10] == 255).all() and (img[:, -10:] == 255).all()  # white quiet zone
    assert (img[10:20, 10:70] == 0).all()  # black border cell row
    bits = img[25::10, 25::10][:4, :4] // 255
    ref = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 3, 6, borderBits=1)[1:5, 1:5] // 255
    np.testing.assert_array_equal(bits, ref)
    assert marker_image("DICT_6X6_250", 0, 120, border_cells=2).shape == (120, 120)
    assert marker_texture_side_m("DICT_4X4_50", 0.06, 1) == pytest.approx(0.08)


def test_bad_input_messages():
    with pytest.raises(ValueError, match="pixels: expected a positive multiple of 8"):
        marker_image("DICT_4X4_50", 3, 100)
    with pytest.raises(ValueError, match=r"marker_id: expected an id in \[0, 49\]"):
        marker_image("DICT_4X4_50", 50, 80)
    with pytest.raises(ValueError, match="dictionary: expected one of"):
        get_dictionary("DICT_3X3_9")
    with pytest.raises(ValueError, match="corner_refinement: expected one of"):
        ArucoMarkerDetector(corner_refinement="best")
    with pytest.raises(ValueError, match="'foo' is not a cv2.aruco.DetectorParameters field"):
        ArucoMarkerDetector(parameters={"foo": 1})
    det = ArucoMarkerDetector()
    with pytest.raises(ValueError, match="expected the camera's size 640x480 px, got 320x240"):
        det.detect(np.zeros((240, 320), np.uint8), CAM, L)
    with pytest.raises(ValueError, match="give both camera and marker_length_m"):
        det.detect(np.zeros((480, 640), np.uint8), CAM)
    with pytest.raises(ValueError, match="image: expected a"):
        det.detect(np.zeros((480, 640), np.float32))
    with pytest.raises(ValueError, match=r"corners_px: expected shape \(4, 2\)"):
        estimate_marker_pose(np.zeros((3, 2)), CAM, L)
    with pytest.raises(ValueError, match="marker_length_m: expected a side length > 0"):
        marker_object_points(-1.0)
    with pytest.raises(ValueError, match=r"T_cam_arm: expected a \(4, 4\) transform"):
        marker_distance(np.eye(3), np.eye(4))
    with pytest.raises(ValueError, match="the angle is undefined"):
        marker_angle(np.eye(4), np.zeros(3))
    assert det.detect(np.full((480, 640), 200, np.uint8)) == []
    assert isinstance(MarkerDetection(1, np.zeros((4, 2))).reprojection_error_px, float)
