"""Props of the tossing lab: ball-cup restitution, ArUco tags as textures, chessboard calibration
of the simulated webcam, and the numpy arm dynamics against MuJoCo's mj_inverse."""

import math

import mujoco
import numpy as np
import pytest

from vismanip.bench.campaign import build_world
from vismanip.bench.scenario import load_scenario
from vismanip.tasks.toss import options_of
from vismanip.camera.calibration import calibrate_chessboard
from vismanip.errors import ConfigError
from vismanip.robot.dynamics import inverse_dynamics
from vismanip.robot.models import get_robot
from vismanip.runtime import JointCommand
from vismanip.sim.camera import intrinsics_of
from vismanip.sim.config import BallConfig, CameraConfig, PhysicsConfig, RobotConfig
from vismanip.sim.scene import SceneParts
from vismanip.sim.toss_scene import (
    TossCupConfig,
    T_world_cup,
    chessboard_hook,
    chessboard_views,
    cup_hook,
    restitution_solref,
    set_cup_pose,
)
from vismanip.sim.world import World
from vismanip.spatial import inv_T, look_at_R, make_T, rot_axis_angle
from vismanip.vision.aruco import ArucoMarkerDetector

pytestmark = pytest.mark.sim

OMX = get_robot("openmanipulator-x")


def _rebound(restitution: float, drop_m: float = 0.25) -> float:
    cup = TossCupConfig(restitution=restitution)
    parts = SceneParts(
        robot=OMX, robot_config=RobotConfig(name="openmanipulator-x", tool="none"),
        physics=PhysicsConfig(timestep_s=0.0005, control_rate_hz=1000.0),
        ball=BallConfig(radius_m=0.02, mass_kg=0.0027, drag_coefficient=0.0), hooks=[cup_hook(cup)],
    )
    w = World(parts)
    w.reset()
    set_cup_pose(w, (0.8, 0.0), 0.0)
    w.set_ball_state(np.array([0.8, 0.0, cup.bottom_m + 0.02 + drop_m]), np.zeros(3))
    vz = []
    for _ in range(int(0.6 / w.dt)):
        w.command(JointCommand())
        w.step()
        vz.append(w.ball_state()[1][2])
    vz = np.array(vz)
    i = int(np.argmin(vz))  # just before the first impact
    j = i + int(np.argmax(vz[i:i + 200]))  # just after it
    return float(vz[j] / -vz[i])


def test_restitution_solref_formula():
    from vismanip.sim.toss_scene import _restitution_of_damping

    k, b = restitution_solref(0.5, 300.0)
    assert k == pytest.approx(-300.0**2)
    zeta = -b / (2.0 * math.sqrt(-k))
    assert _restitution_of_damping(zeta) == pytest.approx(0.5, abs=1e-9)
    assert _restitution_of_damping(0.0) == pytest.approx(1.0)
    # the contact that lets go at zero force bounces more than the linear oscillator
    assert _restitution_of_damping(zeta) > math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert restitution_solref(0.0)[1] == pytest.approx(-2.0 * 300.0)  # critically damped
    with pytest.raises(ConfigError, match="restitution"):
        restitution_solref(1.2)


@pytest.mark.parametrize("e", [0.7, 0.4, 0.2])
def test_ball_bounces_off_the_cup_bottom_with_the_configured_restitution(e):
    assert _rebound(e) == pytest.approx(e, abs=0.03)


def test_cup_config_rejects_a_tag_wider_than_the_cup():
    from vismanip.sim.toss_scene import MarkerConfig

    with pytest.raises(ConfigError, match="wider than the cup"):
        TossCupConfig(marker=MarkerConfig(id=1, length_m=0.075), marker_height_m=0.06)


@pytest.fixture(scope="module")
def toss_world():
    sc = load_scenario("toss")
    return sc, build_world(sc)


def test_tags_rendered_as_textures_are_detected_at_their_poses(toss_world):
    sc, w = toss_world
    opts = options_of(sc)
    w.reset()
    set_cup_pose(w, (0.75, 0.1), math.atan2(-0.9 - 0.1, 0.45 - 0.75))
    cfg = next(c for c in sc.cameras if c.name == "webcam")
    rgb, _ = w.renderer.render(w.data, "webcam", cfg.width, cfg.height)
    cam = intrinsics_of(cfg)
    lengths = {opts.base_marker.id: opts.base_marker.length_m, opts.cup.marker.id: opts.cup.marker.length_m}
    found = {d.id: d for d in ArucoMarkerDetector().detect(rgb, cam, lengths)}
    assert set(found) == {opts.base_marker.id, opts.cup.marker.id}
    T_cam_world = inv_T(w.scene.T_world_cams["webcam"])
    truth = {
        opts.base_marker.id: T_cam_world @ w.scene.T_world_base @ opts.T_base_marker,
        opts.cup.marker.id: T_cam_world @ T_world_cup(w) @ opts.cup.T_cup_marker,
    }
    for mid, d in found.items():
        assert np.linalg.norm(d.T_cam_marker[:3, 3] - truth[mid][:3, 3]) < 4e-3, mid  # at 0.9-1.2 m
        # same orientation (a mirrored or rotated texture would flip an axis)
        assert np.trace(d.T_cam_marker[:3, :3].T @ truth[mid][:3, :3]) > 2.9, mid


def test_simulated_webcam_calibrated_from_rendered_chessboards_recovers_its_intrinsics():
    board, square = (9, 6), 0.03
    cam_cfg = CameraConfig(name="webcam", mount="world", width=1280, height=720, fovy_deg=50.0, position_m=(0.0, 0.0, 1.0),
                           look_at_m=(1.0, 0.0, 1.0))
    parts = SceneParts(
        robot=OMX, robot_config=RobotConfig(name="openmanipulator-x", tool="none"), ball=None, cameras=(cam_cfg,),
        hooks=[chessboard_hook(board, square)],
    )
    w = World(parts)
    w.reset()
    T_world_cam = w.scene.T_world_cams["webcam"]
    rng = np.random.default_rng(0)
    poses = []
    for k in range(12):
        # the board 0.45-0.7 m in front of the camera, off-centre, tilted up to 35 degrees
        p_cam = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), rng.uniform(0.45, 0.7)])
        R_cam_board = look_at_R(np.zeros(3), np.array([0.0, 0.0, -1.0]), up=np.array([0.0, -1.0, 0.0]))  # face the camera
        axis = rng.normal(size=3)
        axis[2] = 0.0
        R = rot_axis_angle(axis, math.radians(rng.uniform(15.0, 35.0))) @ R_cam_board
        poses.append(T_world_cam @ make_T(R, p_cam))
    images = chessboard_views(w, "webcam", poses)
    res = calibrate_chessboard(images, board, square)
    truth = intrinsics_of(cam_cfg)
    assert res.success, res.reason
    assert res.n_views_used >= 10
    assert res.camera.fx == pytest.approx(truth.fx, rel=5e-3)
    assert res.camera.fy == pytest.approx(truth.fy, rel=5e-3)
    assert abs(res.camera.cx - truth.cx) < 1.0
    assert abs(res.camera.cy - truth.cy) < 1.0
    assert res.rms_px < 0.5


def test_numpy_dynamics_match_mujoco_inverse_dynamics_of_the_lab_arm():
    parts = SceneParts(robot=OMX, robot_config=RobotConfig(name="openmanipulator-x", tool="none"), ball=None)
    w = World(parts)
    m, d = w.model, w.data
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(OMX.q_min, OMX.q_max)
        qd = rng.uniform(-1, 1, 4) * OMX.qd_max
        qdd = rng.uniform(-1, 1, 4) * OMX.qdd_max
        d.qpos[w._qadr], d.qvel[w._dadr], d.qacc[w._dadr] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        tau_mj = d.qfrc_inverse[w._dadr].copy()
        tau_np = inverse_dynamics(OMX, q, qd, qdd, gravity=tuple(m.opt.gravity))
        worst = max(worst, float(np.max(np.abs(tau_mj - tau_np))))
        assert np.max(np.abs(tau_mj)) > 0.05  # not a trivial comparison
    assert worst < 1e-9
