"""Detector path: colour detector on rendered cups, depth from box size (eqs. 11-12), YOLO wrapper."""

from __future__ import annotations

import sys
import types

import cv2
import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.errors import ConfigError
from vismanip.spatial import inv_T, look_at_R, make_T, transform_points
from vismanip.vision.cup_detector import (
    BoundingBox,
    ColorCupDetector,
    ColorDetectorConfig,
    CupDetector,
    Detection,
    YoloCupDetector,
    cup_position_from_box,
    depth_from_box,
)

CAM = PinholeCamera.from_fovy(640, 480, 60.0)
R_TOP, R_BOT, H = 0.045, 0.030, 0.12  # the toss task's cup: 9 cm across the top, 12 cm tall


def _cup_surface(n=360, m=25):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = []
    for z in np.linspace(0, H, m):
        r = R_BOT + (R_TOP - R_BOT) * z / H
        rings.append(np.column_stack([r * np.cos(th), r * np.sin(th), np.full(n, z)]))
    return np.concatenate(rings)


def _render_cup(T_cam_world, p_world_base, ss=4, colour=(200, 30, 30), background=(90, 110, 90)):
    """Anti-aliased silhouette of an upright frustum cup (convex, so its hull is exact)."""
    big = CAM.scaled(ss)
    img = np.full((big.height, big.width, 3), background, np.uint8)
    uv = big.project(transform_points(T_cam_world, _cup_surface() + p_world_base))
    hull = cv2.convexHull(np.round(uv * 16).astype(np.int32))  # 4 fractional bits
    cv2.fillConvexPoly(img, hull, colour, lineType=cv2.LINE_AA, shift=4)
    return cv2.resize(img, (CAM.width, CAM.height), interpolation=cv2.INTER_AREA)


def _view(eye_height, dist, lateral):
    eye = np.array([0.0, 0.0, eye_height])
    T_cam_world = inv_T(make_T(look_at_R(eye, np.array([0.0, dist, 0.06])), eye))
    return T_cam_world, np.array([lateral * dist, dist, 0.0])


def test_box_convention_and_exact_blob():
    img = np.zeros((100, 120, 3), np.uint8)
    img[20:41, 30:61] = (220, 20, 20)  # rows 20..40, columns 30..60
    (d,) = ColorCupDetector().detect(img)
    assert (d.box.u_min, d.box.v_min, d.box.u_max, d.box.v_max) == (29.5, 19.5, 60.5, 40.5)
    assert d.box.width_px == 31 and d.box.height_px == 21
    np.testing.assert_allclose(d.box.center_px, [45.0, 30.0])
    assert d.score == pytest.approx(1.0) and d.label == "cup"
    assert isinstance(ColorCupDetector(), CupDetector)


def test_depth_eqs_11_12_exact():
    cam = PinholeCamera(640, 480, 500.0, 520.0, 320.0, 240.0)
    # a 9 cm x 12 cm cup at Z = 1.2 m, centred at X = 0.1, Y = -0.05
    Z, X, Y, W, Hc = 1.2, 0.1, -0.05, 0.09, 0.12
    u, v = cam.project(np.array([X, Y, Z]))
    w, h = cam.fx * W / Z, cam.fy * Hc / Z
    box = BoundingBox(u - w / 2, v - h / 2, u + w / 2, v + h / 2)
    assert depth_from_box(box, cam, width_m=W) == pytest.approx(Z)
    assert depth_from_box(box, cam, height_m=Hc, use="height") == pytest.approx(Z)
    assert depth_from_box(box, cam, W, Hc, use="mean") == pytest.approx(Z)
    est = cup_position_from_box(box, cam, width_m=W)
    np.testing.assert_allclose(est.p_cam, [X, Y, Z], atol=1e-12)
    np.testing.assert_allclose(est.xy, [X / Z, Y / Z])


@pytest.mark.parametrize("eye_height", [0.12, 0.3, 0.6])
def test_rendered_cup_depth_within_a_few_percent(eye_height):
    """Measured (seed-free grid: 0.5 / 1.0 / 1.5 m ahead, 0 or 0.2 x distance to the side):
    |depth error| <= 4.0 %, mean 1.8 %, against the depth of the rim (the widest circle,
    which spans the box width); the box is 24-77 px wide, so one pixel of quantisation is
    1.3-4 %. Lateral position (X) within 13 mm."""
    errs = []
    for dist in (0.5, 1.0, 1.5):
        for lateral in (0.0, 0.2):
            T_cam_world, base = _view(eye_height, dist, lateral)
            dets = ColorCupDetector().detect(_render_cup(T_cam_world, base))
            assert len(dets) == 1 and dets[0].score > 0.95
            est = cup_position_from_box(dets[0].box, CAM, width_m=2 * R_TOP)
            rim = transform_points(T_cam_world, base + [0, 0, H])
            mid = transform_points(T_cam_world, base + [0, 0, H / 2])
            errs.append(est.depth_m / rim[2] - 1.0)
            assert abs(est.p_cam[0] - mid[0]) < 0.015  # lateral position, m
            # the box centre lies between the rim centre and the axis' middle in the image
            assert abs(est.p_cam[1] - mid[1]) < 0.01
    errs = np.abs(errs)
    assert errs.max() < 0.05 and errs.mean() < 0.03


def test_colour_ranges_and_clutter():
    img = np.full((200, 300, 3), (90, 110, 90), np.uint8)
    cv2.rectangle(img, (40, 50), (80, 130), (30, 60, 210), -1)  # a blue cup
    cv2.rectangle(img, (200, 50), (240, 130), (210, 30, 30), -1)  # a red cup
    img[5, 5] = (30, 60, 210)  # a blue speckle, removed by the opening
    blue = ColorDetectorConfig(hsv_ranges=(((100, 120, 70), (130, 255, 255)),), label="blue cup")
    (d,) = ColorCupDetector(blue).detect(img)
    assert d.label == "blue cup" and d.box.u_min == 39.5 and d.box.u_max == 80.5
    red = ColorCupDetector().detect(img)
    assert len(red) == 1 and red[0].box.u_min == 199.5
    assert ColorCupDetector().detect(np.full((50, 50, 3), 128, np.uint8)) == []


def test_config_and_input_errors():
    with pytest.raises(ConfigError, match=r"hsv_ranges\[0\]: expected 0 <= lo <= hi"):
        ColorDetectorConfig(hsv_ranges=(((0, 0, 0), (200, 255, 255)),))
    with pytest.raises(ConfigError, match=r"hsv_ranges\[0\]: expected \(\(h, s, v\), \(h, s, v\)\)"):
        ColorDetectorConfig(hsv_ranges=(((0, 0), (10, 255, 255)),))
    with pytest.raises(ConfigError, match="min_area_px: expected a value >= 0"):
        ColorDetectorConfig(min_area_px=-1)
    with pytest.raises(ConfigError, match="max_detections: expected an integer >= 1"):
        ColorDetectorConfig(max_detections=0)
    with pytest.raises(ValueError, match=r"rgb: expected a \(H, W, 3\) uint8 image"):
        ColorCupDetector().detect(np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="BoundingBox: expected u_max > u_min"):
        BoundingBox(10, 0, 5, 10)
    box = BoundingBox(0, 0, 10, 10)
    with pytest.raises(ValueError, match="width_m: expected the object's real width > 0"):
        depth_from_box(box, CAM)
    with pytest.raises(ValueError, match="height_m: expected the object's real height > 0"):
        depth_from_box(box, CAM, width_m=0.09, use="mean")
    with pytest.raises(ValueError, match="use: expected one of"):
        depth_from_box(box, CAM, width_m=0.09, use="area")


# ------------------------------------------------------------------ YOLO wrapper
def test_yolo_without_ultralytics_names_the_extra(monkeypatch, tmp_path):
    model = tmp_path / "yolo.pt"
    model.write_bytes(b"weights")
    monkeypatch.setitem(sys.modules, "ultralytics", None)  # import fails as if not installed
    with pytest.raises(ImportError, match=r"pip install vismanip\[yolo\]"):
        YoloCupDetector(model)
    with pytest.raises(FileNotFoundError, match="expected an existing YOLO model file"):
        YoloCupDetector(tmp_path / "none.pt")


def test_yolo_wrapper_with_a_fake_ultralytics(monkeypatch, tmp_path):
    calls = {}

    class _Boxes:
        xyxy = np.array([[10.0, 20.0, 50.0, 80.0], [0.0, 0.0, 5.0, 5.0], [100.0, 100.0, 140.0, 150.0]])
        conf = np.array([0.6, 0.9, 0.8])
        cls = np.array([41, 0, 41])

    class _Result:
        names = {0: "person", 41: "cup"}
        boxes = _Boxes()

    class YOLO:
        def __init__(self, path):
            calls["path"] = path

        def predict(self, image, **kwargs):
            calls["image"] = image
            calls["kwargs"] = kwargs
            return [_Result()]

    monkeypatch.setitem(sys.modules, "ultralytics", types.SimpleNamespace(YOLO=YOLO))
    model = tmp_path / "yolo.pt"
    model.write_bytes(b"weights")
    det = YoloCupDetector(model, conf_threshold=0.5, device="cpu")
    rgb = np.zeros((200, 200, 3), np.uint8)
    rgb[..., 0] = 255
    out = det.detect(rgb)
    assert calls["path"] == str(model) and calls["kwargs"] == {"conf": 0.5, "verbose": False, "device": "cpu"}
    assert calls["image"][0, 0, 2] == 255 and calls["image"][0, 0, 0] == 0  # BGR for ultralytics
    assert [d.label for d in out] == ["cup", "cup"] and [d.score for d in out] == [0.8, 0.6]
    assert (out[1].box.u_min, out[1].box.v_min, out[1].box.u_max, out[1].box.v_max) == (9.5, 19.5, 49.5, 79.5)
    assert isinstance(out[0], Detection) and isinstance(det, CupDetector)
    assert len(YoloCupDetector(model, class_names=None).detect(rgb)) == 3
