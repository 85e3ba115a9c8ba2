"""The simulated arm obeys its limits; the catcher cup holds fast balls and rejects rim hits."""

import numpy as np
import pytest

from vismanip.robot.ik import IKTarget, solve_ik
from vismanip.robot.models import get_robot
from vismanip.runtime import JointCommand
from vismanip.sim.config import CupConfig
from vismanip.sim.scene import SceneParts, cup_tool_info
from vismanip.sim.world import World

pytestmark = pytest.mark.sim

PANDA = get_robot("panda")
CUP = CupConfig(mount_rpy_deg=(0.0, 135.0, 0.0), offset_m=(0.04, 0.0, 0.04))
Q_READY = np.array([0.372, -0.322, -0.207, -2.238, -0.72, 1.647, 1.262])


@pytest.fixture(scope="module")
def world():
    return World(SceneParts(robot=PANDA, cup=CUP))


def test_arm_stays_within_limits_under_random_commands(world):
    rng = np.random.default_rng(0)
    world.reset(Q_READY, ball_position=(5, 5, 1))
    qd_prev = world.arm_state().qd
    worst = {"q": 0.0, "qd": 0.0, "qdd": 0.0}
    for k in range(1500):
        if k % 2 == 0:  # 500 Hz commands of every kind, many far outside the limits
            kind = rng.integers(4)
            if kind == 0:
                cmd = JointCommand(qd=rng.uniform(-2, 2, 7) * PANDA.qd_max)
            elif kind == 1:
                cmd = JointCommand(q=rng.uniform(PANDA.q_min - 0.5, PANDA.q_max + 0.5))
            elif kind == 2:
                cmd = JointCommand(q=world.filter.q + rng.normal(0, 0.05, 7), qd=rng.normal(0, 3, 7))
            else:
                cmd = JointCommand()
            world.command(cmd)
        world.step()
        s = world.arm_state()
        span = PANDA.q_max - PANDA.q_min
        worst["q"] = max(worst["q"], float(np.max(np.maximum(s.q - PANDA.q_max, PANDA.q_min - s.q) / span)))
        worst["qd"] = max(worst["qd"], float(np.max(np.abs(s.qd) / PANDA.qd_max)))
        worst["qdd"] = max(worst["qdd"], float(np.max(np.abs(s.qd - qd_prev) / world.dt / PANDA.qdd_max)))
        qd_prev = s.qd
    # the reference is within the limits by construction; the servo's tracking error stays
    # inside the margins (5 % of velocity and acceleration, 0.01 rad of position)
    assert worst["q"] <= 0.0, worst
    assert worst["qd"] <= 1.0, worst
    assert worst["qdd"] <= 1.0, worst
    assert world.filter.counts.periods_clipped > 0  # the wild commands were clipped, and counted


def _cup_pose_upright(tilt_deg=0.0):
    T_ee_tool = cup_tool_info(CUP)[0]
    z = np.array([np.sin(np.radians(tilt_deg)), 0.0, np.cos(np.radians(tilt_deg))])
    ik = solve_ik(PANDA, IKTarget([0.5, 0.0, 0.5], z=z, T_ee_tool=T_ee_tool), Q_READY)
    assert ik.success
    return ik.q


def _fire(world, q, offset_tool, speed, steps=700):
    world.reset(q)
    T = world.T_world_tool()
    start = T[:3, :3] @ np.asarray(offset_tool) + T[:3, 3]
    world.reset(q, start, -T[:3, 2] * speed)
    deepest = 0.0
    inside_ever = False
    for k in range(steps):
        if k % 2 == 0:
            world.command(JointCommand(q=q, qd=np.zeros(7)))
        world.step()
        p, _ = world.ball_state()
        Tt = world.T_world_tool()
        rel = Tt[:3, :3].T @ (p - Tt[:3, 3])
        if np.hypot(rel[0], rel[1]) < CUP.inner_radius_m and rel[2] < 0:
            inside_ever = True
            deepest = min(deepest, rel[2])
    p, v = world.ball_state()
    Tt = world.T_world_tool()
    rel = Tt[:3, :3].T @ (p - Tt[:3, 3])
    inside = np.hypot(rel[0], rel[1]) < CUP.inner_radius_m and -CUP.inner_depth_m <= rel[2] <= 0.0
    return inside, inside_ever, deepest


@pytest.mark.parametrize("speed", [3.0, 6.0, 10.0])
def test_ball_fired_into_the_cup_stays_and_never_passes_a_wall(world, speed):
    q = _cup_pose_upright()
    for offset in [(0.0, 0.0, 0.15), (0.02, -0.015, 0.15)]:
        inside, _, deepest = _fire(world, q, offset, speed)
        assert inside, f"ball fired at {speed} m/s from {offset} left the cup"
        # the ball centre never gets below the bottom's inner face minus its radius ... much
        assert deepest > -(CUP.inner_depth_m + CUP.bottom_thickness_m / 2)


def test_ball_fired_at_the_wall_from_inside_stays_inside(world):
    """Shot sideways from the cup's centre at 10 m/s: the thick wall stops it (no tunnelling)."""
    q = _cup_pose_upright()
    world.reset(q)
    T = world.T_world_tool()
    start = T[:3, 3] - T[:3, 2] * 0.045
    world.reset(q, start, T[:3, 0] * 10.0)
    for k in range(400):
        if k % 2 == 0:
            world.command(JointCommand(q=q, qd=np.zeros(7)))
        world.step()
    p, _ = world.ball_state()
    Tt = world.T_world_tool()
    rel = Tt[:3, :3].T @ (p - Tt[:3, 3])
    assert np.hypot(rel[0], rel[1]) < CUP.inner_radius_m


def test_ball_hitting_the_rim_bounces_off(world):
    q = _cup_pose_upright()
    r_rim = CUP.inner_radius_m + CUP.wall_thickness_m / 2
    inside, inside_ever, _ = _fire(world, q, (r_rim, 0.0, 0.2), 4.0, steps=500)
    assert not inside and not inside_ever


def test_padding_restitution_is_below_0p3(world):
    """Restitution of the padded bottom, measured on a straight drop onto it."""
    q = _cup_pose_upright()
    world.reset(q)
    T = world.T_world_tool()
    world.reset(q, T[:3, 3] - T[:3, 2] * 0.04, -T[:3, 2] * 5.0)
    v_rel = []
    for k in range(60):
        if k % 2 == 0:
            world.command(JointCommand(q=q, qd=np.zeros(7)))
        world.step()
        p, v = world.ball_state()
        v_rel.append(world.T_world_tool()[:3, 2] @ (v - world.point_velocity(world.tool_site, p)))
    v_rel = np.array(v_rel)
    assert v_rel[0] < -4.5
    restitution = v_rel.max() / -v_rel[0]
    assert 0.0 < restitution < 0.3
