"""The ball detector on frames rendered by the lab (MuJoCo): accuracy at 1, 2 and 3 m, the
shading bias of a plain threshold, and the dynamic window on the in-hand camera of the
standard scenario while a ball is thrown at the cup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.robot.models import get_robot
from vismanip.sim.camera import intrinsics_of
from vismanip.sim.config import CameraConfig, RobotConfig
from vismanip.sim.scene import SceneParts
from vismanip.sim.world import World
from vismanip.spatial import inv_T, transform_points
from vismanip.vision.ball_detector import BallDetector, detect_ball
from vismanip.vision.color_markers import BlobConfig, HSVRange, detect_color_blob

pytestmark = pytest.mark.sim
R_BALL = 0.0335


def _noisy(rgb, rng, sigma=2.0):
    return np.clip(np.rint(rgb + rng.normal(0.0, sigma, rgb.shape)), 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def fixed_world():
    cam = CameraConfig(name="fix", mount="world", position_m=(3.0, 0.0, 1.2), look_at_m=(0.0, 0.0, 1.2))
    w = World(SceneParts(robot=get_robot("panda"), robot_config=RobotConfig(tool="none", base_position_m=(0.0, 3.0, 0.0)), cameras=(cam,)))
    yield w, intrinsics_of(cam), w.scene.T_world_cams["fix"]
    w.close()


@pytest.mark.parametrize("d", [1.0, 2.0, 3.0])
def test_rendered_centroid_and_radius_accuracy(fixed_world, d):
    w, cam, T = fixed_world
    rng = np.random.default_rng(int(10 * d))
    errs, rerrs = [], []
    for ox in (-0.25, 0.0, 0.25):
        for oy in (-0.2, 0.0, 0.2):
            p = np.array([3.0 - d, ox * d + rng.uniform(-0.01, 0.01), 1.2 + oy * d + rng.uniform(-0.01, 0.01)])
            w.reset(None, p, np.zeros(3))
            rgb, _ = w.renderer.render(w.data, "fix", 640, 480)
            p_cam = transform_points(inv_T(T), p)
            uv_t = cam.project(p_cam)
            r_t = cam.fx * math.tan(math.asin(R_BALL / np.linalg.norm(p_cam)))
            res = detect_ball(_noisy(rgb, rng), cam)
            assert res.found, res.reason
            errs.append(np.linalg.norm(res.uv - uv_t))
            rerrs.append(res.radius_px - r_t)
            assert res.distance_m == pytest.approx(np.linalg.norm(p_cam), rel=0.1)
    assert max(errs) <= 0.5, errs  # the catcher's target, 0.5 px (at 2 m); met at 1 and 3 m as well
    assert np.mean(errs) < 0.2
    assert abs(np.mean(rerrs)) < 0.2 and max(np.abs(rerrs)) < 0.35


def test_rendered_shading_bias_plain_threshold_vs_cluster():
    # Seen from below, the ball's shaded underside is what the camera sees most of; a plain
    # HSV threshold with a brightness floor cuts it off and moves the centroid up.
    pb = np.array([1.0, 0.0, 2.2])
    cam_cfg = CameraConfig(name="up", mount="world", position_m=(2.4, 0.0, 0.8), look_at_m=tuple(pb))
    w = World(SceneParts(robot=get_robot("panda"), robot_config=RobotConfig(tool="none", base_position_m=(0.0, 3.0, 0.0)), cameras=(cam_cfg,)))
    try:
        cam, T = intrinsics_of(cam_cfg), w.scene.T_world_cams["up"]
        rng = np.random.default_rng(5)
        plain, ours = [], []
        for dy, dz in [(0.0, 0.0), (0.12, 0.05), (-0.1, -0.08), (0.05, 0.1)]:
            p = pb + (0.0, dy, dz)
            w.reset(None, p, np.zeros(3))
            rgb = _noisy(w.renderer.render(w.data, "up", 640, 480)[0], rng)
            p_cam = transform_points(inv_T(T), p)
            uv_t = cam.project(p_cam)
            r_t = cam.fx * math.tan(math.asin(R_BALL / np.linalg.norm(p_cam)))
            b = detect_color_blob(rgb, HSVRange.around_rgb((216, 242, 38), v_min=140), BlobConfig(weighted=False))
            plain.append((b.uv[1] - uv_t[1]) / r_t)
            res = detect_ball(rgb, cam)
            ours.append((res.uv[1] - uv_t[1]) / r_t)
        assert np.mean(plain) < -0.05  # upward by more than 5 % of the radius
        assert abs(np.mean(ours)) < 0.01
    finally:
        w.close()


def test_in_hand_camera_tracks_a_thrown_ball_with_the_dynamic_window():
    from vismanip.bench.campaign import build_world
    from vismanip.bench.scenario import load_scenario

    sc = load_scenario("standard")
    w = build_world(sc)
    try:
        cfg = next(c for c in sc.cameras if c.mount == "hand")
        cam = intrinsics_of(cfg)
        q0 = np.asarray(sc.robot.q_start, float)
        p0 = np.array([3.4, 0.1, 1.3])
        target, tf = np.array([0.55, 0.0, 0.6]), 0.9
        g = np.array([0.0, 0.0, -9.81])
        v0 = (target - p0 - 0.5 * g * tf * tf) / tf
        w.reset(q0, p0, v0)
        det = BallDetector(cam)
        rng = np.random.default_rng(0)
        steps_per_frame = round(1.0 / (cfg.rate_hz * w.dt))
        dropped = {7, 8, 15, 22, 23, 24}
        results, errs = [], []
        for k in range(int(0.8 * cfg.rate_hz)):
            for _ in range(steps_per_frame):
                w.step()
            if k in dropped:
                continue
            rgb, _ = w.renderer.render(w.data, cfg.name, cfg.width, cfg.height)
            res = det.detect(_noisy(rgb, rng), w.time)
            T_world_cam = w.T_world_ee() @ w.scene.T_ee_cams[cfg.name]
            # the rendered ball: after mj_step MuJoCo's body poses (which the renderer draws)
            # are those of the step's start, 1 ms behind qpos (0.5 px at 3 m for this throw);
            # the ee site's pose is equally behind, so the image and T_world_cam agree
            p_cam = transform_points(inv_T(T_world_cam), w.data.xpos[w.ball_body])
            uv_t = cam.project(p_cam)
            in_view = p_cam[2] > 0 and cam.in_image(uv_t, margin_px=20.0)[0]
            results.append((res, in_view))
            assert res.found or res.reason
            if res.found and in_view and res.coverage > 0.9:
                errs.append(np.linalg.norm(res.uv - uv_t))
        seen = [r for r, v in results if v]
        assert len(seen) > 20
        assert np.mean([r.found for r in seen]) > 0.9
        assert seen[0].search == "full"
        assert np.mean([r.search == "window" for r in seen[1:] if r.found]) > 0.9
        assert np.median(errs) < 0.3 and max(errs) < 0.6
    finally:
        w.close()
