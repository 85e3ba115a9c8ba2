"""camera.video: the calibration JSON and the VideoCameraSource (file and live device)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.camera.video import (
    CalibratedCamera,
    VideoCameraSource,
    camera_json_dict,
    load_camera_json,
)
from vismanip.spatial import make_T, rotz

W, H = 64, 48
CAM = PinholeCamera(W, H, 60.0, 61.0, 31.5, 23.5, (0.01, -0.002, 0.0, 0.0, 0.0))


def _rgb(k: int) -> np.ndarray:
    """Frame k: R = 10 k, G = 200, B = 40 (distinct channels, so a BGR/RGB swap shows)."""
    img = np.empty((H, W, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 10 * k, 200, 40
    return img


def _video(path, n=6, fps=25.0):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, (W, H))
    assert writer.isOpened()
    for k in range(n):
        writer.write(cv2.cvtColor(_rgb(k), cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def _json(path, **changes):
    d = camera_json_dict(CAM, make_T(rotz(0.3), [1.0, 2.0, 3.0]))
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    path.write_text(json.dumps(d))
    return path


def test_file_frames_rgb_index_and_times(tmp_path):
    video, cam = _video(tmp_path / "v.avi"), _json(tmp_path / "cam.json")
    with VideoCameraSource(video, cam, name="usb", t0_s=2.0) as src:
        assert src.rate_hz == 25.0 and src.frame_count == 6 and not src.live
        frames = list(src)
    assert [f.index for f in frames] == list(range(6))
    np.testing.assert_allclose([f.t_capture_s for f in frames], 2.0 + np.arange(6) / 25.0, atol=1e-12)
    for k, f in enumerate(frames):
        assert f.rgb.dtype == np.uint8 and f.rgb.shape == (H, W, 3)
        assert np.array_equal(f.rgb, _rgb(k))  # lossless, and RGB (OpenCV decodes BGR)
        assert f.camera_name == "usb" and f.depth_m is None and f.camera == CAM
        assert f.t_arrival_s == f.t_capture_s
        np.testing.assert_allclose(f.T_world_cam, make_T(rotz(0.3), [1.0, 2.0, 3.0]))
    assert src.frames_read == 6 and src.frames_dropped == 0


def test_rate_override_and_json_without_size_or_pose(tmp_path):
    video = _video(tmp_path / "v.avi")
    cam = _json(tmp_path / "cam.json", image_width=None, image_height=None, T_world_cam=None)
    src = VideoCameraSource(video, cam, rate_hz=240.0, latency_s=0.01)
    frames = list(src)
    src.close()
    src.close()  # idempotent
    assert src.container_fps == 25.0 and src.rate_hz == 240.0
    np.testing.assert_allclose([f.t_capture_s for f in frames], np.arange(6) / 240.0, atol=1e-12)
    np.testing.assert_allclose([f.t_arrival_s - f.t_capture_s for f in frames], 0.01)
    assert frames[0].camera.width == W and frames[0].T_world_cam is None
    assert src.read() is None  # closed: end of stream


def test_size_mismatch_names_both_sizes(tmp_path):
    video = _video(tmp_path / "v.avi")
    with pytest.raises(ValueError, match=r"cam.json: the calibration is for 640x480 px images, the video's are 64x48 px"):
        VideoCameraSource(video, _json(tmp_path / "cam.json", image_width=640, image_height=480))
    other = CalibratedCamera(PinholeCamera(32, 24, 30.0, 30.0, 15.5, 11.5))
    with pytest.raises(ValueError, match=r"32x24 px images, the video's are 64x48 px"):
        VideoCameraSource(video, other)


def test_bad_video_paths(tmp_path):
    cam = _json(tmp_path / "cam.json")
    with pytest.raises(ValueError, match=r"video '.*missing.avi': no such file"):
        VideoCameraSource(tmp_path / "missing.avi", cam)
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all" * 10)
    with pytest.raises(ValueError, match=r"video '.*junk.avi': OpenCV cannot open it"):
        VideoCameraSource(junk, cam)
    with pytest.raises(ValueError, match=r"rate_hz: expected a frame rate > 0 \(Hz\), got -1"):
        VideoCameraSource(_video(tmp_path / "v.avi"), cam, rate_hz=-1.0)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"fx": None}, r"cam.json: missing key 'fx'"),
        ({"fy": -3.0}, r"cam.json: key 'fy': expected a finite number > 0, got -3.0"),
        ({"cx": "a"}, r"cam.json: key 'cx': expected a finite number, got 'a'"),
        ({"dist_k1_k2_p1_p2_k3": [0.1, 0.2]}, r"key 'dist_k1_k2_p1_p2_k3': expected 5 finite numbers"),
        ({"image_width": 6.5}, r"key 'image_width': expected a positive integer \(px\), got 6.5"),
        ({"T_world_cam": [[1, 0, 0], [0, 1, 0]]}, r"key 'T_world_cam': expected a 4x4 matrix \(list of 4 rows\), got shape \(2, 3\)"),
        ({"T_world_cam": (2 * np.eye(4)).tolist()}, r"key 'T_world_cam': expected the last row \[0, 0, 0, 1\]"),
        ({"T_world_cam": np.diag([2.0, 1.0, 1.0, 1.0]).tolist()}, r"key 'T_world_cam': expected a rotation"),
        ({"T_world_cam": "eye"}, r"key 'T_world_cam': expected a 4x4 matrix"),
        ({"success": False, "reason": "board not found"}, r"key 'success' is false: the calibration failed \(board not found\)"),
    ],
)
def test_bad_camera_json(tmp_path, changes, match):
    with pytest.raises(ValueError, match=match):
        load_camera_json(_json(tmp_path / "cam.json", **changes))


def test_camera_json_not_a_file_or_not_json(tmp_path):
    with pytest.raises(ValueError, match=r"nope.json: no such camera file"):
        load_camera_json(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{fx: 1")
    with pytest.raises(ValueError, match=r"bad.json: not a JSON file"):
        load_camera_json(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"bad.json: missing key 'fx'"):
        load_camera_json(bad)


def test_round_trip_of_camera_json(tmp_path):
    cal = load_camera_json(_json(tmp_path / "cam.json"))
    assert cal.camera == CAM and cal.source.endswith("cam.json")
    np.testing.assert_allclose(cal.T_world_cam[:3, 3], [1.0, 2.0, 3.0])


class _FakeDevice:
    """A live camera whose grabs 2 and 3 fail; 6 grabs, then it is gone."""

    def __init__(self):
        self.k, self.released = 0, False

    def isOpened(self):
        return True

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_WIDTH: W, cv2.CAP_PROP_FRAME_HEIGHT: H, cv2.CAP_PROP_FPS: 30.0}.get(prop, 0.0)

    def grab(self):
        self.k += 1
        return self.k <= 6 and self.k not in (3, 4)

    def retrieve(self):
        return True, cv2.cvtColor(_rgb(self.k), cv2.COLOR_RGB2BGR)

    def release(self):
        self.released = True


def test_live_device_counts_failed_grabs_and_uses_the_clock(tmp_path):
    dev, ticks = _FakeDevice(), iter(np.arange(100) * 0.5)
    src = VideoCameraSource(0, _json(tmp_path / "cam.json"), capture=dev, clock=lambda: float(next(ticks)),
                            latency_s=0.1, max_failures=3)
    with src:
        assert src.live and src.frame_count is None
        frames = list(src)
    assert dev.released
    assert [f.index for f in frames] == [0, 1, 4, 5]  # the failed grabs leave a gap
    assert src.frames_dropped == 2 + 3  # two in the middle, three at the end (device gone)
    # t_capture = clock at grab - latency; the clock ticks once per grab attempt
    np.testing.assert_allclose([f.t_capture_s for f in frames], np.array([0.0, 0.5, 2.0, 2.5]) - 0.1)
    np.testing.assert_allclose([f.t_arrival_s for f in frames], [0.0, 0.5, 2.0, 2.5])
    assert np.array_equal(frames[2].rgb, _rgb(5))
