"""Depth-blob detection of papers/004 (area range 1600-6400 mm^2, rectangle centre, eqs. 7-11)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.camera.kinect import kinect_thesis_camera
from vismanip.vision.blur_synthetic import SyntheticObject, render_blurred_object
from vismanip.vision.depth_blobs import (
    THESIS_AREA_RANGE_MM2,
    blob_area_mm2,
    detect_depth_blob,
    foreground_mask,
    pixel_to_camera,
)

CAM = kinect_thesis_camera()


def _disc_depth(center_uv, radius_px, z, background=3.5, shape=(480, 640)):
    vv, uu = np.mgrid[0 : shape[0], 0 : shape[1]]
    d = np.full(shape, background, dtype=np.float32)
    d[(uu - center_uv[0]) ** 2 + (vv - center_uv[1]) ** 2 <= radius_px**2] = z
    return d


def test_pixel_to_camera_is_eqs_7_11():
    p = pixel_to_camera(400.0, 100.0, 2.0, CAM)
    np.testing.assert_allclose(p, [(400 - 317.675) * 2 / 521.509, (100 - 234.552) * 2 / 520.271, 2.0])
    np.testing.assert_allclose(CAM.project(p), [400.0, 100.0], atol=1e-9)


def test_area_conversion():
    # one pixel at 2 m covers (2 / 521.509) x (2 / 520.271) m
    assert blob_area_mm2(1.0, 2.0, CAM) == pytest.approx(4.0 / (521.509 * 520.271) * 1e6)
    assert THESIS_AREA_RANGE_MM2 == (1600.0, 6400.0)


def test_detects_a_disc_and_locates_it():
    z = 2.0
    r_m = 0.04  # area pi 40^2 = 5027 mm^2, inside the range
    r_px = CAM.fx * r_m / z
    d = _disc_depth((400.3, 150.6), r_px, z)
    det = detect_depth_blob(d, CAM, background_m=3.5)
    assert det.success and det.found and det.reason == "ok"
    b = det.blob
    assert b.area_mm2 == pytest.approx(np.pi * 40.0**2, rel=0.05)
    np.testing.assert_allclose(b.center_uv, [400.3, 150.6], atol=0.6)
    assert b.z_m == pytest.approx(z) and b.z_from_center_pixel
    np.testing.assert_allclose(b.p_cam, pixel_to_camera(*b.center_uv, z, CAM))
    assert b.mask.sum() == b.area_px
    np.testing.assert_allclose(np.linalg.norm(b.axes_uv, axis=1), 1.0)


def test_rectangle_angle_follows_an_elongated_blob():
    fr = render_blurred_object(
        CAM, np.array([0.0, 0.0, 2.0]), np.zeros(3), 0.0167, SyntheticObject("box", (0.09, 0.04), box_angle_rad=0.5)
    )
    det = detect_depth_blob(fr.depth_m, CAM, background_m=3.5)
    assert det.success
    b = det.blob
    long_axis = b.axes_uv[int(np.argmax(b.size_px))]
    assert abs(abs(long_axis @ [np.cos(0.5), np.sin(0.5)]) - 1.0) < 1e-3
    assert b.area_mm2 == pytest.approx(90 * 40, rel=0.06)


def test_rejects_blobs_outside_the_area_range_with_a_reason():
    z = 2.0
    small = _disc_depth((300, 200), CAM.fx * 0.015 / z, z)  # 707 mm^2
    det = detect_depth_blob(small, CAM, background_m=3.5)
    assert not det.success and det.blob is None
    assert det.reason.startswith("no blob in the area range 1600-6400 mm^2 (1 contours; areas ")
    big = _disc_depth((300, 200), CAM.fx * 0.06 / z, z)  # 11310 mm^2
    assert not detect_depth_blob(big, CAM, background_m=3.5).success
    # the same pixels at a larger depth are a larger object: range depends on depth (Ch. IV)
    r_px = CAM.fx * 0.04 / 2.0
    assert detect_depth_blob(_disc_depth((300, 200), r_px, 2.0, 3.9), CAM, background_m=3.9).success
    far = detect_depth_blob(_disc_depth((300, 200), r_px, 3.4, 3.9), CAM, background_m=3.9)
    assert not far.success and far.rejected_areas_mm2[0] == pytest.approx(5027 * (3.4 / 2.0) ** 2, rel=0.05)


def test_no_foreground_and_background_image():
    d = np.full((480, 640), 3.5, dtype=np.float32)
    det = detect_depth_blob(d, CAM, background_m=3.5)
    assert not det.success and det.reason == "no foreground pixels"
    bg = np.full((480, 640), 3.0)
    bg[:, :320] = np.nan  # no return on the left: anything valid there is foreground
    d = _disc_depth((500, 240), CAM.fx * 0.04 / 2.0, 2.0, background=3.0)
    det = detect_depth_blob(d, CAM, background_m=bg)
    assert det.success and det.blob.center_uv[0] == pytest.approx(500, abs=0.6)
    fg = foreground_mask(d, bg, margin_m=0.1)
    assert fg[:, :320].all()  # no background return there: any valid depth is foreground
    assert fg[:, 320:].sum() == det.blob.area_px  # on the right only the disc is closer
    with pytest.raises(ValueError, match=r"background_m must be a scalar or of shape \(480, 640\)"):
        foreground_mask(d, np.zeros((10, 10)))


def test_ring_blob_takes_the_median_depth():
    d = _disc_depth((320, 240), 11, 2.0)
    vv, uu = np.mgrid[0:480, 0:640]
    d[(uu - 320) ** 2 + (vv - 240) ** 2 <= 36] = np.nan  # hole in the middle (cup seen end-on)
    det = detect_depth_blob(d, CAM, background_m=3.5)
    assert det.success and not det.blob.z_from_center_pixel
    assert det.blob.z_m == pytest.approx(2.0)


def test_two_blobs_the_largest_wins():
    d = _disc_depth((200, 200), CAM.fx * 0.03 / 2.0, 2.0)
    d2 = _disc_depth((450, 300), CAM.fx * 0.04 / 2.0, 2.0)
    d = np.minimum(d, d2)
    det = detect_depth_blob(d, CAM, background_m=3.5)
    assert len(det.candidates) == 2
    assert det.blob.center_uv[0] == pytest.approx(450, abs=0.6)


def test_bad_input():
    with pytest.raises(ValueError, match=r"expected shape \(480, 640\) to match the camera"):
        detect_depth_blob(np.zeros((10, 10)), CAM)
    with pytest.raises(ValueError, match="area_range_mm2 must be"):
        detect_depth_blob(np.zeros((480, 640)), CAM, area_range_mm2=(10.0, 1.0))
