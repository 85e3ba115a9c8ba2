"""The aerial skills' geometry and control law, without MuJoCo (tests/tasks/test_aerial_bar.py
runs them in the lab)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.robot.models import get_robot
from vismanip.runtime import ArmState, BaseState, CameraInfo, SkillContext
from vismanip.skills import make_skill
from vismanip.skills.aerial.common import carried_points, split_attitude
from vismanip.skills.aerial.perception import BarObservation
from vismanip.spatial import inv_T, make_T, rotx, roty, rotz, transform_points

ROBOT = get_robot("openmanipulator-x")
CAM = PinholeCamera.from_fovy(640, 480, 90.0)
# the lab's geometry, written out (skills do not import sim/): onboard camera, arm mount, bar
T_BODY_CAM = make_T(np.array([[0.0, -0.9061831, 0.4228855], [-1.0, 0.0, 0.0], [0.0, -0.4228855, -0.9061831]]),
                    [0.09, 0.0, -0.04])
T_BODY_BASE = make_T(rotx(np.pi), [0.0, 0.0, -0.035])
MARKERS = np.array([[-0.07, -0.09, 0.0185], [0.07, -0.09, 0.0185], [0.05, 0.09, 0.0185], [-0.05, 0.09, 0.0185]])
T_BAR_GRASP = make_T(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]), [0.0, 0.0, 0.0])
T_WORLD_BAR = make_T(np.eye(3), [0.0, 0.0, 1.0])


def _context():
    return SkillContext(
        robot=ROBOT, T_world_base=np.full((4, 4), np.nan), control_period_s=0.01,
        cameras={"onboard": CameraInfo("onboard", "vehicle", CAM, 30.0, T_body_cam=T_BODY_CAM)},
        extras={"bar": {"marker_points_bar": MARKERS.tolist(), "marker_names": ["red", "green", "blue", "yellow"],
                        "diameter_m": 0.03}, "T_bar_grasp": T_BAR_GRASP, "T_body_base": T_BODY_BASE})


def test_carried_points_jacobian_matches_finite_differences():
    q = np.array([0.1, -0.3, 0.2, -1.2])
    T_cam_base = inv_T(T_BODY_CAM) @ T_BODY_BASE
    cp = carried_points(ROBOT, q, T_cam_base, inv_T(T_BAR_GRASP), MARKERS)
    h = 1e-6
    num = np.column_stack([
        (carried_points(ROBOT, q + h * np.eye(4)[i], T_cam_base, inv_T(T_BAR_GRASP), MARKERS).xy - cp.xy).ravel() / h
        for i in range(4)])
    assert np.allclose(cp.L, num, atol=1e-5)


def test_split_attitude_separates_heading_and_tilt():
    R = rotz(0.7) @ roty(-0.05) @ rotx(0.1)  # ZYX: yaw, pitch, roll
    Rz, R_tilt = split_attitude(R)
    assert np.allclose(Rz @ R_tilt, R)
    assert np.allclose(Rz[2], [0.0, 0.0, 1.0]) and abs(R_tilt[1, 0]) < 1e-12  # a heading, and a tilt without one
    assert abs(np.arctan2(Rz[1, 0], Rz[0, 0]) - 0.7) < 1e-12


def _observe(skill, pos, yaw, R_tilt=None, t=0.0):
    R_tilt = np.eye(3) if R_tilt is None else R_tilt
    T_world_body = make_T(rotz(yaw) @ R_tilt, pos)
    T_cam_bar = inv_T(T_world_body @ T_BODY_CAM) @ T_WORLD_BAR
    p = transform_points(T_cam_bar, MARKERS)
    uv = CAM.project(p)
    skill.attitudes.append((t, T_world_body[:3, :3]))
    return BarObservation(t, uv, CAM.uv_to_xy(uv), T_cam_bar, p[:, 2], 0.0), T_world_body


def test_the_virtual_camera_does_not_see_the_vehicle_tilt():
    skill = make_skill("aerial-moments")
    skill.reset(_context())
    q = np.array([0.0, 0.0, 0.0, -np.pi / 2])
    views = []
    for R_tilt in (np.eye(3), roty(-0.08) @ rotx(0.12)):  # pitch and roll (ZYX angles: the heading stays)
        skill.attitudes.clear()
        obs, T = _observe(skill, np.array([0.05, -0.7, 1.5]), np.pi / 2, R_tilt)
        state = ArmState(0.0, q, np.zeros(4), base=BaseState(T[:3, :3], np.zeros(3)))
        views.append(skill._level_view(state, obs, inv_T(T_BAR_GRASP)))
    assert np.allclose(views[0].xy_o, views[1].xy_o, atol=1e-7)
    assert not np.allclose(views[0].carried.xy, views[1].carried.xy, atol=1e-3)  # the arm hangs from the body


@pytest.mark.parametrize("skill_name", ["aerial-moments", "aerial-pbvs"])
def test_the_hierarchy_reaches_the_pregrasp_on_a_kinematic_vehicle(skill_name):
    """The laws closed on ideal kinematics (the vehicle follows its velocity, the joints their
    rates, 30 Hz) along the skill's reference path: the image error of the carried points at
    the pre-grasp falls below the skill's convergence threshold."""
    skill = make_skill(skill_name)
    skill.reset(_context())
    pos, yaw, q, dt = np.array([0.1, -0.75, 1.5]), np.pi / 2 + 0.2, np.array([0.0, 0.0, 0.0, -np.pi / 2]), 1.0 / 30
    T_pre = T_BAR_GRASP.copy()
    T_pre[2, 3] += skill.config.pregrasp_height_m
    errors = []
    for k in range(int(20.0 / dt)):
        t = k * dt
        obs, T = _observe(skill, pos, yaw, t=t)
        skill.obs = obs
        state = ArmState(t, q, np.zeros(4), base=BaseState(T[:3, :3], np.zeros(3)))
        if skill.path is None:
            skill._start_path(state, t)
        T_target = skill._reference(t)
        errors.append(skill._image_error_px(carried_points(ROBOT, q, skill.T_cam_base, inv_T(T_pre), MARKERS)))
        view = skill._level_view(state, obs, inv_T(T_target), inv_T(skill._reference(t + 0.05)))
        xi, _ = skill.servo(state, view, T_target)
        cmd = skill._command(xi, view.R_world_level, 1.0)
        q = np.clip(q + cmd.qd * dt, skill.q_min, skill.q_max)
        pos, yaw = pos + cmd.base.v_world * dt, yaw + cmd.base.yaw_rate * dt
    assert errors[0] > 200.0 and max(errors[-30:]) < skill.config.converge_px, (errors[0], errors[-1])


def test_the_skill_refuses_a_lab_without_a_vehicle_camera():
    ctx = _context()
    ctx.cameras = {"onboard": CameraInfo("onboard", "hand", CAM, 30.0)}
    with pytest.raises(ValueError, match="must be on the vehicle"):
        make_skill("aerial-moments").reset(ctx)
    with pytest.raises(ValueError, match="unknown option"):
        make_skill("aerial-moments", lambda_9=1.0)
