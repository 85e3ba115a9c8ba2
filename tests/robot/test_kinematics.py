"""Forward kinematics and Jacobians of every built-in arm: against MuJoCo and finite differences."""

import mujoco
import numpy as np
import pytest

from vismanip.robot import fk, jacobian
from vismanip.robot.models import ROBOTS, get_robot
from vismanip.sim.config import RobotConfig
from vismanip.sim.scene import SceneParts, build_scene

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def arm(request):
    try:
        spec = get_robot(request.param)
    except (ImportError, AttributeError) as exc:  # a model module not written yet
        pytest.skip(f"{request.param}: {exc}")
    scene = build_scene(SceneParts(robot=spec, robot_config=RobotConfig(name=request.param, tool="none"), ball=None))
    return spec, scene


def _random_q(spec, rng):
    return rng.uniform(spec.q_min, spec.q_max)


def test_fk_matches_mujoco(arm):
    spec, scene = arm
    model = scene.model
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in spec.joint_names]
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = _random_q(spec, rng)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        T_mj = np.eye(4)
        T_mj[:3, :3] = data.site_xmat[site].reshape(3, 3)
        T_mj[:3, 3] = data.site_xpos[site]
        T = scene.T_world_base @ fk(spec, q)
        np.testing.assert_allclose(T, T_mj, atol=1e-9)


def test_jacobian_matches_mujoco(arm):
    spec, scene = arm
    model = scene.model
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    dadr = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in spec.joint_names]
    qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in spec.joint_names]
    rng = np.random.default_rng(1)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    for _ in range(20):
        q = _random_q(spec, rng)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        J = jacobian(spec, q)
        R = scene.T_world_base[:3, :3]
        np.testing.assert_allclose(R @ J[:3], jacp[:, dadr], atol=1e-9)
        np.testing.assert_allclose(R @ J[3:], jacr[:, dadr], atol=1e-9)


def test_jacobian_matches_finite_differences(arm):
    spec, _ = arm
    rng = np.random.default_rng(2)
    p_ee = np.array([0.03, -0.02, 0.05])
    h = 1e-6
    for _ in range(10):
        q = _random_q(spec, rng)
        J = jacobian(spec, q, p_ee)
        T0 = fk(spec, q)
        for i in range(spec.n):
            dq = np.zeros(spec.n)
            dq[i] = h
            Tp, Tm = fk(spec, q + dq), fk(spec, q - dq)
            pp = Tp[:3, :3] @ p_ee + Tp[:3, 3]
            pm = Tm[:3, :3] @ p_ee + Tm[:3, 3]
            np.testing.assert_allclose(J[:3, i], (pp - pm) / (2 * h), atol=1e-8)
            # angular velocity from dR R^T
            dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T0[:3, :3].T
            w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
            np.testing.assert_allclose(J[3:, i], w, atol=1e-8)


def test_panda_published_parameters():
    spec = get_robot("panda")
    np.testing.assert_allclose(spec.qd_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(spec.qdd_max, [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_allclose(spec.jerk_max, [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    # flange at home: (0.307, 0, 0.590) m with z down (Franka's documented home pose)
    T = fk(spec, spec.q_home)
    np.testing.assert_allclose(T[:3, 3], [0.3069, 0.0, 0.5903], atol=2e-4)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)


def test_bad_q_shape_is_named():
    spec = get_robot("panda")
    with pytest.raises(ValueError, match=r"panda: q: expected shape \(7,\)"):
        fk(spec, np.zeros(6))
