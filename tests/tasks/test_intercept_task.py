"""The interception task: a reasoned miss when the cup never enters the working volume, a paddle
contact inside it is an interception, and the simulated cup flies the generator's path."""

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, trial_rng
from vismanip.tasks.intercept import CupThrow, InterceptTask, options_of, sample_cup_throw, working_volume_of
from vismanip.bench.scenario import load_scenario
from vismanip.sim.thrown_cup import ThrownCupConfig

pytestmark = pytest.mark.sim

SCEN = load_scenario("kinect-intercept")
G = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def world():
    w = build_world(SCEN)
    yield w
    w.close()


def _run(world, task, max_s=1.0):
    """Physics only (no skill, no rendering): the arm holds its start posture."""
    world.reset()
    task.reset(world, np.random.default_rng(0))
    for _ in range(int(max_s / world.dt)):
        world.step()
        if task.after_step(world):
            break
    return task.outcome(world, {})


def _aimed(p0, p_hit, t):
    """Launch velocity (drag-free) that reaches p_hit after t s."""
    return tuple((np.asarray(p_hit) - np.asarray(p0)) / t - 0.5 * G * t)


def test_cup_that_never_enters_the_volume_is_a_reasoned_miss(world):
    vol = working_volume_of(SCEN)
    p0 = (1.5, 1.0, 1.0)  # far to the side, thrown away from the arm
    throw = CupThrow(p0, _aimed(p0, (2.5, 1.5, 0.8), 0.3))
    out = _run(world, InterceptTask(throw, vol, ThrownCupConfig(drag_coefficient=0.0), duration_s=0.5))
    assert not out.success
    assert out.reason == "never entered the working volume"
    assert out.metrics["entered_volume"] is False
    assert out.metrics["contact_time_s"] is None
    assert out.metrics["time_in_volume_s"] == 0.0


def test_cup_knocked_away_before_the_volume_is_reported_as_a_hit_outside(world):
    """Issue 18, rough edge 12: a cup the paddle touched outside the box, so that it never
    entered, was labelled "never entered the working volume"; the contact comes first."""
    vol = working_volume_of(SCEN)
    p0 = (1.5, 1.0, 1.0)
    task = InterceptTask(CupThrow(p0, _aimed(p0, (2.5, 1.5, 0.8), 0.3)), vol, ThrownCupConfig(drag_coefficient=0.0), duration_s=0.5)
    assert _run(world, task).reason == "never entered the working volume"
    task.contact_outside_t = 0.05  # the paddle's touch outside the box, as after_step records it
    out = task.outcome(world, {"failure_reason": "unreachable"})
    assert not out.success and out.reason == "hit outside the working volume"
    assert out.metrics["entered_volume"] is False and out.metrics["hit_before_entering"] is True
    assert out.metrics["paddle_contact_outside_t_s"] == 0.05


def test_paddle_contact_inside_the_volume_is_an_interception(world):
    vol = working_volume_of(SCEN)
    # the paddle at home faces +x at the volume's centre; throw the cup at its face
    face = vol.center + np.array([0.011, 0.0, 0.0])
    p_hit = face + np.array([0.035, 0.0, 0.0])
    p0 = tuple(p_hit + np.array([0.35, 0.0, 0.05]))
    throw = CupThrow(p0, _aimed(p0, p_hit, 0.12))
    out = _run(world, InterceptTask(throw, vol, ThrownCupConfig(drag_coefficient=0.0), duration_s=0.5))
    assert out.success, out
    assert out.reason == "intercepted"
    assert 0.05 < out.metrics["contact_time_s"] < 0.15
    assert vol.contains(np.array(out.metrics["contact_position_m"]))
    assert out.metrics["miss_distance_m"] == 0.0


def test_cup_misses_beside_the_paddle_inside_the_volume(world):
    vol = working_volume_of(SCEN)
    p_hit = vol.center + np.array([0.0, 0.20, 0.0])  # 20 cm beside the paddle, inside the box
    p0 = tuple(p_hit + np.array([0.3, 0.0, 0.0]))
    throw = CupThrow(p0, _aimed(p0, p_hit, 0.1))
    task = InterceptTask(throw, vol, ThrownCupConfig(drag_coefficient=0.0), duration_s=0.4)
    out = _run(world, task)
    assert not out.success and out.reason == "missed"
    assert out.metrics["entered_volume"] is True
    assert 0.08 < out.metrics["miss_distance_m"] < 0.25
    # the skill's own reason replaces a plain miss
    assert task.outcome(world, {"failure_reason": "not detected"}).reason == "not detected"


def test_simulated_cup_flies_the_generated_path(world):
    throw, info = sample_cup_throw(SCEN, trial_rng(0, 3))
    task = InterceptTask(throw, working_volume_of(SCEN), options_of(SCEN).cup, duration_s=throw.t_target_s + 0.05)
    world.reset()
    task.reset(world, np.random.default_rng(0))
    for _ in range(int(task.duration_s / world.dt)):
        world.step()
        task.after_step(world)
    # parked out of sight before the launch, at the launch state at the launch time
    p_launch, v_launch = task.truth_at(throw.launch_time_s)
    assert np.allclose(p_launch, throw.launch_position_m, atol=1e-9)
    p_before, _ = task.truth_at(throw.launch_time_s - 0.01)
    assert np.linalg.norm(p_before - np.array(throw.launch_position_m)) > 10.0
    # inside the working volume over the whole check window (the thesis' condition)
    vol = working_volume_of(SCEN)
    for t in np.linspace(*info["window_s"], 5):
        assert vol.contains(task.truth_at(t)[0]), t
    _, v_entry = task.truth_at(throw.t_entry_s)
    assert np.allclose(v_entry, throw.velocity_at_entry_mps, atol=2e-3)


def test_lab_arm_is_the_dh_model_and_the_camera_is_the_thesis_mounting(world):
    """DH forward kinematics (Table 5) against MuJoCo's model of the arm; the Kinect's pose."""
    import mujoco

    from vismanip.camera.kinect import thesis_T_world_cam
    from vismanip.robot.kinematics import fk

    spec = world.robot
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(spec.q_min, spec.q_max)
        world.reset(q)
        mujoco.mj_forward(world.model, world.data)
        T_mj = world.T_world_ee()
        T_dh = world.scene.T_world_base @ fk(spec, world.arm_state().q)
        assert np.allclose(T_mj, T_dh, atol=1e-9)
    assert np.allclose(world.scene.T_world_cams["kinect"], thesis_T_world_cam(), atol=1e-9)


def test_the_resting_arm_does_not_intercept_the_scenarios_throws(world):
    """The throws keep clear of the arm at its start posture: an arm that does not move meets
    none of them (without that condition it met about half, tasks/intercept.py step 6)."""
    opt = options_of(SCEN)
    for i in range(3):
        throw, _ = sample_cup_throw(SCEN, trial_rng(0, 10 + i))
        assert throw.clear_of_resting_arm
        task = InterceptTask(throw, working_volume_of(SCEN), opt.cup, duration_s=throw.t_target_s + 0.2)
        out = _run(world, task, max_s=task.duration_s)
        assert not out.success and out.metrics["arm_contact_t_s"] is None, out.reason
        assert out.metrics["entered_volume"]
