"""robot.limits.TorqueLimitStage: torque commands pass a limit stage and are counted (issue 16)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.robot.limits import ClipCounts, LimitFilterConfig, TorqueLimitStage
from vismanip.robot.models import get_robot

OMX = get_robot("openmanipulator-x")
NOMARGIN = LimitFilterConfig(margin=0.0, position_margin=0.0)


def _stage(**kw):
    counts = ClipCounts()
    return TorqueLimitStage(OMX, 0.002, counts, NOMARGIN, **kw), counts


def test_the_xm430_torque_speed_line():
    st, _ = _stage()
    assert np.all(OMX.torque_max == 4.1) and np.all(OMX.no_load_speed == 4.8)
    lo, hi = st.motor_bounds(np.array([0.0, 2.4, -2.4, 6.0]))
    np.testing.assert_allclose(hi, [4.1, 2.05, 4.1, 0.0])  # driving along the motion: the line
    np.testing.assert_allclose(lo, [-4.1, -4.1, -2.05, -4.1])  # braking: the stall torque
    flat, _ = _stage(torque_speed_line=False)
    lo, hi = flat.motor_bounds(np.array([0.0, 2.4, -2.4, 6.0]))
    np.testing.assert_allclose(hi, 4.1) and np.testing.assert_allclose(lo, -4.1)


def test_motor_clips_are_counted_and_a_command_within_every_limit_passes():
    st, counts = _stage(range_guard=False)
    q, qd, M, b = np.zeros(4), np.array([0.0, 2.4, 0.0, 0.0]), np.eye(4) * 0.02, np.zeros(4)
    out = st.limit(np.array([1.0, 3.0, -1.0, 0.0]), q, qd, M, b)
    np.testing.assert_allclose(out, [1.0, 2.05, -1.0, 0.0])
    assert counts.torque == 1 and counts.periods_clipped == 1 and counts.periods == 1
    st.limit(np.array([0.5, 0.5, 0.5, 0.5]), q, np.zeros(4), M, b)
    assert counts.periods_clipped == 1 and counts.periods == 2


def test_the_guard_keeps_speeds_and_ranges():
    st, counts = _stage()
    M, b = np.eye(4) * 0.02, np.zeros(4)
    # joint 2 at its speed limit, pushed further: held at the limit
    qd = np.array([0.0, OMX.qd_max[1], 0.0, 0.0])
    out = st.limit(np.array([0.0, 4.1, 0.0, 0.0]), np.zeros(4), -qd, M, b)  # braking: untouched
    assert out[1] == 4.1 and counts.periods_clipped == 0
    # (with the torque-speed line the motor itself has almost nothing left near the speed limit;
    # an ideal motor with its stall torque at every speed needs the guard)
    flat, flat_counts = _stage(torque_speed_line=False)
    qd_lim = np.array([0.0, 0.99 * OMX.qd_max[1], 0.0, 0.0])
    out = flat.limit(np.array([0.0, 4.1, 0.0, 0.0]), np.zeros(4), qd_lim, M, b)
    v_next = qd_lim + out / 0.02 * 0.002
    assert v_next[1] == pytest.approx(OMX.qd_max[1]) and flat_counts.torque_velocity == 1 and flat_counts.torque == 0
    # joint 4 moving toward its upper range limit 5 mrad away at 1 rad/s: it must brake
    q = np.array([0.0, 0.0, 0.0, OMX.q_max[3] - 0.005])
    qd = np.array([0.0, 0.0, 0.0, 1.0])
    out = st.limit(np.zeros(4), q, qd, M, b)
    assert out[3] < 0 and counts.torque_position == 1


def test_bad_torque_commands_are_named():
    st, _ = _stage()
    with pytest.raises(ValueError, match="torque command must give 4 finite values"):
        st.limit(np.array([0.0, np.nan, 0.0, 0.0]), np.zeros(4), np.zeros(4), np.eye(4), np.zeros(4))
    with pytest.raises(ValueError, match="period_s"):
        TorqueLimitStage(OMX, 0.0, ClipCounts())


@pytest.mark.sim
def test_a_torque_beyond_the_motor_is_clipped_and_counted_in_the_lab():
    from vismanip.runtime import JointCommand
    from vismanip.sim.scene import SceneParts
    from vismanip.sim.world import World

    world = World(SceneParts(robot=OMX, ball=None))
    world.reset(OMX.q_home)
    for _ in range(4):
        world.command(JointCommand(torque=np.array([6.0, 0.0, 0.0, 0.0])))
        for _ in range(world.steps_per_control):
            world.step()
    assert world.command_counts.torque >= 4 and world.command_counts.periods_clipped >= 4
    assert world.safety_stop is None  # clipped before the motors: nothing beyond a limit reached the arm
    assert world.data.ctrl[world._act[0]] == pytest.approx(4.1)
