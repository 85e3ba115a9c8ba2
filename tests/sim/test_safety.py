"""sim.safety: the safety monitor trips on each kind of violation, stops the episode with reason
"safety stop", and stays silent in normal campaigns (issue 16)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vismanip.errors import ConfigError
from vismanip.robot.models import get_robot
from vismanip.runtime import JointCommand
from vismanip.sim.safety import SAFETY_CHECKS, SafetyConfig, SafetyMonitor
from vismanip.sim.scene import SceneParts
from vismanip.sim.world import World

pytestmark = pytest.mark.sim

PANDA = get_robot("panda")
Q_READY = np.array([0.372, -0.322, -0.207, -2.238, -0.72, 1.647, 1.262])


@pytest.fixture(scope="module")
def world():
    return World(SceneParts(robot=PANDA, ball=None))


def _posture(world, q):
    d = mujoco.MjData(world.model)
    d.qpos[world._qadr] = q
    mujoco.mj_kinematics(world.model, d)
    return d


def _first_posture_tripping(world, check, seed=0, tries=3000):
    """A random posture within the joint ranges that trips ``check`` (None if none in ``tries``)."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        q = rng.uniform(PANDA.q_min, PANDA.q_max)
        mon = SafetyMonitor(world.model, PANDA, list(world.scene.link_body_names))
        mon.exclude_contacts_at_home(_posture(world, PANDA.q_home))
        mon.check_measured(0.0, _posture(world, q), q, np.zeros(7))
        if mon.stop is not None and mon.stop.check == check:
            return q, mon
    return None, None


def test_the_home_and_ready_postures_are_safe(world):
    for q in (PANDA.q_home, Q_READY):
        mon = world.safety
        mon.reset()
        mon.check_measured(0.0, _posture(world, q), q, np.zeros(7))
        assert mon.stop is None and not any(mon.counts.values()), mon.as_dict()


@pytest.mark.parametrize("check", ["floor", "self_collision"])
def test_postures_into_the_floor_or_into_the_arm_itself_are_found(world, check):
    q, mon = _first_posture_tripping(world, check)
    assert q is not None, f"no random posture tripped {check}"
    assert mon.counts[check] == 1 and mon.stop.check == check
    assert ("below the floor" if check == "floor" else "overlap by") in mon.stop.detail


def test_command_checks_name_the_joint_and_stop_false_only_counts(world):
    mon = SafetyMonitor(world.model, PANDA, list(world.scene.link_body_names), SafetyConfig(stop=False))
    zero = np.zeros(7)
    mon.check_reference(0.1, PANDA.q_home, zero, zero)
    assert not any(mon.counts.values())
    qd = zero.copy()
    qd[3] = 1.5 * PANDA.qd_max[3]
    mon.check_reference(0.2, PANDA.q_home, qd, zero)
    mon.check_torque(0.3, np.full(7, 100.0), PANDA.torque_max)
    assert mon.counts["command_velocity"] == 1 and mon.counts["command_torque"] == 1 and mon.stop is None
    stopping = SafetyMonitor(world.model, PANDA, list(world.scene.link_body_names))
    stopping.check_reference(0.2, PANDA.q_home, qd, zero)
    assert stopping.stop.check == "command_velocity" and "joint 4" in stopping.stop.detail and stopping.stop.t_s == 0.2
    assert set(mon.counts) == set(SAFETY_CHECKS)


def test_a_workspace_box_stops_the_episode_with_a_safety_stop():
    from vismanip.sim.runner import run_episode
    from vismanip.skills import make_skill
    from vismanip.tasks.catch import CatchTask, EpisodeConfig, sample_throw
    from vismanip.bench.scenario import load_scenario
    from vismanip.bench.campaign import trial_rng, build_world

    scenario = load_scenario("standard")
    world = build_world(scenario)
    # a fence 10 cm in front of the base: the ready posture's hand is beyond it
    world.safety.config = SafetyConfig(workspace_min_m=(-1.0, -1.0, -0.1), workspace_max_m=(0.1, 1.0, 2.0))
    rng = trial_rng(0, 0)
    task = CatchTask(sample_throw(scenario, rng), EpisodeConfig(), record_truth=False)
    res = run_episode(world, make_skill("hold"), task, rng=rng, q0=np.asarray(scenario.robot.q_start))
    assert not res.success and res.reason == "safety stop" and res.outcome == "SAFETY_STOP"
    stop = res.metrics["safety"]["stop"]
    assert stop["check"] == "workspace" and "outside the box" in stop["detail"] and res.sim_s < 0.01


def test_over_limit_commands_are_clipped_before_the_arm_and_an_overspeed_stops_it(world):
    rng = np.random.default_rng(1)
    world.reset(Q_READY)
    for k in range(600):
        if k % 2 == 0:
            world.command(JointCommand(qd=rng.uniform(-3, 3, 7) * PANDA.qd_max))
        world.step()
    c = world.safety.counts
    assert world.filter.counts.velocity > 0  # the commands were beyond the limits ...
    assert c["command_position"] == c["command_velocity"] == c["command_acceleration"] == 0  # ... none reached the arm
    world.reset(Q_READY)
    world.command(JointCommand(torque=np.r_[2.0 * PANDA.torque_max[0], np.zeros(6)]))
    world.step()
    # a torque beyond the motor is clipped by the torque stage and counted: it never reaches the arm
    assert world.safety_stop is None and world.command_counts.torque == 1
    # a joint spinning beyond its speed limit (a measured violation) stops the arm
    world.data.qvel[world._dadr[0]] = 2.0 * PANDA.qd_max[0]
    world.command(JointCommand(torque=np.zeros(7)))
    assert world.safety_stop is not None and world.safety_stop.check == "velocity"
    assert "joint 1" in world.safety_stop.detail
    world.command(JointCommand(torque=np.zeros(7)))  # after a stop the arm brakes, whatever is asked
    assert world._cmd.qd is not None and not np.any(world._cmd.qd)
    world.reset(Q_READY)
    assert world.safety_stop is None  # a new episode


def test_bad_safety_configs_are_named():
    with pytest.raises(ConfigError, match="give both corners"):
        SafetyConfig(workspace_min_m=(0, 0, 0))
    with pytest.raises(ConfigError, match="expected below workspace_max_m"):
        SafetyConfig(workspace_min_m=(0, 0, 0), workspace_max_m=(1, -1, 1))
    with pytest.raises(ConfigError, match="velocity_factor"):
        SafetyConfig(velocity_factor=0.0)
