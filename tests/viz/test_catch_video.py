"""The catching video (issue 18): the hand view draws the detection and the predicted catch point,
and the video ends on a close-up of the tool."""

from __future__ import annotations

from types import SimpleNamespace

import imageio.v2 as imageio
import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.runtime import ReportKey
from vismanip.viz.catch_video import CATCH_POINT_RGB, DETECTION_RGB, WINDOW_RGB, catch_overlay
from vismanip.viz.video import side_by_side_video

CAM = PinholeCamera(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)


def _count(img, rgb):
    return int(np.sum(np.all(np.abs(img.astype(int) - np.array(rgb)) < 40, axis=2)))


def test_the_overlay_draws_the_detection_and_the_catch_point_of_each_frame():
    report = {"search_windows": [(0.05, 0, 0, 640, 480), (0.10, 60, 80, 140, 160)],
              ReportKey.DETECTED: [(0.10, 100.0, 120.0, 9.0)],
              ReportKey.PREDICTIONS: [{"t_last_frame_s": 0.10, "p_catch_world": [0.2, 0.0, 2.0], "t_catch_s": 0.9},
                                      {"t_last_frame_s": 0.05, "plan": False}]}
    overlay = catch_overlay(report, CAM, np.array([0.0, 0.1]), np.stack([np.eye(4)] * 2))
    blank = np.zeros((480, 640, 3), np.uint8)
    before = overlay(SimpleNamespace(t_capture_s=0.05), blank)
    assert _count(before, DETECTION_RGB) == 0 and _count(before, CATCH_POINT_RGB) == 0  # nothing known yet
    assert _count(before, WINDOW_RGB) == 0  # a whole-image search draws no box
    at = overlay(SimpleNamespace(t_capture_s=0.10), blank)
    ring = at[120 - 12:120 + 12, 100 - 12:100 + 12]
    assert _count(ring, DETECTION_RGB) > 20  # the ring at the detection
    assert _count(at[80:81, 60:140], WINDOW_RGB) > 50  # the window's top edge
    u, v = 320 + 500 * 0.2 / 2.0, 240  # the catch point (0.2, 0, 2) m in the camera frame
    assert _count(at[int(v) - 10:int(v) + 10, int(u) - 10:int(u) + 10], CATCH_POINT_RGB) > 10
    later = overlay(SimpleNamespace(t_capture_s=0.2), blank)
    assert _count(later, DETECTION_RGB) == 0 and _count(later, CATCH_POINT_RGB) > 10  # the prediction stays
    assert not blank.any()  # drawn on a copy


def test_the_video_ends_on_the_close_up(tmp_path):
    obs = [(0.1 * i, np.full((120, 160, 3), 40, np.uint8)) for i in range(5)]
    close = np.full((120, 120, 3), 220, np.uint8)
    path = side_by_side_video(tmp_path / "v.mp4", obs, ending=(close, "the end"), ending_s=1.0, fps=10)
    frames = [f for f in imageio.get_reader(str(path))]  # (list() asks the reader its length: unknown)
    assert len(frames) == 5 + 10
    assert frames[-1].shape == frames[0].shape and frames[-1][60, 80].mean() > 180 and frames[0][60, 80].mean() < 80
    assert frames[-1][60, 5].mean() < 30  # the close-up is letterboxed, not stretched


@pytest.mark.sim
def test_render_look_at_sees_what_it_looks_at():
    from vismanip.robot.models import get_robot
    from vismanip.sim.scene import SceneParts
    from vismanip.sim.world import World

    world = World(SceneParts(robot=get_robot("panda")))
    world.reset()
    world.set_ball_state(np.array([1.0, 0.0, 0.5]), np.zeros(3))
    target = np.array([1.0, 0.0, 0.5])
    img = world.renderer.render_look_at(world.data, target + np.array([0.3, -0.3, 0.3]), target, 160, 120)
    centre = img[50:70, 70:90].astype(int)
    assert img.shape == (120, 160, 3) and (centre[..., 0] - centre[..., 2]).mean() > 40  # the yellow ball in the middle
    with pytest.raises(ValueError, match="coincide"):
        world.renderer.render_look_at(world.data, target, target, 160, 120)
    world.close()
