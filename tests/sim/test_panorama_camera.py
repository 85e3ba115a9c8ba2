"""The panoramic camera on link 1 (papers/001 Sec. II.A; sim/panorama_camera.py): the stitched
panorama puts a known world point where PanoramaModel.project says, it turns with joint 1, its
segmentation agrees with its image, and it is delivered as one frame."""

import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.robot.models import get_robot
from vismanip.sim.config import BallConfig, CameraConfig, RobotConfig
from vismanip.sim.scene import SceneParts
from vismanip.sim.world import World
from vismanip.spatial import inv_T, transform_points

pytestmark = pytest.mark.sim

PANO = CameraConfig(name="panorama", kind="panorama", mount="link1", n_views=6, width=200, height=150, fovy_deg=90.0,
                    rate_hz=10.0, latency_s=0.05, noise_sigma=0.0, position_m=(0.0, 0.0, -0.18))


@pytest.fixture(scope="module")
def world():
    w = World(SceneParts(robot=get_robot("panda"), robot_config=RobotConfig(tool="none"), ball=BallConfig(radius_m=0.03),
                         cameras=(PANO,)))
    yield w
    w.close()


def _ball_centroid(rgb):
    img = rgb.astype(float)
    mask = (img[..., 2] < 0.5 * img[..., 1]) & (img[..., 1] > 60) & (img[..., 0] > 60)
    v, u = np.nonzero(mask)
    assert len(u) > 10, "the ball is not visible"
    return np.array([u.mean(), v.mean()])


def _render(world, q1: float, p_ball):
    q = world.robot.q_home.copy()
    q[0] = q1
    world.reset(q, p_ball, (0.0, 0.0, 0.0))
    cam = world.cameras["panorama"]
    rgb, _ = cam._render(world.data, world.renderer, False)
    return cam, rgb


@pytest.mark.parametrize("q1", [0.0, 0.7])
def test_stitched_point_lands_where_the_model_projects_it(world, q1):
    errors = []
    # azimuths across view centres and seams (views every 60 deg), elevations up and down (not
    # at column 0, where the ball would straddle the wrap and its centroid would not be its centre)
    for az_deg, z in [(12.0, 0.30), (30.0, 0.0), (95.0, 0.15), (150.0, -0.05), (-60.0, 0.25), (-125.0, 0.1)]:
        a = np.radians(az_deg) + q1
        p = np.array([0.8 * np.cos(a), 0.8 * np.sin(a), 0.333 - 0.18 + z + 0.3])
        cam, rgb = _render(world, q1, p)
        uv = _ball_centroid(rgb)
        T_world_pano = cam._pose_now(world.data)
        uv_model = cam.model.project(transform_points(inv_T(T_world_pano), p))
        errors.append(np.linalg.norm(uv - uv_model))
    assert max(errors) < 1.5, errors


def test_rig_turns_with_joint_one(world):
    p = np.array([0.8 * np.cos(0.7), 0.8 * np.sin(0.7), 0.6])  # away from the wrap at column 0
    _, rgb0 = _render(world, 0.0, p)
    u0 = _ball_centroid(rgb0)[0]
    c1, rgb1 = _render(world, 0.5, p)
    u1 = _ball_centroid(rgb1)[0]
    # the arm turned +0.5 rad: the fixed point is 0.5 rad further clockwise, to the right
    du = (u1 - u0) % c1.model.width
    assert du == pytest.approx(0.5 / (2 * np.pi) * c1.model.width, abs=1.0)


def test_segmentation_matches_image_and_info(world):
    p = np.array([0.7, 0.3, 0.55])
    cam, rgb = _render(world, 0.2, p)
    seg = cam.segmentation(world)
    assert seg.shape == rgb.shape[:2]
    v, u = np.nonzero(seg == world.ball_body)
    assert np.linalg.norm(np.array([u.mean(), v.mean()]) - _ball_centroid(rgb)) < 1.0
    info = cam.info()
    assert info.mount == "link1" and info.panorama is cam.model and info.T_world_cam is None
    assert np.allclose(info.T_link1_cam[:3, 3], [0.0, 0.0, -0.18])


def test_one_frame_per_capture_with_latency(world):
    world.reset(None, (3.0, 3.0, 0.5), (0.0, 0.0, 0.0))
    cam = world.cameras["panorama"]
    frames = cam.on_step(world.step_count, world.data, world.renderer)  # the capture at t = 0
    for _ in range(int(0.25 / world.dt)):
        world.step()
        frames += cam.on_step(world.step_count, world.data, world.renderer)
    assert len(frames) >= 2
    f = frames[0]
    assert f.camera_name == "panorama" and f.rgb.shape == (cam.model.height, cam.model.width, 3)
    assert f.t_arrival_s - f.t_capture_s == pytest.approx(0.05)


def test_config_checks():
    with pytest.raises(ConfigError, match="mount = 'link1'"):
        CameraConfig(name="p", kind="panorama", mount="hand")
    with pytest.raises(ConfigError, match="n_views"):
        CameraConfig(name="p", kind="panorama", mount="link1", n_views=2)
